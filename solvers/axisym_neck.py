"""Axisymmetric neck constriction by a collar: cap, tube, base and whole tubule.

Physics and conventions
=======================
Units nm, pN, pN·nm; standard Helfrich density W = (κ/2)(2H)² (C0 = 0,
κ_G = 0; design note §1: the study's κ = 320 is our 160 pN·nm).

Meridian (r(s), z(s)) by arc length s; ψ the tangent angle, r' = cos ψ,
z' = sin ψ.  Every profile is traversed so that the tube part goes *up*
(ψ ≈ π/2) and flat parts are traversed towards the axis (ψ ≈ π): the
outward normal (away from the tube axis) is n = (sin ψ, −cos ψ) and

    H = (ψ' + sin ψ / r)/2   (> 0 on a cylinder and on the cap).

Equations (Jülicher & Seifert, PRE 49, 4728 (1994), Lagrangian form, with
external forces; same scaling as :mod:`solvers.axisym`).  With multipliers
γ, η for r' = cos ψ, z' = sin ψ,

    ℒ = 2π r (W + λ) + γ (r' − cos ψ) + η (z' − sin ψ),

and an external force f = (f_r, f_z) per unit area (virtual work
∫ f·δx dA), the Euler–Lagrange equations are, with m = r(ψ' + sin ψ/r)
(= rM/κ), q = γ/2πκ, e = η/2πκ (e: axial tension force / 2πκ) and u = m/r,

    ψ' = (m − sin ψ)/r,
    m' = u cos ψ + q sin ψ − e cos ψ,
    q' = u²/2 − u sin ψ / r + λ/κ − r f_r/κ,
    e' = −r f_z/κ,

and the Hamiltonian ℋ = 2πκ[m ψ' + q cos ψ + e sin ψ − r(u²/2 + λ/κ)]
obeys dℋ/ds = −2π r (f·a_s + λ').  Reparametrisation invariance (free arc
length) requires ℋ ≡ 0, i.e. the tangential force balance of a fluid
membrane (the study's supplement, eq. for λ'):

    λ' = −f · a_s,   a_s = (cos ψ, sin ψ),

so λ(s) is the local tension field (study Fig. S4) and ℋ = 0 is imposed at
one point.  Check: on a cylinder of radius R, ℋ = 0 gives the axial force
F = 2πκ e = πκ/R + 2πλR (= 50.27 pN at κ = 160, σ = 0.2, R = 20).

Collar (study supplement, f_pinch): a pressure P (pN/nm²) on a strip of
height h centred at arc length s_c,

    φ(d) = [tanh((d + h/2)/w) − tanh((d − h/2)/w)]/2,   d = s − s_c,

whose integral is exactly h, so the line load is P·h (pN/nm, the study's
"collar pressure").  Direction "radial" (the study's code: f = −Pφ e_r,
with a tangential part that changes the tension) or "normal" (f = −Pφ n).

Cases (model.md §2; the study's supplement, "Boundary conditions")
------------------------------------------------------------------
Each profile is one or two segments joined at the collar centre (the
study's interface point); continuity of all seven (eight) components there,
and the collar location fixes the junction (its height z_c, or its arc
length from the start).  Tension "reservoir": λ = σ at the first edge, area
free; "area": total area fixed (an area component a' = r), λ free.

* cap: rim (s = 0) is a mirror plane: ψ = π/2, z = 0, q = 0 (no shear, the
  study's l = 0); a pole hole of radius ε: r = ε, m = 2 sin ψ (umbilic: the
  pole regularity), e = 0 (no point force).  A sphere at zero pressure needs
  λ = 0, so the cap runs with fixed area (the study's choice).  With ``rim =
  "clamped"`` the rim's radius is held instead of q = 0 (r = R: the 3D cap on a
  clamped rim, the collar above it); the unpinched hemisphere is the same.
  With ``pole = "held"`` the hole's normal is held instead of the regularity
  (ψ = π − asin(ε/R), the hemisphere's: the 3D cap's held normal at its hole).
  For a 1 nm hole it raises the line load by 0.34 % after 0.125 nm of
  constriction and 0.35 % at 16 nm (benchmarks/neck3d_cap.md).
* tube: clamped ends, r = R, ψ = π/2, z = 0 and z = L.
* base: flat edge r = R_out, ψ = π, z = 0; tube end at z = L: ψ = π/2, q = 0
  (radius free); the study's two-phase "half catenoid" base.  With ``tube_end =
  "fixed"`` the tube end's radius is held instead of q = 0, at the unpinched
  free-end shape's (the study's 3D base, u_x = u_y = 0 on its top edge).
* tubule: flat edge r = R_out, ψ = π, z = 0; tip hole r = r_h, ψ = π with
  z = L (height fixed, the pulling force unknown) or e = F/2πκ (height free,
  the force of the unpinched tubule kept: the study's Fig. S2).  With the
  height free the tip height is a third continuation coordinate (the tubule
  lengthens at almost constant radius and load); the unpinched tubule at
  fixed force is stable iff dF/dh > 0 along the tethers of imposed height
  (:func:`_unpinched_stable`).

Controls: force (P given), radius (the radius r_c at the collar centre
given, P unknown) and pseudo-arclength in (r_c/ℓ, P h ℓ²/κ).

Numerics: scipy solve_bvp on the segments stacked over t ∈ [0, 1]
(s = S_k φ_k(t), unknown lengths S_k), analytic Jacobian, lengths in
ℓ = √(κ/2σ) and energies in κ.  Unpinched base and tubule shapes start from
the tether of :func:`solvers.axisym.solve_height`.
"""
from __future__ import annotations

import functools
import logging
import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np
from scipy.integrate import solve_bvp

from weakforms import collar as collar_band

from .continuation import (ContinuationError, CorrectionFailed, CurvePoint,
                           arclength_residual, pseudo_arclength)

logger = logging.getLogger(__name__)

__all__ = ["Collar", "NeckSetup", "NeckState", "NeckSolveError", "unpinched", "solve_load",
           "solve_radius", "trace_constriction", "base_end_radius", "MEASURES", "NeckCurve", "LimitPoint", "CASES", "area_collar"]

CASES = ("cap", "tube", "base", "tubule")
#: the collar band's coordinates (:class:`Collar`)
MEASURES = ("height", "arclength", "area", "spatial")
R, Z, PSI, MOM, GAM, ETA, LAM, AREA = range(8)
NAMES = ("r", "z", "psi", "m", "q", "e", "lam", "a")

INITIAL_NODES = 201
# solve_bvp's node limit, by memory: its collocation Jacobian and the LU of it take ~35 kB per node of
# 16 components (measured 1.1 GB at 30,000 nodes of the two-segment area-fixed base); 60,000 nodes of
# 16 components took > 15 GB (neck_base_study before this limit).  The cap is in unknowns (nodes ×
# components), so one-segment problems may use more nodes.
MAX_UNKNOWNS = 320_000
# A corrector solve may end with at most NODE_GROWTH × the nodes of its guess.  When Newton does not
# converge on the current mesh, solve_bvp does not stop: it inserts one or two nodes in every interval
# whose residual exceeds tol (all of them, for an unconverged iterate) and tries again, so the mesh
# doubles or triples per pass until max_nodes (201 → 675 → 1297 → 2593 ... on the study's base).  That
# growth is a failed step, not resolution: it is reported as one (CorrectionFailed) and the
# continuation halves the step.  A converged step from the secant predictor adds far fewer nodes
# (≤ 1.3× on every shipped curve, benchmarks/neck_base_study.md).
NODE_GROWTH = 2.0
GAUSS_POINTS = 3
BC_TOL_FACTOR = 10.0
REFINE_MARGIN = 0.3
EASY_ITERATIONS = 3
NECK_WINDOW = 10.0      # nm: the neck is the local minimum of r within this arc length of the collar


class NeckSolveError(RuntimeError):
    """The constriction boundary-value problem did not converge."""


