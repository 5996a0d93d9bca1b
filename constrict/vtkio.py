"""Small VTK helpers: a ParaView ``.pvd`` collection and reading the points of a ``.vtu``.

The 3D solver writes one ``.vtu`` per output step (quadratic triangles of the
3D surface); :func:`write_pvd` collects them into a time series ParaView
plays. Pure python (xml.etree); no VTK needed.
"""
from __future__ import annotations

import base64
import struct
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Iterable
from xml.sax.saxutils import quoteattr

__all__ = ["write_pvd", "read_vtu_points"]


def write_pvd(path: str | Path, datasets: Iterable[tuple[float, str]]) -> Path:
    """Write a ``.pvd`` collection of ``(time, relative path)`` datasets.

    Paths are relative to the folder of ``path``. ParaView needs strictly
    increasing times; if the given times are not, the dataset index is used.
    The file is rewritten whole (atomically), so it is valid after each step.
    """
    path = Path(path)
    items = list(datasets)
    times = [float(t) for t, _ in items]
    if any(b <= a for a, b in zip(times, times[1:])):
        times = [float(i) for i in range(len(items))]
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, (_, rel) in zip(times, items):
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(str(rel))}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(path)
    return path


def read_vtu_points(path: str | Path):
    """The points (n, 3) of an UnstructuredGrid ``.vtu`` (all pieces; ascii or inline binary).

    dolfinx's ``VTKFile`` writes ascii; inline base64 binary (UInt32/UInt64
    header, no compression) is read too. Appended/compressed data is not.
    """
    import numpy as np

    root = ET.parse(path).getroot()
    header_type = root.get("header_type", "UInt32")
    compressor = root.get("compressor")
    chunks = []
    for points in root.iter("Points"):
        array = points.find("DataArray")
        if array is None:
            continue
        dtype = {"Float32": "<f4", "Float64": "<f8"}[array.get("type", "Float64")]
        ncomp = int(array.get("NumberOfComponents", "3"))
        fmt = array.get("format", "ascii")
        if fmt == "ascii":
            data = np.array((array.text or "").split(), dtype=float)
        elif fmt == "binary" and compressor is None:
            raw = base64.b64decode("".join((array.text or "").split()))
            hsize = 8 if header_type == "UInt64" else 4
            nbytes = struct.unpack("<Q" if hsize == 8 else "<I", raw[:hsize])[0]
            data = np.frombuffer(raw[hsize:hsize + nbytes], dtype=dtype).astype(float)
        else:
            raise ValueError(f"{path}: unsupported VTK data format {fmt!r} (compressor {compressor!r})")
        chunks.append(data.reshape(-1, ncomp))
    if not chunks:
        raise ValueError(f"{path}: no <Points> found")
    return np.vstack(chunks)
