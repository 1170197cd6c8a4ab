"""The ship's identifiable parameters: a catalogue, one transform, and the way back to a ``[ship]`` table.

System identification (:mod:`berthjax.identify`) and the sea-trial generators
(:mod:`berthjax.sea_trials`) share one parametrisation of "the real ship": a vector θ over a chosen
subset of the names below, applied to a nominal :class:`~berthjax.simulate.Ship` by
:func:`apply`.  Positive physical figures enter as log-factors, value = nominal · e^θ (so θ = 0 is
the nominal ship, every θ gives a valid sign, and a standard error of θ is a relative one); the
current enters additively in m/s.

Thrust efficiency: the ship's log records thrust *set-points* in the units the ship's console
shows; a thruster of efficiency e delivers e times that (and saturates at e times its rating).
In the model it scales both the set-points fed to the actuators and the thrust limits, so the
fitted ship, used elsewhere in berthjax, is one whose thrusters are rated e · nominal (its
allocation then commands force directly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .ship_spec import HULL_FIELDS, ShipSpec

if TYPE_CHECKING:  # the catalogue is read by the CLI's help without importing JAX
    from .simulate import Ship

__all__ = ["TRIALS", "DEFAULT_PARAMS", "Parameter", "PARAMETERS", "check_names", "apply", "fitted_spec", "DEFAULT_SPEC", "nominal_values"]


# the sea trials of berthjax.sea_trials, named here so that the catalogue can say which one excites
# a parameter (and the CLI can list them) without importing the simulator
TRIALS = ("turning-circle", "zig-zag", "crash-stop", "dp-box", "sway-step")
# the default fit: what a turning circle, a zig-zag and a DP box determine together
DEFAULT_PARAMS = ("A22", "A66", "D22", "D66", "Cd2d", "tunnel_half_speed")


@dataclass(frozen=True)
class Parameter:
    """One identifiable figure: ``kind`` is ``hull`` (a :class:`VesselParams` field), ``thruster``
    (a :class:`ThrusterParams` field, both azimuths together), ``efficiency`` or ``current``;
    ``manoeuvre`` is the sea trial that excites it best (the advice when it is not identified)."""

    name: str
    kind: str
    field: str
    unit: str
    manoeuvre: str
    doc: str

    @property
    def log_scaled(self) -> bool:
        return self.kind != "current"


_P = Parameter
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    _P("A11", "hull", "A11", "kg", "crash-stop", "surge added mass −X_u̇"),
    _P("A22", "hull", "A22", "kg", "sway-step", "sway added mass −Y_v̇"),
    _P("A66", "hull", "A66", "kg·m²", "zig-zag", "yaw added mass −N_ṙ"),
    _P("D11", "hull", "D11", "N·s/m", "crash-stop", "low-speed linear surge damping"),
    _P("D22", "hull", "D22", "N·s/m", "sway-step", "low-speed linear sway damping (M22/T2)"),
    _P("D66", "hull", "D66", "N·m·s", "dp-box", "low-speed linear yaw damping (M66/T6)"),
    _P("Cd2d", "hull", "Cd2d", "-", "sway-step", "Hoerner's cross-flow drag coefficient"),
    _P("Yv", "hull", "Yv", "N·s/m per m/s", "turning-circle", "Clarke's sway derivative per unit speed"),
    _P("Nr", "hull", "Nr", "N·m·s per m/s", "zig-zag", "Clarke's yaw derivative per unit speed"),
    _P("azimuth_efficiency", "efficiency", "az", "-", "dp-box", "delivered / set-point thrust of both azimuths"),
    _P("tunnel_efficiency", "efficiency", "tun", "-", "dp-box", "delivered / set-point thrust of the tunnel"),
    _P("azimuth_lag", "thruster", "az_lag", "s", "crash-stop", "azimuth propeller thrust time constant"),
    _P("tunnel_lag", "thruster", "tun_lag", "s", "dp-box", "tunnel propeller thrust time constant"),
    _P("tunnel_half_speed", "thruster", "tun_u_half", "m/s", "turning-circle", "speed at which the tunnel keeps half its side force"),
    _P("azimuth_slew", "thruster", "az_slew", "rad/s", "dp-box", "azimuth turning rate"),
    _P("current_north", "current", "north", "m/s", "dp-box", "current towards north"),
    _P("current_east", "current", "east", "m/s", "dp-box", "current towards east"),
)}

# the seed's ship as a ShipSpec (Ship.default() is built from exactly these particulars)
DEFAULT_SPEC = ShipSpec(length=294.0, beam=37.9, draught=6.0, mass=44.0e6, name="seed ship")
_HULL_KEY = {v: k for k, v in HULL_FIELDS.items()}


def check_names(names) -> tuple[str, ...]:
    """The names as a tuple, each known and given once (``ValueError`` naming the first bad one)."""
    names = tuple(names)
    if not names:
        raise ValueError("identify: no parameters to fit (give at least one of: " + ", ".join(PARAMETERS) + ")")
    for n in names:
        if n not in PARAMETERS:
            raise ValueError(f"--params: unknown ship parameter {n!r} (known: {', '.join(PARAMETERS)})")
    if len(set(names)) != len(names):
        raise ValueError("identify: a parameter is named twice")
    return names


def apply(theta, names: tuple[str, ...], ship0: Ship):
    """Apply θ (one entry per name) to the nominal ``ship0``.

    Returns ``(ship, cmd_scale, current)``: the ship (hull and thrusters with the factors applied,
    thrust limits times the efficiencies), ``cmd_scale`` (3,) the efficiencies [port, starboard,
    tunnel] that multiply logged thrust set-points or feedback, and ``current`` (2,) [V_N, V_E] m/s.
    Pure and differentiable in θ (jit/vmap/grad)."""
    import jax.numpy as jnp


    vessel, thr = ship0.vessel, ship0.thrusters
    e_az = jnp.ones((), thr.az_max.dtype)
    e_t = jnp.ones((), thr.az_max.dtype)
    cur = [jnp.zeros((), thr.az_max.dtype)] * 2
    hull_changes, thr_changes = {}, {}
    for i, n in enumerate(names):
        p = PARAMETERS[n]
        th = theta[i]
        if p.kind == "hull":
            hull_changes[p.field] = getattr(vessel, p.field) * jnp.exp(th)
        elif p.kind == "thruster":
            thr_changes[p.field] = getattr(thr, p.field) * jnp.exp(th)
        elif p.kind == "efficiency":
            if p.field == "az":
                e_az = jnp.exp(th)
            else:
                e_t = jnp.exp(th)
        else:
            cur[0 if p.field == "north" else 1] = th
    thr_changes.update(az_max=thr.az_max * e_az, az_rev=thr.az_rev * e_az, tun_max=thr.tun_max * e_t)
    ship = ship0.replace(vessel=vessel.replace(**hull_changes), thrusters=thr.replace(**thr_changes))
    return ship, jnp.stack([e_az, e_az, e_t]), jnp.stack(cur)


def nominal_values(names, ship0: Ship) -> dict[str, float]:
    """Each parameter's value on the nominal ship (efficiency 1, current 0)."""
    out = {}
    for n in names:
        p = PARAMETERS[n]
        if p.kind == "hull":
            out[n] = float(getattr(ship0.vessel, p.field))
        elif p.kind == "thruster":
            out[n] = float(np.asarray(getattr(ship0.thrusters, p.field)).reshape(-1)[0])
        elif p.kind == "efficiency":
            out[n] = 1.0
        else:
            out[n] = 0.0
    return out


