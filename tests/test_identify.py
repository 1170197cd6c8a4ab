"""System identification: the log format, the sea trials, the multiple-shooting fit and its
uncertainty, and the commands (berthjax.shiplog, sea_trials, ship_parameters, identify)."""

import io
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax import identify as idf
from berthjax import sea_trials as st
from berthjax import ship_parameters as sp
from berthjax.cli import main
from berthjax.shiplog import LogError, ManoeuvreLog, pieces, read_log, write_log
from berthjax.ship_spec import load_ship_file, parse_ship_table, ship_table
from berthjax.simulate import Ship
from berthjax.vessel import hull_derivative


def _truth(names, factors, current=(0.0, 0.0)):
    theta = np.array([c if n.startswith("current") else math.log(f) for n, f, c in
                      zip(names, factors, [current[0] if n == "current_north" else current[1] for n in names])])
    ship, cs, cur = sp.apply(jnp.asarray(theta, jnp.float32), names, Ship.default())
    return theta, st.TrialTruth(ship, tuple(float(c) for c in cs), tuple(float(c) for c in cur))


def test_mass_derivative_is_not_zero_in_float32():
    """∂ν̇/∂A66 through the 2×2 inverse: JAX's 1/x derivative overflowed (x² > 3.4e38) and gave 0."""
    s = Ship.default()
    eta, nu, tau = jnp.zeros(3), jnp.array([4.0, 0.1, 0.001]), jnp.array([1e5, 2e5, 4e7])

    def f(a66):
        return hull_derivative(s.vessel.replace(A66=a66), eta, nu, tau, 0.0, 0.0)[1]

    a = s.vessel.A66
    _, tangent = jax.jvp(f, (a,), (a,))
    fd = (f(a * 1.01) - f(a * 0.99)) / 0.02
    np.testing.assert_allclose(np.asarray(tangent), np.asarray(fd), rtol=2e-2, atol=1e-12)
    assert abs(float(tangent[2])) > 0


def test_log_roundtrip_and_units():
    log = st.record("sway-step", duration=60.0)
    buf = io.StringIO()
    write_log(buf, log, {"note": "test"})
    back = read_log(io.StringIO(buf.getvalue()), name="x")
    np.testing.assert_allclose(back.t, log.t, atol=1e-3)
    np.testing.assert_allclose(back.eta[:, :2], log.eta[:, :2], atol=1e-3)
    np.testing.assert_allclose(np.cos(back.eta[:, 2] - log.eta[:, 2]), 1.0, atol=1e-8)
    np.testing.assert_allclose(back.cmd_thrust, log.cmd_thrust, atol=0.1)
    assert back.meta["note"] == "test"
    # explicit units convert to SI
    text = "t [min],north [km],east,heading [rad],thrust_port_cmd [kN],thrust_stbd_cmd,thrust_tunnel_cmd [MN]," \
           "alpha_port_cmd,alpha_stbd_cmd\n" + "\n".join(f"{i},{i},0,0.5,1,0,0.5,90,0" for i in range(12))
    lg = read_log(io.StringIO(text))
    assert lg.t[1] == 60.0 and lg.eta[1, 0] == 1000.0 and lg.eta[0, 2] == 0.5
    assert lg.cmd_thrust[0].tolist() == [1000.0, 0.0, 5e5]
    assert lg.cmd_alpha[0, 0] == pytest.approx(math.pi / 2)


_HEAD = "t,north,east,heading,alpha_port_cmd,alpha_stbd_cmd,thrust_port_cmd,thrust_stbd_cmd,thrust_tunnel_cmd\n"


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("t,north,east,heading,speed\n", "unknown column 'speed'"),
    ("t,north [deg],east,heading\n", "takes [m], [km]"),
    ("t,north,east,heading\n", "needs the thruster set-points"),
    ("t,north,east,heading,alpha_port_cmd\n", "incomplete"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(5)), "at least 10"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(11)) + "11,0,x,0,0,0,0,0,0\n", "line 13: column 'east'"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(11)) + "5,0,0,0,0,0,0,0,0\n", "line 13: time 5"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(11)) + "12,0,0,0,0,0,0,0\n", "line 13: 8 fields"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(11)) + "12,0,0,0,0,0,nan,0,0\n", "line 13"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(11)) + "12,0,0,0,0,0,1e12,0,0\n", "outside"),
    (_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(11)) + "12,0,0,0,0,0,,0,0\n", "empty value in column 'thrust_port_cmd'"),
])
def test_bad_logs_are_one_line_errors(text, needle):
    with pytest.raises(LogError) as e:
        read_log(io.StringIO(text), name="bad.csv")
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_dropouts_and_gaps():
    rows = [f"{t},{t},0,{'' if t == 3 else 0},0,0,0,0,0" for t in list(range(20)) + list(range(200, 220))]
    lg = read_log(io.StringIO(_HEAD + "\n".join(rows)))
    assert np.isnan(lg.eta[3, 2]) and np.isfinite(lg.eta[3, 0])
    assert pieces(lg) == [(0, 19), (20, 39)]
    pb = idf.build_problem([lg], idf.IdentifyOptions(segment_s=10.0))
    assert float(pb.link.sum()) < pb.seg_idx.shape[0] - 1  # no continuity across the gap


