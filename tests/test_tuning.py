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


def test_quay_speed_soft_max_reads_the_hard_maximum_within_5_m_and_has_a_finite_gradient_at_rest():
    from berthjax.tuning.dp import quay_speed_soft_max

    pos = jnp.linspace(20.0, 0.0, 2001)
    v = 0.02 * pos  # slowing as it closes: fastest where it enters the 5 m circle, 0.1 m/s there
    hard = float(jnp.max(jnp.where(pos <= 5.0, v, 0.0)))
    soft = float(quay_speed_soft_max(pos, v))
    assert hard == pytest.approx(0.1, abs=1e-4)
    assert hard - 0.01 <= soft <= hard + 0.002 * np.log(pos.size)  # a window centred at 5 m read 0.06 here
    g = jax.grad(lambda s: quay_speed_soft_max(pos, s * jnp.zeros_like(pos)))(1.0)
    assert np.isfinite(float(g))


def test_cli_tune_dp_options_are_checked_before_any_work(tmp_path, capsys):
    from berthjax.cli import main

    for args in (["--lr", "0"], ["--lr", "nan"], ["--duration", "10"], ["--quay-weight", "-1"]):
        out = tmp_path / "g.toml"
        assert main(["tune", "dp", *args, "--out", str(out)]) == 2
        assert not out.exists()
    assert main(["tune", "vpm", "--start", "tuned", "--out", str(tmp_path / "v.toml")]) == 2
    err = capsys.readouterr().err
    assert "--lr" in err and "--duration" in err and "tune dp' only" in err and "Traceback" not in err


@pytest.mark.slow
def test_quay_hinge_gradient_matches_finite_differences_and_weight_zero_is_the_shipped_loss():
    theta = theta_from(DPGains.tuned_with_ta(), RefModelParams.tuned())
    targets, envs = sample_batch(jax.random.PRNGKey(4), 2)  # both arrive within 5 m at 0.104–0.109 m/s
    n = 5000  # 500 s: both steps reach the 5 m circle
    f0 = jax.jit(lambda th: dp_loss(th, SHIP, targets, envs, n)[0])
    f0w = jax.jit(lambda th: dp_loss(th, SHIP, targets, envs, n, quay_weight=0.0)[0])
    assert float(f0(theta)) == float(f0w(theta))
    f = jax.jit(lambda th: dp_loss(th, SHIP, targets, envs, n, quay_weight=100.0)[0])
    vq = float(jax.jit(lambda th: dp_loss(th, SHIP, targets, envs, n)[1]["quay_speed_m_s"])(theta))
    assert vq > 0.09  # the hinge is active at the shipped set on these two steps
    g = jax.jit(jax.grad(f))(theta)
    for leaf in jax.tree_util.tree_leaves(g):
        assert np.all(np.isfinite(np.asarray(leaf)))
    h = 0.02
    up = theta.replace(logit_omega=theta.logit_omega.at[1].add(h))
    dn = theta.replace(logit_omega=theta.logit_omega.at[1].add(-h))
    fd = (float(f(up)) - float(f(dn))) / (2 * h)
    assert float(g.logit_omega[1]) == pytest.approx(fd, rel=0.15, abs=1e-3)


@pytest.mark.slow
def test_shipped_dp_quay_gains_keep_the_sway_speed_near_the_quay_where_the_mission_default_does_not():
    from berthjax.mission import MissionGains
    from berthjax.scenario_file import load_gains
    from berthjax.tuning.dp import evaluate_steps

    mg = load_gains("dp_quay", MissionGains.default(SHIP))
    targets, envs = sample_batch(jax.random.PRNGKey(12345), 24)  # experiments/dp_heldout.py's held-out key, first 24
    quay = evaluate_steps(theta_from(mg.dp, mg.ref), SHIP, targets, envs)
    default = evaluate_steps(theta_from(DPGains.tuned_with_ta(), RefModelParams.tuned()), SHIP, targets, envs)
    assert np.max(quay["max_sway_speed_near_m_s"]) <= 0.1
    assert np.max(default["max_sway_speed_near_m_s"]) > 0.1
    assert np.max(quay["settling_s"]) <= 600.0 and np.max(quay["max_heading_dev_deg"]) <= 0.5
    assert np.max(quay["final_pos_err_m"]) <= 0.1 and np.max(quay["final_heading_err_deg"]) <= 0.1
