"""Mirror images of a state on a mirrored chart mesh (``fem.mesh_mirror``), and a saddle's seed aligned with one.

A chart mesh built with ``mirror`` (:func:`geometry.charts.ring_annulus_chart`) has the dihedral symmetry
D_N: besides its N rotations, N lines through the origin at the azimuths β_k = rotation + kπ/N
(:meth:`geometry.charts.Chart.mirror_angles`) about which the mesh is its own mirror image, node onto
node. The reflection R_β about the vertical plane through such a line maps a state u onto

    (P_β u)(X) = R_β u(R_β X),        R_β = [[cos 2β, sin 2β, 0], [sin 2β, −cos 2β, 0], [0, 0, 1]],

nodal values onto nodal values (a scalar field as f(R_β X)). The discrete problem commutes with P_β where
the collar, the boundary conditions and the reference are axisymmetric: a state with P_β u = u has a
symmetric residual and a symmetric Newton update, so the turn of a buckled neck about the axis, which is
antisymmetric about every mirror (the soft mode that derails Newton on the buckled branch:
benchmarks/ale3d.md, "The turn held"), takes no part in its solves. By equivariant branching (Golubitsky,
Stewart and Schaeffer, *Singularities and Groups in Bifurcation Theory* II, Springer 1988, ch. XIII) the
branches that leave a D_N-symmetric state through a mode pair n are, on such a mesh, those whose states
keep a mirror; a saddle left along a mode made symmetric about one of the state's own mirrors
(:func:`aligned_seed`) follows such a branch.
"""
from __future__ import annotations

import logging

import numpy as np
from mpi4py import MPI

from geometry.charts import reflection

log = logging.getLogger(__name__)

__all__ = ["MeshMirrors", "mesh_mirrors", "aligned_seed"]

#: relative antisymmetric part below which a state counts as symmetric about a mirror (roundoff is ~1e-14)
SYMMETRIC = 1e-8


class _NodalPart:
    """One nodal field of the unknowns (the displacement, or a scalar such as the tension multiplier): its
    W indices of the owned nodes, their global node numbers, and per mirror the global node each node's
    image is (every process holds the global tables). Collective."""

    def __init__(self, space, w_indices: np.ndarray, components: int, angles, comm):
        index_map = space.dofmap.index_map
        owned = index_map.size_local
        self.components = components
        self.w_indices = np.asarray(w_indices[: owned * components])
        self.owned_global = np.asarray(index_map.local_to_global(np.arange(owned, dtype=np.int32)), dtype=np.int64)
        self.size = index_map.size_global
        xy = np.zeros((self.size, 2))
        for numbers, points in comm.allgather((self.owned_global, space.tabulate_dof_coordinates()[:owned, :2])):
            xy[numbers] = points
        from scipy.spatial import cKDTree

        tree = cKDTree(xy)
        scale = float(np.max(np.abs(xy))) if self.size else 1.0
        self.images = []
        for angle in angles:
            distance, source = tree.query(xy @ reflection(angle)[:2, :2].T)
            if distance.size and distance.max() > 1e-9 * scale:
                raise RuntimeError(f"the chart mesh is not its own mirror image about the line at "
                                   f"{np.degrees(angle):.4f}° (a node {distance.max():.2e} from any node)")
            self.images.append(source)

    def gather(self, values: np.ndarray, comm) -> np.ndarray:
        """The field's global nodal array (nodes × components) from the owned entries of ``values``."""
        full = np.zeros((self.size, self.components))
        local = values[self.w_indices].reshape(-1, self.components)
        for numbers, block in comm.allgather((self.owned_global, local)):
            full[numbers] = block
        return full

    def reflect(self, full: np.ndarray, k: int, angle: float) -> np.ndarray:
        """P_β of a global nodal array, returned for the owned nodes (owned nodes × components)."""
        source = full[self.images[k][self.owned_global]]
        return source @ reflection(angle).T if self.components == 3 else source


