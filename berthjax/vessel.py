"""3-DOF manoeuvring and low-speed model of the hull (Fossen's notation).

Coordinates (Fossen 2021, ch. 2): η = [N, E, ψ]ᵀ in NED (m, m, rad; ψ
clockwise from north) and ν = [u, v, r]ᵀ in the body frame {b} (m/s, m/s,
rad/s; x forward, y to starboard).  The origin of {b} is at midships on the
centre line and coincides with the centre of gravity (x_g = 0).

Kinematics (thesis eq. 3.1, 3-DOF):   η̇ = R(ψ) ν.

Kinetics, with the current entering through ν_r = ν − ν_c (thesis eq. 3.2
restricted to the horizontal plane; the relative-velocity form for an
irrotational current that is constant in NED, Fossen 2011 §8.3, Property 8.1):

    M ν̇_r + C(ν_r) ν_r + D(ν_r) ν_r = τ + τ_wind,      ν̇ = ν̇_r + ν̇_c,
    ν̇_c = [r v_c, −r u_c, 0]ᵀ,

with M = M_RB + M_A (thesis eq. 3.3) and C = C_RB + C_A (eq. 3.4).  C_RB
uses the linear-velocity-independent parametrisation (Fossen 2011 §3.3, §8.3), so
it may be evaluated at ν_r.  Both C matrices are skew-symmetric, hence with
no input the kinetic energy ½ ν_rᵀ M ν_r can only be dissipated by D.

Damping D(ν_r)ν_r (valid from 0 to ~5 m/s) is the sum of

* linear low-speed damping diag(D11, D22, D66) from time constants
  (Fossen's MSS ``osv`` pattern: D_ii = M_ii / T_i), faded *out* with surge
  speed by σ(u_r) = 1 − tanh((u_r/u_blend)²);
* surge resistance σ·D11·u_r + (1 − σ)·R_ITTC(u_r), where R_ITTC is the
  ITTC-1957 frictional resistance with form factor,
  R = ½ρ S_w (1 + k) C_f |u_r| u_r,  C_f = 0.075 / (log10 Rn − 2)²;
* the manoeuvring derivatives of Clarke, Gedling & Hine (1983) (Y_v, Y_r,
  N_v, N_r, linear in U = |u_r| so they fade in with speed) *minus* the part
  of them that the nonlinear C_A(ν_r) already produces when linearised
  about u_r = U (Fossen 2021 ch. 6: N(U) = C_A*(U) + D), so the Munk moment
  is not counted twice;
* cross-flow drag by strip theory with Hoerner's 2-D coefficient
  (Fossen 2021 ch. 6; Hoerner 1965, digitised by Leite et al. 1998):
  Y = −½ρ T C_d ∫ |v_r + x r| (v_r + x r) dx,
  N = −½ρ T C_d ∫ x |v_r + x r| (v_r + x r) dx over ±L/2, by fixed
  8-node Gauss–Legendre quadrature: exact where the cross-flow keeps its sign
  along the hull, ≤ 2·10⁻³ relative where it changes sign (a 16-strip
  trapezoid rule errs by up to 2·10⁻² there, at twice the cost).

Wind loads use Blendermann (1994) coefficients, see :func:`wind_force`.

Every function below uses only operations numpy and ``jax.numpy`` share, so
the same code runs jitted/differentiated (JAX arrays) or as plain numpy.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ._xp import recip, safe_atan2, smooth_abs, xp_of
from .environment import Environment
from .pytree import pytree_dataclass

__all__ = [
    "VesselParams",
    "mass_matrix",
    "ittc_resistance",
    "coriolis_matrix",
    "coriolis_force",
    "damping_force",
    "wind_force",
    "kinematics",
    "vessel_derivative",
    "hull_derivative",
    "current_ned",
    "kinetic_energy",
    "hoerner_cd2d",
]

RHO_WATER = 1025.0  # kg/m³, sea water
RHO_AIR = 1.224  # kg/m³ (Blendermann 1994)
NU_WATER = 1.19e-6  # m²/s, kinematic viscosity of sea water at 15 °C

# Hoerner's 2-D cross-flow drag coefficient against B/(2T), points read off
# Hoerner (1965) as digitised by Leite, Aranha, Umeda & de Conti (1998),
# Applied Ocean Research 20, rounded to two or three digits.
_HOERNER_B2T = np.array([0.0, 0.18, 0.35, 0.45, 0.49, 0.56, 0.65, 0.83, 0.99, 1.31, 1.64, 1.86, 2.31, 2.60, 3.01, 3.45, 3.74, 4.00])
_HOERNER_CD = np.array([1.97, 1.97, 1.90, 1.79, 1.28, 1.08, 1.00, 0.88, 0.83, 0.76, 0.69, 0.66, 0.63, 0.60, 0.587, 0.586, 0.56, 0.56])


def hoerner_cd2d(B: float, T: float) -> float:
    """Hoerner's 2-D cross-flow drag coefficient for a section of beam B and draught T (m)."""
    return float(np.interp(B / (2.0 * T), _HOERNER_B2T, _HOERNER_CD))


