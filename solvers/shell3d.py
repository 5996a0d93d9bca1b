"""A generic 3D Helfrich fluid shell on the conformal chart of a surface of revolution.

The model is composed of parts, each chosen per case:

* a **surface**: the chart (:func:`geometry.charts.ring_annulus_chart`, with
  the collar's material ring as mesh edges) and the reference embedding X0 of
  a meridian (:class:`geometry.surfaces.RevolvedProfile`), so any
  axisymmetric equilibrium can be the start;
* **energy terms** (:mod:`weakforms.helfrich`): Helfrich bending, the
  tension multiplier λ ∈ P1 of area incompressibility J = 1 (Taylor–Hood with
  u ∈ [P2]³), shear stabilisation measured from the last converged state, and
  the C0 interior penalty;
* **edge conditions** per chart edge (:class:`EdgeCondition`): clamped
  (u = 0) and/or normal held at the reference normal (the rotation condition
  of :func:`weakforms.helfrich.rotation_condition_terms`);
* **loads** with ``update(value)``: the collar band (:class:`CollarLoad`);
* **controls**: the collar pressure given (load control, SNES Newton) or the
  collar radius given with the pressure unknown (displacement control,
  :class:`solvers.newton.BorderedNewton`); the continuation
  (:mod:`solvers.continuation`) knows nothing of either.

Total potential (radial collar, density per reference area; model.md §3):

    Π(u, λ) = ∫ [W J + λ(J − 1) + W_s] dA0 + Π_IP + Π_edges + P ∫ φ(m0) r(X) dA0,

with r(X) = √(X² + Y²): its variation P∫ φ e_r·δu dA0 is the radial collar
force −Pφ e_r per reference area (the study's code; conservative). The
normal collar (force −Pφ n, a follower load) enters the residual only. φ is
the band of :mod:`weakforms.collar` in a reference coordinate m0 along the
meridian (arc length or area from the first edge): a material band, the 3D
twin of the axisymmetric collar of measure "area" (with J = 1 the material
and the current area coordinates agree). The line load is P·h, h the band's
height in reference arc length.

Shear stabilisation (Sauer et al. 2017, updated reference, as
:mod:`solvers.pulling3d`): W_s = (μ/2)(I1/J − 2) measured from the last
converged state, with μ = μ0 + c α κ |b|² growing with the curvature of that
state, because the C0 penalty terms make the tangent indefinite in
tangential motions for μ below about ακ/R² on a tube of radius R (measured
here: a uniform μ = 1 pN/nm on the R = 20 nm tube, where ακ/R² = 3.2 pN/nm,
stalled Newton at r_c ≈ 17.9 nm on the quick mesh). With
``shear_projection = "tangential"`` its virtual work is taken on the
tangential part of the test function only, so it cannot push the shape
normally (the tangent is then not symmetric). Each step is followed by
``relax_passes`` re-solves with the reference moved to the converged state
(:meth:`ShellModel.solve_at`); the bias left after them is path-dependent
and measured (tests/test_neck3d.py, benchmarks/neck3d.md).
"""
from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
import ufl
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from petsc4py import PETSc

from constrict import compat
from constrict.fields import Surface, gather_p2_surface
from geometry import charts
from solvers.newton import Border, BorderedNewton, NewtonResult, NewtonSolver, assemble_scalar, default_options
from weakforms import collar as collar_band
from weakforms import helfrich as hf

log = logging.getLogger(__name__)

__all__ = ["EdgeCondition", "BandLoad", "CollarLoad", "ShellModel", "PETSC_PREFIX", "fourier_amplitudes", "shell_surface"]

#: PETSc options prefix of the 3D neck solver: PETSC_OPTIONS="-neck3d_snes_monitor" etc.
PETSC_PREFIX = "neck3d_"


@dataclass(frozen=True)
class EdgeCondition:
    """What holds one chart edge: ``clamp`` fixes the displacement components ``components``
    (0, 1, 2 = x, y, z) to 0 there (all three: the position), ``hold_normal`` holds the normal at the
    reference normal (a clamped, or "ψ given", edge).

    A part of the components: the cap's pole hole, ``components = (0, 1)``, is held on the axis but free
    to rise (no axial force: the axisymmetric pole's e = 0). In the ALE model only
    components tangent to the surface may be fixed so (at the pole x and y are), since a node with a fixed
    component is out of the mesh rules (:class:`solvers.ale3d.MidEdgeRule`, the stability's rows).
    """

    clamp: bool = True
    hold_normal: bool = True
    components: tuple = (0, 1, 2)

    def __post_init__(self):
        if not self.components or any(c not in (0, 1, 2) for c in self.components):
            raise ValueError(f"components must be a non-empty subset of (0, 1, 2), got {self.components!r}")


class BandLoad:
    """A collar band's constants (``fem.Constant``: nothing recompiles when they change): pressure P
    (pN/nm²), position, width and edge width of the band, and the height h (nm) of the line load P·h."""

    def __init__(self, mesh, position: float, width: float, edge_width: float, nominal_height: float):
        const = lambda v: fem.Constant(mesh, PETSc.ScalarType(v))  # noqa: E731
        self.pressure = const(0.0)
        self.position = const(position)
        self.width = const(width)
        self.edge_width = const(edge_width)
        self.nominal_height = float(nominal_height)

    def update(self, pressure: float):
        self.pressure.value = pressure

    @property
    def line_load(self) -> float:
        """P·h (pN/nm)."""
        return float(self.pressure.value) * self.nominal_height