@dataclass(frozen=True)
class Collar:
    """Collar force band (weakforms.collar.band): width, pinch point, tanh edge width, side, direction.

    measure "height" or "arclength": ``height`` and ``edge_width`` in nm, ``position`` the z of
    the pinch point or its arc length from the first edge (nm); the band is in the arc length from
    the pinch point.  measure "spatial": the band is in the current height z, φ(z − position) (the
    3D ALE collar, :class:`solvers.ale3d.SpatialCollar`); the same as "height" where the meridian is
    vertical (a tube), wider in arc length by 1/sin ψ where it slopes (the base).  measure "area" (the study's
    f_pinch): the band is in the area a from the first edge (da = 2π r ds), ``height`` is the band
    area (nm²), ``edge_width`` the tanh width w (nm²; the study's g is w = 2π R0²/g) and
    ``position`` the area of the pinch point from the first edge (nm²).  ``side``: "centred" on
    the pinch point, or ending at it ("below": on the side of the first edge, as f_pinch; "above").
    """

    height: float = 1.0
    position: float = 50.0
    measure: str = "height"         # "height" | "arclength" | "area" | "spatial"
    edge_width: float = 0.25
    direction: str = "radial"       # "radial" | "normal"
    side: str = "centred"           # "centred" | "below" | "above"

    def __post_init__(self):
        if not self.height > 0 or not self.edge_width > 0:
            raise ValueError("collar height and edge width must be positive")
        if self.measure not in MEASURES:
            raise ValueError(f"collar measure must be one of {MEASURES}, got {self.measure!r}")
        if self.direction not in ("radial", "normal"):
            raise ValueError(f"collar direction must be 'radial' or 'normal', got {self.direction!r}")
        if self.side not in collar_band.SIDES:
            raise ValueError(f"collar side must be one of {collar_band.SIDES}, got {self.side!r}")
        if self.position < 0:
            raise ValueError("collar position must be >= 0")

    def profile(self, d: np.ndarray) -> np.ndarray:
        """φ(d), d = x − x_p (weakforms.collar.band; ∫φ dd = height)."""
        return collar_band.band(d, self.height, self.edge_width, self.side)

    def slope(self, d: np.ndarray) -> np.ndarray:
        """dφ/dd."""
        return collar_band.band_slope(d, self.height, self.edge_width, self.side)


@dataclass(frozen=True)
class NeckSetup:
    """One constriction problem (see the module docstring for the cases).

    radius: cap/tube radius R (nm); length: tube length, base tube height or
    tubule height (nm); outer_radius: flat edge radius of base and tubule (nm);
    hole_radius: tip hole (tubule) or pole hole (cap) radius ε (nm).
    """

    case: str
    kappa: float = 160.0            # pN nm (standard convention; the study's 320)
    sigma: float = 0.2              # pN/nm
    radius: float = 20.0
    length: float = 100.0
    outer_radius: float = 60.0
    hole_radius: float = 0.2
    tension: str = "reservoir"      # "reservoir" | "area"
    height: str = "fixed"           # tubule only: "fixed" | "free"
    collar: Collar = field(default_factory=Collar)
    # base and tubule: "height" = the project's setting (base: tube end at z = length; tubule: flat
    # edge at r = outer_radius); "area" = the study's SI setting: the total area is fixed (the
    # study's domain [0, α_tot]) and, instead, the base's tube-end height / the tubule's edge radius is free
    end: str = "height"
    # base only: the tube end's radius "free" (l = 0: no radial force there, the study's axisymmetric base)
    # or "fixed" at the unpinched free-end shape's radius (u_x = u_y = 0 on the top edge: the study's 3D base);
    # the unpinched shape is the same, the constricted ones differ
    tube_end: str = "free"
    # cap only: the rim (s = 0) a "mirror" plane (q = 0, its radius free: the study's axisymmetric cap, the
    # collar on the rim) or "clamped" at r = radius (the 3D cap on a clamped rim, the collar above it)
    rim: str = "mirror"
    # cap only: the pole hole "smooth" (m = 2 sin ψ − c0 r, the pole's regularity: the hole does not matter)
    # or "held" (ψ = the hemisphere's π − asin(ε/R): the 3D cap's held normal at its hole)
    pole: str = "smooth"
    # nm²: end = "area" (None: the unpinched end = "height" shape's), or the cap's fixed area (None: the zone's)
    total_area: Optional[float] = None
    spontaneous_curvature: float = 0.0          # C0 (1/nm), W = (κ/2)(2H − C0)²
    kappa_gauss: float = 0.0                    # κ_G (pN nm): only the constant boundary term (module docstring)
    # tube only, for tests: clamped end data ((r0, psi0, z0), (r1, psi1, z1)) in nm/rad; None = cylinder
    ends: Optional[Tuple[Tuple[float, float, float], Tuple[float, float, float]]] = None

    def __post_init__(self):
        if self.case not in CASES:
            raise ValueError(f"case must be one of {CASES}, got {self.case!r}")
        if self.tension not in ("reservoir", "area"):
            raise ValueError("tension must be 'reservoir' or 'area'")
        if self.height not in ("fixed", "free"):
            raise ValueError("height must be 'fixed' or 'free'")
        if self.end not in ("height", "area"):
            raise ValueError("end must be 'height' or 'area'")
        if self.tube_end not in ("free", "fixed"):
            raise ValueError("tube_end must be 'free' or 'fixed'")
        if self.tube_end == "fixed" and self.case != "base":
            raise ValueError("tube_end = 'fixed' is for the base (the other cases' ends are given)")
        if self.rim not in ("mirror", "clamped"):
            raise ValueError("rim must be 'mirror' or 'clamped'")
        if self.rim == "clamped" and self.case != "cap":
            raise ValueError("rim = 'clamped' is for the cap (the other cases' first edges are given)")
        if self.pole not in ("smooth", "held"):
            raise ValueError("pole must be 'smooth' or 'held'")
        if self.pole == "held" and self.case != "cap":
            raise ValueError("pole = 'held' is for the cap (the tubule's tip is held at ψ = π)")
        if self.total_area is not None and not (self.total_area > 0 and (self.end == "area" or (
                self.case == "cap" and self.tension == "area"))):
            raise ValueError("total_area must be positive, and is for end = 'area' or the cap of tension 'area'")
        if self.end == "area" and (self.case not in ("base", "tubule") or self.tension != "reservoir"
                                   or self.height != "fixed"):
            raise ValueError("end = 'area' is for the base and the fixed-height tubule with tension 'reservoir'")
        if not (self.kappa > 0 and self.sigma > 0 and self.radius > 0 and self.length > 0):
            raise ValueError("kappa, sigma, radius and length must be positive")

    @property
    def length_unit(self) -> float:
        """ℓ = √(κ/2σ) (nm)."""
        return math.sqrt(self.kappa / (2.0 * self.sigma))

    @property
    def pressure_unit(self) -> float:
        """κ/ℓ³ (pN/nm²)."""
        return self.kappa / self.length_unit ** 3

    @property
    def nominal_height(self) -> float:
        """h (nm) of the nominal line load P·h: the strip height, or for an area band its area / 2πR."""
        c = self.collar
        return c.height / (2.0 * math.pi * self.radius) if c.measure == "area" else c.height

    @property
    def segments(self) -> int:
        """1 if the collar is centred on the start boundary (cap rim), else 2."""
        c = self.collar
        return 1 if (c.measure == "arclength" and c.position == 0.0) else 2


# --------------------------------------------------------------------------
# layout of one BVP
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class _Problem:
    setup: NeckSetup
    control: str                    # "force" | "radius" | "arclength"
    pressure: float = 0.0           # P ℓ³/κ, force control
    radius: float = 0.0             # r_c/ℓ, radius control
    last: Tuple[float, ...] = (0.0, 0.0)
    tangent: Tuple[float, ...] = (1.0, 0.0)
    step: float = 0.0

    @property
    def nseg(self) -> int:
        return self.setup.segments

    @property
    def area(self) -> bool:
        return self.setup.tension == "area" or self.setup.case == "cap"

    @property
    def area_row(self) -> bool:
        """The running area a (a' = r) is a component: fixed-area tension, an area band or end = "area"."""
        s = self.setup
        return self.area or s.collar.measure == "area" or s.end == "area"

    @property
    def c0(self) -> float:
        return self.setup.spontaneous_curvature * self.ell

    @property
    def nc(self) -> int:
        return 8 if self.area_row else 7

    @property
    def height_coordinate(self) -> bool:
        """The tip height is a third continuation coordinate (the free-height tubule)."""
        return self.setup.case == "tubule" and self.setup.height == "free"

    @property
    def p_unknown(self) -> bool:
        return self.control != "force"

    @property
    def ell(self) -> float:
        return self.setup.length_unit

    @property
    def sigma(self) -> float:
        return self.setup.sigma * self.ell ** 2 / self.setup.kappa

    @property
    def collar_h(self) -> float:
        return self.setup.nominal_height / self.ell

    def stretch(self, k: int) -> float:
        """Mesh stretch β of segment k towards its end (the tubule's tip hole)."""
        s = self.setup
        if s.case == "tubule" and k == self.nseg - 1:
            return math.log(s.outer_radius / s.hole_radius)
        return 0.0

    def pressure_of(self, p: np.ndarray) -> float:
        return float(p[self.nseg]) if self.p_unknown else self.pressure


