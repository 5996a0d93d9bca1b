"""Issue #7, the whole tubule in 3D: `constrict run neck3d_tubule_quick` against its axisymmetric twin.

The reference surface is the axisymmetric model's unpinched whole tubule (flat edge r = 60 nm at z = 0, the
tube pulled out of it to a 1 nm tip hole held at z = 100 nm) revolved, both edges clamped (the twin's
``height = "fixed"``), tension reservoir; the collar a band in the current height at z = 50 nm on the tube,
along the normal (the twin's ``measure = "spatial"``). Quick config: the 4/1 nm mesh, collar radius from the
unpinched 19.0 nm to 15 nm in one step of 4 nm, re-solved with N̂ moved to the state's normal (the same state
as after two steps of 2 nm, to 3e-7).

Measured (benchmarks/neck3d_tubule.md): unpinched collar radius 19.0053 nm against the twin's 19.0303 nm
(−0.13 %), a discretisation error of the free tube's radius (8/2 nm: −0.44 %, 6/1.5: −0.31 %); line
load at 15 nm 0.33345 pN/nm against the twin's 0.33682 (−1.00 %). The bounds are the issue's quick-mesh 2 %
for the line load and, for the unpinched radius, 0.25 %: this mesh's error with the margin that two gmsh
versions' meshes differ by (the base: 0.02 %). Debian 13 passes them too. One process and two give the same
rows to 12 digits (benchmarks/neck3d_tubule.md).
"""
from __future__ import annotations

import pytest

from conftest import neck3d_study


@pytest.fixture(scope="module")
def tubule_run(run_constrict, tmp_path_factory):
    out = tmp_path_factory.mktemp("tubule3d") / "run"
    return (out, *neck3d_study(run_constrict, out, "neck3d_tubule_quick"))


def test_unpinched_3d_tubule_is_the_axisymmetric_equilibrium(tubule_run):
    _, summary, rows, twin = tubule_run
    assert summary["case"] == "tubule" and summary["stopped"] == ""
    first = rows[0]
    assert float(first["line_load_pN_per_nm"]) == 0.0
    assert float(twin[0]["collar_radius_nm"]) == pytest.approx(19.0303, abs=1e-4)     # the tube, not the flat edge
    assert float(first["collar_radius_nm"]) == pytest.approx(float(twin[0]["collar_radius_nm"]), rel=2.5e-3)
    assert float(first["tension_pN_per_nm"]) == 0.2         # the reservoir
    # the tip held at 100 nm pulls the tube: the twin's axial force, 50.06 pN for the 1 nm hole
    assert float(first["axial_force_pN"]) == pytest.approx(50.06, rel=0.01)


def test_3d_tubule_line_load_matches_the_axisymmetric_twin(tubule_run):
    out, _, rows, _ = tubule_run
    last = rows[-1]
    assert float(last["collar_radius_nm"]) == pytest.approx(15.0, abs=1e-6)
    load, axisym = float(last["line_load_pN_per_nm"]), float(last["axisym_line_load_pN_per_nm"])
    assert axisym == pytest.approx(0.33682, rel=1e-3)       # the twin of the 3D problem (fixed tip, spatial band)
    assert load == pytest.approx(axisym, rel=0.02)
    for r in rows[1:]:
        assert float(r["relax_change"]) <= 1e-4               # every step's normal passes converged
        assert int(r["relax_iterations"]) > 0
        # the neck sits at the collar: no narrower parallel within the window
        assert float(r["pinch_radius_nm"]) == pytest.approx(float(r["collar_radius_nm"]), rel=0.02)
        # the round neck stays round (no symmetric mesh: the mesh's own imperfection only)
        assert max(float(r[f"mode{n}_amplitude"]) for n in range(1, 7)) < 1e-2
    assert (out / "figures" / "neck3d_curves.png").stat().st_size > 10_000      # with the twin's curve