@pytree_dataclass
class VesselParams:
    """Hull parameters, one pytree (all SI).  Build with :meth:`default` or
    :meth:`from_particulars`; :meth:`validate` checks a hand-made one.

    Main particulars: ``L`` length between perpendiculars (m), ``B`` beam (m),
    ``T`` draught (m), ``Cb`` block coefficient (-), ``rho`` water density
    (kg/m³).

    Inertia: ``m`` mass (kg), ``Iz`` yaw moment of inertia about the CG
    (kg·m²); added mass as positive numbers ``A11`` = −X_u̇ (kg),
    ``A22`` = −Y_v̇ (kg), ``A26`` = −Y_ṙ = −N_v̇ (kg·m, symmetrised),
    ``A66`` = −N_ṙ (kg·m²).

    Low-speed linear damping: ``D11``, ``D22`` (N·s/m), ``D66`` (N·m·s/rad),
    faded out above ``u_blend`` (m/s).

    Surge resistance: wetted surface ``S_w`` (m²), form factor ``k_form``,
    kinematic viscosity ``nu_kin`` (m²/s).

    Manoeuvring derivatives per unit speed (Clarke et al. 1983, dimensional,
    divided by U): ``Yv`` (N·s/m per m/s), ``Yr`` (N·s per m/s), ``Nv``
    (N·s per m/s), ``Nr`` (N·m·s per m/s).  Negative for a stable hull.

    Cross-flow: ``Cd2d`` (-), quadrature stations ``x_strip`` (m, from
    midships, positive forward) and Gauss–Legendre weights ``w_strip`` (m).

    Wind (Blendermann 1994): frontal and lateral projected windage areas
    ``A_F``, ``A_L`` (m²), length overall ``L_oa`` (m), ``s_L`` (m, centroid of
    A_L forward of midships), ``CDt``, ``CDl_AF``, ``delta`` (-), air density
    ``rho_a`` (kg/m³).
    """

    L: jnp.ndarray
    B: jnp.ndarray
    T: jnp.ndarray
    Cb: jnp.ndarray
    rho: jnp.ndarray
    m: jnp.ndarray
    Iz: jnp.ndarray
    A11: jnp.ndarray
    A22: jnp.ndarray
    A26: jnp.ndarray
    A66: jnp.ndarray
    D11: jnp.ndarray
    D22: jnp.ndarray
    D66: jnp.ndarray
    u_blend: jnp.ndarray
    S_w: jnp.ndarray
    k_form: jnp.ndarray
    nu_kin: jnp.ndarray
    Yv: jnp.ndarray
    Yr: jnp.ndarray
    Nv: jnp.ndarray
    Nr: jnp.ndarray
    Cd2d: jnp.ndarray
    x_strip: jnp.ndarray
    w_strip: jnp.ndarray
    A_F: jnp.ndarray
    A_L: jnp.ndarray
    L_oa: jnp.ndarray
    s_L: jnp.ndarray
    CDt: jnp.ndarray
    CDl_AF: jnp.ndarray
    delta: jnp.ndarray
    rho_a: jnp.ndarray

    # ------------------------------------------------------------------ build
    @classmethod
    def default(cls) -> "VesselParams":
        """The thesis's ship: L 294 m, B 37.9 m, m 44,000 t (T 6 m ⇒ Cb ≈ 0.642)."""
        return cls.from_particulars(L=294.0, B=37.9, T=6.0, m=44.0e6)

    @classmethod
    def from_particulars(
        cls,
        L: float,
        B: float,
        T: float,
        Cb: float | None = None,
        m: float | None = None,
        *,
        rho: float = RHO_WATER,
        r66_over_L: float = 0.25,
        time_constants: tuple[float | None, float, float] = (None, 87.0, 23.0),
        u_blend: float = 2.0,
        k_form: float = 0.2,
        A_F: float | None = None,
        A_L: float | None = None,
        L_oa: float | None = None,
        s_L: float = 0.0,
        wind_coefficients: tuple[float, float, float] = (0.90, 0.40, 0.80),
        n_strips: int = 8,
    ) -> "VesselParams":
        """Build a hull from its main particulars (all SI).

        Give exactly one of ``Cb`` and ``m`` (m = ρ·Cb·L·B·T).

        * Iz = m·(r66_over_L·L)²; the radius of gyration 0.25–0.27 L is
          typical of ships over 100 m (MSS ``clarke83`` uses 0.27 L).
        * Surge added mass: Söding (1982), A11 = 2.7 ρ ∇^(5/3) / L².
        * Sway/yaw added mass and the linear manoeuvring derivatives: Clarke,
          Gedling & Hine (1983) regressions with S = π (T/L)², made
          dimensional in the prime system (½ρL³, ½ρL⁴, ½ρL⁵ for added mass;
          ½ρL²U, ½ρL³U, ½ρL⁴U for damping); A26 symmetrised as
          ½(Y_ṙ + N_v̇).
        * Low-speed damping D_ii = M_ii / T_i with ``time_constants`` (T1, T2,
          T6) in s.  T2 = 87 s and T6 = 23 s are Fossen's supply-vessel time
          constants scaled to L = 294 m by Bis scaling.  T1 = None (default)
          takes D11 as the secant of the ITTC resistance at 1 m/s instead: the
          Bis-scaled T1 ≈ 172 s would give ~1 MN at 4 m/s, six times the
          ITTC resistance, and a blended drag curve that *falls* with speed
          between 1.3 and 2.9 m/s (T1 ≈ 4000 s here).
        * Wetted surface: Denny–Mumford, S_w = 1.7·L·T + ∇/T.
        * Windage: when not given, A_L = 35 m × L and A_F = 45 m × B, the
          profile of a cruise ship whose superstructure stands ~35–45 m above
          the waterline (the seed's ship is cruise-ship sized).
          ``wind_coefficients`` = (CDt, CDl_AF, δ); defaults are Blendermann's
          passenger liner (0.90, 0.40, 0.80).
        """
        for name, val in (("L", L), ("B", B), ("T", T)):
            _check_positive(name, val)
        if (Cb is None) == (m is None):
            raise ValueError("from_particulars: give exactly one of 'Cb' and 'm'")
        if m is None:
            _check_positive("Cb", Cb)
            m = rho * Cb * L * B * T
        else:
            _check_positive("m", m)
            Cb = m / (rho * L * B * T)
        _check_positive("rho", rho)
        if not 0.3 <= Cb <= 1.0:
            raise ValueError(f"from_particulars: block coefficient Cb = {Cb:.3f} is outside [0.3, 1.0]; check 'm', 'L', 'B', 'T'")
        nabla = m / rho
        Iz = m * (r66_over_L * L) ** 2

        # Clarke, Gedling & Hine (1983), prime system, S = π (T/L)².
        S = math.pi * (T / L) ** 2
        BT, BL, TL = B / T, B / L, T / L
        Yvdot_p = -S * (1.0 + 0.16 * Cb * BT - 5.1 * BL**2)
        Yrdot_p = -S * (0.67 * BL - 0.0033 * BT**2)
        Nvdot_p = -S * (1.1 * BL - 0.041 * BT)
        Nrdot_p = -S * (1.0 / 12.0 + 0.017 * Cb * BT - 0.33 * BL)
        Yv_p = -S * (1.0 + 0.4 * Cb * BT)
        Yr_p = -S * (-0.5 + 2.2 * BL - 0.08 * BT)
        Nv_p = -S * (0.5 + 2.4 * TL)
        Nr_p = -S * (0.25 + 0.039 * BT - 0.56 * BL)
        half_rho = 0.5 * rho
        A11 = 2.7 * rho * nabla ** (5.0 / 3.0) / L**2  # Söding (1982)
        A22 = -half_rho * L**3 * Yvdot_p
        A26 = -0.5 * half_rho * L**4 * (Yrdot_p + Nvdot_p)
        A66 = -half_rho * L**5 * Nrdot_p
        Yv = half_rho * L**2 * Yv_p
        Yr = half_rho * L**3 * Yr_p
        Nv = half_rho * L**3 * Nv_p
        Nr = half_rho * L**4 * Nr_p

        S_w = 1.7 * L * T + nabla / T  # Denny–Mumford
        T1, T2, T6 = time_constants
        for name, val in (("T1", T1), ("T2", T2), ("T6", T6)):
            if not (name == "T1" and val is None):
                _check_positive(f"time_constants.{name}", val)
        if T1 is None:
            # Secant of the ITTC curve at 1 m/s: the low-speed line meets the
            # resistance curve there, so the blended surge drag stays monotone.
            D11 = float(ittc_resistance(1.0, L, S_w, k_form, rho, NU_WATER)) / 1.0
        else:
            D11 = (m + A11) / T1
        D22 = (m + A22) / T2
        D66 = (Iz + A66) / T6

        if n_strips < 2:
            raise ValueError(f"from_particulars: n_strips must be >= 2, got {n_strips}")
        t_gl, w_gl = np.polynomial.legendre.leggauss(n_strips)
        x, w = 0.5 * L * t_gl, 0.5 * L * w_gl
        CDt, CDl_AF, delta = wind_coefficients
        A_L = 35.0 * L if A_L is None else A_L
        A_F = 45.0 * B if A_F is None else A_F
        L_oa = 1.04 * L if L_oa is None else L_oa

        f = lambda v: jnp.asarray(v, dtype=jnp.float32)  # noqa: E731
        p = cls(
            L=f(L), B=f(B), T=f(T), Cb=f(Cb), rho=f(rho), m=f(m), Iz=f(Iz),
            A11=f(A11), A22=f(A22), A26=f(A26), A66=f(A66),
            D11=f(D11), D22=f(D22), D66=f(D66), u_blend=f(u_blend),
            S_w=f(S_w), k_form=f(k_form), nu_kin=f(NU_WATER),
            Yv=f(Yv), Yr=f(Yr), Nv=f(Nv), Nr=f(Nr),
            Cd2d=f(hoerner_cd2d(B, T)), x_strip=f(x), w_strip=f(w),
            A_F=f(A_F), A_L=f(A_L), L_oa=f(L_oa), s_L=f(s_L),
            CDt=f(CDt), CDl_AF=f(CDl_AF), delta=f(delta), rho_a=f(RHO_AIR),
        )
        p.validate()
        return p

    # --------------------------------------------------------------- validate
    def validate(self) -> "VesselParams":
        """Raise ``ValueError`` naming the first invalid field; return self.

        Checks: every field finite; L, B, T, m, Iz, ρ, areas positive; added
        mass and damping non-negative; M symmetric positive definite; the
        speed-dependent manoeuvring damping (Clarke minus C_A*) dissipative,
        i.e. its symmetric part positive semi-definite, so the hull is passive.
        """
        for name in self.__dataclass_fields__:
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"VesselParams.{name} must be finite, got {arr}")
        for name in ("L", "B", "T", "rho", "m", "Iz", "nu_kin", "u_blend", "rho_a", "L_oa", "Cd2d"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"VesselParams.{name} must be > 0, got {float(getattr(self, name))}")
        for name in ("A11", "A22", "A66", "D11", "D22", "D66", "S_w", "k_form", "A_F", "A_L", "CDt", "CDl_AF"):
            if float(getattr(self, name)) < 0:
                raise ValueError(f"VesselParams.{name} must be >= 0, got {float(getattr(self, name))}")
        M = np.asarray(mass_matrix(self), dtype=np.float64)
        if np.linalg.eigvalsh(M).min() <= 0:
            raise ValueError("VesselParams: mass matrix M = M_RB + M_A is not positive definite (check m, Iz, A11, A22, A26, A66)")
        Dm = _manoeuvring_block(self, np, 1.0)
        Dm = np.asarray(Dm, dtype=np.float64)
        sym = 0.5 * (Dm + Dm.T) / np.array([[1.0, float(self.L)], [float(self.L), float(self.L) ** 2]])
        if np.linalg.eigvalsh(sym).min() < -1e-9 * np.abs(sym).max():
            raise ValueError("VesselParams: manoeuvring damping (Yv, Yr, Nv, Nr minus the linearised C_A) is not dissipative")
        return self


