"""The bordered Newton solver with several borders (solvers/newton.py BorderedNewton), on a small
nonlinear problem whose answer the plain Newton solver gives.

    F(u; a, b) = ∫ (u′v′ + u³v) dx − a ∫ v dx − b ∫ x v dx = 0   ∀v,   u(0) = u(1) = 0 on (0, 1),
    c₁ = ∫ u dx − t₁ = 0,   c₂ = ∫ x u dx − t₂ = 0,

two loads (a, b) found so that two measures of u take given values: the structure of the 3D neck
under radius control with its area fixed (collar pressure and tension unknown). The check: the
bordered solve converges quadratically, meets both constraints, and the plain Newton solve at the
loads it found lands on the same u.
"""
from __future__ import annotations

import numpy as np
import pytest


def _problem():
    import ufl
    import dolfinx.fem as fem
    import dolfinx.fem.petsc as fem_petsc
    import dolfinx.mesh
    from mpi4py import MPI
    from petsc4py import PETSc

    from constrict import compat
    from solvers.newton import Border, NewtonSolver, assemble_scalar, default_options

    mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_WORLD, 64)
    V = compat.lagrange_space(mesh, 2)
    u, v, du = fem.Function(V), ufl.TestFunction(V), ufl.TrialFunction(V)
    x = ufl.SpatialCoordinate(mesh)[0]
    a, b = (fem.Constant(mesh, PETSc.ScalarType(0.0)) for _ in range(2))
    F = (ufl.inner(ufl.grad(u), ufl.grad(v)) + u ** 3 * v - a * v - b * x * v) * ufl.dx
    facets = dolfinx.mesh.locate_entities_boundary(mesh, 0, lambda p: np.isclose(p[0], 0.0) | np.isclose(p[0], 1.0))
    dofs = fem.locate_dofs_topological(V, 0, facets)
    bcs = [fem.dirichletbc(PETSc.ScalarType(0.0), dofs, V)]
    newton = NewtonSolver(compat.form(F), compat.form(ufl.derivative(F, u, du)), u, bcs, prefix="test_bordered_",
                          options=default_options(rtol=1e-12, atol=1e-12, max_it=20))
    targets = {"mean": 0.5, "moment": 0.2}
    measures = {"mean": (u * ufl.dx, v * ufl.dx), "moment": (x * u * ufl.dx, x * v * ufl.dx)}
    forms = {k: (compat.form(m), compat.form(g)) for k, (m, g) in measures.items()}
    fixed = np.asarray(dofs)

    def constraint(name):
        value_form, gradient_form = forms[name]
        g = fem_petsc.assemble_vector(gradient_form)
        g.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        g.array[fixed[fixed < g.getLocalSize()]] = 0.0

        def evaluate():
            return assemble_scalar(value_form) - targets[name], g
        return evaluate

    # G = ∂F/∂a = −∫v, ∂F/∂b = −∫x v
    borders = [Border(a, compat.form(-v * ufl.dx), constraint("mean"), 1e-12, name="mean"),
               Border(b, compat.form(-x * v * ufl.dx), constraint("moment"), 1e-12, name="moment")]
    return u, (a, b), newton, borders, fixed, forms, targets


def test_two_borders_meet_both_constraints_and_the_plain_solve_agrees():
    """Both constraints to 1e-12, in at most 8 iterations from u = 0 (quadratic: the loads are linear and
    the cubic term mild), and the plain Newton solve at the loads found reproduces u to 1e-10."""
    from solvers.newton import BorderedNewton, assemble_scalar

    u, (a, b), newton, borders, fixed, forms, targets = _problem()
    solver = BorderedNewton(newton, borders, fixed)
    result = solver.solve()
    assert result.converged, result.failure
    assert result.iterations <= 8
    for name, (value_form, _) in forms.items():
        assert abs(assemble_scalar(value_form) - targets[name]) <= 1e-12
    assert float(a.value) > 0.0 and float(b.value) != 0.0
    found = u.x.array.copy()
    u.x.array[:] = 0.0
    plain = newton.solve()
    assert plain.converged
    assert np.max(np.abs(u.x.array - found)) <= 1e-10 * np.max(np.abs(found))
    solver.destroy()


def test_one_border_is_the_same_solver():
    """One border (the loads' second held at the value the two-border solve found): the same state."""
    from solvers.newton import BorderedNewton

    u, (a, b), newton, borders, fixed, forms, targets = _problem()
    both = BorderedNewton(newton, borders, fixed)
    assert both.solve().converged
    found, b_found = u.x.array.copy(), float(b.value)
    u.x.array[:] = 0.0
    a.value, b.value = 0.0, b_found
    single = BorderedNewton(newton, borders[:1], fixed)
    result = single.solve()
    assert result.converged
    assert np.max(np.abs(u.x.array - found)) <= 1e-10 * np.max(np.abs(found))
    assert float(b.value) == b_found


def test_empty_border_list_is_refused():
    from solvers.newton import BorderedNewton

    u, _, newton, _, fixed, _, _ = _problem()
    with pytest.raises(ValueError):
        BorderedNewton(newton, [], fixed)
