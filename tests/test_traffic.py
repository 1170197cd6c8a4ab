"""Traffic geometry (CPA, projected obstacle areas) and COLREGS classification on constructed encounters."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax import colregs as C
from berthjax.traffic import Targets, cpa, poa_polygons, propagate
from berthjax.vpm import polygon_geometry


def _target(n, e, course_deg, speed, length=200.0, beam=30.0):
    return Targets.from_lists([dict(north=n, east=e, course_deg=course_deg, speed=speed, length=length, beam=beam)])


def test_cpa_hand_computed():
    # own ship at the origin going north at 4 m/s; target 3 km north, 500 m east, going south at 4 m/s
    t = _target(3000.0, 500.0, 180.0, 4.0)
    t_cpa, d_cpa, rng = cpa(t, jnp.zeros(2), jnp.array([4.0, 0.0]))
    assert float(t_cpa[0]) == pytest.approx(3000.0 / 8.0, rel=1e-5)
    assert float(d_cpa[0]) == pytest.approx(500.0, rel=1e-4)
    assert float(rng[0]) == pytest.approx(math.hypot(3000.0, 500.0), rel=1e-5)
    # opening: CPA is now (t = 0)
    t2, d2, _ = cpa(_target(-1000.0, 0.0, 180.0, 4.0), jnp.zeros(2), jnp.array([4.0, 0.0]))
    assert float(t2[0]) == 0.0 and float(d2[0]) == pytest.approx(1000.0, rel=1e-5)
    moved = propagate(t, 10.0)
    np.testing.assert_allclose(np.asarray(moved.position[0]), [2960.0, 500.0], atol=1e-3)


def test_poa_is_the_hull_swept_to_the_cpa():
    t = _target(0.0, 0.0, 90.0, 5.0, length=200.0, beam=30.0)  # heading east
    poly = poa_polygons(t, jnp.array([100.0]), 600.0, 10.0)
    v = np.asarray(poly.vertices[0])
    east = v[:, 1]
    north = v[:, 0]
    assert east.min() == pytest.approx(-110.0, abs=1e-3) and east.max() == pytest.approx(110.0 + 500.0, abs=1e-3)
    assert north.min() == pytest.approx(-25.0, abs=1e-3) and north.max() == pytest.approx(25.0, abs=1e-3)
    # a point ahead of the target within the swept horizon is inside, one beyond is outside
    d_in = polygon_geometry(jnp.array([0.0, 400.0]), poly)[0]
    d_out = polygon_geometry(jnp.array([0.0, 700.0]), poly)[0]
    assert float(d_in[0]) < 0 < float(d_out[0])
    # the horizon is capped
    capped = poa_polygons(t, jnp.array([1e4]), 600.0, 10.0)
    assert float(np.asarray(capped.vertices[0])[:, 1].max()) == pytest.approx(110.0 + 3000.0, abs=1e-2)


P = C.ColregsParams.default()


def _code(own_course_deg, own_speed, n, e, t_course_deg, t_speed):
    t = _target(n, e, t_course_deg, t_speed)
    chi = math.radians(own_course_deg)
    v_own = own_speed * jnp.array([math.cos(chi), math.sin(chi)])
    t_cpa, d_cpa, _ = cpa(t, jnp.zeros(2), v_own)
    code = C.classify(P, jnp.zeros(2), chi, own_speed, t.position, t.course, t.speed, t_cpa, d_cpa)
    return int(code[0]), float(t_cpa[0]), float(d_cpa[0])


@pytest.mark.parametrize("case, expected", [
    ((0.0, 4.0, 3000.0, 50.0, 180.0, 4.0), C.HEAD_ON),            # reciprocal, nearly ahead
    ((0.0, 4.0, 2000.0, 2000.0, 270.0, 4.0), C.CROSSING_GIVE_WAY),  # from starboard, crossing to port
    ((0.0, 4.0, 2000.0, -2000.0, 90.0, 4.0), C.CROSSING_STAND_ON),  # from port
    ((0.0, 6.0, 1500.0, 20.0, 0.0, 2.0), C.OVERTAKING),            # slower ship ahead, same course
    ((0.0, 2.0, -1500.0, 20.0, 0.0, 6.0), C.OVERTAKEN),            # faster ship astern
    ((0.0, 4.0, 3000.0, 2000.0, 180.0, 4.0), C.SAFE),              # passes 2 km off
    ((0.0, 4.0, -3000.0, 0.0, 180.0, 4.0), C.SAFE),                # already passed
])
def test_classification(case, expected):
    assert _code(*case)[0] == expected


def test_classification_near_pi_and_vmapped():
    # own course just below +π, target's just above −π: the wrap must not break head-on
    code, _, _ = _code(179.9, 4.0, -3000.0, 10.0, -0.1, 4.0)
    assert code == C.HEAD_ON
    ts = Targets.from_lists([dict(north=3000.0, east=50.0, course_deg=180.0, speed=4.0, length=200.0, beam=30.0),
                             dict(north=2000.0, east=2000.0, course_deg=270.0, speed=4.0, length=200.0, beam=30.0)])
    t_cpa, d_cpa, _ = cpa(ts, jnp.zeros(2), jnp.array([4.0, 0.0]))
    f = jax.jit(jax.vmap(lambda p, c, u, tc, dc: C.classify(P, jnp.zeros(2), 0.0, 4.0, p, c, u, tc, dc)))
    assert list(np.asarray(f(ts.position, ts.course, ts.speed, t_cpa, d_cpa))) == [C.HEAD_ON, C.CROSSING_GIVE_WAY]


def test_actions_follow_the_rules():
    codes = jnp.array([C.SAFE, C.OVERTAKING, C.OVERTAKEN, C.HEAD_ON, C.CROSSING_GIVE_WAY, C.CROSSING_STAND_ON])
    far = C.rotor_preference(P, codes, jnp.full(6, 1000.0), jnp.full(6, 400.0))
    assert list(np.asarray(far)) == [0.0, 1.0, 0.0, 1.0, 1.0, 0.0]  # stand-on ships keep course and speed
    close = C.rotor_preference(P, codes, jnp.full(6, 300.0), jnp.full(6, 100.0))
    assert list(np.asarray(close)) == [0.0, 1.0, 1.0, 1.0, 1.0, 1.0]  # Rule 17: the stand-on ship acts, to starboard


@pytest.mark.slow
def test_encounter_give_way_alters_to_starboard_and_stand_on_keeps_course():
    from berthjax.encounter import crossing, encounter

    r = encounter(crossing(45.0), duration=1500.0)
    e = r["encounters"][0]
    assert e["rule"].startswith("crossing, give way") and e["compliant"] and "starboard" in e["own_action"]
    assert r["collided"] is False and r["min_cpa_m"] > 0.0
    # a ship from port that crosses 5 km ahead of the own ship: no risk, no action
    far = [dict(north=8000.0, east=-3000.0, course_deg=90.0, speed=5.0, length=200.0, beam=30.0)]
    r2 = encounter(far, duration=900.0)
    assert r2["encounters"][0]["compliant"] and r2["cross_track_max_m"] < 5.0


def test_cli_runs_an_encounter_builtin(tmp_path):
    import json

    from berthjax.cli import main

    out, fig = tmp_path / "r.json", tmp_path / "f.png"
    assert main(["run", "encounter-overtaking", "--out", str(out), "--plot", str(fig)]) == 0
    r = json.loads(out.read_text())
    assert r["status"] == "passed" and r["min_cpa_m"] > 0 and r["encounters"][0]["rule"].startswith("overtaking")
    assert fig.stat().st_size > 10_000


def test_no_nan_gradients_at_the_edge_cases():
    from berthjax.vpm import Circles, VPMParams, course_distance

    p = VPMParams.thesis(pass_margin=50.0)
    touching = Circles(jnp.array([[100.0, 0.0]]), jnp.array([100.0]), jnp.array([True]))  # ship on the boundary
    for psi in (math.pi, -math.pi, 0.0):
        g = jax.grad(lambda x: course_distance(p, x, psi, touching).sum())(jnp.zeros(2))
        assert np.all(np.isfinite(np.asarray(g)))
    still = _target(0.0, 0.0, 180.0, 0.0)  # a stopped target at the own ship's position, own ship stopped
    g = jax.grad(lambda v: sum(jnp.sum(a) for a in cpa(still, jnp.zeros(2), v)))(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(g)))


# --- SB-MPC and the Imazu set -------------------------------------------------------------------

def test_imazu_cases_converge_on_one_point():
    from berthjax.imazu import IMAZU, IMAZU_T_MEET_S, imazu_case

    assert sorted(IMAZU) == list(range(1, 23))
    counts = [len(IMAZU[k]) for k in range(1, 23)]
    assert counts == [1] * 4 + [2] * 7 + [3] * 11  # 4 single, 7 two-ship, 11 three-ship situations (case 12 as later transcribed)
    assert [c for c, _ in IMAZU[12]] == [180.0, 315.0, 350.0]
    meet = np.array([4.0 * IMAZU_T_MEET_S, 0.0])
    for k in IMAZU:
        t = Targets.from_lists(imazu_case(k))
        np.testing.assert_allclose(np.asarray(propagate(t, IMAZU_T_MEET_S).position), np.tile(meet, (len(IMAZU[k]), 1)), atol=0.5)
    assert imazu_case(3)[0]["speed"] == 2.0 and imazu_case(1)[0]["speed"] == 4.0  # overtaken targets at half speed
    with pytest.raises(ValueError, match="1..22"):
        imazu_case(23)


def _select(tg_list, engaged=True, last=(0.0, 1.0)):
    from berthjax.sbmpc import SBMPCParams, select_behaviour

    sb = SBMPCParams.default()
    t = Targets.from_lists(tg_list)
    risk = jnp.full(t.mask.shape, engaged)
    return select_behaviour(sb, jnp.zeros(2), 0.0, 4.0, 0.0, 4.0, t.position, t.velocity(), t.mask, risk, *last)


def test_sbmpc_chooses_starboard_or_slower_and_never_port():
    # nothing around: the nominal behaviour (no offset, full speed) costs nothing
    off, fac, H = _select([dict(north=2e4, east=2e4, course_deg=0.0, speed=0.0, length=1.0, beam=1.0)])
    assert float(off) == 0.0 and float(fac) == 1.0 and float(H) == pytest.approx(0.0, abs=1e-6)
    # head-on, 4 km ahead: alter to starboard (Rule 14)
    off, fac, _ = _select([dict(north=4000.0, east=0.0, course_deg=180.0, speed=4.0, length=294.0, beam=37.9)])
    assert float(off) > 0.0
    # crossing from starboard (Rule 15) and the fine crossing of Imazu 6 (a ship abeam converging slowly):
    # starboard and/or slower, never to port
    from berthjax.imazu import imazu_case

    for tg in ([dict(north=3000.0, east=3000.0, course_deg=270.0, speed=4.0, length=294.0, beam=37.9)], imazu_case(6)[:1]):
        off, fac, _ = _select(tg)
        assert float(off) >= 0.0 and (float(off) > 0.0 or float(fac) < 1.0)


def test_sbmpc_hazard_is_finite_with_a_target_on_top_of_the_ship():
    from berthjax.sbmpc import SBMPCParams, select_behaviour

    sb = SBMPCParams.default()
    t = Targets.from_lists([dict(north=0.0, east=0.0, course_deg=0.0, speed=4.0, length=294.0, beam=37.9)])

    def h(p0):
        return select_behaviour(sb, p0, 0.0, 4.0, 0.0, 4.0, t.position, t.velocity(), t.mask, jnp.array([True]), 0.0, 1.0)[2]

    assert np.isfinite(float(h(jnp.zeros(2))))
    assert np.all(np.isfinite(np.asarray(jax.grad(h)(jnp.zeros(2)))))


@pytest.mark.slow
def test_imazu_fine_crossing_and_the_batch_agrees_with_the_single_run():
    from berthjax.encounter import encounter, encounter_batch
    from berthjax.imazu import imazu_case

    case = imazu_case(6)  # two give-way crossings from starboard, one nearly abeam at 800 m: the closest of the 22
    r = encounter(case, duration=1500.0)
    assert r["status"] == "passed" and r["compliant"] and r["min_cpa_m"] >= 294.0
    assert all(e["rule"].startswith("crossing, give way") for e in r["encounters"])
    (b,) = encounter_batch([case], duration=1500.0)
    assert b["min_cpa_m"] == pytest.approx(r["min_cpa_m"], abs=0.5) and b["encounters"][0]["own_action"] == r["encounters"][0]["own_action"]


# --- traffic in scenario files and the encounter Monte-Carlo --------------------------------------

_ENCOUNTER_TOML = """
name = "ferry"
duration = 300.0
[start]
north = 0.0
east = 0.0
heading_deg = 90.0
speed = 4.0
[[traffic]]
north = -2000.0
east = 2000.0
course_deg = 0.0
speed = 4.0
length = 150.0
beam = 25.0
"""


def test_traffic_in_a_scenario_file_runs_as_an_encounter(tmp_path):
    import json

    from berthjax.cli import main
    from berthjax.scenario_file import load_scenario, spec_to_toml

    f = tmp_path / "ferry.toml"
    f.write_text(_ENCOUNTER_TOML)
    spec = load_scenario(str(f))
    assert spec.traffic == [dict(north=-2000.0, east=2000.0, course_deg=0.0, speed=4.0, length=150.0, beam=25.0)]
    again = tmp_path / "again.toml"
    again.write_text(spec_to_toml(spec))
    assert load_scenario(str(again)).traffic == spec.traffic  # the writer round-trips
    out = tmp_path / "r.json"
    assert main(["run", str(f), "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["status"] == "passed" and r["encounters"][0]["rule"].startswith("crossing, give way")  # from starboard, heading east


def test_the_shipped_encounter_file_loads():
    import pathlib

    from berthjax.scenario_file import load_scenario

    f = pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "encounters" / "ferry-crossing.toml"
    spec = load_scenario(str(f))
    assert len(spec.traffic) == 2 and spec.map is None and spec.start["heading_deg"] == 90.0


@pytest.mark.parametrize("edit, needle", [
    (lambda s: s.replace("beam = 25.0", "beam = 25.0\ncolour = 1"), "unknown key 'traffic[0].colour'"),
    (lambda s: s.replace("speed = 4.0\nlength", "speed = nan\nlength"), "traffic[0].speed"),
    (lambda s: s.replace("course_deg = 0.0\n", ""), "needs 'course_deg'"),
    (lambda s: s.replace("length = 150.0", "length = -150.0"), "traffic[0].length' must be > 0"),
])
def test_bad_traffic_is_a_one_line_error(tmp_path, cli, edit, needle):
    import os

    f = tmp_path / "bad.toml"
    f.write_text(edit(_ENCOUNTER_TOML))
    rc, _, err = cli(["run", f, "--out", tmp_path / "r.json"], tmp_path)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0], err
    assert sorted(os.listdir(tmp_path)) == ["bad.toml"]


@pytest.mark.slow
def test_encounter_montecarlo_is_reproducible_and_chunk_independent():
    from berthjax.traffic_mc import EncounterMCSpec, run_encounter_mc, sample_encounter

    spec = EncounterMCSpec(duration=200.0)
    assert sample_encounter(spec, 7, 3) == sample_encounter(spec, 7, 3) != sample_encounter(spec, 7, 4)
    for i in range(20):  # every draw starts clear of the own ship
        d = sample_encounter(spec, 7, i)
        assert np.hypot(d["north"], d["east"]) >= spec.min_start_distance and d["beam"] == pytest.approx(d["length"] / 7)
    a = run_encounter_mc(4, seed=7, chunk=4, spec=spec)
    b = run_encounter_mc(4, seed=7, chunk=2, spec=spec)
    assert a["per_sample"]["status"] == b["per_sample"]["status"]
    np.testing.assert_allclose(a["per_sample"]["min_cpa_m"], b["per_sample"]["min_cpa_m"], atol=0.5)
    for k in ("success_rate", "status_counts", "samples", "seed"):
        assert a[k] == b[k]
    assert set(a) >= {"collision_free_rate", "cpa_at_least_L_rate", "compliant_rate", "by_rule", "min_cpa_m", "runtime_s",
                      "vessel_steps_per_s", "devices", "worst_cases"}


_COUNTERPART = {C.SAFE: C.SAFE, C.OVERTAKING: C.OVERTAKEN, C.OVERTAKEN: C.OVERTAKING, C.HEAD_ON: C.HEAD_ON,
                C.CROSSING_GIVE_WAY: C.CROSSING_STAND_ON, C.CROSSING_STAND_ON: C.CROSSING_GIVE_WAY}


def test_classification_agrees_from_both_ships_sides_over_random_pairs():
    """Of random pairs — most of them risky, many nearly head-on — every one is classified as the
    counterpart of itself from the other ship's side (no pair where both stand on or both give way)."""
    rng = np.random.default_rng(11)
    n = 20000
    pa = rng.uniform(-3000, 3000, (n, 2)).astype(np.float32)
    # the target placed along the own ship's course ± 40° in half the pairs (near head-on), anywhere in the rest
    chi_a = rng.uniform(-math.pi, math.pi, n).astype(np.float32)
    bearing = np.where(rng.random(n) < 0.5, chi_a + rng.uniform(-0.7, 0.7, n), rng.uniform(-math.pi, math.pi, n))
    dist = rng.uniform(300, 5000, n)
    pb = (pa + dist[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], -1)).astype(np.float32)
    chi_b = np.where(rng.random(n) < 0.5, chi_a + math.pi + rng.uniform(-0.5, 0.5, n), rng.uniform(-math.pi, math.pi, n))
    chi_b = ((chi_b + math.pi) % (2 * math.pi) - math.pi).astype(np.float32)
    ua, ub = rng.uniform(0.5, 6, n).astype(np.float32), rng.uniform(0.5, 6, n).astype(np.float32)
    ub = np.where(rng.random(n) < 0.1, ua, ub)  # equal speeds in some

    @jax.jit
    def codes(pa, chi_a, ua, pb, chi_b, ub):
        def one(p_o, chi_o, u_o, p_t, chi_t, u_t):
            v_o = u_o * jnp.stack([jnp.cos(chi_o), jnp.sin(chi_o)])
            v_t = u_t * jnp.stack([jnp.cos(chi_t), jnp.sin(chi_t)])
            r, v = p_t - p_o, v_t - v_o  # the CPA of the pair as traffic.cpa computes it, from this ship's side
            t_cpa = jnp.maximum(-jnp.sum(r * v) / jnp.maximum(jnp.sum(v * v), 1e-9), 0.0)
            q = r + v * t_cpa
            return C.classify(P, p_o, chi_o, u_o, p_t, chi_t, u_t, t_cpa, jnp.sqrt(jnp.sum(q * q)))
        return jax.vmap(one)(pa, chi_a, ua, pb, chi_b, ub), jax.vmap(one)(pb, chi_b, ub, pa, chi_a, ua)

    a, b = (np.asarray(c) for c in codes(pa, chi_a, ua, pb, chi_b, ub))
    risky = a != C.SAFE
    assert risky.sum() > 4000 and (a == C.HEAD_ON).sum() > 300 and (a == C.CROSSING_GIVE_WAY).sum() > 500
    bad = np.flatnonzero(np.vectorize(_COUNTERPART.get)(a) != b)
    assert bad.size == 0, f"{bad.size} inconsistent pairs, e.g. {[(C.ENCOUNTERS[a[i]], C.ENCOUNTERS[b[i]]) for i in bad[:3]]}"
