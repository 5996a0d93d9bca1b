"""Comparing two ``series_3d.csv`` runs of the 3D neck driver (serial against ``mpirun -n 2``)."""
from __future__ import annotations

import csv

import pytest

#: the per-step physical measures of series_3d.csv that must not depend on the partition
NECK_PHYSICAL = ("line_load_pN_per_nm", "pressure_pN_per_nm2", "collar_radius_nm", "pinch_radius_nm",
                 "bending_energy_pNnm", "axial_force_pN", "ring_max_radius_nm", "ring_min_radius_nm",
                 "min_element_quality", "mean_element_quality", "ring_half_min_width_nm")


def read_series(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def serial_and_parallel(run_constrict, args, tmp_path) -> dict:
    """{1: rows, 2: rows}: ``constrict run args`` on one process and under ``mpirun -n 2``."""
    rows = {}
    for n in (1, 2):
        res = run_constrict(args, tmp_path / f"np{n}", nprocs=n)
        assert res.returncode == 0, f"-n {n}: {res.stderr[-2000:]}"
        rows[n] = read_series(tmp_path / f"np{n}" / "series_3d.csv")
    return rows


def assert_same_series(serial: list[dict], parallel: list[dict], rel: float = 1e-7):
    """Same steps, Newton iterations, physical measures (``rel``), ring Fourier modes (round-off: 1e-7
    absolute), stability verdict and lowest mode (n, and θ to 1e-6)."""
    assert len(serial) == len(parallel) >= 3
    for a, b in zip(serial, parallel):
        assert a["step"] == b["step"] and a["newton_iterations"] == b["newton_iterations"]
        for key in NECK_PHYSICAL:
            assert float(b[key]) == pytest.approx(float(a[key]), rel=rel), (key, a["step"], a[key], b[key])
        for n in range(1, 7):       # round-off level on both (the mesh is the same)
            assert abs(float(b[f"mode{n}_amplitude"]) - float(a[f"mode{n}_amplitude"])) < 1e-7
        # the inertia (MUMPS ICNTL(13) = 1 in parallel) and the lowest mode from the same start vector
        assert a["negative_excess"] == b["negative_excess"] == "0" and a["stable"] == b["stable"] == "1"
        assert a["lowest_mode_n"] == b["lowest_mode_n"]
        assert float(b["lowest_eigenvalue_pN_per_nm3"]) == pytest.approx(float(a["lowest_eigenvalue_pN_per_nm3"]),
                                                                          rel=1e-6)