def values(theta, names, ship0: Ship) -> dict[str, float]:
    """Each parameter's value (SI) at θ."""
    nom = nominal_values(names, ship0)
    return {n: (nom[n] * math.exp(float(th)) if PARAMETERS[n].log_scaled else float(th)) for n, th in zip(names, theta)}


def fitted_spec(theta, names, ship0: Ship, base: ShipSpec = DEFAULT_SPEC, name: str | None = None) -> ShipSpec:
    """The ``[ship]`` table of the ship at θ: ``base``'s particulars, the fitted hull figures in
    ``[ship.hull]``, and lags, half speed, turning rate and efficiency-scaled thrust ratings in
    ``[ship.thrusters]`` (the current is the water's, not the ship's: it is not in the table)."""
    import jax.numpy as jnp

    ship, _, _ = apply(jnp.asarray(theta, jnp.float32), tuple(names), ship0)
    hull = dict(base.hull)
    thr = dict(base.thrusters)
    t = ship.thrusters
    for n in names:
        p = PARAMETERS[n]
        if p.kind == "hull":
            hull[_HULL_KEY[p.field]] = float(getattr(ship.vessel, p.field))
        elif p.name == "azimuth_lag":
            thr["azimuth_lag"] = float(t.az_lag[0])
        elif p.name == "tunnel_lag":
            thr["tunnel_lag"] = float(t.tun_lag)
        elif p.name == "tunnel_half_speed":
            thr["tunnel_half_speed"] = float(t.tun_u_half)
        elif p.name == "azimuth_slew":
            thr["azimuth_slew_deg_s"] = math.degrees(float(t.az_slew[0]))
        elif p.name == "azimuth_efficiency":
            thr["azimuth_ahead_thrust"] = float(t.az_max[0])
            thr["azimuth_astern_thrust"] = float(t.az_rev[0])
        elif p.name == "tunnel_efficiency":
            thr["tunnel_thrust"] = float(t.tun_max)
    from dataclasses import replace

    return replace(base, hull=hull, thrusters=thr, name=name or f"{base.name} (identified)")
