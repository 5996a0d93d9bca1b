"""Cold-JIT cost of the 3D tube-pulling forms: which form (and which integral of the Jacobian) costs.

Every measurement runs in a child process with an empty HOME, so FFCx/dolfinx
find no cached kernel (their cache is ``~/.cache/fenics``):

1. the constructor of ``solvers.pulling3d.TubePulling3D`` on the quick mesh,
   with the wall time of every ``compat.form`` call (FFCx code generation +
   the C compiler, at the project's flags, ``-O1`` unless
   ``CONSTRICT_JIT_CFLAGS`` says otherwise);
2. the Jacobian split by integral type (cells, interior facets, boundary
   facets), each compiled alone at ``-O1`` and at ``-O0`` (``-O0`` ≈ the code
   generation alone: the C compiler does almost nothing).

Usage: ``.venv/bin/python benchmarks/bench_jit.py [--out benchmarks/jit.md]``.
Run it alone on the machine: the figures are wall times.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _child_constructor() -> dict:
    from constrict import compat
    from constrict import config as C
    import solvers.pulling3d as P

    original = compat.form
    calls = []

    def timed(expression, optimize=True):
        start = time.perf_counter()
        compiled = original(expression, optimize)
        source = traceback.extract_stack()[-2].line or "?"
        calls.append((source.strip(), time.perf_counter() - start))
        return compiled

    P.compat.form = timed
    start = time.perf_counter()
    problem = P.TubePulling3D(C.MembraneSection(), C.GeometrySection(), C.FemSection(mesh_size=2.0))
    total = time.perf_counter() - start
    return {"total_s": total, "calls": calls, "dofs": problem.num_dofs}


def _child_jacobian_part(kind: str, optimize: bool) -> dict:
    import ufl

    from constrict import compat
    from constrict import config as C
    import solvers.pulling3d as P

    original = compat.form
    captured = {}

    class Captured(Exception):
        pass

    def capture(expression, optimize_=True):
        if "jacobian" in (traceback.extract_stack()[-2].line or ""):
            captured["jacobian"] = expression
            raise Captured
        return original(expression, optimize_)

    P.compat.form = capture
    try:
        P.TubePulling3D(C.MembraneSection(), C.GeometrySection(), C.FemSection(mesh_size=2.0))
    except Captured:
        pass
    part = ufl.Form(captured["jacobian"].integrals_by_type(kind))
    start = time.perf_counter()
    original(part, optimize)
    return {"kind": kind, "optimize": optimize, "seconds": time.perf_counter() - start}


def _in_fresh_cache(*args: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="jit-home-") as home:
        env = {**os.environ, "HOME": home, "PYTHONPATH": str(REPO)}
        res = subprocess.run([sys.executable, __file__, "--child", *args], env=env, capture_output=True,
                             text=True, timeout=3600)
    if res.returncode != 0:
        raise RuntimeError(f"child {args} failed: {res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--child", nargs="*")
    args = parser.parse_args()
    if args.child is not None:
        if args.child[0] == "constructor":
            print(json.dumps(_child_constructor()))
        else:
            print(json.dumps(_child_jacobian_part(args.child[1], args.child[2] == "1")))
        return
    cons = _in_fresh_cache("constructor")
    lines = ["# Cold-JIT cost of the 3D tube-pulling forms", "",
             f"Made by `.venv/bin/python benchmarks/bench_jit.py --out benchmarks/jit.md` "
             f"({time.strftime('%Y-%m-%d')}, {cons['dofs']} dofs, quick mesh; empty JIT cache per child; "
             f"C flags {os.environ.get('CONSTRICT_JIT_CFLAGS', '-O1')}).", "",
             f"Constructor with an empty cache: **{cons['total_s']:.1f} s**.", "",
             "| form (the line that compiles it in solvers/pulling3d.py) | compile (s) |", "|---|---|"]
    for source, seconds in sorted(cons["calls"], key=lambda c: -c[1]):
        lines.append(f"| `{source[:90]}` | {seconds:.1f} |")
    lines += ["", "The Jacobian by integral type, each alone in an empty cache:", "",
              "| integrals | -O1 (s) | -O0 (s) ≈ code generation |", "|---|---|---|"]
    for kind in ("cell", "interior_facet", "exterior_facet"):
        o1 = _in_fresh_cache("part", kind, "1")["seconds"]
        o0 = _in_fresh_cache("part", kind, "0")["seconds"]
        lines.append(f"| {kind} | {o1:.1f} | {o0:.1f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
