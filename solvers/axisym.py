"""Axisymmetric Helfrich shape equations: pulling a tether from a flat annulus.

Physics and conventions
=======================
Units: lengths nm, forces pN, energies pN·nm, tension pN/nm.  Energy density
(standard Helfrich convention, H the *average* principal curvature)

    W = (κ/2)(2H − C0)² + κ_G K.

Geometry (Jülicher & Seifert, PRE 49, 4728 (1994); the study's supplement,
"Axisymmetric model").  The meridian is parametrised by arc length s from the
inner edge (the hole, r = r_h) to the outer edge (s = S):

    r' = cos ψ,   z' = sin ψ,   κ_ν = ψ',   κ_τ = sin ψ / r.

On a tether pulled upward the profile runs *down* the tube, ψ ≈ −π/2, so
ψ' + sin ψ/r < 0 there.  With the normal pointing away from the tube axis
(design note §1: H > 0 on a cylinder) the reported mean curvature is

    H = −(ψ' + sin ψ / r)/2,

and the spontaneous curvature C0 enters with that sign.  Internally the
bending moment is M = κ(ψ' + sin ψ/r − c) with c = −C0, so that W_bend = M²/2κ.

Euler–Lagrange equations (Jülicher & Seifert 1994, Lagrangian form).  With the
area multiplier λ (constant: no tangential force, uniform C0) and multipliers
γ(s), η(s) for r' = cos ψ, z' = sin ψ,

    ℒ = 2π r (W + λ) + γ (r' − cos ψ) + η (z' − sin ψ).

z is cyclic, so η is constant; the variation of the pulling work −F z(0)
gives η = −F (F > 0 pulls the inner edge up).  The ψ- and r-equations are

    (r M)' = M cos ψ + (γ sin ψ + F cos ψ)/2π,
    γ'     = 2π [ M²/2κ − M sin ψ / r + λ ],

and, since ℒ does not depend on s explicitly and S is free, the Hamiltonian

    ℋ = 2π r M ψ' + γ cos ψ − F sin ψ − 2π r (W + λ)

is conserved and vanishes (transversality for the free length S).  For a
cylinder of radius R (ψ = −π/2) ℋ = 0 gives F = πκ/R + 2πλR, minimal at
R = √(κ/2λ) with F = 2π√(2λκ) (Derényi, Jülicher & Prost, PRL 88, 238101
(2002)).  In traction mode the area a' = 2π r is an extra component (for
the constraint); otherwise the area, and always the bending energy
∫ 2π r M²/2κ ds, are Gauss–Legendre integrals of the collocation interpolant
(same O(h⁴) accuracy as the solution).  The
Gaussian term integrates exactly (Gauss–Bonnet for a surface of revolution):
∫K dA = 2π (cos ψ(0) − cos ψ(S)), which is zero for the flat-held edges here.

Boundary conditions
-------------------
inner edge (s = 0): r = r_h, ψ = 0, ℋ = 0; and z = h (displacement control)
    or z free with the force F given (force control: the natural condition is
    already η = −F).
outer edge (s = S): z = 0, ψ = 0, and

* ``edge="reservoir"``: r = R_p, λ = σ (area exchanged with a reservoir).
  E = ∫W dA + σ(A − A_flat) − F h.
* ``edge="traction"``: total area A = A_flat = π(R_p² − r_h²) fixed (λ is an
  unknown multiplier), outer radius free, the edge pulled outward by a
  traction σ per unit length.  E = ∫W dA − σπ(r_out² − R_p²) − F h.  The
  variation of r(S) gives the natural condition γ(S) = 2πσ r(S); with ℋ = 0
  at ψ = 0 this is the meridional stress balance

      λ + W − M κ_ν = σ,   i.e. (C0 = 0)  λ − (κ/2) ψ'(S)² = σ.

Numerics
--------
First-order system in the mesh variable t ∈ [0, 1] (s = S φ(t), see
:func:`_mesh_map`) with unknown parameters (S, F, λ as needed), solved by
:func:`scipy.integrate.solve_bvp` (4th-order Lobatto IIIA collocation,
Kierzenka & Shampine 2001) with analytic Jacobians of both the right-hand
side (``fun_jac``) and the boundary conditions (``bc_jac``).  Each converged
solution is remeshed by residual equidistribution (:func:`_remeshed`: nodes
are removed where the residual is far below tol as well as added where it is
close to it), and the remeshed solution is the guess of the next solve, so a
continuation step normally costs one Newton solve on a mesh of the size the
tolerance needs.  Everything is non-dimensionalised with the tube radius
ℓ = √(κ/2σ) and κ, so the plateau force is f = F ℓ/(2πκ) = 1.  The
force–height curve is followed by pseudo-arc-length continuation
(:mod:`solvers.continuation`) in the scaled coordinates (h/ℓ, F/f0), which
passes folds of either force control or displacement control; the
arc-length constraint is one of the BVP's boundary conditions.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Tuple

import numpy as np
from scipy.integrate import solve_bvp
from scipy.optimize import brentq

from .continuation import (ContinuationError, CorrectionFailed, CurvePoint,
                           arclength_residual, pseudo_arclength)

logger = logging.getLogger(__name__)

__all__ = ["PullingSetup", "AxisymState", "AxisymSolveError", "solve_height",
           "solve_force", "trace_force_height", "tether_plateau"]

EDGE_MODES = ("traction", "reservoir")

# solution components
R, Z, PSI, MOM, GAM, AREA = range(6)   # AREA only in traction mode
GAUSS_POINTS = 3             # Gauss–Legendre points per mesh interval for the energy/area integrals

MAX_NODES = 100_000          # solve_bvp node cap
INITIAL_NODES = 100          # initial mesh, uniform in the mesh variable t
LINEAR_HEIGHT = 0.05         # heights below LINEAR_HEIGHT·ℓ: flat guess is good enough
COARSE_STEP_MAX = 0.25       # largest coarse continuation step (scaled units)
COARSE_STEP_FIRST = 0.05
COARSE_TOL = 1e-6            # solve_bvp tolerance of the length-measuring coarse pass
STEP_MIN = 1e-7
EASY_ITERATIONS = 3          # solve_bvp iterations counted as an easy step
REMESH_TARGET = 0.5          # remesh converged solutions to residual ≈ REMESH_TARGET·tol (_remeshed)
REMESH_CLIP = 2.0            # largest change of an interval width per remesh
REMESH_MIN_INTERVALS = 60    # smallest remeshed mesh
BC_TOL_FACTOR = 10.0         # accepted bc residual / tol
CROSSING_TOL = 1e-10         # relative height tolerance of radius_at_height
COARSE_PROGRESS_SHARE = 0.2  # share of progress reported for the coarse pass


class AxisymSolveError(RuntimeError):
    """The axisymmetric boundary-value problem did not converge."""


@dataclass(frozen=True)
class PullingSetup:
    """Tube pulling from a flat annulus r_h ≤ r ≤ R_p (see module docstring)."""

    kappa: float            # pN nm, > 0
    sigma: float            # pN/nm, > 0
    patch_radius: float     # nm
    hole_radius: float = 0.2  # nm, 0 < hole_radius < patch_radius
    edge: str = "traction"  # "traction" | "reservoir"
    kappa_gauss: float = 0.0  # pN nm (enters the energy only)
    spontaneous_curvature: float = 0.0  # 1/nm, C0

    def __post_init__(self):
        if not self.kappa > 0 or not self.sigma > 0:
            raise ValueError("kappa and sigma must be positive")
        if not 0 < self.hole_radius < self.patch_radius:
            raise ValueError("need 0 < hole_radius < patch_radius")
        if self.edge not in EDGE_MODES:
            raise ValueError(f"edge must be one of {EDGE_MODES}, got {self.edge!r}")

    @property
    def length_unit(self) -> float:
        """ℓ = √(κ/2σ) (nm): the equilibrium tube radius."""
        return math.sqrt(self.kappa / (2.0 * self.sigma))

    @property
    def flat_area(self) -> float:
        """A_flat = π(R_p² − r_h²) (nm²)."""
        return math.pi * (self.patch_radius ** 2 - self.hole_radius ** 2)


def tether_plateau(setup: PullingSetup) -> Tuple[float, float]:
    """Long-tether force and radius (f0, R0) = (2π√(2σκ), √(κ/2σ)) (Derényi et al. 2002)."""
    return 2.0 * math.pi * math.sqrt(2.0 * setup.sigma * setup.kappa), setup.length_unit


# --------------------------------------------------------------------------
# internal, dimensionless representation
# --------------------------------------------------------------------------
def _stretch(setup: PullingSetup) -> float:
    """Mesh stretch β = ln(R_p/r_h) of the map s/S = φ(t) (see _mesh_map)."""
    return math.log(setup.patch_radius / setup.hole_radius)


def _mesh_map(t: np.ndarray, stretch: float) -> Tuple[np.ndarray, np.ndarray]:
    """φ(t) = (e^{βt} − 1)/(e^β − 1) and φ'(t): the mesh variable t ∈ [0, 1], s = S φ(t).

    Near the hole the shape varies on the scale of the distance from it
    (ln r, 1/r terms of the point-force solution), so the problem is smooth
    in t when r_h + s grows geometrically with t: β = ln(R_p/r_h) makes a flat
    annulus uniform in ln r near the hole.
    """
    if stretch == 0.0:
        return np.asarray(t, float), np.ones_like(t, dtype=float)
    scale = math.expm1(stretch)
    return np.expm1(stretch * t) / scale, stretch * np.exp(stretch * t) / scale


def _mesh_inverse(phi: np.ndarray, stretch: float) -> np.ndarray:
    """t = φ^{-1}(s/S)."""
    if stretch == 0.0:
        return np.asarray(phi, float).copy()
    return np.log1p(phi * math.expm1(stretch)) / stretch


@dataclass(frozen=True)
class _Bvp:
    """A converged solution in units of ℓ (length) and κ (energy).

    y rows: r, z, ψ, m = rM/κ, q = γ/2πκ and, in traction mode, a(s) = A(s)/2π.
    f = F/2πκ (so the plateau force is f = 1), lam = λ (in κ/ℓ²),
    area = A/2π and bending = ∫W_bend dA/2πκ over the whole profile.
    """

    t: np.ndarray
    y: np.ndarray
    arc_length: float
    force: float
    tension: float
    length_unit: float
    kappa: float
    stretch: float
    area: float = 0.0
    bending: float = 0.0

    def remapped(self, stretch: float) -> "_Bvp":
        """The same solution on the mesh variable of another stretch β."""
        if stretch == self.stretch:
            return self
        t = _mesh_inverse(_mesh_map(self.t, self.stretch)[0], stretch)
        t[0], t[-1] = 0.0, 1.0
        return _Bvp(t, self.y, self.arc_length, self.force, self.tension,
                    self.length_unit, self.kappa, stretch, self.area, self.bending)

    def rescaled(self, length_unit: float, kappa: float) -> "_Bvp":
        """The same solution in other units (guess for a different setup)."""
        if length_unit == self.length_unit and kappa == self.kappa:
            return self
        lr = self.length_unit / length_unit          # old/new length unit
        kr = self.kappa / kappa                      # old/new energy unit
        y = self.y.copy()
        y[R] *= lr
        y[Z] *= lr
        y[GAM] *= kr / lr
        if y.shape[0] > AREA:
            y[AREA] *= lr ** 2
        return _Bvp(self.t, y, self.arc_length * lr, self.force * kr / lr,
                    self.tension * kr / lr ** 2, length_unit, kappa, self.stretch,
                    self.area * lr ** 2, self.bending * kr)

    def with_components(self, count: int) -> "_Bvp":
        """Add (trapezoidal running area) or drop the area row to get ``count`` rows."""
        rows = self.y.shape[0]
        if rows == count:
            return self
        if count < rows:
            y = self.y[:count]
        else:
            ds = self.arc_length * np.diff(_mesh_map(self.t, self.stretch)[0])
            r = self.y[R]
            running = np.concatenate([[0.0], np.cumsum(0.5 * ds * (r[1:] + r[:-1]))])
            y = np.vstack([self.y, running])
        return _Bvp(self.t, y, self.arc_length, self.force, self.tension, self.length_unit,
                    self.kappa, self.stretch, self.area, self.bending)

    @property
    def height(self) -> float:
        return float(self.y[Z, 0])

    @property
    def coords(self) -> np.ndarray:
        """Continuation coordinates (h/ℓ, F/f0)."""
        return np.array([self.height, self.force])


@dataclass(frozen=True)
class _Problem:
    """One BVP: geometry (dimensionless), edge mode and control."""

    r_hole: float
    r_patch: float
    sigma: float
    c: float                  # internal spontaneous curvature, −C0 ℓ
    traction: bool
    stretch: float            # mesh stretch β
    control: str              # "height" | "force" | "arclength"
    height: float = 0.0
    force: float = 0.0
    # arc-length control: constraint τ·((h, f) − last) = step
    last: Tuple[float, float] = (0.0, 0.0)
    tangent: Tuple[float, float] = (1.0, 0.0)
    step: float = 0.0

    @property
    def half_flat_area(self) -> float:
        return 0.5 * (self.r_patch ** 2 - self.r_hole ** 2)

    @property
    def components(self) -> int:
        return AREA + 1 if self.traction else AREA

    @property
    def force_unknown(self) -> bool:
        return self.control != "force"

    def unpack(self, p: np.ndarray) -> Tuple[float, float, float]:
        """Parameter vector p → (S, f, λ)."""
        arc = p[0]
        k = 1
        if self.force_unknown:
            f = p[k]
            k += 1
        else:
            f = self.force
        lam = p[k] if self.traction else self.sigma
        return arc, f, lam

    def pack(self, arc: float, f: float, lam: float) -> np.ndarray:
        p = [arc]
        if self.force_unknown:
            p.append(f)
        if self.traction:
            p.append(lam)
        return np.array(p, float)


def _problem(setup: PullingSetup, control: str, **kw) -> _Problem:
    ell = setup.length_unit
    return _Problem(r_hole=setup.hole_radius / ell, r_patch=setup.patch_radius / ell,
                    sigma=setup.sigma * ell ** 2 / setup.kappa,
                    c=-setup.spontaneous_curvature * ell,
                    traction=setup.edge == "traction", stretch=_stretch(setup),
                    control=control, **kw)


def _rhs(prob: _Problem):
    """d y/dt = S φ'(t) · (shape equations), see module docstring (κ = 1, lengths in ℓ)."""

    def shape(y, p):
        arc, f, lam = prob.unpack(p)
        r, psi, m, q = y[R], y[PSI], y[MOM], y[GAM]
        sin, cos = np.sin(psi), np.cos(psi)
        u = m / r                                   # M/κ = 2H_int − c
        dy = np.empty_like(y)
        dy[R] = cos
        dy[Z] = sin
        dy[PSI] = (m - sin) / r + prob.c
        dy[MOM] = u * cos + q * sin + f * cos
        dy[GAM] = 0.5 * u * u - u * sin / r + lam
        if prob.traction:
            dy[AREA] = r
        return dy

    def fun(t, y, p):
        return (p[0] * _mesh_map(t, prob.stretch)[1]) * shape(y, p)

    def jac(t, y, p):
        arc, f, lam = prob.unpack(p)
        r, psi, m, q = y[R], y[PSI], y[MOM], y[GAM]
        sin, cos = np.sin(psi), np.cos(psi)
        u = m / r
        n = y.shape[1]
        nc = prob.components
        dfdy = np.zeros((nc, nc, n))
        dfdy[R, PSI] = -sin
        dfdy[Z, PSI] = cos
        dfdy[PSI, R] = -(m - sin) / r ** 2
        dfdy[PSI, PSI] = -cos / r
        dfdy[PSI, MOM] = 1.0 / r
        dfdy[MOM, R] = -u * cos / r
        dfdy[MOM, PSI] = -u * sin + q * cos - f * sin
        dfdy[MOM, MOM] = cos / r
        dfdy[MOM, GAM] = sin
        dfdy[GAM, R] = (-u * u + 2.0 * u * sin / r) / r
        dfdy[GAM, PSI] = -u * cos / r
        dfdy[GAM, MOM] = (u - sin / r) / r
        if prob.traction:
            dfdy[AREA, R] = 1.0
        dsdt = _mesh_map(t, prob.stretch)[1]
        base = dsdt * shape(y, p)
        columns = [base]
        if prob.force_unknown:
            col = np.zeros((nc, n))
            col[MOM] = cos
            columns.append(col)
        if prob.traction:
            col = np.zeros((nc, n))
            col[GAM] = 1.0
            columns.append(col)
        dfdp = np.stack([arc * dsdt * c if k else c for k, c in enumerate(columns)], axis=1)
        return (arc * dsdt) * dfdy, dfdp

    return fun, jac


