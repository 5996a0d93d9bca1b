"""Issue #7, the base in 3D: `constrict run neck3d_base_quick` against its axisymmetric twin.

The reference surface is the axisymmetric model's unpinched base (flat edge r = 60 nm, tube end at
z = 80 nm) revolved, both edges clamped (the tube end's radius held: the twin's ``tube_end = "fixed"``),
tension reservoir; the collar a band in the current height at z = 12.5 nm, along the normal (the twin's
``measure = "spatial"``). Quick mesh: 8 nm, 2 nm at the collar (14,754 dofs), collar radius 31 -> 20 nm in
two steps of 5.5 nm, each re-solved with N̂ moved to the state's normal (fem.normal_passes: the state does
not depend on the step).

Measured with the collar ring held by k_r = 1e4 pN/nm (``fem.ring_stiffness``, 2026-12-18): unpinched
collar radius 31.0093 nm on Debian 12 and 31.0151 on Debian 13 (their gmsh versions mesh differently)
against the twin's 30.9682 (+0.13 %, +0.15 %; the 4/1 nm mesh +0.043 %: a discretisation error, falling
3× as h halves); line load at 20 nm 0.31596 and 0.31569 pN/nm against 0.31024 (+1.85 %, +1.76 %).
Before, with k_r = 100, the ring sat 8.9e-3 nm above the collar height unpinched and measured the radius
there (benchmarks/neck3d_cap.md): 31.0013 nm (+0.11 %), line load +1.18 % (the 4/1 nm mesh +0.51 %,
2.83/0.71 nm +0.33 %). The bounds are the issue's quick-mesh 2 % and, for the unpinched radius, 0.25 %:
this mesh's discretisation error on both systems, with the margin their meshes differ by. On two
processes (slow test; measured with k_r = 100) every row agrees to 2e-13.
"""
from __future__ import annotations

import csv

import pytest

from conftest import neck3d_study


@pytest.fixture(scope="module")
def base_run(run_constrict, tmp_path_factory):
    out = tmp_path_factory.mktemp("base3d") / "run"
    return (out, *neck3d_study(run_constrict, out, "neck3d_base_quick"))


def test_unpinched_3d_base_is_the_axisymmetric_equilibrium(base_run):
    _, summary, rows, twin = base_run
    assert summary["case"] == "base" and summary["stopped"] == ""
    first = rows[0]
    assert float(first["line_load_pN_per_nm"]) == 0.0
    assert float(first["collar_radius_nm"]) == pytest.approx(float(twin[0]["collar_radius_nm"]), rel=2.5e-3)
    assert float(first["collar_radius_nm"]) > 30.9          # the flared junction, not the tube's 17.6 nm
    assert float(first["tension_pN_per_nm"]) == 0.2         # the reservoir


def test_3d_base_line_load_matches_the_axisymmetric_twin(base_run):
    out, summary, rows, twin = base_run
    last = rows[-1]
    assert float(last["collar_radius_nm"]) == pytest.approx(20.0, abs=1e-6)
    load, axisym = float(last["line_load_pN_per_nm"]), float(last["axisym_line_load_pN_per_nm"])
    assert axisym == pytest.approx(0.31024, rel=1e-3)       # the twin of the 3D problem (fixed end, spatial band)
    assert load == pytest.approx(axisym, rel=0.02)
    assert float(last["line_load_rel_diff"]) == pytest.approx(load / axisym - 1.0, rel=1e-6)
    for r in rows[1:]:
        assert float(r["relax_change"]) <= 1e-4               # every step's normal passes converged
        assert int(r["relax_iterations"]) > 0
        # the neck sits at the collar (the twin's has no narrower parallel there); this mesh measures it
        # 1.3 % inside the ring at 20 nm
        assert float(r["pinch_radius_nm"]) == pytest.approx(float(r["collar_radius_nm"]), rel=0.02)
    assert (out / "figures" / "neck3d_curves.png").stat().st_size > 10_000      # with the twin's curve


@pytest.mark.slow       # 2.5 more minutes
def test_base_on_two_processes_gives_the_serial_series(base_run, run_constrict, tmp_path):
    """`mpirun -n 2`: every row of the series equal to the serial one (measured: 2e-13 relative), the
    pinch radius on the parallels (a gathered chart field) included."""
    _, _, serial, _ = base_run
    res = run_constrict(["neck3d_base_quick"], tmp_path / "np2", nprocs=2, timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    with open(tmp_path / "np2" / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(serial)
    for r, s in zip(rows, serial):
        for key in ("collar_radius_nm", "line_load_pN_per_nm", "pinch_radius_nm", "bending_energy_pNnm",
                    "internal_energy_pNnm", "axial_force_pN"):
            assert float(r[key]) == pytest.approx(float(s[key]), rel=1e-9, abs=1e-12), key