def _map(t: np.ndarray, beta: float) -> Tuple[np.ndarray, np.ndarray]:
    """φ(t), φ'(t): s = S φ(t); β > 0 concentrates nodes near t = 1 (geometric growth away from it)."""
    if beta == 0.0:
        return np.asarray(t, float), np.ones_like(np.asarray(t, float))
    scale = math.expm1(beta)
    return 1.0 - np.expm1(beta * (1.0 - t)) / scale, beta * np.exp(beta * (1.0 - t)) / scale


def _reversed(prob: _Problem, k: int) -> bool:
    """Segment 0 of a two-segment problem runs backwards in t (t = 0 at the collar centre).

    All segments share solve_bvp's mesh; with the collar at t = 0 in every
    segment the nodes refined for the collar and the neck serve both.
    """
    return prob.nseg == 2 and k == 0


def _arc(prob: _Problem, k: int, t: np.ndarray, S: float) -> Tuple[np.ndarray, np.ndarray]:
    """Arc length within segment k from its physical start, and ds/dt (negative if reversed)."""
    phi, dphi = _map(t, prob.stretch(k))
    if _reversed(prob, k):
        return S * (1.0 - phi), -S * dphi
    return S * phi, S * dphi


def _distance(prob: _Problem, k: int, t: np.ndarray, S: float) -> Tuple[np.ndarray, np.ndarray]:
    """Signed arc length d from the collar centre (scaled) in segment k, and ∂d/∂S_k."""
    phi = _map(t, prob.stretch(k))[0]
    if _reversed(prob, k):
        return -S * phi, -phi
    return S * phi, phi


# --------------------------------------------------------------------------
# shape equations, one segment
# --------------------------------------------------------------------------
def _g0(y: np.ndarray, nc: int, c0: float = 0.0) -> np.ndarray:
    """Force-free shape equations (d/ds), scaled (κ = ℓ = 1); m = r(2H − c0), ψ' = (m − sin ψ)/r + c0."""
    r, psi, m, q, e, lam = y[R], y[PSI], y[MOM], y[GAM], y[ETA], y[LAM]
    sn, cs = np.sin(psi), np.cos(psi)
    u = m / r
    g = np.zeros((nc,) + r.shape)
    g[R] = cs
    g[Z] = sn
    g[PSI] = (m - sn) / r + c0
    g[MOM] = u * cs + q * sn - e * cs
    g[GAM] = 0.5 * u * u - u * sn / r + lam
    if nc > AREA:
        g[AREA] = r
    return g


def _dg0(y: np.ndarray, nc: int) -> np.ndarray:
    r, psi, m, q, e = y[R], y[PSI], y[MOM], y[GAM], y[ETA]
    sn, cs = np.sin(psi), np.cos(psi)
    u = m / r
    d = np.zeros((nc, nc) + r.shape)
    d[R, PSI] = -sn
    d[Z, PSI] = cs
    d[PSI, R] = -(m - sn) / r ** 2
    d[PSI, PSI] = -cs / r
    d[PSI, MOM] = 1.0 / r
    d[MOM, R] = -u * cs / r
    d[MOM, PSI] = -u * sn + q * cs + e * sn
    d[MOM, MOM] = cs / r
    d[MOM, GAM] = sn
    d[MOM, ETA] = -cs
    d[GAM, R] = -u * u / r + 2.0 * u * sn / r ** 2
    d[GAM, PSI] = -u * cs / r
    d[GAM, MOM] = (u - sn / r) / r
    d[GAM, LAM] = 1.0
    if nc > AREA:
        d[AREA, R] = 1.0
    return d


def _g1(y: np.ndarray, nc: int, direction: str) -> np.ndarray:
    """Collar terms per unit P φ: f = −Pφ e_r (radial) or −Pφ n, n = (sin ψ, −cos ψ)."""
    r, psi = y[R], y[PSI]
    sn, cs = np.sin(psi), np.cos(psi)
    g = np.zeros((nc,) + r.shape)
    if direction == "radial":          # f_r = −Pφ, f_z = 0
        g[GAM] = r
        g[LAM] = cs
    else:                              # f_r = −Pφ sin ψ, f_z = Pφ cos ψ; f·a_s = 0
        g[GAM] = r * sn
        g[ETA] = -r * cs
    return g


def _dg1(y: np.ndarray, nc: int, direction: str) -> np.ndarray:
    r, psi = y[R], y[PSI]
    sn, cs = np.sin(psi), np.cos(psi)
    d = np.zeros((nc, nc) + r.shape)
    if direction == "radial":
        d[GAM, R] = 1.0
        d[LAM, PSI] = -sn
    else:
        d[GAM, R] = sn
        d[GAM, PSI] = r * cs
        d[ETA, R] = -cs
        d[ETA, PSI] = r * sn
    return d


def _rhs(prob: _Problem):
    nc, nseg = prob.nc, prob.nseg
    collar = prob.setup.collar
    ell = prob.ell
    direction = collar.direction

    c0 = prob.c0
    by_area = collar.measure == "area"
    # bands in a state component (area a, or height z for "spatial"): φ depends on y, not on the segment length
    by_state = AREA if by_area else (Z if collar.measure == "spatial" else None)
    a_unit = 2.0 * math.pi * ell * ell             # nm² per scaled area unit (a' = r)

    def phi_c(d, yk):
        """φ and dφ/dd (arc-length bands), dφ/da (area band: a is the component AREA) or dφ/dz (spatial)."""
        if by_area:
            x = a_unit * yk[AREA] - collar.position
            return collar.profile(x), collar.slope(x) * a_unit
        if by_state == Z:
            x = ell * yk[Z] - collar.position
            return collar.profile(x), collar.slope(x) * ell
        return collar.profile(d * ell), collar.slope(d * ell) * ell

    def fun(t, y, p):
        P = prob.pressure_of(p)
        out = np.empty_like(y)
        for k in range(nseg):
            yk = y[k * nc:(k + 1) * nc]
            S = p[k]
            dsdt = _arc(prob, k, t, S)[1]
            d, _ = _distance(prob, k, t, S)
            g = _g0(yk, nc, c0) + P * phi_c(d, yk)[0] * _g1(yk, nc, direction)
            out[k * nc:(k + 1) * nc] = dsdt * g
        return out

    def jac(t, y, p):
        P = prob.pressure_of(p)
        n = y.shape[1]
        ny = nc * nseg
        npar = nseg + (1 if prob.p_unknown else 0)
        dfdy = np.zeros((ny, ny, n))
        dfdp = np.zeros((ny, npar, n))
        for k in range(nseg):
            sl = slice(k * nc, (k + 1) * nc)
            yk = y[sl]
            S = p[k]
            dsdt = _arc(prob, k, t, S)[1]
            dphi = dsdt / S
            d, dd_dS = _distance(prob, k, t, S)
            phi, slope = phi_c(d, yk)
            g1 = _g1(yk, nc, direction)
            g = _g0(yk, nc, c0) + P * phi * g1
            dfdy[sl, sl] = dsdt * (_dg0(yk, nc) + P * phi * _dg1(yk, nc, direction))
            if by_state is not None:
                dfdy[sl, k * nc + by_state] += dsdt * P * slope * g1
                dfdp[sl, k] = dphi * g
            else:
                dfdp[sl, k] = dphi * g + dsdt * P * slope * dd_dS * g1
            if prob.p_unknown:
                dfdp[sl, nseg] = dsdt * phi * g1
        return dfdy, dfdp

    return fun, jac