def test_jacobian_matches_finite_differences():
    names = ("A22", "D66", "tunnel_half_speed")
    _, truth = _truth(names, (1.1, 0.9, 1.05))
    logs = [st.record("sway-step", truth, duration=120.0, noise=st.SensorNoise.none()),
            st.record("turning-circle", truth, duration=120.0, noise=st.SensorNoise.none())]
    pb = idf.build_problem(logs, idf.IdentifyOptions(segment_s=40.0))
    ship = Ship.default()
    th = jnp.asarray([0.05, -0.05, 0.02], jnp.float32)
    res, xend, dres, dxend = idf._linearise(th, pb.X0, pb, names, ship)
    for i in range(3):
        h = 2e-2
        e = jnp.zeros(3).at[i].set(h)
        rp, xp = idf._eval(th + e, pb.X0, pb, names, ship)
        rm, xm = idf._eval(th - e, pb.X0, pb, names, ship)
        fd = (np.asarray(xp, float) - np.asarray(xm, float)) / (2 * h)
        # float32 resolves a position of ~1 km to 6e-5 m, a speed of 4 m/s to 5e-7 m/s: the central
        # difference's own rounding, (resolution / 2h), per state component, plus 5 %
        ad = np.asarray(dxend[i], float)
        tol = 0.05 * np.abs(fd) + np.array([2e-3, 2e-3, 5e-6, 3e-5, 3e-5, 1e-7])
        assert np.all(np.abs(ad - fd) <= tol), (names[i], np.abs(ad - fd) / tol)
    assert np.isfinite(np.asarray(dres)).all()


def test_fit_recovers_parameters_with_covering_intervals():
    """Three short trials of a ship 20–25 % off nominal, with the default sensor noise: every
    parameter within 5 %, its 95 % interval covering the truth, noise re-estimated."""
    names = ("D22", "D66", "Cd2d", "tunnel_half_speed")
    factors = (0.8, 1.25, 1.2, 0.8)
    theta, truth = _truth(names, factors)
    logs = [st.record("sway-step", truth, duration=600.0, seed=1), st.record("turning-circle", truth, duration=600.0, seed=2),
            st.record("dp-box", truth, duration=600.0, seed=3)]
    res = idf.identify(logs, names)
    assert res.converged
    for n, f in zip(names, factors):
        est = res.estimate[n] / res.nominal[n]
        assert est == pytest.approx(f, rel=0.05), n
        lo, hi = res.ci95[n]
        assert lo <= f * res.nominal[n] <= hi or abs(est / f - 1) < 3e-3, (n, est, f, res.se_rel[n])
        assert res.identified[n]
    assert res.sigma["north"] == pytest.approx(0.5, rel=0.1)
    assert res.sigma["heading"] == pytest.approx(math.radians(0.2), rel=0.15)
    # the fitted [ship] table reads back into the same hull
    spec = parse_ship_table("fitted", __import__("tomllib").loads(ship_table(res.spec))["ship"])
    built = spec.build()
    assert float(built.vessel.D22) == pytest.approx(float(res.ship.vessel.D22), rel=1e-6)
    assert float(built.thrusters.tun_u_half) == pytest.approx(float(res.ship.thrusters.tun_u_half), rel=1e-6)


def test_unexcited_parameter_is_flagged_with_advice():
    """Yaw added mass from a straight crash stop (no yaw motion): not identified, and the advice
    names the zig-zag."""
    logs = [st.record("crash-stop", duration=300.0)]
    res = idf.identify(logs, ("A11", "A66"))
    assert not res.identified["A66"]
    assert "zig-zag" in res.advice["A66"]
    assert np.isfinite(res.se_rel["A66"])


def test_feedback_mode_refuses_lags():
    lg = st.record("sway-step", duration=60.0)
    with pytest.raises(ValueError, match="needs the set-points"):
        idf.identify([lg], ("tunnel_lag",), opts=idf.IdentifyOptions(use="feedback"))


def test_record_and_identify_commands(tmp_path):
    log, truth, fitted, png, rep = (tmp_path / n for n in ("tc.csv", "truth.toml", "fit.toml", "fit.png", "fit.json"))
    assert main(["record", "turning-circle", "--duration", "300", "--out", str(log), "--perturb", "0.2",
                 "--params", "tunnel_half_speed", "--truth-out", str(truth), "-q"]) == 0
    true_spec = load_ship_file(str(truth))
    assert main(["identify", str(log), "--params", "tunnel_half_speed", "--out", str(fitted), "--plot", str(png),
                 "--report", str(rep), "--validate", str(log), "-q"]) == 0
    fit = load_ship_file(str(fitted))
    assert fit.thrusters["tunnel_half_speed"] == pytest.approx(true_spec.thrusters["tunnel_half_speed"], rel=0.02)
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert '"validation"' in rep.read_text()


