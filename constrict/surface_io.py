"""Write a quadratic triangulated surface as a VTK XML unstructured grid (.vtu).

Version-independent (no dolfinx I/O): the P2 surface positions, the cell-node
table and the fields are passed as numpy arrays. Cells are VTK's
``QUADRATIC_TRIANGLE`` (type 22), so ParaView shows the curved P2 geometry;
raise "Nonlinear Subdivision Level" in ParaView for a smooth rendering.
"""
from __future__ import annotations

import base64
from pathlib import Path

import numpy as np

VTK_QUADRATIC_TRIANGLE = 22
# dolfinx/basix P2 triangle: vertices 0,1,2; edge dofs 3 (v1–v2), 4 (v0–v2), 5 (v0–v1).
# VTK quadratic triangle: vertices, then edges (0,1), (1,2), (2,0).
DOLFINX_TO_VTK_P2 = np.array([0, 1, 2, 5, 3, 4])


def _data_array(name: str, values: np.ndarray, components: int) -> str:
    values = np.ascontiguousarray(values)
    raw = values.tobytes()
    header = np.array([len(raw)], dtype=np.uint64).tobytes()
    payload = base64.b64encode(header + raw).decode("ascii")
    vtk_type = {np.dtype(np.float64): "Float64", np.dtype(np.int64): "Int64",
                np.dtype(np.uint8): "UInt8", np.dtype(np.int32): "Int32"}[values.dtype]
    return (f'<DataArray type="{vtk_type}" Name="{name}" NumberOfComponents="{components}" '
            f'format="binary">{payload}</DataArray>')


def write_quadratic_surface(path: Path, points: np.ndarray, cells: np.ndarray,
                            point_data: dict[str, np.ndarray] | None = None,
                            cell_data: dict[str, np.ndarray] | None = None) -> None:
    """Write ``points`` (N, 3) and P2 ``cells`` (M, 6, dolfinx node order) to ``path``.

    ``point_data``/``cell_data`` map names to arrays of shape (N,) / (N, 3) and
    (M,) / (M, 3). Names stay the same from step to step so a .pvd series plays.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    conn = np.asarray(cells, dtype=np.int64)[:, DOLFINX_TO_VTK_P2]
    ncells = conn.shape[0]
    offsets = np.arange(6, 6 * ncells + 1, 6, dtype=np.int64)
    types = np.full(ncells, VTK_QUADRATIC_TRIANGLE, dtype=np.uint8)

    def block(tag, data):
        if not data:
            return ""
        arrays = []
        for name, values in data.items():
            values = np.asarray(values, dtype=np.float64)
            comps = 1 if values.ndim == 1 else values.shape[1]
            arrays.append(_data_array(name, values.ravel(), comps))
        return f"<{tag}>" + "".join(arrays) + f"</{tag}>"

    xml = (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n<UnstructuredGrid>\n'
        f'<Piece NumberOfPoints="{points.shape[0]}" NumberOfCells="{ncells}">\n'
        + block("PointData", point_data) + block("CellData", cell_data)
        + "<Points>" + _data_array("Points", points.ravel(), 3) + "</Points>\n"
        + "<Cells>" + _data_array("connectivity", conn.ravel(), 1)
        + _data_array("offsets", offsets, 1) + _data_array("types", types, 1) + "</Cells>\n"
        "</Piece>\n</UnstructuredGrid>\n</VTKFile>\n"
    )
    Path(path).write_text(xml)
