"""Scenario files and gains files: the TOML contract, and one-line errors (exit status 2) for bad input."""

import json
import os
import textwrap

import pytest

from berthjax.cli import main
from berthjax.mission import MissionGains
from berthjax.runner import prepare
from berthjax.scenario_file import ScenarioError, gains_to_toml, load_gains, load_scenario, shipped_scenarios, spec_to_toml
from berthjax.simulate import Ship

ISSUE_EXAMPLE = """
map = "port"
duration = 5400.0
dt = 0.1
thrust_allocation = true
start_phase = "transit"
[start]
north = 500.0
east = 800.0
heading_deg = 45.0
speed = 4.0
[berth]
north = 3722.0
east = 3300.0
heading_deg = 90.0
[[obstacles]]
shape = "circle"
north = 2000.0
east = 2600.0
radius = 60.0
[[obstacles]]
shape = "polygon"
points = [[1200.0, 1500.0], [1200.0, 1600.0], [1300.0, 1600.0]]
[environment]
current_speed = 0.2
current_towards_deg = 45.0
wind_speed = 8.0
wind_from_deg = 200.0
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return str(p)


def test_the_contract_keys_load_and_prepare(tmp_path):
    spec = load_scenario(write(tmp_path, ISSUE_EXAMPLE))
    assert spec.duration == 5400.0 and spec.thrust_allocation and spec.start_phase == "transit"
    assert spec.circles == [(2000.0, 2600.0, 60.0)] and len(spec.polygons) == 1
    assert spec.environment["wind_from_deg"] == 200.0
    prep = prepare(spec)
    assert prep.plan_points.shape[1] == 2 and prep.berth_gap > 0
    assert bool(prep.world.circles.mask[0]) and not bool(prep.world.circles.mask[1])


def test_shipped_scenarios_load():
    names = shipped_scenarios()
    assert "demo" in names and "rijeka-x10" in names
    for path in names.values():
        load_scenario(path)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("colour = 'red'\n", "unknown key 'colour'"),
        ("[start]\nnorth = 1.0\neast = 2.0\nsped = 3.0\n", "start.sped"),
        ("[[obstacles]]\nshape = 'circle'\nnorth = 1.0\neast = 1.0\nradius = 5.0\nheight = 2.0\n", "obstacles[0].height"),
        ("[[obstacles]]\nshape = 'square'\n", "obstacles[0].shape"),
        ("[environment]\nwind_knots = 3.0\n", "environment.wind_knots"),
        ("duration = 'long'\n", "'duration' must be a number"),
        ("duration = nan\n", "'duration' must be finite"),
        ("thrust_allocation = 1\n", "'thrust_allocation' must be true or false"),
        ("allocation = 'greedy'\n", "'allocation' must be one of 'scale', 'redistribute'"),
        ("start_phase = 'dock'\n", "'start_phase'"),
        ("[start]\nnorth = 1.0\neast = 2.0\nspeed = -1.0\n", "'start.speed' must be >= 0"),
        ("[environment]\ncurrent_speed = inf\n", "environment.current_speed"),
        ("[mission]\ncruise_speed = 0.0\n", "mission.cruise_speed"),
        ("[mission]\nwarp = 1.0\n", "mission.warp"),
        ("[mission]\nguidance_every = 3\n", "'mission.guidance_every' must be a whole number of steps >= 1 that divides 1000"),
        ("[mission]\nguidance_every = 10.0\n", "'mission.guidance_every'"),
        ("[mission]\nguidance_every = 0\n", "'mission.guidance_every'"),
        ("dt = 2.0\n", "'dt' must be <= 1 s"),
        ("duration = [1\n", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key(tmp_path, text, needle):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    assert needle in str(e.value) and path in str(e.value)


def test_allocation_key_reads_writes_and_builds_the_ship(tmp_path):
    from berthjax.scenario_file import spec_to_toml

    spec = load_scenario(write(tmp_path, 'allocation = "redistribute"\n' + SHORT))
    assert spec.allocation == "redistribute" and spec.build_ship().allocation == "redistribute"
    again = load_scenario(spec_to_toml(spec))
    assert again.allocation == "redistribute"
    plain = load_scenario(write(tmp_path, SHORT))
    assert plain.build_ship().allocation == "scale" and "allocation =" not in spec_to_toml(plain).replace("thrust_allocation", "")


def test_guidance_every_reads_writes_and_reaches_the_mission(tmp_path):
    spec = load_scenario(write(tmp_path, SHORT + "[mission]\nguidance_every = 10\ncruise_speed = 3.0\n"))
    assert spec.mission == {"guidance_every": 10, "cruise_speed": 3.0}
    again = load_scenario(write(tmp_path, spec_to_toml(spec), name="again.toml"))
    assert again.mission == spec.mission and isinstance(again.mission["guidance_every"], int)
    prep = prepare(spec)
    assert prep.params.guidance_every == 10 and float(prep.params.cruise_speed) == 3.0


def test_missing_file():
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario("/no/such/scenario.toml")


@pytest.mark.parametrize(
    "extra, needle",
    [
        ("[start]\nnorth = 4200.0\neast = 2500.0\n", "on land"),
        ("[berth]\nnorth = 3735.0\neast = 3300.0\nheading_deg = 90.0\n", "overlaps land"),
        ("[start]\nnorth = 90000.0\neast = 2500.0\n", "outside the map"),
        ("[[obstacles]]\nshape = 'circle'\nnorth = 500.0\neast = 800.0\nradius = 50.0\n", r"overlaps the circular obstacle at \(500, 800\)"),
    ],
)
def test_impossible_poses_are_caught_when_preparing(tmp_path, extra, needle):
    spec = load_scenario(write(tmp_path, "map = 'port'\n" + extra))
    with pytest.raises(ScenarioError, match=needle):
        prepare(spec)


def test_gains_file_round_trip_and_errors(tmp_path):
    ship = Ship.default()
    g = MissionGains.default(ship)
    text = gains_to_toml(g.replace(dp=g.dp.replace(Kp=g.dp.Kp * 2.0)), comment="test")
    p = tmp_path / "g.toml"
    p.write_text(text)
    g2 = load_gains(str(p), g)
    assert float(g2.dp.Kp[0]) == pytest.approx(2.0 * float(g.dp.Kp[0]), rel=1e-6)
    assert float(g2.vpm.fov) == pytest.approx(float(g.vpm.fov), rel=1e-6)
    bad = tmp_path / "bad.toml"
    bad.write_text("[dp]\nKp = [1.0, 2.0]\n")
    with pytest.raises(ScenarioError, match="dp.Kp"):
        load_gains(str(bad), g)
    bad.write_text("[pid]\nKp = 1.0\n")
    with pytest.raises(ScenarioError, match="unknown key 'pid'"):
        load_gains(str(bad), g)
    bad.write_text("[vpm]\nA_o = -5.0\n")
    with pytest.raises(ScenarioError, match="vpm.A_o"):
        load_gains(str(bad), g)


SHORT = """
name = "short"
duration = 120.0
start_phase = "berth"
[start]
north = 0.0
east = 0.0
[berth]
north = 0.0
east = 20.0
[[obstacles]]
shape = "circle"
north = 400.0
east = 0.0
radius = 30.0
"""


@pytest.mark.slow
def test_cli_runs_a_scenario_file_with_all_outputs(tmp_path):
    scen = write(tmp_path, SHORT)
    out, png, gif = tmp_path / "r.json", tmp_path / "m.png", tmp_path / "a.gif"
    rc = main(["run", scen, "--out", str(out), "--plot", str(png), "--animate", str(gif)])
    assert rc == 0
    res = json.loads(out.read_text())
    for key in ("status", "collided", "min_clearance_m", "duration_s", "cross_track_rms_m", "cross_track_max_m",
                "max_heading_deviation_deg", "berth_position_error_m", "berth_heading_error_deg", "time_to_berth_s",
                "turning_radius_m", "phase_times_s", "path_length_m"):
        assert key in res, key
    assert res["status"] in ("berthed", "timeout") and res["collided"] is False and res["turning_radius_m"] is None
    assert res["cross_track_rms_m"] is None  # it never followed a path: null, not 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and gif.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize(
    "body, extra, needle",
    [
        ("colour = 'red'\n", [], "unknown key 'colour'"),
        ("map = 'port'\n[start]\nnorth = 4200.0\neast = 2500.0\n", [], "on land"),
        ("map = 'no-such-harbour'\n", [], "no map file"),
        ("duration = nan\n", [], "must be finite"),
        (SHORT, ["--gains", "/no/such/gains.toml"], "gains file not found"),
    ],
)
def test_cli_bad_scenarios_exit_2_with_one_line_and_no_output(tmp_path, cli, body, extra, needle):
    scen = write(tmp_path, body, name="bad.toml")
    outdir = tmp_path / "out"
    outdir.mkdir()
    rc, _, err = cli(["run", scen, "--out", outdir / "r.json", "--plot", outdir / "p.png", *extra], tmp_path)
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err
    assert os.listdir(outdir) == []


def test_scenarios_lists_mission_files(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "demo" in out and "rijeka-x10" in out


def test_a_scenario_from_a_file_a_toml_string_or_a_dict_is_the_same():
    import dataclasses
    import tomllib

    path = shipped_scenarios()["demo-ferry"]
    text = open(path).read()
    a, b, c = load_scenario(path), load_scenario(text), load_scenario(tomllib.loads(text))
    strip = lambda s: {k: v for k, v in dataclasses.asdict(s).items() if k != "path"}  # noqa: E731
    assert strip(a) == strip(b) == strip(c)
    assert strip(load_scenario(spec_to_toml(a))) == strip(a)  # dump → load round-trips, [ship] included
    with pytest.raises(ScenarioError, match="<toml string>: not valid TOML"):
        load_scenario("name = = 3\n")
    with pytest.raises(ScenarioError, match=r"unknown key 'a\\nb'"):
        load_scenario({"a\nb": 1})


def test_tables_are_typed_and_validated_however_they_are_made():
    """[start], [berth], [start_offset], [[traffic]], [environment], [model], [mission], [planner] and
    [montecarlo] are typed tables (berthjax.scenario_tables): the
    given keys as a read-only mapping, typed attributes, and the file reader's checks whether they
    come from a file or are assigned from Python; every shipped scenario dumps and reads back equal."""
    import dataclasses

    from berthjax.mission import MissionParams
    from berthjax.scenario_tables import EnvironmentTable, MissionTable, ModelTable, PlannerTable

    spec = load_scenario(SHORT + "[environment]\nwind_speed = 5\nwind_from_deg = 30.0\n[model]\nmass = 1.1\n"
                         "[mission]\ncruise_speed = 3.0\n[planner]\nturn_penalty = 2.0\n")
    env = spec.environment
    assert isinstance(env, EnvironmentTable) and env.wind_speed == 5.0 and env.current_speed is None
    assert dict(env) == {"wind_speed": 5.0, "wind_from_deg": 30.0} and "current_speed" not in env
    assert isinstance(spec.model, ModelTable) and spec.model.factors() == (1.1, 1.0, 1.0, 1.0)
    assert isinstance(spec.planner, PlannerTable) and dict(spec.planner) == {"turn_penalty": 2.0}
    p = spec.mission.apply(MissionParams.for_ship(Ship.default()))
    assert isinstance(spec.mission, MissionTable) and float(p.cruise_speed) == 3.0
    with pytest.raises(TypeError):
        env["wind_speed"] = 1.0  # read-only
    # a plain dict assigned from Python (replace, attribute) becomes the table, with the same checks
    s2 = dataclasses.replace(spec, environment={"current_speed": 0.2})
    assert isinstance(s2.environment, EnvironmentTable) and s2.environment.current_speed == 0.2
    for name, bad, needle in (("model", {"mass": -1.0}, "'model.mass' must be > 0"), ("environment", {"wind": 3.0}, "environment.wind"),
                              ("mission", {"guidance_every": 7}, "guidance_every"), ("environment", {"wind_speed": float("nan")}, "finite")):
        with pytest.raises(ScenarioError, match=needle):
            setattr(spec, name, bad)
    # the poses, the traffic and the Monte-Carlo table too
    from berthjax.scenario_tables import BerthTable, MonteCarloTable, StartOffsetTable, StartTable, TrafficShip

    assert isinstance(spec.start, StartTable) and spec.start.north is not None and isinstance(spec.berth, BerthTable)
    s3 = dataclasses.replace(spec, start_offset={"north": 5.0}, traffic=[{"north": 1e3, "east": 0.0, "course_deg": 180.0, "speed": 3.0}],
                             montecarlo={"wind_speed": [0.0, 8.0]})
    assert isinstance(s3.start_offset, StartOffsetTable) and s3.start_offset.north == 5.0 and s3.start_offset.speed is None
    (t,) = s3.traffic
    assert isinstance(t, TrafficShip) and (t.length, t.beam) == (200.0, 30.0) and t["course_deg"] == 180.0  # hull defaults filled in
    assert isinstance(s3.montecarlo, MonteCarloTable) and s3.montecarlo["wind_speed"] == [0.0, 8.0]
    assert dataclasses.replace(spec, berth=None).berth is None  # None: the map's berth
    for name, bad, needle in (("start", {"north": 1.0}, r"\[start\] needs 'east'"), ("start_offset", {"roll": 1.0}, "start_offset.roll"),
                              ("traffic", [{"north": 0.0, "east": 0.0, "course_deg": 0.0, "speed": -1.0}], "traffic\\[0\\].speed"),
                              ("traffic", [{"north": 0.0}] * 17, "at most 16"), ("montecarlo", {"samples": 3}, "montecarlo.samples"),
                              ("berth", {"north": 0.0, "east": float("inf")}, "finite")):
        with pytest.raises(ScenarioError, match=needle):
            setattr(spec, name, bad)
    for name, path in shipped_scenarios().items():
        a = load_scenario(path)
        b = load_scenario(spec_to_toml(a))
        assert all(getattr(a, f.name) == getattr(b, f.name) for f in dataclasses.fields(a) if f.name != "path"), name


def test_avoidance_key_reads_writes_and_reaches_the_gains():
    spec = load_scenario('avoidance = "thesis"\n' + SHORT)
    assert spec.avoidance == "thesis" and load_scenario(spec_to_toml(spec)).avoidance == "thesis"
    assert prepare(spec).gains.avoidance == "thesis"
    plain = load_scenario(SHORT)
    assert plain.avoidance == "harbour" and "avoidance" not in spec_to_toml(plain)
    with pytest.raises(ScenarioError, match="'avoidance' must be one of 'harbour', 'thesis'"):
        load_scenario('avoidance = "greedy"\n' + SHORT)
