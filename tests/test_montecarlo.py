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