def _hamiltonian(y: np.ndarray, f: float, lam: float, c: float) -> np.ndarray:
    """ℋ/2πκ = m ψ' + q cos ψ − f sin ψ − r (W/κ + λ); conserved, zero on solutions."""
    r, psi, m, q = y[R], y[PSI], y[MOM], y[GAM]
    u = m / r
    dpsi = (m - np.sin(psi)) / r + c
    return m * dpsi + q * np.cos(psi) - f * np.sin(psi) - r * (0.5 * u * u + lam)


def _bc(prob: _Problem):
    """Boundary conditions (module docstring) as residuals for solve_bvp."""

    def bc(ya, yb, p):
        arc, f, lam = prob.unpack(p)
        res = [ya[R] - prob.r_hole, ya[PSI], _hamiltonian(ya, f, lam, prob.c)]
        if prob.traction:
            res.append(ya[AREA])
        if prob.control == "height":
            res.append(ya[Z] - prob.height)
        elif prob.control == "arclength":
            res.append(arclength_residual(np.array([ya[Z], f]), np.array(prob.last),
                                          np.array(prob.tangent), prob.step))
        res += [yb[Z], yb[PSI]]
        if prob.traction:
            res += [yb[GAM] - prob.sigma * yb[R], yb[AREA] - prob.half_flat_area]
        else:
            res.append(yb[R] - prob.r_patch)
        return np.array(res, float)

    def bc_jac(ya, yb, p):
        """Analytic ∂(bc)/∂(ya, yb, p), row for row as in ``bc``.

        ℋ/2πκ = m ψ' + q cos ψ − f sin ψ − r(u²/2 + λ) with u = m/r and
        ψ' = (m − sin ψ)/r + c gives ∂ℋ/∂r = −m(m − sin ψ)/r² + u²/2 − λ,
        ∂ℋ/∂ψ = −m cos ψ/r − q sin ψ − f cos ψ, ∂ℋ/∂m = ψ', ∂ℋ/∂q = cos ψ,
        ∂ℋ/∂f = −sin ψ, ∂ℋ/∂λ = −r.
        """
        arc, f, lam = prob.unpack(p)
        nc = prob.components
        k = p.size
        rows = nc + k
        da, db, dp = np.zeros((rows, nc)), np.zeros((rows, nc)), np.zeros((rows, k))
        i_f = 1 if prob.force_unknown else None
        i_lam = k - 1 if prob.traction else None
        r, psi, m, q = ya[R], ya[PSI], ya[MOM], ya[GAM]
        sin, cos = math.sin(psi), math.cos(psi)
        u = m / r
        da[0, R] = 1.0
        da[1, PSI] = 1.0
        da[2, R] = -m * (m - sin) / r ** 2 + 0.5 * u * u - lam
        da[2, PSI] = -m * cos / r - q * sin - f * cos
        da[2, MOM] = (m - sin) / r + prob.c
        da[2, GAM] = cos
        if i_f is not None:
            dp[2, i_f] = -sin
        if i_lam is not None:
            dp[2, i_lam] = -r
        row = 3
        if prob.traction:
            da[row, AREA] = 1.0
            row += 1
        if prob.control == "height":
            da[row, Z] = 1.0
            row += 1
        elif prob.control == "arclength":
            da[row, Z] = prob.tangent[0]
            dp[row, i_f] = prob.tangent[1]
            row += 1
        db[row, Z] = 1.0
        db[row + 1, PSI] = 1.0
        row += 2
        if prob.traction:
            db[row, GAM] = 1.0
            db[row, R] = -prob.sigma
            db[row + 1, AREA] = 1.0
        else:
            db[row, R] = 1.0
        return da, db, dp

    bc.jac = bc_jac
    return bc


