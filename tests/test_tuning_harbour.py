"""The harbour-avoidance tuner (berthjax.tuning.harbour): its parameter transform, loss, smoothed
estimate, every method's loop with resume, and the gains file's [gmpc] table.  The mission flights
are replaced by a synthetic switched loss here (fast); the real loop is exercised by
``experiments/tune_harbour.py`` and, per mission, by the gradient MPC's own tests."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

import berthjax.tuning.harbour as H
from berthjax.gradient_mpc import TUNABLE, GMPCParams, batch_axes, with_overrides


def test_the_transform_round_trips_and_the_default_is_the_mpc_default():
    p = GMPCParams.default(294.0)
    ov = H.to_overrides(H.default_z(294.0))
    for k in TUNABLE:
        assert ov[k] == pytest.approx(float(getattr(p, k)), rel=1e-6)
    z = np.linspace(-3, 3, len(TUNABLE))
    back = H.from_overrides({k: float(v) for k, v in H.to_overrides(z).items()})
    np.testing.assert_allclose(back, z, atol=1e-9)
    for k, v in H.to_overrides(np.full(len(TUNABLE), 50.0)).items():  # far logits stay within the bounds
        assert H.BOUNDS[k][0] <= v <= H.BOUNDS[k][1]


def test_the_mission_loss_weighs_collision_missed_passage_detour_and_time():
    res = {"clearance_m": np.array([100.0, -5.0, 100.0, 100.0]), "passable": np.array([True, True, True, False]),
           "berthed": np.array([True, False, False, False]), "detour_m": np.array([100.0, 100.0, 100.0, 0.0]),
           "t_end_s": np.array([2700.0, 900.0, 500.0, 400.0])}
    L = H.mission_loss(res, 4000.0, land_weight=0.0)
    assert L[0] == pytest.approx(10 * np.log1p(np.exp(-16.0)) + 0.1 + 0.9, rel=1e-9)
    assert L[1] > 50.0  # collided: the clearance penalty and the missed passage
    assert L[2] == pytest.approx(L[0] - 0.9 + 5.0 + 4000.0 / 3000.0, rel=1e-6)  # stopped on a passable field
    assert L[3] == pytest.approx(L[0] - 0.1 - 0.9 + 4000.0 / 3000.0, rel=1e-6)  # stopped where nothing passes: no penalty
    assert np.all(np.isfinite(L))
    # land in transit: the same soft penalty, weighted land_weight; never in transit (+inf) costs nothing
    res["land_clearance_m"] = np.array([np.inf, 100.0, 20.0, -1.0])
    L0 = H.mission_loss(res, 4000.0, land_weight=0.0)
    np.testing.assert_allclose(L0, L)
    dl = H.mission_loss(res, 4000.0) - L0
    assert dl[0] == 0.0 and dl[1] == pytest.approx(10 * np.log1p(np.exp(-16.0)), rel=1e-6)
    assert dl[2] == pytest.approx(10 * np.log(2.0), rel=1e-9) and dl[3] > 40.0
    assert np.all(np.isfinite(H.mission_loss(res, 4000.0, land_weight=3.0)))
    with pytest.raises(ValueError, match="land_weight"):
        H.HarbourTuneConfig(land_weight=float("nan"))


def test_candidates_on_several_ports_fly_one_batch_per_port_and_concatenate(monkeypatch):
    """Two field sets: each flies its own batch (C × F1 missions with their own candidates' values),
    and the (C, 2·F1) losses are set-major, each set scored on its own duration."""
    flown = []

    def fake_fly(fs, index, ov):
        flown.append((fs.label, list(index), ov["d_safe"].copy()))
        n = len(index)
        return {"status": np.full(n, "berthed"), "berthed": np.ones(n, bool), "passable": np.ones(n, bool),
                "clearance_m": np.full(n, 100.0), "land_clearance_m": np.full(n, 100.0), "detour_m": np.zeros(n),
                "t_end_s": np.full(n, 300.0 if fs.label == "a" else 600.0), "wall_s": 0.0}

    monkeypatch.setattr(H, "fly_gmpc", fake_fly)
    sets = [types.SimpleNamespace(label=lab, n_total=100, dt=1.0) for lab in ("a", "b")]
    zs = np.stack([H.default_z(), H.default_z() + 1.0])
    L, res = H.candidate_losses(sets, zs, [3, 5])
    assert L.shape == (2, 4) and res["status"].shape == (8,)
    assert [f[:2] for f in flown] == [("a", [3, 5, 3, 5]), ("b", [3, 5, 3, 5])]
    d0, d1 = H.to_overrides(zs)["d_safe"]
    np.testing.assert_allclose(flown[0][2], [d0, d0, d1, d1])
    np.testing.assert_allclose(L[:, 2:] - L[:, :2], 0.1, atol=1e-6)  # 600 s against 300 s to berth


def test_evaluate_flies_each_port_in_chunks_and_concatenates(monkeypatch):
    flown = []

    def fake_fly(fs, index, ov):
        flown.append((fs.label, list(index)))
        n = len(index)
        return {"status": np.full(n, "berthed"), "berthed": np.ones(n, bool), "passable": np.ones(n, bool),
                "clearance_m": np.full(n, 100.0), "land_clearance_m": np.full(n, np.inf), "detour_m": np.zeros(n),
                "t_end_s": np.asarray(index, float), "wall_s": 1.0}

    monkeypatch.setattr(H, "fly_gmpc", fake_fly)
    sets = [types.SimpleNamespace(label=lab, fields=[None] * 3, n_total=100, dt=1.0) for lab in ("a", "b")]
    ev = H.evaluate(sets, H.to_overrides(H.default_z()), chunk=2)
    assert flown == [("a", [0, 1]), ("a", [2]), ("b", [0, 1]), ("b", [2])]
    np.testing.assert_allclose(ev["t_end_s"], [0, 1, 2, 0, 1, 2])
    assert ev["loss"].shape == (6,) and np.all(np.isfinite(ev["loss"])) and ev["wall_s"] == 4.0


def test_the_smoothed_estimate_recovers_a_linear_slope_and_drops_non_finite_pairs():
    rng = np.random.default_rng(0)
    a = np.array([1.0, -2.0, 0.5, 0.0, 3.0, -1.0])
    w = rng.standard_normal((400, 5, 6))
    s = 0.3
    Lp, Lm = (w @ a) * s, -(w @ a) * s  # L(θ ± σw) − L(θ) of a linear loss
    g, bad = H.smoothed_gradient(Lp, Lm, w, s)
    assert bad == 0
    np.testing.assert_allclose(g, a, atol=0.25)
    Lp[0, 0] = np.nan
    g2, bad2 = H.smoothed_gradient(Lp, Lm, w, s)
    assert bad2 == 1 and np.all(np.isfinite(g2))


def _fake_fs():
    ship = types.SimpleNamespace(vessel=types.SimpleNamespace(L=294.0))
    return types.SimpleNamespace(label="fake", prep=types.SimpleNamespace(ship=ship))


def _switched(zs, fields):
    """A switched loss per field: a quadratic bowl plus a step (a 'collision') on one side."""
    zs = np.asarray(zs, float)
    target = np.array([1.0, -0.5, 0.3, 0.0, 0.2, -0.2])
    f = np.asarray(fields, float)[None, :, None]
    q = np.sum((zs - target - 0.05 * f) ** 2, axis=-1)
    L = q + 2.0 * (zs[..., 0] < 0.0)
    C, F = L.shape
    res = {"clearance_m": np.full(C * F, 50.0), "passable": np.ones(C * F, bool), "berthed": np.ones(C * F, bool),
           "status": np.full(C * F, "berthed")}
    return L, res


@pytest.mark.parametrize("method", ["smoothed", "random", "cma"])
def test_every_method_tunes_and_a_resumed_run_ends_identical(method, tmp_path, monkeypatch):
    if method == "cma":
        pytest.importorskip("cma")
    monkeypatch.setattr(H, "candidate_losses", lambda fs, zs, fields, *_: _switched(
        zs if np.ndim(zs) == 3 else np.broadcast_to(np.asarray(zs)[:, None], (len(zs), len(fields), 6)), fields))
    ck = tmp_path / "ck.json"
    cfg = H.HarbourTuneConfig(method=method, batches=10, fields=(0, 1, 2), pairs=2, popsize=5, checkpoint_path=str(ck))
    seen = []
    best, hist = H.tune_harbour(_fake_fs(), cfg, progress=lambda k, l, r: seen.append(k))
    assert seen == list(range(1, 11)) and len(hist) == 10
    start = float(_switched(np.broadcast_to(H.default_z()[None, None], (1, 3, 6)), (0, 1, 2))[0].mean())
    assert hist[-1]["best_loss"] < start  # every method improves on the default's 2.x (the step side)
    assert all(np.isfinite(r["best_loss"]) for r in hist) and sum(r.get("nonfinite", 0) for r in hist) == 0
    # a run killed after 4 batches and resumed ends exactly where the uninterrupted one did
    raw = json.loads(ck.read_text())
    from berthjax.tuning.checkpoint import save_checkpoint

    save_checkpoint(str(ck), 4, np.zeros(1), np.zeros(1), raw["history"][:4], raw["identity"])
    best2, hist2 = H.tune_harbour(_fake_fs(), cfg, resume=True)
    assert [r["losses"] for r in hist2] == [r["losses"] for r in hist]
    assert best2 == best


def test_a_budget_cut_adam_run_anneals_sigma_over_the_budget_and_resumes_identical(tmp_path, monkeypatch):
    """With a wall-time budget that ends the run long before its batch count, σ follows the budget
    spent (the cosine to σ_final), and a resumed run replays the recorded progress exactly."""
    clock = {"t": 0.0}
    monkeypatch.setattr(H.time, "perf_counter", lambda: clock["t"])

    def fake(fs, zs, fields, *_):
        clock["t"] += 1.0  # each batch costs 1 s of the fake clock
        return _switched(zs, fields)

    monkeypatch.setattr(H, "candidate_losses", fake)
    ck = tmp_path / "ck.json"
    cfg = H.HarbourTuneConfig(method="smoothed", batches=100, budget_s=6.0, fields=(0, 1), pairs=1, checkpoint_path=str(ck))
    _, hist = H.tune_harbour(_fake_fs(), cfg)
    sig = [r["sigma"] for r in hist]
    assert len(hist) == 6 and sig[0] == pytest.approx(cfg.sigma) and all(a > b for a, b in zip(sig, sig[1:]))
    assert sig[-1] < 0.25 and hist[-1]["progress"] == pytest.approx(5 / 6)  # by the batch count alone σ would be 0.599
    raw = json.loads(ck.read_text())
    from berthjax.tuning.checkpoint import save_checkpoint

    save_checkpoint(str(ck), 3, np.zeros(1), np.zeros(1), raw["history"][:3], raw["identity"])
    clock["t"] = 100.0  # another process, another clock: the spent time comes from the checkpoint
    _, hist2 = H.tune_harbour(_fake_fs(), cfg, resume=True)
    assert [r["losses"] for r in hist2] == [r["losses"] for r in hist] and [r["sigma"] for r in hist2] == sig


def test_a_checkpoint_of_another_run_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(H, "candidate_losses", lambda fs, zs, fields, *_: _switched(zs, fields))
    ck = tmp_path / "ck.json"
    H.tune_harbour(_fake_fs(), H.HarbourTuneConfig(method="random", batches=2, fields=(0,), checkpoint_path=str(ck)))
    with pytest.raises(ValueError, match="another run"):
        H.tune_harbour(_fake_fs(), H.HarbourTuneConfig(method="random", batches=2, fields=(0,), seed=1, checkpoint_path=str(ck)),
                       resume=True)
    with pytest.raises(ValueError, match="unknown method"):
        H.HarbourTuneConfig(method="newton")


def test_per_mission_overrides_batch_as_each_mission_alone():
    """The MPC's cost with a different d_safe per problem in one vmap (batch_axes, as mission.mpc.decide
    vmaps it) equals each problem's cost alone; the override changes the cost."""
    import jax
    import jax.numpy as jnp

    from berthjax import gradient_mpc as G
    from test_gradient_mpc import problem

    base = G.GMPCParams.default()
    pr = problem(circles=((900.0, 30.0, 80.0),))
    p_b = with_overrides(base, {"d_safe": np.array([40.0, 120.0])})
    axes = batch_axes(p_b)
    assert axes.d_safe == 0 and axes.d_land is None
    th = G.nominal_theta(base, 0.2)
    J_b = jax.jit(jax.vmap(lambda p: G.cost(p, pr, th), in_axes=(axes,)))(p_b)
    for i, d in enumerate((40.0, 120.0)):
        J = jax.jit(lambda p: G.cost(p, pr, th))(with_overrides(base, {"d_safe": jnp.float32(d)}))
        assert float(J_b[i]) == pytest.approx(float(J), rel=1e-5)
    assert float(J_b[0]) < float(J_b[1])  # the wider margin costs more near the obstacle
    with pytest.raises(ValueError, match="cannot be overridden"):
        with_overrides(base, {"n_knots": 3})
    assert with_overrides(base, None) is base and jnp.ndim(with_overrides(base, {"soft": 5.0}).soft) == 0


