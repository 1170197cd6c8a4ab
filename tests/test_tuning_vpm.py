"""The VPM tuner: random fields, bounded parameters, finite-difference gradient, checkpoint/resume."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax.simulate import Ship
from berthjax.vpm import Circles, VPMParams, cluster
from berthjax.tuning.vpm import (BOUNDS, VPMTheta, VPMTuneConfig, cma_search, default_base, evaluate_fields, field_mission,
                                 field_spec, sample_fields, theta_from, to_vpm, tune_vpm, vpm_loss)


def test_fields_are_deterministic_and_of_each_kind():
    f1, k1 = sample_fields(jax.random.PRNGKey(3), 8)
    f2, _ = sample_fields(jax.random.PRNGKey(3), 8)
    assert np.array_equal(np.asarray(f1.centres), np.asarray(f2.centres))
    assert list(np.asarray(k1)) == [0, 1, 2, 3, 0, 1, 2, 3]
    counts = np.asarray(f1.mask).sum(axis=1)
    assert list(counts[:4]) == [1, 3, 6, 2]
    c = np.asarray(f1.centres)
    r = np.asarray(f1.radii)
    m = np.asarray(f1.mask)
    # no obstacle within 3 km of the start, all within 8 km
    rho = np.hypot(c[..., 0], c[..., 1]) - r
    assert np.all(rho[m] > 3000.0) and np.all(c[m][:, 0] < 8000.0)
    # the cluster's gaps are narrower than the clustering gap, so clustering merges it into one circle
    vpm = VPMParams.thesis()
    one = jax.tree_util.tree_map(lambda a: a[1], f1)
    merged = cluster(vpm, one)
    assert int(np.asarray(merged.mask).sum()) == 1
    # the narrow passage leaves at least 350 m between the rows
    i = 2
    east = c[i, :, 1]
    gap = (east[3:] - r[i, 3:]) - (east[:3] + r[i, :3])
    assert np.all(gap >= 350.0 - 1e-3)


def test_parameters_are_bounded_and_round_trip():
    v = VPMParams.thesis()
    back = to_vpm(theta_from(v), v)
    for k in BOUNDS:
        assert float(getattr(back, k)) == pytest.approx(float(getattr(v, k)), rel=1e-4)
    for z in (-50.0, 0.0, 50.0):
        t = VPMTheta(*(jnp.float32(z),) * 4)
        out = to_vpm(t, v)
        for k, (lo, hi) in BOUNDS.items():
            assert lo * (1 - 1e-5) <= float(getattr(out, k)) <= hi * (1 + 1e-5)


def _near_field():
    # one obstacle 1.2 km ahead and 60 m to port: the mission's VPM is active within a short horizon
    return Circles(jnp.array([[[1200.0, -60.0], [0.0, 0.0]]]), jnp.array([[120.0, 1.0]]), jnp.array([[True, False]]))


@pytest.mark.slow
def test_gradient_through_the_mission_is_finite_and_matches_finite_differences():
    ship = Ship.default()
    fm, base = field_mission(ship), default_base(ship)
    th = theta_from(base)
    n = 3000
    # one compiled program for both: the FD points pay a backward pass each, not a second compile
    vg = jax.jit(jax.value_and_grad(lambda t: vpm_loss(t, base, fm, _near_field(), n, True)[0]))
    f = lambda t: vg(t)[0]  # noqa: E731
    g = vg(th)[1]
    leaves = jax.tree_util.tree_leaves(g)
    assert all(np.isfinite(float(x)) for x in leaves)
    assert abs(float(g.z_Ao)) > 0.0
    for name in ("z_Ao", "z_Aw"):
        eps = 0.01
        fd = (float(f(th.replace(**{name: getattr(th, name) + eps}))) - float(f(th.replace(**{name: getattr(th, name) - eps})))) / (2 * eps)
        assert float(getattr(g, name)) == pytest.approx(fd, rel=0.05)


@pytest.mark.slow
def test_resume_after_a_kill_ends_at_the_same_result(tmp_path):
    """With the smoothed estimator (its perturbations drawn from keys of the step; forward passes
    only, to keep the test small — the blend's rule is tested in test_estimators): killed after
    step 1 and resumed, the run ends where the uninterrupted one does, bit for bit."""
    ckpt = str(tmp_path / "vpm.ckpt.json")
    opts = dict(steps=2, batch=1, duration=20.0, lr=0.3, estimator="smoothed", pairs=2)
    cfg = VPMTuneConfig(**opts, checkpoint_path=ckpt)
    ref, hist_ref = tune_vpm(VPMTuneConfig(**opts))
    assert [h["estimator"] for h in hist_ref] == ["smoothed", "smoothed"] and all(h["nonfinite"] == 0 for h in hist_ref)
    assert hist_ref[0]["sigma"] == pytest.approx(0.1) and hist_ref[1]["sigma"] == pytest.approx(0.03)
    assert all(h["alpha"] == 0.0 for h in hist_ref) and hist_ref[-1]["rollouts"] == 2 * (1 + 2 * 2)

    class Killed(Exception):
        pass

    def kill(k, loss, rec):
        if k == 1:
            raise Killed

    with pytest.raises(Killed):
        tune_vpm(cfg, progress=kill)
    out, hist = tune_vpm(cfg, resume=True)
    assert [h["loss"] for h in hist] == [h["loss"] for h in hist_ref]
    assert [h["z"] for h in hist] == [h["z"] for h in hist_ref]
    for k in BOUNDS:
        assert float(getattr(out, k)) == float(getattr(ref, k))


@pytest.mark.slow
def test_the_tuner_scores_the_mission_that_berthjax_run_flies():
    """The tuner's per-field metrics are the mission's: the same field written as a scenario file
    (field_spec) and run by the runner (segments, blocks of 8) gives the same clearance, deviation
    and outcome — to float32 rounding (another batch shape may order operations differently)."""
    from berthjax.runner import prepare, run_mission

    # a single obstacle; two on the path — the sampled fields' kinds 0 and 3, nearer (their first
    # obstacle 3.5 km out would need 1,200 s of mission; 600 s pass both of these)
    given = [[(1300.0, -50.0, 110.0)], [(1100.0, 70.0, 90.0), (2000.0, -40.0, 100.0)]]
    K = 6  # the tuner's circle slots per field
    pad = lambda cs: cs + [(0.0, 0.0, 1.0)] * (K - len(cs))  # noqa: E731
    fields = Circles(jnp.array([[c[:2] for c in pad(cs)] for cs in given]), jnp.array([[c[2] for c in pad(cs)] for cs in given]),
                     jnp.array([[j < len(cs) for j in range(K)] for cs in given]))
    ev = evaluate_fields(default_base(Ship.default()), fields, duration=600.0, chunk=2)
    assert np.all(np.asarray(ev["min_clearance_m"]) < 500.0)  # both fields were met, not sailed short of
    for i, circles in enumerate(given):
        res = run_mission(prepare(field_spec(600.0, circles)), record=False)
        assert res["status"] == ("collided" if ev["collided"][i] else "timeout")
        assert res["min_clearance_m"] == pytest.approx(float(ev["min_clearance_m"][i]), rel=1e-4, abs=1e-2)
        assert res["cross_track_max_m"] == pytest.approx(float(ev["max_dev_m"][i]), rel=1e-4, abs=1e-2)


def test_evaluation_flags_a_collision():
    # an obstacle straight ahead with the VPM switched off (zero sensor range): the hull hits it
    blind = VPMParams.thesis().replace(sensor_range=jnp.float32(0.0))
    f = Circles(jnp.array([[[800.0, 0.0], [0.0, 0.0]]]), jnp.array([[100.0, 1.0]]), jnp.array([[True, False]]))
    r = evaluate_fields(blind, f, duration=300.0, chunk=1)
    assert bool(r["collided"][0]) and r["min_clearance_m"][0] < 0
    r2 = evaluate_fields(VPMParams.thesis(), f, duration=300.0, chunk=1)
    assert math.isfinite(float(r2["loss"][0]))


def test_run_vpm_scenario_with_a_gains_file(tmp_path):
    import json

    from berthjax.cli import main
    from berthjax.mission import MissionGains
    from berthjax.scenario_file import gains_to_toml, load_gains

    ship = Ship.default()
    g = MissionGains.default(ship).replace(vpm=VPMParams.thesis(pass_margin=50.0))
    path = tmp_path / "vpm.toml"
    path.write_text(gains_to_toml(g, "test"))
    back = load_gains(str(path), MissionGains.default(ship))
    assert float(back.vpm.pass_margin) == 50.0 and float(back.vpm.horizon) == pytest.approx(0.1)
    out = tmp_path / "r.json"
    assert main(["run", "vpm-single", "--gains", str(path), "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    # the course test: the thesis's 815 m swing with TA becomes < 300 m, still without contact
    assert res["collided"] is False and res["cross_track_max_m"] < 300.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[vpm]\nhorizon = 0.0\n")
    assert main(["run", "vpm-single", "--gains", str(bad)]) == 2


def test_cma_es_searches_within_the_bounds_and_is_reproducible():
    pytest.importorskip("cma")
    f = Circles(jnp.array([[[400.0, 30.0], [0.0, 0.0]]]), jnp.array([[100.0, 1.0]]), jnp.array([[True, False]]))
    runs = [cma_search(f, float("inf"), seed=s, duration=20.0, max_evals=10) for s in (2, 2, 3)]
    (best, trace), (best2, trace2), (best3, _) = runs
    assert len(trace) == 10 and [t["evaluations"] for t in trace] == list(range(1, 11))  # past one generation of 8
    assert all(b["best_loss"] <= a["best_loss"] for a, b in zip(trace, trace[1:]))
    assert best == best2 and [t["best_loss"] for t in trace] == [t["best_loss"] for t in trace2]
    assert best != best3
    for k, (lo, hi) in BOUNDS.items():
        assert lo * (1 - 1e-5) <= best[k] <= hi * (1 + 1e-5)
