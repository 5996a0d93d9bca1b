"""Newton's method for dolfinx forms through PETSc SNES.

One matrix and one vector are created for the whole run and reused (the
symbolic factorisation of the direct solver is kept between iterations and
continuation steps).

PETSc options. Every problem kind has one stable prefix (``pull3d_`` for the
3D tube pulling), so a user can steer its solver through ``PETSC_OPTIONS``,
e.g. ``PETSC_OPTIONS="-pull3d_snes_max_it 5 -pull3d_snes_monitor"``. The
project's defaults (:func:`default_options`) are put into PETSc's global
options database only for the options the user has not set, and only while
this solver reads them (construction and each solve: MUMPS reads its ICNTL
options at the factorisation); they are removed afterwards, so a user's
option always wins and nothing of the project lingers in the database.

Every solve reports the SNES converged reason; a negative reason (diverged,
line-search failure, maximum iterations) is a failure that the caller must
handle (cut the step back), never an accepted state.
"""
from __future__ import annotations

import contextlib
import logging
import math
from dataclasses import dataclass

import numpy as np
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from petsc4py import PETSc

from constrict import compat
from solvers.split_forms import SplitBilinearForm

log = logging.getLogger(__name__)


@dataclass
class NewtonResult:
    """Outcome of one nonlinear solve."""

    converged: bool
    iterations: int
    reason: int
    residual_norm: float
    failure: str = ""   # what failed, when it was not the SNES solve itself (a relaxation pass, the secant)

    @property
    def reason_name(self) -> str:
        """What ended the solve: the failure text if set, else SNES's converged reason."""
        if self.failure:
            return self.failure
        names = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)}
        return names.get(self.reason, str(self.reason))


def default_options(rtol=1e-10, atol=1e-6, max_it=12, linesearch="basic", stol=1e-12) -> dict:
    """SNES/KSP options: full Newton steps (failures are handled by cutting the load
    step), MUMPS LU. Converged when ‖F‖ < atol or ‖F‖ < rtol‖F₀‖ or the Newton update
    ‖δw‖ < stol‖w‖; the residual rows are nodal forces (pN) and area errors (nm²).

    Measured (3D pulling): the residual's round-off floor is 1.5e-8 pN at 11k–24k
    dofs and F ≈ 10 pN, and 1.3e-7 pN on the 40 nm patch at F ≈ 19 pN; an atol
    below the floor can never be met once converged (the continuation then
    stalls). atol = 1e-6 pN is above both and still 1e-7 of the force; stol =
    1e-12 accepts a state whose update has reached round-off.

    MUMPS needs extra workspace (ICNTL(14)) on the indefinite (u, λ) saddle-point
    system (model.md §5: INFOG(1) = −9 otherwise).
    """
    return {
        "snes_type": "newtonls",
        "snes_linesearch_type": linesearch,
        "snes_rtol": rtol,
        "snes_atol": atol,
        "snes_stol": stol,
        "snes_max_it": max_it,
        "snes_max_funcs": 10000,
        "ksp_type": "preonly",
        "pc_type": "lu",
        "pc_factor_mat_solver_type": "mumps",
        "mat_mumps_icntl_14": 200,
    }


@contextlib.contextmanager
def projected_options(prefix: str, defaults: dict):
    """``defaults`` in PETSc's options database under ``prefix`` where the user set nothing, for the block.

    Collective: every rank sees the same options (PETSC_OPTIONS reaches all of them).
    Removed afterwards, so a user's option always wins and nothing lingers.
    """
    opts = PETSc.Options()
    added = []
    for key, value in defaults.items():
        name = prefix + key
        if not opts.hasName(name):
            opts[name] = value
            added.append(name)
    try:
        yield
    finally:
        for name in added:
            opts.delValue(name)


