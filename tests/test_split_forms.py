"""A bilinear form compiled in component blocks is the same form (solvers/split_forms.py).

The identity a(δu, v) = Σ_j a(δu_j e_j, v) = Σ_ij a(δu_j e_j, v_i e_i) is exact in exact arithmetic, and
assembly adds the blocks' element contributions in another order only, so the matrices agree to round-off
(‖A_split − A‖_F ≤ 1e-13 ‖A‖_F: a missing or doubled block would give O(1)). Checked on a small nonlinear
vector form with cell, interior-facet and exterior-facet terms, with Dirichlet conditions (their unit
diagonal once) and the lifting of a nonzero Dirichlet value. Cheap forms: a few seconds cold.
"""
from __future__ import annotations

import numpy as np
import pytest
import ufl
import dolfinx.fem as fem
import dolfinx.mesh as dmesh
from mpi4py import MPI
from petsc4py import PETSc

from constrict import compat
from solvers.split_forms import SplitBilinearForm, component_blocks

TOL = 1e-13


@pytest.fixture(scope="module")
def problem():
    """A 3-component P2 field on a unit square, a nonlinear energy's Hessian, a Dirichlet condition."""
    mesh = dmesh.create_unit_square(MPI.COMM_WORLD, 4, 3)
    V = compat.lagrange_space(mesh, 2, (3,))
    w = fem.Function(V)
    w.interpolate(lambda x: np.vstack([np.sin(x[0]) * x[1], x[0] ** 2 - x[1], np.cos(2 * x[1]) + x[0]]))
    grad = ufl.grad(w)
    n = ufl.FacetNormal(mesh)
    dx, dS, ds = (ufl.Measure(kind, domain=mesh) for kind in ("dx", "dS", "ds"))
    energy = ((1 + ufl.inner(w, w)) ** 2 * dx + w[0] * w[2] * ufl.inner(grad, grad) * dx
              + ufl.inner(ufl.jump(grad, n), ufl.jump(grad, n)) * (1 + ufl.avg(w[1]) ** 2) * dS
              + w[1] ** 2 * w[2] * ds)
    v, du = ufl.TestFunction(V), ufl.TrialFunction(V)
    hessian = ufl.derivative(ufl.derivative(energy, w, v), w, du)
    facets = dmesh.locate_entities_boundary(mesh, 1, lambda x: np.isclose(x[0], 0.0))
    g = fem.Function(V)
    g.interpolate(lambda x: np.vstack([0.1 + x[1], -0.2 * x[1], 0.3 + 0 * x[1]]))
    bc = fem.dirichletbc(g, fem.locate_dofs_topological(V, 1, facets))
    return hessian, [bc], w


def _assembled(split, bcs):
    A = split.create_matrix()
    A.zeroEntries()
    split.assemble(A, bcs)
    A.assemble()
    return A


def _lifted(split, bcs, x0):
    """Ones lifted by the Dirichlet values (a copy: the field whose ghosted vector it was goes out of scope;
    dolfinx 0.9 destroys that vector with it)."""
    field = fem.Function(x0.function_space)
    b = compat.petsc_vec(field)
    with b.localForm() as local:
        local.set(1.0)
    split.apply_lifting(b, bcs, compat.petsc_vec(x0), -1.0)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    return b.copy()


def _relative(a, b) -> float:
    d = a.copy()
    d.axpy(-1.0, b)
    return d.norm() / b.norm()


@pytest.mark.parametrize("blocks", [3, 9])
def test_component_blocks_assemble_to_the_whole_matrix_and_lifting(problem, blocks):
    hessian, bcs, w = problem
    whole = SplitBilinearForm.compile(hessian, 1)
    split = SplitBilinearForm.compile(hessian, blocks)
    assert whole.blocks == 1 and split.blocks == blocks      # every block of this form is nonzero
    A, A_split = _assembled(whole, bcs), _assembled(split, bcs)
    assert A.norm() > 1.0
    assert _relative(A_split, A) < TOL      # (the whole form's Dirichlet rows hold one unit diagonal)
    b, b_split = _lifted(whole, bcs, w), _lifted(split, bcs, w)
    ones = b.duplicate()
    ones.set(1.0)
    assert _relative(b, ones) > 1e-3           # the lifting acted
    assert _relative(b_split, b) < TOL

def test_blocks_of_a_form_that_vanishes_in_some_are_left_out_and_bad_counts_refused(problem):
    _, _, w = problem
    V = w.function_space
    v, du = ufl.TestFunction(V), ufl.TrialFunction(V)
    diagonal = (du[0] * v[0] + 2 * du[1] * v[1] + 3 * du[2] * v[2]) * ufl.Measure("dx", domain=V.mesh)
    assert len(component_blocks(diagonal, 9)) == 3
    assert len(component_blocks(diagonal, 3)) == 3
    with pytest.raises(ValueError, match="blocks"):
        component_blocks(diagonal, 4)
    with pytest.raises(ValueError, match="blocks"):
        SplitBilinearForm.compile(diagonal, 2)
