"""Shared builders for the 3D Helfrich shell tests (test_shell_forms, test_tube_equilibrium).

Everything here only *builds* charts, reference embeddings and UFL forms from
the modules under test (weakforms.helfrich, geometry.*, constrict.compat); it
does not re-implement any of their physics. Every parameter that enters a
form is a ``dolfinx.fem.Constant`` so that changing a value never triggers a
new JIT compile (and the same kernel is reused on every mesh of a refinement
series: FFCx kernels depend on the form's structure, not on the mesh).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ufl
import dolfinx.fem as fem
from petsc4py import PETSc

from constrict import compat
from geometry import charts, surfaces
from solvers.newton import assemble_scalar
from weakforms import helfrich as hf

# Quadrature degree of every form (the project's default, fem.quadrature_degree = 6).
QDEG = 6


def const(mesh, value) -> fem.Constant:
    return fem.Constant(mesh, PETSc.ScalarType(value))


def params(mesh, kappa=1.0, kappa_gauss=0.0, c0=0.0, shear=0.0, alpha=8.0) -> hf.HelfrichParameters:
    """HelfrichParameters made of Constants (α = 8: the P2 value of model.md §3)."""
    return hf.HelfrichParameters(kappa=const(mesh, kappa), kappa_gauss=const(mesh, kappa_gauss),
                                 c0=const(mesh, c0), shear=const(mesh, shear),
                                 alpha=const(mesh, alpha))


@dataclass
class Shell:
    """A chart with a P2 reference embedding X0 and the measures of the forms."""

    chart: object
    mesh: object
    V: object          # [P2]^3 space of X0
    X0: object         # fem.Function on V, P2 interpolant of the exact surface
    W: object          # mixed (u ∈ [P2]³, λ ∈ P1) space on the same chart
    map_u: np.ndarray  # W-dofs of V's dofs (V = W.sub(0).collapse())
    map_l: np.ndarray  # W-dofs of the P1 λ space
    dx: object
    dS: object
    ds: object
    nu: object         # chart facet normal
    ref: hf.Kinematics  # kinematics of X0

    def h_cell(self):
        """Reference element size in nm (as solvers/pulling3d.py: chart diameter × √(dA0/dξ))."""
        return ufl.CellDiameter(self.mesh) * ufl.sqrt(self.ref.area_density)

    def h_edge(self):
        h = self.h_cell()
        return 0.5 * (h("+") + h("-"))


def _shell(chart, embed, qdeg=QDEG) -> Shell:
    mesh = chart.mesh
    W = compat.dolfinx_space(mesh, compat.mixed_element(
        [compat.lagrange_element(mesh, 2, (3,)), compat.lagrange_element(mesh, 1)]))
    V, map_u = W.sub(0).collapse()
    _, map_l = W.sub(1).collapse()
    X0 = fem.Function(V)
    X0.interpolate(embed)
    md = {"quadrature_degree": qdeg}
    dx = ufl.Measure("dx", domain=mesh, metadata=md)
    dS = ufl.Measure("dS", domain=mesh, metadata=md)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=chart.facet_tags, metadata=md)
    return Shell(chart, mesh, V, X0, W, np.asarray(map_u), np.asarray(map_l), dx, dS, ds,
                 ufl.FacetNormal(mesh), hf.kinematics(X0))


def hemisphere_shell(size: float, radius: float, qdeg=QDEG) -> Shell:
    """Upper hemisphere of ``radius``: unit-disk chart (uniform size ``size``), stereographic map."""
    return _shell(charts.disk_chart(1.0, size), surfaces.hemisphere(radius), qdeg)


def cylinder_shell(radius: float, length: float, h3d: float, qdeg=QDEG) -> Shell:
    """Cylinder (radius, length) on an annulus chart with the conformal log map.

    Inner chart radius 1 (z = 0 there, the INNER edge), outer radius e^{L/R}
    (z = −L, the OUTER edge). Chart size h(ρ) = (h3d/R)·ρ gives isotropic
    elements of size ≈ h3d on the cylinder.
    """
    rho_out = surfaces.cylinder_length_to_chart(length, radius, 1.0)
    g = h3d / radius
    chart = charts.annulus_chart(1.0, rho_out, g * 1.0, g * rho_out, grading=g)
    return _shell(chart, surfaces.cylinder(radius, 1.0), qdeg)


def ip_energy(shell: Shell, kin: hf.Kinematics, p: hf.HelfrichParameters):
    """Interior-penalty energy Π_IP over all interior edges (a UFL form)."""
    return hf.interior_penalty_terms(hf.restricted(kin, "+"), hf.restricted(kin, "-"),
                                     shell.nu("+"), shell.nu("-"), p, shell.h_edge()) * shell.dS


def scalar(expr_form, optimize=False) -> float:
    """Assemble a scalar form compiled at -O0 (assembled a few times only)."""
    return assemble_scalar(compat.form(expr_form, optimize=optimize))


def fit_order(h, err) -> float:
    """Least-squares slope of log(err) against log(h)."""
    return float(np.polyfit(np.log(np.asarray(h)), np.log(np.abs(np.asarray(err))), 1)[0])


def radial_target(X0):
    """Unit radial direction e_r = (X, Y, 0)/√(X² + Y²) of the reference position (UFL)."""
    r = ufl.sqrt(X0[0] ** 2 + X0[1] ** 2)
    return ufl.as_vector([X0[0] / r, X0[1] / r, 0.0])


TWO_PI = 2.0 * math.pi


def perturbed_hemisphere(radius: float, amplitude: float = 0.15):
    """A non-symmetric smooth surface: the hemisphere map times 1 + a·sin(2ξ¹ + 1)cos(3ξ²)."""
    base = surfaces.hemisphere(radius)

    def embed(x):
        return base(x) * (1.0 + amplitude * np.sin(2 * x[0] + 1.0) * np.cos(3 * x[1]))

    return embed


def perturbed_hemisphere_shell(size: float, radius: float, qdeg=QDEG) -> Shell:
    return _shell(charts.disk_chart(1.0, size), perturbed_hemisphere(radius), qdeg)


def shell_energy(shell: Shell, w, p: hf.HelfrichParameters, *, interior_penalty=True,
                 rotation_tags=(), target_normal=None, sigma=None, sigma_tag=charts.OUTER):
    """Π(w) of a mixed state w = (u, λ) on ``shell``, assembled from the forms under test.

    Π = surface_energy + [Π_IP] + Σ_tags rotation_condition(target_normal)
        − σ ∮_{sigma_tag} enclosed_area_density      (the pieces of solvers/pulling3d.py).
    """
    u, lam = ufl.split(w)
    x = shell.X0 + u
    kin = hf.kinematics(x)
    energy = hf.surface_energy(kin, shell.ref, lam, p, shell.dx)
    if interior_penalty:
        energy = energy + ip_energy(shell, kin, p)
    for tag in rotation_tags:
        energy = energy + hf.rotation_condition_terms(kin, shell.nu, target_normal, p,
                                                      shell.h_cell()) * shell.ds(tag)
    if sigma is not None:
        energy = energy - sigma * hf.enclosed_area_density(x, kin, shell.nu) * shell.ds(sigma_tag)
    return energy


def tube_energy(shell: Shell, w, p: hf.HelfrichParameters, sigma_enclosed):
    """The energy structure shared by the FD tests and the tube equilibrium test.

    surface_energy + Π_IP + rotation conditions holding n = e_r (of the reference
    position) on both annulus edges − σ_e ∮_OUTER enclosed area. Both test files
    use exactly this UFL structure (only Constants and meshes differ), so the
    expensive Jacobian kernel (≈ 65 s of FFCx code generation on the first run)
    is generated once and then loaded from the JIT cache.
    """
    return shell_energy(shell, w, p, rotation_tags=(charts.INNER, charts.OUTER),
                        target_normal=radial_target(shell.X0), sigma=sigma_enclosed)


def tube_forms(shell: Shell, w, p, sigma_enclosed):
    """(energy, residual, jacobian) compiled at -O0 (see :func:`tube_energy`)."""
    energy = tube_energy(shell, w, p, sigma_enclosed)
    v = ufl.TestFunction(shell.W)
    dw = ufl.TrialFunction(shell.W)
    residual = ufl.derivative(energy, w, v)
    jacobian = ufl.derivative(residual, w, dw)
    return (compat.form(energy, optimize=False), compat.form(residual, optimize=False),
            compat.form(jacobian, optimize=False))


def assemble_residual(residual_form) -> np.ndarray:
    """The residual vector (no boundary conditions applied) as a numpy array."""
    import dolfinx.fem.petsc as fem_petsc

    b = fem_petsc.assemble_vector(residual_form)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = b.array.copy()
    b.destroy()
    return out
