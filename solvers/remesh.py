"""Remeshing the ALE shell: a new conformal chart of the current surface, and the state moved onto it.

Why (benchmarks/ale3d.md): the ALE model's mesh is a harmonic map of a fixed annulus onto the surface.
On a surface of revolution a harmonic map satisfies m′² − r² = C along the chart's log-radius (m the
meridian's arc length), C = 0 only when the chart's modulus ln(ρ_out/ρ_in) equals the surface's
∫dm/r. A collar narrowing the neck raises the surface's modulus (the neck adds ∫dm/r ≈ L_neck/r_neck),
the fixed chart cannot follow, and the elements stretch along the meridian by √(1 + C/r²), most in the
neck, until Newton stops (9–11 nm on the quick tube).

Here the surface is given a new chart, made for its current shape: the annulus 1 ≤ ρ ≤ exp(∫dm/r) of
:class:`geometry.surfaces.RevolvedProfile`, whose conformal map has isotropic elements everywhere, with
the 3D element size h(s) of the caller's size function (refined at the collar) and at most 2π r/n
(``elements_around`` n: the neck keeps n elements around as it narrows). The physics of the ALE model
depends on the surface only (the tension reservoir: no reference area; the collar acts at the current
height), so the state is moved exactly: the new reference X0 is the old surface at the new nodes,

    X0_new(ξ) = X_old(ρ_old(|ξ|) ξ/|ξ|),

ρ_old(ρ) the old chart radius at the meridian arc length s of the new one (the mean of the surface over
the angle fixes s(ρ_old)). A map of the angle to itself moves a non-round surface as well: nothing in
the transfer assumes axisymmetry, only the new chart's radial spacing does. The normal that the held
edges hold is carried the same way (:meth:`solvers.ale3d.AleShellModel._hold_normals`): the new reference
is the current surface, but the boundary condition stays the one the first model was given. The new model
then solves at the same collar radius, from u = 0 (its residual is the change of discretisation).

The collar ring of the new chart is the old ring's image (the curve at the old ring's chart radius,
held at the collar height by the ring rule), so the radius control measures the same material line.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from geometry import charts, surfaces
from geometry.transfer import ChartEdge, ChartField

log = logging.getLogger(__name__)

__all__ = ["Meridian", "sample_meridian", "conformal_chart", "state_profile", "model_on_profile", "place_midedge_nodes",
           "remesh", "settle", "RemeshingPath", "TRANSFERS"]

#: how :func:`remesh` moves the surface: the old field itself, or the revolved mean meridian (round)
TRANSFERS = ("field", "profile")


@dataclass
class Meridian:
    """The azimuthal mean of a surface along its chart's radial lines, from the OUTER edge to the INNER.

    t : ln ρ of the old chart (decreasing); s : the mean meridian's arc length (nm, from 0);
    r, z : the mean distance from the axis and height (nm); ovality : (max − min)/mean of r per line.
    """

    t: np.ndarray
    s: np.ndarray
    r: np.ndarray
    z: np.ndarray
    ovality: np.ndarray


def sample_meridian(model, samples: int = 2001, angles: int = 64) -> tuple[Meridian, ChartField]:
    """The mean meridian of ``model``'s current surface X0 + u (collective) and the gathered field."""
    field = ChartField(model.V_u, model.positions().ravel(), model.comm)
    inner, outer = model.chart.inner_radius, model.chart.outer_radius
    t = np.linspace(math.log(outer), math.log(inner), samples)
    phi = 2.0 * math.pi * np.arange(angles) / angles
    rho = np.exp(t)
    pts = np.stack([np.outer(rho, np.cos(phi)), np.outer(rho, np.sin(phi))], axis=2).reshape(-1, 2)
    x = field(pts).reshape(samples, angles, 3)
    r_line = np.hypot(x[..., 0], x[..., 1])
    r, z = r_line.mean(axis=1), x[..., 2].mean(axis=1)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    ovality = (r_line.max(axis=1) - r_line.min(axis=1)) / r
    return Meridian(t, s, r, z, ovality), field


def _rounded(value: float, digits: int) -> float:
    """``value`` to ``digits`` significant digits: gmsh's input, made the same for states that differ at
    round-off. gmsh is deterministic but not continuous in its input (measured: an annulus chart whose outer
    radius moves by 1e-14 relative gets another mesh, 21395 nodes instead of 21456), and a state solved on
    two processes differs from the serial one at round-off; rounded, the serial and the parallel run mesh
    the same chart unless a value lies within round-off of a rounding boundary (≈ 1e-13/1e-4 per size)."""
    return float(f"{value:.{digits}g}")


