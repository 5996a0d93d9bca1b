"""The 3D neck constriction on two MPI processes against one (studies/neck3d.py, the Lagrangian tube).

Apart from tests/test_neck3d.py so that the test workers (``make test``: pytest-xdist, a file per
worker) run it beside that file's tube instead of after it.
"""
from __future__ import annotations

import pytest

NECK_QUICK = ["neck3d_tube_quick", "--set", "control.radius_min=19", "--set", "study.compare_axisym=false",
              "--set", "output.every=1", "--set", "output.figures=false"]


def test_two_processes_give_the_serial_curve(run_constrict, tmp_path):
    """`mpirun -n 2 constrict run neck3d_tube_quick` (to r_c = 19 nm) gives the serial series: every
    global measure is reduced over both processes (the collar radius, the bordered constraint's
    gradient, the pinch radius, the ring's Fourier modes, the axial force)."""
    from series_check import assert_same_series, serial_and_parallel

    rows = serial_and_parallel(run_constrict, NECK_QUICK, tmp_path)
    assert_same_series(rows[1], rows[2])
    assert float(rows[2][-1]["collar_radius_nm"]) == pytest.approx(19.0, abs=1e-6)   # the last target
