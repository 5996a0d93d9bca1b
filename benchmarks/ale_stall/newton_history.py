"""Plain Newton iterations (full steps, MUMPS LU) of the unpinched quick ALE tube from u = 0 with a given mesh
equation: ‖F‖ and the largest update along and across N̂ per iteration, to see whether a mesh equation keeps
Newton quadratic.

    .venv/bin/python benchmarks/ale_stall/newton_history.py normal      # or harmonic, stretched, winslow
"""
import sys
from pathlib import Path

import numpy as np
from petsc4py import PETSc

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from constrict import compat  # noqa: E402
from constrict.config import load_config  # noqa: E402
from studies import neck3d  # noqa: E402

cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"', "control.stability=false",
                                        f'fem.mesh_equation="{sys.argv[1]}"'])
model = neck3d.build_model(cfg)
newton = model.newton
x = compat.petsc_vec(model.w)
F = newton.vector.duplicate()
A = newton.snes.getJacobian()[0]
ksp = PETSc.KSP().create(model.comm)
ksp.setType("preonly")
ksp.getPC().setType("lu")
ksp.getPC().setFactorSolverType("mumps")
du = F.duplicate()
normal = model.N.x.array.reshape(-1, 3)
for it in range(6):
    newton._assemble_residual(newton.snes, x, F)
    newton._assemble_jacobian(newton.snes, x, A, A)
    ksp.setOperators(A)
    ksp.solve(F, du)
    d = du.array.reshape(-1, 3)
    along = np.einsum("ij,ij->i", d, normal[:len(d)])
    across = np.linalg.norm(d - along[:, None] * normal[:len(d)], axis=1)
    print(f"{it}: |F| = {F.norm():.4e} pN, largest update along N̂ {np.abs(along).max():.3e} nm, "
          f"across {across.max():.3e} nm", flush=True)
    x.axpy(-1.0, du)
    model.w.x.scatter_forward()