def _hamiltonian(y: np.ndarray, c0: float = 0.0) -> float:
    """ℋ/2πκ = m ψ' + q cos ψ + e sin ψ − r(u²/2 + λ); zero on solutions (scaled)."""
    r, psi, m, q, e, lam = y[R], y[PSI], y[MOM], y[GAM], y[ETA], y[LAM]
    u = m / r
    return m * ((m - math.sin(psi)) / r + c0) + q * math.cos(psi) + e * math.sin(psi) - r * (0.5 * u * u + lam)


# --------------------------------------------------------------------------
# boundary conditions
# --------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _reference_area(setup: NeckSetup) -> float:
    """Fixed total area /2πℓ² of the "area" tension mode: that of the unpinched reference shape (the cap:
    ``total_area`` if given)."""
    ell = setup.length_unit
    if setup.case == "cap":
        if setup.total_area is not None:
            return setup.total_area / (2.0 * math.pi * ell ** 2)
        R_, eps = setup.radius, setup.hole_radius
        return R_ * math.sqrt(R_ ** 2 - eps ** 2) / ell ** 2       # spherical zone from rim to r = ε
    if setup.case == "tube" and setup.ends is None:
        return setup.radius * setup.length / ell ** 2
    base = replace(setup, tension="reservoir", end="height")
    return unpinched(base).area / (2.0 * math.pi * ell ** 2)


@functools.lru_cache(maxsize=None)
def _end_area(setup: NeckSetup) -> float:
    """Fixed total area /2πℓ² of end = "area": ``total_area``, else the unpinched end = "height" shape's."""
    ell = setup.length_unit
    if setup.total_area is not None:
        return setup.total_area / (2.0 * math.pi * ell ** 2)
    return unpinched(replace(setup, end="height", total_area=None)).area / (2.0 * math.pi * ell ** 2)


def base_end_radius(setup: NeckSetup) -> float:
    """The base's tube-end radius (nm) held by ``tube_end = "fixed"``: the unpinched free-end shape's."""
    return float(unpinched(replace(setup, tube_end="free")).r[-1])


def _tube_ends(setup: NeckSetup):
    if setup.ends is not None:
        return setup.ends
    return (setup.radius, 0.5 * math.pi, 0.0), (setup.radius, 0.5 * math.pi, setup.length)


def _bc(prob: _Problem):
    s, nc, nseg = prob.setup, prob.nc, prob.nseg
    ell, sig = prob.ell, prob.sigma
    last = (nseg - 1) * nc
    free_height_force = None
    c0 = prob.c0
    end_area = _end_area(s) if s.end == "area" else None
    end_radius = base_end_radius(s) if s.case == "base" and s.tube_end == "fixed" else None
    if s.case == "tubule" and s.height == "free":
        ref = unpinched(replace(s, height="fixed"))
        free_height_force = ref.axial_force * ell / (2.0 * math.pi * s.kappa)

    def pole_row(b1):          # cap: the pole hole's regularity, or its normal held at the hemisphere's
        if s.pole == "held":
            return b1[PSI] - (math.pi - math.asin(s.hole_radius / s.radius))
        return b1[MOM] - 2.0 * math.sin(b1[PSI]) + c0 * b1[R]

    def bc(ya, yb, p):
        a0 = yb[:nc] if nseg == 2 else ya[:nc]        # physical start (segment 0 is reversed)
        b1 = yb[last:last + nc]
        res = [_hamiltonian(a0, c0)]
        if s.case == "cap":   # pole regularity ψ' = sin ψ / r: m = r(2H − c0) = 2 sin ψ − c0 r
            res += [a0[PSI] - 0.5 * math.pi, a0[Z], a0[GAM] if s.rim == "mirror" else a0[R] - s.radius / ell,
                    b1[R] - s.hole_radius / ell, pole_row(b1), b1[ETA]]
        elif s.case == "tube":
            (r0, p0, z0), (r1, p1, z1) = _tube_ends(s)
            res += [a0[R] - r0 / ell, a0[PSI] - p0, a0[Z] - z0 / ell,
                    b1[R] - r1 / ell, b1[PSI] - p1, b1[Z] - z1 / ell]
        elif s.case == "base":
            res += [a0[R] - s.outer_radius / ell, a0[PSI] - math.pi, a0[Z],
                    b1[PSI] - 0.5 * math.pi, b1[GAM] if end_radius is None else b1[R] - end_radius / ell,
                    b1[AREA] - end_area if end_area is not None else b1[Z] - s.length / ell]
        else:  # tubule
            res += [a0[R] - s.outer_radius / ell if end_area is None else b1[AREA] - end_area,
                    a0[PSI] - math.pi, a0[Z], b1[R] - s.hole_radius / ell, b1[PSI] - math.pi]
            if free_height_force is None:
                res.append(b1[Z] - s.length / ell)
            else:
                res.append(b1[ETA] - free_height_force)
        if prob.area_row:
            res.append(a0[AREA])
        if prob.area:
            res.append(b1[AREA] - _reference_area(s))
        else:
            res.append(a0[LAM] - sig)
        if nseg == 2:
            res += list(ya[nc:2 * nc] - ya[:nc])       # continuity at the collar centre (t = 0)
            c = s.collar
            if c.measure in ("height", "spatial"):
                res.append(ya[Z] - c.position / ell)
            elif c.measure == "area":
                res.append(ya[AREA] - c.position / (2.0 * math.pi * ell ** 2))
            else:
                res.append(p[0] - c.position / ell)
        rc = ya[R]
        if prob.control == "radius":
            res.append(rc - prob.radius)
        elif prob.control == "arclength":
            load = p[nseg] * prob.collar_h
            coords = [rc, load, b1[Z]] if prob.height_coordinate else [rc, load]
            res.append(arclength_residual(np.array(coords), np.array(prob.last),
                                          np.array(prob.tangent), prob.step))
        return np.array(res, float)

    return bc


# --------------------------------------------------------------------------
# internal solutions
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class _Sol:
    """Converged (or guessed) solution, scaled: t mesh, stacked y, lengths S_k and P ℓ³/κ."""

    t: np.ndarray
    y: np.ndarray
    lengths: Tuple[float, ...]
    pressure: float
    sol: object = None               # scipy's solution (interpolant), None for guesses

    def coords(self, prob: _Problem) -> np.ndarray:
        """Continuation coordinates (r_c/ℓ, P h ℓ²/κ[, z_tip/ℓ])."""
        c = [_control_radius(self, prob), self.pressure * prob.collar_h]
        if prob.height_coordinate:
            c.append(float(self.y[(prob.nseg - 1) * prob.nc + Z, -1]))
        return np.array(c)


def _control_radius(sol: _Sol, prob: _Problem) -> float:
    """r at the collar centre (t = 0 of every segment)."""
    return float(sol.y[R, 0])


def _max_nodes(prob: _Problem) -> int:
    """solve_bvp's node limit of this problem (MAX_UNKNOWNS over its components)."""
    return MAX_UNKNOWNS // (prob.nc * prob.nseg)


