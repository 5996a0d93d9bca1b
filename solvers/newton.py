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
from dataclasses import dataclass

import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from petsc4py import PETSc

from constrict import compat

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


class NewtonSolver:
    """SNES Newton solver of F(w) = 0 with Jacobian J, Dirichlet conditions ``bcs``.

    Parameters
    ----------
    residual, jacobian : compiled dolfinx forms of F and dF/dw.
    w : the unknown Function (solution updated in place).
    bcs : Dirichlet conditions (their values may change between solves).
    prefix : PETSc options prefix.
    options : dict of PETSc options (see :func:`default_options`).
    """

    def __init__(self, residual, jacobian, w, bcs, prefix="newton_", options=None):
        self.residual_form = residual
        self.jacobian_form = jacobian
        self.w = w
        self.bcs = bcs
        self.prefix = prefix
        self.defaults = dict(default_options() if options is None else options)
        self.vector = fem_petsc.create_vector(residual)
        self.matrix = fem_petsc.create_matrix(jacobian)
        self.snes = PETSc.SNES().create(w.function_space.mesh.comm)
        self.snes.setOptionsPrefix(prefix)
        with self.project_defaults():
            self.snes.setFromOptions()
        self.snes.setFunction(self._assemble_residual, self.vector)
        self.snes.setJacobian(self._assemble_jacobian, self.matrix)
        self._x = compat.petsc_vec(w).duplicate()

    @contextlib.contextmanager
    def project_defaults(self):
        """The project's defaults in PETSc's options database where the user set nothing, for the block.

        Collective: every rank sees the same options (PETSC_OPTIONS reaches all of them).
        """
        opts = PETSc.Options()
        added = []
        for key, value in self.defaults.items():
            name = self.prefix + key
            if not opts.hasName(name):
                opts[name] = value
                added.append(name)
        try:
            yield
        finally:
            for name in added:
                opts.delValue(name)

    def _sync(self, x):
        x.copy(compat.petsc_vec(self.w))
        compat.petsc_vec(self.w).ghostUpdate(addv=PETSc.InsertMode.INSERT,
                                            mode=PETSc.ScatterMode.FORWARD)

    def _assemble_residual(self, snes, x, b):
        self._sync(x)
        with b.localForm() as local:
            local.set(0.0)
        fem_petsc.assemble_vector(b, self.residual_form)
        fem_petsc.apply_lifting(b, [self.jacobian_form], [self.bcs], [x], -1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, self.bcs, x, -1.0)

    def _assemble_jacobian(self, snes, x, A, P):
        self._sync(x)
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, self.jacobian_form, self.bcs)
        A.assemble()

    def solve(self) -> NewtonResult:
        """Solve from the current value of ``w``; ``w`` holds the last iterate afterwards."""
        compat.petsc_vec(self.w).copy(self._x)
        with self.project_defaults():
            self.snes.solve(None, self._x)
        self._sync(self._x)
        reason = self.snes.getConvergedReason()
        result = NewtonResult(reason > 0, self.snes.getIterationNumber(), reason,
                              self.snes.getFunctionNorm())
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
