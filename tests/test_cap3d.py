"""Issue #7, the cap in 3D (checked against its twin to 12.5 nm: benchmarks/neck3d_cap.md): what holds.

The hemisphere R = 20 nm on a clamped rim (z = 0), its pole a 1 nm hole held on the axis with its normal
held and free to rise, area fixed (``benchmarks/neck3d_cap_quick.toml``, 4 nm, 1 nm at the collar ring at
z = 10 nm, at most 2πr/24 near the pole, the edge nodes on their circles: ``fem.exact_edges``). The
unpinched state must be the discrete equilibrium of the revolved exact hemisphere: Λ = 0 and a collar
radius √(R² − z_c²) = 17.3205 nm up to the discretisation. Measured (Debian 12; k_r = 1e4, the pole's and
the ring's blends of the config): converged at |F| = 1.3e-10 pN, collar radius 17.32098 nm (+2.7e-5),
Λ = −1.3e-4 pN/nm, the ring's azimuthal amplitudes below 7e-5 (n = 1: 6.8e-5).
The reference area is the zone's to −6.5e-6. Without the edge nodes on their circles it was 0.217 %
short and the fixed-area cap answered with a bulge: collar radius 17.3254 nm (+2.8e-4), Λ = 0.0073 pN/nm,
n = 1 amplitude 2.2e-4.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from constrict.config import load_config

CONFIG = Path(__file__).resolve().parents[1] / "benchmarks" / "neck3d_cap_quick.toml"


@pytest.fixture(scope="module")
def unpinched():
    """(config, model, its first solve) of the quick cap at zero collar load."""
    from studies import neck3d

    cfg = load_config(CONFIG)
    model = neck3d.build_model(cfg)
    return cfg, model, model.solve_at(0.0)


def test_unpinched_3d_cap_is_the_hemisphere(unpinched):
    cfg, model, first = unpinched
    g = cfg.geometry        # the reference area: the spherical zone's from the rim to the hole (measured −6.5e-6)
    zone = 2 * math.pi * g.radius * math.sqrt(g.radius ** 2 - g.hole_radius ** 2)
    assert model.reference_area == pytest.approx(zone, rel=2e-5)
    assert first.converged, first.reason_name
    assert model.residual_norm() < cfg.fem.newton_atol
    rec = model.record()
    exact = math.sqrt(cfg.geometry.radius ** 2 - cfg.collar.position ** 2)
    assert rec["collar_radius_nm"] == pytest.approx(exact, rel=1e-4)
    assert abs(rec["tension_pN_per_nm"]) < 0.004                  # exact 0; the discrete 0.0010
    assert max(rec[f"mode{n}_amplitude"] for n in range(1, 7)) < 2e-4
    assert abs(rec["area_error"]) < 1e-10                         # the area constraint holds


def test_first_step_converges_with_the_pole_rising_as_a_translation(unpinched):
    """The first 0.125 nm of constriction (the config's first step) in one Newton solve of at most 4
    iterations, its line load within the issue's quick-mesh 2 % of the twin's at the same constriction.
    The pole rises 0.35 nm in that step; before N̂ turned to e_z near the pole hole (``fem.pole_blend``,
    solvers/ale3d.py) the rise strained the first ring of elements and the step diverged (measured: MUMPS
    failed on a Jacobian that was not finite; the run then halved the step)."""
    from studies.neck3d import AxisymTwin

    cfg, model, first = unpinched
    assert first.converged, first.reason_name
    r0 = model.ring_radius()
    snapshot = model.save()
    model.set_control("radius")
    try:
        step = model.solve_at(r0 - cfg.control.initial_step)
        assert step.converged, step.reason_name
        assert step.iterations <= 4
        rec = model.record()
    finally:
        model.set_control("pressure")
        model.restore(snapshot)
    twin = AxisymTwin.traced(cfg, radius_min=16.0, points=20)
    unpinched_twin = twin.states[0].collar_radius
    same_constriction = twin.line_load(unpinched_twin - cfg.control.initial_step)
    assert rec["line_load_pN_per_nm"] == pytest.approx(same_constriction, rel=0.02)
    assert max(rec[f"mode{n}_amplitude"] for n in range(1, 7)) < 2e-4


def test_jacobian_is_the_residuals_derivative_at_the_pole():
    """The Newton Jacobian against central differences of the residual, for a random motion of the free
    (z) components of the nodes within 1.5 nm of the axis, with N̂ the plain normal there
    (``fem.pole_blend = 0``: the mid-edge rule's rows then couple to the hole's z most). Measured: a
    relative difference 1.7e-6 while the mid-edge rule's Jacobian left out the hole vertices' free z columns,
    2.7e-9 with them (the central difference's own error is of that order elsewhere)."""
    import numpy as np
    from petsc4py import PETSc

    from constrict import compat
    from studies import neck3d

    cfg = load_config(CONFIG, overrides=["fem.pole_blend=0"])
    model = neck3d.build_model(cfg)
    assert model.solve_at(0.0).converged
    newton = model.newton
    x = compat.petsc_vec(model.w)
    x0 = x.copy()

    def residual(at):
        at.copy(x)
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        b = newton.vector.duplicate()
        newton._assemble_residual(newton.snes, x, b)
        return b

    newton._assemble_jacobian(newton.snes, x0, newton.matrix, newton.matrix)
    positions = model.positions()
    near = np.nonzero(np.hypot(positions[:, 0], positions[:, 1]) < 1.5)[0]
    v = x0.duplicate()
    v.set(0.0)
    values = np.zeros(len(v.array))
    values[3 * near + 2] = np.random.default_rng(1).standard_normal(len(near))
    values[np.asarray(model.fixed_dofs)] = 0.0
    v.array[:] = values
    jv = v.duplicate()
    newton.matrix.mult(v, jv)
    eps = 1e-6
    plus, minus = x0.copy(), x0.copy()
    plus.axpy(eps, v)
    minus.axpy(-eps, v)
    difference = (residual(plus).array - residual(minus).array) / (2 * eps)
    x0.copy(x)
    x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    relative = np.linalg.norm(difference - jv.array) / np.linalg.norm(jv.array)
    print(f"relative difference {relative:.2e}")
    assert relative < 1e-7


def test_turn_towards_blends_by_distance_and_keeps_the_side():
    """solvers.ale3d.turn_towards: at an anchor N̂ is the target (turned to n's side), far away n itself,
    at d = ℓ the normalised (1 − 1/e) n + (1/e) t."""
    import numpy as np

    from solvers.ale3d import turn_towards

    n = np.tile([1.0, 0.0, 0.0], (3, 1))
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.0, 0.0, 100.0]])
    target = np.array([[-1.0, 0.0, 1.0]]) / math.sqrt(2.0)      # on the other side of n: turned
    turn_towards(n, x, np.zeros((1, 3)), 2.0, lambda nearest: target[nearest].copy())
    assert n[0] == pytest.approx([math.sqrt(0.5), 0.0, -math.sqrt(0.5)])
    w = math.exp(-1.0)
    expected = np.array([1.0 - w + w * math.sqrt(0.5), 0.0, -w * math.sqrt(0.5)])
    assert n[1] == pytest.approx(expected / np.linalg.norm(expected))
    assert n[2] == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)
    before = n.copy()
    turn_towards(n, x, np.zeros((0, 3)), 2.0, lambda nearest: target[nearest].copy())
    assert np.array_equal(n, before)                              # no anchors: unchanged