def _solve(prob: _Problem, guess: _Sol, tol: float, max_nodes: Optional[int] = None) -> Tuple[_Sol, int]:
    """solve_bvp from ``guess``; ``max_nodes`` (default :func:`_max_nodes`) bounds the mesh it may grow to."""
    fun, jac = _rhs(prob)
    bc = _bc(prob)
    nc = prob.nc
    y0 = _with_components(guess.y, guess.y.shape[0] // prob.nseg, prob)
    p0 = list(guess.lengths)
    if prob.p_unknown:
        p0.append(guess.pressure)
    with np.errstate(all="ignore"):
        try:
            sol = solve_bvp(fun, bc, guess.t, y0, p=np.array(p0, float), fun_jac=jac, tol=tol,
                            max_nodes=min(max_nodes or _max_nodes(prob), _max_nodes(prob)), bc_tol=tol)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            raise NeckSolveError(f"solve_bvp raised: {exc}") from exc
    if sol.status != 0:
        raise NeckSolveError(f"solve_bvp did not converge (status {sol.status}: {sol.message})")
    bc_res = float(np.max(np.abs(bc(sol.y[:, 0], sol.y[:, -1], sol.p))))
    rms = float(np.max(sol.rms_residuals))
    if not (np.all(np.isfinite(sol.y)) and rms <= tol and bc_res <= BC_TOL_FACTOR * tol):
        raise NeckSolveError(f"unconverged (rms residual {rms:.2e}, bc residual {bc_res:.2e})")
    lengths = tuple(float(x) for x in sol.p[:prob.nseg])
    rows = [sol.y[k * nc + R] for k in range(prob.nseg)]
    if min(lengths) <= 0 or min(float(np.min(r)) for r in rows) <= 0:
        raise NeckSolveError("unphysical solution (non-positive radius or length)")
    P = prob.pressure_of(sol.p)
    flagged = np.nonzero(sol.rms_residuals > REFINE_MARGIN * tol)[0]
    t, y = sol.x, sol.y
    if flagged.size:
        t = np.sort(np.concatenate([sol.x, 0.5 * (sol.x[flagged] + sol.x[flagged + 1])]))
        y = sol.sol(t)
    return _Sol(t, y, lengths, float(P), sol), int(sol.niter)


def _with_components(y: np.ndarray, have: int, prob: _Problem) -> np.ndarray:
    """Drop or add the area row of every segment (the guess may come from another tension mode)."""
    nc = prob.nc
    if have == nc:
        return y
    blocks = []
    for k in range(prob.nseg):
        b = y[k * have:(k + 1) * have]
        blocks.append(b[:nc] if nc < have else np.vstack([b, np.zeros_like(b[:1])]))
    return np.vstack(blocks)


# --------------------------------------------------------------------------
# reference (unpinched) shapes and guesses
# --------------------------------------------------------------------------
def _profile_guess(prob: _Problem, s: np.ndarray, Y: np.ndarray) -> _Sol:
    """Split one dense profile (s from 0, rows r z ψ m q e λ [a]) into the problem's segments."""
    setup, nc = prob.setup, prob.nc
    Y = Y[:nc] if Y.shape[0] >= nc else np.vstack([Y, np.zeros((nc - Y.shape[0], Y.shape[1]))])
    if prob.area_row:
        Y = Y.copy()
        Y[AREA] = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(s) * (Y[R][1:] + Y[R][:-1]))])
    total = float(s[-1])
    t = np.linspace(0.0, 1.0, INITIAL_NODES)
    if prob.nseg == 1:
        sk = [total * _map(t, prob.stretch(0))[0]]
        lengths = (total,)
    else:
        c = setup.collar
        if c.measure == "area":
            s_c = float(np.interp(c.position / (2.0 * math.pi * prob.ell ** 2), Y[AREA], s))
        elif c.measure in ("height", "spatial"):
            k = int(np.nonzero(Y[Z] >= c.position / prob.ell)[0][0])
            s_c = float(np.interp(c.position / prob.ell, Y[Z][max(k - 1, 0):k + 1], s[max(k - 1, 0):k + 1])) \
                if k > 0 else 0.0
        else:
            s_c = c.position / prob.ell
        if not 0.0 < s_c < total:
            raise NeckSolveError(f"collar position {c.position} nm is not inside the profile")
        lengths = (s_c, total - s_c)
        sk = [s_c * (1.0 - _map(t, prob.stretch(0))[0]), s_c + (total - s_c) * _map(t, prob.stretch(1))[0]]
    y = np.vstack([np.vstack([np.interp(x, s, row) for row in Y]) for x in sk])
    return _Sol(t, y, lengths, 0.0)


def _exact_reference(setup: NeckSetup) -> Tuple[np.ndarray, np.ndarray]:
    """Dense exact profile (scaled) of the unpinched cap (sphere) or clamped tube (cylinder/catenoid)."""
    ell = setup.length_unit
    sig = setup.sigma * ell ** 2 / setup.kappa
    n = 2001
    Y = np.zeros((8, n))
    if setup.case == "cap":
        Rs, eps = setup.radius / ell, setup.hole_radius / ell
        s = np.linspace(0.0, Rs * math.acos(eps / Rs), n)
        Y[PSI] = 0.5 * math.pi + s / Rs
        Y[R] = Rs * np.cos(s / Rs)
        Y[Z] = Rs * np.sin(s / Rs)
        Y[MOM] = 2.0 * Y[R] / Rs
        return s, Y                   # q = e = λ = 0: the sphere at zero pressure and tension
    (r0, p0, z0), (r1, p1, z1) = _tube_ends(setup)
    if setup.ends is None:            # cylinder
        s = np.linspace(0.0, (z1 - z0) / ell, n)
        Y[R] = r0 / ell
        Y[Z] = z0 / ell + s
        Y[PSI] = 0.5 * math.pi
        c0 = setup.spontaneous_curvature * ell
        u = 1.0 / Y[R] - c0                 # 2H − C0 (scaled)
        Y[MOM] = Y[R] * u
        Y[ETA] = Y[R] * (0.5 * u * u + sig)  # ℋ = 0
        Y[LAM] = sig
        return s, Y
    return _catenoid_reference(setup, _catenoid_waist(setup))


def _catenoid_reference(setup: NeckSetup, waist: float) -> Tuple[np.ndarray, np.ndarray]:
    """Exact catenoid r = c cosh(z/c) (scaled, c = waist/ℓ) between the end heights of setup.ends."""
    ell = setup.length_unit
    sig = setup.sigma * ell ** 2 / setup.kappa
    c = waist / ell
    (_, _, z0), (_, _, z1) = setup.ends
    z = np.linspace(z0 / ell, z1 / ell, 2001)
    s = c * np.sinh(z / c)
    Y = np.zeros((8, z.size))
    Y[R] = c * np.cosh(z / c)
    Y[Z] = z
    Y[PSI] = np.arctan2(1.0, np.sinh(z / c))
    Y[GAM] = sig * Y[R] * np.cos(Y[PSI])
    Y[ETA] = sig * c
    Y[LAM] = sig
    return s - s[0], Y


def catenoid_ends(waist: float, z0: float, z1: float):
    """Clamped end data ((r, ψ, z) at z0 and z1) of the catenoid r = waist·cosh(z/waist) (nm)."""
    def at(z):
        return waist * math.cosh(z / waist), math.atan2(1.0, math.sinh(z / waist)), z
    return at(z0), at(z1)


def _tether_reference(setup: NeckSetup) -> Tuple[np.ndarray, np.ndarray]:
    """Base/tubule guess: the tether of solvers.axisym, reversed (outer edge → tip), scaled."""
    from . import axisym

    ell = setup.length_unit
    top = setup.length if setup.case == "tubule" else setup.length + 3.0 * setup.radius
    tether = axisym.PullingSetup(kappa=setup.kappa, sigma=setup.sigma, patch_radius=setup.outer_radius,
                                 hole_radius=setup.hole_radius, edge="reservoir")
    st = axisym.solve_height(tether, top, tol=1e-6)
    b = st.bvp.rescaled(ell, setup.kappa)
    s_a = b.arc_length * axisym._mesh_map(b.t, b.stretch)[0]
    # reverse the traversal: s → S − s, ψ → ψ + π, m, q, η change sign (module docstring)
    s = (s_a[-1] - s_a)[::-1]
    Y = np.zeros((8, s.size))
    Y[R] = b.y[axisym.R][::-1]
    Y[Z] = b.y[axisym.Z][::-1]
    Y[PSI] = (b.y[axisym.PSI] + math.pi)[::-1]
    Y[MOM] = -b.y[axisym.MOM][::-1]
    Y[GAM] = -b.y[axisym.GAM][::-1]
    Y[ETA] = b.force
    Y[LAM] = b.tension
    if setup.case == "base":
        k = int(np.nonzero(Y[Z] >= setup.length / ell)[0][0])
        s, Y = s[:k + 1], Y[:, :k + 1]
    return s, Y


def _reference_guess(prob: _Problem) -> _Sol:
    setup = prob.setup
    if setup.case in ("cap", "tube"):
        s, Y = _exact_reference(setup)
    else:
        s, Y = _tether_reference(setup)
    return _profile_guess(prob, s, Y)


def _catenoid_waist(setup: NeckSetup) -> float:
    """Waist c (nm) of the catenoid through the first end, waist at z = 0: cot ψ0 = sinh(z0/c)."""
    r0, psi0, z0 = setup.ends[0]
    if z0 == 0.0:
        return r0
    return z0 / math.asinh(math.cos(psi0) / math.sin(psi0))


