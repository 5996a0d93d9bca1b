"""Is the bordered Newton step consistent with the residual? From a saved state, one radius step of ``dr``.

For the first ``its`` iterations: |F(x − t s)|/|F(x)| against the linear model 1 − t for
t = 1 … 1e-3 (s the bordered Newton update), then where the residual sits after the full
first step (the 12 largest nodal residuals, with their position).

    .venv/bin/python benchmarks/ale_stall/dir.py states=states.npz idx=-1 dr=0.02
"""
import numpy as np
from petsc4py import PETSc
import dolfinx.fem.petsc as fp

from save import build, args
from constrict import compat

data = np.load(args.get("states", "states.npz"))
model = build(float(args.get("k", 1.0)))
i = int(args.get("idx", -1))
dr = float(args.get("dr", 0.02))
model.w.x.array[:] = data["w"][i]
model.N.x.array[:] = data["N"][i]
model.collar.update(data["P"][i])
model.set_control("radius")
model.set_load(model.ring_radius() - dr)
model.accept()
nt = model.newton
border = model.borders()[0]          # the collar radius, the pressure unknown
load_vec, a_vec, b_vec = (nt.vector.duplicate() for _ in range(3))
fixed = model.fixed_dofs[model.fixed_dofs < nt.vector.getLocalSize()]
x = compat.petsc_vec(model.w)
ksp = nt.snes.getKSP()
X = model.X0.x.array.reshape(-1, 3)


def bordered_step():
    """(|F|, c, s, δP): the bordered Newton update at the current state."""
    with nt.project_defaults():
        ksp.setFromOptions()
        nt._assemble_residual(nt.snes, x, nt.vector)
        F0 = nt.vector.copy()
        c, g = border.constraint()
        nt._assemble_jacobian(nt.snes, x, nt.matrix, nt.matrix)
        load_vec.set(0.0)
        fp.assemble_vector(load_vec, border.load_form)
        load_vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        load_vec.array[fixed] = 0.0
        ksp.setOperators(nt.matrix)
        ksp.solve(F0, a_vec)
        ksp.solve(load_vec, b_vec)
        dP = (c - g.dot(a_vec)) / g.dot(b_vec)
        s = a_vec.copy()
        s.axpy(dP, b_vec)
    return F0.norm(), c, s, dP


def move(x0, p0, s, dP, t):
    x0.copy(x)
    x.axpy(-t, s)
    x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    model.collar.pressure.value = p0 + t * dP
    nt._assemble_residual(nt.snes, x, nt.vector)
    return nt.vector.norm()


for it in range(int(args.get("its", 4))):
    n0, c, s, dP = bordered_step()
    print(f"it {it}: |F|={n0:.3e} c={c:.2e} |step|={s.norm():.3e} max={abs(s.array).max():.3e} dP={dP:.3e}",
          flush=True)
    x0, p0 = x.copy(), float(model.collar.pressure.value)
    ratios = [f"t={t:g}: {move(x0, p0, s, dP, t) / n0:.4f} (lin {1 - t:.4f})" for t in (1e-3, 1e-2, 0.1, 0.5, 1.0)]
    print("   ", "  ".join(ratios), flush=True)       # the last move is the full step: the next iterate
    if it == 0:
        R = np.linalg.norm(nt.vector.array.reshape(-1, 3), axis=1)
        S = np.linalg.norm(s.array.reshape(-1, 3), axis=1)
        xx = X + model.w.x.array.reshape(-1, 3)
        top = np.argsort(R)[::-1][:12]
        print(f"    after the full first step: the 12 largest nodes hold {np.sum(R[top]**2) / np.sum(R**2):.0%} "
              "of |F|²:")
        for j in top:
            print(f"      |R|={R[j]:.3e} z={xx[j, 2]:.3f} r={np.hypot(*xx[j, :2]):.3f} "
                  f"θ={np.degrees(np.arctan2(xx[j, 1], xx[j, 0])):.1f}° |s|={S[j]:.3e}")
