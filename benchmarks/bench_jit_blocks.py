"""Cold-JIT cost of the ALE Jacobian, whole and split into component blocks (issue #7 item 9).

The ALE model's Jacobian (``solvers/ale3d.py``, ``jacobian_form``) is one form whose interior-facet
kernel is ~58,000 lines of straight-line C per quadrature point; the C compiler's time grows faster
than linearly with it. This script measures, each in a child process with an empty JIT cache
(``HOME`` a new directory):

* ``whole``: the Jacobian as the model compiles it;
* ``trial``: the block of one trial component (du → (du₀, 0, 0)), all test components;
* ``block``: one test and one trial component ((v₀, 0, 0), (du₀, 0, 0)): one of nine blocks;

and then, in the user's (warm) cache, whether the nine blocks assembled into one matrix give the whole
Jacobian (relative Frobenius difference) and how long that assembly takes against the whole form's
(best of 3), at a squeezed state (collar radius 19.5 nm) of ``neck3d_buckling_quick``.

Usage: ``.venv/bin/python benchmarks/bench_jit_blocks.py [whole trial block assemble]`` (default:
all four). Run it alone on the machine: the figures are wall times.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
OPTIONS = ["fem.mesh_size=8.0", "fem.collar_mesh_size=2.0"]      # the kernel does not depend on the mesh


class _Captured(Exception):
    """Raised to stop the model's build once its Jacobian expression is in hand."""


def capture_jacobian(options, build: bool):
    """The UFL Jacobian of ``neck3d_buckling_quick`` with ``options`` (config overrides), as the model
    compiles it (its first :class:`solvers.split_forms.SplitBilinearForm`); with ``build``, also the model
    (the Jacobian compiled whole), else None (the build stops before the Jacobian is compiled: nothing of
    it lands in the cache)."""
    from constrict.config import load_config
    from solvers.split_forms import SplitBilinearForm
    from studies import neck3d

    original, captured = SplitBilinearForm.compile, {}

    def capture(expression, blocks=1, optimize=True):
        captured.setdefault("jacobian", expression)
        if not build:
            raise _Captured
        return original(expression, blocks, optimize)

    SplitBilinearForm.compile = capture
    model = None
    try:
        model = neck3d.build_model(load_config("neck3d_buckling_quick", options + ["fem.jacobian_blocks=1"]))
    except _Captured:
        pass
    finally:
        SplitBilinearForm.compile = original
    return model, captured["jacobian"]


def block(jacobian, test: int | None, trial: int):
    """The Jacobian's block of trial component ``trial`` and, unless ``test`` is None, test component
    ``test`` (:func:`solvers.split_forms.component_blocks`, as the model splits it)."""
    from solvers.split_forms import component_blocks

    if test is None:
        return component_blocks(jacobian, 3)[trial]
    return component_blocks(jacobian, 9)[3 * test + trial]


def child(kind: str) -> dict:
    from constrict import compat

    _, jacobian = capture_jacobian(OPTIONS, build=False)
    form = {"whole": lambda: jacobian, "trial": lambda: block(jacobian, None, 0),
            "block": lambda: block(jacobian, 0, 0)}[kind]()
    start = time.perf_counter()
    compat.form(form)
    return {"kind": kind, "compile_s": time.perf_counter() - start}


def in_fresh_cache(kind: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="jit-home-") as home:
        env = {**os.environ, "HOME": home, "PYTHONPATH": str(REPO)}
        res = subprocess.run([sys.executable, __file__, "--child", kind], env=env, capture_output=True, text=True,
                             timeout=7200)
    if res.returncode != 0:
        raise RuntimeError(f"child {kind} failed: {res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def assemble_blocks() -> dict:
    from solvers.split_forms import SplitBilinearForm

    model, jacobian = capture_jacobian(["fem.mesh_size=4.0", "fem.collar_mesh_size=1.0"], build=True)
    assert model.solve_at(0.0).converged
    model.set_control("radius")
    model.set_load(19.5)
    assert model.equilibrate().converged
    start = time.perf_counter()
    split = SplitBilinearForm.compile(jacobian, 9)
    compile_s = time.perf_counter() - start
    whole = model.jacobian_form
    a_whole, a_blocks = whole.create_matrix(), split.create_matrix()

    def best(fn, n=3):
        times = []
        for _ in range(n):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        return min(times)

    def assembled(form, A):
        def run():
            A.zeroEntries()
            form.assemble(A, [])
            A.assemble()
        return run

    assemble_whole, assemble_split = assembled(whole, a_whole), assembled(split, a_blocks)
    t_whole, t_blocks = best(assemble_whole), best(assemble_split)
    difference = a_blocks.copy()
    difference.axpy(-1.0, a_whole)
    return {"dofs": model.num_dofs, "blocks_compile_s": compile_s, "assemble_whole_s": t_whole,
            "assemble_blocks_s": t_blocks, "relative_difference": difference.norm() / a_whole.norm()}


def main(argv) -> int:
    if argv[:1] == ["--child"]:
        print(json.dumps(child(argv[1])))
        return 0
    kinds = argv or ["whole", "trial", "block", "assemble"]
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, C flags {os.environ.get('CONSTRICT_JIT_CFLAGS', '-O1')}")
    for kind in kinds:
        if kind == "assemble":
            print(json.dumps(assemble_blocks()), flush=True)
        else:
            print(json.dumps(in_fresh_cache(kind)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
