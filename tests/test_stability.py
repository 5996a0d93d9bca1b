"""The inertia tests of solvers/stability.py on a problem with a known spectrum (physics-free, fast).

H = K − sM on the unit square, P2, u = 0 on the boundary: the Dirichlet Laplacian shifted by s, whose
eigenvalues are π²(m² + n²) − s. Constrained to ker C with C the mean, ∫v dx = 0: the modes with a
zero mean (m or n even) stay eigenmodes, and those with a mean (m, n both odd) mix; the constrained
spectrum interlaces the free one (Gould 1985), and its lowest value is the (1, 2) pair's 5π², below
the root ≈ 8.5π² of the secular equation Σ c²_mn/(λ_mn − μ) = 0 of the odd-odd modes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from constrict import compat


@pytest.fixture(scope="module")
def shifted_laplacian():
    return laplacian_problem("right")


@pytest.fixture(scope="module")
def mirrored_laplacian():
    """The problem on the crossed-diagonal mesh, symmetric under x → 1 − x."""
    return laplacian_problem("crossed")


def laplacian_problem(diagonal: str):
    """(form H, bcs, shift s, constraint() → C the mean row, comm, V) on the unit square, 12 × 12 cells."""
    import dolfinx.fem as fem
    import dolfinx.fem.petsc as fem_petsc
    import dolfinx.mesh as dmesh
    import ufl
    from mpi4py import MPI
    from petsc4py import PETSc

    mesh = dmesh.create_unit_square(MPI.COMM_WORLD, 12, 12, diagonal=getattr(dmesh.DiagonalType, diagonal))
    V = compat.lagrange_space(mesh, 2)
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    shift = fem.Constant(mesh, PETSc.ScalarType(0.0))
    form = compat.form((ufl.inner(ufl.grad(u), ufl.grad(v)) - shift * u * v) * ufl.dx)
    facets = dmesh.locate_entities_boundary(mesh, 1, lambda x: np.full(x.shape[1], True))
    dofs = fem.locate_dofs_topological(V, 1, facets)
    bc = fem.dirichletbc(PETSc.ScalarType(0.0), dofs, V)
    mean = fem_petsc.assemble_vector(compat.form(v * ufl.dx))
    mean.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fem_petsc.set_bc(mean, [bc])

    def constraint():
        """C: the one row ∫v dx (zero on the Dirichlet columns), on the first process."""
        first, last = mean.getOwnershipRange()
        rows = 1 if mesh.comm.rank == 0 else 0
        C = PETSc.Mat().createAIJ(((rows, 1), (last - first, mean.getSize())),
                                  nnz=(mean.getSize(), mean.getSize()), comm=mesh.comm)
        C.setUp()
        values = mean.array_r
        nonzero = np.flatnonzero(values)
        C.setValues([0], (first + nonzero).astype(PETSc.IntType), values[nonzero])
        C.assemble()
        return C
    return form, [bc], shift, constraint, mesh.comm, V


@pytest.mark.parametrize("s, free, reduced", [
    (1.2 * 2 * math.pi ** 2, 1, 0),     # between λ11 = 2π² and λ12 = 5π²: only the (1, 1) mode, which has a mean
    (1.2 * 5 * math.pi ** 2, 3, 2),     # between 5π² and λ22 = 8π²: the (1, 2), (2, 1) pair as well, mean-free
])
def test_reduced_inertia_counts_the_constrained_negative_modes(shifted_laplacian, s, free, reduced):
    """The free count (InertiaCheck) sees every mode below s; the reduced one (ReducedInertia, the saddle
    [[H, Cᵀ], [C, 0]]) only those on ker C: negative pivots = 1 (C's row) + the constrained modes below
    s, and no zero pivot."""
    from solvers.stability import InertiaCheck, ReducedInertia

    form, bcs, shift, constraint, comm, _ = shifted_laplacian
    shift.value = s
    plain = InertiaCheck(form, bcs, 0, comm, prefix="test_plain_")
    saddle = ReducedInertia(form, bcs, constraint, comm, prefix="test_reduced_")
    try:
        assert plain.count().excess == free
        inertia = saddle.count()
        assert inertia.expected == 1 and inertia.zero == 0
        assert inertia.excess == reduced
    finally:
        plain.destroy()
        saddle.destroy()


def test_reduced_lowest_mode_is_the_constrained_eigenpair(shifted_laplacian):
    """Inverse iteration on the saddle's factors with the mass M: θ nearest zero of (H, M) on ker C.
    With s = 0 that is the (1, 2) pair's 5π² (P2, h = 1/12: within 0.1 %), against the free 2π²; the
    mode has a zero mean (to 1e-8 of its size) and comes back in H's layout. The start is random: the
    all-ones default is symmetric under (x, y) → (1 − x, 1 − y), against which the (1, 2) pair is odd."""
    import dolfinx.fem.petsc as fem_petsc
    import ufl

    from solvers.stability import InertiaCheck, ReducedInertia

    form, bcs, shift, constraint, comm, V = shifted_laplacian
    shift.value = 0.0
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    mass = fem_petsc.assemble_matrix(compat.form(u * v * ufl.dx), bcs, diagonal=0.0)
    mass.assemble()
    start = mass.createVecRight()       # random, the same on any partition
    first, last = start.getOwnershipRange()
    start.setArray(np.random.default_rng(1).uniform(-1.0, 1.0, start.getSize())[first:last])
    plain = InertiaCheck(form, bcs, 0, comm, prefix="test_plain_")
    saddle = ReducedInertia(form, bcs, constraint, comm, prefix="test_reduced_")
    try:
        plain.count()
        assert plain.lowest_mode(mass, rtol=1e-8).value == pytest.approx(2 * math.pi ** 2, rel=1e-3)
        saddle.count()
        mode = saddle.lowest_mode(mass, start=start, rtol=1e-8)
        assert mode.value == pytest.approx(5 * math.pi ** 2, rel=1e-3)
        assert mode.vector.getSize() == mass.getSize()[0]
        C = constraint()
        row = C.createVecLeft()
        C.mult(mode.vector, row)
        assert abs(row.norm()) < 1e-8 * mode.vector.norm()
    finally:
        plain.destroy()
        saddle.destroy()
        mass.destroy()
        start.destroy()


def test_append_row_adds_a_constraint(shifted_laplacian):
    """append_row(C, g) is [[C], [gᵀ]] (checked entry by entry), and as the rows of a ReducedInertia it
    adds one constraint: with the mean and the x-moment ∫(x − ½)v held, s = 1.2·5π² leaves only the
    (1, 2) mode below s on ker C (the (2, 1) mode, mean-free, has an x-moment; the constrained roots of
    both classes lie above s), so 2 constraint rows + 1 negative mode, against 2 with the mean alone."""
    import dolfinx.fem.petsc as fem_petsc
    import ufl
    from petsc4py import PETSc

    from solvers.stability import ReducedInertia, append_row

    form, bcs, shift, constraint, comm, V = shifted_laplacian
    x = ufl.SpatialCoordinate(V.mesh)[0]
    v = ufl.TestFunction(V)
    moment = fem_petsc.assemble_vector(compat.form((x - 0.5) * v * ufl.dx))
    moment.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fem_petsc.set_bc(moment, bcs)
    C = constraint()
    stacked = append_row(C, moment)
    assert stacked.getSize() == (2, C.getSize()[1])
    probe = moment.duplicate()              # random, the same on any partition
    first, last = probe.getOwnershipRange()
    probe.setArray(np.random.default_rng(2).uniform(-1.0, 1.0, probe.getSize())[first:last])
    rows, row = stacked.createVecLeft(), C.createVecLeft()
    stacked.mult(probe, rows)
    C.mult(probe, row)
    values = np.concatenate(comm.allgather(rows.array_r))
    expected = np.concatenate(comm.allgather(row.array_r))
    assert values[0] == pytest.approx(expected[0], rel=1e-14)
    assert values[1] == pytest.approx(moment.dot(probe), rel=1e-14)
    stacked.destroy()
    C.destroy()

    def both():
        first = constraint()
        out = append_row(first, moment)
        first.destroy()
        return out

    shift.value = 1.2 * 5 * math.pi ** 2
    saddle = ReducedInertia(form, bcs, both, comm, prefix="test_stacked_")
    try:
        inertia = saddle.count()
        assert inertia.expected == 2 and inertia.zero == 0
        assert inertia.excess == 1
    finally:
        saddle.destroy()


def test_a_kernel_basis_counts_and_finds_the_modes_it_spans(mirrored_laplacian):
    """ReducedInertia with a basis Z of ker B, B the rows u(x, y) − u(1 − x, y) = 0 (Z: one column
    e_i + e_mirror(i) per mirror pair of dofs): the count and the modes of ZᵀHZ are those of H on the
    x-symmetric functions, sin(mπx) sin(nπy) with m odd. At s = 1.2·5π² the free count is 3 ((1, 1), (1, 2),
    (2, 1)); on Z's span 2 ((2, 1) is odd in x); with the mean row C besides, 1 beyond C's row ((1, 1) has a
    mean and mixes upwards; (1, 2) is mean-free). At s = 0 the lowest mode on Z's span and ker C is the
    (1, 2) mode's 5π², returned in H's layout: mirror-symmetric and mean-free; without C the (1, 1)
    mode's 2π². One process (Z's columns
    from the dof coordinates)."""
    import dolfinx.fem.petsc as fem_petsc
    import ufl
    from petsc4py import PETSc

    from solvers.stability import ReducedInertia

    form, bcs, shift, constraint, comm, V = mirrored_laplacian
    if comm.size > 1:
        pytest.skip("the mirror basis is built on one process")
    x = V.tabulate_dof_coordinates()[:, :2]
    order = {(round(a, 9), round(b, 9)): i for i, (a, b) in enumerate(x)}
    mirror = np.array([order[(round(1.0 - a, 9), round(b, 9))] for a, b in x])
    assert np.array_equal(mirror[mirror], np.arange(len(x)))
    columns = [i for i in range(len(x)) if i <= mirror[i]]

    def basis():
        Z = PETSc.Mat().createAIJ((len(x), len(columns)), nnz=2, comm=comm)
        Z.setUp()
        for k, i in enumerate(columns):
            Z.setValue(i, k, 1.0)
            Z.setValue(mirror[i], k, 1.0)
        Z.assemble()
        return Z

    shift.value = 1.2 * 5 * math.pi ** 2
    symmetric = ReducedInertia(form, bcs, None, comm, prefix="test_basis_", basis=basis)
    both = ReducedInertia(form, bcs, constraint, comm, prefix="test_basis_mean_", basis=basis)
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    mass = fem_petsc.assemble_matrix(compat.form(u * v * ufl.dx), bcs, diagonal=0.0)
    mass.assemble()
    start = mass.createVecRight()
    start.setArray(np.random.default_rng(3).uniform(-1.0, 1.0, start.getSize()))
    try:
        inertia = symmetric.count()
        assert (inertia.expected, inertia.excess, inertia.zero) == (0, 2, 0)
        inertia = both.count()
        assert (inertia.expected, inertia.excess, inertia.zero) == (1, 1, 0)
        shift.value = 0.0
        both.count()
        mode = both.lowest_mode(mass, start=start, rtol=1e-8)
        assert mode.value == pytest.approx(5 * math.pi ** 2, rel=1e-3)
        y = mode.vector.array_r
        assert y.size == len(x)
        assert np.max(np.abs(y - y[mirror])) < 1e-12 * np.max(np.abs(y))
        C = constraint()
        row = C.createVecLeft()
        C.mult(mode.vector, row)
        assert abs(row.norm()) < 1e-8 * mode.vector.norm()
        C.destroy()
        symmetric.count()
        assert symmetric.lowest_mode(mass, start=start, rtol=1e-8).value == pytest.approx(2 * math.pi ** 2, rel=1e-3)
    finally:
        symmetric.destroy()
        both.destroy()
        mass.destroy()
        start.destroy()
