"""The one field writer: every surface the project writes leaves through meshio.

A run writes one time series per surface (the 3D membrane, or one revolved
axisymmetric surface per case), in the format of ``output.format``:

``"xdmf"`` (default)
    ``<name>.xdmf`` + ``<name>.h5``: one file pair for the whole run, time =
    the load (or the constriction). The topology is written once; each step
    has its own geometry (the deformed surface, so ParaView shows the shape
    without a warp filter) and its point and cell fields. Built on meshio's
    ``xdmf.TimeSeriesWriter`` (geometry, topology, fields, HDF5 layout); the XML
    is rewritten and the HDF5 file flushed after every step, so the series
    stays readable when a run is interrupted.
``"vtu"``
    ``<name>_NNNNN.vtu`` per step (``meshio.write``) and a ``<name>.pvd``
    collection (a four-line XML index that meshio does not write) so ParaView
    plays the series.

Every step carries the point field ``displacement_nm`` (current −
reference surface), so a reader that takes one geometry for all steps
(``meshio.xdmf.TimeSeriesReader`` takes step 0's) still recovers each shape
(:func:`read_series` does).

Surfaces are :class:`Surface` objects: points (N, 3) in nm, one cell block
(``"triangle6"``: quadratic triangles, meshio/VTK node order; or ``"quad"``)
and named fields whose names carry their units. Only MPI rank 0 writes:
:func:`gather_p2_surface` collects a distributed dolfinx P2 surface there.
"""
from __future__ import annotations

import logging
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping
from xml.sax.saxutils import quoteattr

import numpy as np

__all__ = ["Surface", "SurfaceSeries", "FORMATS", "gather_p2_surface", "revolved_surface",
           "read_series", "series_path", "DOLFINX_TO_MESHIO_P2"]

log = logging.getLogger(__name__)

FORMATS = ("xdmf", "vtu")

#: dolfinx/basix P2 triangle: vertices 0, 1, 2; edge nodes 3 (v1–v2), 4 (v0–v2), 5 (v0–v1).
#: meshio's ``triangle6`` (= VTK's quadratic triangle): vertices, then edges (0,1), (1,2), (2,0).
DOLFINX_TO_MESHIO_P2 = np.array([0, 1, 2, 5, 3, 4])


@dataclass
class Surface:
    """A surface mesh with fields.

    points : (N, 3) float, nm.
    cell_type : meshio cell type (``"triangle6"`` or ``"quad"``).
    cells : (M, nodes per cell) int, meshio node order.
    point_data, cell_data : name → (N,) / (N, 3) and (M,) / (M, 3) arrays.
    """

    points: np.ndarray
    cell_type: str
    cells: np.ndarray
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        self.points = np.ascontiguousarray(self.points, dtype=np.float64).reshape(-1, 3)
        self.cells = np.ascontiguousarray(self.cells, dtype=np.int64)
        self.point_data = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in self.point_data.items()}
        self.cell_data = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in self.cell_data.items()}
        for name, values in self.point_data.items():
            if values.shape[0] != self.points.shape[0]:
                raise ValueError(f"point field {name}: {values.shape[0]} values for {self.points.shape[0]} points")
        for name, values in self.cell_data.items():
            if values.shape[0] != self.cells.shape[0]:
                raise ValueError(f"cell field {name}: {values.shape[0]} values for {self.cells.shape[0]} cells")


def series_path(directory: Path, name: str, fmt: str) -> Path:
    """The file a ParaView user opens: ``<name>.xdmf`` or ``<name>.pvd``."""
    return Path(directory) / f"{name}.{'xdmf' if fmt == 'xdmf' else 'pvd'}"


