"""A remeshed ALE model holds the normal its held edges were given, not the one they have now
(solvers/ale3d.py ``AleShellModel._hold_normals``, solvers/remesh.py ``remesh``).

A remesh makes the current surface the new reference. An edge whose normal is held (the clamped ends, the
cap's pole hole) would then hold its current normal: where the state is round that is its given one to the
penalty's small deviation, where it is not (the cap's off-axis buckled neck tilts its polar cap) it is
another boundary condition, and the remesh's homotopy failed on it (benchmarks/neck3d_cap.md).

Here the CI tube (neck3d_buckling_ci, whose forms the CI run has compiled) is bent sideways,
u = δ sin(πz/L) e_x (δ = 0.5 nm: its clamped ends stay, their normals tilt by πδ/L = 0.04 rad), and rebuilt
on its own chart with that state as the reference: its physics residual at u = 0 must be the bent
model's, as the state and the problem are the same.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from constrict.config import load_config
from geometry.transfer import ChartField

DELTA = 0.5            # nm


def _physics_residual(model) -> np.ndarray:
    """∂Π/∂u (the reaction form) at the model's state: the physics alone, owned entries."""
    import dolfinx.fem.petsc as fem_petsc
    from petsc4py import PETSc

    b = fem_petsc.assemble_vector(model.reaction_form)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = b.array.copy()
    b.destroy()
    out[model.fixed_dofs[model.fixed_dofs < out.size]] = 0.0       # the Dirichlet rows' reactions
    return out


def _on_chart(field):
    return lambda x: field(np.stack([x[0], x[1]], axis=1)).T


@pytest.fixture(scope="module")
def bent_tube():
    from studies import neck3d

    cfg = load_config("neck3d_buckling_ci")
    model = neck3d.build_model(cfg, comm=MPI.COMM_SELF)
    x = model.X0.x.array.reshape(-1, 3)
    length = cfg.geometry.tube_length
    u = model.w.x.array.reshape(-1, 3)
    u[:, 0] = DELTA * np.sin(math.pi * x[:, 2] / length)
    model.accept()
    return model


def test_a_rebuilt_model_keeps_the_held_normal_of_its_edges(bent_tube):
    """Measured: the bent tube's physics residual 336 pN; rebuilt holding the edges' current normals it is
    off by 120 pN (the couple of the tilted ends), holding the normals they were given by 0.25 pN (the
    nodal interpolant of the shift against the exact reference normal)."""
    model = bent_tube
    comm = MPI.COMM_SELF
    reference = _physics_residual(model)
    surface = _on_chart(ChartField(model.V_u, model.positions().ravel(), comm))
    given = _on_chart(ChartField(model.V_u, model.held_normal_target.ravel(), comm))
    height = lambda x: np.zeros(np.shape(x)[1])      # noqa: E731 (the ALE collar acts at the current height)
    kept = model.rebuilt(model.chart, surface, height, held_normal=given)
    reset = model.rebuilt(model.chart, surface, height)
    assert np.allclose(kept.positions(), model.positions(), atol=1e-12)
    off_kept = np.linalg.norm(_physics_residual(kept) - reference)
    off_reset = np.linalg.norm(_physics_residual(reset) - reference)
    print(f"bent residual {np.linalg.norm(reference):.2e} pN, current normals held: off by {off_reset:.2e}, "
          f"given normals held: off by {off_kept:.2e}")
    assert off_reset > 10.0                          # the condition changed: the ends' couple
    assert off_kept < 0.02 * off_reset
    # the shift is zero on the first model and the tilt on the rebuilt one's held edges
    assert not model.held_normal_shift.x.array.any()
    ends = np.unique(model.fixed_dofs // 3)
    tilt = np.linalg.norm(kept.held_normal_shift.x.array.reshape(-1, 3)[ends], axis=1).max()
    assert tilt == pytest.approx(math.pi * DELTA / load_config("neck3d_buckling_ci").geometry.tube_length, rel=0.1)
