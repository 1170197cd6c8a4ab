"""The README's library example runs as written."""

import pathlib
import re

import pytest


@pytest.mark.slow
def test_readme_example_runs(capsys):
    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert "final η" in out and "d east / d u_half" in out
    import numpy as np

    assert np.isfinite(float(namespace["east_after"](namespace["ship"].thrusters.tun_u_half)))


@pytest.mark.slow
def test_readme_user_controller_runs(capsys):
    """The README's second block: a user's own controller through berthjax.control.run, its
    gradient in a gain (finite, and of the sign the physics gives: a stiffer sway loop is closer)."""
    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    namespace: dict = {}
    exec(compile(blocks[1], "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    import numpy as np

    off = float(out.split("off the set-point after 10 min [m]:")[1].split()[0])
    assert 0.0 <= off < 2.0, out  # 20 m step, settled
    f, kp = namespace["mean_offset"], float(namespace["params"]["kp"][1])
    grad = float(namespace["jax"].grad(f)(kp))
    fd = (float(f(kp * 1.02)) - float(f(kp * 0.98))) / (0.04 * kp)  # central difference, ±2 %
    assert np.isfinite(grad) and grad < 0.0
    assert abs(grad - fd) <= 0.1 * abs(fd), (grad, fd)


@pytest.mark.slow
def test_readme_user_dp_law_flies_the_mission(capsys):
    """The README's third block: a user's DP law in MissionGains.dp_law berths a mission."""
    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    namespace: dict = {}
    exec(compile(blocks[2], "README.md", "exec"), namespace)
    res = namespace["res"]
    assert res["status"] == "berthed" and res["berth_position_error_m"] < 0.5, res
    assert "berthed after" in capsys.readouterr().out


def test_readme_identification_block_runs(capsys):
    """The README's identification block: three parameters of a hidden ship recovered within 2 %."""
    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "bj.identify.identify" in b]
    assert len(blocks) == 1
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    fit = namespace["fit"]
    for n, f in zip(namespace["names"], (0.8, 1.25, 0.85)):
        assert fit.estimate[n] / fit.nominal[n] == pytest.approx(f, rel=0.02), n
    assert "× nominal" in capsys.readouterr().out