def _check_positive(name: str, val) -> None:
    try:
        fv = float(val)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {val!r}") from None
    if not math.isfinite(fv) or fv <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {val!r}")


# ------------------------------------------------------------------- matrices
def mass_matrix(p: VesselParams):
    """M = M_RB + M_A (thesis eq. 3.3), 3×3, kg / kg·m / kg·m²."""
    xp = xp_of(p.m)
    z = xp.zeros_like(p.m)
    return xp.stack([
        xp.stack([p.m + p.A11, z, z]),
        xp.stack([z, p.m + p.A22, p.A26]),
        xp.stack([z, p.A26, p.Iz + p.A66]),
    ])


def coriolis_matrix(p: VesselParams, nu_r):
    """C(ν_r) = C_RB(ν_r) + C_A(ν_r) (thesis eq. 3.4; 3-DOF forms of Fossen 2011 ch. 6
    and ch. 3), skew-symmetric, x_g = 0."""
    xp = xp_of(nu_r, p.m)
    u, v, r = nu_r[0], nu_r[1], nu_r[2]
    z = xp.zeros_like(u)
    c13 = -(p.m + p.A22) * v - p.A26 * r
    c23 = (p.m + p.A11) * u
    return xp.stack([xp.stack([z, z, c13]), xp.stack([z, z, c23]), xp.stack([-c13, -c23, z])])


