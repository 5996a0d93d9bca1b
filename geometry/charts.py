"""Planar parameter domains (charts) built with gmsh.

The 3D membrane is described on a flat chart (gdim 2): a disk or an annulus
in the (ξ¹, ξ²) plane. The embedding X0(ξ) of the reference surface is a P2
field on that chart (see :mod:`geometry.surfaces`), the finite-element
analogue of the study's IGA parametric domain (model.md §3).

Facet tags: ``INNER`` (annulus hole edge) and ``OUTER`` (outer edge).
Element size follows ``h(ρ) = clip(grading·ρ, size_inner, size_outer)`` in the
chart, ρ the chart radius: with grading ≈ 2π/(elements per ring) the mesh is
geometric (isotropic in log ρ) near a small hole and uniform further out.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

from constrict import compat

log = logging.getLogger(__name__)

INNER = 1
OUTER = 2
SURFACE = 10


@dataclass
class Chart:
    """A planar chart mesh with its tagged edges.

    Attributes
    ----------
    mesh : dolfinx.mesh.Mesh
        Triangles in the plane (gdim 2).
    facet_tags : MeshTags
        ``INNER`` / ``OUTER`` boundary facets.
    inner_radius, outer_radius : float
        Chart radii (inner 0 for a disk).
    """

    mesh: object
    facet_tags: object
    inner_radius: float
    outer_radius: float
    #: a symmetric mesh (:func:`ring_annulus_chart`): its number of sectors (0: none), whether each sector
    #: is two mirror images of a half sector, and the angle (rad) its first sector starts at
    sectors: int = 0
    mirrored: bool = False
    rotation: float = 0.0

    def mirror_angles(self) -> tuple:
        """Azimuths (rad) of the lines through the origin about which the mesh is its own mirror image:
        the N lines at rotation + kπ/N of a mirrored mesh of N sectors, none otherwise."""
        if not (self.mirrored and self.sectors):
            return ()
        return tuple(self.rotation + k * np.pi / self.sectors for k in range(self.sectors))


_GMSH_READY = False


def _gmsh_session():
    """Initialise gmsh once per process (gmsh 4.8 has no ``isInitialized``) and silence it.

    ``import gmsh`` sets SIGINT to SIG_DFL and ``gmsh.initialize()`` may install
    its own handlers: the Python handlers in place before (e.g. the CLI's, which
    record an interrupted run) are saved first and put back after.
    """
    import signal

    global _GMSH_READY
    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if handler is not None:  # None: set from C, not restorable from Python
            saved[sig] = handler
    try:
        import gmsh

        if not _GMSH_READY:
            gmsh.initialize()
            _GMSH_READY = True
    finally:
        for sig, handler in saved.items():  # always re-set: a C-level handler is invisible to getsignal
            try:
                signal.signal(sig, handler)
            except ValueError:  # not the main thread: Python cannot set handlers there
                pass
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.Verbosity", 0)
    return gmsh


def _size_field(gmsh, size_inner: float, size_outer: float, grading: float):
    """Background size field h(ρ) = min(max(grading·ρ, size_inner), size_outer)."""
    field = gmsh.model.mesh.field.add("MathEval")
    expr = f"Min(Max({grading:.17g}*Sqrt(x*x+y*y), {size_inner:.17g}), {size_outer:.17g})"
    gmsh.model.mesh.field.setString(field, "F", expr)
    gmsh.model.mesh.field.setAsBackgroundMesh(field)
    for opt in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(opt, 0)


def annulus_chart(inner_radius: float, outer_radius: float, size_inner: float,
                  size_outer: float, grading: float = 0.25, comm=MPI.COMM_WORLD) -> Chart:
    """Annulus ``inner_radius < ρ < outer_radius`` meshed with triangles.

    Parameters
    ----------
    inner_radius, outer_radius : chart radii (chart length units).
    size_inner, size_outer : element size bounds in the chart.
    grading : element size per unit radius, h ≈ grading·ρ between the bounds.
    """
    if not 0.0 < inner_radius < outer_radius:
        raise ValueError(f"annulus needs 0 < inner_radius < outer_radius, got "
                         f"{inner_radius}, {outer_radius}")
    gmsh = _gmsh_session()
    gmsh.model.add("annulus")
    occ = gmsh.model.occ
    outer = occ.addDisk(0, 0, 0, outer_radius, outer_radius)
    hole = occ.addDisk(0, 0, 0, inner_radius, inner_radius)
    occ.cut([(2, outer)], [(2, hole)])
    occ.synchronize()
    surfaces = gmsh.model.getEntities(2)
    gmsh.model.addPhysicalGroup(2, [s[1] for s in surfaces], SURFACE)
    inner_curves, outer_curves = [], []
    for dim, tag in gmsh.model.getBoundary(surfaces, oriented=False):
        x, y, _ = gmsh.model.occ.getCenterOfMass(dim, tag)
        bb = gmsh.model.getBoundingBox(dim, tag)
        extent = max(abs(bb[0]), abs(bb[3]))
        (inner_curves if extent < 0.5 * (inner_radius + outer_radius) else outer_curves).append(tag)
    gmsh.model.addPhysicalGroup(1, inner_curves, INNER)
    gmsh.model.addPhysicalGroup(1, outer_curves, OUTER)
    _size_field(gmsh, size_inner, size_outer, grading)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.optimize("Netgen")
    mesh, _, facet_tags = compat.model_to_mesh(gmsh.model, comm, 0, gdim=2)
    gmsh.model.remove()
    log.info("annulus chart: %d cells", mesh.topology.index_map(2).size_global)
    return Chart(mesh, facet_tags, inner_radius, outer_radius)


def disk_chart(radius: float, size: float, comm=MPI.COMM_WORLD) -> Chart:
    """Disk ``ρ < radius`` with uniform element size ``size``; its edge is ``OUTER``."""
    gmsh = _gmsh_session()
    gmsh.model.add("disk")
    disk = gmsh.model.occ.addDisk(0, 0, 0, radius, radius)
    gmsh.model.occ.synchronize()
    gmsh.model.addPhysicalGroup(2, [disk], SURFACE)
    curves = [t for _, t in gmsh.model.getBoundary([(2, disk)], oriented=False)]
    gmsh.model.addPhysicalGroup(1, curves, OUTER)
    _size_field(gmsh, size, size, 1.0)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.optimize("Netgen")
    mesh, _, facet_tags = compat.model_to_mesh(gmsh.model, comm, 0, gdim=2)
    gmsh.model.remove()
    return Chart(mesh, facet_tags, 0.0, radius)


#: first tag of the interior rings embedded by :func:`ring_annulus_chart` (ring k has RING + k)
RING = 20


def ring_annulus_chart(inner_radius: float, outer_radius: float, size, rings=(),
                       comm=MPI.COMM_WORLD, rotation: float = 0.0, symmetry: int = 0,
                       mirror: bool = False) -> Chart:
    """Annulus chart whose mesh follows the circles ``rings`` (chart radii), with a size function.

    ``size(ρ)`` is the element size in the chart at chart radius ρ (a Python
    callable, evaluated by gmsh's size callback), e.g. ρ·h(s)/r(s) for a
    conformal chart of a profile with 3D size h (:mod:`geometry.surfaces`).
    Each ring is an interface between two surfaces (OCC fragment), so its
    facets are mesh edges tagged ``RING + k`` (the collar's material ring: its
    nodes are exactly on the circle). Edges ``INNER`` and ``OUTER`` as
    :func:`annulus_chart`. ``rotation`` (rad) turns the geometry about the
    origin before meshing: the circles' seams move, so gmsh builds another
    mesh of the same chart (a check that no result depends on the mesh's
    orientation about the axis).

    ``symmetry`` N ≥ 3: the mesh is N copies of the mesh of one sector (angle
    2π/N), turned about the origin (gmsh periodic meshes of the sector's
    surfaces and curves): a mesh with the N-fold rotational symmetry of the
    annulus, so that a problem posed on it keeps that symmetry exactly (a
    round state stays round: no imperfection from the mesh). 0: gmsh meshes
    the whole annulus at once (no symmetry). ``mirror`` (with ``symmetry``):
    each sector is a half sector (angle π/N) and its mirror image, so the
    mesh also has the N mirror lines of the dihedral group D_N
    (:meth:`Chart.mirror_angles`): a state symmetric about one of them stays so.
    """
    rings = sorted(float(r) for r in rings)
    if not 0.0 < inner_radius < outer_radius:
        raise ValueError(f"annulus needs 0 < inner_radius < outer_radius, got {inner_radius}, {outer_radius}")
    if any(not inner_radius < r < outer_radius for r in rings):
        raise ValueError(f"rings {rings} must lie inside the annulus ({inner_radius}, {outer_radius})")
    if symmetry and symmetry < 3:
        raise ValueError(f"symmetry must be 0 or at least 3 sectors, got {symmetry}")
    if mirror and not symmetry:
        raise ValueError("a mirrored mesh needs symmetry >= 3 sectors")
    gmsh = _gmsh_session()
    gmsh.model.add("ring_annulus")
    occ = gmsh.model.occ
    circle_radii = [inner_radius, *rings, outer_radius]
    if symmetry:
        _symmetric_annulus(gmsh, circle_radii, int(symmetry), bool(mirror))
    else:
        outer = occ.addDisk(0, 0, 0, outer_radius, outer_radius)
        hole = occ.addDisk(0, 0, 0, inner_radius, inner_radius)
        annulus, _ = occ.cut([(2, outer)], [(2, hole)])
        circles = [(1, occ.addCircle(0, 0, 0, r)) for r in rings]
        if circles:
            occ.fragment(annulus, circles)
    if rotation:
        occ.rotate(occ.getEntities(2), 0, 0, 0, 0, 0, 1, float(rotation))
    occ.synchronize()
    if symmetry:
        _make_periodic(gmsh, int(symmetry), float(rotation), bool(mirror))
    surfaces = gmsh.model.getEntities(2)
    gmsh.model.addPhysicalGroup(2, [s[1] for s in surfaces], SURFACE)
    groups = {INNER: [], OUTER: [], **{RING + k: [] for k in range(len(rings))}}
    for _, tag in gmsh.model.getEntities(1):
        ends = [gmsh.model.getValue(0, p, []) for _, p in gmsh.model.getBoundary([(1, tag)], oriented=False)]
        if ends and abs(np.hypot(*ends[0][:2]) - np.hypot(*ends[-1][:2])) > 1e-9 * outer_radius:
            continue                   # a sector's radial edge (symmetry): on no circle
        bb = gmsh.model.getBoundingBox(1, tag)
        radius = np.hypot(*ends[0][:2]) if ends else max(abs(bb[0]), abs(bb[3]), abs(bb[1]), abs(bb[4]))
        named = [(abs(radius - inner_radius), INNER), (abs(radius - outer_radius), OUTER)]
        named += [(abs(radius - r), RING + k) for k, r in enumerate(rings)]
        groups[min(named)[1]].append(tag)
    for value, tags in groups.items():
        gmsh.model.addPhysicalGroup(1, tags, value)
    # gmsh 4.8 calls (dim, tag, x, y, z), later versions add the current size lc
    gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, *rest: float(size(np.hypot(x, y))))
    for opt in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(opt, 0)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.optimize("Netgen")
    mesh, _, facet_tags = compat.model_to_mesh(gmsh.model, comm, 0, gdim=2)
    if hasattr(gmsh.model.mesh, "removeSizeCallback"):
        gmsh.model.mesh.removeSizeCallback()
    gmsh.model.remove()
    log.info("ring annulus chart: %d cells, %d rings%s", mesh.topology.index_map(2).size_global, len(rings),
             f", {symmetry}-fold symmetric" + (" with mirrors" if mirror else "") if symmetry else "")
    return Chart(mesh, facet_tags, inner_radius, outer_radius, int(symmetry), bool(mirror), float(rotation))


def _symmetric_annulus(gmsh, radii: list, sectors: int, mirror: bool = False):
    """The annulus between radii[0] and radii[-1], cut by the circles radii[1:-1], as ``sectors`` copies of
    one sector (angle 2π/sectors: its arcs, radial edges and surfaces) turned about the origin and glued;
    with ``mirror`` the sector is a half sector (angle π/sectors) and its mirror image about the line at
    angle π/sectors."""
    occ = gmsh.model.occ
    angle = 2 * np.pi / sectors
    piece = angle / 2 if mirror else angle
    centre = occ.addPoint(0, 0, 0)
    first = [occ.addPoint(r, 0, 0) for r in radii]
    last = [occ.addPoint(r * np.cos(piece), r * np.sin(piece), 0) for r in radii]
    arcs = [occ.addCircleArc(a, centre, b) for a, b in zip(first, last)]
    edge0 = [occ.addLine(first[i], first[i + 1]) for i in range(len(radii) - 1)]
    edge1 = [occ.addLine(last[i], last[i + 1]) for i in range(len(radii) - 1)]
    sector = [(2, occ.addPlaneSurface([occ.addCurveLoop([edge0[i], arcs[i + 1], -edge1[i], -arcs[i]])]))
              for i in range(len(radii) - 1)]
    occ.remove([(0, centre)])
    if mirror:
        image = occ.copy(sector)
        occ.mirror(image, -np.sin(piece), np.cos(piece), 0, 0)     # the plane through the line at angle π/N
        sector = sector + image
    pieces = list(sector)
    for k in range(1, sectors):
        copy = occ.copy(sector)
        occ.rotate(copy, 0, 0, 0, 0, 0, 1, k * angle)
        pieces += copy
    occ.fragment(pieces, [])          # glue the copies along their shared edges


def turn_about_axis(angle: float) -> np.ndarray:
    """The rotation by ``angle`` (rad) about the z axis (3 × 3)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def reflection(angle: float) -> np.ndarray:
    """The mirror image about the vertical plane through the line at azimuth ``angle`` (rad): x, y
    reflected about that line, z kept (3 × 3, symmetric, its own inverse)."""
    c, s = np.cos(2 * angle), np.sin(2 * angle)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, 1.0]])