def around_capped_size(profile, size, elements_around: int):
    """The 3D element size h(s) = min(size(s), 2π r(s)/n), n = ``elements_around``, at the arc length s (nm,
    arrays) of ``profile``: at least n elements around every parallel, so a narrowing neck (or a cap's pole)
    keeps them."""
    n = float(elements_around)

    def capped(q):
        q = np.asarray(q, float)
        return np.minimum(size(q), 2.0 * math.pi * profile.radius(q) / n)
    return capped


def conformal_chart(profile, s_ring: float, size, elements_around: int, comm, symmetry: int = 0,
                    mirror: bool = False, rotation: float = 0.0):
    """The conformal chart of a revolved ``profile`` (:class:`geometry.surfaces.RevolvedProfile`): the
    annulus 1 ≤ ρ ≤ exp(∫ds/r) with a ring at the chart radius of the collar's arc length ``s_ring``
    (:func:`geometry.charts.ring_annulus_chart`), meshed for the 3D element size
    :func:`around_capped_size` of ``size(s)`` (nm), so the neck keeps ``elements_around`` elements around
    as it narrows; ``symmetry`` N ≥ 3: N turned copies of one sector's mesh (as the first mesh's
    ``fem.mesh_symmetry``, so a round state stays exactly round across remeshes); ``mirror``, ``rotation``:
    each sector two mirror images, the first starting at that angle (rad; as the first mesh's
    ``fem.mesh_mirror``, ``fem.mesh_rotation``). gmsh's inputs are rounded (:func:`_rounded`). Collective
    on ``comm``."""
    chart_size = profile.chart_size(around_capped_size(profile, size, elements_around))
    return charts.ring_annulus_chart(1.0, _rounded(profile.outer_chart_radius, 10),
                                     lambda rho: _rounded(float(chart_size(rho)), 4),
                                     rings=[_rounded(float(profile.chart_radius(s_ring)), 10)], comm=comm,
                                     symmetry=symmetry, mirror=mirror, rotation=rotation)


def state_profile(state) -> surfaces.RevolvedProfile:
    """The meridian of an axisymmetric state (:mod:`solvers.axisym_neck`: arrays s, r, z) as a
    :class:`geometry.surfaces.RevolvedProfile` with s = 0 at its lower end (z increasing along s, as the
    tube's first chart has it: the chart's outer edge at z = 0)."""
    s, r, z = state.s - state.s[0], state.r, state.z
    if z[-1] < z[0]:
        s, r, z = s[-1] - s[::-1], r[::-1], z[::-1]
    return surfaces.RevolvedProfile(s, r, z)


def model_on_profile(model, profile, s_ring: float, size, elements_around: int, embedding=None, symmetry: int = 0,
                     mirror: bool = False, rotation: float = 0.0, **changes):
    """``model`` (:class:`solvers.ale3d.AleShellModel`) rebuilt on the :func:`conformal_chart` of ``profile``
    (``size(s)``, ``elements_around`` as there; the collar ring at arc length ``s_ring``), its reference X0
    ``embedding`` (default: the profile revolved), the mid-edge nodes placed (:func:`place_midedge_nodes`);
    ``symmetry``, ``mirror``, ``rotation`` as :func:`conformal_chart`;
    ``changes`` as :meth:`solvers.ale3d.AleShellModel.rebuilt`. Unloaded and unsolved; collective."""
    chart = conformal_chart(profile, s_ring, size, elements_around, model.comm, symmetry, mirror, rotation)
    embedding = profile.embedding() if embedding is None else embedding

    def height(x):
        return profile.height(profile.arclength(np.hypot(x[0], x[1])))

    new = model.rebuilt(chart, embedding, height, **changes)
    place_midedge_nodes(new, embedding)
    return new


def _ring_chart_radius(model) -> float:
    """The chart radius of the model's collar ring (its nodes' mean; all processes)."""
    from mpi4py import MPI

    xy = model.V_u.tabulate_dof_coordinates()[model._ring_nodes, :2]
    total = model.comm.allreduce(float(np.sum(np.hypot(xy[:, 0], xy[:, 1]))), op=MPI.SUM)
    return total / model._ring_count


