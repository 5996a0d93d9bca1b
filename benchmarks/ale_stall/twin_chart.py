"""The element quality of a remeshed chart built from the axisymmetric twin's own profile (no 3D state): what gmsh
and the conformal chart give when the meridian is exact, against the remeshes of benchmarks/ale3d.md.

    .venv/bin/python benchmarks/ale_stall/twin_chart.py 8.5
"""
import sys, math, numpy as np
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[2]))
from constrict.config import load_config
from studies import neck3d
from solvers.axisym_neck import trace_constriction
from geometry import surfaces
from solvers import remesh
from constrict import compat
from solvers import shell3d
import dolfinx.fem as fem
from mpi4py import MPI
cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"'])
setup = neck3d.axisym_setup(cfg)
curve = trace_constriction(setup, float(sys.argv[1]), points=40, tol=1e-8)
st = curve.states[-1]
s, r, z = st.s, st.r, st.z
print("state r_c", st.collar_radius, "s range", s[0], s[-1], "z", z[0], z[-1])
prof = surfaces.RevolvedProfile(s - s[0], r, z)
size = neck3d._size_of_distance(cfg)
s_ring = float(np.interp(50.0, z, s - s[0]))
ch = remesh.conformal_chart(prof, s_ring, lambda q: size(np.abs(q - s_ring)), 48, MPI.COMM_SELF)
V = compat.lagrange_space(ch.mesh, 2, (3,))
X = fem.Function(V); X.interpolate(prof.embedding())
q = shell3d.cell_qualities(X.x.array.reshape(-1, 3), V)
dofs = compat.cell_dofs(V)[:len(q)]
xy = V.tabulate_dof_coordinates()[dofs[:, :3], :2]
xy3 = np.concatenate([xy, np.zeros(xy.shape[:2] + (1,))], axis=2)
e = xy3[:, [1, 2, 0]] - xy3
qc = 4 * math.sqrt(3) * 0.5 * np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1) / np.einsum("cij,cij->c", e, e)
c = X.x.array.reshape(-1, 3)[dofs[:, :3]].mean(axis=1)
i = np.argsort(q)[:6]
print("modulus", math.log(prof.outer_chart_radius), "3D q min", q.min(), "chart q min", qc.min(), "cells", len(q))
print(np.c_[q[i], qc[i], c[i, 2], np.hypot(c[i, 0], c[i, 1]), np.hypot(xy[i, :, 0], xy[i, :, 1]).mean(axis=1)].round(3))
