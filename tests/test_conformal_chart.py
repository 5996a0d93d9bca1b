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


def _turn_mismatch(chart, sectors: int) -> float:
    """Largest distance from a chart node turned by 2π/sectors to its nearest node (0: the mesh is its own
    turn by one sector)."""
    from scipy.spatial import cKDTree

    x = chart.mesh.geometry.x[:, :2]
    c, s = math.cos(2 * math.pi / sectors), math.sin(2 * math.pi / sectors)
    return float(cKDTree(x).query(x @ np.array([[c, s], [-s, c]]))[0].max())


def test_conformal_chart_keeps_the_first_meshs_symmetry(neck):
    """conformal_chart(symmetry = 8), the chart a remesh of an 8-fold symmetric run builds: the mesh is its
    own turn by 2π/8 (measured 7e-14 in the chart, 7.1 without symmetry), so a round state stays round across the remesh; with
    symmetry = 0 it is not (the check can fail)."""
    def size(q):
        return np.full_like(q, 2.0)

    symmetric = remesh.conformal_chart(neck, 15.0, size, 32, MPI.COMM_SELF, symmetry=8)
    assert _turn_mismatch(symmetric, 8) < 1e-10
    assert len(symmetric.facet_tags.find(charts.RING)) % 8 == 0
    assert _turn_mismatch(remesh.conformal_chart(neck, 15.0, size, 32, MPI.COMM_SELF), 8) > 1e-3


@pytest.mark.parametrize("rotation", [0.0, 0.3])
def test_symmetric_chart_is_its_own_turn_by_one_sector(rotation):
    """ring_annulus_chart(symmetry = 8): turning the mesh's nodes by 2π/8 about the origin gives the same
    nodes (to round-off; measured 8e-15), the edges are tagged as without symmetry (all INNER and OUTER
    facets on their circles, the ring's facets on the ring), and a ring facet count divisible by 8; the
    mesh gmsh makes of the whole annulus is not symmetric (the check can fail)."""
    def size(rho):
        return 0.15 * max(1.0, rho) ** 0.5

    comm = MPI.COMM_SELF
    chart = charts.ring_annulus_chart(1.0, 8.0, size, rings=[3.0], comm=comm, rotation=rotation, symmetry=8)
    assert _turn_mismatch(chart, 8) < 1e-12
    from dolfinx import fem

    V = compat.lagrange_space(chart.mesh, 1)
    x = V.tabulate_dof_coordinates()[:, :2]
    chart.mesh.topology.create_connectivity(1, 2)
    for value, radius in ((charts.INNER, 1.0), (charts.OUTER, 8.0), (charts.RING, 3.0)):
        facets = compat.tag_indices(chart.facet_tags, value)
        assert len(facets) > 0 and len(facets) % 8 == 0
        vertices = fem.locate_dofs_topological(V, 1, facets)
        assert np.allclose(np.hypot(x[vertices, 0], x[vertices, 1]), radius, atol=1e-9)
    whole = charts.ring_annulus_chart(1.0, 8.0, size, rings=[3.0], comm=comm)
    assert _turn_mismatch(whole, 8) > 1e-3


def _mirror_mismatch(chart, angle: float):
    """(largest distance from a node's mirror image about the line at ``angle`` to its nearest node, the
    share of the cells whose mirrored vertex set is a cell)."""
    from scipy.spatial import cKDTree

    x = chart.mesh.geometry.x[:, :2]
    distance, image = cKDTree(x).query(x @ charts.reflection(angle)[:2, :2].T)
    cells = chart.mesh.geometry.dofmap
    cells = np.asarray(getattr(cells, "array", cells)).reshape(chart.mesh.topology.index_map(2).size_local, -1)
    known = {tuple(sorted(c)) for c in cells}
    return float(distance.max()), float(np.mean([tuple(sorted(image[c])) in known for c in cells]))


@pytest.mark.parametrize("rotation", [0.0, 0.3])
def test_mirrored_chart_is_its_own_mirror_image_about_each_mirror_line(rotation, neck):
    """ring_annulus_chart(symmetry = 8, mirror = True): about each of the 8 lines at rotation + kπ/8 the
    mesh is its own mirror image, nodes onto nodes (measured 8e-15) and cells onto cells, and still its
    own turn by one sector; about the line halfway between two mirrors it is not (the check can fail).
    conformal_chart (a remesh's chart) keeps the mirrors, at the rotation given."""
    def size(rho):
        return 0.15 * max(1.0, rho) ** 0.5

    chart = charts.ring_annulus_chart(1.0, 8.0, size, rings=[3.0], comm=MPI.COMM_SELF, rotation=rotation,
                                      symmetry=8, mirror=True)
    angles = chart.mirror_angles()
    assert np.allclose(angles, rotation + np.arange(8) * np.pi / 8)
    for angle in angles:
        distance, cells = _mirror_mismatch(chart, angle)
        assert distance < 1e-12 and cells == 1.0
    assert _turn_mismatch(chart, 8) < 1e-12
    distance, cells = _mirror_mismatch(chart, rotation + np.pi / 16)
    assert distance > 1e-3 and cells < 0.95
    assert charts.ring_annulus_chart(1.0, 8.0, size, symmetry=8, comm=MPI.COMM_SELF).mirror_angles() == ()
    remeshed = remesh.conformal_chart(neck, 15.0, lambda q: np.full_like(q, 2.0), 32, MPI.COMM_SELF, symmetry=8,
                                      mirror=True, rotation=rotation)
    assert np.allclose(remeshed.mirror_angles(), angles)
    for angle in remeshed.mirror_angles()[:2]:
        assert _mirror_mismatch(remeshed, angle)[0] < 1e-10
    with pytest.raises(ValueError, match="mirror"):
        charts.ring_annulus_chart(1.0, 8.0, size, mirror=True, comm=MPI.COMM_SELF)