class MeshMirrors:
    """P_β (module docstring) for every mirror line of ``model``'s chart mesh, on arrays of the unknowns'
    owned entries (a PETSc Vec's ``array_r``, or ``model.w.x.array[:owned]``): the displacement, and the
    tension multiplier field where the unknowns hold one. Collective."""

    def __init__(self, model):
        self.model = model
        self.comm = model.comm
        self.angles = tuple(model.chart.mirror_angles())
        if not self.angles:
            raise ValueError("the model's chart mesh has no mirror lines (fem.mesh_mirror)")
        self.parts = [_NodalPart(model.V_u, model.map_u, 3, self.angles, self.comm)]
        if model.W is not model.V_u and getattr(model, "map_l", None) is not None:
            self.parts.append(_NodalPart(model.V_l, model.map_l, 1, self.angles, self.comm))

    def reflected(self, values: np.ndarray, k: int) -> np.ndarray:
        """P_β_k of ``values`` (owned entries of the unknowns; entries of no nodal part are copied)."""
        out = np.array(values, dtype=float, copy=True)
        for part in self.parts:
            full = part.gather(values, self.comm)
            out[part.w_indices] = part.reflect(full, k, self.angles[k]).ravel()
        return out

    def norm(self, values: np.ndarray) -> float:
        """‖v‖ over the nodal parts (all processes)."""
        local = sum(float(np.sum(values[part.w_indices] ** 2)) for part in self.parts)
        return float(np.sqrt(self.comm.allreduce(local, op=MPI.SUM)))

    def asymmetry(self, values: np.ndarray) -> np.ndarray:
        """Per mirror, ‖v − P_β v‖ / (2‖v‖): 0 for a field symmetric about β, 1 for an antisymmetric one."""
        norm = self.norm(values)
        if norm == 0.0:
            return np.zeros(len(self.angles))
        return np.array([self.norm(values - self.reflected(values, k)) / (2.0 * norm)
                         for k in range(len(self.angles))])


def mesh_mirrors(model) -> MeshMirrors | None:
    """The :class:`MeshMirrors` of ``model``'s chart, or None where the chart has no mirror lines."""
    chart = getattr(model, "chart", None)
    if chart is None or not getattr(chart, "mirror_angles", lambda: ())():
        return None
    return MeshMirrors(model)


def aligned_seed(model, mode: np.ndarray, least_share: float = 0.5):
    """A saddle's seed ``mode`` (owned entries of the unknowns) made symmetric about one of the mesh mirrors
    about which the current state is symmetric (its relative antisymmetric part below ``SYMMETRIC``): of
    those, the mirror β whose symmetric part ½(v + P_β v) holds the largest share of ‖v‖ (of mirrors whose
    shares agree to 1e-9, the first: the same choice on every platform). Returns (seed,
    β in rad or None, share): the mode itself and None where the chart has no mirrors, the state is
    symmetric about none, or no share reaches ``least_share`` (a mode antisymmetric about the state's
    mirrors: its branch breaks them). Collective."""
    mirrors = mesh_mirrors(model)
    if mirrors is None:
        return mode, None, 0.0
    owned = mode.size
    state = model.w.x.array[:owned]
    candidates = [k for k, a in enumerate(mirrors.asymmetry(state)) if a < SYMMETRIC]
    if not candidates:
        log.info("seed: the state is symmetric about none of the mesh's mirrors; the mode is seeded as it is")
        return mode, None, 0.0
    norm = mirrors.norm(mode)
    best, best_share, best_seed = None, 0.0, None
    for k in candidates:
        symmetric = 0.5 * (mode + mirrors.reflected(mode, k))
        share = mirrors.norm(symmetric) / norm if norm > 0.0 else 0.0
        # a tie (an n = 2 mode's parts about β and β + 90° are one field) goes to the first mirror, on every platform
        if share > best_share * (1.0 + 1e-9):
            best, best_share, best_seed = k, share, symmetric
    if best is None or best_share < least_share:
        log.info("seed: the mode's part symmetric about the state's mirrors is %.3f of it (< %.2f); seeded as it is",
                 best_share, least_share)
        return mode, None, best_share
    angle = mirrors.angles[best]
    log.info("seed: the mode made symmetric about the mesh mirror at %.3f° (%.4f of it; the state is symmetric "
             "about %d mirrors)", np.degrees(angle), best_share, len(candidates))
    return best_seed, angle, best_share