class NewtonSolver:
    """SNES Newton solver of F(w) = 0 with Jacobian J, Dirichlet conditions ``bcs``.

    Parameters
    ----------
    residual, jacobian : compiled dolfinx forms of F and dF/dw (the Jacobian may be a
        :class:`solvers.split_forms.SplitBilinearForm`: the sum of compiled blocks).
    w : the unknown Function (solution updated in place).
    bcs : Dirichlet conditions (their values may change between solves).
    prefix : PETSc options prefix.
    options : dict of PETSc options (see :func:`default_options`).
    """

    def __init__(self, residual, jacobian, w, bcs, prefix="newton_", options=None, extra=(), nodal=()):
        self.residual_form = residual
        self.jacobian = SplitBilinearForm.whole(jacobian)
        #: further (residual, jacobian) pairs added to F and J (compiled apart: a change to one does not
        #: recompile the other); their matrix pattern must lie in J's
        self.extra = tuple(extra)
        #: terms that are not forms, with ``add_residual(b)`` and ``add_jacobian(A)`` (called with w at
        #: the iterate, ghosts updated; b and A assembled, Dirichlet rows set: they must leave those rows
        #: alone); their pattern must lie in J's
        self.nodal = tuple(nodal)
        self.w = w
        self.bcs = bcs
        self.prefix = prefix
        self.defaults = dict(default_options() if options is None else options)
        self.vector = fem_petsc.create_vector(residual)
        self.matrix = self.jacobian.create_matrix()
        self.snes = PETSc.SNES().create(w.function_space.mesh.comm)
        self.snes.setOptionsPrefix(prefix)
        with self.project_defaults():
            self.snes.setFromOptions()
        self.snes.setFunction(self._assemble_residual, self.vector)
        self.snes.setJacobian(self._assemble_jacobian, self.matrix)
        self._x = compat.petsc_vec(w).duplicate()

    def project_defaults(self):
        """The project's defaults in PETSc's options database for the block (:func:`projected_options`)."""
        return projected_options(self.prefix, self.defaults)

    def _sync(self, x):
        x.copy(compat.petsc_vec(self.w))
        compat.petsc_vec(self.w).ghostUpdate(addv=PETSc.InsertMode.INSERT,
                                            mode=PETSc.ScatterMode.FORWARD)

    def _assemble_residual(self, snes, x, b):
        self._sync(x)
        with b.localForm() as local:
            local.set(0.0)
        fem_petsc.assemble_vector(b, self.residual_form)
        self.jacobian.apply_lifting(b, self.bcs, x, -1.0)
        for residual, jacobian in self.extra:
            fem_petsc.assemble_vector(b, residual)
            fem_petsc.apply_lifting(b, [jacobian], [self.bcs], [x], -1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, self.bcs, x, -1.0)
        for term in self.nodal:
            term.add_residual(b)

    def _assemble_jacobian(self, snes, x, A, P):
        self._sync(x)
        A.zeroEntries()
        # the extra Jacobians first: dolfinx *inserts* the Dirichlet rows' diagonal, so the unit one of
        # the main Jacobian must come last
        for _, jacobian in self.extra:
            fem_petsc.assemble_matrix(A, jacobian, self.bcs, diagonal=0.0)
            A.assemble(PETSc.Mat.AssemblyType.FLUSH)
        self.jacobian.assemble(A, self.bcs)
        A.assemble()
        for term in self.nodal:
            term.add_jacobian(A)

    def reset_linear_solver(self):
        """Drop the factorization (and MUMPS's analysis) of the linear solver: the next solve factors afresh.

        Called after every failed solve, so that a factorization that failed (a null pivot, a MUMPS
        error) cannot carry its state into the next attempt. Why: once, on the fixed-area tube near its
        bifurcation (collar radius 19.25 nm), after one failed step every shorter one failed too, down to
        0.0015 nm ("linear solve failed (-11)"); a rerun of the same command did not fail at all, so
        whether the failed factorization was the cause is not shown. The cost: one symbolic analysis
        after a failure."""
        self.snes.getKSP().reset()

    def solve(self, line_search: str | None = None) -> NewtonResult:
        """Solve from the current value of ``w``; ``w`` holds the last iterate afterwards.

        ``line_search``: a PETSc line search ("bt": backtracking) for this solve instead of the full steps
        of :func:`default_options` (for a first solve far from the discrete equilibrium)."""
        compat.petsc_vec(self.w).copy(self._x)
        options = self.defaults if line_search is None else {**self.defaults, "snes_linesearch_type": line_search}
        try:
            with projected_options(self.prefix, options):
                if line_search is not None:
                    self.snes.setFromOptions()
                try:
                    self.snes.solve(None, self._x)
                except PETSc.Error as exc:           # e.g. MUMPS: a singular or failed factorization
                    self._sync(self._x)
                    self.reset_linear_solver()
                    return NewtonResult(False, self.snes.getIterationNumber(), -3, math.nan,
                                        failure=f"Newton: linear solve failed (PETSc error {exc.ierr})")
        finally:
            if line_search is not None:          # back to the defaults' line search
                with self.project_defaults():
                    self.snes.setFromOptions()
        self._sync(self._x)
        reason = self.snes.getConvergedReason()
        result = NewtonResult(reason > 0, self.snes.getIterationNumber(), reason,
                              self.snes.getFunctionNorm())
        if not result.converged:
            self.reset_linear_solver()
        log.debug("%s: %s after %d iterations, |F| = %.3e", self.prefix, result.reason_name,
                  result.iterations, result.residual_norm)
        return result

    def single_step(self) -> None:
        """One Newton update from the current ``w`` (imposes the Dirichlet values).

        Used as the first predictor of a continuation: from a state violating new
        Dirichlet data this is the linearised (tangent) response, after which the
        residual measures the physics, not the jump of the boundary values.
        """
        rtol, atol, stol, max_it = self.snes.getTolerances()
        self.snes.setTolerances(max_it=1)
        try:
            compat.petsc_vec(self.w).copy(self._x)
            with self.project_defaults():
                self.snes.solve(None, self._x)
            self._sync(self._x)
        finally:
            self.snes.setTolerances(rtol=rtol, atol=atol, stol=stol, max_it=max_it)

    def residual_norm(self) -> float:
        """‖F(w)‖ at the current ``w`` (with the Dirichlet rows), for checks."""
        b = self.vector.duplicate()
        self._assemble_residual(self.snes, compat.petsc_vec(self.w), b)
        return b.norm()

    def destroy(self):
        self.snes.destroy()
        self.matrix.destroy()
        self.vector.destroy()
        self._x.destroy()