def _make_periodic(gmsh, sectors: int, rotation: float, mirror: bool = False):
    """Every curve and surface of piece k ≥ 1 meshed as the image of its counterpart in the first piece
    (gmsh periodic meshes; entities matched by the angle and radius of their centre of mass; piece 0
    starts at the angle ``rotation``). The pieces are the sectors (angle 2π/N, images by rotation), or
    with ``mirror`` the half sectors (π/N): an odd one is the mirror image of the even one before it about
    the line between them. The radial edges between pieces are turned copies of the first edge (at the
    even multiples of the piece angle) or, with ``mirror``, of the second (at the odd multiples)."""
    occ = gmsh.model.occ
    count = 2 * sectors if mirror else sectors
    angle = 2 * np.pi / count
    for dim in (1, 2):
        classes = {}
        for _, tag in gmsh.model.getEntities(dim):
            x, y, _ = occ.getCenterOfMass(dim, tag)
            phi, radius = (np.arctan2(y, x) - rotation) % (2 * np.pi), np.hypot(x, y)
            on_edge = abs(phi / angle - round(phi / angle)) < 1e-6        # a radial edge between pieces
            k = round(phi / angle) % count if on_edge else int(phi // angle)
            parity = k % 2 if (mirror and on_edge) else 0
            classes.setdefault((on_edge, parity, round(radius, 6)), {})[k] = tag
        for key, by_piece in classes.items():
            on_edge, parity = key[0], key[1]
            expected = [k for k in range(count) if not (mirror and on_edge) or k % 2 == parity]
            if sorted(by_piece) != expected:
                raise RuntimeError(f"symmetric chart: entities of dimension {dim} at {key} are not one per piece")
            master = expected[0]
            for k, tag in by_piece.items():
                if k == master:
                    continue
                if on_edge or not mirror or k % 2 == 0:
                    image = turn_about_axis((k - master) * angle)
                else:
                    image = turn_about_axis((k - 1) * angle) @ reflection(rotation + angle)   # the line between pieces 0 and 1
                affine = np.eye(4)
                affine[:3, :3] = image
                gmsh.model.mesh.setPeriodic(dim, [tag], [by_piece[master]], list(affine.ravel()))