def _solve(prob: _Problem, guess: _Bvp, tol: float) -> Tuple[_Bvp, int]:
    """Solve one BVP from a guess; returns (solution, solve_bvp iterations).

    Raises AxisymSolveError unless solve_bvp reports status 0, the collocation
    and boundary residuals are within tolerance, r > 0 and S > 0.
    """
    fun, jac = _rhs(prob)
    bc = _bc(prob)
    guess = guess.remapped(prob.stretch).with_components(prob.components)
    p0 = prob.pack(guess.arc_length, guess.force, guess.tension)
    with np.errstate(all="ignore"):
        try:
            sol = solve_bvp(fun, bc, guess.t, guess.y, p=p0, fun_jac=jac, bc_jac=bc.jac, tol=tol,
                            max_nodes=MAX_NODES, bc_tol=tol)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            raise AxisymSolveError(f"solve_bvp raised: {exc}") from exc
    if sol.status != 0 or not sol.success:
        raise AxisymSolveError(f"solve_bvp did not converge (status {sol.status}: {sol.message})")
    arc, f, lam = prob.unpack(sol.p)
    bc_res = float(np.max(np.abs(bc(sol.y[:, 0], sol.y[:, -1], sol.p))))
    rms = float(np.max(sol.rms_residuals))
    if not (np.all(np.isfinite(sol.y)) and rms <= tol and bc_res <= BC_TOL_FACTOR * tol):
        raise AxisymSolveError(f"unconverged solution (rms residual {rms:.2e}, bc residual {bc_res:.2e})")
    if arc <= 0 or np.min(sol.y[R]) <= 0:
        raise AxisymSolveError("unphysical solution (non-positive radius or length)")
    area, bending = _integrals(sol, prob)
    t, y = _remeshed(sol, tol)
    out = _Bvp(t, y, float(arc), float(f), float(lam), guess.length_unit, guess.kappa,
               prob.stretch, area, bending)
    return out, int(sol.niter)


