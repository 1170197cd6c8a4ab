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