def _coriolis_components(p: VesselParams, u, v, r):
    return (
        -(p.m + p.A22) * v * r - p.A26 * r * r,
        (p.m + p.A11) * u * r,
        (p.A22 - p.A11) * u * v + p.A26 * u * r,
    )


def coriolis_force(p: VesselParams, nu_r):
    """C(ν_r)ν_r written component-wise (N, N, N·m) — the fast form."""
    xp = xp_of(nu_r, p.m)
    return xp.stack(_coriolis_components(p, nu_r[0], nu_r[1], nu_r[2]))


def _manoeuvring_block(p: VesselParams, xp, U):
    """The (v, r) damping block at speed U: −[[Yv, Yr], [Nv, Nr]]·U − C_A*(U)."""
    return xp.stack([
        xp.stack([-p.Yv * U, -p.Yr * U - p.A11 * U]),
        xp.stack([-p.Nv * U - (p.A22 - p.A11) * U, -p.Nr * U - p.A26 * U]),
    ])


def ittc_resistance(u, L, S_w, k_form, rho, nu_kin):
    """ITTC-1957 frictional resistance with form factor (N, signed with u):
    R = ½ρ S_w (1 + k) C_f |u| u, C_f = 0.075 / (log10 Rn − 2)², Rn = L|u|/ν
    (Rn floored smoothly near u = 0, where R → 0 anyway)."""
    xp = xp_of(u, L)
    Rn = L * xp.sqrt(u * u + 1e-4) / nu_kin
    Cf = 0.075 / (xp.log10(Rn) - 2.0) ** 2
    return 0.5 * rho * S_w * (1.0 + k_form) * Cf * xp.abs(u) * u


