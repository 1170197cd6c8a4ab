"""The shape of the code: no import cycles, the core never imports upward (CLI, tuners, experiments),
no file over ~500 lines without the reason in its docstring, and the tuners score the loops that run."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _modules() -> dict[str, pathlib.Path]:
    mods = {}
    for folder, pkg in ((ROOT / "berthjax", "berthjax"), (ROOT / "tuning", "berthjax.tuning")):
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            mods[".".join([pkg, *parts])] = path
    return mods


def _imports(name: str, path: pathlib.Path, mods: dict) -> set[str]:
    """Every module of the package that ``name`` imports, at the top or inside a function."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            parent = base[: len(base) - node.level + 1] if node.level else []
            m = ".".join(parent + ([node.module] if node.module else [])) if node.level else (node.module or "")
            for a in node.names:
                out.add(f"{m}.{a.name}" if f"{m}.{a.name}" in mods else m)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m in mods and m != name}


def test_no_import_cycles_and_no_upward_imports():
    mods = _modules()
    graph = {n: _imports(n, p, mods) for n, p in mods.items()}
    upward = ("berthjax.cli", "berthjax.tuning")
    core = [n for n in graph if not n.startswith(upward) and n != "berthjax"]
    bad = sorted((n, d) for n in core for d in graph[n] if d.startswith(upward))
    assert not bad, f"the core imports the CLI or the tuners: {bad}"
    for p in mods.values():
        assert "experiments" not in {a.split(".")[0] for a in _imports_all(p)}, p

    # cycles among the non-package modules (a package's __init__ re-exporting its children is not one)
    seen, stack, cycles = set(), [], []

    def visit(n):
        if n in stack:
            cycles.append(stack[stack.index(n):] + [n])
            return
        if n in seen:
            return
        seen.add(n)
        stack.append(n)
        for d in graph[n]:
            if mods[d].name != "__init__.py":
                visit(d)
        stack.pop()

    for n in graph:
        visit(n)
    assert not cycles, f"import cycles: {cycles[:3]}"


def _imports_all(path: pathlib.Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_long_files_say_why():
    for path in [*ROOT.joinpath("berthjax").rglob("*.py"), *ROOT.joinpath("tuning").rglob("*.py")]:
        lines = path.read_text().splitlines()
        if len(lines) > 520:
            doc = ast.get_docstring(ast.parse(path.read_text())) or ""
            assert "Why one file" in doc, f"{path.relative_to(ROOT)} has {len(lines)} lines and no 'Why one file' in its docstring"


def _defined_functions(path: pathlib.Path) -> set[str]:
    return {n.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, (ast.FunctionDef, ast.ClassDef))}


def test_one_geometry_module_and_one_metrics_module():
    """Shapes and signed distances live in berthjax.geometry (the avoidance, every collision check and
    the re-planner measure there); a mission's reported metrics in berthjax.metrics (run and
    montecarlo finish the scan's reductions with the same expressions)."""
    mods = _modules()
    geometry = ("Circles", "Polygons", "circle_geometry", "polygon_geometry", "polygon_edges", "hull_circle_clearance",
                "hull_polygon_clearance", "point_segment_distance", "polygon_points_distance", "hull_perimeter_body")
    for name, path in mods.items():
        if name in ("berthjax.geometry", "berthjax.metrics"):
            continue
        defs = _defined_functions(path)
        assert not defs & set(geometry), f"{name} defines geometry of its own: {sorted(defs & set(geometry))}"
        assert not defs & {"final_metrics", "result_metrics"}, f"{name} computes mission metrics of its own"
    graph = {n: _imports(n, p, mods) for n, p in mods.items()}
    for user in ("berthjax.vpm", "berthjax.mission.step", "berthjax.avoidance", "berthjax.encounter", "berthjax.replan"):
        assert "berthjax.geometry" in graph[user], user
    for user in ("berthjax.runner", "berthjax.montecarlo"):
        assert "berthjax.metrics" in graph[user], user


