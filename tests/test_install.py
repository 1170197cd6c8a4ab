"""A normal (non-editable) install runs the main job: build the wheel, install it into a fresh
virtual environment, and run ``berthjax plan`` and the README's main job, ``berthjax demo`` (the
whole mission, without the GIF), from an empty directory — the maps, scenarios and gains files must come from the wheel's package data."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.slow
@pytest.mark.primes_cache
@pytest.mark.xdist_group("demo-20s")  # the demo's programs, compiled here, are loaded by test_cli's demo tests
def test_wheel_installs_and_runs_the_demo(tmp_path):
    # build from a clean copy, so no stale build/ of the checkout can leak into the wheel
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", ".ci", "build", "dist", "*.egg-info", "out",
                                                               "__pycache__", ".pytest_cache", ".hypothesis", "berthjax-out"))
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(src)], check=True,
                   capture_output=True, cwd=tmp_path)
    (wheel,) = dist.glob("berthjax-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"berthjax", next(t for t in tops if t.endswith(".dist-info"))}, tops  # no top-level 'tuning'
    for data in ("berthjax/shipped/maps/port.toml", "berthjax/shipped/maps/port.png", "berthjax/shipped/scenarios/demo.toml",
                 "berthjax/shipped/gains/vpm_tuned.toml", "berthjax/tuning/dp.py"):
        assert data in names, data

    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    requires = {line.split(":", 1)[1].split(";")[0].strip().split(">")[0].split("=")[0].split("<")[0].strip()
                for line in meta.splitlines() if line.startswith("Requires-Dist:") and "extra ==" not in line}
    assert {"jax", "optax", "numpy", "opencv-python-headless", "matplotlib", "numba"} <= requires, requires

    # a fresh environment holding only the wheel; its dependencies (the ones just checked) are those
    # of the environment running the tests, seen through a .pth file — installing jax, numba and
    # OpenCV again would cost ~45 s and test pip, not berthjax.  (Path lines of a .pth are not
    # themselves scanned for .pth files, so the checkout's editable-install finder stays out; and
    # the environment's own site-packages come first: `where` below checks berthjax is the wheel's.)
    env = tmp_path / "env"
    subprocess.run([sys.executable, "-m", "venv", str(env)], check=True)
    py, exe = env / "bin" / "python", env / "bin" / "berthjax"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], check=True,
                          capture_output=True, text=True).stdout.strip()
    import sysconfig

    outer = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (Path(site) / "outer-dependencies.pth").write_text("".join(p + "\n" for p in outer))
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], check=True, capture_output=True, cwd=tmp_path)

    work = tmp_path / "empty"
    work.mkdir()
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    run = lambda *argv: subprocess.run([str(exe), *argv], capture_output=True, text=True, cwd=work, env=environ)  # noqa: E731

    v = run("--version")
    assert v.returncode == 0 and v.stdout.startswith("berthjax "), v.stderr
    where = subprocess.run([str(py), "-c", "import berthjax, berthjax.tuning.dp; print(berthjax.__file__)"],
                           capture_output=True, text=True, cwd=work, env=environ)
    assert where.returncode == 0 and str(env) in where.stdout, where.stderr  # the installed copy, not the checkout

    p = run("plan", "port", "--out", "plan.json")
    assert p.returncode == 0, p.stderr
    assert json.loads((work / "plan.json").read_text())["length_m"] > 0

    # the README's main job, whole: plan on the shipped port, the mission with TA, outputs in ./out
    d = run("demo", "--no-animation", "--out-dir", "out")
    assert d.returncode == 0, d.stderr[-2000:]
    res = json.loads((work / "out" / "result.json").read_text())
    assert res["status"] == "berthed" and res["collided"] is False
    assert res["min_clearance_m"] > 0 and res["berth_position_error_m"] <= 0.5 and res["berth_heading_error_deg"] <= 0.5
    assert set(res["phase_times_s"]) == {"transit", "approach", "berth"}
    for f in ("mission.png", "berthing.png"):
        assert (work / "out" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "status" in d.stdout and "berthed" in d.stdout  # the summary table