def _integrals(sol, prob: _Problem) -> Tuple[float, float]:
    """Area/2π = ∫ r ds and bending energy/2πκ = ∫ r (M/κ)²/2 ds = ∫ m²/2r ds.

    Gauss–Legendre quadrature (GAUSS_POINTS per interval) of the collocation
    interpolant; its O(h⁴) accuracy matches that of the solution.
    """
    nodes, weights = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    a, b = sol.x[:-1, None], sol.x[1:, None]
    t = (0.5 * (a + b) + 0.5 * (b - a) * nodes).ravel()
    w = (0.5 * (b - a) * weights).ravel()
    y = sol.sol(t)
    dsdt = sol.p[0] * _mesh_map(t, prob.stretch)[1]
    r, m = y[R], y[MOM]
    area = float(np.sum(w * dsdt * r))
    if prob.traction:
        area = float(sol.y[AREA, -1])          # exact under the constraint
    bending = float(np.sum(w * dsdt * 0.5 * m * m / r))
    return area, bending


def _remeshed(sol, tol: float) -> Tuple[np.ndarray, np.ndarray]:
    """A new mesh on which the collocation residual is about REMESH_TARGET·tol everywhere.

    Residual equidistribution (the classical mesh-selection idea, cf.
    Ascher, Mattheij & Russell, *Numerical Solution of Boundary Value
    Problems for ODEs*, SIAM 1995, the chapter on mesh selection; the
    residual measure is that of Kierzenka & Shampine, ACM TOMS 27, 299
    (2001), used by solve_bvp).  The rms relative residual ρ_i that
    solve_bvp reports on interval i of width h_i scales as h_i³ for its
    cubic-spline (Lobatto IIIA) collocation — checked here: re-solving a
    remeshed state gives ρ_i/tol = 0.49–0.50 on every interval — so the
    width that gives the target residual ρ* = REMESH_TARGET·tol is

        w_i = h_i (ρ*/ρ_i)^{1/3},   clipped to [h_i/REMESH_CLIP, REMESH_CLIP·h_i].

    The node density 1/w (piecewise constant; on each interval the largest
    of its own and its two neighbours' values, against noise in ρ_i) is
    integrated, N(t) = ∫₀ᵗ dt'/w, and the new nodes are N⁻¹(j N(1)/n),
    j = 0 … n, n = ⌈N(1)⌉ (at least REMESH_MIN_INTERVALS).  Unlike
    solve_bvp's own refinement (which only inserts nodes, so meshes only
    grew along a continuation) this also removes nodes where the residual
    is far below tol, and the target below tol lets the next continuation
    step usually converge on the mesh it is given (one Newton solve instead
    of two).  Values at the new
    nodes come from the solution's own C¹ collocation interpolant.
    """
    x = sol.x
    h = np.diff(x)
    rho = np.maximum(sol.rms_residuals, 1e-300)
    ratio = np.clip((REMESH_TARGET * tol / rho) ** (1.0 / 3.0), 1.0 / REMESH_CLIP, REMESH_CLIP)
    density = 1.0 / (h * ratio)
    # smooth the (noisy) residual estimate: max over an interval and its neighbours
    smooth = density.copy()
    smooth[1:] = np.maximum(smooth[1:], density[:-1])
    smooth[:-1] = np.maximum(smooth[:-1], density[1:])
    cumulative = np.concatenate([[0.0], np.cumsum(smooth * h)])
    n = max(REMESH_MIN_INTERVALS, int(math.ceil(cumulative[-1])))
    t = np.interp(np.linspace(0.0, cumulative[-1], n + 1), cumulative, x)
    t[0], t[-1] = x[0], x[-1]
    return t, sol.sol(t)


