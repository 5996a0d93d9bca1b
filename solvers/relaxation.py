"""Viscous relaxation: from an unstable equilibrium to a stable one of the same constraints (branch switching).

Past a symmetry-breaking bifurcation the round state is still an equilibrium, but a saddle: Newton from a
perturbed round state may land on it again, and a buckled state of a double (O(2)) bifurcation has a
zero mode (its rotation about the axis), so an amplitude-controlled sweep's bordered system is nearly
singular there. A gradient flow has neither trouble. Its implicit Euler steps (pseudo-transient
continuation; Kelley & Keyes, SIAM J. Numer. Anal. 35, 1998)

    c M (u_{k+1} − u_k) + F(u_{k+1}, P, Λ) = 0,   M = ∫ (δu·n)(v·n) dA₀ at u_k,

with the model's borders (collar radius, area), are each the stationarity of Π + (c/2)‖u − u_k‖²_M on the
constraints: a descent step of Π, which leaves a saddle along its unstable modes and stops at a minimum
(the rotation of a buckled state costs nothing, so the flow stops anywhere on that orbit). c (pN/nm³) is
the friction of the normal motion, in the units of the stability modes' θ (the same M); it sets the
route, and where several minima are near, the route may choose among them (measured on the L = 40 nm
tube at 18.5 nm: two seeds and frictions 0.026 and 0.076 pN/nm³ ended 0.04 % apart in line load). A step's matrix is J + cM: a mode of θ > −c is damped, so with c
above the start's |θ| every step moves away from the saddle (at smaller c implicit Euler flips the
unstable mode across it, and Newton with no friction lands on the saddle again). c falls (longer
pseudo-time steps) once the flow settles (:class:`RelaxationRules`); the flow ends once the state is an
equilibrium of the model itself: a solve without the friction, from the flow's last state, converges
(the model's own tolerances) and, if asked, is stable.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from constrict import compat

log = logging.getLogger(__name__)

__all__ = ["NormalFriction", "RelaxationRules", "RelaxationResult", "SaddleExit", "relax", "solve_by_flow",
           "leave_saddle"]


class NormalFriction:
    """The term c M (u − u_ref) of the flow (:class:`solvers.newton.NewtonSolver` ``nodal``), M the normal
    mass ∫ (δu·n)(v·n) dA₀ of the step's start (n its normal; :meth:`solvers.shell3d.ShellModel.lowest_mode`
    weighs its modes by the same M, so c, pN/nm³, compares with their θ: a mode of θ > −c is damped in a
    step, one of θ < −c flips). Zero on the Dirichlet rows. ``model``: a :class:`solvers.shell3d.ShellModel`.
    """

    def __init__(self, model, coefficient: float):
        self.model = model
        self.coefficient = float(coefficient)
        self.reference = compat.petsc_vec(model.w).copy()
        self._work = self.reference.duplicate()
        self._product = self.reference.duplicate()
        self.set_reference()

    def set_reference(self):
        """u_ref ← the current u, M at the current state (the start of the next pseudo-time step)."""
        self.mass = self.model.normal_mass()
        compat.petsc_vec(self.model.w).copy(self.reference)

    def add_residual(self, b):
        self.reference.copy(self._work)
        self._work.aypx(-1.0, compat.petsc_vec(self.model.w))        # u − u_ref
        self.mass.mult(self._work, self._product)
        b.axpy(self.coefficient, self._product)

    def add_jacobian(self, A):
        A.axpy(self.coefficient, self.mass, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)

    def destroy(self):
        for vec in (self.reference, self._work, self._product):
            vec.destroy()


@dataclass(frozen=True)
class RelaxationRules:
    """Friction schedule of :func:`relax`. ``initial`` c₀ (pN/nm³): above |θ| of the start's unstable modes
    (a few times), so that each step leaves the saddle instead of flipping across it. c stays at c₀ while
    the flow gathers speed (the step's normal motion grows); once that motion has fallen below half its
    peak the state is near the end, and c is divided by ``fall`` after each step of at most ``easy``
    Newton iterations, and a frictionless solve is tried every ``check_every`` steps. A failed step is
    retried with c × ``rise``; the flow gives up after ``max_steps`` steps or when c exceeds
    ``initial``·``max_rise``."""

    initial: float
    fall: float = 2.0
    rise: float = 4.0
    easy: int = 4
    max_rise: float = 1e4
    max_steps: int = 120
    check_every: int = 3


@dataclass
class RelaxationResult:
    """Outcome of :func:`relax`: ``converged`` (the final frictionless solve), the steps taken, the last
    friction (pN/nm³), the largest normal motion of the whole flow (nm), one dict per step (``history``)."""

    converged: bool
    steps: int
    coefficient: float
    travel: float
    reason: str = ""
    history: list = field(default_factory=list)


def _largest_normal_part(model, du: np.ndarray) -> float:
    """max over the nodes of |du·N̂| (N̂ the ALE model's splitting normal; the full |du| for a model without
    one), du of shape (nodes, 3) (nm; all processes)."""
    normal = getattr(model, "N", None)
    if normal is None:
        local = float(np.max(np.linalg.norm(du, axis=1))) if len(du) else 0.0
    else:
        local = float(np.max(np.abs(np.sum(du * normal.x.array.reshape(-1, 3)[: len(du)], axis=1)))) if len(du) else 0.0
    return model.comm.allreduce(local, op=MPI.MAX)


def _max_normal_motion(model, start: np.ndarray) -> float:
    """max over the nodes of |(u − u_start)·N̂| (nm; all processes)."""
    return _largest_normal_part(model, (model.w.x.array[model.map_u] - start[model.map_u]).reshape(-1, 3))


def relax(model, rules: RelaxationRules, progress=None, stable: bool = True) -> RelaxationResult:
    """Follow the viscous flow of ``model`` (module docstring) from its current state, under its current
    control, to an equilibrium without friction; with ``stable``, one that :meth:`stability` calls stable
    (a frictionless solve near the saddle the flow leaves lands on that saddle again: it is not the end).
    The model is left at that equilibrium (accepted) when converged, else at the flow's last converged
    step. ``progress(step_dict)`` is called after each step (collective)."""
    friction = NormalFriction(model, rules.initial)
    newton = model.newton
    plain_nodal = tuple(newton.nodal)
    newton.nodal = plain_nodal + (friction,)    # read at each assembly, by the bordered solvers too
    start = model.w.x.array.copy()
    history, peak, settling = [], 0.0, False

    def result(converged, step, reason=""):
        return RelaxationResult(converged, step, friction.coefficient, _max_normal_motion(model, start), reason,
                                history)
    try:
        for step in range(1, rules.max_steps + 1):
            snapshot = model.save()
            before = model.w.x.array.copy()
            model.accept()                     # N̂ of the state the step starts from
            friction.set_reference()
            outcome = model._solve_once()
            if not outcome.converged:
                model.restore(snapshot)
                friction.coefficient *= rules.rise
                log.info("relaxation step %d failed (%s): friction %.3g pN/nm³", step, outcome.reason_name,
                         friction.coefficient)
                if friction.coefficient > rules.initial * rules.max_rise:
                    return result(False, step, f"the friction exceeded {rules.initial * rules.max_rise:g} pN/nm³")
                continue
            moved = _max_normal_motion(model, before)
            peak = max(peak, moved)
            settling = settling or moved < 0.5 * peak
            entry = {"step": step, "friction_pN_per_nm3": friction.coefficient, "iterations": outcome.iterations,
                     "step_motion_nm": moved, "travel_nm": _max_normal_motion(model, start),
                     "pressure_pN_per_nm2": float(model.collar.pressure.value), "settling": settling}
            history.append(entry)
            if progress is not None:
                progress(entry)
            if not settling:
                continue
            if outcome.iterations <= rules.easy:
                friction.coefficient /= rules.fall
            if step % rules.check_every == 0 and _frictionless_solve(model, newton, plain_nodal, friction, stable):
                return result(True, step)
        return result(False, rules.max_steps, f"no equilibrium within {rules.max_steps} steps")
    finally:
        newton.nodal = plain_nodal
        friction.destroy()


def solve_by_flow(model, rules: RelaxationRules, start, failed, what: str):
    """A solve that Newton could not do, done by the flow instead: from the snapshot ``start`` (the model's
    ``save()``, at the load wanted), :func:`relax` to an equilibrium of the model itself (its last, frictionless
    solve; not required stable). Returns a converged :class:`solvers.newton.NewtonResult` (its iterations: the
    failed solve's and the flow's), or ``failed`` (the Newton result that failed; None where no Newton solve
    was tried) with the flow's reason added and the model back at ``start``. ``what`` names the solve in the
    log. Collective.

    No second solve follows the flow's end: measured on the CI tube's buckled branch at 18.38 nm, one from
    there, with N̂ moved to that state, diverged (benchmarks/ale3d.md, "The buckled branch past 18.75 nm")."""
    import dataclasses

    from solvers.newton import NewtonResult

    model.restore(start)
    flow = relax(model, rules, stable=False)
    log.info("%s by a flow (Newton: %s): %s after %d steps, largest normal motion %.3f nm", what,
             "not tried" if failed is None else failed.reason_name,
             "converged" if flow.converged else "FAILED (" + flow.reason + ")", flow.steps, flow.travel)
    iterations = sum(entry["iterations"] for entry in flow.history)
    if not flow.converged:
        model.restore(start)
        if failed is None:
            return NewtonResult(False, iterations, 0, math.nan, failure=f"the flow: {flow.reason}")
        return dataclasses.replace(failed, iterations=failed.iterations + iterations,
                                   failure=f"{failed.reason_name}; the flow: {flow.reason}")
    spent = 0 if failed is None else failed.iterations
    return NewtonResult(True, spent + iterations, 2, model.residual_norm())


def _frictionless_solve(model, newton, plain_nodal, friction, stable: bool) -> bool:
    """Solve the model itself from the flow's state; keep the result if it converged (and, with ``stable``,
    is stable), else go back."""
    snapshot = model.save()
    newton.nodal = plain_nodal
    try:
        result = model.equilibrate()          # with the model's own shear relaxation passes, if it has any
        log.info("relaxation: frictionless solve %s (%d iterations)", "converged" if result.converged else
                 result.reason_name, result.iterations)
        if result.converged:
            model.accept()
            if not stable:
                return True
            inertia = model.stability()
            log.info("relaxation: the frictionless state is %s (excess %d)", inertia.verdict, inertia.excess)
            if inertia.stable:
                return True
        model.restore(snapshot)
        return False
    finally:
        newton.nodal = plain_nodal + (friction,)


@dataclass
class SaddleExit:
    """Outcome of :func:`leave_saddle`: the seed mode (θ in pN/nm³, azimuthal number n), the flow
    (:class:`RelaxationResult`; None when there was no negative mode to seed), and on a mirrored mesh the
    azimuth (degrees) of the mirror the seed was made symmetric about (None: the mode as it was;
    :func:`solvers.mirror.aligned_seed`)."""

    theta: float
    mode_number: int
    flow: RelaxationResult | None
    mirror_deg: float | None = None

    @property
    def converged(self) -> bool:
        return self.flow is not None and self.flow.converged


def leave_saddle(model, seed: float = 0.2, friction: float = 4.0, count: int = 4, progress=None) -> SaddleExit:
    """From an unstable equilibrium of ``model`` (after its :meth:`stability`) to a stable one of the same
    control: the most negative of the ``count`` modes nearest θ = −0.05 pN/nm³ (under radius control an
    n = 0 mode does not count: the bordered collar radius removes the mean radius's change), scaled to a
    largest normal displacement of ``seed`` nm, is added to the state, which then flows (:func:`relax`,
    friction c₀ = ``friction``·|θ|) to a frictionless, stable equilibrium. A seed along the unstable
    mode is the branch switch of a gradient flow: the flow leaves the saddle along that mode and stops
    at a minimum, whichever sign the seed has (for the n ≥ 1 pairs of a round neck the two signs are one
    state turned about the axis). On a mirrored mesh (``fem.mesh_mirror``) the seed is the mode's part
    symmetric about one of the state's mirrors (:func:`solvers.mirror.aligned_seed`), so the flow and the
    branch beyond keep that mirror. On failure the model is back at the saddle. Collective."""
    snapshot = model.save()
    modes = model.softest_modes(count, target=-0.05, vectors=True)
    candidates = [m for m in modes if m["mode_number"] != 0] if model.control == "radius" else modes
    chosen = min(candidates or modes, key=lambda m: m["theta"]) if modes else None
    phi = chosen["vector"].array_r.copy() if chosen is not None else None
    for m in modes:
        m["vector"].destroy()
    if chosen is None or chosen["theta"] >= 0.0:
        return SaddleExit(chosen["theta"] if chosen else float("nan"), chosen["mode_number"] if chosen else -1, None)
    owned = phi.size
    from solvers.mirror import aligned_seed

    phi, mirror, _ = aligned_seed(model, phi)       # on a mirrored mesh: symmetric about one of the state's mirrors
    mirror_deg = None if mirror is None else math.degrees(mirror)
    phi[model.fixed_dofs[model.fixed_dofs < owned]] = 0.0
    u_owned = model.map_u[model.map_u < owned]           # the displacement dofs among the owned ones
    scale = _largest_normal_part(model, phi[u_owned].reshape(-1, 3))
    model.w.x.array[:owned] += (seed / scale) * phi
    model.w.x.scatter_forward()
    flow = relax(model, RelaxationRules(initial=friction * abs(chosen["theta"])), progress=progress)
    if not flow.converged:
        model.restore(snapshot)
    log.info("left the saddle along θ = %.3e pN/nm³ (n = %d): %s after %d flow steps, largest normal motion %.3f nm",
             chosen["theta"], chosen["mode_number"], "stable" if flow.converged else "FAILED: " + flow.reason,
             flow.steps, flow.travel)
    return SaddleExit(chosen["theta"], chosen["mode_number"], flow, mirror_deg)
