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
    # the edge circles' points put on the chords: on their ray, inside the chart, where F is exact
    onto = []
    for tag, radius in ((charts.INNER, 1.0), (charts.OUTER, 5.0)):
        polygon = transfer.ChartEdge(V, chart.facet_tags, tag, MPI.COMM_WORLD)
        q = polygon.onto(radius * edge)
        spacing = np.linalg.norm(np.diff(polygon.points, axis=0, append=polygon.points[:1]), axis=1)
        sag = radius - np.sqrt(radius ** 2 - spacing.max() ** 2)  # the longest chord's (two node spacings)
        ray = np.abs(q[:, 0] * edge[:, 1] - q[:, 1] * edge[:, 0]).max()
        gap = radius - np.hypot(q[:, 0], q[:, 1])
        onto += [np.abs(F(q) - field(q.T).T).max(), ray, gap.min(), gap.max() / sag]
        q_all = q if tag == charts.INNER else np.vstack([q_all, q])
    if MPI.COMM_WORLD.rank == 0:
        np.save(sys.argv[1], np.vstack([F(inside), q_all[:, [0, 1, 0]]]))
        print(" ".join(f"{v:.3e}" for v in onto), f"{err_in:.3e} {err_edge:.3e}")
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
    values = [float(v) for v in res.stdout.split()[-10:]]
    return values[-2], values[-1], np.load(out), values[:8]


def test_chart_field_is_exact_inside_and_close_on_the_edge(tmp_path):
    """Inside: the quadratic field to 1e-12. On the outer circle (chart size 0.6 there: the polygon is
    at most 0.6²/(8·5) = 9e-3 inside it), within |∇f| × that distance (|∇f| ≤ 2·5 + 1 = 11)."""
    err_in, err_edge, *_ = _run(tmp_path, 1)
    assert err_in < 1e-12
    assert 0.0 < err_edge < 11.0 * 0.6 ** 2 / (8 * 5.0)


def test_chart_edge_puts_circle_points_on_the_chords(tmp_path):
    """:class:`geometry.transfer.ChartEdge`: the points of the inner (ρ = 1) and outer (ρ = 5) circles moved
    along their rays onto the chords: never outside the circle, inside it by at most the longest chord's
    sag ρ − √(ρ² − h²/4) ≈ h²/8ρ (and by more than half of it somewhere: 997 points), on the ray to
    round-off, and inside the chart, where the quadratic field is exact (the circle's own points are not:
    see above)."""
    *_, onto = _run(tmp_path, 1)
    for err, ray, gap_min, gap_max in (onto[:4], onto[4:]):
        assert err < 1e-12
        assert ray < 1e-12
        assert -1e-12 < gap_min and 0.5 < gap_max <= 1.0 + 1e-9


def test_chart_field_on_two_processes_gives_the_serial_values(tmp_path):
    """Each rank gathers every owned cell (and every edge node): the values at the same points, and the
    circle points put on the chords, agree with one process."""
    serial = _run(tmp_path, 1)[2]
    parallel = _run(tmp_path, 2)[2]
    assert parallel == pytest.approx(serial, abs=1e-12)
