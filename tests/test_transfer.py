"""The chart-to-chart transfer of a remesh (geometry/transfer.py): exact for the discrete field, the same
on any number of processes.

A quadratic vector field is P2-exact, so its interpolant evaluated anywhere inside the chart must be
the field itself (to round-off); a point of the exact outer circle lies up to h²/8ρ outside the
polygonal chart and is evaluated on the boundary edge, an error O(h²|∇f|) that is measured here
against that bound. On two processes every rank gathers the whole field and gets the serial values.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    from mpi4py import MPI
    import dolfinx.fem as fem
    from constrict import compat
    from geometry import charts, transfer

    chart = charts.annulus_chart(1.0, 5.0, 0.2, 0.6)
    V = compat.lagrange_space(chart.mesh, 2, (3,))
    f = fem.Function(V)
    field = lambda x: np.vstack([x[0] ** 2 - x[1], x[0] * x[1], 3.0 + x[1] ** 2])
    f.interpolate(field)
    F = transfer.ChartField(V, f.x.array, MPI.COMM_WORLD)
    rng = np.random.default_rng(0)
    rho, phi = rng.uniform(1.02, 4.98, 4000), rng.uniform(0.0, 2.0 * np.pi, 4000)
    inside = np.c_[rho * np.cos(phi), rho * np.sin(phi)]
    phi = np.linspace(0.0, 2.0 * np.pi, 997)
    edge = 5.0 * np.c_[np.cos(phi), np.sin(phi)]
    err_in = np.abs(F(inside) - field(inside.T).T).max()
    err_edge = np.abs(F(edge) - field(edge.T).T).max()
    if MPI.COMM_WORLD.rank == 0:
        np.save(sys.argv[1], F(inside))
        print(f"{err_in:.3e} {err_edge:.3e}")
""")


def _run(tmp_path, nprocs: int):
    from conftest import _env, mpirun_prefix

    script = tmp_path / "transfer_check.py"
    script.write_text(SCRIPT)
    out = tmp_path / f"values_np{nprocs}.npy"
    cmd = [sys.executable, str(script), str(out)]
    if nprocs > 1:
        cmd = mpirun_prefix(nprocs) + cmd
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=_env(),
                         cwd=str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    assert res.returncode == 0, f"exit {res.returncode}\nstdout: {res.stdout[-1000:]}\nstderr: {res.stderr[-2000:]}"
    err_in, err_edge = map(float, res.stdout.split()[-2:])
    return err_in, err_edge, np.load(out)


def test_chart_field_is_exact_inside_and_close_on_the_edge(tmp_path):
    """Inside: the quadratic field to 1e-12. On the outer circle (chart size 0.6 there: the polygon is
    at most 0.6²/(8·5) = 9e-3 inside it), within |∇f| × that distance (|∇f| ≤ 2·5 + 1 = 11)."""
    err_in, err_edge, _ = _run(tmp_path, 1)
    assert err_in < 1e-12
    assert 0.0 < err_edge < 11.0 * 0.6 ** 2 / (8 * 5.0)


def test_chart_field_on_two_processes_gives_the_serial_values(tmp_path):
    """Each rank gathers every owned cell: the values at the same points agree with one process."""
    serial = _run(tmp_path, 1)[2]
    parallel = _run(tmp_path, 2)[2]
    assert parallel == pytest.approx(serial, abs=1e-12)