def place_midedge_nodes(model, embedding, iterations: int = 4) -> float:
    """Move the free P2 mid-edge nodes of a new ``model`` (u = 0) along its reference surface until each
    sits, in its tangent plane, at its edge's chord midpoint: the state :class:`solvers.ale3d.MidEdgeRule`
    holds. Returns the largest last chart correction (chart units); collective (ghosts updated).

    Why: a node interpolated at the chart's straight-edge midpoint lies ≈ h²/8 · |∇ log(conformal factor)|
    off the 3D midpoint along the surface (0.1 nm for h = 4 nm on a 20 nm tube: 10 pN of rule force per
    node). Measured at a collar radius of 12.5 nm (quick tube): without this step the remeshed model's
    residual is 850 pN and Newton diverges at once (its first update moves 4000 nodes by more than 1 nm);
    with it, 68 pN and 4 iterations. The nodes move on the surface X0 = ``embedding`` (chart points → 3D),
    by Gauss–Newton in the chart: δξ = −J⁺ (X(ξ) − ½(x_a + x_b)), J = ∂X/∂ξ by differences.
    """
    rule = model.midedge_rule
    X = model.X0.x.array.reshape(-1, 3)
    xi = model.V_u.tabulate_dof_coordinates()[rule.mids, :2].copy()
    target = 0.5 * (X[rule.ends[:, 0]] + X[rule.ends[:, 1]])
    correction = 0.0

    def at(points):
        return embedding(points.T).T if len(points) else np.zeros((0, 3))

    for _ in range(iterations):
        if not len(xi):
            break
        eps = 1e-6 * np.maximum(np.hypot(xi[:, 0], xi[:, 1]), 1.0)[:, None]
        x = at(xi)
        jac = np.stack([(at(xi + eps * [1.0, 0.0]) - x) / eps, (at(xi + eps * [0.0, 1.0]) - x) / eps], axis=2)
        step = -np.einsum("nij,nj->ni", np.linalg.pinv(jac), x - target)
        xi += step
        correction = float(np.abs(step).max())
    if len(xi):
        X[rule.mids] = at(xi)
    model.X0.x.scatter_forward()
    model.accept()
    from mpi4py import MPI

    return model.comm.allreduce(correction, op=MPI.MAX)


