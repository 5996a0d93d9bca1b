"""The conformal chart of a revolved profile (solvers/remesh.py ``conformal_chart``), the chart every remesh
builds: nearly isotropic elements on the 3D surface, of the requested size, n elements around a narrow neck."""
import math

import numpy as np
import pytest
from mpi4py import MPI

from constrict import compat
from geometry import charts, surfaces
from solvers import remesh, shell3d


@pytest.fixture(scope="module")
def neck():
    """A neck of revolution: r(s) = 8 − 4 exp(−((s − 15)/4)²) nm, 0 ≤ s ≤ 30 nm, z by arc length."""
    s = np.linspace(0.0, 30.0, 601)
    r = 8.0 - 4.0 * np.exp(-(((s - 15.0) / 4.0) ** 2))
    slope = np.sqrt(1.0 - np.gradient(r, s) ** 2)
    z = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(s))])
    return surfaces.RevolvedProfile(s, r, z)


def test_conformal_chart_meshes_the_surface_at_the_requested_size(neck):
    import dolfinx.fem as fem

    around, size = 32, 2.0
    chart = remesh.conformal_chart(neck, 15.0, lambda q: np.full_like(q, size), around, MPI.COMM_SELF)
    V = compat.lagrange_space(chart.mesh, 2, (3,))
    X = fem.Function(V)
    X.interpolate(neck.embedding())
    P = X.x.array.reshape(-1, 3)
    quality = shell3d.cell_qualities(P, V)
    corners = P[compat.cell_dofs(V)[:len(quality), :3]]
    edges = np.linalg.norm(corners[:, [1, 2, 0]] - corners, axis=2)
    r_cell = np.hypot(corners[..., 0], corners[..., 1]).mean(axis=1)
    wanted = np.minimum(size, 2.0 * math.pi * r_cell / around)      # h(s) = min(size, 2πr/n)
    ratio = edges.mean(axis=1) / wanted
    # measured: q ≥ 0.738 (mean 0.974); mean edge / h 0.960, largest edge / h 1.31
    assert quality.min() > 0.7
    assert 0.9 < ratio.mean() < 1.05
    assert (edges.max(axis=1) / wanted).max() < 1.4
    # the collar ring at the neck (r = 4 nm) is a chain of mesh edges, n of them (2π·4/32 < 2 nm)
    assert abs(len(chart.facet_tags.find(charts.RING)) - around) <= 2
