"""A ship other than the seed's: the [ship] table, thrusters scaled from the displacement, and the
numbers guidance, avoidance and planning derive from the ship (berthjax.capability)."""

import jax
import numpy as np
import pytest

import berthjax as bj
from berthjax import capability as C
from berthjax.mission import MissionGains, MissionParams
from berthjax.scenario_file import ScenarioError, load_scenario, spec_to_toml
from berthjax.thrusters import ThrusterParams

FERRY = """
name = "ferry"
map = "port"
[ship]
name = "ro-pax ferry"
length = 120.0
beam = 20.0
draught = 5.0
block_coefficient = 0.6
"""


def _same(a, b) -> bool:
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def test_scaled_thrusters_of_the_seed_ship_are_the_default():
    assert _same(ThrusterParams.scaled(294.0, 37.9, 44.0e6), ThrusterParams.default())
    assert _same(bj.Ship.from_particulars(294.0, 37.9, 6.0, m=44.0e6), bj.Ship.default())
    assert C.is_reference_ship(bj.Ship.default())


def test_another_ship_gets_its_own_thrusters():
    s = bj.Ship.from_particulars(120.0, 20.0, 5.0, Cb=0.6)
    k = float(s.vessel.m) / 44.0e6
    assert k == pytest.approx(1025 * 0.6 * 120 * 20 * 5 / 44e6, rel=1e-4)
    np.testing.assert_allclose(np.asarray(s.thrusters.az_max), 2.0e6 * k, rtol=1e-6)
    np.testing.assert_allclose(float(s.thrusters.tun_max), 1.0e6 * k, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(s.thrusters.az_lag), 8.0 * np.sqrt(120 / 294), rtol=1e-6)
    assert not C.is_reference_ship(s)


def test_the_seed_ships_turning_capability_is_the_shipped_table():
    """The table the mission uses for the seed's ship is what its own model measures (rounded to 0.1 m)."""
    assert C._measure_radii(bj.Ship.default(), C.TURN_SPEEDS) == C.REFERENCE_TURN_RADII


def test_a_ship_from_a_scenario_file(tmp_path):
    p = tmp_path / "f.toml"
    p.write_text(FERRY)
    spec = load_scenario(str(p))
    ship = spec.build_ship()
    assert float(ship.vessel.L) == 120.0 and float(ship.vessel.B) == 20.0
    # the table round-trips: written and read back, the same ship bit for bit
    q = tmp_path / "g.toml"
    q.write_text(spec_to_toml(spec))
    assert load_scenario(str(q)).ship == spec.ship
    assert _same(load_scenario(str(q)).build_ship(), ship)
    # its own capability (measured: tighter than the 294 m ship's at harbour speeds, wider from 2 m/s
    # on, where its Froude-scaled tunnel has lost more of its side force), and the guidance limits follow
    cap = C.capability(ship)
    assert cap.turn_radii[1] < C.REFERENCE_TURN_RADII[1] and cap.turn_radii[8] > C.REFERENCE_TURN_RADII[8]
    p_ship, p_ref = MissionParams.for_ship(ship), MissionParams.default()
    np.testing.assert_allclose(np.asarray(p_ship.turn_radii), cap.turn_radii, rtol=1e-6)
    assert float(p_ship.vpm_trigger) == pytest.approx(20.0 / 2 + 60.0)
    g, g_ref = MissionGains.default(ship), MissionGains.default(bj.Ship.default())
    assert float(g.vpm.min_gap) == pytest.approx(20.0 + 100.0) and float(g.vpm.omega_max) == pytest.approx(cap.omega_max)
    r, _, _ = C.gain_scales(ship)
    np.testing.assert_allclose(np.asarray(g.dp.Kp), np.asarray(g_ref.dp.Kp) * r, rtol=1e-6)
    assert _same(MissionParams.for_ship(bj.Ship.default()), p_ref)


@pytest.mark.parametrize("table, needle", [
    ("length = 120.0\nbeam = 20.0\ndraught = 5.0\n", "exactly one of 'block_coefficient' and 'mass'"),
    ("length = 120.0\nbeam = 20.0\ndraught = 5.0\nmass = 7e6\nblock_coefficient = 0.6\n", "exactly one"),
    ("beam = 20.0\ndraught = 5.0\nmass = 7e6\n", "needs 'length'"),
    ("length = 1e9\nbeam = 20.0\ndraught = 5.0\nmass = 7e6\n", "'ship.length' = 1e+09 is outside"),
    ("length = 120.0\nbeam = 20.0\ndraught = 5.0\nmass = 7e6\nwings = 2\n", "unknown key 'ship.wings'"),
    ("length = 120.0\nbeam = 20.0\ndraught = 5.0\nmass = 7e6\n[ship.thrusters]\nwarp = 9\n", "unknown key 'ship.thrusters.warp'"),
    ("length = 120.0\nbeam = 20.0\ndraught = 5.0\nmass = 7e6\n[ship.thrusters]\ntunnel_lag = nan\n", "must be a finite number"),
    ("length = 120.0\nbeam = 20.0\ndraught = 5.0\nmass = 1e8\n", "block coefficient"),
])
def test_bad_ship_tables_are_one_line_errors(tmp_path, table, needle):
    p = tmp_path / "bad.toml"
    p.write_text(f'name = "x"\n[ship]\n{table}')
    with pytest.raises(ScenarioError) as e:
        load_scenario(str(p))
    assert needle in str(e.value) and "\n" not in str(e.value) and str(p) in str(e.value)


@pytest.mark.slow
def test_the_ferry_plans_follows_avoids_and_berths_in_the_shipped_port():
    """scenarios/demo-ferry.toml: the demo's port and obstacles, sailed by a ship defined only in
    the file's [ship] table — no code knows it."""
    from berthjax.runner import prepare, run_mission
    from berthjax.scenario_file import shipped_scenarios

    prep = prepare(load_scenario(shipped_scenarios()["demo-ferry"]))
    assert float(prep.ship.vessel.L) == 120.0
    res = run_mission(prep, record=False)
    assert res["status"] == "berthed" and res["collided"] is False
    assert res["berth_position_error_m"] < 0.5
