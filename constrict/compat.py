"""The one place that knows which dolfinx is installed.

Debian 12 ships dolfinx 0.5.2 (UFL 2022.2, basix 0.5) and Debian 13 ships
dolfinx 0.9.0 (UFL 2024.2, basix 0.9). Everything version-specific in the
project goes through the functions below; no other module may test
``dolfinx.__version__``.

Differences absorbed here
-------------------------
* elements and spaces: ``ufl.VectorElement`` + ``fem.FunctionSpace`` (0.5) vs
  ``basix.ufl.element(..., shape=)`` + ``fem.functionspace`` (0.9);
* form compilation options: ``form_compiler_params``/``jit_params`` (0.5) vs
  ``form_compiler_options``/``jit_options`` (0.9);
* the PETSc vector of a Function: ``u.vector`` (0.5) vs ``u.x.petsc_vec``;
* the cell-to-dof map: an ``AdjacencyList`` (0.5) vs a 2D array (0.9);
* ``dolfinx.io.gmshio.model_to_mesh`` returns a tuple in both versions.
"""
from __future__ import annotations

import numpy as np
import dolfinx
import dolfinx.fem
import ufl

DOLFINX_VERSION = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])
LEGACY = DOLFINX_VERSION < (0, 7)  # 0.5/0.6 API (Debian 12)


def lagrange_space(mesh, degree: int, shape: tuple[int, ...] = ()):
    """Continuous Lagrange space of ``degree`` with value ``shape`` on ``mesh``."""
    return dolfinx_space(mesh, lagrange_element(mesh, degree, shape))


def lagrange_element(mesh, degree: int, shape: tuple[int, ...] = ()):
    """A continuous Lagrange element (a UFL element on 0.5, a basix.ufl one on 0.9)."""
    if LEGACY:
        cell = mesh.ufl_cell()
        if shape == ():
            return ufl.FiniteElement("Lagrange", cell, degree)
        if len(shape) == 1:
            return ufl.VectorElement("Lagrange", cell, degree, dim=shape[0])
        return ufl.TensorElement("Lagrange", cell, degree, shape=shape)
    import basix.ufl

    return basix.ufl.element("Lagrange", mesh.basix_cell(), degree, shape=shape)


def dg0_space(mesh):
    """Piecewise-constant (DG0) scalar space, e.g. for cellwise output."""
    if LEGACY:
        return dolfinx_space(mesh, ufl.FiniteElement("DG", mesh.ufl_cell(), 0))
    import basix.ufl

    return dolfinx_space(mesh, basix.ufl.element("DG", mesh.basix_cell(), 0))


def mixed_element(elements):
    """Mixed element of ``elements`` (built by :func:`lagrange_element`)."""
    if LEGACY:
        return ufl.MixedElement(list(elements))
    import basix.ufl

    return basix.ufl.mixed_element(list(elements))


def dolfinx_space(mesh, element):
    """Function space on ``mesh`` of ``element``."""
    if LEGACY:
        return dolfinx.fem.FunctionSpace(mesh, element)
    return dolfinx.fem.functionspace(mesh, element)


def form(expression, optimize: bool = True):
    """Compile a UFL form (quadrature degrees are set on the measures by the caller).

    C flags: ``-O0`` when not ``optimize`` (forms assembled a few times, where
    compile time dominates); otherwise ``$CONSTRICT_JIT_CFLAGS`` (default
    ``-O1``: see benchmarks/README.md for compile time against kernel speed).
    """
    import os

    cflags = os.environ.get("CONSTRICT_JIT_CFLAGS", "-O1").split() if optimize else ["-O0"]
    # a process that finds the same form being compiled by another (two runs started together on a
    # cold cache) waits for it up to "timeout" s (dolfinx's default 10 s is shorter than the 3D
    # forms' compile: the waiting run then failed with "JIT compilation timed out")
    options = {"cffi_extra_compile_args": cflags, "timeout": JIT_WAIT_S}
    if LEGACY:
        return dolfinx.fem.form(expression, jit_params=options)
    return dolfinx.fem.form(expression, jit_options=options)


#: how long a process waits for a form another process is compiling (s)
JIT_WAIT_S = 900


def petsc_vec(u):
    """The PETSc vector wrapping the dofs of Function ``u``."""
    return u.vector if LEGACY else u.x.petsc_vec


def cell_dofs(V) -> np.ndarray:
    """Cell-to-dof map of (non-mixed) space ``V`` as an (ncells, ndofs_per_cell) array."""
    dm = V.dofmap.list
    if hasattr(dm, "array"):  # AdjacencyList (0.5)
        n = dm.num_nodes
        return np.asarray(dm.array).reshape(n, -1)
    return np.asarray(dm)


def model_to_mesh(gmsh_model, comm, rank: int = 0, gdim: int = 2):
    """Convert the current gmsh model to (mesh, cell_tags, facet_tags), distributed over ``comm``.

    Cells are ghosted across shared facets, so interior-facet integrals (the
    C0 interior penalty, ``dS``) see both sides of every facet on a process
    boundary: dolfinx 0.5 does this by default, 0.9 ghosts nothing unless told.
    """
    from dolfinx.io import gmshio

    if LEGACY or comm.size == 1:
        out = gmshio.model_to_mesh(gmsh_model, comm, rank, gdim=gdim)
    else:
        import dolfinx.mesh

        partitioner = dolfinx.mesh.create_cell_partitioner(dolfinx.mesh.GhostMode.shared_facet)
        out = gmshio.model_to_mesh(gmsh_model, comm, rank, gdim=gdim, partitioner=partitioner)
    if isinstance(out, tuple):
        return out[0], out[1], out[2]
    return out.mesh, out.cell_tags, out.facet_tags  # dolfinx >= 0.10


def tag_indices(tags, value: int) -> np.ndarray:
    """Entity indices of MeshTags ``tags`` that carry ``value``."""
    return np.asarray(tags.indices[tags.values == value], dtype=np.int32)


def versions() -> dict[str, str]:
    """Versions of the numerical stack, for run metadata."""
    import basix
    import petsc4py
    import scipy

    out = {
        "dolfinx": dolfinx.__version__,
        "ufl": getattr(ufl, "__version__", "unknown"),
        "basix": basix.__version__,
        "petsc4py": petsc4py.__version__,
        "scipy": scipy.__version__,
        "numpy": np.__version__,
    }
    try:
        import gmsh

        out["gmsh"] = gmsh.__version__
    except ImportError:  # pragma: no cover
        out["gmsh"] = "missing"
    return out


def interpolation_points(V):
    """The reference interpolation points of V's element (a method from dolfinx 0.7 on, a property before)."""
    pts = V.element.interpolation_points
    return pts() if callable(pts) else pts