def _damping_components(p: VesselParams, u, v, r):
    xp = xp_of(u, v, r, p.m)
    sigma = 1.0 - xp.tanh((u / p.u_blend) ** 2)
    X_ittc = ittc_resistance(u, p.L, p.S_w, p.k_form, p.rho, p.nu_kin)
    U = smooth_abs(u)
    # Clarke (1983) derivatives less the linearised added-mass Coriolis C_A*.
    Y_m = -p.Yv * U * v - (p.Yr + p.A11) * U * r
    N_m = -(p.Nv + p.A22 - p.A11) * U * v - (p.Nr + p.A26) * U * r
    # Cross-flow drag by strip theory (fixed quadrature), unrolled over the
    # stations: element-wise work XLA fuses, instead of a minor-axis reduction.
    k = 0.5 * p.rho * p.T * p.Cd2d
    Y_cf = 0.0
    N_cf = 0.0
    for j in range(p.x_strip.shape[-1]):
        x_j = p.x_strip[..., j]
        a = v + x_j * r
        q = (k * p.w_strip[..., j]) * xp.abs(a) * a
        Y_cf = Y_cf + q
        N_cf = N_cf + x_j * q
    return (
        sigma * p.D11 * u + (1.0 - sigma) * X_ittc,
        sigma * p.D22 * v + Y_m + Y_cf,
        sigma * p.D66 * r + N_m + N_cf,
    )


