"""Property-based checks of the scenario contract (hypothesis): whatever a careless user writes in a
scenario file — wrong types, NaN, huge or negative numbers, unknown keys, newlines in names — the
reader either returns a spec or raises one ScenarioError line that names the file; never another
exception."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from berthjax.scenario_file import ScenarioError, load_scenario, spec_to_toml

VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**30, max_value=10**30), st.sampled_from([2**63, -(10**400)]),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.dictionaries(st.text(max_size=6), st.floats(), max_size=3),
)
TOP = ["name", "description", "map", "duration", "dt", "thrust_allocation", "start_phase", "block", "start", "berth",
       "environment", "mission", "planner", "model", "start_offset", "montecarlo", "obstacles", "traffic", "ship", "wings"]
TABLE_KEYS = {
    "start": ["north", "east", "heading_deg", "speed", "x"],
    "berth": ["north", "east", "heading_deg"],
    "environment": ["current_speed", "current_towards_deg", "wind_speed", "wind_from_deg", "gust_std", "gust_phases_deg"],
    "mission": ["cruise_speed", "guidance_every", "decel", "berth_dwell", "look_ahead"],
    "model": ["mass", "added_mass", "damping", "thrust"],
    "montecarlo": ["current_speed", "mass", "start_position_std", "bogus"],
    "ship": ["length", "beam", "draught", "block_coefficient", "mass", "name", "thrusters"],
}


def _table(name):
    keys = TABLE_KEYS.get(name)
    if keys is None:
        return VALUES
    return st.one_of(VALUES, st.dictionaries(st.sampled_from(keys), VALUES, max_size=len(keys)))


def _obstacle():
    return st.dictionaries(st.sampled_from(["shape", "north", "east", "radius", "points"]),
                           st.one_of(VALUES, st.sampled_from(["circle", "polygon"])), max_size=5)


SCENARIO = st.fixed_dictionaries({}, optional={
    **{k: _table(k) for k in TOP if k not in ("obstacles", "traffic")},
    "obstacles": st.one_of(VALUES, st.lists(_obstacle(), max_size=3)),
    "traffic": st.one_of(VALUES, st.lists(st.dictionaries(st.sampled_from(["north", "east", "course_deg", "speed", "length"]),
                                                          VALUES, max_size=5), max_size=2)),
})


@settings(max_examples=300, deadline=None)
@given(SCENARIO)
def test_any_scenario_dict_is_read_or_refused_in_one_line(raw):
    try:
        spec = load_scenario(raw)
    except ScenarioError as e:
        msg = str(e)
        assert msg.startswith("<dict>") and "\n" not in msg and msg.strip()
        return
    # what was accepted is finite where it is a number, and writes back to a file that reads the same
    assert math.isfinite(spec.duration) and math.isfinite(spec.dt) and spec.dt > 0
    again = load_scenario(spec_to_toml(spec))
    assert again.duration == spec.duration and again.circles == spec.circles and again.ship == spec.ship


GAIN_TABLES = {"dp": ["Kp", "Kd", "Ki", "accel_ff", "Kx"], "ref": ["omega", "zeta"], "los": ["delta", "K1", "k_kappa", "u_low"],
               "low_level": ["Kp_r", "Kp_s", "Ki_s", "ff"],
               "vpm": ["A_o", "A_r", "A_w0", "sensor_range", "fov_deg", "omega_max", "min_gap", "horizon", "pass_margin"]}
SCALARS = st.one_of(st.booleans(), st.integers(min_value=-10**40, max_value=10**40), st.sampled_from([2**63, 10**400]), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=5), st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=4))


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from([*GAIN_TABLES, "wind_ff", "pid"]),
                       st.one_of(SCALARS, st.dictionaries(st.sampled_from(sum(GAIN_TABLES.values(), [])), SCALARS, max_size=4)),
                       max_size=4))
def test_any_gains_file_is_read_or_refused_in_one_line(tmp_path_factory, raw):
    import jax
    import numpy as np

    from berthjax.mission import MissionGains
    from berthjax.scenario_file import _toml_value, load_gains
    from berthjax.simulate import Ship

    lines = [f"{k} = {_toml_value(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines += [f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    path = tmp_path_factory.mktemp("g") / "g.toml"
    path.write_text("\n".join(lines) + "\n")
    try:
        g = load_gains(str(path), MissionGains.default(Ship.default()))
    except ScenarioError as e:
        assert str(path) in str(e) and "\n" not in str(e)
        return
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(g))