# --------------------------------------------------------------------------
# public states
# --------------------------------------------------------------------------
@dataclass
class NeckState:
    """One equilibrium (dimensional).  Profiles along the whole meridian (all segments)."""

    pressure: float                 # collar pressure P (pN/nm²)
    line_load: float                # nominal P h (pN/nm; h = Setup.nominal_height): ∝ P, folds are in it
    collar_radius: float            # r at the collar centre (nm): the controlled pinch radius
    neck_radius: float              # min r within NECK_WINDOW of the collar centre (nm)
    bending_energy: float           # pN nm
    area: float                     # nm²
    axial_force: float              # pN, axial tension force at the end of the profile
    height: float                   # nm, z at the end of the profile
    edge_tension: float             # λ at the first edge (pN/nm)
    s: np.ndarray
    r: np.ndarray
    z: np.ndarray
    psi: np.ndarray
    H: np.ndarray                   # mean curvature (1/nm), > 0 on the tube
    tension: np.ndarray             # local tension λ(s) (pN/nm)
    collar_density: np.ndarray      # φ(s) in [0, 1]
    sol: Optional[_Sol] = field(default=None, repr=False, compare=False)
    tension_work: float = 0.0       # σ ΔA (reservoir) relative to the unpinched shape
    axial_work: float = 0.0         # −F Δh (tubule with free height)
    radial_load: float = 0.0        # total radial collar force / 2π r_c (pN/nm): comparable across collars
    gauss_energy: float = 0.0       # κ_G ∫K dA = 2πκ_G (cos ψ(0) − cos ψ(end)) (pN nm)
    inner_neck: float = math.inf    # smallest interior local minimum of r anywhere on the meridian (nm)

    @property
    def energy(self) -> float:
        return self.bending_energy + self.gauss_energy + self.tension_work + self.axial_work


def _neck_radius(s: np.ndarray, r: np.ndarray, s_c: float, r_c: float) -> float:
    """The local minimum of r(s) nearest the collar centre s_c, within NECK_WINDOW; else r_c.

    For a surface of revolution the largest circle in the neck cross-section
    (the pinching radius, model.md §1) is the radius at the narrowest parallel.
    """
    inner = np.nonzero((r[1:-1] <= r[:-2]) & (r[1:-1] <= r[2:]))[0] + 1
    if s_c == s[0] and r[1] >= r[0]:
        inner = np.concatenate([[0], inner])            # the collar on a mirror plane (cap rim)
    near = inner[np.abs(s[inner] - s_c) <= NECK_WINDOW]
    if near.size == 0:
        return r_c
    return float(r[near[np.argmin(np.abs(s[near] - s_c))]])


def _state(prob: _Problem, sol: _Sol, reference: Optional["NeckState"] = None) -> NeckState:
    setup, nc, ell, kappa = prob.setup, prob.nc, prob.ell, prob.setup.kappa
    nodes, weights = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    s_all, rows, dens, bending, area, force = [], [], [], 0.0, 0.0, 0.0
    collar = setup.collar
    a_unit = 2.0 * math.pi * ell * ell

    def density(yk, d):
        if collar.measure == "area":
            return collar.profile(a_unit * yk[AREA] - collar.position)
        if collar.measure == "spatial":
            return collar.profile(ell * yk[Z] - collar.position)
        return collar.profile(d * ell)

    offset = 0.0
    x = sol.sol.x if sol.sol is not None else sol.t
    a, b = x[:-1, None], x[1:, None]
    tq = (0.5 * (a + b) + 0.5 * (b - a) * nodes).ravel()
    wq = (0.5 * (b - a) * weights).ravel()
    yq = sol.sol.sol(tq) if sol.sol is not None else None
    for k in range(prob.nseg):
        S = sol.lengths[k]
        yk = sol.y[k * nc:(k + 1) * nc]
        sk = _arc(prob, k, sol.t, S)[0]
        d, _ = _distance(prob, k, sol.t, S)
        order = np.argsort(sk)
        s_all.append(offset + sk[order])
        rows.append(yk[:, order])
        dens.append(density(yk, d)[order])
        offset += S
        if yq is not None:
            dsdt = np.abs(_arc(prob, k, tq, S)[1])
            r_q, m_q = yq[k * nc + R], yq[k * nc + MOM]
            bending += float(np.sum(wq * dsdt * 0.5 * m_q * m_q / r_q))
            area += float(np.sum(wq * dsdt * r_q))
            yqk = yq[k * nc:(k + 1) * nc]
            radial = 1.0 if collar.direction == "radial" else np.sin(yqk[PSI])
            force += float(np.sum(wq * dsdt * r_q * density(yqk, _distance(prob, k, tq, S)[0]) * radial))
    s = np.concatenate(s_all)
    Y = np.hstack(rows)
    keep = np.concatenate([[True], np.diff(s) > 0])      # drop the duplicated junction node
    s, Y, phi_s = s[keep], Y[:, keep], np.concatenate(dens)[keep]
    r, z, psi = ell * Y[R], ell * Y[Z], Y[PSI]
    H = 0.5 * (Y[MOM] / Y[R] + prob.c0) / ell
    s_dim = ell * s
    s_c = ell * sol.lengths[0] if prob.nseg == 2 else 0.0
    neck = _neck_radius(s_dim, r, s_c, ell * _control_radius(sol, prob))
    P = sol.pressure * kappa / ell ** 3
    r_c = ell * _control_radius(sol, prob)
    # total radial force ∫ P φ (e_r component) dA = P · 2πℓ² ∫ φ r ds, per unit length 2π r_c of the neck
    radial_load = P * ell ** 2 * force / r_c
    gauss = 2.0 * math.pi * setup.kappa_gauss * (math.cos(float(Y[PSI, 0])) - math.cos(float(Y[PSI, -1])))
    state = NeckState(pressure=P, line_load=P * setup.nominal_height, radial_load=radial_load,
                      gauss_energy=gauss,
                      collar_radius=ell * _control_radius(sol, prob),
                      neck_radius=neck,
                      bending_energy=2.0 * math.pi * kappa * bending,
                      area=2.0 * math.pi * ell ** 2 * area,
                      axial_force=2.0 * math.pi * kappa / ell * float(Y[ETA, -1]),
                      height=float(z[-1]), edge_tension=float(Y[LAM, 0]) * kappa / ell ** 2,
                      s=s_dim, r=r, z=z, psi=psi, H=H, tension=Y[LAM] * kappa / ell ** 2,
                      collar_density=phi_s, sol=sol, inner_neck=ell * _inner_neck(sol, prob))
    if reference is not None:
        if not prob.area:
            state.tension_work = setup.sigma * (state.area - reference.area)
        if setup.case == "tubule" and setup.height == "free":
            state.axial_work = -reference.axial_force * (state.height - reference.height)
    return state


@functools.lru_cache(maxsize=None)
def _unpinched_cached(setup: NeckSetup, tol: float) -> NeckState:
    prob = _Problem(setup, "force", pressure=0.0)
    if setup.case == "tubule" and setup.height == "free":
        fixed = _unpinched_cached(replace(setup, height="fixed"), tol)
        guess = fixed.sol
    elif setup.case == "base" and setup.tube_end == "fixed":     # the free end's shape solves it
        guess = _unpinched_cached(replace(setup, tube_end="free"), tol).sol
    else:
        guess = _reference_guess(prob)
    try:
        sol, _ = _solve(prob, guess, tol)
    except NeckSolveError as exc:
        raise NeckSolveError(f"{setup.case}: unpinched shape: {exc}") from exc
    state = _state(prob, sol)
    return _state(prob, sol, state)


def unpinched(setup: NeckSetup, tol: float = 1e-8) -> NeckState:
    """The shape at zero collar load (exact sphere, cylinder or catenoid where those apply)."""
    return _unpinched_cached(setup, tol)


def _guess_of(prob: _Problem, guess: Optional[NeckState], tol: float) -> _Sol:
    if guess is not None and guess.sol is not None:
        return guess.sol
    return unpinched(prob.setup, tol).sol


def solve_load(setup: NeckSetup, line_load: float, guess: Optional[NeckState] = None,
               tol: float = 1e-8) -> NeckState:
    """Force control: equilibrium under the collar line load P·h = line_load (pN/nm)."""
    ell = setup.length_unit
    P = line_load / setup.nominal_height * ell ** 3 / setup.kappa
    prob = _Problem(setup, "force", pressure=P)
    try:
        sol, _ = _solve(prob, _guess_of(prob, guess, tol), tol)
    except NeckSolveError as exc:
        raise NeckSolveError(f"{setup.case}: solve_load({line_load:g} pN/nm): {exc}") from exc
    return _state(prob, sol, unpinched(setup, tol))