class SurfaceSeries:
    """A time series of one surface with fixed topology, written step by step (rank 0 only).

    ``SurfaceSeries(directory, name, fmt, reference)``: ``reference`` is the
    :class:`Surface` the displacement is measured from (its points form the
    XDMF mesh grid). :meth:`write` appends a step; :meth:`close` ends the
    series (the files are complete after every step anyway).
    """

    def __init__(self, directory: Path, name: str, fmt: str, reference: Surface):
        if fmt not in FORMATS:
            raise ValueError(f"unknown field format {fmt!r}; allowed: {', '.join(FORMATS)}")
        self.directory = Path(directory)
        self.name = name
        self.fmt = fmt
        self.reference = reference
        self.steps: list[tuple[float, str]] = []
        self._xdmf = None
        if fmt == "xdmf":
            self._xdmf = _XdmfSeries(self.directory / f"{name}.xdmf")

    @property
    def path(self) -> Path:
        return series_path(self.directory, self.name, self.fmt)

    def write(self, time: float, surface: Surface) -> None:
        """Append ``surface`` at ``time``; ``displacement_nm`` is added from the reference."""
        if surface.cells.shape != self.reference.cells.shape:
            raise ValueError(f"{self.name}: the topology changed ({surface.cells.shape} cells, "
                             f"reference {self.reference.cells.shape})")
        point_data = dict(surface.point_data)
        point_data.setdefault("displacement_nm", surface.points - self.reference.points)
        step = Surface(surface.points, surface.cell_type, surface.cells, point_data, surface.cell_data)
        if self._xdmf is not None:
            self._xdmf.write(float(time), step)
            self.steps.append((float(time), self._xdmf.path.name))
            return
        import meshio

        file_name = f"{self.name}_{len(self.steps):05d}.vtu"
        meshio.write(self.directory / file_name, _meshio_mesh(step), file_format="vtu")
        self.steps.append((float(time), file_name))
        _write_pvd(self.path, self.steps)

    def close(self) -> None:
        if self._xdmf is not None:
            self._xdmf.close()
            self._xdmf = None


def _meshio_mesh(surface: Surface):
    import meshio

    return meshio.Mesh(surface.points, [(surface.cell_type, surface.cells)],
                       point_data=surface.point_data,
                       cell_data={k: [v] for k, v in surface.cell_data.items()})


def _write_pvd(path: Path, steps: list[tuple[float, str]]) -> None:
    """ParaView's collection index of the .vtu steps (times strictly increasing, else the step index)."""
    times = [t for t, _ in steps]
    if any(b <= a for a, b in zip(times, times[1:])):
        times = [float(i) for i in range(len(steps))]
    entries = "".join(f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(name)}/>\n'
                      for t, (_, name) in zip(times, steps))
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
            f"{entries}  </Collection>\n</VTKFile>\n")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class _XdmfSeries:
    """meshio's XDMF TimeSeriesWriter with a geometry per step, HDF5 beside the .xdmf, kept valid.

    One temporal collection and no separate mesh grid (ParaView would show it
    as a second, static block): step 0 holds the topology, later steps include
    it by an XPointer; every step has its own geometry.
    """

    def __init__(self, path: Path):
        from meshio.xdmf.time_series import TimeSeriesWriter

        class _Writer(TimeSeriesWriter):
            def __enter__(self):  # HDF5 next to the .xdmf (meshio opens "<stem>.h5" in the cwd)
                import h5py

                self.h5_filename = str(self.filename.with_suffix(".h5"))
                self.h5_file = h5py.File(self.h5_filename, "w")
                return self

        self.path = Path(path)
        self._writer = _Writer(self.path)
        self._writer.__enter__()
        self._save()

    def write(self, time: float, surface: Surface) -> None:
        w = self._writer
        first = len(w.collection) == 0
        grid = ET.SubElement(w.collection, "Grid", Name=f"step_{len(w.collection)}", GridType="Uniform")
        if first:
            w.cells([(surface.cell_type, surface.cells)], grid)
        else:
            pointer = (f'xpointer(//Grid[@Name="{w.collection.get("Name")}"]/Grid[1]'
                       "/*[self::Topology])")
            ET.SubElement(grid, "{http://www.w3.org/2003/XInclude}include", xpointer=pointer)
        ET.SubElement(grid, "Time", Value=repr(float(time)))
        w.points(grid, surface.points)
        if surface.point_data:
            w.point_data(surface.point_data, grid)
        if surface.cell_data:
            w.cell_data({k: [v] for k, v in surface.cell_data.items()}, grid)
        self._save()

    def _save(self) -> None:
        from meshio._common import write_xml

        self._writer.h5_file.flush()
        tmp = self.path.with_name(self.path.name + ".tmp")
        write_xml(tmp, self._writer.xdmf_file)
        os.replace(tmp, self.path)

    def close(self) -> None:
        self._save()
        self._writer.h5_file.close()


