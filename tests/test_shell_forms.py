"""Verification of the 3D Helfrich shell forms (issue #2, section 6, first and third bullets).

Exact results (model.md §4), standard κ (W = (κ/2)(2H)²):

* hemisphere of radius R: ∫W dA = 4πκ, ∫K dA = 2π (Gauss–Bonnet; the equator
  is a geodesic, so ∮k_g ds = 0);
* cylinder of radius R and length L: ∫W dA = πκL/R, ∫K dA = 0 (χ = 0, both
  edge circles are geodesics).

The P2 interpolant of the surface converges at order 2 in these integrals
(measured, hemisphere chart h 0.2/0.1/0.05: Eb error −1.6e-2, −4.3e-3,
−1.1e-3; with Π_IP +7.3e-3, +1.9e-3, +4.7e-4; ∫K 6.154, 6.249, 6.275;
cylinder h3d 4/2/1 nm: Eb +1.8e-2, +3.8e-3, +8.3e-4, with Π_IP +4.7e-2,
+1.3e-2, +3.4e-3, ∫K −4.6e-2, −1.1e-2, −2.8e-3). The slope of a least-squares
fit is asserted (> 1.8, style.md: ``order_measured > order_expected − 0.2``).

Derivative checks use the full tube energy of :func:`shell_cases.tube_energy`
(bulk bending with κ_G and C0, tension multiplier, shear stabilisation, interior
penalty, rotation conditions on both edges, enclosed-area traction) at a
generic (perturbed, non-equilibrium) state, so every term is differentiated.

Finite-difference step (measured, coarse tube h3d = 8 nm, two smooth random
directions, relative error of the central difference):

    ε        1e-1     1e-2     1e-3     1e-4     1e-5     1e-6     1e-7
    grad     3.9e-3   3.9e-5   3.9e-7   4.0e-9   1.6e-9   1.6e-8   8.9e-8
             2.1e-4   2.1e-6   2.1e-8   3.7e-11  6.5e-12  4.7e-9   1.1e-7
    jac      9.8e-4   9.8e-6   9.8e-8   9.9e-10  3.3e-10  3.4e-9   3.2e-8
             1.1e-3   1.1e-5   1.1e-7   1.1e-9   2.4e-10  2.0e-9   2.1e-8

i.e. a clean O(ε²) truncation down to ε ≈ 1e-4 and an O(u_round·Π/ε) round-off
floor below 1e-5. The tests use ε = 1e-4 and assert a relative error < 1e-7
(25–100× the measured error, 5–6 orders below what a wrong term would give),
and also that the error falls by 100 ± 20 % from ε = 1e-2 to 1e-3: the
signature of a correct derivative (a wrong one plateaus at O(1)).

Runtime (2-core machine shared with other jobs): ≈ 5 s with a warm JIT cache;
cold ≈ 55 s, almost all of it the tube Jacobian kernel at -O0 (shared with
tests/test_tube_equilibrium.py; both files: 10 s warm, 63 s cold on dolfinx
0.5.2, 38 s cold on 0.9.0 in the Debian 13 chroot).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc

import shell_cases as sc
from constrict import compat
from solvers.newton import assemble_scalar
from weakforms import helfrich as hf

KAPPA = 160.0  # bending modulus, pN·nm (standard convention)
MIN_ORDER = 1.8  # expected order 2

HEMISPHERE_RADIUS = 20.0  # nm
HEMISPHERE_SIZES = (0.2, 0.1, 0.05)  # chart element size (unit-disk chart)

CYL_RADIUS, CYL_LENGTH = 20.0, 40.0  # nm
CYL_SIZES = (4.0, 2.0, 1.0)  # element size on the cylinder, nm

FD_STEP = 1e-4  # see the module docstring for the step study
FD_RTOL = 1e-7


def _integrals(shell: sc.Shell, p: hf.HelfrichParameters) -> dict[str, float]:
    """Bending energy (elementwise), interior-penalty energy and ∫K dA of the reference X0."""
    kin = shell.ref
    return {
        "bending": sc.scalar(hf.bending_energy(kin, p, shell.dx)),
        "penalty": sc.scalar(sc.ip_energy(shell, kin, p)),
        "gauss": sc.scalar(kin.gauss_curvature * kin.area_density * shell.dx),
    }


@pytest.fixture(scope="module")
def hemisphere_series():
    rows = []
    for size in HEMISPHERE_SIZES:
        shell = sc.hemisphere_shell(size, HEMISPHERE_RADIUS)
        rows.append(_integrals(shell, sc.params(shell.mesh, kappa=KAPPA)))
    return rows


@pytest.fixture(scope="module")
def cylinder_series():
    rows = []
    for size in CYL_SIZES:
        shell = sc.cylinder_shell(CYL_RADIUS, CYL_LENGTH, size)
        rows.append(_integrals(shell, sc.params(shell.mesh, kappa=KAPPA)))
    return rows


@pytest.mark.parametrize("with_penalty", [False, True], ids=["elementwise", "with_IP"])
def test_hemisphere_bending_energy_converges(hemisphere_series, with_penalty):
    exact = 4.0 * math.pi * KAPPA
    energy = [r["bending"] + (r["penalty"] if with_penalty else 0.0) for r in hemisphere_series]
    err = [e / exact - 1.0 for e in energy]
    assert abs(err[-1]) < 2e-3, err
    assert np.all(np.diff(np.abs(err)) < 0), err
    assert sc.fit_order(HEMISPHERE_SIZES, err) > MIN_ORDER, err


def test_hemisphere_gauss_bonnet(hemisphere_series):
    err = [r["gauss"] - sc.TWO_PI for r in hemisphere_series]
    assert abs(err[-1]) < 1e-2, err
    assert sc.fit_order(HEMISPHERE_SIZES, err) > MIN_ORDER, err


@pytest.mark.parametrize("with_penalty", [False, True], ids=["elementwise", "with_IP"])
def test_cylinder_bending_energy_converges(cylinder_series, with_penalty):
    exact = math.pi * KAPPA * CYL_LENGTH / CYL_RADIUS
    energy = [r["bending"] + (r["penalty"] if with_penalty else 0.0) for r in cylinder_series]
    err = [e / exact - 1.0 for e in energy]
    assert abs(err[-1]) < 5e-3, err
    assert sc.fit_order(CYL_SIZES, err) > MIN_ORDER, err


def test_cylinder_gauss_bonnet(cylinder_series):
    """∫K dA = 0 on a cylinder (a number of order 2π is the scale of a wrong answer)."""
    err = [r["gauss"] for r in cylinder_series]
    assert abs(err[-1]) < 5e-3, err
    assert sc.fit_order(CYL_SIZES, err) > MIN_ORDER, err


# ---------------------------------------------------------------- rigid motions
def _rotation_matrix(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.fixture(scope="module")
def perturbed_state():
    """A non-symmetric surface (perturbed hemisphere) with every energy term switched on."""
    radius = 10.0
    shell = sc.perturbed_hemisphere_shell(0.1, radius)
    p = sc.params(shell.mesh, kappa=KAPPA, kappa_gauss=-0.3 * KAPPA, c0=0.05, shear=0.5,
                  alpha=8.0)
    w = fem.Function(shell.W)
    rng = np.random.default_rng(7)
    w.x.array[shell.map_l] = rng.uniform(0.05, 0.5, shell.map_l.size)  # tension field, pN/nm
    energy = compat.form(sc.shell_energy(shell, w, p, interior_penalty=True), optimize=False)
    return shell, w, energy


@pytest.mark.parametrize("motion", ["translation", "rotation", "screw"])
def test_rigid_motion_leaves_energy_unchanged(perturbed_state, motion):
    shell, w, energy = perturbed_state
    X0 = shell.X0.x.array.reshape(-1, 3)
    w.x.array[shell.map_u] = 0.0
    e_ref = assemble_scalar(energy)
    shift = np.array([3.0, -7.0, 11.0])  # nm
    Q = _rotation_matrix([0.3, -0.5, 0.8], 1.1)
    if motion == "translation":
        X = X0 + shift
    elif motion == "rotation":
        X = X0 @ Q.T
    else:
        X = X0 @ Q.T + shift
    # (Q − I)X0 + c is exactly representable in P2: the discrete surface moves rigidly.
    w.x.array[shell.map_u] = (X - X0).ravel()
    e_moved = assemble_scalar(energy)
    w.x.array[shell.map_u] = 0.0
    assert abs(e_ref) > 1.0
    assert abs(e_moved - e_ref) <= 1e-12 * abs(e_ref), (e_ref, e_moved)


# ------------------------------------------------------ finite-difference checks
@pytest.fixture(scope="module")
def tube_state():
    """Generic state of the full tube energy (coarse mesh): smooth + rough displacement, random λ."""
    shell = sc.cylinder_shell(CYL_RADIUS, CYL_LENGTH, 8.0)
    p = sc.params(shell.mesh, kappa=KAPPA, kappa_gauss=-0.25 * KAPPA, c0=0.01, shear=0.5,
                  alpha=8.0)
    w = fem.Function(shell.W)
    rng = np.random.default_rng(1)
    X = shell.X0.x.array.reshape(-1, 3)
    u = np.c_[np.sin(0.15 * X[:, 2] + 0.3 * X[:, 0] / CYL_RADIUS),
              0.8 * np.cos(0.1 * X[:, 2] + X[:, 1] / CYL_RADIUS),
              0.5 * np.sin(0.2 * X[:, 2]) * X[:, 0] / CYL_RADIUS]
    w.x.array[shell.map_u] = (u + 0.05 * rng.uniform(-1, 1, u.shape)).ravel()
    w.x.array[shell.map_l] = rng.uniform(0.1, 0.3, shell.map_l.size)
    energy, residual, jacobian = sc.tube_forms(shell, w, p, sc.const(shell.mesh, 0.3))
    return shell, w, w.x.array.copy(), energy, residual, jacobian


def _smooth_direction(shell: sc.Shell, size: int, seed: int) -> np.ndarray:
    """Random smooth direction: 4 random plane waves in u (nm), a random wave in λ (pN/nm)."""
    rng = np.random.default_rng(seed)
    X = shell.X0.x.array.reshape(-1, 3)
    d = np.zeros(size)
    du = np.zeros_like(X)
    for _ in range(4):
        k = rng.normal(0.0, 0.15, 3)
        phase = rng.uniform(0.0, 2 * np.pi, 3)
        du += np.sin(X @ k[:, None] + phase[None, :])
    d[shell.map_u] = du.ravel()
    xl = shell.W.sub(1).collapse()[0].tabulate_dof_coordinates()
    d[shell.map_l] = 0.1 * np.cos(rng.normal(0.0, 2.0, 2) @ xl[:, :2].T)
    return d


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_residual_is_energy_derivative(tube_state, seed):
    shell, w, w0, energy, residual, _ = tube_state
    d = _smooth_direction(shell, w0.size, seed)

    def energy_at(eps):
        w.x.array[:] = w0 + eps * d
        return assemble_scalar(energy)

    w.x.array[:] = w0
    exact = sc.assemble_residual(residual) @ d
    err = {eps: abs((energy_at(eps) - energy_at(-eps)) / (2 * eps) - exact) / abs(exact)
           for eps in (1e-2, 1e-3, FD_STEP)}
    w.x.array[:] = w0
    assert abs(exact) > 1.0, exact
    assert err[FD_STEP] < FD_RTOL, err
    assert 80.0 < err[1e-2] / err[1e-3] < 120.0, err


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_jacobian_is_residual_derivative(tube_state, seed):
    shell, w, w0, _, residual, jacobian = tube_state
    d = _smooth_direction(shell, w0.size, seed)
    w.x.array[:] = w0
    A = fem_petsc.assemble_matrix(jacobian)
    A.assemble()
    x, y = A.createVecs()
    x.array[:] = d
    A.mult(x, y)
    exact = y.array.copy()
    A.destroy()

    def residual_at(eps):
        w.x.array[:] = w0 + eps * d
        return sc.assemble_residual(residual)

    err = {eps: np.linalg.norm((residual_at(eps) - residual_at(-eps)) / (2 * eps) - exact)
           / np.linalg.norm(exact) for eps in (1e-2, 1e-3, FD_STEP)}
    w.x.array[:] = w0
    assert err[FD_STEP] < FD_RTOL, err
    assert 80.0 < err[1e-2] / err[1e-3] < 120.0, err


def test_jacobian_is_symmetric(tube_state):
    """The tangent of a potential is symmetric (a check on the assembled matrix, not on UFL)."""
    shell, w, w0, _, _, jacobian = tube_state
    w.x.array[:] = w0
    A = fem_petsc.assemble_matrix(jacobian)
    A.assemble()
    At = A.copy()
    At.transpose()
    At.axpy(-1.0, A)
    assert At.norm() <= 1e-12 * A.norm()
    A.destroy()
    At.destroy()