def test_the_gains_file_carries_the_gmpc_table(tmp_path):
    from berthjax.mission import MissionGains
    from berthjax.scenario_file import ScenarioError, gains_to_toml, load_gains
    from berthjax.simulate import Ship

    g = MissionGains.default(Ship.default()).replace(gmpc={"d_safe": 75.5, "w_speed": 0.8})
    p = tmp_path / "g.toml"
    p.write_text(gains_to_toml(g, "test"))
    back = load_gains(str(p), MissionGains.default(Ship.default()))
    assert {k: float(v) for k, v in back.gmpc.items()} == {"d_safe": 75.5, "w_speed": 0.800000011920929}
    assert MissionGains.default(Ship.default()).gmpc is None
    bad = tmp_path / "bad.toml"
    bad.write_text("[gmpc]\nn_knots = 3\n")
    with pytest.raises(ScenarioError, match="n_knots"):
        load_gains(str(bad), g)
    bad.write_text("[gmpc]\nsoft = 0\n")
    with pytest.raises(ScenarioError, match="gmpc.soft"):
        load_gains(str(bad), g)


@pytest.mark.parametrize("argv,needle", [
    (["--scenario", "atlantis"], "--scenario 'atlantis'"),
    (["--weather", "fog"], "--weather 'fog'"),
    (["--estimator", "relaxed"], "smoothed (zeroth-order) estimate only"),
    (["--method", "random", "--pairs", "2"], "--sigma and --pairs apply to --method adam"),
    (["--batch", "0"], "--batch"),
    (["--sigma", "nan"], "--sigma"),
    (["--lr", "0.1"], "apply to 'tune dp' only"),
    (["--resume"], "no checkpoint"),
    (["--scenario", "demo,atlantis"], "--scenario 'atlantis'"),
    (["--scenario", "kiel,kiel"], "named twice"),
    (["--land-weight", "nan"], "--land-weight nan"),
    (["--land-weight", "-1"], "--land-weight -1"),
])
def test_tune_harbour_refuses_bad_input_in_one_line_before_any_work(argv, needle, tmp_path, capsys):
    from berthjax.cli import main

    out = tmp_path / "g.toml"
    rc = main(["tune", "harbour", "--out", str(out), *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_the_harbour_flags_belong_to_tune_harbour(tmp_path, capsys):
    from berthjax.cli import main

    rc = main(["tune", "vpm", "--scenario", "demo", "--out", str(tmp_path / "g.toml")])
    assert rc == 2 and "apply to 'tune harbour' only" in capsys.readouterr().err
    rc = main(["tune", "dp", "--land-weight", "5", "--out", str(tmp_path / "g.toml")])
    assert rc == 2 and "apply to 'tune harbour' only" in capsys.readouterr().err


def test_the_shipped_gmpc_tuned_gains_are_the_reported_pick():
    """scenarios/gains/gmpc_tuned.toml is CMA-ES's seed-0 pick in docs/tune_harbour/report.json, exactly."""
    import pathlib

    from berthjax.mission import MissionGains
    from berthjax.scenario_file import load_gains
    from berthjax.simulate import Ship

    root = pathlib.Path(__file__).resolve().parents[1]
    pick = json.loads((root / "docs" / "tune_harbour" / "report.json").read_text())["seeds"]["0"]["methods"]["cma"]["best"]
    g = load_gains("gmpc_tuned", MissionGains.default(Ship.default()))
    assert set(g.gmpc) == set(TUNABLE)
    for k, v in pick.items():
        assert float(g.gmpc[k]) == pytest.approx(v, rel=1e-6)
    d = MissionGains.default(Ship.default())
    assert float(g.vpm.A_o) == float(d.vpm.A_o) and np.allclose(np.asarray(g.dp.Kp), np.asarray(d.dp.Kp))  # nothing else changes