def damping_force(p: VesselParams, nu_r):
    """D(ν_r)ν_r (N, N, N·m): low-speed linear + ITTC surge + Clarke − C_A* + cross-flow.

    See the module docstring for each term and its source.  Smooth in ν_r,
    with finite gradients at ν_r = 0.
    """
    xp = xp_of(nu_r, p.m)
    return xp.stack(_damping_components(p, nu_r[0], nu_r[1], nu_r[2]))


def wind_force(p: VesselParams, env: Environment, psi, nu):
    """τ_wind (N, N, N·m) from Blendermann's (1994) coefficients.

    Relative wind in {b}: u_rw = u − V_w cos(β_w − ψ), v_rw = v − V_w sin(β_w − ψ),
    angle of attack γ = −atan2(v_rw, u_rw) (0 = head wind), dynamic pressure
    q = ½ρ_a V_rw² and (Blendermann 1994; Fossen 2021 ch. 10):

        CX = −CDl_AF cos γ / den,   CY = CDt sin γ / den,
        den = 1 − ½δ(1 − CDl/CDt) sin²2γ,   CDl = CDl_AF·A_F/A_L,
        CN = (s_L/L_oa − 0.18(|γ| − π/2))·CY,
        τ_wind = q·[A_F·CX, A_L·CY, A_L·L_oa·CN].

    cos γ, sin γ and sin²2γ are formed from the components so the loads and
    their gradients stay finite when the relative wind vanishes.
    """
    xp = xp_of(psi, nu, p.m)
    rel = env.wind_towards - psi
    u_rw = nu[0] - env.wind_speed * xp.cos(rel)
    v_rw = nu[1] - env.wind_speed * xp.sin(rel)
    V2 = u_rw * u_rw + v_rw * v_rw
    Vs = xp.sqrt(V2 + 1e-12)
    cg = u_rw / Vs  # cos γ
    sg = -v_rw / Vs  # sin γ
    gamma = -safe_atan2(v_rw, u_rw)
    CDl = p.CDl_AF * p.A_F / p.A_L
    den = 1.0 - 0.5 * p.delta * (1.0 - CDl / p.CDt) * (2.0 * sg * cg) ** 2
    qa = 0.5 * p.rho_a * V2
    CX = -p.CDl_AF * cg / den
    CY = p.CDt * sg / den
    CN = (p.s_L / p.L_oa - 0.18 * (xp.abs(gamma) - 0.5 * math.pi)) * CY
    return xp.stack([qa * p.A_F * CX, qa * p.A_L * CY, qa * p.A_L * p.L_oa * CN])