def assemble_scalar(form) -> float:
    """Assemble a compiled scalar form (serial sum; MPI sum when parallel)."""
    comm = form.mesh.comm if hasattr(form, "mesh") else None
    value = fem.assemble_scalar(form)
    if comm is not None and comm.size > 1:
        from mpi4py import MPI

        value = comm.allreduce(value, op=MPI.SUM)
    return float(value)


@dataclass
class Border:
    """One extra unknown of a bordered Newton solve and the scalar equation that fixes it.

    ``parameter``: the ``fem.Constant`` the residual depends on linearly, F = F₀ + P G; ``load_form``:
    G = ∂F/∂P, compiled; ``constraint()``: (c, g) at the current w, c a scalar measure minus its target,
    g = ∂c/∂w a PETSc Vec in the layout of w (zero at Dirichlet dofs; collective), valid until the next
    call; ``ctol``: |c| at convergence; ``name``: for messages. ``load_vector(vec)``, in place of
    ``load_form`` (None then): writes a G that no form assembles into ``vec`` (a term added to the
    residual by a :attr:`NewtonSolver.nodal` term, e.g. :class:`solvers.phase.PhaseCondition`).
    """

    parameter: object
    load_form: object
    constraint: object
    ctol: float
    name: str = "constraint"
    load_vector: object = None


