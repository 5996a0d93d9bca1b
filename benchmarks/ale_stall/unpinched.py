"""The unpinched ALE radius against the mesh stiffness k and the interior-penalty α (both Constants:
one build). A mesh that cannot move tangentially carries the C0 penalty's bias; one that can, does not.

    .venv/bin/python benchmarks/ale_stall/unpinched.py ks=0.1,100 alphas=8,16,32 [midedge=0]

``midedge`` is the mid-edge rule's k_e (pN/nm; 0: off, the model before the rule).
"""
from save import build, args

model = build(1.0)
start = model.save()
for k in [float(s) for s in args.get("ks", "0.1,1,10,100,1000").split(",")]:
    for alpha in [float(s) for s in args.get("alphas", "8").split(",")]:
        model.restore(start)
        model.accept()
        model.mesh_stiffness.value = k
        model.params.alpha.value = alpha
        res = model.solve_at(0.0)
        print(f"k={k:g} alpha={alpha:g}: converged={res.converged} its={res.iterations} "
              f"r0={model.ring_radius():.5f} F={model.axial_force():.4f}", flush=True)
