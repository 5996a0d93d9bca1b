"""Element distortion at saved states: min/max over quadrature points of the area stretch J/J0, and
the most compressed cells with their mean-curvature range and position.

    .venv/bin/python benchmarks/ale_stall/jac.py states=states.npz idx=0,9,-1

(dolfinx 0.5 ``Expression.eval(cells)``.)
"""
import numpy as np
import basix
import dolfinx.fem as fem

from save import build, args
from weakforms import helfrich as hf

data = np.load(args.get("states", "states.npz"))
model = build(float(args.get("k", 1.0)))
kin, ref = hf.kinematics(model.X0 + model.w), hf.kinematics(model.X0)
points, _ = basix.make_quadrature(basix.CellType.triangle, 6)
stretch = fem.Expression(kin.area_density / ref.area_density, points)
curvature = fem.Expression(kin.mean_curvature, points)
cells = np.arange(model.mesh.topology.index_map(2).size_local, dtype=np.int32)
X = model.X0.x.array.reshape(-1, 3)
for i in [int(s) for s in args.get("idx", "0,-1").split(",")]:
    model.w.x.array[:] = data["w"][i]
    J = np.asarray(stretch.eval(cells)).reshape(len(cells), -1)
    H = np.asarray(curvature.eval(cells)).reshape(len(cells), -1)
    x = X + data["w"][i].reshape(-1, 3)
    print(f"state {i} r={data['r'][i]:.3f}: J/J0 in [{J.min():.4f}, {J.max():.4f}], |H| max {np.abs(H).max():.4f}/nm",
          flush=True)
    for c in np.argsort(J.min(axis=1))[:int(args.get("cells", 4))]:
        p = x[model.V_u.dofmap.cell_dofs(c)]
        print(f"   cell {c}: J/J0 min {J[c].min():.3f}, H {H[c].min():.4f}..{H[c].max():.4f}, "
              f"z {p[:, 2].min():.2f}..{p[:, 2].max():.2f}, r {np.hypot(p[:, 0], p[:, 1]).min():.2f}.."
              f"{np.hypot(p[:, 0], p[:, 1]).max():.2f}, θ {np.degrees(np.arctan2(p[:, 1], p[:, 0])).mean():.1f}°")