def read_series(path: Path) -> Iterator[tuple[float, Surface]]:
    """(time, surface) of every step of a series written by :class:`SurfaceSeries` (.xdmf or .pvd)."""
    import meshio

    path = Path(path)
    if path.suffix == ".xdmf":
        with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
            # meshio takes step 0's geometry for all steps: shift it by the displacement
            points, blocks = reader.read_points_cells()
            block = blocks[0]
            start = None
            for k in range(reader.num_steps):
                t, point_data, cell_data = reader.read_data(k)
                displacement = point_data.get("displacement_nm", 0.0)
                start = displacement if start is None else start
                current = points + (displacement - start)
                yield t, Surface(current, block.type, block.data, point_data,
                                 {name: values[0] for name, values in cell_data.items()})
        return
    root = ET.parse(path).getroot()
    for dataset in root.iter("DataSet"):
        mesh = meshio.read(path.parent / dataset.get("file"))
        block = mesh.cells[0]
        yield float(dataset.get("timestep")), Surface(
            mesh.points, block.type, block.data, dict(mesh.point_data),
            {name: values[0] for name, values in mesh.cell_data.items()})


# ---------------------------------------------------------------------------
# building surfaces
# ---------------------------------------------------------------------------
def gather_p2_surface(V, positions: np.ndarray, node_fields: Mapping[str, np.ndarray],
                      cell_fields: Mapping[str, np.ndarray]) -> Surface | None:
    """Collect a distributed P2 surface on rank 0 (``None`` on the other ranks).

    V : the [P2]³ function space (blocked, one node per 3 dofs) whose nodes
        carry ``positions`` (local nodes × 3, owned and ghost).
    node_fields : name → values at V's local nodes, (n_local,) or (n_local, 3).
    cell_fields : name → values on the local cells (owned first, as dolfinx orders them).
    Points are numbered by V's global node index, so the surface is the same
    whatever the number of processes (up to that numbering).
    """
    from constrict import compat

    mesh = V.mesh
    comm = mesh.comm
    imap = V.dofmap.index_map
    n_owned = imap.size_local
    n_local = n_owned + imap.num_ghosts
    to_global = np.asarray(imap.local_to_global(np.arange(n_local, dtype=np.int32)), dtype=np.int64)
    n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
    cells = to_global[compat.cell_dofs(V)[:n_cells]][:, DOLFINX_TO_MESHIO_P2]
    owned = {"__points": np.asarray(positions).reshape(n_local, 3)[:n_owned]}
    owned.update({k: np.asarray(v)[:n_owned] for k, v in node_fields.items()})
    local = (to_global[:n_owned], owned, cells, {k: np.asarray(v)[:n_cells] for k, v in cell_fields.items()})
    parts = comm.gather(local, root=0) if comm.size > 1 else [local]
    if comm.rank != 0:
        return None
    n_global = imap.size_global
    nodes = {}
    for name in owned:
        shape = (n_global,) + np.asarray(owned[name]).shape[1:]
        values = np.empty(shape)
        for index, data, _, _ in parts:
            values[index] = data[name]
        nodes[name] = values
    all_cells = np.vstack([p[2] for p in parts])
    cell_data = {k: np.concatenate([p[3][k] for p in parts]) for k in cell_fields}
    points = nodes.pop("__points")
    return Surface(points, "triangle6", all_cells, nodes, cell_data)


def revolved_surface(r: np.ndarray, z: np.ndarray, fields: Mapping[str, np.ndarray],
                     meridian_points: int = 201, segments: int = 48) -> Surface:
    """A profile (r(s), z(s)) revolved about the z axis as quads, with fixed topology.

    The profile is resampled at ``meridian_points`` equal fractions of its arc
    length (so every state of a curve has the same topology and a series can
    be written); ``fields`` are point values along the profile, resampled the
    same way.
    """
    r, z = np.asarray(r, float), np.asarray(z, float)
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    fraction = np.linspace(0.0, chord[-1], meridian_points)
    rs, zs = np.interp(fraction, chord, r), np.interp(fraction, chord, z)
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    points = np.column_stack([(rs[:, None] * np.cos(theta)).ravel(), (rs[:, None] * np.sin(theta)).ravel(),
                              np.repeat(zs, segments)])
    i, j = np.meshgrid(np.arange(meridian_points - 1), np.arange(segments), indexing="ij")
    i, j = i.ravel(), j.ravel()
    jn = (j + 1) % segments
    cells = np.column_stack([i * segments + j, i * segments + jn, (i + 1) * segments + jn, (i + 1) * segments + j])
    data = {name: np.repeat(np.interp(fraction, chord, np.asarray(values, float)), segments)
            for name, values in fields.items()}
    return Surface(points, "quad", cells, data)