# ------------------------------------------------------------------ equations
def kinematics(eta, nu):
    """η̇ = R(ψ)ν (thesis eq. 3.1, 3-DOF): (Ṅ, Ė, ψ̇) in m/s, m/s, rad/s."""
    xp = xp_of(eta, nu)
    c, s = xp.cos(eta[2]), xp.sin(eta[2])
    return xp.stack([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])


def current_ned(env: Environment):
    """Current velocity in NED, (V_N, V_E) in m/s (constant over a step)."""
    xp = xp_of(env.current_speed)
    return env.current_speed * xp.cos(env.current_towards), env.current_speed * xp.sin(env.current_towards)


def hull_derivative(p: VesselParams, eta, nu, tau_ext, c_north, c_east):
    """(η̇, ν̇) under an external generalised force τ_ext = [X, Y, N] (N, N, N·m)
    — thrusters plus wind — and a current (c_north, c_east) in NED (m/s).

    Solves M ν̇_r = τ_ext − C(ν_r)ν_r − D(ν_r)ν_r with the closed-form inverse
    of M (block-diagonal: surge, and the 2×2 sway–yaw block), then adds ν̇_c.
    Component-wise throughout (no per-vessel matrix products); cos ψ and
    sin ψ are computed once and shared by the kinematics and the current's
    body-frame components.  This is the right-hand side the integrator calls.
    """
    xp = xp_of(eta, nu, tau_ext, p.m)
    c, s = xp.cos(eta[2]), xp.sin(eta[2])
    u, v, r = nu[0], nu[1], nu[2]
    u_c = c * c_north + s * c_east
    v_c = -s * c_north + c * c_east
    u_r, v_r = u - u_c, v - v_c
    cx, cy, cn = _coriolis_components(p, u_r, v_r, r)
    dx, dy, dn = _damping_components(p, u_r, v_r, r)
    f0 = tau_ext[0] - cx - dx
    f1 = tau_ext[1] - cy - dy
    f2 = tau_ext[2] - cn - dn
    M11 = p.m + p.A11
    M22 = p.m + p.A22
    M66 = p.Iz + p.A66
    inv_det = recip(M22 * M66 - p.A26 * p.A26)  # float32-safe derivative (the product is ~3e19)
    du_r = f0 / M11
    dv_r = (M66 * f1 - p.A26 * f2) * inv_det
    dr = (M22 * f2 - p.A26 * f1) * inv_det
    nu_dot = xp.stack([du_r + r * v_c, dv_r - r * u_c, dr])
    eta_dot = xp.stack([c * u - s * v, s * u + c * v, r])
    return eta_dot, nu_dot


def vessel_derivative(p: VesselParams, eta, nu, tau, env: Environment):
    """(η̇, ν̇) of the hull under thruster force τ = [X, Y, N] (N, N, N·m) in
    environment ``env``, with the wind load evaluated at this very state."""
    c_n, c_e = current_ned(env)
    return hull_derivative(p, eta, nu, tau + wind_force(p, env, eta[2], nu), c_n, c_e)


def kinetic_energy(p: VesselParams, nu_r):
    """½ ν_rᵀ M ν_r (J)."""
    u, v, r = nu_r[0], nu_r[1], nu_r[2]
    return 0.5 * ((p.m + p.A11) * u * u + (p.m + p.A22) * v * v + 2 * p.A26 * v * r + (p.Iz + p.A66) * r * r)
