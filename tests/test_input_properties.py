"""Property-based checks (hypothesis) of the map-file and command-line contracts, as a careless or
hurried user meets them: any map file is read or refused in one MapError line naming the file;
any out-of-domain flag value — zero, negative, NaN, infinite, beyond float32 or int64, sizes that
would allocate terabytes, empty or impossible output paths, newlines — ends with exit status 2,
one line on stderr, no traceback and no file written, before any simulation starts.  (The
scenario and gains contracts: tests/test_scenario_properties.py.)"""

import math
import os
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from berthjax.bounds import RESOLUTION_RANGE
from berthjax.maps import MapError, load_map
from berthjax.scenario_file import _toml_value

HERE = os.path.dirname(os.path.abspath(__file__))
PORT_PNG = os.path.join(HERE, "..", "maps", "port.png")

NUMBERS = st.one_of(st.integers(min_value=-10**40, max_value=10**40), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -1.0, 1e-9, 1e6, 1e12, 1e39, 5.0, 500.0, 3700.0, 2**63, -(10**400)]))
VALUES = st.one_of(NUMBERS, st.booleans(), st.text(max_size=6), st.lists(NUMBERS, max_size=3))
POSE = st.dictionaries(st.sampled_from(["north", "east", "heading_deg", "speed", "x"]), VALUES, max_size=5)
MAP = st.fixed_dictionaries({"image": st.sampled_from(["port.png", "missing.png", "junk.png", "big.png"])}, optional={
    "resolution": VALUES, "water": st.one_of(VALUES, st.sampled_from(["black", "white"])), "origin": VALUES, "name": VALUES,
    "start": st.one_of(VALUES, POSE), "berth": st.one_of(VALUES, POSE), "bogus": VALUES,
    "planner": st.one_of(VALUES, st.dictionaries(st.sampled_from(["safety_margin", "turn_penalty", "min_turn_radius", "wings"]),
                                                 VALUES, max_size=3)),
})


