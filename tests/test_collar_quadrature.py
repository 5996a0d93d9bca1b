"""The collar band's quadrature (solvers/shell3d.py ``collar_measure``): ∫φ dA on a P2 cylinder at the
config's collar degree, wherever the band sits against the elements.

The band φ(z − z_c) of height h = 1 nm has tanh edges of width 0.25 nm, narrower than the 1 nm
elements under it, so the degree of the elastic terms (6) misses its integral by up to 6e-4 here
(5e-3 on the quick ALE neck at a collar radius of 10 nm, where it biased the line load:
benchmarks/ale3d.md, "Collar quadrature"). On a cylinder of radius R the exact value is 2πR h
(the tails beyond the tube's ends are below 1e-30). Measured at the default degree 12: at most
5.7e-6 over the band positions below; the bound is 2e-5. Degree 6 is checked to miss it (> 1e-4),
so the test can tell the two apart.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

R, LENGTH, RING = 20.0, 20.0, 10.0
SHIFTS = (0.0, 0.13, 0.25, 0.37, 0.5, 0.77)       # band centre − ring height (nm)


@pytest.fixture(scope="module")
def cylinder():
    from mpi4py import MPI
    import dolfinx.fem as fem
    from constrict import compat
    from geometry import charts, surfaces
    from weakforms import helfrich as hf

    profile = surfaces.RevolvedProfile.cylinder(R, LENGTH)

    def size(s):          # 1 nm within 3 nm of the ring, as the quick 3D tube, growing to 4 nm
        return np.minimum(4.0, 1.0 + 0.5 * np.maximum(np.abs(np.asarray(s) - RING) - 3.0, 0.0))
    chart = charts.ring_annulus_chart(1.0, profile.outer_chart_radius, profile.chart_size(size),
                                      rings=[float(profile.chart_radius(RING))], comm=MPI.COMM_SELF)
    X = fem.Function(compat.lagrange_space(chart.mesh, 2, (3,)))
    X.interpolate(profile.embedding())
    return chart.mesh, X, hf.kinematics(X)


def band_errors(cylinder, degree: int) -> list[float]:
    """∫φ dA / (2πR h) − 1 for each band position of SHIFTS, at quadrature ``degree``."""
    from constrict import compat
    from solvers.ale3d import SpatialCollar
    from solvers.newton import assemble_scalar
    from solvers.shell3d import collar_measure

    mesh, X, kin = cylinder
    errors = []
    for shift in SHIFTS:
        band = SpatialCollar(mesh, RING + shift, 1.0, 0.25)
        integral = assemble_scalar(compat.form(band.density(X) * kin.area_density * collar_measure(mesh, degree)))
        errors.append(integral / (2.0 * math.pi * R * 1.0) - 1.0)
    return errors


def test_the_collar_degree_integrates_the_band_wherever_it_sits(cylinder):
    from constrict.config import load_config

    degree = load_config("neck3d_tube_quick").fem.collar_quadrature_degree
    errors = band_errors(cylinder, degree)
    assert max(abs(e) for e in errors) < 2e-5, (degree, errors)


def test_the_elastic_degree_does_not(cylinder):
    errors = band_errors(cylinder, 6)
    assert max(abs(e) for e in errors) > 1e-4, errors
