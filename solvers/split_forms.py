"""A bilinear form on a vector space, compiled as the sum of its component blocks (issue #7 item 9).

For arguments v (test) and δu (trial) in a vector space of n components, a bilinear form is the sum

    a(δu, v) = Σ_j a(δu_j e_j, v)                 (n blocks: one per trial component), or
             = Σ_i Σ_j a(δu_j e_j, v_i e_i)        (n² blocks: one per test × trial component pair),

an identity of the algebra, so the assembled matrix is the same (measured bit for bit on the ALE
Jacobian: benchmarks/jit.md). Why split: the ALE Jacobian's interior-facet kernel is ~58,000 lines of
straight-line C per quadrature point, and the C compiler's time grows faster than linearly with a
kernel's length. Measured (benchmarks/jit.md): the whole ALE Jacobian compiles cold in 733 s alone on
the 2-core machine, one of its nine test × trial blocks in 16 s; a cold first run of
``neck3d_buckling_ci`` compiles 249 s with 9 blocks against 955 s whole. The price: each block
recomputes the state's geometry at the quadrature points, so an assembly takes about 2.5× as long
(3.49 s against 1.42 s at 24,096 dofs) and a warm run about 1.4× (CPU). So the split suits cold caches
(CI, a user's first run) and short runs; ``blocks = 1`` keeps the whole form.

The blocks' sum is assembled into one matrix whose sparsity comes from a cheap form with the same
integral types (``dx``, and ``dS`` where the form has interior-facet terms: dolfinx's pattern depends on
the integral types and domains, not on the integrand), the Dirichlet rows' unit diagonal inserted once,
after the last block.
"""
from __future__ import annotations

import dolfinx.fem.petsc as fem_petsc
import ufl
from petsc4py import PETSc
from ufl.algorithms import expand_derivatives
from ufl.algorithms.map_integrands import map_integrand_dags
from ufl.classes import FixedIndex, ListTensor
from ufl.corealg.multifunction import MultiFunction

from constrict import compat

__all__ = ["SPLITS", "SplitBilinearForm", "component_blocks"]

#: the allowed numbers of blocks for a 3-component space: whole, per trial component, per component pair
SPLITS = (1, 3, 9)


def component_blocks(expression, blocks: int) -> list:
    """UFL forms whose sum is the bilinear form ``expression`` (module docstring): ``blocks`` = 1 (the form
    itself), n (one per trial component) or n² (one per test × trial pair) for a vector space of n
    components. Blocks that vanish identically are left out."""
    if blocks == 1:
        return [expression]
    expanded = expand_derivatives(expression)
    test, trial = sorted(expanded.arguments(), key=lambda a: a.number())
    n = trial.ufl_shape[0] if trial.ufl_shape else 1
    if blocks not in (n, n * n) or not trial.ufl_shape:
        raise ValueError(f"blocks = {blocks}: a form on a space of {n} components splits into 1, {n} or {n * n}")

    def only(argument, component):
        return ufl.as_vector([argument[k] if k == component else 0 for k in range(n)])

    pairs = [(None, j) for j in range(n)] if blocks == n else [(i, j) for i in range(n) for j in range(n)]
    parts = []
    for i, j in pairs:
        mapping = {trial: only(trial, j)}
        if i is not None:
            mapping[test] = only(test, i)
        part = map_integrand_dags(_ComponentPicker(), expand_derivatives(ufl.replace(expanded, mapping)))
        if not part.empty():
            parts.append(part)
    return parts


class _ComponentPicker(MultiFunction):
    """Rebuild an expression with each fixed component of a list (``as_vector([a, 0, 0])[1]``) replaced by
    that entry: UFL's constructors then drop the products and sums with a zero factor, so a block that
    vanishes identically becomes an empty form (UFL does not fold such components itself)."""

    expr = MultiFunction.reuse_if_untouched

    def indexed(self, o, operand, index):
        indices = tuple(index)
        while indices and isinstance(operand, ListTensor) and isinstance(indices[0], FixedIndex):
            operand, indices = operand.ufl_operands[int(indices[0])], indices[1:]
        if not indices:
            return operand
        if len(indices) == len(index):
            return o._ufl_expr_reconstruct_(operand, index)
        return operand[indices]


def pattern_expression(expression):
    """A cheap bilinear form whose sparsity holds ``expression``'s: the mass form on the cells, and on the
    interior facets (both sides' dofs coupled) where ``expression`` has interior-facet integrals.
    Exterior-facet entries lie within their cell's."""
    test, trial = sorted(expression.arguments(), key=lambda a: a.number())
    mesh = test.ufl_function_space().ufl_domain()
    pattern = ufl.inner(trial, test) * ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": 0})
    if any(integral.integral_type() == "interior_facet" for integral in expression.integrals()):
        pattern += ufl.inner(ufl.avg(trial), ufl.avg(test)) * ufl.Measure(
            "dS", domain=mesh, metadata={"quadrature_degree": 0})
    return pattern


class SplitBilinearForm:
    """A compiled bilinear form as the sum of compiled ``parts``, with the matrix pattern of ``pattern``.

    Build it with :meth:`compile` (from a UFL form and a number of blocks) or :meth:`whole` (an
    already compiled form: one part, its own pattern). It stands where a compiled Jacobian does in
    :class:`solvers.newton.NewtonSolver` and :class:`solvers.stability.InertiaCheck`.
    """

    def __init__(self, parts: list, pattern):
        if not parts:
            raise ValueError("a split form needs at least one part")
        self.parts = list(parts)
        self.pattern = pattern

    @classmethod
    def compile(cls, expression, blocks: int = 1, optimize: bool = True) -> "SplitBilinearForm":
        """Compile ``expression`` whole (``blocks`` 1) or as its component blocks (:func:`component_blocks`)."""
        if blocks not in SPLITS:
            raise ValueError(f"blocks must be one of {SPLITS}, got {blocks!r}")
        parts = [compat.form(part, optimize) for part in component_blocks(expression, blocks)]
        if blocks == 1:
            return cls(parts, parts[0])
        return cls(parts, compat.form(pattern_expression(expression), optimize=False))

    @classmethod
    def whole(cls, form) -> "SplitBilinearForm":
        """A compiled form as it is (or a split form, returned unchanged)."""
        return form if isinstance(form, cls) else cls([form], form)

    @property
    def blocks(self) -> int:
        """The number of compiled parts."""
        return len(self.parts)

    def create_matrix(self):
        """A new PETSc matrix with the whole form's sparsity."""
        return fem_petsc.create_matrix(self.pattern)

    def assemble(self, A, bcs, diagonal: float = 1.0):
        """Add the parts into ``A`` (already zeroed or holding terms to keep), with the Dirichlet rows and
        columns of ``bcs`` zeroed and ``diagonal`` on their diagonal; ``A`` is left flushed, not final-
        assembled. dolfinx *inserts* the diagonal, so it is set by the last part only, and every part's
        additions are flushed before the next one (PETSc forbids mixing insertion and addition)."""
        for part in self.parts[:-1]:
            fem_petsc.assemble_matrix(A, part, bcs, diagonal=0.0)
            A.assemble(PETSc.Mat.AssemblyType.FLUSH)
        fem_petsc.assemble_matrix(A, self.parts[-1], bcs, diagonal=diagonal)
        A.assemble(PETSc.Mat.AssemblyType.FLUSH)

    def apply_lifting(self, b, bcs, x0, scale: float):
        """b ← b − scale·a(g − x0, ·) on the free rows, part by part (linear in the form: the whole one's)."""
        for part in self.parts:
            fem_petsc.apply_lifting(b, [part], [bcs], [x0], scale)
