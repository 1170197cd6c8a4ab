"""The command line: turning circle calibration, JSON contract, one-line errors (exit 2)."""

import json
import os
import subprocess
import sys

import pytest

from berthjax.cli import main


@pytest.mark.parametrize("no_ta", [False, True])
def test_turning_circle_calibration(tmp_path, no_ta):
    """Seed §8.2.2: maximum yaw moment at 4 m/s, speed held → R ≈ 1500 m (±10 %)."""
    out = tmp_path / "r.json"
    argv = ["run", "turning-circle", "--out", str(out)] + (["--no-ta"] if no_ta else [])
    assert main(argv) == 0
    res = json.loads(out.read_text())
    assert 1350.0 <= res["turning_radius_m"] <= 1650.0
    assert res["thrust_allocation"] is (not no_ta)
    assert res["status"] == "completed"
    assert res["steady_speed_m_s"] == pytest.approx(4.0, abs=0.05)
    for key in ("collided", "min_clearance_m", "duration_s", "cross_track_rms_m", "berth_position_error_m", "time_to_berth_s"):
        assert key in res
    assert res["time_to_berth_s"] is None  # missing numbers are null, never a fake 0


def test_plot_is_written(tmp_path):
    png = tmp_path / "tc.png"
    assert main(["run", "turning-circle", "--out", str(tmp_path / "r.json"), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "no-such-scenario"], "unknown scenario"),
        (["run", "turning-circle", "--out", "/no/such/dir/r.json"], "does not exist"),
        (["run"], "scenario"),
        (["frobnicate"], "invalid choice"),
        (["run", "turning-circle", "--out", ""], "the path is empty"),
        (["run", "turning-circle", "--out", "newdir/"], "is a directory"),
        (["run", "turning-circle", "--out", "r.json", "--plot", "fig.txt"], "write it as .png"),
        (["run", "demo", "--animate", "a.png"], "write it as .gif"),
        (["plan", "port", "--out", "p.json", "--plot", "p.bmp"], "write it as .png"),
        (["tune", "dp", "--seed", "-1", "--out", "g.toml"], "--seed must be a whole number in 0"),
        (["tune", "dp", "--seed", str(2**70), "--out", "g.toml"], "--seed must be a whole number in 0"),
        (["montecarlo", "demo", "--samples", "2", "--seed", str(2**70)], "--seed must be a whole number in 0"),
        (["run", "turning-circle", "--out", "x.png", "--plot", "x.png"], "--plot 'x.png' is also --out"),
        (["demo", "--out", "x.png", "--plot", "x.png"], "is also the out output"),
        (["record", "zig-zag", "--out", "l.csv", "--truth-out", "l.csv", "--perturb", "0.1"], "is also --out"),
        (["tune", "vpm", "--checkpoint", ""], "--checkpoint: the path is empty"),
        (["tune", "dp", "--out", "g.json"], "name it .toml"),
        (["tune", "dp", "--batch", str(10**9)], "--batch must be from 1 to 1,024"),
        (["tune", "dp", "--steps", str(10**9)], "--steps must be from 1 to 100,000"),
        (["bench", "--repeats", str(10**9)], "--repeats must be from 1 to 100"),
        (["tune", "dp", "--estimator", "blend"], "apply to 'tune vpm' only"),
        (["tune", "vpm", "--estimator", "blend", "--batch", "1", "--pairs", "1"], "needs at least two samples"),
        (["tune", "vpm", "--estimator", "smoothed", "--sigma", "nan"], "--sigma nan: the smoothing scale"),
        (["tune", "vpm", "--pairs", "4"], "apply to --estimator smoothed or blend"),
        (["tune", "vpm", "--method", "random", "--estimator", "blend"], "apply to --method adam"),
        (["tune", "vpm", "--temperature", "0.5"], "--temperature applies to --estimator relaxed"),
        (["tune", "vpm", "--estimator", "relaxed", "--temperature", "nan"], "--temperature nan: the relaxation's temperature"),
        (["tune", "vpm", "--estimator", "relaxed", "--pairs", "2"], "perturbs nothing"),
        (["tune", "pathfollow", "--estimator", "relaxed"], "apply to 'tune vpm' only"),
        (["tune", "vpm", "--method", "cma", "--resume"], "a cma search is reproducible from its seed"),
        (["run", "bad\nname\nhere"], "unknown scenario 'bad\\nname\\nhere'"),
        (["run", "turning-circle", "--mpc-routes"], "is not a mission scenario file"),
    ],
)
def test_errors_are_one_line_exit_2(tmp_path, cli, argv, needle):
    rc, _, err = cli(argv, tmp_path)
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err
    assert os.listdir(tmp_path) == []  # nothing half-written