def _toml(raw: dict) -> str:
    lines = [f"{k} = {_toml_value(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines += [f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def map_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("maps")
    shutil.copy(PORT_PNG, d / "port.png")
    (d / "junk.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    # a PNG header claiming 100,000 x 100,000 pixels: refused from the header, before OpenCV decodes it
    (d / "big.png").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + (100_000).to_bytes(4, "big") * 2 + b"\x08\x00\x00\x00\x00")
    return d


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(MAP)
def test_any_map_file_is_read_or_refused_in_one_line(map_dir, raw):
    path = map_dir / "m.toml"
    path.write_text(_toml(raw))
    try:
        m = load_map(str(path))
    except MapError as e:
        msg = str(e)
        assert str(path) in msg and "\n" not in msg, msg
        return
    assert RESOLUTION_RANGE[0] <= m.resolution <= RESOLUTION_RANGE[1]
    assert m.free.size <= 40_000_000 and m.free.any()
    for p in (m.start, m.berth):
        if p is not None:
            assert all(math.isfinite(v) and abs(v) < 3.4e38 for v in (p.north, p.east, p.heading_deg, p.speed))


# ------------------------------------------------------------------------------------------- flags
BAD_INT = st.sampled_from(["0", "-1", "-5", str(10**9), str(2**70), str(-(2**70))])
BAD_FLOAT = st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e39", "1e12", "1e-9"])
BAD_OUT = st.sampled_from(["", "newdir/", "missing/x.json", "adir", "a\nb/c.json"])
BAD_SEED = st.sampled_from(["-1", str(2**32), str(2**70)])

# (command line, the flags it may get wrong and how); every value below is outside the flag's domain
COMMANDS = {
    "run": (["run", "demo"], {"--duration": BAD_FLOAT.filter(lambda v: v != "1e-9") | st.just("0.01"), "--out": BAD_OUT,
                              "--plot": BAD_OUT | st.just("x.txt"), "--animate": st.sampled_from(["x.png", ""]),
                              "--gains": st.sampled_from(["missing.toml", ""])}),
    "demo": (["demo"], {"--duration": BAD_FLOAT.filter(lambda v: v != "1e-9"), "--out-dir": st.just("afile"),
                        "--plot": st.sampled_from(["x.txt", ""]), "--animate": st.just("x.png")}),
    "montecarlo": (["montecarlo", "demo", "--samples", "2"],
                   {"--samples": BAD_INT, "--seed": BAD_SEED, "--chunk": st.sampled_from(["0", "-1"]),
                    "--block": st.sampled_from(["0", "-3", "5000", str(10**9)]), "--devices": st.sampled_from(["0", "-1", "100000"]),
                    "--duration": BAD_FLOAT.filter(lambda v: v != "1e-9"), "--random-obstacles": st.sampled_from(["-1", "9", str(10**9)]),
                    "--guidance-every": st.sampled_from(["0", "7", str(10**9)]), "--worst": st.sampled_from(["-1"]),
                    "--out": BAD_OUT, "--plot": st.just("x.txt")}),
    "montecarlo encounters": (["montecarlo", "encounters", "--samples", "2"], {"--samples": BAD_INT, "--seed": BAD_SEED,
                                                                               "--chunk": st.sampled_from(["0", "-1"])}),
    "tune": (["tune", "dp"], {"--steps": BAD_INT, "--batch": BAD_INT, "--seed": BAD_SEED,
                              "--checkpoint": BAD_OUT, "--out": BAD_OUT | st.just("g.json")}),
    "tune vpm": (["tune", "vpm"], {"--steps": BAD_INT, "--batch": BAD_INT, "--checkpoint": BAD_OUT}),
    "plan": (["plan", "port"], {"--margin": st.sampled_from(["nan", "-1", "1e9", "inf"]), "--connect": st.sampled_from(["0", "-2", str(10**6)]),
                                "--min-turn-radius": st.sampled_from(["-1", "0", "1e9", "nan"]),
                                "--turn-penalty": st.sampled_from(["nan", "-1", "inf"]),
                                "--start": st.sampled_from(["1e12,0", "a,b", "nan,0", "1,2,3,4", "100000,100000"]),
                                "--goal": st.sampled_from(["1e39,0", "0", "inf,inf"]), "--out": BAD_OUT}),
    "record": (["record", "zig-zag", "--out", "l.csv"], {"--duration": BAD_FLOAT, "--log-dt": st.sampled_from(["0", "1e-9", "0.15", "nan"]),
                                                       "--seed": BAD_SEED, "--truth-out": st.sampled_from(["", "l.csv"]),
                                                       "--current": st.sampled_from(["1e39,0", "nan,0", "1"]),
                                                       "--wind": st.sampled_from(["1e39,0", "-5,0", "x"])}),
    "bench": (["bench", "--quick"], {"--repeats": BAD_INT, "--devices": st.sampled_from(["0", "100000"]), "--out": BAD_OUT}),
}


@st.composite
def bad_command_lines(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    base, flags = COMMANDS[name]
    chosen = draw(st.lists(st.sampled_from(sorted(flags)), min_size=1, max_size=2, unique=True))
    argv = list(base)
    for flag in chosen:
        if flag in argv:  # replace the base's own value (--samples 2 → --samples 0)
            argv = argv[:argv.index(flag)] + argv[argv.index(flag) + 2:]
        argv += [f"{flag}={draw(flags[flag])}"]
    return argv


@pytest.mark.slow
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(bad_command_lines())
def test_out_of_domain_flags_end_in_one_line_before_any_work(cli, tmp_path_factory, argv):
    d = tmp_path_factory.mktemp("cli")
    (d / "adir").mkdir()
    (d / "afile").write_text("a file, not a folder")
    before = set(os.listdir(d))
    rc, out, err = cli(argv, d)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, (argv, rc, err[-2000:])
    assert len(lines) <= 3 and lines[-1].startswith("berthjax: error: "), (argv, err[-2000:])
    assert "Traceback" not in err and "Warning" not in err, (argv, err)
    assert set(os.listdir(d)) == before, (argv, sorted(set(os.listdir(d)) - before))