def remesh(model, size, elements_around: int, transfer: str = "field", symmetry: int = 0, **changes):
    """A new :class:`solvers.ale3d.AleShellModel` on a conformal chart of ``model``'s current surface,
    its state moved there (module docstring); collective. Returns (new model, :class:`Meridian`).

    ``size(d)``: the 3D element size (nm) at meridian arc length d (nm) from the collar ring;
    ``elements_around``: the least number of elements around the neck (h ≤ 2π r/n); ``symmetry``: the new
    chart's sectors (:func:`conformal_chart`; 0: none; a mirrored chart of as many sectors stays mirrored,
    about the same lines, so that a state symmetric about one keeps that symmetry); ``changes``: model
    options the new model takes otherwise (:meth:`solvers.ale3d.AleShellModel.rebuilt`).
    The new model carries the old one's load (collar pressure, tension, control, target radius) and its
    reference collar radius (so constriction stays measured from the start); it is not solved.

    The area constraint A(u) = A₀ of ``tension = "area"`` carries the area *change*, not the number A₀:
    the new reference is A₀_new = A_new(0) + (A₀ − A_old(u)), A_new(0) the new mesh's area of the moved
    surface. Two meshes measure one surface apart where their boundary nodes differ: without
    ``fem.exact_edges`` a clamped edge's mid-edge nodes sag along the surface by r(1 − cos(π/n)) (the
    chart's chords), and a new mesh sags in its own way (on the CI tube, 8/2 nm: −15.2 nm² at the unpinched
    state, all of it at the ends; weighted by sin²(πz/L) the two meshes agree to 0.007 nm²). Held to the old
    number, the remeshed shell must find that area in its interior. Measured on the CI tube remeshed at a
    collar radius of 19.75 nm: its line load at 19.50 nm was 3.381 pN/nm, 13.6 % above the unremeshed 2.977
    (axisymmetric twin 2.775), its tension −3.12 pN/nm against −2.69.

    The new boundary nodes take the old surface on the old edge's chords (:class:`ChartEdge`), not on its
    circle: the circle of a hole lies inside the old boundary cells, where the old surface has left the
    clamped edge. Measured on the unpinched CI tube with ``fem.exact_edges`` (scratch probe, 2026-12-24):
    mapped to the circle, the remeshed top edge lay at z = 39.850–40 nm and the new mesh measured the
    surface 12.52 nm² short of the old one; on the chords, at z = 40 nm to 1e-14 and 4.5e-4 nm² apart
    (without ``exact_edges``: 1.63 nm², the outer edge's chords).
    """
    if transfer not in TRANSFERS:
        raise ValueError(f"transfer must be one of {TRANSFERS}, got {transfer!r}")
    meridian, field = sample_meridian(model)
    t_ring = math.log(_ring_chart_radius(model))
    s_ring = float(np.interp(-t_ring, -meridian.t, meridian.s))          # t decreases along s
    profile = surfaces.RevolvedProfile(meridian.s, meridian.r, meridian.z)

    held = ChartField(model.V_u, model.held_normal_target.ravel(), model.comm)

    edges = [(model.chart.inner_radius, ChartEdge(model.V_u, model.chart.facet_tags, charts.INNER, model.comm)),
             (model.chart.outer_radius, ChartEdge(model.V_u, model.chart.facet_tags, charts.OUTER, model.comm))]

    def old_chart_point(x):
        """The old chart's point (N × 2) on the same radial line at the same mean-meridian arc length; a
        point that lands on the old chart's edge circle is put on the edge's chords (:class:`ChartEdge`)."""
        rho = np.hypot(x[0], x[1])
        scale = np.exp(np.interp(profile.arclength(rho), meridian.s, meridian.t)) / rho
        points = np.stack([x[0] * scale, x[1] * scale], axis=1)
        for radius, edge in edges:
            on = np.abs(rho * scale - radius) <= 1e-9 * radius
            if np.any(on):
                points[on] = edge.onto(points[on])
        return points

    def embed(x):
        return field(old_chart_point(x)).T

    def held_normal(x):           # the held edges keep the normal they were given (AleShellModel._hold_normals)
        return held(old_chart_point(x)).T

    mirrored = bool(model.chart.mirrored and symmetry == model.chart.sectors)     # the mirrors stay where they are
    new = model_on_profile(model, profile, s_ring, lambda s: size(np.abs(s - s_ring)), elements_around,
                           embed if transfer == "field" else None, symmetry, mirror=mirrored,
                           rotation=model.chart.rotation if mirrored else 0.0, held_normal=held_normal, **changes)
    new.set_control(model.control)
    new.collar.update(float(model.collar.pressure.value))
    new.tension.value = float(model.tension.value)
    new.target_radius = model.target_radius
    new.reference_ring_radius = model.reference_ring_radius
    old_area, new_area = _area(model), _area(new)
    new.reference_area = new_area + (model.reference_area - old_area)
    log.info("remeshed: chart modulus %.4f (was %.4f), %d dofs (were %d), ring radius %.6f nm (was %.6f), "
             "area %.6f nm² (was %.6f; reference %.6f, was %.6f)",
             math.log(profile.outer_chart_radius), math.log(model.chart.outer_radius / model.chart.inner_radius),
             new.num_dofs, model.num_dofs, new.ring_radius(), model.ring_radius(), new_area, old_area,
             new.reference_area, model.reference_area)
    return new, meridian


def _area(model) -> float:
    """The discrete area of ``model``'s current surface (nm², all processes)."""
    from solvers.newton import assemble_scalar

    return assemble_scalar(model.scalar_forms["area"])


class _ResidualShift:
    """The nodal term −w F₀ of :class:`solvers.newton.NewtonSolver` (``nodal``): the homotopy of :func:`settle`."""

    def __init__(self, residual):
        self.residual = residual
        self.weight = 1.0

    def add_residual(self, b):
        b.axpy(-self.weight, self.residual)

    def add_jacobian(self, A):
        """The shift is constant: nothing to add."""