def _flat(setup: PullingSetup, height: float = 0.0, force: float = 0.0) -> _Bvp:
    """Flat annulus (exact solution for h = F = 0) in units of ℓ, κ; z linear in t if height ≠ 0."""
    ell = setup.length_unit
    r_h, r_p = setup.hole_radius / ell, setup.patch_radius / ell
    sigma = setup.sigma * ell ** 2 / setup.kappa
    stretch = _stretch(setup)
    t = np.linspace(0.0, 1.0, INITIAL_NODES)
    radii = r_h + (r_p - r_h) * _mesh_map(t, stretch)[0]
    y = np.zeros((AREA + 1, t.size))
    y[R] = radii
    y[Z] = height * (1.0 - t)
    y[GAM] = sigma * radii
    y[AREA] = 0.5 * (radii ** 2 - r_h ** 2)
    return _Bvp(t, y, r_p - r_h, force, sigma, ell, setup.kappa, stretch,
                0.5 * (r_p ** 2 - r_h ** 2), 0.0)


def _extrapolate(last: _Bvp, previous: _Bvp, factor: float) -> _Bvp:
    """Secant predictor last + factor·(last − previous), on last's mesh."""
    previous = previous.remapped(last.stretch).with_components(last.y.shape[0])
    prev_y = np.vstack([np.interp(last.t, previous.t, row) for row in previous.y])
    y = last.y + factor * (last.y - prev_y)
    y[R] = np.maximum(y[R], last.y[R, 0])
    return _Bvp(last.t, y, last.arc_length + factor * (last.arc_length - previous.arc_length),
                last.force + factor * (last.force - previous.force),
                last.tension + factor * (last.tension - previous.tension),
                last.length_unit, last.kappa, last.stretch, last.area, last.bending)