def test_one_closed_loop():
    """The plant is stepped in one place: berthjax.simulate.closed_loop (its loop_step) is the only
    scan of controller → plant, used by the mission, the chapter-8 scenarios (control.run), the
    encounter simulator and the tuners; no other module imports the plant's step to loop over it.
    (Exceptions, by what they are: the plant bench times the bare step; sea trials hold thruster
    set-points over sub-steps, as a ship's log records them; multiple shooting integrates the hull
    between logged samples.)"""
    mods = _modules()
    allowed = {"berthjax.simulate", "berthjax.bench", "berthjax.sea_trials", "berthjax.shooting"}
    plant = {"step", "step_setpoints", "hull_rk4", "_hull_step"}
    for name, path in mods.items():
        if name in allowed:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").endswith("simulate"):
                assert not {a.name for a in node.names} & plant, f"{name} imports the plant step: loop through simulate.closed_loop"
    graph = {n: _imports(n, p, mods) for n, p in mods.items()}
    src = {n: p.read_text() for n, p in mods.items()}
    def scans(path):  # calls of lax.scan / jax.lax.scan in the code (not the docstrings)
        return [n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
                and n.func.attr == "scan" and ast.unparse(n.func.value).endswith("lax")]

    for user in ("berthjax.mission.scan", "berthjax.encounter", "berthjax.control"):
        assert "closed_loop(" in src[user] and not scans(mods[user]), user
    assert scans(mods["berthjax.simulate"])
    for user in ("berthjax.tuning.vpm", "berthjax.tuning.dp", "berthjax.tuning.pathfollow"):
        assert graph[user] & {"berthjax.mission", "berthjax.mission.scan", "berthjax.control", "berthjax.scenarios"}, user


@pytest.mark.slow
def test_the_pathfollow_tuner_scores_the_loop_run_flies():
    """tune pathfollow's Σe² on pf-straight is the one `berthjax run pf-straight` reports (same
    controller, same closed loop; float32 sum in the scan vs float64 over the record)."""
    from berthjax.guidance import LOSParams
    from berthjax.low_level import LowLevelGains
    from berthjax.scenarios import run_scenario
    from berthjax.simulate import Ship
    from berthjax.tuning.pathfollow import pf_sum_e2, thesis_cases

    ship = Ship.default()
    case = thesis_cases()[0]
    assert case.name == "pf-straight"
    s, _ = pf_sum_e2(LOSParams.thesis(ship), ship, LowLevelGains.thesis(ship), case.path, case.x0, case.n_steps)
    assert float(s) == pytest.approx(run_scenario("pf-straight")["sum_e2"], rel=1e-4)


def test_the_dp_tuner_flies_the_dp_step_built_in():
    """tune dp's rollout and `berthjax run dp-step-*` are the same controller (dp_tracking) through the
    same loop (berthjax.control.run)."""
    import jax.numpy as jnp
    import numpy as np

    from berthjax.dp import DPGains
    from berthjax.environment import Environment
    from berthjax.reference_model import RefModelParams
    from berthjax.scenarios import dp_step
    from berthjax.simulate import Ship
    from berthjax.tuning.dp import dp_rollout

    ship, g, r = Ship.default(), DPGains.thesis_with_ta(), RefModelParams.thesis()
    target = jnp.array([0.0, 100.0, np.radians(10.0)], jnp.float32)
    # wind_ff=None: the built-in has no wind feed-forward (the tuner's default, 1, is the mission's BERTH law)
    eta, _, _ = dp_rollout(ship, g, r, target, Environment.calm(), 3000, wind_ff=None, checkpoint=False)
    res = dp_step(ship, gains=g, ref_params=r, duration=300.0)
    # to float32 rounding: dt is a constant in the tuner's program and an argument in the built-in's
    np.testing.assert_allclose(np.asarray(eta), np.asarray(res["trajectory"]["eta"], np.float32), rtol=1e-5, atol=1e-6)
