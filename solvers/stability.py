"""Stability of an equilibrium from the inertia of its symmetric tangent (physics-free).

For a conservative problem the tangent of the constrained equilibrium is the
Hessian of the Lagrangian, a symmetric saddle-point matrix

    A = [ K   Bᵀ ]      K: displacement Hessian,  B: the m constraint rows
        [ B   0  ]      (here the tension multiplier's, J = 1, in weak form).

If B has full rank, A has exactly m negative eigenvalues when K is positive
definite on ker B, and more when some admissible motion lowers the energy
(Haynsworth's inertia additivity; Gould 1985, "On practical conditions for
the existence and uniqueness of solutions to the general equality quadratic
programming problem"). So a state is **stable on the constraint manifold
iff the number of negative pivots of an LDLᵀ factorization of A equals the
number of constraint rows** (Sylvester's law of inertia: the pivots' signs
are the eigenvalues' signs).

A scalar displacement control c(w) = 0 with its multiplier (the collar
pressure under radius control) borders A by g = ∂c/∂w:

    M = [ A   g ]     In(M) = In(A) + In(−gᵀA⁻¹g)
        [ gᵀ  0 ]

(the Schur complement), so M's negative count is A's plus one when
gᵀA⁻¹g > 0, and the stable count is m + 1: one solve with A's factors.

The factorization is MUMPS's symmetric indefinite LDLᵀ (PETSc's Cholesky on
a matrix not flagged SPD gives MUMPS SYM = 2); in parallel MUMPS counts the
inertia only with ICNTL(13) = 1 (no ScaLAPACK root). Dirichlet rows and
columns are replaced by the identity (dolfinx's assembly with ``bcs``): each
adds a positive pivot and changes no other sign. Null pivots are detected
(ICNTL(24) = 1, which PETSc's inertia requires) at MUMPS's default
threshold and counted in ``zero``; the caller finds critical points by the
change of the counts between steps.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from petsc4py import PETSc

from solvers.newton import projected_options
from solvers.split_forms import SplitBilinearForm

log = logging.getLogger(__name__)

__all__ = ["Inertia", "InertiaCheck", "LowestMode", "ReducedInertia", "append_row", "row_matrix"]


@dataclass(frozen=True)
class Inertia:
    """Negative/zero/positive pivot counts of the tangent, and the negative count of a stable state."""

    negative: int
    zero: int
    positive: int
    expected: int

    @property
    def excess(self) -> int:
        """Negative pivots beyond the constraint rows: the number of energy-lowering admissible motions."""
        return self.negative - self.expected

    @property
    def stable(self) -> bool:
        return self.negative == self.expected and self.zero == 0

    @property
    def verdict(self) -> str:
        return "stable" if self.stable else "unstable"


@dataclass
class LowestMode:
    """The constrained eigenpair of smallest |θ|: K v = θ M v on ker B (and gᵀv = 0 when bordered).

    ``value`` θ (pN/nm³ with M a mass matrix of u per reference area): its sign is the state's
    stability in the direction ``vector`` (a PETSc Vec in the layout of the unknowns, λ part the
    multiplier's response); ``residual`` ‖A x − θ M x‖/‖A x‖ of the last iterate, ``iterations``.
    """

    value: float
    vector: object
    residual: float
    iterations: int


def _default_options(parallel: bool) -> dict:
    opts = {
        "ksp_type": "preonly",
        "pc_type": "cholesky",
        "pc_factor_mat_solver_type": "mumps",
        "mat_mumps_icntl_14": 200,     # workspace of the indefinite saddle point (model.md §5)
        "mat_mumps_icntl_24": 1,       # null-pivot detection: PETSc's inertia requires it
    }
    if parallel:
        opts["mat_mumps_icntl_13"] = 1  # the inertia is counted only without ScaLAPACK on the root
    return opts


class InertiaCheck:
    """The inertia of a symmetric tangent form, assembled with Dirichlet ``bcs``.

    Parameters
    ----------
    hessian_form : compiled bilinear form of the Lagrangian's Hessian (symmetric), or a list of
        forms whose sum it is (each assembled in its own sparsity and added to the first); each form
        may be a :class:`solvers.split_forms.SplitBilinearForm` (compiled in component blocks).
    bcs : Dirichlet conditions of the problem (identity rows and columns).
    constraint_rows : global number of constraint rows of the saddle point (the multiplier dofs).
    prefix : PETSc options prefix (``-<prefix>pc_factor_mat_solver_type`` etc. override the defaults).
    """

    def __init__(self, hessian_form, bcs, constraint_rows: int, comm, prefix: str = "stability_"):
        forms = list(hessian_form) if isinstance(hessian_form, (list, tuple)) else [hessian_form]
        self.forms = [SplitBilinearForm.whole(form) for form in forms]
        self.bcs = bcs
        self.constraint_rows = int(constraint_rows)
        self.prefix = prefix
        self.defaults = _default_options(comm.size > 1)
        self.matrix = self.forms[0].create_matrix()
        self._extra = [form.create_matrix() for form in self.forms[1:]]
        self._merged = False
        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOptionsPrefix(prefix)
        with projected_options(prefix, self.defaults):
            self.ksp.setFromOptions()
        self._solution = None
        self._factored_size = None          # the size of the operator last factored

    def assemble(self):
        """The tangent at the current state of the forms' coefficients: the sum of the forms (collective)."""
        A = self.matrix
        A.zeroEntries()
        self.forms[0].assemble(A, self.bcs)
        A.assemble()
        for form, extra in zip(self.forms[1:], self._extra):   # each in its own sparsity, then added
            extra.zeroEntries()
            form.assemble(extra, self.bcs, diagonal=0.0)
            extra.assemble()
            # the first sum makes A's sparsity the union (kept by zeroEntries): a subset afterwards
            A.axpy(1.0, extra, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN if self._merged
                   else PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        self._merged = True
        return A

    @property
    def operator(self):
        """The matrix factored by the last :meth:`count` (the tangent; a saddle point in subclasses)."""
        return self.matrix

    def count(self, border=None) -> Inertia:
        """The inertia at the current state of the form's coefficients (collective).

        ``border``: the gradient g (PETSc Vec, zero at Dirichlet dofs) of a scalar constraint whose
        multiplier is an extra unknown (displacement control), or None.
        """
        A = self.assemble()
        return self._factor_count(A, border, self.constraint_rows)

    def _factor_count(self, A, border, expected: int) -> Inertia:
        """LDLᵀ of the symmetric A, its inertia, and the border's Schur complement (module docstring)."""
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        if self._factored_size is not None and A.getSize() != self._factored_size:
            self.ksp.reset()        # a constraint row came or went (e.g. the ALE model's turn): factor afresh
        self._factored_size = A.getSize()
        with projected_options(self.prefix, self.defaults):
            self.ksp.setFromOptions()
            self.ksp.setOperators(A)
            self.ksp.setUp()
        pc = self.ksp.getPC()
        negative, zero, positive = pc.getFactorMatrix().getInertia()
        if border is not None:
            if self._solution is None or self._solution.getSize() != border.getSize():
                self._solution = border.duplicate()
            self.ksp.solve(border, self._solution)
            schur = -border.dot(self._solution)          # the border's Schur complement −gᵀA⁻¹g
            expected += 1
            if schur < 0:
                negative += 1
            elif schur > 0:
                positive += 1
            else:
                zero += 1
        result = Inertia(int(negative), int(zero), int(positive), expected)
        log.debug("inertia: %d negative (stable: %d), %d zero, %d positive: %s",
                  result.negative, expected, result.zero, result.positive, result.verdict)
        return result

    def lowest_mode(self, mass, border=None, start=None, max_it: int = 60, rtol: float = 1e-6) -> LowestMode:
        """Inverse iteration x ← A⁻¹ M x on the factors of the last :meth:`count` (collective).

        M (``mass``, assembled with zero Dirichlet rows) is singular on the multiplier rows, so the
        iteration lives on ker B: it converges to the eigenvector of the constrained pencil
        (K, M) on ker B whose θ is nearest zero, the test function of a critical point (θ = 0 there)
        and its mode. A border g is eliminated by its Schur complement (two solves per iteration).
        θ is the Rayleigh quotient xᵀAx / xᵀMx. Stops when ‖Ax − θMx‖ ≤ rtol‖Ax‖. ``start``: the first
        iterate (a Vec of the unknowns' layout; make it partition-independent for reproducible runs).
        """
        A = self.operator
        x = A.createVecRight()
        if start is not None:
            x.setArray(start.getArray(readonly=True)[: x.getLocalSize()])
        else:
            x.set(1.0)
        b, Mx, Ax, gsol = (x.duplicate() for _ in range(4))
        if border is not None:
            self.ksp.solve(border, gsol)
            gAg = border.dot(gsol)
        theta, residual = 0.0, float("inf")
        try:
            for it in range(1, max_it + 1):
                mass.mult(x, Mx)
                self.ksp.solve(Mx, b)
                if border is not None:
                    b.axpy(-border.dot(b) / gAg, gsol)     # the component along A⁻¹g removed: gᵀb = 0
                b.scale(1.0 / b.norm())
                b.copy(x)
                A.mult(x, Ax)
                mass.mult(x, Mx)
                xMx = Mx.dot(x)
                if not xMx > 0.0:
                    raise ArithmeticError("inverse iteration: the iterate has no mass (xᵀMx = 0): the tangent "
                                          "is singular on the constraints")
                theta = Ax.dot(x) / xMx
                Ax.axpy(-theta, Mx)
                if border is not None:
                    # the border's multiplier takes up the force along g: measure the rest
                    Ax.axpy(-Ax.dot(border) / border.dot(border), border)
                A.mult(x, b)
                residual = Ax.norm() / max(b.norm(), 1e-300)
                if residual <= rtol:
                    break
            return LowestMode(float(theta), x, float(residual), it)
        finally:
            for v in (b, Mx, Ax, gsol):
                v.destroy()

    def eigenpairs(self, mass, count: int, target: float = 0.0) -> list:
        """The ``count`` eigenpairs of K v = θ M v on ker B nearest ``target`` (SLEPc, shift-invert on
        the tangent of the last :meth:`count`; collective), as (θ, Vec) sorted by θ.

        Generalized non-Hermitian solver (M is singular: the multiplier rows, and any motion M does
        not weigh, have infinite θ, which the shift-invert maps to zero and never returns); MUMPS
        LU of A − target·M. No border: the pressure-control (dead-load) spectrum.
        """
        from slepc4py import SLEPc

        eps = SLEPc.EPS().create(self.operator.getComm())
        eps.setOptionsPrefix(self.prefix + "eps_")
        eps.setOperators(self.operator, mass)
        eps.setProblemType(SLEPc.EPS.ProblemType.GNHEP)
        eps.setDimensions(count, max(2 * count + 1, count + 15))
        eps.setTarget(target)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
        eps.setTolerances(1e-8, 500)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        ksp = st.getKSP()
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        defaults = {"st_mat_mumps_icntl_14": 200}
        with projected_options(self.prefix + "eps_", defaults):
            eps.setFromOptions()
            eps.solve()
        pairs = []
        for i in range(min(eps.getConverged(), count)):
            vec = self.operator.createVecRight()
            value = eps.getEigenpair(i, vec)
            pairs.append((float(value.real), vec))
        eps.destroy()
        return sorted(pairs, key=lambda p: p[0])

    def destroy(self):
        self.ksp.destroy()
        self.matrix.destroy()
        for extra in self._extra:
            extra.destroy()
        if self._solution is not None:
            self._solution.destroy()


class ReducedInertia(InertiaCheck):
    """The inertia of a symmetric Hessian H reduced onto the kernel of constraint rows C that carry
    no energy of their own (a rule the unknowns must follow, e.g. how an ALE mesh moves with the
    shape): the saddle point

        K = [ H   Cᵀ ]      In(K) = In(ZᵀHZ) + (m, m, 0)   (C of full row rank m, Z a basis of
            [ C   0  ]      ker C; Gould 1985, as the module docstring)

    so the state is stable on ker C iff K has m negative pivots (m + 1 bordered) and no zero one.
    No penalty weight enters: the count is that of ZᵀHZ exactly, one LDLᵀ of K.

    ``constraint()`` returns the assembled C at the current state (PETSc Mat: its rows the
    constraints, its columns the unknowns' layout, zero on Dirichlet columns), or None for no rows.
    The unknowns' Vecs (border, mass, start, returned modes) stay in H's layout; K is the nest
    [[H, Cᵀ], [C, 0]] converted to AIJ, whose local rows are each process's H rows, then its C rows.

    ``basis()``, if given, returns a basis Z (PETSc Mat, unknowns × reduced) of the kernel of some
    rows B that are then left out of C: the same count is that of

        K_Z = [ ZᵀHZ   (CZ)ᵀ ]     In(K_Z) = In(K) − (b, b, 0),  b the rows of B,
              [ CZ     0     ]

    (the first identity applied to both), with the remaining m rows counted as above. Where B's
    kernel has a local basis (a rule per node) K_Z is a fraction of K's size and needs no pivoting
    across constraint rows. The pencil of :meth:`lowest_mode` and :meth:`eigenpairs` is
    (ZᵀHZ, ZᵀMZ) on ker CZ, the same eigenpairs x = Zy as K's; their vectors come back as Zy.
    """

    def __init__(self, hessian_form, bcs, constraint, comm, prefix: str = "stability_", basis=None):
        super().__init__(hessian_form, bcs, 0, comm, prefix)
        self.constraint = constraint
        self.basis = basis
        self._saddle = None
        self._owned = []                        # the Mats this object made for the last count
        self._Z = None
        self._reduced = None
        self._constraint_local = 0

    @property
    def operator(self):
        return self._saddle

    def count(self, border=None) -> Inertia:
        H = self.assemble()
        self._release()
        reduced = H
        if self.basis is not None:
            self._Z = self.basis()
            reduced = H.PtAP(self._Z)           # ZᵀHZ
            self._owned += [self._Z, reduced]
        C = self.constraint() if self.constraint is not None else None
        if C is not None and self._Z is not None:
            CZ = C.matMult(self._Z)
            C.destroy()
            C = CZ
        self._reduced = reduced
        if C is None:
            self._saddle, self._constraint_local, rows = reduced, 0, 0
        else:
            self._saddle = _saddle_matrix(reduced, C)
            self._owned.append(self._saddle)
            self._constraint_local = C.getLocalSize()[0]
            rows = C.getSize()[0]
            C.destroy()
        padded = None if border is None else self._pad(border)
        try:
            return self._factor_count(self._saddle, padded, rows)
        finally:
            if padded is not None:
                padded.destroy()

    def _release(self):
        for mat in self._owned:
            mat.destroy()
        self._owned, self._Z, self._saddle = [], None, None

    def _pad(self, vec):
        """A Vec of H's layout reduced by Zᵀ (with a basis) and extended by zeros on the constraint rows
        (the operator's layout; a new Vec)."""
        if self._Z is not None:
            reduced = self._Z.createVecRight()
            self._Z.multTranspose(vec, reduced)
        else:
            reduced = vec
        out = self._saddle.createVecRight()
        out.set(0.0)
        n = reduced.getLocalSize()
        out.array[:n] = reduced.array_r
        if reduced is not vec:
            reduced.destroy()
        return out

    def _restrict(self, vec):
        """The H-layout Vec of one of the operator's layout: its first part, times Z with a basis (a new Vec)."""
        reduced = self._reduced.createVecRight()
        reduced.array[:] = vec.array_r[: reduced.getLocalSize()]
        if self._Z is None:
            return reduced
        out = self._Z.createVecLeft()
        self._Z.mult(reduced, out)
        reduced.destroy()
        return out

    def _pad_matrix(self, mass):
        """[[ZᵀMZ, 0], [0, 0]] in the operator's layout (Z = I without a basis; a new Mat)."""
        reduced = mass.PtAP(self._Z) if self._Z is not None else mass
        if self._saddle is self._reduced:       # no constraint rows left: the operator is ZᵀHZ (or H)
            return reduced if reduced is not mass else mass.copy()
        zero = _zero_diagonal(self._constraint_local, mass.getComm())
        padded = PETSc.Mat().createNest([[reduced, None], [None, zero]], comm=mass.getComm())
        padded.convert("aij")                   # in place (petsc4py's convert without ``out``)
        zero.destroy()
        if reduced is not mass:
            reduced.destroy()
        return padded

    def lowest_mode(self, mass, border=None, start=None, max_it: int = 60, rtol: float = 1e-6) -> LowestMode:
        """:meth:`InertiaCheck.lowest_mode` on the operator (the constrained pencil on ker C); the mode in
        H's layout."""
        padded = self._pad_matrix(mass)
        vectors = [None if v is None else self._pad(v) for v in (border, start)]
        try:
            mode = super().lowest_mode(padded, *vectors, max_it, rtol)
        finally:
            padded.destroy()
            for v in vectors:
                if v is not None:
                    v.destroy()
        vector = self._restrict(mode.vector)
        mode.vector.destroy()
        return LowestMode(mode.value, vector, mode.residual, mode.iterations)

    def eigenpairs(self, mass, count: int, target: float = 0.0) -> list:
        """:meth:`InertiaCheck.eigenpairs` on the operator; the vectors in H's layout."""
        padded = self._pad_matrix(mass)
        try:
            pairs = super().eigenpairs(padded, count, target)
        finally:
            padded.destroy()
        out = []
        for value, vec in pairs:
            out.append((value, self._restrict(vec)))
            vec.destroy()
        return out

    def destroy(self):
        super().destroy()
        self._release()


def _zero_diagonal(local_rows: int, comm):
    """A square AIJ matrix with explicit zeros on its diagonal (a nest's empty diagonal block: a None
    there crashes MatConvert, and the factorization keeps the zero pivots' places)."""
    Z = PETSc.Mat().createAIJ(((local_rows, None), (local_rows, None)), nnz=(1, 0), comm=comm)
    Z.setUp()
    for i in range(*Z.getOwnershipRange()):
        Z.setValue(i, i, 0.0)
    Z.assemble()
    return Z


def _saddle_matrix(H, C):
    """The AIJ matrix [[H, Cᵀ], [C, 0]] (a new Mat)."""
    CT = C.transpose(PETSc.Mat())
    zero = _zero_diagonal(C.getLocalSize()[0], H.getComm())
    K = PETSc.Mat().createNest([[H, CT], [C, zero]], comm=H.getComm())
    K.convert("aij")                            # in place (petsc4py's convert without ``out``)
    CT.destroy()
    zero.destroy()
    return K


def row_matrix(g):
    """The one-row AIJ matrix gᵀ (g a Vec; the row owned by process 0; a new Mat; collective)."""
    comm = g.getComm()
    local_cols, global_cols = g.getLocalSize(), g.getSize()
    rows = 1 if comm.rank == 0 else 0
    G = PETSc.Mat().create(comm)
    G.setSizes(((rows, 1), (local_cols, global_cols)))
    G.setType("aij")
    # a dense row: per-row counts as scalars (an empty array on the processes without a row hangs MPIAIJ's
    # collective preallocation)
    G.setPreallocationNNZ((local_cols, global_cols - local_cols))
    start, end = g.getOwnershipRange()
    values = g.getArray(readonly=True)
    nonzero = np.flatnonzero(values)
    G.setValues([0], (start + nonzero).astype(PETSc.IntType), values[nonzero])
    G.assemble()
    return G


def append_row(C, g):
    """The AIJ matrix [[C], [gᵀ]]: C with one more row, g's entries (a Vec of C's column layout), owned by
    process 0 (a new Mat; collective)."""
    G = row_matrix(g)
    stacked = PETSc.Mat().createNest([[C], [G]], comm=C.getComm())
    stacked.convert("aij")                      # in place (petsc4py's convert without ``out``)
    G.destroy()
    return stacked
