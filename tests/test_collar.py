"""The collar bands (weakforms/collar.py), the study's area collar, C0 on the tube, and sweeps (issue #9)."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solvers.axisym_neck import Collar, NeckSetup, solve_radius, unpinched  # noqa: E402
from weakforms import collar as band  # noqa: E402

TOL = 1e-6


@pytest.mark.parametrize("side", band.SIDES)
@pytest.mark.parametrize("width, w", [(1.0, 0.25), (0.04, 0.05), (90.0, 125.7)])
def test_band_integrates_to_its_area(side, width, w):
    """Gauss–Legendre quadrature of φ against the closed form ½w[log cosh]; over the whole line = width.

    Tolerances: the quadrature of a smooth function on 20 000 panels is exact to round-off (1e-10
    relative); the closed form on ±60 w differs from the infinite integral by < e^-100.
    """
    lo, hi = -60 * w - 2 * width, 60 * w + 2 * width
    x, wt = np.polynomial.legendre.leggauss(4)
    edges = np.linspace(lo, hi, 20001)
    a, b = edges[:-1, None], edges[1:, None]
    xq = (0.5 * (a + b) + 0.5 * (b - a) * x).ravel()
    wq = (0.5 * (b - a) * wt).ravel()
    quad = float(np.sum(wq * band.band(xq, width, w, side)))
    closed = band.band_integral(lo, hi, width, w, side)
    assert quad == pytest.approx(closed, rel=1e-10)
    assert closed == pytest.approx(width, rel=1e-12)
    # a finite piece, and the slope against a central difference
    cut = np.linspace(lo, 0.3 * width, 20001)
    a, b = cut[:-1, None], cut[1:, None]
    xc = (0.5 * (a + b) + 0.5 * (b - a) * x).ravel()
    wc = (0.5 * (b - a) * wt).ravel()
    assert float(np.sum(wc * band.band(xc, width, w, side))) == pytest.approx(
        band.band_integral(lo, 0.3 * width, width, w, side), rel=1e-10)
    d = np.linspace(-3 * width, 3 * width, 7)
    h = 1e-6 * w
    fd = (band.band(d + h, width, w, side) - band.band(d - h, width, w, side)) / (2 * h)
    assert np.allclose(band.band_slope(d, width, w, side), fd, rtol=1e-6, atol=1e-8 / w)


def test_study_units():
    """g in α = a/2πR0²: w = 2πR0²/g nm²; α = 1 is 2πR0² nm²."""
    assert band.study_width(20.0, 20.0) == pytest.approx(2 * math.pi * 400 / 20)
    assert band.study_area(1.0, 20.0) == pytest.approx(2 * math.pi * 400)


def test_sharp_area_band_gives_the_arclength_load_on_the_tube():
    """A sharp band (0.25 nm, edges 0.02 nm) in arc length and one of the same area (2π r_c h at
    r_c = 12 nm) in the area coordinate, both centred at mid-tube (area fixed so that mid-tube stays
    at half the area): the total radial force per neck circumference agrees within 0.5 % (measured
    0.29 %: the two bands have the same area only at the collar radius, not across their width)."""
    h, w, rc = 0.25, 0.02, 12.0
    arc = NeckSetup(case="tube", tension="area", collar=Collar(position=50.0, measure="arclength",
                                                                height=h, edge_width=w))
    area = NeckSetup(case="tube", tension="area",
                     collar=Collar(position=2 * math.pi * 20 * 50, measure="area", height=2 * math.pi * rc * h,
                                   edge_width=2 * math.pi * rc * w))
    loads = []
    for setup in (arc, area):
        state = unpinched(setup, TOL)
        for r in (18.0, 16.0, 14.0, rc):
            state = solve_radius(setup, r, guess=state, tol=TOL)
        loads.append(state.radial_load)
    print(f"\nradial load at {rc} nm: arclength {loads[0]:.6f}, area {loads[1]:.6f} pN/nm")
    assert loads[1] == pytest.approx(loads[0], rel=5e-3)


@pytest.mark.parametrize("c0", [0.01, -0.02])
def test_spontaneous_curvature_on_the_unpinched_tube(c0):
    """Cylinder of radius R with W = (κ/2)(2H − C0)² + σ per area, H = 1/2R.  Energy per length
    E(R) = 2πR[(κ/2)(1/R − C0)² + σ]; dE/dR = 0 gives σ = (κ/2)(1/R² − C0²), i.e. the
    equilibrium radius R* = 1/√(2σ/κ + C0²), and the axial force F = E/L at R* (the end tension
    of the tube, ℋ = 0): F = 2πκ(1/R* − C0).  The clamped tube at R* must be that exact cylinder
    (r ≡ R*, F to 1e-8), and at the C0 = 0 radius of 20 nm it must not be."""
    kappa, sigma = 160.0, 0.2
    r_star = 1.0 / math.sqrt(2 * sigma / kappa + c0 * c0)
    force = 2 * math.pi * kappa * (1.0 / r_star - c0)
    setup = NeckSetup(case="tube", radius=r_star, spontaneous_curvature=c0, collar=Collar(position=50.0))
    ref = unpinched(setup, TOL)
    assert np.max(np.abs(ref.r - r_star)) < 1e-8 * r_star
    assert ref.axial_force == pytest.approx(force, rel=1e-8)
    assert np.allclose(ref.H, 0.5 / r_star, rtol=1e-8)
    off = unpinched(NeckSetup(case="tube", radius=20.0, spontaneous_curvature=c0, collar=Collar(position=50.0)), TOL)
    assert np.max(np.abs(off.r - 20.0)) > 1e-3


def test_sweep_config_gives_one_series_per_value(tmp_path):
    import json

    from constrict import cli

    out = tmp_path / "run"
    rc = cli.main(["run", "neck_tube", "--set", "collar.tube_position=[40, 50]", "--set", "continuation.points=10",
                   "--set", "continuation.radius_min=18", "--set", "output.fields=false", "--outdir", str(out), "-q"])
    assert rc == 0
    names = sorted(p.name for p in out.glob("series_*.csv"))
    assert names == ["series_tube@tube_position=40.csv", "series_tube@tube_position=50.csv"]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["cases"]) == {"tube@tube_position=40", "tube@tube_position=50"}
    assert (out / "figures" / "load_constriction.png").exists()


def test_sweep_items_are_validated_one_by_one():
    from constrict.config import ConfigError, load_config

    with pytest.raises(ConfigError, match=r"collar\.base_position\[1\] = -1\.0: must be in"):
        load_config("neck_base", ["collar.base_position=[6, -1]"])
    with pytest.raises(ConfigError, match="only one key"):
        load_config("neck_base", ["collar.height=[1, 2]"])
    assert load_config("neck_base").sweep() == ("collar.base_position", (6.0, 8.0, 10.0, 12.5))


def test_ufl_band_is_the_numpy_band_on_a_3d_surface():
    """The 3D model's collar density (band_ufl) is the axisymmetric one (band): on the P2
    cylinder of R = 20 nm, L = 40 nm, the band in the reference height z integrates to
    2πR·width (the closed form ∫φ dz = width, edges 20 nm from the band) and its values at
    the nodes equal numpy's band."""
    import math

    import numpy as np
    from dolfinx import fem
    from petsc4py import PETSc

    from constrict import compat
    from solvers.newton import assemble_scalar
    from shell_cases import cylinder_shell
    from weakforms.collar import band, band_ufl

    R, L, z_p, width, w = 20.0, 40.0, -20.0, 1.0, 0.25
    shell = cylinder_shell(R, L, h3d=1.0)
    const = lambda v: fem.Constant(shell.mesh, PETSc.ScalarType(v))  # noqa: E731
    phi = band_ufl(shell.X0[2] - const(z_p), const(width), const(w))
    integral = assemble_scalar(compat.form(phi * shell.ref.area_density * shell.dx, optimize=False))
    # tolerance: the quadrature (degree 6) of a band with 0.25 nm edges on 1 nm P2 elements,
    # measured −2.5e-5 relative (the P2 cylinder's own area is 2πRL to 1e-9)
    assert integral == pytest.approx(2.0 * math.pi * R * width, rel=1e-4)
    # pointwise: the UFL band interpolated at the P2 nodes equals the numpy band there
    V = compat.lagrange_space(shell.mesh, 2)
    f = fem.Function(V)
    z_nodes = fem.Function(V)
    z_nodes.interpolate(lambda x: -R * np.log(np.sqrt(x[0] ** 2 + x[1] ** 2)))  # the chart's z (rho_in = 1)
    expr_points = V.element.interpolation_points() if callable(getattr(V.element, "interpolation_points", None)) \
        else V.element.interpolation_points
    f.interpolate(fem.Expression(band_ufl(z_nodes - z_p, width, w), expr_points))
    np.testing.assert_allclose(f.x.array, band(z_nodes.x.array - z_p, width, w), rtol=0, atol=1e-12)


