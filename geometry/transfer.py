"""Evaluate a P2 field of one chart mesh at any points of the chart: the transfer of a state to a new mesh.

A remeshed 3D shell (:mod:`solvers.remesh`) starts from the old surface X(ξ) = X0(ξ) + u(ξ), a [P2]³
field on the old chart, evaluated at the new mesh's nodes. The new mesh is distributed differently from
the old one, so the old field is gathered, cell by cell, on every process (a chart of 10⁴–10⁵ triangles:
a few MB) and evaluated with numpy: the chart's triangles are straight (gmsh order 1), so on the cell
with barycentric coordinates (l₀, l₁, l₂) at a point the P2 Lagrange basis is

    vertex i: lᵢ(2lᵢ − 1),   edge node on (j, k): 4 lⱼ lₖ,

with basix's numbering of the edge nodes (3, 4, 5 on the edges (1, 2), (0, 2), (0, 1)). The evaluation
is exact for the discrete field: a point's value is the one the finite-element function takes there.
"""
from __future__ import annotations

import numpy as np

from constrict import compat

__all__ = ["ChartField", "ChartEdge"]

#: basix's P2 triangle: edge node 3 + e sits on the edge of the vertices _EDGES[e]
_EDGES = ((1, 2), (0, 2), (0, 1))


class ChartField:
    """A (vector) Lagrange P2 field on a planar chart, on every process, evaluable at chart points.

    Parameters
    ----------
    V : the P2 space (blocked, block size b) of the field, on a chart mesh (gdim 2, straight triangles).
    values : the field's dofs on this process (owned and ghosts), length b × (local nodes); e.g.
        ``X0.x.array + u.x.array``.
    comm : the mesh's communicator (collective: every process gathers every owned cell).
    candidates : how many cells (nearest centroids) are tried per point.
    """

    def __init__(self, V, values: np.ndarray, comm, candidates: int = 12):
        from scipy.spatial import cKDTree

        bs = V.dofmap.index_map_bs
        n_cells = V.mesh.topology.index_map(V.mesh.topology.dim).size_local
        dofs = compat.cell_dofs(V)[:n_cells]
        if dofs.shape[1] != 6:
            raise ValueError(f"ChartField needs a P2 triangle space (6 nodes per cell), got {dofs.shape[1]}")
        xy = V.tabulate_dof_coordinates()[:, :2]
        cell_xy = xy[dofs]                                            # (cells, 6, 2)
        cell_values = np.asarray(values, float).reshape(-1, bs)[dofs]  # (cells, 6, b)
        self.cell_xy = np.concatenate(comm.allgather(cell_xy))
        self.cell_values = np.concatenate(comm.allgather(cell_values))
        corners = self.cell_xy[:, :3]
        for e, (j, k) in enumerate(_EDGES):
            mid = 0.5 * (corners[:, j] + corners[:, k])
            if not np.allclose(self.cell_xy[:, 3 + e], mid, rtol=0.0, atol=1e-9 * np.abs(corners).max()):
                raise ValueError("the chart's P2 nodes are not basix's straight-edge layout")
        # barycentric coordinates: l = T⁻¹ (p − c₀) for (l₁, l₂), l₀ = 1 − l₁ − l₂
        T = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)  # (cells, 2, 2)
        self._inverse = np.linalg.inv(T)
        self._origin = corners[:, 0]
        self._tree = cKDTree(corners.mean(axis=1))
        self._candidates = min(int(candidates), len(corners))
        self.block_size = bs

    def barycentric(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cell, (l₀, l₁, l₂)) for each chart point (N, 2): the candidate cell whose smallest barycentric
        coordinate is largest, i.e. the cell containing the point. A point outside the chart's polygon
        (a point of the exact circle between two boundary vertices lies h²/8ρ outside) is projected onto
        the nearest cell's edge (negative coordinates set to 0, the rest rescaled): its value is then a
        point of the field's own boundary curve, so a clamped edge is carried over as it was."""
        points = np.asarray(points, float)[:, :2]
        _, near = self._tree.query(points, k=self._candidates)
        near = near.reshape(len(points), -1)
        d = points[:, None, :] - self._origin[near]                       # (N, k, 2)
        l12 = np.einsum("nkij,nkj->nki", self._inverse[near], d)
        lam = np.concatenate([1.0 - l12.sum(axis=2, keepdims=True), l12], axis=2)  # (N, k, 3)
        best = np.argmax(lam.min(axis=2), axis=1)
        rows = np.arange(len(points))
        lam = lam[rows, best]
        outside = lam.min(axis=1) < 0.0
        if np.any(outside):
            clipped = np.clip(lam[outside], 0.0, None)
            lam[outside] = clipped / clipped.sum(axis=1, keepdims=True)
        return near[rows, best], lam

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """The field at chart points (N, ≥2): (N, b)."""
        cells, lam = self.barycentric(points)
        basis = np.empty((len(cells), 6))
        basis[:, :3] = lam * (2.0 * lam - 1.0)
        for e, (j, k) in enumerate(_EDGES):
            basis[:, 3 + e] = 4.0 * lam[:, j] * lam[:, k]
        return np.einsum("nd,ndb->nb", basis, self.cell_values[cells])