# --------------------------------------------------------------------------
# public state
# --------------------------------------------------------------------------
@dataclass
class AxisymState:
    """One equilibrium (dimensional).  ``bvp`` holds the internal solution (guess for later solves)."""

    height: float
    force: float
    s: np.ndarray
    r: np.ndarray
    z: np.ndarray
    psi: np.ndarray
    H: np.ndarray
    tension: float
    area: float
    outer_radius: float
    bending_energy: float
    tension_work: float
    energy: float
    neck_radius: float
    bvp: Optional[_Bvp] = field(default=None, repr=False, compare=False)

    def radius_at_height(self, z: float) -> float:
        """r where the profile first crosses height z, going from the inner edge outward (nm).

        Cubic Hermite interpolation in s with the exact slopes r' = cos ψ,
        z' = sin ψ (the same interpolant solve_bvp uses).  Raises ValueError
        if the profile does not reach z.
        """
        dz = self.z - z
        dz[np.abs(dz) <= CROSSING_TOL * max(1.0, float(np.ptp(self.z)))] = 0.0
        hits = np.nonzero(np.sign(dz[:-1]) * np.sign(dz[1:]) <= 0)[0]
        if hits.size == 0:
            raise ValueError(f"the profile does not cross z = {z} nm")
        i = int(hits[0])
        s0, s1 = self.s[i], self.s[i + 1]
        if dz[i] == 0.0:
            return float(self.r[i])
        if dz[i + 1] == 0.0:
            return float(self.r[i + 1])

        def hermite(values, slopes, s):
            h = s1 - s0
            x = (s - s0) / h
            h00, h10 = 2 * x ** 3 - 3 * x ** 2 + 1, x ** 3 - 2 * x ** 2 + x
            h01, h11 = -2 * x ** 3 + 3 * x ** 2, x ** 3 - x ** 2
            return (h00 * values[0] + h10 * h * slopes[0] + h01 * values[1] + h11 * h * slopes[1])

        zs, zd = self.z[i:i + 2], np.sin(self.psi[i:i + 2])
        rs, rd = self.r[i:i + 2], np.cos(self.psi[i:i + 2])
        s_hit = brentq(lambda s: hermite(zs, zd, s) - z, s0, s1, xtol=1e-14 * max(1.0, s1))
        return float(hermite(rs, rd, s_hit))


