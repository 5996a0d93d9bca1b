"""3D tube pulling (solvers.pulling3d) against the axisymmetric model, and its
independence of the numerical stabilisations (issue #2, section 6).

Reference: solvers.axisym with the same traction edge (edge "traction": outer
edge free under σ, material area fixed), tol 1e-8 (relative accuracy ~1e-7,
tests/test_axisym.py), at the height of every converged 3D step.

Meshes: the default tests use the quick mesh (mesh_size 2 nm, hole 0.05 nm,
~11k dofs); the slow ones the default mesh (1 nm / 0.05 nm, ~24k dofs) of
studies/configs/tube_pulling_study.toml.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from constrict import config as C
from solvers import axisym
from solvers.pulling3d import TubePulling3D

QUICK_MESH = dict(mesh_size=2.0, hole_mesh_size=0.05)


def _run(membrane, geometry, height, control="height", force=None, **fem_overrides):
    fem = dataclasses.replace(C.FemSection(), **fem_overrides)
    loading = dataclasses.replace(C.LoadingSection(), control=control, height_max=height,
                                  force_max=force if force is not None else 1.0)
    problem = TubePulling3D(membrane, geometry, fem, control=control)
    return problem, list(problem.continuation(loading, fem))


def _axisym_forces(membrane, geometry, heights):
    setup = axisym.PullingSetup(kappa=membrane.kappa, sigma=membrane.sigma,
                                patch_radius=geometry.patch_radius,
                                hole_radius=geometry.hole_radius, edge="traction")
    guess, forces = None, []
    for h in heights:
        guess = axisym.solve_height(setup, h, guess=guess)
        forces.append(guess.force)
    return np.array(forces)


def _assert_matches_axisym(membrane, geometry, records, tolerance):
    heights = np.array([r["height_nm"] for r in records])
    f3d = np.array([r["force_pN"] for r in records])
    fax = _axisym_forces(membrane, geometry, heights)
    err = (f3d - fax) / fax
    worst = int(np.argmax(np.abs(err)))
    assert np.all(np.abs(err) < tolerance), (
        f"3D vs axisym: worst {err[worst]:+.3%} at h = {heights[worst]:.3f} nm "
        f"(3D {f3d[worst]:.5f} pN, axisym {fax[worst]:.5f} pN)")
    return err


@pytest.fixture(scope="module")
def study_quick():
    """The study's case (κ = 20, σ = 0.1, 20 nm patch, 0.2 nm hole) on the quick mesh, to 10 nm."""
    membrane, geometry = C.MembraneSection(), C.GeometrySection()
    problem, records = _run(membrane, geometry, 10.0, **QUICK_MESH)
    return membrane, geometry, problem, records


def test_study_case_reaches_target_converged(study_quick):
    _, _, problem, records = study_quick
    assert records[-1]["height_nm"] == pytest.approx(10.0, abs=1e-9)
    # every recorded step converged (the stepper never yields a failed one) and
    # the final state satisfies the tolerance it claims
    max_it = problem.solver.snes.getTolerances()[3]
    assert all(r["newton_iterations"] <= max_it for r in records)
    assert max(r["residual_norm"] for r in records) < 1e-6
    # area incompressibility (P1 multiplier): the material area is conserved
    assert max(abs(r["area_error"]) for r in records) < 1e-10


def test_study_case_matches_axisym_quick_mesh(study_quick):
    membrane, geometry, _, records = study_quick
    _assert_matches_axisym(membrane, geometry, records, 0.01)


def test_force_control_reproduces_height_control(study_quick):
    """Force control (ring, secant on its height) to the force height control measured
    at h ≈ 2.4 nm lands at that height. The two paths differ (force steps vs height
    steps), and so does the shear-stabilisation history: the heights agree to the
    stabilisation's own effect on the answer (halving μ moves F by ~0.1 %)."""
    membrane, geometry, _, records = study_quick
    target = next(r for r in records if r["height_nm"] >= 2.0)
    _, frecs = _run(membrane, geometry, 1.0, control="force", force=target["force_pN"],
                    initial_step=2.0, min_step=1e-3, max_step=4.0, **QUICK_MESH)
    assert frecs[-1]["load"] == pytest.approx(target["force_pN"], rel=1e-12)
    # the reaction meets the target to the secant tolerance 1e-7·F
    assert frecs[-1]["force_pN"] == pytest.approx(target["force_pN"], rel=2e-7)
    assert frecs[-1]["height_nm"] == pytest.approx(target["height_nm"], rel=3e-3)


def _force_at(height, **fem_overrides):
    _, records = _run(C.MembraneSection(), C.GeometrySection(), height,
                      **{**QUICK_MESH, **fem_overrides})
    return records[-1]["force_pN"]


@pytest.fixture(scope="module")
def force_default_3nm():
    """The force at 3 nm with the default α and μ (quick mesh)."""
    return _force_at(3.0)


def test_force_independent_of_interior_penalty_alpha(force_default_3nm):
    """Doubling α (8 → 16) moves the pulling force at 3 nm by less than 0.2 %."""
    f16 = _force_at(3.0, penalty_alpha=16.0)
    assert abs(f16 - force_default_3nm) / force_default_3nm < 2e-3, (force_default_3nm, f16)


def test_force_independent_of_shear_stabilisation(force_default_3nm):
    """Halving the shear modulus μ moves the pulling force at 3 nm by less than 0.5 %."""
    mu = C.FemSection().shear_modulus
    f2 = _force_at(3.0, shear_modulus=0.5 * mu)
    assert abs(f2 - force_default_3nm) / force_default_3nm < 5e-3, (force_default_3nm, f2)


@pytest.mark.slow
def test_study_case_matches_axisym_default_mesh():
    """The study's case on the default mesh (tube_pulling_study.toml), to 10 nm: within 1 %."""
    membrane, geometry = C.MembraneSection(), C.GeometrySection()
    _, records = _run(membrane, geometry, 10.0)
    _assert_matches_axisym(membrane, geometry, records, 0.01)


@pytest.mark.slow
def test_kappa40_case_matches_axisym():
    """Another (σ, κ): κ = 40 pN·nm, σ = 0.05 pN/nm, 40 nm patch (tube_pulling_kappa40.toml), to 20 nm."""
    cfg = C.load_config("tube_pulling_kappa40")
    _, records = _run(cfg.membrane, cfg.geometry, cfg.loading.height_max,
                      mesh_size=cfg.fem.mesh_size, hole_mesh_size=cfg.fem.hole_mesh_size)
    _assert_matches_axisym(cfg.membrane, cfg.geometry, records, 0.01)