def solve_radius(setup: NeckSetup, radius: float, guess: Optional[NeckState] = None,
                 tol: float = 1e-8) -> NeckState:
    """Displacement control: the radius at the collar centre is ``radius`` (nm); the load is computed."""
    prob = _Problem(setup, "radius", radius=radius / setup.length_unit)
    try:
        sol, _ = _solve(prob, _guess_of(prob, guess, tol), tol)
    except NeckSolveError as exc:
        raise NeckSolveError(f"{setup.case}: solve_radius({radius:g} nm): {exc}") from exc
    return _state(prob, sol, unpinched(setup, tol))


# --------------------------------------------------------------------------
# continuation through folds
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class LimitPoint:
    """A turning point of the (radius, load) curve.

    kind "load": a load maximum/minimum (force control snaps through; the
    stability under force control changes); kind "radius": a radius turning
    point (displacement control cannot pass it).
    """

    kind: str
    collar_radius: float        # nm
    constriction: float         # nm
    line_load: float            # pN/nm
    pressure: float             # pN/nm²
    energy: float               # pN nm
    index: int                  # curve point nearest to it
    radial_load: float = math.nan   # total radial force / 2π r_c (pN/nm)


@dataclass
class NeckCurve:
    """A traced constriction curve: states in curve order, force-control stability, limit points."""

    setup: NeckSetup
    states: List[NeckState]
    stable: List[bool]
    limits: List[LimitPoint]
    reference: NeckState
    #: why the trace ended: "collar radius" (reached radius_min), "load" (load_max), "height"
    #: (height_max), or "inner neck" (a neck away from the collar narrowed to radius_min first)
    stop: str = ""

    @property
    def constriction(self) -> np.ndarray:
        return self.reference.collar_radius - np.array([s.collar_radius for s in self.states])

    @property
    def line_load(self) -> np.ndarray:
        return np.array([s.line_load for s in self.states])

    @property
    def radial_load(self) -> np.ndarray:
        return np.array([s.radial_load for s in self.states])

    def stiffness(self, radial: bool = False) -> np.ndarray:
        """d(line load)/d(constriction) along the curve (pN/nm²), by central differences in curve order
        (``radial``: of the radial load, total radial force per neck circumference)."""
        c, load = self.constriction, (self.radial_load if radial else self.line_load)
        chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(c), np.diff(load)))])
        dc = np.gradient(c, chord)
        dl = np.gradient(load, chord)
        with np.errstate(divide="ignore", invalid="ignore"):
            return dl / dc


def _corrector(setup: NeckSetup, tol: float):
    def correct(last: CurvePoint, previous: CurvePoint, tangent: np.ndarray, step: float):
        chord = float(np.linalg.norm(last.coords - previous.coords))
        guess = _extrapolate(last.payload, previous.payload, step / chord)
        prob = _Problem(setup, "arclength", last=tuple(last.coords), tangent=tuple(tangent), step=step)
        try:
            sol, iterations = _solve(prob, guess, tol, max_nodes=int(NODE_GROWTH * guess.t.size))
        except NeckSolveError as exc:
            raise CorrectionFailed(str(exc)) from exc
        return CurvePoint(sol.coords(prob), sol), iterations <= EASY_ITERATIONS

    return correct


def _extrapolate(last: _Sol, previous: _Sol, factor: float) -> _Sol:
    """Secant predictor last + factor·(last − previous) on last's mesh."""
    prev = np.vstack([np.interp(last.t, previous.t, row) for row in previous.y])
    y = last.y + factor * (last.y - prev)
    lengths = tuple(a + factor * (a - b) for a, b in zip(last.lengths, previous.lengths))
    return _Sol(last.t, y, lengths, last.pressure + factor * (last.pressure - previous.pressure))


def _run(setup: NeckSetup, start: List[CurvePoint], radius_min: float, tol: float, step: float,
         step_max: float, load_max: float, progress, height_max: float = math.inf) -> List[CurvePoint]:
    ell = setup.length_unit
    r0 = start[0].coords[0]
    r_min = radius_min / ell
    load_cap = load_max * ell ** 2 / setup.kappa
    h_cap = height_max / ell

    layout = _Problem(setup, "force")
    # a neck away from the collar stops the trace when it is narrower than radius_min and than half
    # of the unpinched shape's own narrowest such neck (a tube's undulation is not a closing neck)
    inner_min = min(r_min, 0.5 * _inner_neck(start[0].payload, layout))

    def finished(p: CurvePoint) -> bool:
        return (p.coords[0] <= r_min or abs(p.coords[1]) >= load_cap
                or (p.coords.size > 2 and p.coords[2] >= h_cap)
                or _inner_neck(p.payload, layout) <= inner_min)

    def on_point(p: CurvePoint):
        if progress is not None:
            progress(min(1.0, max(0.0, (r0 - p.coords[0]) / (r0 - r_min))))

    try:
        return pseudo_arclength(start, _corrector(setup, tol), finished, step=step,
                                step_min=min(1e-6, step), step_max=step_max, on_point=on_point)
    except ContinuationError as exc:
        reached = exc.points[-1].coords[0] * ell if exc.points else float("nan")
        raise NeckSolveError(f"{setup.case}: continuation stuck at collar radius {reached:.6g} nm: {exc}") from exc


def _inner_neck(sol: _Sol, prob: _Problem) -> float:
    """Smallest local minimum of r farther than NECK_WINDOW from the collar centre (scaled; inf if none).

    The trace stops when it reaches the collar's target radius: a second neck that narrows away
    from the collar (the study's area-fixed base beyond its load maximum: below a bulb whose
    tension the radial collar force has made negative) closes the membrane as well, and following
    it further needs ever more nodes for a neck that is no longer the collar's.  The collar's own
    neck (within NECK_WINDOW of its centre, :func:`_neck_radius`) and the end points (the cap's
    pole hole, the tubule's tip hole: boundaries) are not counted.
    """
    nc = prob.nc
    s_parts, r_parts, offset = [], [], 0.0
    for k in range(prob.nseg):
        sk = _arc(prob, k, sol.t, sol.lengths[k])[0] + offset
        rk = sol.y[k * nc + R]
        order = np.argsort(sk)
        s_parts.append(sk[order] if k == 0 else sk[order][1:])          # the junction node once
        r_parts.append(rk[order] if k == 0 else rk[order][1:])
        offset += sol.lengths[k]
    s, r = np.concatenate(s_parts), np.concatenate(r_parts)
    s_c = sol.lengths[0] if prob.nseg == 2 else 0.0
    inner = np.nonzero((r[1:-1] < r[:-2]) & (r[1:-1] <= r[2:]))[0] + 1
    inner = inner[np.abs(s[inner] - s_c) * prob.ell > NECK_WINDOW]
    return float(np.min(r[inner])) if inner.size else math.inf


def _start(setup: NeckSetup, first_step: float, tol: float) -> List[CurvePoint]:
    ref = unpinched(setup, tol)
    prob0 = _Problem(setup, "force")
    p0 = CurvePoint(ref.sol.coords(prob0), ref.sol)
    prob = _Problem(setup, "radius", radius=p0.coords[0] - first_step)
    sol, _ = _solve(prob, ref.sol, tol)
    return [p0, CurvePoint(sol.coords(prob), sol)]


def _curve_length(points: Sequence[CurvePoint]) -> float:
    c = np.array([p.coords for p in points])
    return float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1)))


COARSE_STEP = 0.02
COARSE_STEP_MAX = 0.2
COARSE_TOL = 1e-4
FINE_MARGIN = 1.6          # fine steps = coarse length / (FINE_MARGIN·points): chords exceed steps


