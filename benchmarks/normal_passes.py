"""The step dependence of the ALE state and what the normal passes remove (benchmarks/neck3d_base.md).

    python benchmarks/normal_passes.py CONFIG STEP [KEY=VALUE ...]

Radius control from the unpinched state to ``control.radius_min`` in steps of STEP nm (no passes), then
five passes moving N̂ to the state's normal (solvers/ale3d.py, "Normal passes"); prints the line load after
the path and after each pass. The fixed point is the same from any STEP.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from constrict.config import load_config  # noqa: E402
from studies import neck3d  # noqa: E402


def main(argv):
    name, step, overrides = argv[0], float(argv[1]), argv[2:]
    cfg = load_config(name, overrides + ["fem.normal_passes=0"])
    model = neck3d.build_model(cfg)
    reference = model.save()
    if not model.solve_at(0.0).converged:
        model.restore(reference)
        if not model.solve_at(0.0, line_search="bt").converged:
            raise SystemExit("the unpinched state did not converge")
    start, target = model.ring_radius(), float(cfg.control.radius_min)
    model.set_control("radius")
    for radius in list(np.arange(start - step, target, -step)) + [target]:
        if not model.solve_at(radius).converged:
            raise SystemExit(f"no convergence at a collar radius of {radius:.4f} nm: take a shorter step")
    print(f"{name}: steps of {step:g} nm to {model.ring_radius():.4f} nm: line load "
          f"{model.collar.line_load:.7f} pN/nm")
    for k in range(5):
        model.accept()
        result = model._solve_once()
        print(f"  pass {k + 1}: {result.iterations} Newton iterations, line load {model.collar.line_load:.7f} pN/nm")


if __name__ == "__main__":
    main(sys.argv[1:])