def test_no_command_prints_the_usage_and_the_commands_in_three_lines(tmp_path, cli):
    rc, out, err = cli([], tmp_path)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) <= 3 and "a command is required" in lines[-1] and "demo" in lines[-1] and out == ""


def test_the_version(cli, tmp_path):
    import berthjax

    rc, out, _ = cli(["--version"], tmp_path)
    assert rc == 0 and out.strip() == f"berthjax {berthjax.__version__}"


def test_the_entry_point_exits_2_with_one_line(tmp_path):
    """The real ``python -m berthjax.cli`` process (the other error tests call ``main`` in-process)."""
    proc = subprocess.run([sys.executable, "-m", "berthjax.cli", "run", "no-such-scenario"], capture_output=True, text=True,
                          cwd=tmp_path)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "unknown scenario" in lines[0], proc.stderr
    assert os.listdir(tmp_path) == []


def test_scenarios_lists_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "turning-circle" in out and "dp-step-100m-10deg" in out and "dp-step-100m-0deg" in out


def test_run_dp_step(tmp_path):
    out, png = tmp_path / "r.json", tmp_path / "dp.png"
    assert main(["run", "dp-step-100m-0deg", "--out", str(out), "--plot", str(png)]) == 0
    res = json.loads(out.read_text())
    assert res["status"] == "berthed" and res["turning_radius_m"] is None
    assert res["berth_position_error_m"] < 0.5 and res["max_heading_deviation_deg"] > 0
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, needle", [
    (["montecarlo", "encounters", "--samples", "4", "--gains", "g.toml"], "--gains does not apply"),
    (["montecarlo", "encounters", "--samples", "0"], "--samples must be from 1 to"),
    (["montecarlo", "encounters", "--samples", "4", "--no-ta"], "--no-ta does not apply"),
])
def test_encounter_montecarlo_errors(tmp_path, cli, argv, needle):
    rc, _, err = cli(argv, tmp_path)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0], err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("toml, needle", [
    ('name = "x"\n[start]\nnorth = 0.0\neast = 0.0\n[berth]\nnorth = 5e5\neast = 0.0\n', "open-water missions plan at most"),
    ('name = "x"\n[start]\nnorth = 0.0\neast = 0.0\n[berth]\nnorth = 1e39\neast = 0.0\n', "beyond float32"),
    ('name = "x"\nduration = 0.05\n', "shorter than one time step"),
])
def test_scenarios_out_of_bounds_are_refused_before_any_work(tmp_path, cli, toml, needle):
    (tmp_path / "s.toml").write_text(toml)
    rc, _, err = cli(["run", "s.toml", "--out", "r.json"], tmp_path)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_study_never_replaces_what_is_not_its_own(tmp_path, cli):
    (tmp_path / "mc-worst").mkdir()
    (tmp_path / "mc-worst" / "mine.txt").write_text("keep me")
    rc, _, err = cli(["montecarlo", "demo", "--samples", "2", "--out", "mc.json"], tmp_path)
    assert rc == 2 and "did not write" in err and (tmp_path / "mc-worst" / "mine.txt").read_text() == "keep me"
    (tmp_path / "mc-worst" / "mine.txt").unlink()
    (tmp_path / "mc_samples.csv").mkdir()
    rc, _, err = cli(["montecarlo", "demo", "--samples", "2", "--out", "mc.json"], tmp_path)
    assert rc == 2 and "is a directory" in err