@pytest.mark.parametrize("argv, needle", [
    (["identify", "/no/such.csv"], "no such file"),
    (["identify", "{log}", "--params", "A22,warp_drive"], "unknown ship parameter 'warp_drive'"),
    (["identify", "{log}", "--params", ""], "unknown ship parameter ''"),
    (["record", "zig-zag", "--out", "{tmp}/x.csv", "--perturb", "0.2", "--params", ""], "unknown ship parameter ''"),
    (["identify", "{log}", "--segment", "0.1"], "segment_s"),
    (["identify", "{log}", "--ship", "/no/ship.toml"], "ship file not found"),
    (["identify", "{log}", "--out", "/no/dir/fit.toml"], "does not exist"),
    (["identify", "{log}", "--plot", "{tmp}/fit.txt"], "write it as"),
    (["record", "spin", "--out", "{tmp}/x.csv"], "unknown sea trial"),
    (["record", "zig-zag", "--out", "{tmp}/x.csv", "--perturb", "2"], "--perturb"),
    (["record", "zig-zag", "--out", "{tmp}/x.csv", "--seed", "-1"], "--seed"),
    (["record", "zig-zag", "--out", "{tmp}/x.csv", "--params", "A22,A22", "--perturb", "0.1"], "twice"),
    (["record", "zig-zag", "--out", "{tmp}/x.csv", "--duration", "nan"], "--duration"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    log = tmp_path / "bad.csv"
    log.write_text(_HEAD + "".join(f"{i},0,0,0,0,0,0,0,0\n" for i in range(12)))
    argv = [a.format(log=log, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "fit.txt").exists()


def test_a_fitted_ship_file_sails_in_a_scenario(tmp_path):
    """`ship = "fitted.toml"` in a scenario file: the mission's plant is the identified ship, and the
    scenario writes back (spec_to_toml) with its [ship.hull] table."""
    from berthjax.scenario_file import load_scenario, spec_to_toml
    from berthjax.ship_spec import ShipSpec

    spec = ShipSpec(length=294.0, beam=37.9, draught=6.0, mass=44e6, hull={"sway_damping": 7.0e5, "yaw_added_mass": 1.5e11},
                    thrusters={"tunnel_half_speed": 1.8})
    (tmp_path / "fitted.toml").write_text("# from identify\n" + ship_table(spec))
    (tmp_path / "m.toml").write_text('name = "m"\nmap = "port"\nship = "fitted.toml"\n')
    sc = load_scenario(str(tmp_path / "m.toml"))
    ship = sc.build_ship()
    assert float(ship.vessel.D22) == pytest.approx(7.0e5) and float(ship.vessel.A66) == pytest.approx(1.5e11)
    assert float(ship.thrusters.tun_u_half) == pytest.approx(1.8)
    again = load_scenario(spec_to_toml(sc))
    assert again.ship == sc.ship
    (tmp_path / "bad.toml").write_text('name = "m"\nship = "nowhere.toml"\n')
    with pytest.raises(ValueError, match="ship file not found"):
        load_scenario(str(tmp_path / "bad.toml"))
    (tmp_path / "bad2.toml").write_text("[ship]\nlength = 294.0\nbeam = 37.9\ndraught = 6.0\nmass = 4.4e7\n[ship.hull]\nwarp = 1.0\n")
    with pytest.raises(ValueError, match="ship.hull.warp"):
        load_ship_file(str(tmp_path / "bad2.toml"))


def test_irregular_sampling_and_dropouts_still_identify():
    """A log thinned at random (irregular intervals, 1–3 s) with heading dropouts: the model compares
    at the logged times (interpolated on its grid) and recovers the parameter."""
    names = ("D22", "tunnel_half_speed")
    _, truth = _truth(names, (0.8, 1.2))
    full = st.record("sway-step", truth, duration=600.0, seed=4)
    rng = np.random.default_rng(0)
    keep = np.sort(np.unique(np.concatenate([[0, len(full) - 1], rng.choice(len(full), size=len(full) // 2, replace=False)])))
    eta = full.eta[keep].copy()
    eta[rng.random(len(keep)) < 0.1, 2] = np.nan
    eta[0, 2] = full.eta[0, 2]
    thin = ManoeuvreLog(t=full.t[keep], eta=eta, nu=full.nu[keep], cmd_alpha=full.cmd_alpha[keep],
                        cmd_thrust=full.cmd_thrust[keep], name="thin")
    tc = st.record("turning-circle", truth, duration=300.0, seed=5)
    res = idf.identify([thin, tc], names)
    assert res.estimate["D22"] / res.nominal["D22"] == pytest.approx(0.8, rel=0.05)
    assert res.estimate["tunnel_half_speed"] / res.nominal["tunnel_half_speed"] == pytest.approx(1.2, rel=0.05)