def _neck_radius(r: np.ndarray, z: np.ndarray, psi: np.ndarray, height: float) -> float:
    """Smallest r above half height, past the cap.

    The cap is the part of the profile from the hole to the first point where
    the tangent is vertical (ψ ≤ −π/2); the neck radius is min r over the rest
    of the profile with z > h/2.  nan if no tube has formed (the profile never
    becomes vertical) or no such point exists.
    """
    vertical = np.nonzero(psi <= -0.5 * math.pi)[0]
    if height <= 0 or vertical.size == 0:
        return math.nan
    rest = np.arange(vertical[0], r.size)
    upper = rest[z[rest] > 0.5 * height]
    return float(np.min(r[upper])) if upper.size else math.nan


def _state(setup: PullingSetup, sol: _Bvp) -> AxisymState:
    """Dimensional AxisymState from an internal solution."""
    sol = sol.rescaled(setup.length_unit, setup.kappa)
    ell, kappa = setup.length_unit, setup.kappa
    y = sol.y
    r, z, psi = ell * y[R], ell * y[Z], y[PSI].copy()
    curv = y[MOM] / y[R]                                   # (2H_int − c) ℓ
    H = -0.5 * curv / ell + 0.5 * setup.spontaneous_curvature
    area = 2.0 * math.pi * ell ** 2 * sol.area
    gauss = 2.0 * math.pi * (math.cos(psi[0]) - math.cos(psi[-1]))
    bending = 2.0 * math.pi * kappa * sol.bending + setup.kappa_gauss * gauss
    r_out = float(r[-1])
    if setup.edge == "reservoir":
        work = setup.sigma * (area - setup.flat_area)
    else:
        work = -setup.sigma * math.pi * (r_out ** 2 - setup.patch_radius ** 2)
    height = float(z[0])
    return AxisymState(height=height, force=2.0 * math.pi * kappa / ell * sol.force,
                       s=ell * sol.arc_length * _mesh_map(sol.t, sol.stretch)[0], r=r, z=z, psi=psi, H=H,
                       tension=sol.tension * kappa / ell ** 2, area=area, outer_radius=r_out,
                       bending_energy=bending, tension_work=work, energy=bending + work,
                       neck_radius=_neck_radius(r, z, psi, height), bvp=sol)


def _guess(setup: PullingSetup, guess: Optional[AxisymState], height=0.0, force=0.0) -> _Bvp:
    if guess is None or guess.bvp is None:
        return _flat(setup, height / setup.length_unit, force / tether_plateau(setup)[0])
    return guess.bvp.rescaled(setup.length_unit, setup.kappa)


# --------------------------------------------------------------------------
# public solvers
# --------------------------------------------------------------------------
def solve_height(setup: PullingSetup, height: float, guess: Optional[AxisymState] = None,
                 tol: float = 1e-8) -> AxisymState:
    """Displacement control: equilibrium with z(inner edge) = height (nm); the force is computed.

    Without a guess, small heights start from the flat state and larger ones
    from a coarse continuation from the flat state.
    """
    ell = setup.length_unit
    prob = _problem(setup, "height", height=height / ell)
    if guess is None and abs(height) > LINEAR_HEIGHT * ell:
        points = _coarse_trace(setup, height, tol)
        start = _bracketing(points, height / ell)
    else:
        start = _guess(setup, guess, height=height)
    try:
        sol, _ = _solve(prob, start, tol)
    except AxisymSolveError as exc:
        raise AxisymSolveError(f"solve_height(h = {height:g} nm): {exc}") from exc
    return _state(setup, sol)


def solve_force(setup: PullingSetup, force: float, guess: Optional[AxisymState] = None,
                tol: float = 1e-8) -> AxisymState:
    """Force control: equilibrium under axial force ``force`` (pN); the height is computed.

    Newton from ``guess`` (default: the flat state, adequate for small
    forces).  The force–height curve is not monotone (overshoot), so the
    branch found is the one near the guess; raises AxisymSolveError if none.
    """
    f0 = tether_plateau(setup)[0]
    prob = _problem(setup, "force", force=force / f0)
    start = _guess(setup, guess, force=force)
    try:
        sol, _ = _solve(prob, start, tol)
    except AxisymSolveError as exc:
        raise AxisymSolveError(f"solve_force(F = {force:g} pN): no solution near the guess: {exc}") from exc
    return _state(setup, sol)


# --------------------------------------------------------------------------
# continuation
# --------------------------------------------------------------------------
def _corrector(setup: PullingSetup, tol: float):
    """Corrector for solvers.continuation: one BVP with the arc-length constraint."""

    def correct(last: CurvePoint, previous: CurvePoint, tangent: np.ndarray, step: float):
        chord = float(np.linalg.norm(last.coords - previous.coords))
        guess = _extrapolate(last.payload, previous.payload, step / chord)
        prob = _problem(setup, "arclength", last=tuple(last.coords), tangent=tuple(tangent), step=step)
        try:
            sol, iterations = _solve(prob, guess, tol)
        except AxisymSolveError as exc:
            raise CorrectionFailed(str(exc)) from exc
        return CurvePoint(sol.coords, sol), iterations <= EASY_ITERATIONS

    return correct