def _unpinched_stable(setup: NeckSetup, tol: float, dh: float = 0.5) -> bool:
    """Stability of the unpinched shape under force control (collar load and end loads fixed).

    Shapes with fixed ends are taken as stable (they are minima of the
    constrained energy).  The free-height tubule holds its tip by the fixed
    axial force F of the unpinched tubule of height L; along the one-parameter
    family of tethers F(h) (height h imposed) the energy at fixed force,
    E(h) − F h, has dE/dh = F(h) and second variation dF/dh, so the state is
    stable against changes of its height iff dF/dh > 0 (Derényi, Jülicher &
    Prost, PRL 88, 238101 (2002): F(h) overshoots and then oscillates about
    f0 = 2π√(2σκ) as h grows, so both signs occur).  dF/dh by a central
    difference over L ± dh (nm).
    """
    if not (setup.case == "tubule" and setup.height == "free"):
        return True
    fixed = replace(setup, height="fixed")
    up = unpinched(replace(fixed, length=setup.length + dh), tol).axial_force
    down = unpinched(replace(fixed, length=setup.length - dh), tol).axial_force
    return up > down


def trace_constriction(setup: NeckSetup, radius_min: float, points: int = 100, tol: float = 1e-8,
                       load_max: float = 1e3, progress: Optional[Callable[[float], None]] = None,
                       height_max: float = math.inf) -> NeckCurve:
    """Pseudo-arclength continuation of (collar radius, line load) from the unpinched shape.

    Continues until the collar radius falls to ``radius_min`` (nm), |line
    load| reaches ``load_max`` (pN/nm), or a neck away from the collar narrows
    to ``radius_min`` and to half its unpinched radius (:func:`_inner_neck`; ``NeckCurve.stop``
    says which), passing folds.  A coarse adaptive
    pass (tolerance COARSE_TOL = 1e-4) measures the curve length L; the fine pass uses
    steps ≤ L/points, so the curve has at least about ``points`` states.
    Failed steps are retried at half length (solvers.continuation); a stuck
    continuation raises NeckSolveError.  Limit points are located by a
    parabola through the three points around each turning point and solved
    there exactly (displacement control at the load extremum, force control
    at a radius extremum).  Stability under force control: the unpinched
    shape is stable, and it changes at each load limit point (exchange of
    stability at a fold of a one-parameter family); non-axisymmetric modes
    are not examined here.

    Free-height tubule (``setup.height == "free"``): the tip height z_tip is a
    third continuation coordinate, (r_c/ℓ, P h ℓ²/κ, z_tip/ℓ), so the curve is
    followed where the tip rises steeply at almost constant radius and load
    (the tubule lengthening at fixed axial force); the trace also stops when
    z_tip reaches ``height_max`` (nm).  Its unpinched shape is stable or not
    by :func:`_unpinched_stable`.
    """
    coarse = _run(setup, _start(setup, COARSE_STEP * 0.5, COARSE_TOL), radius_min, COARSE_TOL,
                  COARSE_STEP, COARSE_STEP_MAX, load_max, None, height_max)
    step = _curve_length(coarse) / (FINE_MARGIN * points)
    tangent0 = coarse[1].coords - coarse[0].coords
    tangent0 /= np.linalg.norm(tangent0)
    first = step * abs(float(tangent0[0]))           # the second start point one step along the curve
    fine = _run(setup, _start(setup, first, tol), radius_min, tol, step, step, load_max, progress, height_max)
    ref = unpinched(setup, tol)
    probf = _Problem(setup, "force")
    states = [_state(probf, p.payload, ref) for p in fine]
    limits = _limit_points(setup, states, ref, tol)
    stable, folds = [], 0
    start_stable = _unpinched_stable(setup, tol)
    load_folds = sorted(lp.index for lp in limits if lp.kind == "load")
    for i in range(len(states)):
        while folds < len(load_folds) and i > load_folds[folds]:
            folds += 1
        stable.append((folds % 2 == 0) == start_stable)
    if progress is not None:
        progress(1.0)
    last = states[-1]
    if last.collar_radius <= radius_min:
        stop = "collar radius"
    elif abs(last.line_load) >= load_max:
        stop = "load"
    elif setup.case == "tubule" and setup.height == "free" and last.height >= height_max:
        stop = "height"
    else:
        stop = "inner neck"
        logger.info("%s: stopped at collar radius %.4g nm: a neck away from the collar narrowed to %.4g nm "
                    "(radius_min %g nm)", setup.case, last.collar_radius, last.inner_neck, radius_min)
    return NeckCurve(setup, states, stable, limits, ref, stop)


def _vertex(x: np.ndarray, y: np.ndarray) -> float:
    """Abscissa of the extremum of the parabola through three points."""
    a, b, _ = np.polyfit(x, y, 2)
    return -b / (2.0 * a)


def _limit_points(setup: NeckSetup, states: List[NeckState], ref: NeckState, tol: float) -> List[LimitPoint]:
    radius = np.array([s.collar_radius for s in states])
    load = np.array([s.line_load for s in states])
    out = []
    for kind, series in (("load", load), ("radius", radius)):
        d = np.diff(series)
        for i in range(1, len(d)):
            if d[i - 1] * d[i] < 0:
                j = slice(i - 1, i + 2)
                x = radius[j] if kind == "load" else load[j]
                y = load[j] if kind == "load" else radius[j]
                with np.errstate(all="ignore"), warnings.catch_warnings():
                    # polyfit's RankWarning (np.RankWarning in numpy 1.x,
                    # np.exceptions.RankWarning in 2.x): a flat bracket is handled below
                    warnings.simplefilter("ignore")
                    x_star = _vertex(x, y)
                if not (np.isfinite(x_star) and x.min() <= x_star <= x.max()):
                    # the vertex of the local parabola must lie between its nodes (else the abscissa
                    # is itself near-stationary, e.g. the free-height tubule's spiral): keep the point
                    logger.info("%s: %s limit point near point %d: parabola vertex outside its bracket; "
                                "not refined", setup.case, kind, i)
                    st = states[i]
                    out.append(LimitPoint(kind, st.collar_radius, ref.collar_radius - st.collar_radius,
                                          st.line_load, st.pressure, st.energy, i, st.radial_load))
                    continue
                try:
                    if kind == "load":
                        st = solve_radius(setup, float(x_star), guess=states[i], tol=tol)
                    else:
                        st = solve_load(setup, float(x_star), guess=states[i], tol=tol)
                except (NeckSolveError, np.linalg.LinAlgError) as exc:
                    logger.warning("%s: limit point near point %d not refined: %s", setup.case, i, exc)
                    st = states[i]
                out.append(LimitPoint(kind, st.collar_radius, ref.collar_radius - st.collar_radius,
                                      st.line_load, st.pressure, st.energy, i, st.radial_load))
    return sorted(out, key=lambda lp: lp.index)


# --------------------------------------------------------------------------
# the study's collar: an area band placed at a height of the unpinched shape
# --------------------------------------------------------------------------
def area_collar(setup: NeckSetup, height: float, *, fraction: Optional[float] = None,
                area: Optional[float] = None, g: Optional[float] = None, width: Optional[float] = None,
                R0: Optional[float] = None, side: str = "below", tol: float = 1e-8) -> NeckSetup:
    """``setup`` with the study's collar (SI f_pinch): a band in the area from the first edge.

    The pinch point is where the unpinched shape (with the collar measured by height, at
    ``height`` nm) has height ``height``: its area from the first edge a_p (nm²) is the band's
    ``position``.  Band area: ``area`` (nm²) or ``fraction`` of the total area of that unpinched
    shape (the study's α_radial = α_tot/200).  Tanh width: ``width`` (nm²) or the study's g in
    α = a/(2π R0²): w = 2π R0²/g (weakforms.collar.study_width).
    """
    ref_setup = replace(setup, collar=replace(setup.collar, measure="height", position=height, side="centred",
                                              height=1.0, edge_width=0.25))
    ref = unpinched(ref_setup, tol)
    seg = 2.0 * math.pi * 0.5 * (ref.r[1:] + ref.r[:-1]) * np.diff(ref.s)
    a = np.concatenate([[0.0], np.cumsum(seg)])
    k = int(np.nonzero(ref.z >= height)[0][0]) if np.any(ref.z >= height) else -1
    if k <= 0:
        raise ValueError(f"collar height {height} nm is not on the unpinched {setup.case}")
    a_p = float(np.interp(height, ref.z[k - 1:k + 1], a[k - 1:k + 1]))
    band_area = area if area else fraction * ref.area
    w = width if width else collar_band.study_width(g, R0 if R0 else setup.radius)
    collar = replace(setup.collar, measure="area", position=a_p, height=band_area, edge_width=w, side=side)
    return replace(setup, collar=collar)