def settle(model, load: float, first: float = 0.5, smallest: float = 1.0 / 64.0, flow=None,
           flow_first: bool = False):
    """Solve a remeshed ``model`` at ``load`` from its transferred state, by the Newton homotopy

        F(u, P) − (1 − τ) F₀ = 0,   τ: 0 → 1,

    F₀ the residual of the transferred state (a fresh discretisation's residual: the old surface sampled
    by new elements), the splitting field N̂ held; then the model's own solve at ``load``. Returns that
    :class:`solvers.newton.NewtonResult` (``iterations`` summed over the homotopy), or the first failed
    one once a step of τ below ``smallest`` fails. Collective.

    Why: measured on the quick tube, the transferred state's residual grows as the neck narrows (68 pN at a
    collar radius of 12.5 nm, 185 pN at 8 nm) and from 8 nm on a plain Newton solve diverges (its first update
    raises ‖F‖ to 2300 pN); the homotopy removes F₀ in steps (τ = ½, 1 first; halved on a failure).

    ``flow`` (:class:`solvers.relaxation.RelaxationRules`, or None): where the homotopy fails, the viscous
    flow of :func:`solvers.relaxation.relax` from the transferred state instead, to an equilibrium of the model
    itself at ``load`` (the flow's last, frictionless solve). Why: on a soft branch the homotopy path can turn back in τ (a
    fold: measured on the CI tube's buckled branch at a collar radius of 18.13 nm, where the remeshed state's
    softest mode, θ ≈ 2e-4 pN/nm³, carries F₀; the homotopy stopped at τ = 0.859 at an unstable state,
    benchmarks/ale3d.md), while each flow step descends in energy and follows no parameter that can fold.
    ``flow_first``: the flow first, the homotopy only where it fails. Why: on the 4/1 tube's buckled branch
    both remeshes' homotopies failed, each after six halved τ steps of up to 15 Newton iterations (656 s and
    536 s with the flows that then converged in 3 and 6 steps); benchmarks/ale3d.md, "Remeshes by the flow
    first"."""
    model.set_load(load)
    model.accept()
    transferred = model.save()
    if flow is not None and flow_first:
        from solvers.relaxation import solve_by_flow

        result = solve_by_flow(model, flow, transferred, None, "settle")
        if result.converged:
            return result
        log.info("settle: the flow from the transferred state failed (%s); the homotopy instead", result.failure)
        # solve_by_flow's restore() brought back the transferred state with all that accept() set for it
        return _add_iterations(_homotopy(model, load, first, smallest), result.iterations)
    result = _homotopy(model, load, first, smallest)
    if result.converged or flow is None:
        return result
    from solvers.relaxation import solve_by_flow

    log.info("settle: the homotopy failed; the transferred state flows instead")
    return solve_by_flow(model, flow, transferred, result, "settle")


def _add_iterations(result, iterations: int):
    import dataclasses

    return dataclasses.replace(result, iterations=result.iterations + iterations)


def _homotopy(model, load: float, first: float, smallest: float):
    """:func:`settle`'s homotopy, from the model's current (transferred, accepted) state at ``load``; on a
    failure the model is left at the homotopy's last converged τ."""
    from constrict import compat

    newton = model.newton
    residual = newton.vector.duplicate()
    newton._assemble_residual(newton.snes, compat.petsc_vec(model.w), residual)
    shift = _ResidualShift(residual)
    newton.nodal = tuple(newton.nodal) + (shift,)
    tau, step, iterations = 0.0, float(first), 0
    try:
        # the states on the way are no equilibria of the model: they may hold the turn about the axis
        # (fem.phase_condition; the model's own solve at the end does not)
        with model.turn_held():
            while tau < 1.0:
                target = min(1.0, tau + step)
                shift.weight = 1.0 - target
                snapshot = model.save()
                result = model._solve_once()
                if result.converged:
                    tau, iterations = target, iterations + result.iterations
                    continue
                model.restore(snapshot)
                step *= 0.5
                log.info("settle: the homotopy step to τ = %.4g failed (%s); step %.4g", target, result.reason_name,
                         step)
                if step < smallest:
                    break
    finally:
        newton.nodal = tuple(term for term in newton.nodal if term is not shift)
        residual.destroy()
    if tau < 1.0:
        log.info("settle: the homotopy stopped at τ = %.4g", tau)
        return _add_iterations(result, iterations)
    return _add_iterations(model.solve_at(load), iterations)