class CollarLoad(BandLoad):
    """The collar band: pressure P (pN/nm²) on φ(m0 − position) ∈ [0, 1] per reference area.

    ``coordinate``: the reference meridian coordinate m0 as a fem.Function (nm or nm²);
    ``width``/``edge_width``/``position`` in the same unit (:func:`weakforms.collar.band_ufl`);
    ``direction`` "radial" (−Pφ e_r, in the energy) or "normal" (−Pφ n, in the residual);
    ``nominal_height`` h (nm) of the line load P·h.
    """

    def __init__(self, mesh, coordinate, position: float, width: float, edge_width: float,
                 direction: str = "radial", side: str = "centred", nominal_height: float = 1.0):
        if direction not in ("radial", "normal"):
            raise ValueError(f"collar direction must be 'radial' or 'normal', got {direction!r}")
        super().__init__(mesh, position, width, edge_width, nominal_height)
        self.direction = direction
        self.density = collar_band.band_ufl(coordinate - self.position, self.width, self.edge_width, side)

    def energy(self, x, ref, dx, pressure=None):
        """P ∫ φ r(X) dA0 for the radial collar (None for the normal one)."""
        if self.direction != "radial":
            return None
        P = self.pressure if pressure is None else pressure
        return P * self.density * ufl.sqrt(x[0] ** 2 + x[1] ** 2) * ref.area_density * dx

    def virtual_work(self, kin, ref, v, dx, pressure=None):
        """−∫ f·v dA0 = P ∫ φ n·v dA0 for the normal collar (None for the radial one)."""
        if self.direction != "normal":
            return None
        P = self.pressure if pressure is None else pressure
        return P * self.density * ufl.dot(kin.normal, v) * ref.area_density * dx


def chart_measures(chart, quadrature_degree: int):
    """dx, dS, ds (ds with the chart's edge tags) at one quadrature degree (model.md §5: always set it)."""
    md = {"quadrature_degree": quadrature_degree}
    mesh = chart.mesh
    return (ufl.Measure("dx", domain=mesh, metadata=md), ufl.Measure("dS", domain=mesh, metadata=md),
            ufl.Measure("ds", domain=mesh, subdomain_data=chart.facet_tags, metadata=md))


def collar_measure(mesh, degree: int):
    """dx at the collar band's own quadrature ``degree`` (``fem.collar_quadrature_degree``).

    Why: the band φ has tanh edges of width w (0.25 nm in the study) inside elements of 0.5–1 nm, and the
    degree of the elastic terms does not resolve them. Measured on the quick ALE tube at a collar radius of
    10 nm (benchmarks/ale3d.md, "Collar quadrature, and the fresh meshes of a narrow neck"): ∫φ dA is
    0.50 % too large at degree 6, 0.03 % at 8, 5e-6 at 12 (against degree 16), and since the collar radius
    is controlled, the line load takes that error with the opposite sign, changing with the mesh (−0.26 %,
    +0.07 %, −0.07 % at three sizes).
    """
    return ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": degree})


def element_sizes(mesh, ref):
    """Reference element size in nm, h = chart diameter × √(dA0/dξ), and its mean over an edge."""
    h_cell = ufl.CellDiameter(mesh) * ufl.sqrt(ref.area_density)
    return h_cell, 0.5 * (h_cell("+") + h_cell("-"))


def cell_qualities(positions: np.ndarray, V_u) -> np.ndarray:
    """q = 4√3 A / (a² + b² + c²) of the straight triangle through each owned cell's three vertices at
    ``positions`` (local P2 nodes × 3 of ``V_u``): 1 equilateral, → 0 degenerate."""
    n_cells = V_u.mesh.topology.index_map(2).size_local
    corners = positions[compat.cell_dofs(V_u)[:n_cells, :3]]          # (cells, 3 vertices, 3)
    e = corners[:, [1, 2, 0]] - corners                                 # the three edges
    area = 0.5 * np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1)
    return 4.0 * math.sqrt(3.0) * area / np.einsum("cij,cij->c", e, e)


def element_quality(positions: np.ndarray, V_u, comm) -> dict:
    """Shape quality of the deformed elements, over all processes.

    q = 4√3 A / (a² + b² + c²) of the straight triangle through each cell's
    three vertices at ``positions`` (P2 nodes of ``V_u``; 1: equilateral,
    → 0: degenerate); returns its minimum and mean over the cells.
    """
    from mpi4py import MPI

    n_cells = V_u.mesh.topology.index_map(2).size_local
    quality = cell_qualities(positions, V_u)
    q_min = comm.allreduce(float(quality.min()) if n_cells else 1.0, op=MPI.MIN)
    q_sum = comm.allreduce(float(quality.sum()), op=MPI.SUM)
    return {"min_element_quality": q_min, "mean_element_quality": q_sum / comm.allreduce(n_cells, op=MPI.SUM)}


def fourier_coefficients(theta: np.ndarray, values: np.ndarray, modes=range(0, 7)) -> dict:
    """|c_n| of f(θ) = Σ c_n e^{inθ} on a closed ring of points (n ≥ 0).

    The ring's points are sorted by angle and f(θ) integrated as a periodic
    piecewise-linear function (trapezoid rule on the uneven spacing).
    """
    order = np.argsort(theta)
    t = np.concatenate([theta[order], [theta[order][0] + 2 * math.pi]])
    f0 = np.concatenate([values[order], [values[order][0]]])
    dt = np.diff(t)
    out = {}
    for n in modes:
        f = f0 * np.exp(-1j * n * t)
        out[n] = float(abs(np.sum(0.5 * (f[1:] + f[:-1]) * dt))) / (2 * math.pi)
    return out


def fourier_amplitudes(theta: np.ndarray, radius: np.ndarray, modes=range(1, 7)) -> dict:
    """Amplitudes |c_n|/c_0 of r(θ) = c_0 + Σ c_n e^{inθ} on a closed ring of points
    (:func:`fourier_coefficients`; for a real r, the cosine amplitude of mode n is 2|c_n|)."""
    coeff = fourier_coefficients(theta, radius, [0, *modes])
    mean = coeff[0]
    return {n: coeff[n] / mean if mean > 0 else math.nan for n in modes}