def test_gains_by_shipped_name_and_bad_demo_duration(tmp_path, cli):
    from berthjax.scenario_file import resolve_gains
    from berthjax.shipped import gains_path

    assert resolve_gains("vpm_tuned") == gains_path("vpm_tuned")  # what the README's `--gains vpm_tuned` relies on
    rc, _, err = cli(["run", "demo", "--gains", "no_such_gains"], tmp_path)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "vpm_tuned" in err
    rc, _, err = cli(["demo", "--duration", "nan", "--out-dir", "o"], tmp_path)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--duration" in err and not (tmp_path / "o").exists()


def test_plan_does_not_import_jax_and_times_the_search_alone(tmp_path):
    """`berthjax plan` is numpy + OpenCV + numba: JAX is never imported; plan.json's runtime_s is
    the search alone, compile_s numba's one-off compile or cache load."""
    out = tmp_path / "plan.json"
    code = ("import sys; from berthjax.cli import main; rc = main(['plan', 'port', '--out', sys.argv[1]]); "
            "assert rc == 0; assert 'jax' not in sys.modules, sorted(m for m in sys.modules if m.startswith('jax'))[:3]")
    r = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["runtime_s"] > 0 and res["compile_s"] >= 0


@pytest.mark.parametrize("argv", [
    ["demo", "--out", "r.json", "--plot", "m.png", "--animate", "m.gif", "--no-ta", "--gains", "vpm_tuned", "--duration", "30", "-q"],
    ["run", "demo", "--out", "r.json", "--plot", "m.png", "--animate", "m.gif", "--no-ta", "--gains", "g.toml", "--duration", "30", "-q"],
    ["montecarlo", "demo", "--samples", "4", "--out", "mc.json", "--plot", "mc.png", "--no-ta", "--gains", "g.toml", "--seed", "1",
     "--duration", "30", "-q"],
    ["tune", "dp", "--seed", "1", "-q"],
    ["plan", "port", "--out", "p.json", "--plot", "p.png", "-q"],
    ["record", "zig-zag", "--out", "z.csv", "--seed", "1", "--duration", "60", "-q"],
    ["identify", "z.csv", "--out", "f.toml", "--plot", "f.png", "-q"],
])
def test_one_flag_vocabulary(argv):
    """--out, --plot, --animate, --no-ta, --gains, --seed, --duration, -q mean the same on every
    command they apply to (parsing only)."""
    from berthjax.cli import build_parser

    args = build_parser().parse_args(argv)
    assert args.quiet is True
    if "--out" in argv:
        assert args.out == argv[argv.index("--out") + 1]


@pytest.mark.slow
@pytest.mark.xdist_group("demo-20s")  # after the wheel's demo (its programs in the cache), with the GIF test
def test_demo_writes_where_its_flags_say(tmp_path, capsys):
    """demo --out/--plot beside --out-dir; -q prints nothing; no empty default folder is left."""
    out, plot = tmp_path / "r.json", tmp_path / "fig.png"
    rc = main(["demo", "--duration", "20", "--out", str(out), "--plot", str(plot), "--no-animation", "-q",
               "--out-dir", str(tmp_path / "unused")])
    assert rc == 1  # 20 s is a timeout, not a berth
    assert json.loads(out.read_text())["status"] == "timeout"
    assert plot.exists() and (tmp_path / "fig-berthing.png").exists()
    assert not (tmp_path / "unused").exists()
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_a_sway_step_scenario_file_reports_its_tolerance_and_sway_speed(tmp_path):
    """A DP sway step written as a scenario file: result.json says which berthing tolerance ended it
    and the largest sway speed within 5 m of the berth; a [mission] table tightens the tolerance to
    the DP target (0.1 m, 0.1°) and the mission then ends within it."""
    base = ('name = "sway"\nduration = 1500.0\nstart_phase = "berth"\n[start]\nnorth = 0.0\neast = 0.0\nheading_deg = 0.0\n'
            '[berth]\nnorth = 0.0\neast = 100.0\nheading_deg = 0.0\n')
    for extra, tol in (("", 0.5), ("[mission]\nberth_position = 0.1\nberth_heading = 0.0017453\n", 0.1)):
        f, out = tmp_path / "s.toml", tmp_path / "r.json"
        f.write_text(base + extra)
        assert main(["run", str(f), "--out", str(out), "-q"]) == 0
        r = json.loads(out.read_text())
        assert r["status"] == "berthed"
        assert r["berth_tolerance"]["position_m"] == pytest.approx(tol)
        assert r["berth_position_error_m"] <= tol
        assert r["max_lateral_speed_near_berth_m_s"] is not None and 0 < r["max_lateral_speed_near_berth_m_s"] <= 0.1


