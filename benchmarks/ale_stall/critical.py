"""Where the round neck of the fixed-area ALE tube loses stability, and with which mode.

    .venv/bin/python benchmarks/ale_stall/critical.py [length=40] [hi=19.25] [lo=19.0] [bisect=6]
        [twin_min=15] [set:KEY=VALUE ...]

The quick tube (``neck3d_tube_quick``, ALE, normal collar, ``geometry.tension = "area"``: the study's
clamped tube with its area fixed), of length ``length`` nm with the collar at mid-height. Radius control
to ``hi`` (a stable state), then bisection in the collar radius between ``hi`` and ``lo`` (an unstable
one) on the reduced tangent's verdict (negative pivots beyond the constraint rows, radius control):
``bisect`` halvings. At both ends of the last bracket: line load, tension, bending energy and the
eigenvalue θ nearest zero with its azimuthal number n (θ changes sign across the critical point).

Pass ``set:fem.mesh_symmetry=8`` (and ``set:fem.mesh_equation="normal"``): on gmsh's mesh of the whole
chart the round path carries the mesh's own small n = 2 part, and on a fine mesh a midpoint may converge
onto the stable buckled branch, so that the bisection brackets the imperfect path's verdict
(benchmarks/ale3d.md, "The critical point without mesh imperfection"). The study's own runs locate the
critical point the same way (``control.critical_halvings``, solvers/critical.py).

The buckled branch beyond: benchmarks/ale_stall/relax_branch.py.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solvers.continuation import ContinuationError, StepRules, natural_parameter
from report import describe_state, fixed_area_tube

args = dict(a.split("=", 1) for a in sys.argv[1:] if not a.startswith("set:"))
extra = [a[4:] for a in sys.argv[1:] if a.startswith("set:")]
length = float(args.get("length", 40))
hi, lo = float(args.get("hi", 19.25)), float(args.get("lo", 19.0))
halvings = int(args.get("bisect", 6))
cfg, twin, model, t0 = fixed_area_tube(length, ["fem.remesh_quality=0"] + extra, float(args.get("twin_min", 15.0)))


def go(target: float, dr: float = 0.25):
    for _ in natural_parameter(model, model.ring_radius(), target, StepRules(dr, 1e-3, dr)):
        pass


def describe(label: str) -> dict:
    return describe_state(model, twin, label, t0)


go(hi)
upper = describe("stable end")
assert upper["inertia"].stable, "the upper radius must be stable"
upper_state = model.save()
lower_state = None
a, b = hi, lo
for k in range(halvings + 1):
    mid = b if k == 0 else 0.5 * (a + b)
    model.restore(upper_state)
    model.accept()
    try:
        go(mid, dr=max(abs(a - mid), 1e-3))
    except ContinuationError as exc:       # near the critical point the Jacobian is nearly singular
        print(f"bisection {k}: no state at {mid:.5f} nm ({exc}); the bracket stays", flush=True)
        break
    out = describe(f"bisection {k}")
    if out["inertia"].stable:
        a, upper_state, upper = mid, model.save(), out
    else:
        b, lower_state, lower = mid, model.save(), out
if lower_state is None:
    sys.exit("no unstable state in the bracket")
# the test function θ (the eigenvalue nearest zero) driven to zero: its secant across the bracket
t_hi, t_lo = upper["mode"].value, lower["mode"].value
w = t_hi / (t_hi - t_lo)
critical = {key: (1 - w) * upper["record"][key] + w * lower["record"][key]
            for key in ("collar_radius_nm", "line_load_pN_per_nm", "tension_pN_per_nm", "bending_energy_pNnm",
                        "constriction_nm")}
print(f"critical collar radius in [{b:.5f}, {a:.5f}] nm (verdict), {critical['collar_radius_nm']:.5f} nm by the secant "
      f"of θ ({t_hi:.3e} → {t_lo:.3e} pN/nm³); there line load {critical['line_load_pN_per_nm']:.5f} pN/nm, tension "
      f"{critical['tension_pN_per_nm']:.4f} pN/nm, bending energy {critical['bending_energy_pNnm']:.2f} pN·nm, "
      f"constriction {critical['constriction_nm']:.4f} nm; mode n = {lower['shape']['mode_number']} at the unstable end "
      f"({upper['shape']['mode_number']} at the stable one)", flush=True)