class ShellModel:
    """The shell on a chart, with its edges, its collar and its two controls.

    Parameters
    ----------
    chart : :class:`geometry.charts.Chart` with INNER, OUTER and the collar ring ``charts.RING``.
    embedding : callable chart points → X0 (3, N) (nm).
    coordinate : callable chart points → m0 (the collar band's reference coordinate).
    membrane : kappa [pN·nm], kappa_gauss [pN·nm], spontaneous_curvature [1/nm], sigma [pN/nm]
        (σ is the initial λ: the unpinched state's tension).
    fem_options : penalty_alpha, shear_modulus (μ0), shear_curvature_factor (c),
        shear_projection ("tangential" or "none"), relax_passes, relax_rtol,
        quadrature_degree, collar_quadrature_degree (optional: else quadrature_degree), newton_rtol,
        newton_atol, newton_max_it.
    edges : {chart tag: EdgeCondition}.
    collar : dict of :class:`CollarLoad`'s keyword arguments (position, width, ...).
    """

    #: warn when :meth:`equilibrate`'s passes run out above their tolerance (the shear passes' creep is
    #: expected: off here; the ALE model's normal passes have a fixed point to reach: on there)
    warn_unsettled_passes = False

    def __init__(self, chart, embedding, coordinate, membrane, fem_options, edges: dict,
                 collar: dict, comm=None, initial_tension=None):
        from mpi4py import MPI

        self.comm = comm or MPI.COMM_WORLD
        self.chart = chart
        self.mesh = mesh = chart.mesh
        self.edges = dict(edges)
        #: how :meth:`record` measures the pinch radius: "window" (:meth:`pinch_radius`) or "parallels"
        #: (:meth:`neck_radius`, the axisymmetric model's local minimum)
        self.pinch_measure = "window"
        self.relax_passes = int(fem_options.relax_passes)
        #: what equilibrate()'s passes move, for their failure messages (the ALE model's move N̂)
        self.relax_name = "shear relaxation"
        self.relax_rtol = float(fem_options.relax_rtol)
        self.shear_curvature_factor = fem.Constant(mesh, PETSc.ScalarType(fem_options.shear_curvature_factor))
        self.relax_change = 0.0
        self.tangential_shear = fem_options.shear_projection == "tangential"
        self.relax_iterations = 0
        self._build_spaces()
        self.X0 = fem.Function(self.V_u)
        self.X0.interpolate(embedding)
        if getattr(fem_options, "exact_edges", False):
            self._edge_nodes_on_circles(embedding)
        self.X_shear = fem.Function(self.V_u)
        self.X_shear.x.array[:] = self.X0.x.array
        V_s = compat.lagrange_space(mesh, 2)
        self.m0 = fem.Function(V_s)
        self.m0.interpolate(coordinate)
        # m0 at the nodes of V_u (its own dof layout), for the node-wise metrics
        self.m0_nodes = np.asarray(coordinate(self.V_u.tabulate_dof_coordinates().T))
        self.w = fem.Function(self.W)
        sigma = float(membrane.sigma if initial_tension is None else initial_tension)
        self.w.x.array[self.map_l] = sigma
        self.sigma = sigma

        const = lambda v: fem.Constant(mesh, PETSc.ScalarType(v))  # noqa: E731
        self.params = hf.HelfrichParameters(
            kappa=const(membrane.kappa), kappa_gauss=const(membrane.kappa_gauss),
            c0=const(membrane.spontaneous_curvature), shear=const(fem_options.shear_modulus),
            alpha=const(fem_options.penalty_alpha))
        self.collar = self._make_collar(collar)
        self.collar_quadrature_degree = int(getattr(fem_options, "collar_quadrature_degree",
                                                    fem_options.quadrature_degree))
        self._build_forms(fem_options.quadrature_degree)
        self._build_bcs()
        self._build_ring()
        opts = default_options(fem_options.newton_rtol, fem_options.newton_atol, fem_options.newton_max_it)
        self.newton = self._make_newton(opts)
        self._radius_border = Border(self.collar.pressure, self.load_form, self._radius_constraint,
                                     ctol=1e-9 * max(1.0, self.ring_radius()), name="collar radius")
        self._bordered = {}         # one BorderedNewton per set of borders (borders())
        self.control = "pressure"
        self._inertia = None
        self._mass = None
        #: the shear stabilisation's weight in the stability tangent (1: as in the solve; see stability())
        self.stability_shear_scale = fem.Constant(mesh, PETSc.ScalarType(fem_options.stability_shear_scale))
        self.target_radius = self.ring_radius()
        self.reference_area = assemble_scalar(self.scalar_forms["area"])
        self.reference_ring_radius = self.ring_radius()
        log.info("3D shell: %d cells, %d dofs", mesh.topology.index_map(2).size_global, self.num_dofs)

    # ------------------------------------------------------------------ forms
    def _build_spaces(self):
        """W = [P2]³ × P1 (u, λ), and the collapsed spaces with their maps into W."""
        elem_u = compat.lagrange_element(self.mesh, 2, (3,))
        elem_l = compat.lagrange_element(self.mesh, 1)
        self.W = compat.dolfinx_space(self.mesh, compat.mixed_element([elem_u, elem_l]))
        self.V_u, map_u = self.W.sub(0).collapse()
        self.V_l, map_l = self.W.sub(1).collapse()
        self.map_u, self.map_l = np.asarray(map_u), np.asarray(map_l)

    def _make_newton(self, options: dict):
        return NewtonSolver(self.residual_form, self.jacobian_form, self.w, self.bcs, prefix=PETSC_PREFIX,
                            options=options)

    def _make_collar(self, collar: dict):
        """The collar band, material: in the reference meridian coordinate m0."""
        return CollarLoad(self.mesh, self.m0, **collar)

    @staticmethod
    def _displacement(f):
        """The displacement part of a function, test or trial function of W (UFL)."""
        return ufl.split(f)[0]

    def _displacement_space(self):
        """The space whose sub(comp) are the displacement components (for the Dirichlet conditions)."""
        return self.W.sub(0)

    def _build_forms(self, quadrature_degree: int):
        mesh = self.mesh
        dx, dS, ds = chart_measures(self.chart, quadrature_degree)
        u, lam = ufl.split(self.w)
        x = self.X0 + u
        kin = hf.kinematics(x)
        ref = hf.kinematics(self.X0)
        p = self.params
        nu = ufl.FacetNormal(mesh)
        h_cell, h_edge = element_sizes(mesh, ref)

        # shear stabilisation μ = μ0 + c α κ |b|² of the shear reference (|b|² = κ1² + κ2²): the C0
        # penalty terms make the tangent indefinite in tangential motions for μ below ~ακ/R² on a
        # tube of radius R (solvers/pulling3d.py); a neck narrows R tenfold, so μ follows the curvature
        shear_ref = hf.kinematics(self.X_shear)
        mixed = ufl.inv(shear_ref.metric) * shear_ref.curvature
        curvature2 = ufl.tr(mixed * mixed)
        stab = hf.HelfrichParameters(kappa=p.kappa, kappa_gauss=p.kappa_gauss, c0=p.c0,
                                     shear=p.shear + self.shear_curvature_factor * p.alpha * p.kappa * curvature2,
                                     alpha=p.alpha)
        energy = (hf.helfrich_density(kin, p) * kin.area_density
                  + lam * (kin.area_density - ref.area_density)) * dx
        shear_energy = hf.shear_density(kin, shear_ref, stab) * shear_ref.area_density * dx
        if not self.tangential_shear:
            energy += shear_energy
        energy += hf.interior_penalty_terms(hf.restricted(kin, "+"), hf.restricted(kin, "-"),
                                            nu("+"), nu("-"), p, h_edge) * dS
        held = [tag for tag, cond in self.edges.items() if cond.hold_normal]
        if held:
            energy += hf.rotation_condition_terms(kin, nu, ref.normal, p, h_cell) * ds(tuple(held))
        dx_collar = collar_measure(mesh, self.collar_quadrature_degree)
        collar_energy = self.collar.energy(x, ref, dx_collar)
        if collar_energy is not None:
            energy += collar_energy
        v = ufl.TestFunction(self.W)
        v_u, _ = ufl.split(v)
        residual = ufl.derivative(energy, self.w, v)
        if self.tangential_shear:
            # the stabilisation's virtual work on the tangential part of the test function only
            # (in the spirit of Sauer et al. 2017's in-plane stabilisation): it cannot push the shape normally
            n = kin.normal
            v_t = v_u - ufl.dot(v_u, n) * n
            projected = ufl.as_vector([v_t[0], v_t[1], v_t[2], v[3]])
            stab_residual = ufl.replace(ufl.derivative(shear_energy, self.w, v), {v: projected})
            residual += stab_residual
        else:
            stab_residual = ufl.derivative(shear_energy, self.w, v)
        self._stab_residual = stab_residual      # a cell integral: the stability tangent swaps it (stability())
        work = self.collar.virtual_work(kin, ref, v_u, dx_collar)
        if work is not None:
            residual += work
        unit = fem.Constant(mesh, PETSc.ScalarType(1.0))
        # ∂F/∂P: the collar's residual at P = 1 (F is linear in P)
        load = (ufl.derivative(self.collar.energy(x, ref, dx_collar, unit), self.w, v)
                if self.collar.direction == "radial" else self.collar.virtual_work(kin, ref, v_u, dx_collar, unit))
        self.energy = energy
        self._shear_energy = shear_energy
        self.residual_form = compat.form(residual)
        self.reaction_form = self.residual_form     # ∂Π/∂u: its edge rows are the reactions
        self.jacobian_form = compat.form(ufl.derivative(residual, self.w, ufl.TrialFunction(self.W)))
        self.load_form = compat.form(load)
        self.scalar_forms = {
            "bending": compat.form(hf.bending_energy(kin, p, dx)),
            "area": compat.form(kin.area_density * dx),
        }
        self.V_dg0 = compat.dg0_space(mesh)
        q = ufl.TestFunction(self.V_dg0)
        self._cell_H = compat.form(kin.mean_curvature * kin.area_density * q * dx)
        self._cell_A = compat.form(kin.area_density * q * dx)

    def _edge_nodes_on_circles(self, embedding):
        """X0 at the P2 nodes of the chart's INNER and OUTER edges evaluated at their points moved radially onto
        the edge's circle (``fem.exact_edges``).

        Why: gmsh's chart edges are straight chords, so a boundary edge's mid-edge node lies at ρ cos(π/n)
        inside the circle ρ, n the edge's segments; the embedding maps it into the surface, a sag of
        r (1 − cos(π/n)) ≈ 0.1 nm along the meridian on a 20 nm rim meshed at 4 nm. The clamped edge is then
        scalloped and the reference area short: on the quick cap (4/1 nm) by 0.217 %, which the fixed-area cap
        answered with a bulge of its unpinched collar radius. With the nodes on the circles: 6.5e-6."""
        fdim = self.mesh.topology.dim - 1
        xy = self.V_u.tabulate_dof_coordinates()[:, :2]
        X = self.X0.x.array.reshape(-1, 3)
        for tag, radius in ((charts.INNER, self.chart.inner_radius), (charts.OUTER, self.chart.outer_radius)):
            facets = compat.tag_indices(self.chart.facet_tags, tag)
            nodes = np.asarray(fem.locate_dofs_topological(self.V_u, fdim, facets))
            if len(nodes):
                points = xy[nodes] * (radius / np.hypot(xy[nodes, 0], xy[nodes, 1]))[:, None]
                X[nodes] = np.asarray(embedding(points.T)).T
        self.X0.x.scatter_forward()

    def _build_bcs(self):
        fdim = self.mesh.topology.dim - 1
        sub = self._displacement_space()
        zero = PETSc.ScalarType(0.0)
        bcs, fixed = [], []
        for tag, cond in self.edges.items():
            if not cond.clamp:
                continue
            facets = compat.tag_indices(self.chart.facet_tags, tag)
            for comp in cond.components:
                dofs = fem.locate_dofs_topological(sub.sub(comp), fdim, facets)
                bcs.append(fem.dirichletbc(zero, dofs, sub.sub(comp)))
                fixed.append(np.asarray(dofs))
        self.bcs = bcs
        self.fixed_dofs = np.concatenate(fixed) if fixed else np.zeros(0, np.int32)
        # the top (INNER) edge's z-dofs this process owns: the axial force is their reaction
        facets = compat.tag_indices(self.chart.facet_tags, charts.INNER)
        dofs = np.asarray(fem.locate_dofs_topological(sub.sub(2), fdim, facets))
        owned = self.W.dofmap.index_map.size_local * self.W.dofmap.index_map_bs
        self._top_z = dofs[dofs < owned]

    def _build_ring(self):
        """The collar ring's P2 nodes this process owns (the ring is mesh edges tagged charts.RING)."""
        facets = compat.tag_indices(self.chart.facet_tags, charts.RING)
        nodes = np.asarray(fem.locate_dofs_topological(self.V_u, self.mesh.topology.dim - 1, facets))
        self._ring_nodes = nodes[nodes < self.V_u.dofmap.index_map.size_local]
        self._ring_count = self.comm.allreduce(len(self._ring_nodes))
        self._constraint_gradient = fem.Function(self.W)
        if self._ring_count == 0:
            raise ValueError("the chart has no collar ring (facets tagged charts.RING)")

    # ------------------------------------------------------------- quantities
    @property
    def num_dofs(self) -> int:
        return self.W.dofmap.index_map.size_global * self.W.dofmap.index_map_bs

    def positions(self) -> np.ndarray:
        """Current P2 node positions X0 + u (local nodes, ghosts included), shape (N, 3)."""
        return (self.X0.x.array + self.w.x.array[self.map_u]).reshape(-1, 3)

    def _ring_points(self) -> np.ndarray:
        return self.positions()[self._ring_nodes]

    def ring_radius(self) -> float:
        """Collar radius: mean distance from the axis of the collar ring's nodes (nm; all processes)."""
        from mpi4py import MPI

        p = self._ring_points()
        return self.comm.allreduce(float(np.sum(np.hypot(p[:, 0], p[:, 1]))), op=MPI.SUM) / self._ring_count

    def _radius_constraint(self):
        """(c, g): c = ring radius − target, g = ∂c/∂w (a PETSc Vec; zero off the ring)."""
        from mpi4py import MPI

        p = self._ring_points()
        r = np.hypot(p[:, 0], p[:, 1])
        c = self.comm.allreduce(float(np.sum(r)), op=MPI.SUM) / self._ring_count - self.target_radius
        g = self._constraint_gradient      # kept: the returned Vec wraps its array
        g.x.array[:] = 0.0
        for comp in (0, 1):
            g.x.array[self.map_u[3 * self._ring_nodes + comp]] = p[:, comp] / r / self._ring_count
        vec = compat.petsc_vec(g)
        vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        return c, vec

    def ring_shape(self) -> dict:
        """Ovality of the collar ring: max/min radius and Fourier amplitudes |c_n|/c_0, n = 1..6; and, for
        a neck that moves sideways (whose pinch radius, a circle centred on the axis, mixes that shift with
        its narrowing), the offset of the ring's node centroid from the axis and its half least width (the
        least caliper width over 360 directions, halved; the radius for a round ring)."""
        p = np.concatenate(self.comm.allgather(self._ring_points()))
        r = np.hypot(p[:, 0], p[:, 1])
        amp = fourier_amplitudes(np.arctan2(p[:, 1], p[:, 0]), r)
        directions = np.linspace(0.0, np.pi, 360, endpoint=False)
        widths = np.ptp(p[:, :2] @ np.stack([np.cos(directions), np.sin(directions)]), axis=0)
        out = {"ring_max_radius_nm": float(r.max()), "ring_min_radius_nm": float(r.min()),
               "ring_centre_offset_nm": float(np.hypot(*p[:, :2].mean(axis=0))),
               "ring_half_min_width_nm": float(widths.min() / 2)}
        out.update({f"mode{n}_amplitude": a for n, a in amp.items()})
        return out

    def pinch_radius(self, window: float) -> float:
        """Smallest distance from the axis of the nodes within ``window`` (m0 units) of the collar (nm)."""
        from mpi4py import MPI

        m0 = self.m0_nodes
        x = self.positions()
        near = np.abs(m0 - float(self.collar.position.value)) <= window
        local = float(np.min(np.hypot(x[near, 0], x[near, 1]))) if np.any(near) else math.inf
        return self.comm.allreduce(local, op=MPI.MIN)

    def neck_radius(self, window: float, samples: int = 801, angles: int = 48) -> float:
        """The pinch radius as the axisymmetric model measures it (:func:`solvers.axisym_neck._neck_radius`):
        on the chart's parallels ρ = const (closed curves around the axis on the current surface, sampled at
        ``samples`` radii and ``angles`` angles, the collar ring's parallel among them), the least distance
        from the axis r_min(ρ); the pinch radius is the local minimum of r_min nearest the collar ring
        among the parallels whose mean height is within ``window`` (nm) of the ring's, else r_min at the
        ring (a flaring surface with no neck: the base before it is squeezed). Collective.

        Why not :meth:`pinch_radius` (the least distance of all nodes within the window): on the base the
        window reaches the narrower tube above the collar, which it would report as the neck."""
        from mpi4py import MPI

        from geometry.transfer import ChartField

        field = ChartField(self.V_u, self.positions().ravel(), self.comm)
        ring_xy = self.V_u.tabulate_dof_coordinates()[self._ring_nodes, :2]
        rho_ring = self.comm.allreduce(float(np.sum(np.hypot(ring_xy[:, 0], ring_xy[:, 1]))),
                                       op=MPI.SUM) / self._ring_count
        t = np.linspace(math.log(self.chart.inner_radius), math.log(self.chart.outer_radius), samples)
        t = np.unique(np.append(t, math.log(rho_ring)))
        ring = int(np.argmin(np.abs(t - math.log(rho_ring))))
        phi = 2.0 * math.pi * np.arange(angles) / angles
        rho = np.exp(t)
        x = field(np.stack([np.outer(rho, np.cos(phi)), np.outer(rho, np.sin(phi))], axis=2).reshape(-1, 2))
        x = x.reshape(len(t), angles, 3)
        r_min = np.hypot(x[..., 0], x[..., 1]).min(axis=1)
        z = x[..., 2].mean(axis=1)
        inner = np.nonzero((r_min[1:-1] <= r_min[:-2]) & (r_min[1:-1] <= r_min[2:]))[0] + 1
        inner = inner[np.abs(z[inner] - z[ring]) <= window]
        if inner.size == 0:
            return float(r_min[ring])
        return float(r_min[inner[np.argmin(np.abs(inner - ring))]])

    def axial_force(self) -> float:
        """Axial force on the INNER edge (pN): Σ ∂Π/∂u_z over its z-dofs (all processes)."""
        from mpi4py import MPI

        b = fem_petsc.assemble_vector(self.reaction_form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        local = float(np.sum(b.array[self._top_z]))
        b.destroy()
        return self.comm.allreduce(local, op=MPI.SUM)

    def element_quality(self) -> dict:
        """Shape quality of the deformed elements (:func:`element_quality`)."""
        return element_quality(self.positions(), self.V_u, self.comm)

    def record(self, window: float = 10.0) -> dict:
        """Observables of the current state, units in the keys."""
        area = assemble_scalar(self.scalar_forms["area"])
        rec = {
            "pressure_pN_per_nm2": float(self.collar.pressure.value),
            "line_load_pN_per_nm": self.collar.line_load,
            "collar_radius_nm": self.ring_radius(),
            "pinch_radius_nm": (self.neck_radius(window) if self.pinch_measure == "parallels"
                                else self.pinch_radius(window)),
            "bending_energy_pNnm": assemble_scalar(self.scalar_forms["bending"]),
            "axial_force_pN": self.axial_force(),
            "area_error": (area - self.reference_area) / self.reference_area,
            **self.ring_shape(),
            **self.element_quality(),
        }
        rec["constriction_nm"] = self.reference_ring_radius - rec["pinch_radius_nm"]
        return rec

    # ----------------------------------------------------------- solving
    def set_control(self, control: str):
        if control not in ("pressure", "radius"):
            raise ValueError(f"control must be 'pressure' or 'radius', got {control!r}")
        self.control = control

    def set_load(self, value: float):
        """Pressure control: the collar pressure (pN/nm²); radius control: the collar radius (nm)."""
        if self.control == "pressure":
            self.collar.update(value)
        else:
            self.target_radius = value

    def _step_state(self):
        """The Function a step carries besides w (set by accept()): the shear reference here."""
        return self.X_shear

    def save(self):
        return (self.w.x.array.copy(), self._step_state().x.array.copy(), float(self.collar.pressure.value),
                self.target_radius)

    def restore(self, snapshot):
        w, carried, pressure, target = snapshot
        self.w.x.array[:] = w
        self._step_state().x.array[:] = carried
        self.collar.update(pressure)
        self.target_radius = target

    def predict(self, t_new: float, history):
        """The last converged state as the guess (the first Newton update is the tangent step)."""
        self.restore(history[-1][1])
        self.set_load(t_new)

    def shear_force_norm(self) -> float:
        """‖F‖ once the shear reference is moved to the current state: the stabilisation force the
        state still carries (tangential; a nonzero value with a converged response is the mesh's
        tangential creep, which does no work on the physics). Leaves the state unchanged."""
        saved = self.X_shear.x.array.copy()
        self.accept()
        norm = self.residual_norm()
        self.X_shear.x.array[:] = saved
        return norm

    def accept(self):
        """The current state becomes the shear-stabilisation reference."""
        self.X_shear.x.array[:] = self.X0.x.array + self.w.x.array[self.map_u]

    def borders(self) -> list:
        """The extra unknowns of the current control and their equations (:class:`solvers.newton.Border`):
        the collar pressure with the collar radius under radius control; none under pressure control."""
        return [self._radius_border] if self.control == "radius" else []

    @contextlib.contextmanager
    def turn_held(self):
        """A block whose solves hold the state's turn about the axis: none here (yields None);
        :meth:`solvers.ale3d.AleShellModel.turn_held` holds it."""
        yield None

    def _solve_once(self, line_search: str | None = None) -> NewtonResult:
        borders = self.borders()
        if not borders:
            return self.newton.solve(line_search)
        key = tuple(b.name for b in borders)
        if key not in self._bordered:
            self._bordered[key] = BorderedNewton(self.newton, borders, self.fixed_dofs)
        return self._bordered[key].solve()

    def _response(self) -> float:
        """The quantity the control does not fix: the pressure (radius control) or the collar radius."""
        return float(self.collar.pressure.value) if self.control == "radius" else self.ring_radius()

    def solve_at(self, load: float, line_search: str | None = None) -> NewtonResult:
        """The equilibrium at ``load`` (:meth:`equilibrate`)."""
        self.set_load(load)
        return self.equilibrate(line_search)

    def equilibrate(self, line_search: str | None = None) -> NewtonResult:
        """Newton at the current load, then ``relax_passes`` shear relaxation passes; a failed pass fails the step.

        Each pass moves the shear reference to the converged state and solves
        again, so the stabilisation's force on every mode with a physical
        stiffness k decays as (μ/(μ + k))^passes. What does not decay is the
        creep along the tangential motions the physics does not resist (area-
        preserving flows of the fluid: a pass moves the nodes, not the shape);
        the response (pressure under radius control, collar radius under
        pressure control) then changes by a small amount per pass, recorded as
        ``relax_change`` (relative) for the step: an error indicator of the
        stabilisation. Passes stop early once that change is below ``relax_rtol``.

        ``line_search``: of the first solve without borders (:meth:`solvers.newton.NewtonSolver.solve`; a
        bordered solve always backtracks).
        """
        self.relax_iterations = 0
        self.relax_change = 0.0
        self.accept()            # the shear of this step is measured from the last converged state
        result = self._solve_once(line_search)
        if not result.converged:
            return result
        previous = self._response()
        for k in range(self.relax_passes):
            self.accept()
            again = self._solve_once()
            if not again.converged:
                failure = f"{self.relax_name} pass {k + 1}: {again.reason_name}"
                log.info("%s", failure)
                return dataclasses.replace(again, converged=False, failure=failure)
            self.relax_iterations += again.iterations
            current = self._response()
            self.relax_change = abs(current - previous) / max(abs(current), 1.0)
            log.debug("relaxation pass %d: response %.9g, change %.2e", k + 1, current, self.relax_change)
            previous = current
            if self.relax_change <= self.relax_rtol:
                break
        else:
            if self.warn_unsettled_passes and self.relax_passes and self.relax_change > self.relax_rtol:
                # the step is a converged solve; its passes did not reach their fixed point (relax_change says how far)
                log.warning("%s passes: %d ran out with the response still changing by %.2e (> %.2e); the step "
                            "is kept with that change recorded", self.relax_name, self.relax_passes,
                            self.relax_change, self.relax_rtol)
        # converged with the shear reference of its last pass (kept: the residual is the solver's)
        return result

    def stability(self):
        """The inertia of the tangent at the current state (:class:`solvers.stability.Inertia`; collective).

        The tangent is the Hessian of the physical potential plus the full shear
        stabilisation, weighted by ``stability_shear_scale`` (s) and measured from
        the state itself (so it adds s μ|dev ε(δu)|² ≥ 0, ε the linearised
        membrane strain, vanishing on rigid motions), with the tension rows as
        constraints and, under radius control, the collar radius as a bordered
        constraint. Stable: negative pivots = λ dofs (+1 bordered). Needs a
        conservative load: the radial collar per reference area.

        The verdict depends on s (benchmarks/stability.md): the stabilisation
        stiffens every mode with in-plane shear (s = 1 makes the tube's sideways
        n = 1 mode 3.6× stiffer than s → 0 on the unpinched tube), and below
        s ≈ 0.01 the C0 interior-penalty terms make tangential modes negative
        (12 on the unpinched tube at s = 0.001), more of them the more the
        neck is squeezed: read a count together with the lowest mode's shape.
        """
        from solvers.stability import InertiaCheck

        if self.collar.direction != "radial":
            raise ValueError("the inertia test needs a conservative collar (collar.direction = 'radial'); "
                             "the normal collar is a follower load with a non-symmetric tangent")
        if self._inertia is None:
            # Hess(physics) + s Hess(shear) = J − D(stabilisation's residual) + s Hess(shear): the solve's
            # Jacobian plus a cell-integral correction (cheap to compile: the interior-facet terms, which
            # cost most of the JIT, are the Jacobian's own)
            v, dw = ufl.TestFunction(self.W), ufl.TrialFunction(self.W)
            correction = (self.stability_shear_scale
                          * ufl.derivative(ufl.derivative(self._shear_energy, self.w, v), self.w, dw)
                          - ufl.derivative(self._stab_residual, self.w, dw))
            self._inertia = InertiaCheck([self.jacobian_form, compat.form(correction)], self.bcs,
                                         self.V_l.dofmap.index_map.size_global, self.comm,
                                         prefix=PETSC_PREFIX + "stability_")
        saved = self.X_shear.x.array.copy()
        self.accept()
        try:
            border = self._radius_constraint()[1] if self.control == "radius" else None
            return self._inertia.count(border)
        finally:
            self.X_shear.x.array[:] = saved

    @property
    def stability_test(self) -> str:
        """What :meth:`stability` counts, in words (the run's summary.json)."""
        return "LDLT inertia of the (u, lambda) tangent, shear weight s = %g" % float(self.stability_shear_scale.value)

    def lowest_mode(self, **kwargs):
        """The eigenpair of the tangent nearest zero on the constraints, at the factors of the last
        :meth:`stability` (:meth:`solvers.stability.InertiaCheck.lowest_mode`), with the mode's
        shape at the collar: its radial part around the ring, Fourier-analysed (amplitude per
        azimuthal n = 0..6, normalised to the largest), and the fraction of the mode's squared
        norm in normal motion.

        M = ∫ (δu·n)(δw·n) dA0 weighs the normal motion only (n the current normal; λ carries
        none), so θ (pN/nm³) is the energy per squared normal displacement: the mostly
        tangential motions, which only the stabilisation resists, carry little mass and sit far
        from zero (large |θ|), and the soft end of the spectrum holds the shape changes. (Their
        mass is small, not zero: a P2 field tangential at every quadrature point is nearly only
        the zero field, so M does not split the two exactly.) The iteration finds the θ nearest
        zero, which need not be the most negative one when the count says unstable.
        """
        if self._inertia is None:
            raise RuntimeError("lowest_mode needs a stability() first (its factors)")
        self._assemble_mass()
        border = self._radius_constraint()[1] if self.control == "radius" else None
        mode = self._inertia.lowest_mode(self._mass, border, start=self._mode_start, **kwargs)
        return mode, self._mode_shape(mode.vector)

    def softest_modes(self, count: int = 6, target: float = -1e-6, vectors: bool = False) -> list:
        """The ``count`` eigenpairs of the stability tangent (last :meth:`stability`; pressure-control
        spectrum) nearest ``target`` with the normal mass (:meth:`lowest_mode`), each as a dict:
        θ (pN/nm³), the dominant azimuthal number n at the ring and its Fourier shares, the normal
        fraction, and the axial centre z̄ (nm) of the mode's normal motion (where along the
        surface it lives). SLEPc shift-invert (:meth:`solvers.stability.InertiaCheck.eigenpairs`). With
        ``vectors`` each dict also holds the mode itself ("vector", a PETSc Vec of the unknowns: the
        caller destroys it)."""
        if self._inertia is None:
            raise RuntimeError("softest_modes needs a stability() first (its tangent)")
        self._assemble_mass()
        out = []
        for value, vec in self._inertia.eigenpairs(self._mass, count, target):
            shape = self._mode_shape(vec)
            out.append({"theta": value, **shape, **({"vector": vec} if vectors else {})})
            if not vectors:
                vec.destroy()
        return out

    def normal_mass(self):
        """The normal mass M = ∫ (δu·n)(δw·n) dA0 of :meth:`lowest_mode` at the current state (n its normal;
        zero Dirichlet rows), assembled; the Mat is the model's own, reassembled by the next call."""
        self._assemble_mass()
        return self._mass

    def _assemble_mass(self):
        if self._mass is None:
            self._build_mode_forms()
        self._mass.zeroEntries()
        fem_petsc.assemble_matrix(self._mass, self._mass_form, self.bcs, diagonal=0.0)
        self._mass.assemble()

    def _mode_shape(self, vec) -> dict:
        """Shape measures of a mode (a Vec of the unknowns): azimuthal content of its radial part at
        the ring, normal fraction, axial centre of its normal motion."""
        owned = vec.getLocalSize()            # the Vec has no ghosts; the Function's array does
        self._mode.x.array[:owned] = vec.array_r
        self._mode.x.scatter_forward()
        du = self._mode.x.array[self.map_u].reshape(-1, 3)
        p = self._ring_points()
        radial = (du[self._ring_nodes, 0] * p[:, 0] + du[self._ring_nodes, 1] * p[:, 1]) / np.hypot(p[:, 0], p[:, 1])
        theta = np.concatenate(self.comm.allgather(np.arctan2(p[:, 1], p[:, 0])))
        coeff = fourier_coefficients(theta, np.concatenate(self.comm.allgather(radial)))
        peak = max(coeff.values()) or 1.0
        shares = {n: c / peak for n, c in coeff.items()}
        normal_sq, total_sq, z_sq = (assemble_scalar(f) for f in self._mode_forms)
        return {"azimuthal": shares, "mode_number": int(max(shares, key=shares.get)),
                "normal_fraction": normal_sq / total_sq if total_sq > 0 else 0.0,
                "axial_centre_nm": z_sq / normal_sq if normal_sq > 0 else math.nan}

    def _build_mode_forms(self):
        """The normal mass ∫ (δu·n)(δw·n) dA0 (assembled per state; zero Dirichlet rows), the inverse
        iteration's start vector and the mode's normal, total and z-weighted normal squared norms."""
        u = self._displacement(ufl.TrialFunction(self.W))
        v = self._displacement(ufl.TestFunction(self.W))
        dx = chart_measures(self.chart, 2)[0]
        area0 = hf.kinematics(self.X0).area_density
        normal = hf.kinematics(self.X0 + self._displacement(self.w)).normal
        self._mass_form = compat.form(ufl.dot(u, normal) * ufl.dot(v, normal) * area0 * dx)
        self._mass = fem_petsc.create_matrix(self._mass_form)
        self._mode = fem.Function(self.W)
        # the inverse iteration's start: smooth in X0, every azimuthal number, the same on any partition
        X = self.X0.x.array.reshape(-1, 3)
        angle = np.arctan2(X[:, 1], X[:, 0])
        start = np.zeros_like(self.w.x.array)
        for comp in range(3):
            start[self.map_u[comp::3]] = sum(np.cos(n * angle + 0.7 * comp + 0.3 * n) * np.sin(0.05 * (n + 1) * X[:, 2] + n)
                                             for n in range(7))
        self._mode.x.array[:] = start
        self._mode_start = compat.petsc_vec(self._mode).copy()
        du = self._displacement(self._mode)
        z = self.X0[2] + self._displacement(self.w)[2]
        self._mode_forms = (compat.form(ufl.dot(du, normal) ** 2 * area0 * dx),
                            compat.form(ufl.dot(du, du) * area0 * dx),
                            compat.form(z * ufl.dot(du, normal) ** 2 * area0 * dx))

    def residual_norm(self) -> float:
        """‖F(w)‖ at the current state (Dirichlet rows included)."""
        return self.newton.residual_norm()

    # ---------------------------------------------------------------- output
    def surface(self) -> Surface | None:
        """The current surface on rank 0 (``None`` elsewhere; collective), as TubePulling3D.surface."""
        return self._surface(self.positions())

    def reference_surface(self) -> Surface | None:
        return self._surface(self.X0.x.array.reshape(-1, 3))

    def _surface(self, points: np.ndarray) -> Surface | None:
        return shell_surface(self.V_u, self.V_l, self.V_dg0, points, self.w.x.array[self.map_l],
                             self._cell_H, self._cell_A)


def shell_surface(V_u, V_l, V_dg0, points: np.ndarray, lam_p1: np.ndarray, cell_H, cell_A) -> Surface | None:
    """The P2 surface at ``points`` gathered on rank 0 (``None`` elsewhere; collective), with its fields.

    Point field ``tension_pN_per_nm`` (λ ∈ P1, linear along each edge, so the
    mid-edge nodes take the mean of the edge's vertices) and cell field
    ``mean_curvature_per_nm`` = ∫_T H dA / ∫_T dA (the compiled cell forms
    ``cell_H`` and ``cell_A`` on the DG0 space ``V_dg0``).
    """
    cells = compat.cell_dofs(V_u)
    lam = np.empty(points.shape[0])
    p1_cells = compat.cell_dofs(V_l)
    lam[cells[:, :3]] = lam_p1[p1_cells]
    for node, (a, b) in zip((3, 4, 5), ((1, 2), (0, 2), (0, 1))):
        lam[cells[:, node]] = 0.5 * (lam_p1[p1_cells[:, a]] + lam_p1[p1_cells[:, b]])
    cell_dof = compat.cell_dofs(V_dg0)[:, 0]
    h_vec, a_vec = (fem_petsc.assemble_vector(f) for f in (cell_H, cell_A))
    for vec in (h_vec, a_vec):   # cell integrals: nothing to add across processes
        vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    with h_vec.localForm() as h_local, a_vec.localForm() as a_local:
        mean_h = h_local.array[cell_dof] / a_local.array[cell_dof]
    h_vec.destroy()
    a_vec.destroy()
    return gather_p2_surface(V_u, points, {"tension_pN_per_nm": lam}, {"mean_curvature_per_nm": mean_h})
