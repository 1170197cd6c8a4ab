"""A sweep of bad, extreme and careless inputs through the berthjax command line (issue 25):
every case runs ``python -m berthjax.cli`` in a fresh temporary folder and is judged as a user
would see it — exit status 2 with at most three lines on stderr and no file left behind, or a
finished run (exit 0, or 1 for a run that ended diverged) with no traceback, no warning and no
NaN/Infinity in what it wrote.  One line per case; the last line counts the failures.

    python experiments/bad_input_sweep.py [SUBSTRING ...]     # only the cases whose name contains one

The cases are grouped by the issue's classes: sizes that reach allocations, zero-step missions,
numbers beyond float32, output paths, checkpoints, seeds, messages, plans and berths; then a
second round of files and flags a hurried user gets wrong.  Cases that run a mission take tens
of seconds each; the whole sweep ~30 minutes on 2 cores.
"""
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = sys.executable
PORT_TOML = open(f"{ROOT}/maps/port.toml").read()

def files(d):
    out = set()
    for r, ds, fs in os.walk(d):
        for f in fs + ds:
            out.add(os.path.relpath(os.path.join(r, f), d))
    return out

def run_case(name, argv, setup=None, timeout=90):
    d = tempfile.mkdtemp(prefix="berthjax-sweep-")
    shutil.copy(f"{ROOT}/maps/port.png", d)
    if setup:
        for fn, text in setup.items():
            p = os.path.join(d, fn)
            if text is None:
                os.makedirs(p, exist_ok=True)
            else:
                os.makedirs(os.path.dirname(p), exist_ok=True)
                open(p, "wb" if isinstance(text, bytes) else "w").write(text)
    before = files(d)
    env = dict(os.environ, PYTHONWARNINGS="default")
    t0 = time.time()
    p = subprocess.Popen([PY, "-m", "berthjax.cli", *argv], cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=env, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
        rc = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        rc = "TIMEOUT"
    wall = time.time() - t0
    err = err.decode(errors="replace")
    after = files(d)
    new = sorted(after - before)
    lines = [l for l in err.splitlines() if l.strip() and not l.startswith(("[", "transit", "mission")) and "elapsed" not in l]
    bad = []
    if rc == 2:
        if len(lines) > 3: bad.append(f"{len(lines)} lines")
        if new: bad.append(f"left {new}")
    elif rc in (0, 1):
        pass
    else:
        bad.append(f"rc={rc}")
    if "Traceback" in err: bad.append("traceback")
    if "Warning" in err or "warning" in err.lower(): bad.append("warning")
    if rc in (0, 1):
        o = out.decode(errors="replace")
        if "NaN" in o or "Infinity" in o: bad.append("nonfinite in stdout")
        for f in new:
            if f.endswith(".json"):
                try:
                    t = open(os.path.join(d, f)).read()
                    if "NaN" in t or "Infinity" in t: bad.append(f"nonfinite in {f}")
                except Exception: pass
            if f.endswith(".toml"):
                t = open(os.path.join(d, f)).read()
                if "nan" in t.lower(): bad.append(f"nan in {f}")
    verdict = "FAIL" if bad else "ok"
    last = (lines[-1] if lines else "")[:200]
    print(f"{verdict:4s} {name:38s} rc={rc} {wall:5.1f}s {';'.join(bad)} | {last}", flush=True)
    shutil.rmtree(d, ignore_errors=True)
    return verdict

def scen(extra="", head='map = "port.toml"\nduration = 60.0\n'):
    return {"s.toml": head + extra, "port.toml": PORT_TOML}

def mapvar(sub):
    t = PORT_TOML
    for a, b in sub:
        assert a in t, a
        t = t.replace(a, b)
    return t

CASES = []
def case(name, argv, setup=None, timeout=90):
    CASES.append((name, argv, setup, timeout))

# 1 sizes
case("map res 1e-6", ["plan", "m.toml"], {"m.toml": mapvar([("resolution = 5.0", "resolution = 1e-6")])})
case("map res 1e-3", ["plan", "m.toml"], {"m.toml": mapvar([("resolution = 5.0", "resolution = 0.001")])})
case("map res 1e6", ["plan", "m.toml"], {"m.toml": mapvar([("resolution = 5.0", "resolution = 1e6")])})
case("map res 0", ["plan", "m.toml"], {"m.toml": mapvar([("resolution = 5.0", "resolution = 0")])})
case("map margin 1e9", ["plan", "m.toml"], {"m.toml": mapvar([("safety_margin = 60.0", "safety_margin = 1e9")])})
case("map margin -5", ["plan", "m.toml"], {"m.toml": mapvar([("safety_margin = 60.0", "safety_margin = -5.0")])})
case("map origin 1e12", ["plan", "m.toml"], {"m.toml": mapvar([("origin = [0.0, 0.0]", "origin = [1e12, 0.0]")])})
case("map start 1e12", ["plan", "m.toml"], {"m.toml": mapvar([("north = 500.0", "north = 1e12")])})
case("map min_turn 1e9", ["plan", "m.toml"], {"m.toml": mapvar([("min_turn_radius = 300.0", "min_turn_radius = 1e9")])})
case("map turn_pen 1e39", ["plan", "m.toml"], {"m.toml": mapvar([("turn_penalty = 400.0", "turn_penalty = 1e39")])})
case("plan --margin 1e9", ["plan", "port", "--margin", "1e9"])
case("plan --margin 1e-9", ["plan", "port", "--margin", "1e-9"], timeout=120)
case("plan --connect 0", ["plan", "port", "--connect", "0"])
case("plan --connect 1e6", ["plan", "port", "--connect", "1000000"])
case("plan --connect -3", ["plan", "port", "--connect", "-3"])
case("plan --min-turn-radius 1e9", ["plan", "port", "--min-turn-radius", "1e9"])
case("plan --min-turn-radius -1", ["plan", "port", "--min-turn-radius", "-1"])
case("plan --turn-penalty nan", ["plan", "port", "--turn-penalty", "nan"])
case("plan --turn-penalty 1e39", ["plan", "port", "--turn-penalty", "1e39"])
case("plan --start 1e12", ["plan", "port", "--start", "1e12,0"])
case("plan --goal 1e39", ["plan", "port", "--goal", "1e39,0"])
case("plan heading-aware radius 1", ["plan", "port", "--heading-aware", "--min-turn-radius", "1e-6"], timeout=120)
case("scen planner spacing tiny", ["run", "s.toml"], scen("[planner]\nspacing = 1e-6\n"))
case("scen planner margin 1e9", ["run", "s.toml"], scen("[planner]\nsafety_margin = 1e9\n"))
case("scen start 1e12 open", ["run", "s.toml"], {"s.toml": "duration = 60.0\n[start]\nnorth = 1e12\neast = 0.0\nheading_deg = 0.0\n[berth]\nnorth = 0.0\neast = 0.0\nheading_deg = 0.0\n"})
case("scen berth 1e12 open", ["run", "s.toml"], {"s.toml": "duration = 60.0\n[start]\nnorth = 0.0\neast = 0.0\nheading_deg = 0.0\n[berth]\nnorth = 1e12\neast = 0.0\nheading_deg = 0.0\n"})
case("mc --devices 1000", ["montecarlo", "demo", "--samples", "4", "--devices", "1000"])
case("mc --devices 0", ["montecarlo", "demo", "--samples", "4", "--devices", "0"])
case("mc --samples 1e9", ["montecarlo", "demo", "--samples", "1000000000"])
case("mc --samples 0", ["montecarlo", "demo", "--samples", "0"])
case("mc --samples -5", ["montecarlo", "demo", "--samples", "-5"])
case("mc enc --samples 1e9", ["montecarlo", "encounter-head-on", "--samples", "1000000000"])
case("mc enc2 --samples 1e9", ["montecarlo", "encounters", "--samples", "1000000000"])
case("mc --duration 1e12", ["montecarlo", "demo", "--samples", "4", "--duration", "1e12"])
case("mc --duration 1e39", ["montecarlo", "demo", "--samples", "4", "--duration", "1e39"])
case("mc --duration inf", ["montecarlo", "demo", "--samples", "4", "--duration", "inf"])
case("mc --chunk 0", ["montecarlo", "demo", "--samples", "4", "--chunk", "0"])
case("mc --chunk 1e9", ["montecarlo", "demo", "--samples", "4", "--chunk", "1000000000", "--duration", "5"])
case("mc --block 0", ["montecarlo", "demo", "--samples", "4", "--block", "0"])
case("mc --block 1e9", ["montecarlo", "demo", "--samples", "4", "--block", "1000000000"])
case("mc --worst -1", ["montecarlo", "demo", "--samples", "4", "--worst", "-1"])
case("mc --worst 1e9", ["montecarlo", "demo", "--samples", "4", "--worst", "1000000000", "--duration", "1"])
case("mc --random-obstacles 1e9", ["montecarlo", "demo", "--samples", "4", "--random-obstacles", "1000000000"])
case("mc --random-obstacles -1", ["montecarlo", "demo", "--samples", "4", "--random-obstacles", "-1"])
case("mc --guidance-every 0", ["montecarlo", "demo", "--samples", "4", "--guidance-every", "0"])
case("mc --guidance-every 1e9", ["montecarlo", "demo", "--samples", "4", "--guidance-every", "1000000000"])
case("mc pf builtin samples 1e9", ["montecarlo", "pf-straight", "--samples", "1000000000"])
case("tune dp --steps 1e9", ["tune", "dp", "--steps", "1000000000"])
case("tune dp --batch 1e9", ["tune", "dp", "--batch", "1000000000"])
case("tune dp --batch 0", ["tune", "dp", "--batch", "0"])
case("tune dp --steps 0", ["tune", "dp", "--steps", "0", "--out", "g.toml"])
case("tune vpm --batch 1e9", ["tune", "vpm", "--batch", "1000000000"])
case("tune pathfollow --steps -1", ["tune", "pathfollow", "--steps", "-1"])
case("record --duration 1e12", ["record", "zig-zag", "--out", "l.csv", "--duration", "1e12"])
case("record --log-dt 1e-9", ["record", "zig-zag", "--out", "l.csv", "--log-dt", "1e-9"])
case("record --log-dt 0", ["record", "zig-zag", "--out", "l.csv", "--log-dt", "0"])
case("record --duration 0", ["record", "zig-zag", "--out", "l.csv", "--duration", "0"])
case("record --duration 0.5", ["record", "zig-zag", "--out", "l.csv", "--duration", "0.5"])
case("record --current 1e39", ["record", "zig-zag", "--out", "l.csv", "--current", "1e39,0", "--duration", "10"])
case("record --wind 1e39", ["record", "zig-zag", "--out", "l.csv", "--wind", "1e39,0", "--duration", "10"])
case("record --perturb 1e39", ["record", "zig-zag", "--out", "l.csv", "--perturb", "1e39", "--duration", "10"])
case("bench --repeats 0", ["bench", "--repeats", "0", "--quick"])
case("bench --repeats 1e9", ["bench", "--repeats", "1000000000", "--quick"], timeout=60)
case("bench --devices 1000", ["bench", "--devices", "1000", "--quick"])
case("run --duration 1e12", ["run", "demo", "--duration", "1e12"])
case("demo --duration 1e12", ["demo", "--duration", "1e12", "--out-dir", "o"])
case("run builtin --duration 1e12", ["run", "pf-straight", "--duration", "1e12"])
case("scen duration 1e12 dt 1e-6", ["run", "s.toml"], scen("", head='map = "port.toml"\nduration = 1e12\ndt = 1e-6\n'))
case("scen dt 1e-9", ["run", "s.toml"], scen("", head='map = "port.toml"\nduration = 60.0\ndt = 1e-9\n'))
case("scen dt 1e6", ["run", "s.toml"], scen("", head='map = "port.toml"\nduration = 60.0\ndt = 1e6\n'))
case("scen block 1e9", ["run", "s.toml"], scen("block = 1000000000\n"))
case("scen block 0", ["run", "s.toml"], scen("block = 0\n"))
case("scen 10000 obstacles", ["run", "s.toml"], scen("".join(f"[[obstacles]]\nshape='circle'\nnorth={i}.0\neast=0.0\nradius=1.0\n" for i in range(20000))))
case("scen polygon 1e6 pts", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[" + ",".join(f"[{1000+i*1e-3},{1000+ (i%2)}]" for i in range(200000)) + "]\n"))
case("scen traffic 10000", ["run", "s.toml"], scen("".join(f"[[traffic]]\nnorth={i}.0\neast=0.0\ncourse_deg=0.0\nspeed=1.0\n" for i in range(5000))))
case("scen obstacle radius 1e9", ["run", "s.toml"], scen("[[obstacles]]\nshape='circle'\nnorth=1000.0\neast=1000.0\nradius=1e9\n"))
case("mc montecarlo rand obst 1e9 in file", ["montecarlo", "s.toml", "--samples", "2"], scen("[montecarlo]\nrandom_obstacles = 1000000000\n"))
case("map import res 1e-6", ["map", "import", "x.osm", "--out", "m.toml", "--bbox", "54.3,10.1,54.4,10.2", "--resolution", "1e-6"], {"x.osm": "<osm></osm>"})
case("map import bbox huge", ["map", "import", "x.osm", "--out", "m.toml", "--bbox", "-80,-170,80,170", "--resolution", "5"], {"x.osm": "<osm></osm>"})
case("map image huge header", ["plan", "m.toml"], {"m.toml": PORT_TOML.replace("port.png", "big.png"), "big.png": b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + (100000).to_bytes(4, "big") * 2 + b"\x08\x00\x00\x00\x00"})
case("tune vpm --steps 1e9", ["tune", "vpm", "--steps", "1000000000"])
case("tune pathfollow --steps 1e9", ["tune", "pathfollow", "--steps", "1000000000"])
case("identify --max-iter 1e9", ["identify", "l.csv", "--max-iter", "1000000000"], {"l.csv": "x"})
case("identify --segment 0", ["identify", "l.csv", "--segment", "0"], {"l.csv": "x"})
case("run --out same as scenario", ["run", "s.toml", "--out", "s.toml"], scen(""))
case("run --out == --plot", ["run", "dp-step-100m-0deg", "--out", "x.png", "--plot", "x.png"])
case("demo --out == --plot", ["demo", "--out", "x.png", "--plot", "x.png"])
case("mc --out scenario", ["montecarlo", "s.toml", "--samples", "2", "--out", "s.toml"], scen(""))
case("mc --out json csv clash", ["montecarlo", "s.toml", "--samples", "2", "--out", "m.json", "--plot", "m_samples.csv"], scen(""))
case("identify --out is log", ["identify", "l.csv", "--out", "l.csv"], {"l.csv": "x"})
case("tune --checkpoint == out", ["tune", "dp", "--out", "g.toml", "--checkpoint", "g.toml"])
case("scen traffic 17", ["run", "s.toml"], scen("".join(f"[[traffic]]\nnorth={1000+i}.0\neast=0.0\ncourse_deg=0.0\nspeed=1.0\n" for i in range(17))))
case("scen polygon 65 pts", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[" + ",".join(f"[{1000+i}.0,{1000+(i%2)}.0]" for i in range(65)) + "]\n"))
case("scen start_offset 1e5", ["run", "s.toml"], scen("[start_offset]\nnorth = 1e5\n"))
case("scen planner unknown type", ["run", "s.toml"], scen("[planner]\nconnect = 'eight'\n"))
case("scen planner connect 1e6", ["run", "s.toml"], scen("[planner]\nconnect = 1000000\n"))
case("scen planner approach 1e9", ["run", "s.toml"], scen("[planner]\napproach_distance = 1e9\n"))
case("scen planner nan str", ["run", "s.toml"], scen("[planner]\nsafety_margin = nan\n"))
case("scen planner heading aware tiny radius", ["run", "s.toml"], scen("[planner]\nheading_aware = true\nmin_turn_radius = 1e-3\n"))
case("scen mission decel tiny", ["run", "s.toml"], scen("[mission]\ndecel = 1e-30\n"))
case("scen mission guidance 7", ["run", "s.toml"], scen("[mission]\nguidance_every = 7\n"))
case("gains vpm horizon 1e15", ["run", "vpm-single", "--gains", "g.toml"], {"g.toml": "[vpm]\nhorizon = 1e15\n"})
case("gains los delta 0", ["run", "pf-straight", "--gains", "g.toml"], {"g.toml": "[los]\ndelta = 0.0\n"})
case("gains ref omega 0", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "[ref]\nomega = [0.0, 0.0, 0.0]\n"})
case("gains Kp 1e15 noTA", ["run", "dp-step-100m-0deg", "--no-ta", "--gains", "g.toml"], {"g.toml": "[dp]\nKp = [1e15, 1e15, 1e15]\n"})
# 2 zero steps
case("run demo --duration 0.01", ["run", "demo", "--duration", "0.01"])
case("run demo --duration 0", ["run", "demo", "--duration", "0"])
case("run demo --duration -1", ["run", "demo", "--duration", "-1"])
case("run builtin --duration 0.01", ["run", "dp-step-100m-0deg", "--duration", "0.01"])
case("demo --duration 0.05", ["demo", "--duration", "0.05", "--out-dir", "o"])
case("mc --duration 0.05", ["montecarlo", "demo", "--samples", "2", "--duration", "0.05"])
case("mc enc --duration 0.05", ["montecarlo", "encounter-head-on", "--samples", "2", "--duration", "0.05"])
case("run enc --duration 0.05", ["run", "encounter-head-on", "--duration", "0.05"])
case("scen dur < dt", ["run", "s.toml"], scen("", head='map = "port.toml"\nduration = 0.5\ndt = 1.0\n'))
case("scen dur 0", ["run", "s.toml"], scen("", head='map = "port.toml"\nduration = 0.0\n'))
case("scen berth phase dur .05", ["run", "s.toml"], scen('start_phase = "berth"\n', head='map = "port.toml"\nduration = 0.05\n'))
case("identify dt > log", ["identify", "l.csv", "--dt", "1e6"], {"l.csv": "t,north\n0,0\n"})
# 3 float32
case("scen berth 1e39", ["run", "s.toml"], scen("[berth]\nnorth = 1e39\neast = 0.0\nheading_deg = 0.0\n"))
case("map berth 1e39", ["plan", "m.toml"], {"m.toml": mapvar([("north = 3722.0", "north = 1e39")])})
case("gains Kp 1e39", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "[dp]\nKp = [1e39, 1.0, 1.0]\n"})
case("gains Kp 1e30", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "[dp]\nKp = [1e30, 1.0, 1.0]\n"})
case("gains Kp -1", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "[dp]\nKp = [-1.0, 1.0, 1.0]\n"})
case("gains Kp nan str", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "[dp]\nKp = [nan, 1.0, 1.0]\n"})
case("gains unknown table", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "[foo]\nKp = 1\n"})
case("gains empty", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": ""})
case("gains binary", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": b"\x00\xff\xfe"})
case("env current 1e39", ["run", "s.toml"], scen("[environment]\ncurrent_speed = 1e39\n"))
case("env current 1e6", ["run", "s.toml"], scen("[environment]\ncurrent_speed = 1e6\n"))
case("env wind 1e5", ["run", "s.toml"], scen("[environment]\nwind_speed = 1e5\n"))
case("model mass 1e-30", ["run", "s.toml"], scen("[model]\nmass = 1e-30\n"))
case("model mass 0", ["run", "s.toml"], scen("[model]\nmass = 0.0\n"))
case("model thrust 1e30", ["run", "s.toml"], scen("[model]\nthrust = 1e30\n"))
case("start speed 1e30", ["run", "s.toml"], scen("[start]\nnorth=500.0\neast=800.0\nheading_deg=45.0\nspeed = 1e30\n"))
case("start heading 1e30", ["run", "s.toml"], scen("[start]\nnorth=500.0\neast=800.0\nheading_deg=1e30\n"))
case("mc spec std 1e39", ["montecarlo", "s.toml", "--samples", "2"], scen("[montecarlo]\nstart_position_std = 1e39\n"))
case("mc spec mass 5", ["montecarlo", "s.toml", "--samples", "2"], scen("[montecarlo]\nmass = 5.0\n"))
case("mission param 1e39", ["run", "s.toml"], scen("[mission]\nvpm_trigger = 1e39\n"))
case("ship mass 1e39", ["run", "s.toml"], scen("[ship]\nmass = 1e39\n"))
case("ship length 1e-9", ["run", "s.toml"], scen("[ship]\nlength = 1e-9\n"))
case("traffic speed 1e39", ["run", "s.toml"], {"s.toml": "duration = 60.0\n[[traffic]]\nnorth=1000.0\neast=0.0\ncourse_deg=180.0\nspeed=1e39\n"})
case("traffic length 0", ["run", "s.toml"], {"s.toml": "duration = 60.0\n[[traffic]]\nnorth=1000.0\neast=0.0\ncourse_deg=180.0\nspeed=3.0\nlength=0.0\n"})
# 4 outputs
for cmd in (["run", "dp-step-100m-0deg"], ["plan", "port"], ["montecarlo", "dp-step-100m-0deg", "--samples", "2"], ["tune", "dp", "--steps", "1", "--batch", "1"],
            ["record", "zig-zag", "--duration", "10"], ["bench", "--quick"]):
    case(f"{cmd[0]} --out ''", cmd + ["--out", ""])
    case(f"{cmd[0]} --out newdir/", cmd + ["--out", "newdir/"])
    case(f"{cmd[0]} --out missing/x", cmd + ["--out", "missing/x.json"])
    case(f"{cmd[0]} --out isdir", cmd + ["--out", "d"], {"d": None})
case("run --plot .txt", ["run", "dp-step-100m-0deg", "--out", "r.json", "--plot", "x.txt"])
case("run --plot ''", ["run", "dp-step-100m-0deg", "--out", "r.json", "--plot", ""])
case("run --animate .png", ["run", "demo", "--out", "r.json", "--animate", "x.png"])
case("run --plot missing/", ["run", "dp-step-100m-0deg", "--out", "r.json", "--plot", "missing/x.png"])
case("plan --plot .txt", ["plan", "port", "--out", "p.json", "--plot", "x.txt"])
case("mc --plot .txt", ["montecarlo", "dp-step-100m-0deg", "--samples", "2", "--out", "m.json", "--plot", "x.txt"])
case("mc worst is file", ["montecarlo", "demo", "--samples", "2", "--duration", "1", "--out", "m.json"], {"m-worst": "x"})
case("mc csv is dir", ["montecarlo", "demo", "--samples", "2", "--duration", "1", "--out", "m.json"], {"m_samples.csv": None})
case("mc worst has user file", ["montecarlo", "demo", "--samples", "2", "--duration", "1", "--out", "m.json"], {"m-worst/mine.txt": "keep"})
case("demo --out-dir is file", ["demo", "--out-dir", "f"], {"f": "x"})
case("demo --plot .txt", ["demo", "--out-dir", "o", "--plot", "x.txt"])
case("tune --checkpoint ''", ["tune", "vpm", "--steps", "1", "--batch", "1", "--checkpoint", ""])
case("tune dp --checkpoint ''", ["tune", "dp", "--steps", "1", "--batch", "1", "--checkpoint", ""])
case("tune --checkpoint missing/", ["tune", "dp", "--steps", "1", "--batch", "1", "--checkpoint", "missing/c.json"])
case("tune --checkpoint dir", ["tune", "dp", "--steps", "1", "--batch", "1", "--checkpoint", "d"], {"d": None})
case("tune --out .json", ["tune", "dp", "--steps", "1", "--batch", "1", "--out", "g.json"])
case("identify --report missing", ["identify", "l.csv", "--report", "missing/r.json"], {"l.csv": "x"})
case("record --truth-out ''", ["record", "zig-zag", "--out", "l.csv", "--truth-out", "", "--duration", "10"])
case("record --out same as truth", ["record", "zig-zag", "--out", "l.csv", "--truth-out", "l.csv", "--perturb", "0.1", "--duration", "10"])
case("map import --out missing", ["map", "import", "x.osm", "--out", "missing/m.toml", "--bbox", "54.3,10.1,54.4,10.2", "--resolution", "5"], {"x.osm": "<osm></osm>"})
# 5 checkpoint
for nm, text in [("list", "[1,2]"), ("empty", ""), ("nostep", '{"history": []}'), ("garbage", b"\x00\x01"),
                 ("null", "null"), ("trunc", '{"step": 3, "hist'), ("nan", '{"step": 1, "params": {"Kp": [NaN, 1, 1]}}')]:
    case(f"tune resume ckpt {nm}", ["tune", "dp", "--resume", "--checkpoint", "c.json", "--steps", "2", "--batch", "1"], {"c.json": text})
case("tune resume missing ckpt", ["tune", "dp", "--resume", "--checkpoint", "c.json", "--steps", "2", "--batch", "1"])
# 6 seeds
case("tune --seed 2**70", ["tune", "dp", "--seed", str(2**70), "--steps", "1", "--batch", "1"])
case("tune --seed -1", ["tune", "dp", "--seed", "-1", "--steps", "1", "--batch", "1"])
case("mc --seed 2**70", ["montecarlo", "dp-step-100m-0deg", "--seed", str(2**70), "--samples", "2"])
case("mc --seed -1", ["montecarlo", "dp-step-100m-0deg", "--seed", "-1", "--samples", "2"])
case("record --seed 2**70", ["record", "zig-zag", "--out", "l.csv", "--seed", str(2**70), "--duration", "10"])
case("record --seed -1", ["record", "zig-zag", "--out", "l.csv", "--seed", "-1", "--duration", "10"])
case("mc --seed 1.5", ["montecarlo", "dp-step-100m-0deg", "--seed", "1.5", "--samples", "2"])
case("scen mc seed key", ["montecarlo", "s.toml", "--samples", "2"], scen("[montecarlo]\nseed = 99999999999999999999999\n"))
# 7 messages
case("no command", [])
case("unknown command", ["frobnicate"])
case("key with newline", ["run", "s.toml"], scen('"bad\\nkey\\nhere\\nx" = 1\n'))
case("table key with newline", ["run", "s.toml"], scen('[environment]\n"a\\nb\\nc" = 1\n'))
case("scenario name newline", ["run", "bad\nname"])
case("map key newline", ["plan", "m.toml"], {"m.toml": PORT_TOML + '"x\\ny\\nz" = 1\n'})
case("gains key newline", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": '[dp]\n"a\\nb\\nc" = 1\n'})
case("file path newline", ["run", "a\nb.toml"])
case("unknown flag", ["run", "demo", "--frob"])
case("tune unknown", ["tune", "xyz"])
case("map no sub", ["map"])
# 8 plan/berth
case("plan --goal on land", ["plan", "port", "--goal", "100,100"])
case("plan --start on land", ["plan", "port", "--start", "100,100"])
case("plan map berth on land", ["plan", "m.toml"], {"m.toml": mapvar([("north = 3722.0\neast = 3300.0", "north = 100.0\neast = 100.0")])})
case("run map berth on land", ["run", "s.toml"], {"s.toml": 'map = "m.toml"\nduration = 60.0\n', "m.toml": mapvar([("north = 3722.0\neast = 3300.0", "north = 100.0\neast = 100.0")])})
case("obstacle over berth", ["run", "s.toml"], scen("[[obstacles]]\nshape='circle'\nnorth=3722.0\neast=3300.0\nradius=50.0\n"))
case("obstacle over start", ["run", "s.toml"], scen("[[obstacles]]\nshape='circle'\nnorth=500.0\neast=800.0\nradius=50.0\n"))
case("plan start==goal", ["plan", "port", "--start", "500,800", "--goal", "500,800"])
case("plan outside map", ["plan", "port", "--start", "-5000,-5000"])
case("scen polygon 2 pts", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[[0.0,0.0],[1.0,1.0]]\n"))
case("scen polygon 0 pts", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[]\n"))
case("scen polygon self-x", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[[1000.0,1000.0],[1100.0,1100.0],[1000.0,1100.0],[1100.0,1000.0]]\n"))
case("identify empty csv", ["identify", "l.csv"], {"l.csv": ""})
case("identify header only", ["identify", "l.csv"], {"l.csv": "t,north,east,psi,u,v,r\n"})
case("identify validate missing", ["identify", "l.csv", "--validate"], {"l.csv": "x"})
case("map import empty osm", ["map", "import", "x.osm", "--out", "m.toml", "--bbox", "54.3,10.1,54.4,10.2", "--resolution", "5"], {"x.osm": "<osm></osm>"})
case("map import garbage", ["map", "import", "x.osm", "--out", "m.toml", "--bbox", "54.3,10.1,54.4,10.2", "--resolution", "5"], {"x.osm": b"\x00\x01\x02"})
case("map image corrupt", ["plan", "m.toml"], {"m.toml": PORT_TOML.replace("port.png", "bad.png"), "bad.png": b"\x89PNG\r\n garbage"})
case("map image all land", ["plan", "m.toml"], {"m.toml": PORT_TOML.replace("water = \"black\"", "water = \"white\"")})

# a second round: files and flags a hurried user gets wrong
case("run a directory", ["run", "d"], {"d": None})
case("gains a directory", ["run", "dp-step-100m-0deg", "--gains", "d"], {"d": None})
case("map is a directory", ["run", "s.toml"], {"s.toml": 'map = "d"\nduration = 60.0\n', "d": None})
case("map is a scenario", ["run", "s.toml"], {"s.toml": 'map = "s.toml"\nduration = 60.0\n'})
case("scenario is a map", ["run", "port.toml"], {"port.toml": PORT_TOML})
case("scenario is binary", ["run", "s.toml"], {"s.toml": b"\x00\xff\xfe\x00"})
case("scenario utf16", ["run", "s.toml"], {"s.toml": "duration = 60.0\n".encode("utf-16")})
case("empty obstacles/traffic", ["run", "s.toml"], scen("obstacles = []\ntraffic = []\n"))
case("polygon colinear", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[[1000.0,1000.0],[1100.0,1100.0],[1200.0,1200.0]]\n"))
case("polygon repeated pts", ["run", "s.toml"], scen("[[obstacles]]\nshape='polygon'\npoints=[[1000.0,1000.0],[1000.0,1000.0],[1000.0,1000.0]]\n"))
case("circle radius 1e-9", ["run", "s.toml"], scen("[[obstacles]]\nshape='circle'\nnorth=1500.0\neast=1500.0\nradius=1e-9\n"))
case("traffic on own ship", ["run", "s.toml"], scen("[[traffic]]\nnorth=500.0\neast=800.0\ncourse_deg=0.0\nspeed=0.0\n"))
case("berth phase no berth open", ["run", "s.toml"], {"s.toml": 'start_phase = "berth"\nduration = 60.0\n[start]\nnorth = 0.0\neast = 0.0\n'})
case("open water no start", ["run", "s.toml"], {"s.toml": 'duration = 60.0\n'})
case("mc berth phase random obst", ["montecarlo", "s.toml", "--samples", "2", "--random-obstacles", "3"], scen('start_phase = "berth"\n'))
case("mc open water random obst", ["montecarlo", "s.toml", "--samples", "2", "--random-obstacles", "3"], {"s.toml": 'duration = 60.0\n[start]\nnorth=0.0\neast=0.0\n[berth]\nnorth=2000.0\neast=0.0\n'})
case("mc --worst 0", ["montecarlo", "s.toml", "--samples", "2", "--worst", "0", "--out", "m.json"], scen(""))
case("record --params unknown", ["record", "zig-zag", "--out", "l.csv", "--perturb", "0.1", "--params", "bogus"])
case("record --params empty", ["record", "zig-zag", "--out", "l.csv", "--perturb", "0.1", "--params", ""])
case("identify --params empty", ["identify", "l.csv", "--params", ""], {"l.csv": "x"})
case("encounter file no speed", ["run", "e.toml"], {"e.toml": "duration = 60.0\n[start]\nnorth=0.0\neast=0.0\nspeed=0.0\n[[traffic]]\nnorth=1000.0\neast=0.0\ncourse_deg=180.0\nspeed=3.0\n"})
case("mc encounter file", ["montecarlo", "e.toml", "--samples", "2"], {"e.toml": "duration = 60.0\n[[traffic]]\nnorth=1000.0\neast=0.0\ncourse_deg=180.0\nspeed=3.0\n"})
case("gains meta garbage", ["run", "dp-step-100m-0deg", "--gains", "g.toml"], {"g.toml": "meta = 5\n"})
case("tune --ship bad", ["tune", "dp", "--ship", "x.toml", "--steps", "1", "--batch", "1"], {"x.toml": "[ship]\nlength = 1e9\n"})
case("tune pathfollow --batch", ["tune", "pathfollow", "--batch", "3"])
case("tune dp --ship to vpm", ["tune", "vpm", "--ship", "x.toml"], {"x.toml": "x"})
case("nan literal", ["run", "s.toml"], {"s.toml": "duration = nan\n"})
case("inf start", ["run", "s.toml"], scen("[start]\nnorth = inf\neast = 0.0\n"))
case("scenario name unicode ctrl", ["run", "s.toml"], scen('name = "a\\u0007b\\u001bc"\n'))
case("scenario desc huge", ["run", "s.toml", "--duration", "1"], scen('description = "' + "x" * 1_000_000 + '"\n'))
case("demo --out-dir nested missing", ["demo", "--out-dir", "a/b/c"])
case("plan heading-aware huge map", ["plan", "port", "--heading-aware", "--connect", "16"])
case("mc chunk > samples, devices 3", ["montecarlo", "s.toml", "--samples", "5", "--devices", "3", "--duration", "5"], scen(""))
case("mc block 4096 samples 2", ["montecarlo", "s.toml", "--samples", "2", "--block", "4096", "--duration", "5"], scen(""))

if __name__ == "__main__":
    sel = sys.argv[1:]
    fails = 0
    for name, argv, setup, timeout in CASES:
        if sel and not any(s in name for s in sel):
            continue
        fails += run_case(name, argv, setup, timeout) == "FAIL"
    print("FAILS", fails, "of", len(CASES))
