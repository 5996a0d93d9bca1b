"""The azimuthal phase condition: a buckled neck's turn about the axis held during a Newton solve.

A round neck that has buckled (a flattened, n = 2 state) can turn about the tube's axis at no cost on
the exact tube: the turn is a zero mode of the tangent. On a mesh with the tube's 8-fold symmetry it
costs a little (measured on ``neck3d_buckling_quick`` at a collar radius of 18.50 nm: θ = 1.44e-4
pN/nm³, a mode whose normal part is 0.994 of the turn's, against 5.7e-4 for the softest other mode).
Newton's update along that mode is its residual part over θ, a large turn taken along the turn's
tangent, i.e. off the circle the turning state lies on: from the converged state at 18.50 nm, the first
update of the step to 18.25 nm raised |F| from 7.0 to 9.5e4 pN, and the solve diverged; the
frictionless solves that end a viscous flow on that branch fail the same way (|F| 0.16 → 183 pN at
their first update).

The standard device of continuation under a continuous symmetry, a phase condition (as for the relative
equilibria of equivariant problems), is one more border: the solve's turn ψ away from its start u_s is
held at zero by a multiplier T,

    F(u) + T g = 0,    c(u) = gᵀ(u − u_s) = 0,    g = M e / (eᵀ M e),

e = ẑ × x the turn's velocity at the start's nodes (nm per radian), M the normal mass ∫ (δu·n)(v·n) dA₀
(the ALE model's nodes move along the normal; :meth:`solvers.shell3d.ShellModel.normal_mass`), so that
c is the turn ψ (radians) of the normal motion, and T (pN·nm) the torque that holds it. On the exact
tube T = 0 at the solution; on the mesh T is what the mesh's preference of one angle leaves. The pinned
solution is therefore not yet the model's own equilibrium:
:meth:`solvers.ale3d.AleShellModel._pinned_solve` solves again without the condition from it, and only
that solve's convergence counts. The same g is a constraint row of the ALE stability check
(:meth:`solvers.ale3d.AleShellModel._turn_gradient`).

A round state has no turn to hold (e·n = 0): :func:`turn_gradient` and :func:`phase_condition` return
None there, below a relative normal part ``floor`` of the turn. On a mirrored mesh (``fem.mesh_mirror``,
:mod:`solvers.mirror`) a state symmetric about a mirror plane has T = 0 by symmetry (g is antisymmetric
about it): the held and the free solve are then one, and the condition's use is its stability row.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI

from constrict import compat
from solvers.newton import Border

__all__ = ["PhaseCondition", "phase_condition", "turn_gradient"]


class _Multiplier:
    """The torque T (pN·nm) of the condition: a plain value where a border's parameter is a
    ``fem.Constant`` (no form depends on it; :meth:`PhaseCondition.add_residual` adds T g)."""

    def __init__(self):
        self.value = 0.0


class PhaseCondition:
    """The border and the nodal term of the phase condition (module docstring) at the current state of
    ``model`` (its start u_s). ``g``: a PETSc Vec in the layout of the unknowns, zero on the tension
    multiplier's rows and on the Dirichlet rows. Use :attr:`border` with the model's own borders and
    add the object to :attr:`solvers.newton.NewtonSolver.nodal` for the solve; :meth:`destroy` after."""

    def __init__(self, model, g):
        self.model = model
        self.g = g
        self.torque = _Multiplier()
        self.start = compat.petsc_vec(model.w).copy()
        self._difference = self.start.duplicate()
        self.border = Border(self.torque, None, self.constraint, ctol=1e-10, name="turn",
                             load_vector=self.load_vector)

    def constraint(self):
        """(ψ, g): the turn ψ = gᵀ(u − u_s) (radians) and its gradient (collective)."""
        compat.petsc_vec(self.model.w).copy(self._difference)
        self._difference.axpy(-1.0, self.start)
        return self._difference.dot(self.g), self.g

    def load_vector(self, vec):
        """∂F/∂T = g into ``vec``."""
        self.g.copy(vec)

    def add_residual(self, b):
        b.axpy(float(self.torque.value), self.g)

    def add_jacobian(self, A):
        """T g does not depend on u: nothing to add."""

    def destroy(self):
        for vec in (self.g, self.start, self._difference):
            vec.destroy()


def turn_gradient(model, floor: float = 1e-6):
    """g = M e/(eᵀMe) of the turn about the z axis at ``model``'s current state (a new PETSc Vec in the
    layout of the unknowns; module docstring), or None where the turn has (almost) no normal part:
    Σ(e·N̂)² ≤ ``floor`` Σ|e|² over the nodes (a round state; N̂ the model's splitting normal). Collective."""
    x = model.positions()
    owned = model.V_u.dofmap.index_map.size_local
    turn = np.zeros_like(x)
    turn[:, 0], turn[:, 1] = -x[:, 1], x[:, 0]
    normal = model.N.x.array.reshape(-1, 3)
    along = np.einsum("ij,ij->i", turn, normal)
    parts = model.comm.allreduce(np.array([np.sum(along[:owned] ** 2), np.sum(turn[:owned] ** 2)]), op=MPI.SUM)
    if parts[0] <= floor * parts[1]:
        return None
    e = compat.petsc_vec(model.w).duplicate()
    fill = np.zeros(model.w.x.array.size)
    fill[model.map_u] = turn.ravel()
    e.array[:] = fill[: e.getLocalSize()]
    mass = model.normal_mass()                 # zero on the Dirichlet rows and columns
    g = e.duplicate()
    mass.mult(e, g)
    g.scale(1.0 / g.dot(e))
    e.destroy()
    return g


def phase_condition(model, floor: float = 1e-6) -> PhaseCondition | None:
    """The phase condition at ``model``'s current state (:func:`turn_gradient`), or None for a round state.
    Collective."""
    g = turn_gradient(model, floor)
    return None if g is None else PhaseCondition(model, g)
