"""The DP tuner: gradients finite and right, checkpoint/resume ends at the same result, CLI contract."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax.dp import DPGains
from berthjax.reference_model import RefModelParams
from berthjax.simulate import Ship
from berthjax.tuning.dp import DPTuneConfig, dp_loss, sample_batch, theta_from, to_gains, tune_dp

SHIP = Ship.default()
THETA0 = theta_from(DPGains.pole_placement(SHIP.vessel, 0.05), RefModelParams.thesis())


def test_parameters_are_constrained_by_construction():
    theta = jax.tree_util.tree_map(lambda x: x + 50.0, THETA0)
    g, r = to_gains(theta)
    assert np.all(np.asarray(g.Kp) > 0) and np.all(np.asarray(r.omega) <= 1.0 / 50.0 + 1e-9)
    g, r = to_gains(jax.tree_util.tree_map(lambda x: x - 50.0, THETA0))
    assert np.all(np.asarray(g.Kd) > 0) and np.all(np.asarray(r.omega) >= 1.0 / 200.0 - 1e-9)
    _, r0 = to_gains(THETA0)
    assert np.allclose(np.asarray(r0.omega), 1.0 / 60.0, rtol=1e-3)


@pytest.mark.slow
def test_loss_gradient_is_finite_and_matches_finite_differences():
    targets, envs = sample_batch(jax.random.PRNGKey(0), 2)
    f = jax.jit(lambda th: dp_loss(th, SHIP, targets, envs, 400)[0])
    g = jax.jit(jax.grad(lambda th: dp_loss(th, SHIP, targets, envs, 400)[0]))(THETA0)
    for leaf in jax.tree_util.tree_leaves(g):
        assert np.all(np.isfinite(np.asarray(leaf)))
    h = 0.02
    d = THETA0.log_kd.at[1].add(h)
    fd = (float(f(THETA0.replace(log_kd=d))) - float(f(THETA0.replace(log_kd=THETA0.log_kd.at[1].add(-h))))) / (2 * h)
    assert float(g.log_kd[1]) == pytest.approx(fd, rel=0.1, abs=1e-4)


@pytest.mark.slow
def test_interrupted_run_resumes_to_the_same_result(tmp_path):
    ckpt = str(tmp_path / "ck.json")
    cfg = DPTuneConfig(steps=4, batch=2, duration=30.0, checkpoint_path=ckpt, checkpoint_every=1)
    full, _ = tune_dp(SHIP, THETA0, DPTuneConfig(steps=4, batch=2, duration=30.0))

    class Killed(Exception):
        pass

    def kill_at_2(k, loss, rec):
        if k == 2:
            raise Killed

    with pytest.raises(Killed):
        tune_dp(SHIP, THETA0, cfg, progress=kill_at_2)
    assert json.load(open(ckpt))["step"] == 1  # killed during step 2, before its checkpoint; plain JSON, never pickle
    resumed, hist = tune_dp(SHIP, THETA0, cfg, resume=True)
    assert [h["step"] for h in hist] == [1, 2, 3, 4]
    for a, b in zip(jax.tree_util.tree_leaves(full), jax.tree_util.tree_leaves(resumed)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)


@pytest.mark.slow
def test_cli_tune_writes_a_gains_file_that_run_accepts(tmp_path):
    from berthjax.cli import main

    out = tmp_path / "g.toml"
    assert main(["tune", "dp", "--steps", "2", "--batch", "2", "--out", str(out)]) == 0
    text = out.read_text()
    assert "[dp]" in text and "[ref]" in text
    res = tmp_path / "r.json"
    assert main(["run", "dp-step-100m-0deg", "--gains", str(out), "--out", str(res)]) == 0
    assert json.loads(res.read_text())["status"] in ("berthed", "timeout")
    assert main(["tune", "vpm", "--steps", "0", "--out", str(tmp_path / "v.toml")]) == 2
    assert not os.path.exists(tmp_path / "v.toml")