class RemeshingPath:
    """Natural-parameter continuation of a model that is remeshed on the way (physics-free).

    ``remesh(model)`` returns a new, unsolved model carrying the old one's load (:func:`remesh`);
    ``needs_remesh(model)`` says after each converged step but the last whether to remesh now (e.g. the element
    quality fell below a bound). The new model is solved at the current load by :func:`settle`. A run of
    failed steps (:class:`solvers.continuation.ContinuationError`) also triggers a remesh, once per converged
    state: if the steps fail again from the fresh mesh, the error is raised. A new mesh must converge at the
    current load. Where one made for the element quality does not, the path goes on on the old mesh (its
    state is converged; the quality bound is a trigger, not a limit of the old mesh) and tries again
    ``retry_steps`` steps later; where one made after failed steps does not, :class:`ContinuationError` (the
    last converged state, on the old mesh, is kept). :attr:`model` is the current model, :attr:`remeshes`
    one dict per remesh (load, dofs, Newton iterations, time), :attr:`failed_remeshes` one per new mesh
    that did not converge (load, why, dofs, reason, time); ``on_remesh(old, new)`` is called after each
    remesh, before the next step; ``flow``: :func:`settle`'s fallback (None: none), tried first with
    ``flow_first``.

    Why the retry: the cap's off-axis buckled neck (benchmarks/neck3d_cap.md) reached the quality bound at a
    collar radius of 13.68 nm, where the new mesh's homotopy did not converge, and the run stopped there
    although the old mesh still converged (its element quality 0.45).
    """

    def __init__(self, model, remesh, needs_remesh, on_remesh=None, max_remeshes: int = 100, retry_steps: int = 2,
                 flow=None, flow_first: bool = False):
        self.model = model
        self.flow = flow
        self.flow_first = bool(flow_first)
        self._remesh = remesh
        self._needs_remesh = needs_remesh
        self._on_remesh = on_remesh
        self.max_remeshes = int(max_remeshes)
        self.retry_steps = int(retry_steps)
        self.remeshes: list[dict] = []
        self.failed_remeshes: list[dict] = []

    def _replace(self, load: float, why: str) -> bool:
        """Remesh at ``load``: True, or False where the new mesh did not converge (the old model kept, the
        attempt in :attr:`failed_remeshes`). Raises :class:`ContinuationError` past ``max_remeshes``."""
        import time
        from solvers.continuation import ContinuationError

        if len(self.remeshes) >= self.max_remeshes:
            raise ContinuationError(f"remesh at load {load:.6g}: {self.max_remeshes} remeshes already (max_remeshes)")
        start = time.perf_counter()
        new = self._remesh(self.model)
        result = settle(new, load, flow=self.flow, flow_first=self.flow_first)
        if not result.converged:
            self.failed_remeshes.append({"load": load, "why": why, "dofs": new.num_dofs,
                                         "reason": getattr(result, "reason_name", "diverged"),
                                         "time_s": time.perf_counter() - start})
            return False
        info = {"load": load, "why": why, "dofs": new.num_dofs, "old_dofs": self.model.num_dofs,
                "iterations": result.iterations, "time_s": time.perf_counter() - start}
        self.remeshes.append(info)
        log.info("remeshed at load %.6g (%s): %d → %d dofs, %d Newton iterations, %.1f s", load, why,
                 info["old_dofs"], info["dofs"], result.iterations, info["time_s"])
        old, self.model = self.model, new
        if self._on_remesh is not None:
            self._on_remesh(old, new)
        return True

    def steps(self, start: float, stop: float, rules, after_step=None, easy_iterations: int = 4):
        """Yield :class:`solvers.continuation.Step` from ``start`` to ``stop`` (indices count on across
        remeshes); raises :class:`ContinuationError` as :func:`solvers.continuation.natural_parameter`,
        whose ``after_step`` hook and ``easy_iterations`` it passes on (the hook acts on the current
        :attr:`model`)."""
        import dataclasses
        from solvers.continuation import ContinuationError, natural_parameter, reached

        load, count, fresh = start, 0, False
        retry_at = 0                      # no remesh for the element quality before this step (a failed one)

        def hook(step) -> bool:           # the caller's hook sees the step's index across remeshes
            return after_step(dataclasses.replace(step, index=count + 1))

        while True:
            try:
                for step in natural_parameter(self.model, load, stop, rules, easy_iterations=easy_iterations,
                                              after_step=hook if after_step is not None else None):
                    load, fresh, count = step.load, False, count + 1
                    rules = dataclasses.replace(rules, initial=step.step_size)
                    yield dataclasses.replace(step, index=count)
                    last = reached(load, stop, 1.0 if stop >= start else -1.0)
                    # no remesh after the last step, nor before a failed one's retry
                    if not last and count >= retry_at and self._needs_remesh(self.model):
                        break
                else:
                    return
                why = "element quality"
            except ContinuationError as exc:
                if fresh:
                    raise
                log.info("steps failed at load %.6g (%s): remeshing", load, exc)
                why = "failed steps"
            if self._replace(load, why):
                fresh = True
                continue
            failed = self.failed_remeshes[-1]
            if why == "failed steps":
                raise ContinuationError(f"remesh at load {load:.6g} ({why}): the new mesh did not converge "
                                        f"({failed['reason']})")
            retry_at = count + self.retry_steps
            log.warning("remesh at load %.6g (%s): the new mesh did not converge (%s); going on on the old mesh, "
                        "the next remesh for the element quality after step %d", load, why, failed["reason"],
                        retry_at)