class BorderedNewton:
    """Newton's method for F(w, P) = 0, c(w) = 0: k extra unknowns P = (P₁..P_k) and k scalar constraints.

    F(w, P) = F₀(w) + Σ P_i G_i(w) is the residual of a :class:`NewtonSolver` whose parameters P_i
    (``fem.Constant``) enter linearly, G_i = ∂F/∂P_i compiled forms; c_i(w) scalar measures minus their
    targets (:class:`Border`: e.g. the collar radius with the collar pressure unknown, or the area with
    the tension unknown). Each iteration solves the bordered system

        [ J  G ] [δw]     [F]
        [ gᵀ 0 ] [δP] = − [c],    G = (G₁..G_k),  g = (∂c₁/∂w..∂c_k/∂w),

    by block elimination on one factorization of J (Keller's bordering algorithm; Allgower & Georg,
    ch. 10): J a = F, J B = G, then (gᵀB) δP = c − gᵀa and δw = −a − B δP, shortened after the first
    iteration by backtracking (t = 1, ½, ... until ‖F‖ decreases; the first one is the tangent step to
    the new constraints and raises ‖F‖). Converged when ‖F‖ ≤ atol or ‖F‖ ≤ rtol‖F₀‖, and every
    |c_i| ≤ ctol_i; anything else is a failure. ``fixed_dofs``: the local indices of the Dirichlet dofs
    (G is zeroed there).
    """

    def __init__(self, newton: NewtonSolver, borders, fixed_dofs):
        self.newton = newton
        self.borders = list(borders)
        if not self.borders:
            raise ValueError("BorderedNewton needs at least one Border")
        self._loads = [newton.vector.duplicate() for _ in self.borders]
        self._a = newton.vector.duplicate()
        self._b = [newton.vector.duplicate() for _ in self.borders]
        self._bc_dofs = np.asarray(fixed_dofs, dtype=np.int32)   # local indices of the Dirichlet dofs

    def _tolerances(self):
        rtol, atol, _, max_it = self.newton.snes.getTolerances()
        return rtol, atol, max_it

    def _constraints(self):
        """(c, [g]) of every border at the current state; each g copied (a border's Vec may be shared)."""
        values, grads = [], []
        for border in self.borders:
            c, g = border.constraint()
            values.append(float(c))
            grads.append(g.copy())
        return np.array(values), grads

    def solve(self) -> NewtonResult:
        result = self._solve()
        if not result.converged:
            self.newton.reset_linear_solver()      # a failed factorization must not poison the next solve
        return result

    def _solve(self) -> NewtonResult:
        nt = self.newton
        x = compat.petsc_vec(nt.w)
        ksp = nt.snes.getKSP()
        ctol = np.array([b.ctol for b in self.borders])
        grads = []
        with nt.project_defaults():
            rtol, atol, max_it = self._tolerances()
            ksp.setFromOptions()
            norm0 = None
            try:
                for it in range(max_it + 1):
                    nt._assemble_residual(nt.snes, x, nt.vector)
                    norm = nt.vector.norm()
                    for g in grads:
                        g.destroy()
                    c, grads = self._constraints()
                    if norm0 is None:
                        norm0 = norm
                    log.debug("bordered Newton %d: |F| = %.3e, c = %s, P = %s", it, norm, np.array2string(c, precision=3),
                              [float(b.parameter.value) for b in self.borders])
                    if not np.isfinite(norm) or not np.all(np.isfinite(c)):
                        return NewtonResult(False, it, -1, norm, failure="bordered Newton: residual not finite")
                    if (norm <= atol or norm <= rtol * norm0) and np.all(np.abs(c) <= ctol):
                        log.debug("bordered Newton converged in %d iterations, |F| = %.3e, c = %s", it, norm, c)
                        return NewtonResult(True, it, 2, norm)
                    if it == max_it:
                        break
                    nt._assemble_jacobian(nt.snes, x, nt.matrix, nt.matrix)
                    owned = self._bc_dofs[self._bc_dofs < nt.vector.getLocalSize()]
                    for border, load in zip(self.borders, self._loads):
                        if border.load_form is None:
                            border.load_vector(load)
                            continue
                        with load.localForm() as local:
                            local.set(0.0)
                        fem_petsc.assemble_vector(load, border.load_form)
                        load.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
                        load.array[owned] = 0.0
                    ksp.setOperators(nt.matrix)
                    try:
                        ksp.solve(nt.vector, self._a)
                        for load, b in zip(self._loads, self._b):
                            ksp.solve(load, b)
                    except PETSc.Error as exc:       # e.g. MUMPS: a singular or failed factorization
                        return NewtonResult(False, it, -3, norm,
                                            failure=f"bordered Newton: linear solve failed (PETSc error {exc.ierr})")
                    if ksp.getConvergedReason() < 0:
                        return NewtonResult(False, it, ksp.getConvergedReason(), norm,
                                            failure=f"bordered Newton: linear solve failed ({ksp.getConvergedReason()})")
                    gB = np.array([[g.dot(b) for b in self._b] for g in grads])
                    ga = np.array([g.dot(self._a) for g in grads])
                    try:
                        dP = np.linalg.solve(gB, c - ga)
                    except np.linalg.LinAlgError:
                        dP = np.full(len(c), np.nan)
                    if not np.all(np.isfinite(dP)):
                        return NewtonResult(False, it, -1, norm,
                                            failure="bordered Newton: singular border (gᵀJ⁻¹G singular)")
                    for step, b in zip(dP, self._b):
                        self._a.axpy(step, b)            # the full update is −(a + B δP)
                    # the first update is the tangent step to the new constraints: taken whole
                    self._line_search(x, norm, dP, cuts=0 if it == 0 else 4)
            finally:
                for g in grads:
                    g.destroy()
        worst = int(np.argmax(np.abs(c) / ctol))
        return NewtonResult(False, max_it, -5, norm,
                            failure=f"bordered Newton: no convergence in {max_it} iterations "
                                    f"(|F| = {norm:.3e}, {self.borders[worst].name} {c[worst]:.3e})")

    def _line_search(self, x, norm: float, dP, cuts: int = 4):
        """x ← x − t(a + B δP), P ← P + t δP with t = 1, ½, ¼, ... until ‖F‖ decreases (backtracking;
        the last t is taken if none does: the next iteration's Newton step decides)."""
        nt = self.newton
        x0 = x.copy()
        p0 = [float(b.parameter.value) for b in self.borders]
        t = 1.0
        try:
            for cut in range(cuts + 1):
                x0.copy(x)
                x.axpy(-t, self._a)
                x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
                for border, value, step in zip(self.borders, p0, dP):
                    border.parameter.value = value + t * step
                if cut == cuts:
                    break
                nt._assemble_residual(nt.snes, x, nt.vector)
                trial = nt.vector.norm()
                if np.isfinite(trial) and trial < (1.0 - 1e-4 * t) * norm:
                    break
                t *= 0.5
        finally:
            x0.destroy()
        if t < 1.0:
            log.debug("bordered Newton: line search step %.3g", t)

    def destroy(self):
        for v in (*self._loads, self._a, *self._b):
            v.destroy()