def _start_points(setup: PullingSetup, first_height: float, tol: float) -> List[CurvePoint]:
    """Flat state and a (linear-regime) displaced state at first_height (scaled)."""
    flat = _flat(setup)
    prob = _problem(setup, "height", height=first_height)
    second, _ = _solve(prob, _flat(setup, first_height), tol)
    return [CurvePoint(flat.coords, flat), CurvePoint(second.coords, second)]


def _run(setup: PullingSetup, start: List[CurvePoint], height_max: float, tol: float, *,
         step: float, step_max: float, progress: Optional[Callable[[float], None]],
         share: Tuple[float, float]) -> List[CurvePoint]:
    """Continue from ``start`` until the height reaches height_max (scaled)."""
    ell = setup.length_unit

    def on_point(point: CurvePoint):
        if progress is not None:
            fraction = min(1.0, max(0.0, point.coords[0] / height_max))
            progress(share[0] + share[1] * fraction)

    try:
        return pseudo_arclength(start, _corrector(setup, tol),
                                lambda p: p.coords[0] >= height_max,
                                step=step, step_min=min(STEP_MIN, step), step_max=step_max,
                                on_point=on_point)
    except ContinuationError as exc:
        reached = exc.points[-1].coords[0] * ell if exc.points else 0.0
        raise AxisymSolveError(f"continuation stuck at height {reached:.6g} nm "
                               f"(target {height_max * ell:.6g} nm): {exc}") from exc


def _coarse_trace(setup: PullingSetup, height: float, tol: float,
                  progress: Optional[Callable[[float], None]] = None,
                  share: Tuple[float, float] = (0.0, 1.0)) -> List[CurvePoint]:
    """Adaptive-step continuation from the flat state to ``height`` (nm)."""
    h_max = height / setup.length_unit
    first = min(COARSE_STEP_FIRST, 0.5 * h_max)
    start = _start_points(setup, first, tol)
    return _run(setup, start, h_max, tol, step=COARSE_STEP_FIRST, step_max=COARSE_STEP_MAX,
                progress=progress, share=share)


def _bracketing(points: List[CurvePoint], h: float) -> _Bvp:
    """Payload of the first point with height ≥ h (scaled), or the last one."""
    for point in points:
        if point.coords[0] >= h:
            return point.payload
    return points[-1].payload


def _length_to(points: List[CurvePoint], h: float) -> float:
    """Polyline length (scaled coordinates) from the first point to height h."""
    coords = np.array([p.coords for p in points])
    total = 0.0
    for a, b in zip(coords[:-1], coords[1:]):
        seg = float(np.linalg.norm(b - a))
        if b[0] >= h:
            frac = (h - a[0]) / (b[0] - a[0]) if b[0] != a[0] else 1.0
            return total + frac * seg
        total += seg
    return total


def trace_force_height(setup: PullingSetup, height_max: float, points: int = 200,
                       tol: float = 1e-8,
                       progress: Optional[Callable[[float], None]] = None) -> List[AxisymState]:
    """Force–height curve from the flat state to height_max (nm), passing folds.

    Two passes of pseudo-arc-length continuation in (h/ℓ, F/f0): an adaptive
    coarse pass measures the curve length L to height_max; a fine pass with
    constant step L/(points + 1) then gives at least ``points`` states evenly
    spread in arc length; the last state is solved exactly at height_max
    (displacement control).  ``progress(fraction)`` is called as it goes.
    Raises AxisymSolveError naming the height reached if continuation is stuck.
    """
    if points < 2:
        raise ValueError("points must be >= 2")
    if not height_max > 0:
        raise ValueError("height_max must be positive")
    ell = setup.length_unit
    h_max = height_max / ell
    # the coarse pass only measures the curve length: a looser tolerance is enough
    coarse = _coarse_trace(setup, height_max, max(tol, COARSE_TOL), progress,
                           (0.0, COARSE_PROGRESS_SHARE))
    length = _length_to(coarse, h_max)
    step = length / (points + 1)
    tangent0 = coarse[1].coords - coarse[0].coords
    tangent0 /= np.linalg.norm(tangent0)
    start = _start_points(setup, step * tangent0[0], tol)
    fine = _run(setup, start, h_max, tol, step=step, step_max=step, progress=progress,
                share=(COARSE_PROGRESS_SHARE, 1.0 - COARSE_PROGRESS_SHARE))
    # replace the point past height_max by the exact end point
    last = fine.pop()
    end, _ = _solve(_problem(setup, "height", height=h_max), last.payload, tol)
    states = [_state(setup, p.payload) for p in fine] + [_state(setup, end)]
    if len(states) < points:
        logger.warning("trace_force_height: %d states (< %d requested)", len(states), points)
    if progress is not None:
        progress(1.0)
    return states
