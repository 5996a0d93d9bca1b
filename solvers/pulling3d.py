"""3D tube pulling from a flat annular patch (study SOM, "Tube pulling").

Reference: the annulus r_h < ρ < R_p in the plane z = 0 (chart = reference
patch). Unknowns: displacement u ∈ [P2]³ and tension multiplier λ ∈ P1
(Taylor–Hood pair). Total potential (see :mod:`weakforms.helfrich`)

    Π(u, λ) = ∫ [W J + λ(J − 1) + W_s] dA0 + Π_IP + Π_rot − σ A_proj(Γ_O),

where A_proj(Γ_O) = ½∮(X dY − Y dX) is the area enclosed by the outer edge
(its variation is the edge traction σν, model.md §3). Edge conditions (as in
the axisymmetric model):

* outer edge Γ_O: u_z = 0, normal held at +z (flat), in-plane motion free,
  traction σ (so the material area is conserved and the edge moves inward);
* hole edge Γ_I: a rigid ring (u_x = u_y = 0, u_z = h on all its nodes),
  normal held at +z. The axial force F is the ring's reaction: the sum of
  ∂Π/∂u_z over the hole's z-dofs. Height control prescribes h. Force control
  prescribes F and solves F(h) = F_target for the ring height by secant
  iterations, each a height-controlled solve (:meth:`TubePulling3D._solve_force`).
  (Measured: a line load F/L on individually free hole nodes, the first
  design, stalls after the first 1 pN once the shear relaxation passes run;
  the ring, a rigid bead as in an optical-trap pull, does not.)

Shear stabilisation (Sauer et al., JCP 2017, "A-st": updated reference). The
fluid membrane has no in-plane shear stiffness, and the C0 interior-penalty
and edge-moment terms make the discrete energy *indefinite* in tangential
nodal motions once the surface is curved (measured on the exact tube: the
tangent's inertia is wrong for μ below ~ακ/R²; tests/test_tube_equilibrium.py).
Here the shear term (μ/2)(I1/J − 2) is measured from the last converged state,
with μ = O(1) pN/nm so the tangent stays definite up to the plateau, and every
step is followed by ``relax_passes`` re-solves at the same load, each with the
reference moved to the current state (:meth:`TubePulling3D.relax`): the shear
force is then zero where the pass starts and the bias decays pass by pass.
Measured (quick mesh, μ = 1, to 10 nm): force error against the axisymmetric
model up to +0.9 % with one pass, ≤ +0.86 % (at 0.5 nm, the mesh error) and
+0.17 % at 9 nm with three; without passes +7 %.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from typing import Iterator

import numpy as np
import ufl
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from petsc4py import PETSc

from constrict import compat
from constrict.fields import Surface
from geometry import charts, surfaces
from solvers import shell3d
from solvers.continuation import ContinuationError, StepRules, natural_parameter
from solvers.newton import NewtonResult, NewtonSolver, assemble_scalar, default_options
from weakforms import helfrich as hf

log = logging.getLogger(__name__)

__all__ = ["TubePulling3D", "ContinuationError", "PETSC_PREFIX"]

#: PETSc options prefix of the 3D pulling solver: PETSC_OPTIONS="-pull3d_snes_monitor" etc.
PETSC_PREFIX = "pull3d_"


class TubePulling3D:
    """The 3D tube-pulling problem on an annular chart.

    Parameters (duck-typed config sections; units in brackets)
    ----------
    membrane : kappa [pN·nm], kappa_gauss [pN·nm], spontaneous_curvature [1/nm], sigma [pN/nm]
    geometry : patch_radius [nm], hole_radius [nm]
    fem : mesh_size [nm], hole_mesh_size [nm], penalty_alpha, shear_modulus [pN/nm],
          quadrature_degree, newton_rtol, newton_atol, newton_max_it
    control : "height" or "force" — which load is prescribed on the hole edge.
    """

    def __init__(self, membrane, geometry, fem_options, control: str = "height", comm=None):
        from mpi4py import MPI

        if control not in ("height", "force"):
            raise ValueError(f"control must be 'height' or 'force', got {control!r}")
        self.control = control
        self.relax_passes = int(fem_options.relax_passes)
        self.relax_iterations = 0
        self.secant_updates = 0   # force control: secant updates of the ring height in the last step
        # ‖F‖ of the last solve (with its shear reference) and ‖F‖ once the reference is
        # moved to the solution (the force the stabilisation still carried), per step.
        self.residual_norms = (0.0, 0.0)
        self._last_relax_norm = 0.0
        self._relax_failure = ""
        self.comm = comm or MPI.COMM_WORLD
        self.sigma_value = float(membrane.sigma)
        self.patch_radius = float(geometry.patch_radius)
        self.hole_radius = float(geometry.hole_radius)
        grading = fem_options.hole_mesh_size / self.hole_radius
        self.chart = charts.annulus_chart(self.hole_radius, self.patch_radius,
                                          fem_options.hole_mesh_size, fem_options.mesh_size,
                                          grading=grading, comm=self.comm)
        mesh = self.mesh = self.chart.mesh
        elem_u = compat.lagrange_element(mesh, 2, (3,))
        elem_l = compat.lagrange_element(mesh, 1)
        self.W = compat.dolfinx_space(mesh, compat.mixed_element([elem_u, elem_l]))
        self.V_u, self.map_u = self.W.sub(0).collapse()
        self.V_l, self.map_l = self.W.sub(1).collapse()
        self.map_u = np.asarray(self.map_u)
        self.map_l = np.asarray(self.map_l)

        self.X0 = fem.Function(self.V_u)
        self.X0.interpolate(surfaces.flat_patch())
        # Shear stabilisation is measured from the last converged state (updated reference).
        self.X_shear = fem.Function(self.V_u)
        self.X_shear.x.array[:] = self.X0.x.array
        self.w = fem.Function(self.W)
        self.w.x.array[self.map_l] = self.sigma_value  # flat state: λ = σ exactly

        const = lambda v: fem.Constant(mesh, PETSc.ScalarType(v))  # noqa: E731
        self.params = hf.HelfrichParameters(
            kappa=const(membrane.kappa), kappa_gauss=const(membrane.kappa_gauss),
            c0=const(membrane.spontaneous_curvature), shear=const(fem_options.shear_modulus),
            alpha=const(fem_options.penalty_alpha))
        self.sigma = const(self.sigma_value)
        self.target_force = 0.0
        self._ring = (0.0, 0.0)   # (h, F) of the last converged state (force control)
        self._ring_slope = None   # dF/dh of the last force step (pN/nm)
        self.height = const(0.0)
        self._build_forms(fem_options.quadrature_degree)
        self._build_bcs()
        opts = default_options(fem_options.newton_rtol, fem_options.newton_atol,
                               fem_options.newton_max_it)
        self.solver = NewtonSolver(self.residual_form, self.jacobian_form, self.w, self.bcs,
                                   prefix=PETSC_PREFIX, options=opts)
        # Reference values of the discrete (polygonal) chart, so that the flat state
        # has exactly zero area error and zero tension work.
        self.reference_area = assemble_scalar(self.scalar_forms["area"])
        self.reference_enclosed = assemble_scalar(self.scalar_forms["enclosed"])
        log.info("3D tube pulling: %d cells, %d dofs", mesh.topology.index_map(2).size_global,
                 self.num_dofs)

    # ------------------------------------------------------------------ forms
    def _build_forms(self, quadrature_degree: int):
        mesh = self.mesh
        dx, dS, ds = shell3d.chart_measures(self.chart, quadrature_degree)
        u, lam = ufl.split(self.w)
        x = self.X0 + u
        kin = hf.kinematics(x)
        ref = hf.kinematics(self.X0)
        p = self.params
        nu = ufl.FacetNormal(mesh)
        h_cell, h_edge = shell3d.element_sizes(mesh, ref)   # reference size (nm)
        e_z = ufl.as_vector([0.0, 0.0, 1.0])

        bulk = hf.surface_energy(kin, ref, lam, p, dx, shear_ref=hf.kinematics(self.X_shear))
        ip = hf.interior_penalty_terms(hf.restricted(kin, "+"), hf.restricted(kin, "-"),
                                       nu("+"), nu("-"), p, h_edge) * dS
        flat_edges = hf.rotation_condition_terms(kin, nu, e_z, p, h_cell) * (
            ds(charts.INNER) + ds(charts.OUTER))
        tension = -self.sigma * hf.enclosed_area_density(x, kin, nu) * ds(charts.OUTER)
        # The chart's hole edge is a polygon: use its own length, not 2π r_h.
        # (a Constant, so the compiled kernels do not depend on the mesh).
        hole_length = fem.Constant(mesh, PETSc.ScalarType(1.0))
        hole_length.value = assemble_scalar(compat.form(
            fem.Constant(mesh, PETSc.ScalarType(1.0)) * ds(charts.INNER)))
        self.energy = bulk + ip + flat_edges + tension

        v = ufl.TestFunction(self.W)
        dw = ufl.TrialFunction(self.W)
        residual = ufl.derivative(self.energy, self.w, v)
        self.residual_form = compat.form(residual)
        self.jacobian_form = compat.form(ufl.derivative(residual, self.w, dw))
        self.scalar_forms = {
            "bending": compat.form(hf.bending_energy(kin, p, dx)),
            "penalty": compat.form(ip + flat_edges),
            "area": compat.form(kin.area_density * dx),
            "enclosed": compat.form(hf.enclosed_area_density(x, kin, nu) * ds(charts.OUTER)),
            "hole_height": compat.form(u[2] / hole_length * ds(charts.INNER)),
            "total": compat.form(self.energy),
        }
        # Cellwise mean curvature for output: ∫_T H dA / ∫_T dA.
        self.V_dg0 = compat.dg0_space(mesh)
        q = ufl.TestFunction(self.V_dg0)
        self._cell_H = compat.form(kin.mean_curvature * kin.area_density * q * dx)
        self._cell_A = compat.form(kin.area_density * q * dx)

    def _build_bcs(self):
        mesh = self.mesh
        ft = self.chart.facet_tags
        inner = compat.tag_indices(ft, charts.INNER)
        outer = compat.tag_indices(ft, charts.OUTER)
        fdim = mesh.topology.dim - 1
        sub = self.W.sub(0)
        zero = PETSc.ScalarType(0.0)
        bcs = []
        for comp in (0, 1):
            dofs = fem.locate_dofs_topological(sub.sub(comp), fdim, inner)
            bcs.append(fem.dirichletbc(zero, dofs, sub.sub(comp)))
        self.hole_z_dofs = fem.locate_dofs_topological(sub.sub(2), fdim, inner)
        bcs.append(fem.dirichletbc(self.height, self.hole_z_dofs, sub.sub(2)))
        # the hole's z-dofs this process owns (locate_dofs_topological returns ghosts too):
        # each dof of the reaction is summed once, on its owner, then over all processes
        owned = self.W.dofmap.index_map.size_local * self.W.dofmap.index_map_bs
        self.owned_hole_z_dofs = self.hole_z_dofs[self.hole_z_dofs < owned]
        outer_z = fem.locate_dofs_topological(sub.sub(2), fdim, outer)
        bcs.append(fem.dirichletbc(zero, outer_z, sub.sub(2)))
        self.bcs = bcs

    # ------------------------------------------------------------- quantities
    @property
    def num_dofs(self) -> int:
        return self.W.dofmap.index_map.size_global * self.W.dofmap.index_map_bs

    def reaction_force(self) -> float:
        """Axial force on the hole edge (pN): Σ of ∂Π_int/∂u_z over the hole's z-dofs (all processes)."""
        from mpi4py import MPI

        b = fem_petsc.assemble_vector(self.residual_form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        local = float(np.sum(b.array[self.owned_hole_z_dofs]))   # b.array: the owned entries
        b.destroy()
        return self.comm.allreduce(local, op=MPI.SUM)

    def tip_height(self) -> float:
        """Mean height of the hole edge (nm)."""
        return assemble_scalar(self.scalar_forms["hole_height"])

    def record(self) -> dict:
        """Observables of the current state, with units in the keys."""
        area = assemble_scalar(self.scalar_forms["area"])
        enclosed = assemble_scalar(self.scalar_forms["enclosed"])
        force = self.reaction_force()
        return {
            "height_nm": self.tip_height(),
            "force_pN": force,
            "bending_energy_pNnm": assemble_scalar(self.scalar_forms["bending"]),
            "penalty_energy_pNnm": assemble_scalar(self.scalar_forms["penalty"]),
            "tension_work_pNnm": self.sigma_value * (self.reference_enclosed - enclosed),
            "area_error": (area - self.reference_area) / self.reference_area,
            "outer_radius_nm": math.sqrt(max(enclosed, 0.0) / math.pi),
            **self.element_quality(),
        }

    def element_quality(self) -> dict:
        """Shape quality of the deformed elements (:func:`solvers.shell3d.element_quality`)."""
        return shell3d.element_quality((self.X0.x.array + self.w.x.array[self.map_u]).reshape(-1, 3),
                                       self.V_u, self.comm)

    def total_energy(self) -> float:
        """Π at the current state (pN·nm), including the load potential."""
        return assemble_scalar(self.scalar_forms["total"])

    # ----------------------------------------------------------- solving
    def set_load(self, value: float):
        """Height control: the ring height (nm); force control: the target force (pN)."""
        if self.control == "height":
            self.height.value = value
        else:
            self.target_force = value

    def save(self):
        """Snapshot of the state: (w, shear reference)."""
        return self.w.x.array.copy(), self.X_shear.x.array.copy()

    def restore(self, snapshot):
        self.w.x.array[:], self.X_shear.x.array[:] = snapshot

    def predict(self, t_new: float, history):
        """Tangent (Euler) predictor: one Newton update from the last converged state at
        the new load. (A secant predictor was measured to give 10⁴× larger initial
        residuals here and Newton divergence: the in-plane fluid modes are soft.)"""
        self.restore(history[-1][1])
        self.set_load(t_new)
        if self.control == "height":
            self.solver.single_step()

    def accept(self):
        """Mark the current state converged: it becomes the shear-stabilisation reference."""
        self.X_shear.x.array[:] = self.X0.x.array + self.w.x.array[self.map_u]

    def solve_at(self, load: float):
        """Newton at ``load``, then the shear relaxation passes; a failed pass fails the step
        (the stepper then restores the last converged state, reference included, and cuts)."""
        self.set_load(load)
        if self.control == "force":
            return self._solve_force(load)
        return self._solve_height()

    def _solve_height(self):
        self.relax_iterations = 0
        result = self.solver.solve()
        if result.converged:
            self.relax_iterations = self.relax(self.relax_passes)
            if self.relax_iterations is None:
                return dataclasses.replace(result, converged=False, failure=self._relax_failure)
            self.residual_norms = (result.residual_norm if self.relax_passes == 0
                                   else self._last_relax_norm, self.solver.residual_norm())
        return result

    def continuation(self, loading, fem_options) -> Iterator[dict]:
        """Converged steps from zero load to the target of ``loading`` (see module docstring)."""
        stop = loading.height_max if self.control == "height" else loading.force_max
        rules = StepRules(fem_options.initial_step, fem_options.min_step, fem_options.max_step,
                          max_failures=fem_options.max_failures)
        for step in natural_parameter(self, 0.0, stop, rules):
            rec = self.record()
            rec.update(load=step.load, newton_iterations=step.iterations,
                       relax_iterations=self.relax_iterations,
                       secant_updates=self.secant_updates,
                       residual_norm=self.residual_norms[0],
                       unbalanced_shear_norm=self.residual_norms[1],
                       step_size=step.step_size, step=step.index)
            yield rec

    def _solve_force(self, force: float):
        """Force control of the ring: find h with F(h) = ``force`` by secant iterations.

        g(h) = F(h) − F_target, F(h) the reaction of a height-controlled solve
        (Newton + relaxation passes, from the last converged state). Start: the
        last step's stiffness dF/dh, or at the first step the tether scale
        f0/ℓ = 2π√(2σκ)/√(κ/2σ) = 4πσ. Converged when |g| < 1e-7·max(F, 1 pN)
        (the reaction's round-off is ~1e-8 pN); fails after 8 secant updates.
        """
        self.secant_updates = 0

        start = self.save()
        h0, f0 = self._ring
        slope = self._ring_slope or 4.0 * math.pi * self.sigma_value
        points = [(h0, f0)]
        h = h0 + (force - f0) / slope
        total = 0
        tol = 1e-7 * max(abs(force), 1.0)
        for _ in range(8):
            self.restore(start)
            self.height.value = h
            self.solver.single_step()
            result = self._solve_height()
            total += result.iterations + (self.relax_iterations or 0)
            if not result.converged:
                return dataclasses.replace(result, iterations=total)
            f = self.reaction_force()
            if abs(f - force) < tol:
                self._ring_slope = (f - f0) / (h - h0) if h != h0 else slope
                self._ring = (h, f)
                # the step control sees the last solve's iterations (the step is as
                # easy as that solve was); the record gets all of them
                self.relax_iterations = total - result.iterations
                self.secant_updates = len(points) - 1
                return result
            points.append((h, f))
            (ha, fa), (hb, fb) = points[-2], points[-1]
            if hb == ha or fb == fa:
                break
            h = hb + (force - fb) * (hb - ha) / (fb - fa)
        failure = (f"force control: no ring height with F = {force:.6g} pN after "
                   f"{len(points) - 1} secant updates")
        log.info("%s", failure)
        return NewtonResult(False, total, 0, float("nan"), failure=failure)

    def relax(self, passes: int) -> int:
        """Remove the shear-stabilisation bias of a converged state (same load).

        The updated-reference shear term resists only the in-plane motion of
        the current step, but that resistance (μ × incremental shear) still
        biases the equilibrium, in proportion to μ and to the step size. Each
        pass makes the current state the reference (so the shear force is
        zero there) and re-solves; the remaining bias decays by a factor
        μ/(μ + k) per pass for a mode of stiffness k. Returns the Newton
        iterations spent, or None if a pass did not converge (the state is then
        left as it is: the caller restores).
        """
        total = 0
        self.accept()
        for k in range(passes):
            result = self.solver.solve()
            if not result.converged:
                self._relax_failure = f"shear relaxation pass {k + 1}: {result.reason_name}"
                log.info("%s", self._relax_failure)
                return None
            total += result.iterations
            self._last_relax_norm = result.residual_norm
            self.accept()
        return total

    # ---------------------------------------------------------------- output
    def surface(self) -> Surface | None:
        """The current surface on rank 0 (``None`` elsewhere; collective), for the field writer.

        Quadratic triangles at the P2 nodes of the deformed surface X0 + u; point
        fields ``tension_pN_per_nm`` (λ, P1, linear along each edge) and cell field
        ``mean_curvature_per_nm`` (∫_T H dA / ∫_T dA). ``displacement_nm`` is added
        by the writer from :meth:`reference_surface`.
        """
        return self._surface(self.X0.x.array.reshape(-1, 3) + self.w.x.array[self.map_u].reshape(-1, 3))

    def reference_surface(self) -> Surface | None:
        """The reference (flat) surface, same layout as :meth:`surface`."""
        return self._surface(self.X0.x.array.reshape(-1, 3))

    def _surface(self, points: np.ndarray) -> Surface | None:
        return shell3d.shell_surface(self.V_u, self.V_l, self.V_dg0, points, self.w.x.array[self.map_l],
                             self._cell_H, self._cell_A)