def test_ufl_band_has_finite_second_derivatives_far_from_the_band():
    """band_ufl's second derivative (what the Jacobian of the collar's energy holds) is finite and zero
    100 nm from a 0.25 nm tanh edge, and equals numpy's band'' next to it. Without the clipped arguments UFL's
    sech (2 cosh y / (cosh 2y + 1)) gave inf/inf = nan beyond 89 nm: the 3D tubule's collar at its tip, 90 nm
    above the flat edge (benchmarks/neck3d_tubule.md)."""
    import numpy as np
    import ufl
    from dolfinx import fem
    from dolfinx.mesh import create_unit_interval
    from mpi4py import MPI

    from constrict import compat
    from weakforms.collar import band, band_ufl

    width, w = 1.0, 0.25
    mesh = create_unit_interval(MPI.COMM_SELF, 4)
    V = compat.lagrange_space(mesh, 1)
    d = fem.Function(V)
    d.interpolate(lambda x: np.full(x.shape[1], 0.0))
    points = V.element.interpolation_points() if callable(getattr(V.element, "interpolation_points", None)) \
        else V.element.interpolation_points
    for distance in (-100.0, -95.0, 0.4, 100.0):
        d.x.array[:] = distance
        var = ufl.variable(d)
        second = ufl.diff(ufl.diff(band_ufl(var, width, w), var), var)
        f = fem.Function(V)
        f.interpolate(fem.Expression(second, points))
        h = 1e-4
        numeric = (band(distance + h, width, w) - 2 * band(distance, width, w) + band(distance - h, width, w)) / h ** 2
        assert np.all(np.isfinite(f.x.array)), distance
        np.testing.assert_allclose(f.x.array, numeric, rtol=1e-5, atol=1e-12)