@pytest.mark.slow
@pytest.mark.xdist_group("demo-20s")
def test_mission_gif_is_wide_and_quick(tmp_path):
    """The mission GIF: 800 px wide, 120 frames, written by blitting in a few seconds (the issue's
    bound: 20 s), with a progress callback per frame."""
    import time

    from PIL import Image

    from berthjax import plotting
    from berthjax.runner import prepare, run_mission
    from berthjax.scenario_file import load_scenario, shipped_scenarios

    spec = load_scenario(shipped_scenarios()["demo"])
    spec.duration = 20.0  # the program `demo --duration 20` runs (test_demo_writes_where_its_flags_say)
    prep = prepare(spec)
    res = run_mission(prep)
    calls = []
    t0 = time.perf_counter()
    plotting.animate_mission(prep, res, str(tmp_path / "m.gif"), progress=lambda i, n: calls.append((i, n)))
    assert time.perf_counter() - t0 < 20.0
    im = Image.open(tmp_path / "m.gif")
    assert im.size[0] >= 800 and im.n_frames == 120
    assert calls[-1] == (120, 120)


def test_an_output_never_replaces_an_input(tmp_path, cli):
    (tmp_path / "s.toml").write_text('map = "port"\nduration = 60.0\n')
    rc, _, err = cli(["run", "s.toml", "--out", "s.toml"], tmp_path)
    assert rc == 2 and "--out 's.toml' is also the input" in err
    assert (tmp_path / "s.toml").read_text() == 'map = "port"\nduration = 60.0\n'


def test_plan_refuses_a_berth_on_land_as_run_does(tmp_path, cli):
    import shutil

    here = os.path.join(os.path.dirname(__file__), "..", "maps")
    shutil.copy(os.path.join(here, "port.png"), tmp_path)
    text = open(os.path.join(here, "port.toml")).read().replace("north = 3722.0\neast = 3300.0", "north = 4400.0\neast = 3300.0")
    (tmp_path / "m.toml").write_text(text)
    (tmp_path / "s.toml").write_text('map = "m.toml"\nduration = 60.0\n')
    rc_plan, _, err_plan = cli(["plan", "m.toml"], tmp_path)
    rc_run, _, err_run = cli(["run", "s.toml"], tmp_path)
    assert rc_plan == rc_run == 2
    assert "berth (4400, 3300) is on land" in err_plan and "berth (4400, 3300) is on land" in err_run


def test_outputs_are_written_together_or_not_at_all(tmp_path):
    from berthjax.cli.common import _text_writer, _write_together

    (tmp_path / "old.json").write_text("the user's earlier result")

    def broken_figure(tmp):
        raise RuntimeError("matplotlib fell over")

    with pytest.raises(RuntimeError):
        _write_together([(str(tmp_path / "old.json"), _text_writer("new")), (str(tmp_path / "fig.png"), broken_figure)],
                        [(str(tmp_path / "worst"), [("a.toml", "x")])])
    assert sorted(os.listdir(tmp_path)) == ["old.json"] and (tmp_path / "old.json").read_text() == "the user's earlier result"
    _write_together([(str(tmp_path / "old.json"), _text_writer("new"))], [(str(tmp_path / "worst"), [("a.toml", "x")])])
    assert (tmp_path / "old.json").read_text() == "new" and (tmp_path / "worst" / "a.toml").read_text() == "x"
