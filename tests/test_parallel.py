"""Two MPI processes give the serial answer (issue #6): 3D tube pulling under height and force
control, fields on, through the `constrict` command as a user runs it.

Tolerance: 1e-8 relative on every physical column. The two runs solve the
same discrete problem with different orderings of the same sums (assembly
across the partition, the distributed MUMPS factorisation), so they differ
by round-off amplified by the conditioning and by what the Newton tolerance
leaves: measured 1e-10 on the force and 1e-13 on the energies (height
control), 4e-10 (force control). The Newton residual itself
(``residual_norm``) is not compared: it is the round-off left after
convergence (both below the tolerance), and ``area_error`` is that round-off
relative to the area (1e-15); both are checked against their bounds instead.
"""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from constrict.fields import read_series

QUICK_3D = ["quick", "--set", 'study.models=["3d"]', "--set", "output.every=1"]
PHYSICAL = ("height_nm", "force_pN", "bending_energy_pNnm", "penalty_energy_pNnm", "tension_work_pNnm",
            "outer_radius_nm", "load_nm", "load_pN", "min_element_quality", "mean_element_quality")
COUNTS = ("step", "newton_iterations", "relax_iterations", "secant_updates")
RTOL = 1e-8


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _serial_and_parallel(run_constrict, tmp_path, args):
    out = {}
    for n in (1, 2):
        res = run_constrict(QUICK_3D + args, tmp_path / f"np{n}", nprocs=n)
        assert res.returncode == 0, f"-n {n}: {res.stderr[-2000:]}"
        meta = json.loads((tmp_path / f"np{n}" / "metadata.json").read_text())
        assert meta["status"] == "ok" and meta["mpi_size"] == n
        out[n] = tmp_path / f"np{n}"
    return out[1], out[2]


def _assert_same_series(serial, parallel):
    a, b = _rows(serial / "series_3d.csv"), _rows(parallel / "series_3d.csv")
    assert len(a) == len(b) >= 1
    assert list(a[0]) == list(b[0])
    for ra, rb in zip(a, b):
        for key in COUNTS:
            assert ra[key] == rb[key], (key, ra[key], rb[key])
        for key in PHYSICAL:
            if key in ra:
                assert float(rb[key]) == pytest.approx(float(ra[key]), rel=RTOL, abs=1e-300), (
                    key, ra["step"], ra[key], rb[key])
        for row in (ra, rb):
            assert float(row["residual_norm"]) < 1e-6          # fem.newton_atol
            assert abs(float(row["area_error"])) < 1e-10
    # the force is not zero: the reaction is summed over every process (the old bug gave 0 pN)
    assert abs(float(b[-1]["force_pN"])) > 0.5


def _assert_same_fields(serial, parallel):
    """Same steps, points, cells and field values; nodes numbered differently, so compare sorted."""
    sa, sb = list(read_series(serial / "fields" / "surface.xdmf")), list(read_series(parallel / "fields" / "surface.xdmf"))
    assert [t for t, _ in sa] == pytest.approx([t for t, _ in sb], rel=1e-12)
    for (_, a), (_, b) in zip(sa, sb):
        assert a.points.shape == b.points.shape and a.cells.shape == b.cells.shape
        assert a.cell_type == b.cell_type == "triangle6"
        # each cell as the sorted coordinates of its six nodes, cells sorted: a numbering-free comparison
        def cell_keys(s):
            keys = np.round(s.points[s.cells].reshape(len(s.cells), -1), 6)
            return keys[np.lexsort(keys.T[::-1])]

        assert np.array_equal(cell_keys(a), cell_keys(b))
        order_a = np.lexsort(np.round(a.points, 6).T[::-1])
        order_b = np.lexsort(np.round(b.points, 6).T[::-1])
        np.testing.assert_allclose(b.points[order_b], a.points[order_a], rtol=0, atol=1e-8)
        for name in a.point_data:
            np.testing.assert_allclose(b.point_data[name][order_b], a.point_data[name][order_a], rtol=0,
                                       atol=1e-8 * max(1.0, np.abs(a.point_data[name]).max()), err_msg=name)
        for name in a.cell_data:
            assert np.sort(b.cell_data[name]) == pytest.approx(np.sort(a.cell_data[name]), rel=RTOL, abs=1e-10)


def test_height_control_two_processes_match_serial(run_constrict, tmp_path):
    serial, parallel = _serial_and_parallel(run_constrict, tmp_path, ["--set", "loading.height_max=1"])
    _assert_same_series(serial, parallel)
    _assert_same_fields(serial, parallel)
    # profile_3d.csv: every node of the last surface, gathered on rank 0
    assert len(_rows(parallel / "profile_3d.csv")) == len(_rows(serial / "profile_3d.csv"))


def test_force_control_two_processes_match_serial(run_constrict, tmp_path):
    serial, parallel = _serial_and_parallel(run_constrict, tmp_path, [
        "--set", "loading.control=force", "--set", "loading.force_max=1", "--set", "fem.initial_step=1"])
    _assert_same_series(serial, parallel)
    _assert_same_fields(serial, parallel)
