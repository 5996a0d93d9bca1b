"""The exact Helfrich tube is an equilibrium of the discrete 3D problem (issue #2, §6, 2nd bullet).

Case (model.md §1, §4): κ = 160 pN·nm, boundary tension σ = 0.2 pN/nm, so the
equilibrium tube radius is R = √(κ/2σ) = 20 nm and the axial force
f0 = πκ/R + 2πσR = 2π√(2σκ) = 50.27 pN. Tube length L = 40 nm (2R), on the
annulus chart with the conformal log map (inner edge z = 0, outer edge z = −L).

Edge conditions, worked out from the energy
-------------------------------------------
Π(u, λ) = ∫ [W J + λ(J − 1) + W_s] dA0 + Π_IP + Π_rot (see weakforms.helfrich).
For the cylinder the membrane stress N^αβ = (λ + W) a^αβ − κ 2H b^αβ has
physical components N_zz = λ + κ/2R² and N_θθ = λ − κ/2R², no shear N_zθ, and
the bending moment M_νν = κ/R on an end circle; the transverse shear is zero.

* Radial equilibrium of the wall: N_θθ/R = 0 ⇒ λ = κ/2R² = σ. The exact tube
  carries the multiplier λ ≡ σ (the tension of the reservoir it was pulled
  from), and this is the initial guess.
* Ends clamped, n = e_r: ``rotation_condition_terms`` (Nitsche: −M_νν θ + penalty)
  on both edges. Its consistency term supplies the end moment κ/R, so the
  exact tube satisfies the discrete equations up to discretisation error.
* Axial positions fixed: u_z = 0 on both edges (Dirichlet). The in-plane edge
  traction of the exact tube is purely axial, N_zz ν = (λ + κ/2R²) ν = 2σ ν
  (pN/nm), i.e. a total f = 2πR·2σ = 2π√(2σκ): this is the *reaction* of the
  axial Dirichlet condition, which is how the axial force is measured here:
  f = Σ ∂Π/∂u_z over the z-dofs of an end (the consistent nodal reaction; equal
  and opposite at the two ends). No radial or circumferential edge traction
  acts on an exact tube end, so the enclosed-area traction of
  ``shell_cases.tube_energy`` gets σ_e = 0 (σ_e ≠ 0 would be a radial line load
  σ_e on the outer end: measured, σ_e = 0.2 gives f = 67.4 pN, a bulged end).
* Rigid modes: translations ⟂ z and the rotation about z are not fixed by the
  above; u_x = u_y = 0 on the inner end removes them (the exact tube has u = 0
  there, so this only adds a reaction that vanishes with h). The outer end
  stays free radially and circumferentially.

Shear stabilisation must be stiff enough (a finding of this test's design)
------------------------------------------------------------------------
The interior penalty (ακ/2h)θ² and the consistency term −{M_νν}θ are
nonlinear in u: their Hessian contains θ·∂²θ and M·∂²θ, which are
indefinite in *tangential* (in-plane) nodal motions, and the tube has M = κ/R
and θ = O(h²/R²) ≠ 0 on the P2 interpolant. Only the shear term W_s resists
those motions. Measured on the coarse tube (h3d = 8 nm, α = 8, 126 λ dofs),
negative eigenvalues of the tangent (a stable constrained state has exactly as
many as λ dofs):

    μ (pN/nm)   1e-3   1e-2   0.1   1     3     10    30
    negatives   322    309    240   151   127   126   126

(at μ = 1e-3 the most negative eigenvalue of the tangent reduced to the
constraint kernel grows with α: −10.9, −63.5, −314 at α = 8, 32, 128; the
unstable modes are mostly tangential and mesh-scale). With μ = 1e-3 Newton
diverges at the first step (‖F‖ 2.6e2 → 1.4e11). A dimensional estimate of the
threshold is μ ~ ακ/R² (= 3.2 pN/nm here, consistent with the table), so the
test uses μ = 10 pN/nm and checks the inertia (test_tube_tangent_is_stable_with_shear).
At the exact tube W_s and its gradient vanish (A-s measured from the exact
reference), so μ changes the answer only through the discretisation error:
measured reaction at h3d = 2 nm 50.200, 50.132, 50.016 pN for μ = 5, 10, 40.

Measured (h3d = 4 nm, 5489 dofs, μ = 10): Newton 4 iterations, ‖F‖ 256 →
2.7e-12; max|u| = 0.032 nm; radius 19.975–20.015 nm; reaction 50.298 pN
(+0.064 %). h3d = 2 nm (20604 dofs, the slow test): 50.132 pN (−0.27 %),
max|u| = 0.010 nm. Area-weighted mean λ: 0.2020 (h3d = 4), 0.1996 (h3d = 2);
nodal λ oscillates by about ±25 % around it on both meshes (not a boundary
layer; the mean converges, the nodal values do not). Sensitivity of the
reaction (pN):

    h3d = 4, α = 8:   μ = 5, 10, 20      → 50.381, 50.298, 50.208
    h3d = 4, μ = 10:  α = 8, 16, 32      → 50.298, 50.559, Newton diverges
    h3d = 4, μ = 20:  α = 8, 16          → 50.208, 50.567
    h3d = 2, μ = 20:  α = 8, 16          → 50.066, 50.014

so the 0.5 % tolerance holds for α = 8 and 5 ≤ μ ≤ 20 here; at h3d = 4 the
α-dependence (+0.7 % on doubling α) is larger than the force error itself
and it falls to 0.1 % at h3d = 2.
Runtime ≈ 7 s with a warm JIT cache (slow test: + 16 s); cold: + ≈ 50 s for
the tube Jacobian kernel, shared with tests/test_shell_forms.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import ufl
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from petsc4py import PETSc

import shell_cases as sc
from constrict import compat
from geometry import charts
from solvers.newton import NewtonSolver, default_options

KAPPA = 160.0  # pN·nm
SIGMA = 0.2  # pN/nm
RADIUS = math.sqrt(KAPPA / (2 * SIGMA))  # 20 nm
LENGTH = 40.0  # nm
AXIAL_FORCE = 2 * math.pi * math.sqrt(2 * SIGMA * KAPPA)  # 50.27 pN
SHEAR = 10.0  # pN/nm, see the module docstring
ALPHA = 8.0
NEWTON_ATOL = 1e-9  # residual rows are nodal forces (pN) and area errors (nm²)


class Tube:
    """The discrete tube problem on a cylinder shell of element size ``h3d`` (nm)."""

    def __init__(self, h3d: float, shear: float = SHEAR):
        self.shell = shell = sc.cylinder_shell(RADIUS, LENGTH, h3d)
        self.params = sc.params(shell.mesh, kappa=KAPPA, shear=shear, alpha=ALPHA)
        self.w = fem.Function(shell.W)
        self.w.x.array[shell.map_l] = SIGMA  # exact state: u = 0, λ = σ
        self.energy, self.residual, self.jacobian = sc.tube_forms(
            shell, self.w, self.params, sc.const(shell.mesh, 0.0))
        ft = shell.chart.facet_tags
        inner = compat.tag_indices(ft, charts.INNER)
        outer = compat.tag_indices(ft, charts.OUTER)
        sub = shell.W.sub(0)
        zero = PETSc.ScalarType(0.0)
        locate = lambda comp, facets: fem.locate_dofs_topological(sub.sub(comp), 1, facets)  # noqa: E731
        self.inner_z, self.outer_z = locate(2, inner), locate(2, outer)
        self.bcs = [fem.dirichletbc(zero, locate(c, inner), sub.sub(c)) for c in (0, 1)]
        self.bcs += [fem.dirichletbc(zero, self.inner_z, sub.sub(2)),
                     fem.dirichletbc(zero, self.outer_z, sub.sub(2))]
        self.free = np.ones(self.w.x.array.size, bool)
        for dofs in (locate(0, inner), locate(1, inner), self.inner_z, self.outer_z):
            self.free[dofs] = False

    def solve(self):
        solver = NewtonSolver(self.residual, self.jacobian, self.w, self.bcs, prefix="test_tube_",
                              options=default_options(rtol=1e-12, atol=NEWTON_ATOL, max_it=10))
        try:
            return solver.solve()
        finally:
            solver.destroy()

    def reactions(self) -> tuple[float, float]:
        """Axial force (pN) on the inner (z = 0) and outer (z = −L) ends, positive in tension."""
        r = sc.assemble_residual(self.residual)
        return float(np.sum(r[self.inner_z])), -float(np.sum(r[self.outer_z]))

    def free_residual_norm(self) -> float:
        return float(np.linalg.norm(sc.assemble_residual(self.residual)[self.free]))

    def mean_tension(self) -> float:
        """Area-weighted mean of λ (pN/nm)."""
        _, lam = ufl.split(self.w)
        one = sc.const(self.shell.mesh, 1.0)
        da = self.shell.ref.area_density
        return sc.scalar(lam * da * self.shell.dx) / sc.scalar(one * da * self.shell.dx)


def _check_equilibrium(tube: Tube, force_rtol: float):
    result = tube.solve()
    assert result.converged, result.reason_name
    assert result.iterations <= 6  # quadratic convergence from a state this close
    assert tube.free_residual_norm() < NEWTON_ATOL
    u = tube.w.x.array[tube.shell.map_u].reshape(-1, 3)
    X = tube.shell.X0.x.array.reshape(-1, 3) + u
    radius = np.hypot(X[:, 0], X[:, 1])
    assert np.abs(u).max() < 2.5e-3 * RADIUS  # the cylinder barely moves
    assert np.abs(radius / RADIUS - 1).max() < 1.5e-3
    assert abs(tube.mean_tension() / SIGMA - 1) < 0.02
    f_inner, f_outer = tube.reactions()
    assert abs(f_inner - f_outer) < 1e-8 * AXIAL_FORCE  # global axial balance
    assert abs(f_inner / AXIAL_FORCE - 1) < force_rtol, (f_inner, AXIAL_FORCE)
    return f_inner


def test_exact_tube_is_discrete_equilibrium():
    _check_equilibrium(Tube(4.0), force_rtol=5e-3)


@pytest.mark.slow
def test_exact_tube_is_discrete_equilibrium_fine():
    _check_equilibrium(Tube(2.0), force_rtol=5e-3)


def test_tube_tangent_is_stable_with_shear():
    """Inertia of the tangent at the exact tube (coarse mesh): exactly one negative
    eigenvalue per λ dof, i.e. positive definite on the constraint kernel (see above)."""
    tube = Tube(8.0)
    A = fem_petsc.assemble_matrix(tube.jacobian, tube.bcs)
    A.assemble()
    dense = A.convert("dense").getDenseArray().copy()  # a view of A's memory otherwise
    A.destroy()
    eig = np.linalg.eigvalsh(0.5 * (dense + dense.T))
    assert int(np.sum(eig < 0)) == tube.shell.map_l.size