class ChartEdge:
    """A closed boundary edge of a chart (the annulus's INNER or OUTER edge), on every process: the polygon
    of its P2 nodes, which lie on gmsh's straight chords.

    Why: a remesh (:mod:`solvers.remesh`) maps the new chart's boundary nodes along their radial line to
    the old chart's boundary *circle*. Between two boundary vertices the circle leaves the old chords by up
    to h²/8ρ: at the inner edge (a hole) into the old boundary cells, where the old surface has already
    left the clamped edge along the meridian (measured on the CI tube with ``fem.exact_edges``: the remeshed
    top edge at z = 39.850–40 nm, 12.52 nm² short). :meth:`onto` puts such points on the polygon instead,
    where :class:`ChartField` gives the old field's own boundary curve.

    Parameters
    ----------
    V : the chart's P2 space; facet_tags, tag : the chart's facet tags and the edge's tag; comm : the
        mesh's communicator (collective: every process gathers the edge's nodes).
    """

    def __init__(self, V, facet_tags, tag: int, comm):
        from dolfinx import fem

        fdim = V.mesh.topology.dim - 1
        nodes = np.asarray(fem.locate_dofs_topological(V, fdim, compat.tag_indices(facet_tags, tag)))
        xy = np.concatenate(comm.allgather(V.tabulate_dof_coordinates()[nodes, :2]))
        if len(xy) < 3:
            raise ValueError(f"the chart edge tagged {tag} has {len(xy)} nodes; a closed edge needs at least 3")
        angle = _angle(xy)
        # ghosted nodes come from several processes: one node per angle
        angle, first = np.unique(np.round(angle, 12), return_index=True)
        self.angle = angle
        self.points = xy[first]

    def onto(self, points: np.ndarray) -> np.ndarray:
        """``points`` (N, 2) moved along their ray from the origin onto the polygon (N, 2)."""
        points = np.asarray(points, float)[:, :2]
        phi = _angle(points)
        n = len(self.angle)
        right = np.searchsorted(self.angle, phi) % n                # first node at a larger angle (wrapping)
        left = (right - 1) % n
        a, b = self.points[left], self.points[right]
        direction = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        chord = b - a
        # ρ d = a + s (b − a)  ⇒  ρ = (a × chord)/(d × chord)
        rho = (a[:, 0] * chord[:, 1] - a[:, 1] * chord[:, 0]) / (direction[:, 0] * chord[:, 1]
                                                                  - direction[:, 1] * chord[:, 0])
        return rho[:, None] * direction


def _angle(xy: np.ndarray) -> np.ndarray:
    """The polar angle of chart points (N, 2) in [−π, π): one value for the points on the negative x axis."""
    angle = np.arctan2(xy[:, 1], xy[:, 0])
    return np.where(angle >= np.pi, angle - 2.0 * np.pi, angle)
