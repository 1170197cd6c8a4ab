"""Monte-Carlo studies: sampling, the [montecarlo] contract, and bit-identity across chunk sizes,
device counts and a replayed worst case."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from berthjax.montecarlo import MonteCarloSpec, run_montecarlo, sample_spec, summarise
from berthjax.runner import prepare, run_mission
from berthjax.scenario_file import ScenarioError, load_scenario, spec_to_toml

SCENARIO = """
name = "mc-test"
duration = 20.0
start_phase = "berth"
[start]
north = 0.0
east = 0.0
heading_deg = 10.0
[berth]
north = 0.0
east = 100.0
heading_deg = 0.0
[[obstacles]]
shape = "circle"
north = 700.0
east = 60.0
radius = 50.0
[montecarlo]
wind_speed = [2.0, 8.0]
current_speed = 0.2
mass = 0.1
obstacle_jitter_std = 40.0
"""

TIMING_KEYS = {"runtime_s", "vessel_steps_per_s", "devices", "chunk", "device_kind"}


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    p = tmp_path_factory.mktemp("mc") / "mc.toml"
    p.write_text(SCENARIO)
    return str(p)


def test_samples_are_deterministic_and_inside_their_distributions(scenario):
    spec = load_scenario(scenario)
    mc = MonteCarloSpec.from_table(spec.montecarlo)
    a = [sample_spec(spec, mc, 7, i, (0, 0), (0, 100), 294.0) for i in range(50)]
    b = [sample_spec(spec, mc, 7, i, (0, 0), (0, 100), 294.0) for i in (3, 11)]
    assert spec_to_toml(a[3]) == spec_to_toml(b[0]) and spec_to_toml(a[11]) == spec_to_toml(b[1])
    assert spec_to_toml(sample_spec(spec, mc, 8, 3, (0, 0), (0, 100), 294.0)) != spec_to_toml(a[3])
    w = np.array([s.environment["wind_speed"] for s in a])
    assert w.min() >= 2.0 and w.max() <= 8.0 and w.std() > 1.0
    assert all(s.environment["current_speed"] == 0.2 for s in a)
    m = np.array([s.model["mass"] for s in a])
    assert m.min() >= 0.9 and m.max() <= 1.1
    assert all(s.model["damping"] != 1.0 for s in a)  # default ±20 % applies to keys not in the table
    for s in a:  # jittered obstacles never onto the start or the berth
        n, e, r = s.circles[0]
        assert np.hypot(n, e) > r + 147.0 and np.hypot(n, e - 100.0) > r + 147.0


def test_sample_written_as_scenario_file_reads_back_exactly(scenario, tmp_path):
    spec = load_scenario(scenario)
    s = sample_spec(spec, MonteCarloSpec.from_table(spec.montecarlo), 1, 4, (0, 0), (0, 100), 294.0, block=32)
    p = tmp_path / "s.toml"
    p.write_text(spec_to_toml(s, comment="replay me"))
    back = load_scenario(str(p))
    assert back.block == 32
    for field in ("environment", "model", "start_offset", "circles", "start", "berth", "duration", "start_phase"):
        assert getattr(back, field) == getattr(s, field), field


@pytest.mark.parametrize("table, needle", [
    ("[montecarlo]\nwind_sped = 3.0\n", "montecarlo.wind_sped"),
    ("[montecarlo]\nwind_speed = [5.0, 1.0]\n", "hi < lo"),
    ("[montecarlo]\nmass = 1.5\n", "relative half-width"),
    ("[montecarlo]\ncurrent_speed = [-1.0, 1.0]\n", ">= 0"),
    ("[model]\nmass = 0.0\n", "model.mass"),
    ("[environment]\ngust_phases_deg = [1.0, 2.0]\n", "gust_phases_deg"),
    ("[start_offset]\nnorht = 1.0\n", "start_offset.norht"),
])
def test_bad_tables_are_one_line_errors(tmp_path, table, needle):
    p = tmp_path / "bad.toml"
    p.write_text('start_phase = "berth"\n[start]\nnorth = 0.0\neast = 0.0\n[berth]\nnorth = 0.0\neast = 100.0\n' + table)
    with pytest.raises(ScenarioError, match=needle.replace("[", r"\[")) as e:
        load_scenario(str(p))
    assert "\n" not in str(e.value)


@pytest.mark.slow
def test_same_seed_same_result_for_any_chunk_and_device_count_and_worst_case_replays(scenario, tmp_path):
    """One CPU device with chunks of 8 in this process, two host devices with chunks of 4 in a
    subprocess (the CLI): every field of mc.json but the timings is equal; the worst case written
    out as a scenario file replays (berthjax's single-mission path) to the same bits."""
    spec = load_scenario(scenario)
    prep = prepare(spec)
    mc = MonteCarloSpec.from_table(spec.montecarlo)
    res = run_montecarlo(prep, mc, samples=9, seed=5, chunk=8)
    here = summarise(res, mc, spec, ideal=False)
    out = tmp_path / "mc.json"
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", BERTHJAX_CACHE_DIR="none")
    cmd = [sys.executable, "-m", "berthjax.cli", "montecarlo", scenario, "--samples", "9", "--seed", "5", "--chunk", "4",
           "--block", "8", "--worst", "2", "--out", str(out)]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stderr
    there = json.loads(out.read_text())
    assert there["devices"] == 2 and there["chunk"] == 4 and there["block"] == 8
    here = json.loads(json.dumps(here))
    for k in set(here) - TIMING_KEYS:
        assert here[k] == there[k], k
    assert (tmp_path / "mc_samples.csv").read_text().count("\n") == 10
    worst = there["worst_cases"][0]
    rep = run_mission(prepare(load_scenario(str(tmp_path / worst["file"]))), record=False)
    for k in ("status", "berth_position_error_m", "berth_heading_error_deg", "max_heading_deviation_deg", "min_clearance_m"):
        assert rep[k] == worst[k], k
    i = worst["sample"]
    assert rep["berth_position_error_m"] == res.metrics["berth_position_error_m"][i]


@pytest.mark.parametrize("argv, needle", [
    (["montecarlo", "pf-circle", "--samples", "4"], "built-in"),
    (["montecarlo", "demo", "--samples", "0"], "--samples"),
    (["montecarlo", "demo", "--samples", "4", "--seed", "-1"], "--seed"),
    (["montecarlo", "demo", "--samples", "4", "--chunk", "0"], "--chunk"),
    (["montecarlo", "demo", "--samples", "4", "--out", "/no/such/dir/mc.json"], "does not exist"),
    (["montecarlo", "no-such.toml", "--samples", "4"], "not found"),
    (["montecarlo", "demo", "--samples", "4", "--guidance-every", "7"], "--guidance-every"),
    (["montecarlo", "demo", "--samples", "4", "--random-obstacles", "9"], "--random-obstacles"),
    (["montecarlo", "demo", "--samples", "4", "--random-polygons", "nan"], "--random-polygons"),
    (["montecarlo", "encounters", "--samples", "4", "--random-polygons", "0.5"], "does not apply"),
    (["montecarlo", "demo", "--samples", "4", "--devices", "1000"], "--devices must be from 1 to"),
    (["montecarlo", "encounters", "--samples", "1000000000"], "--samples must be from 1 to 10,000,000"),
    (["montecarlo", "demo", "--samples", "1000000000"], "--samples must be from 1 to"),
])
def test_cli_errors_are_one_line_exit_2(capsys, argv, needle):
    from berthjax.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_cli_bad_montecarlo_table_is_one_line(tmp_path, capsys):
    from berthjax.cli import main

    p = tmp_path / "bad.toml"
    p.write_text(SCENARIO.replace("mass = 0.1", "mas = 0.1"))
    assert main(["montecarlo", str(p), "--samples", "4", "--out", str(tmp_path / "mc.json")]) == 2
    err = capsys.readouterr().err
    assert "montecarlo.mas" in err and err.count("\n") == 1
    assert not (tmp_path / "mc.json").exists()


def test_cli_random_obstacles_need_a_harbour_transit(scenario, tmp_path, capsys):
    from berthjax.cli import main

    assert main(["montecarlo", scenario, "--samples", "2", "--random-obstacles", "2", "--out", str(tmp_path / "mc.json")]) == 2
    err = capsys.readouterr().err
    assert "random obstacles need a harbour mission" in err and err.count("\n") == 1
    assert not (tmp_path / "mc.json").exists()


def test_random_obstacle_fields_are_part_of_the_sample_and_replay():
    """``random_obstacles`` = N adds 1..N circles near the route to each sample, from the sample's
    own generator: the same sample draws the same field, and every other draw is that of a study
    without fields."""
    from dataclasses import replace

    from berthjax.montecarlo import field_source

    from berthjax.scenario_file import shipped_scenarios

    spec = load_scenario(shipped_scenarios()["demo"])
    prep = prepare(spec)
    mc = replace(MonteCarloSpec.from_table(spec.montecarlo), random_obstacles=3)
    src = field_source(prep, mc)
    args = ((0, 0), (0, 100), 294.0)
    a = [sample_spec(spec, mc, 5, i, *args, fields=src) for i in range(12)]
    again = sample_spec(spec, mc, 5, 7, *args, fields=src)
    assert spec_to_toml(again) == spec_to_toml(a[7])
    plain = [sample_spec(spec, replace(mc, random_obstacles=0), 5, i, *args, fields=src) for i in range(12)]
    n0 = len(spec.circles)
    route = prep.plan_points
    counts = set()
    for s, p in zip(a, plain):
        assert s.environment == p.environment and s.model == p.model and s.circles[:n0] == p.circles
        extra = s.circles[n0:]
        counts.add(len(extra))
        for n, e, r in extra:
            assert 20.0 <= r <= 80.0 and np.min(np.hypot(route[:, 0] - n, route[:, 1] - e)) <= 120.0 * np.sqrt(2) + 1.0
    assert counts <= {1, 2, 3} and len(counts) >= 2


def test_random_polygons_are_drawn_and_every_sample_has_the_same_obstacle_slots():
    """``random_polygons`` = F makes that fraction of the random obstacles convex polygons; the world
    of every sample (and of a worst case written out, which keeps the key) has polygon slots whether
    or not the sample drew one, so all run one program; too many for the slots is refused up front."""
    from dataclasses import replace

    from berthjax.montecarlo import field_source
    from berthjax.runner import mission_values
    from berthjax.scenario_file import shipped_scenarios

    spec = load_scenario(shipped_scenarios()["demo"])
    spec.montecarlo = dict(spec.montecarlo, random_polygons=0.5)
    prep = prepare(spec)
    assert prep.world.polygons.mask.shape[-1] > 0 and not np.any(np.asarray(prep.world.polygons.mask))
    mc = replace(MonteCarloSpec.from_table(spec.montecarlo), random_obstacles=3)
    src = field_source(prep, mc)
    args = ((0, 0), (0, 100), 294.0)
    samples = [sample_spec(spec, mc, 5, i, *args, fields=src) for i in range(16)]
    n_poly = [len(s.polygons) for s in samples]
    assert min(n_poly) == 0 and max(n_poly) >= 1 and all(1 <= len(s.circles) - len(spec.circles) + len(s.polygons) <= 3 for s in samples)
    shapes = {tuple((k, np.shape(v)) for k, v in sorted(mission_values(s, prep.start_pose).items())) for s in samples}
    assert len(shapes) == 1  # with and without polygons: the same slots
    replay = load_scenario(spec_to_toml(next(s for s in samples if not s.polygons)))
    assert prepare(replay).world.polygons.mask.shape == prep.world.polygons.mask.shape
    with pytest.raises(ValueError, match="polygon slots"):
        field_source(prep, replace(mc, random_obstacles=5))
    bad = SCENARIO.replace("mass = 0.1", "mass = 0.1\nrandom_polygons = 1.5")
    with pytest.raises(ScenarioError, match="random_polygons"):
        load_scenario(bad)


def test_summary_judges_stops_against_passability():
    from berthjax import mission as M
    from berthjax.montecarlo import MonteCarloResult, worst_samples

    st = np.array([M.BERTHED, M.STOPPED, M.STOPPED, M.COLLIDED, M.BERTHED])
    ok = np.array([True, True, False, True, True])
    res = MonteCarloResult(seed=0, samples=5, chunk=5, devices=1, block=5, status=st,
                           metrics={"min_clearance_m": np.array([50.0, 40.0, 30.0, -0.1, 60.0]),
                                    "max_heading_deviation_deg": np.array([1.0, np.nan, np.nan, np.nan, 2.0])},
                           params={}, steps=np.ones(5, int), runtime_s=1.0, tracks={}, track_dt=1.0, passable=ok,
                           stop_reasons=["", "passage blocked by obstacle 2", "passage blocked by obstacle 1", "", ""])
    from berthjax.montecarlo import _obstacle_summary

    s = _obstacle_summary(res)
    assert s["passable"] == 4 and s["berthed_among_passable"] == 2 and s["berthed_among_passable_rate"] == 0.5
    assert s["stopped_among_impassable"] == 1 and s["impassable"] == 1 and s["stop_reasons"] == {"passage blocked": 2}
    # the collision first, then the stop that missed a passage, then the right stop, then the berthed
    assert worst_samples(res, 5)[:3] == [3, 1, 2]


@pytest.mark.slow
def test_a_killed_study_resumes_from_its_journal_to_the_same_results(tmp_path):
    """A study interrupted after its first chunk (Ctrl-C) resumes from its journal: the chunk
    already done is read back, not run again, and every per-sample result equals one
    uninterrupted run's; a journal of another study is refused in one line."""
    from berthjax.mc_journal import JournalError
    from berthjax.montecarlo import MonteCarloSpec, run_montecarlo
    from berthjax.runner import prepare
    from berthjax.scenario_file import load_scenario

    spec = load_scenario('map = "port"\nduration = 20.0\nstart_phase = "berth"\n[start]\nnorth = 3640.0\neast = 3300.0\nheading_deg = 90.0\n')
    prep, mc = prepare(spec), MonteCarloSpec.from_table(spec.montecarlo)
    journal = str(tmp_path / "mc.journal.jsonl")
    chunks_run = []

    def kill_at_the_second_chunk(p):
        chunks_run.append(p["chunk_start"])
        if p["chunk_start"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(prep, mc, 4, seed=5, chunk=2, block=2, journal=journal, progress=kill_at_the_second_chunk)
    assert len(open(journal).read().splitlines()) == 2  # the header and the first chunk
    chunks_run.clear()
    resumed = run_montecarlo(prep, mc, 4, seed=5, chunk=2, block=2, journal=journal, resume=True,
                             progress=lambda p: chunks_run.append(p["chunk_start"]))
    assert set(chunks_run) == {2}  # the first chunk came from the journal
    whole = run_montecarlo(prep, mc, 4, seed=5, chunk=2, block=2)
    assert resumed.status.tolist() == whole.status.tolist() and resumed.steps.tolist() == whole.steps.tolist()
    for k in whole.metrics:
        np.testing.assert_array_equal(resumed.metrics[k], whole.metrics[k], err_msg=k)
    for k in whole.params:
        np.testing.assert_array_equal(resumed.params[k], whole.params[k], err_msg=k)
    assert sorted(resumed.tracks) == sorted(whole.tracks)
    for i in whole.tracks:
        np.testing.assert_array_equal(resumed.tracks[i], whole.tracks[i])
    with pytest.raises(JournalError, match="written by another study"):
        run_montecarlo(prep, mc, 4, seed=6, chunk=2, block=2, journal=journal, resume=True)


def test_a_journal_is_never_overwritten_unasked(tmp_path, cli):
    (tmp_path / "mc.journal.jsonl").write_text("{}\n")
    rc, _, err = cli(["montecarlo", "demo", "--samples", "2", "--out", "mc.json"], tmp_path)
    assert rc == 2 and "is the journal of an interrupted study: --resume to finish it" in err
    rc, _, err = cli(["montecarlo", "demo", "--samples", "2", "--out", "other.json", "--resume"], tmp_path)
    assert rc == 2 and "--resume: no journal 'other.journal.jsonl'" in err
    rc, _, err = cli(["montecarlo", "demo", "--samples", "2", "--out", "mc.json", "--resume"], tmp_path)
    assert rc == 2 and "not a berthjax Monte-Carlo journal" in err and len(err.strip().splitlines()) == 1
    assert sorted(os.listdir(tmp_path)) == ["mc.journal.jsonl"]
