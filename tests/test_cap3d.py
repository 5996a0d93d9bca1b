"""Issue #7, the cap in 3D (not yet verified against its twin: benchmarks/neck3d_cap.md): what holds.

The hemisphere R = 20 nm on a clamped rim (z = 0), its pole a 1 nm hole held on the axis with its normal
held and free to rise, area fixed (``benchmarks/neck3d_cap_quick.toml``, 4 nm, 1 nm at the collar ring at
z = 10 nm). The unpinched state must be the discrete equilibrium of the revolved exact hemisphere: Λ = 0 and
a collar radius √(R² − z_c²) = 17.3205 nm up to the discretisation. Measured (Debian 12): converged at
|F| = 4e-7 pN, collar radius 17.3254 nm (+0.028 %), Λ = 0.0073 pN/nm, the ring's n = 1 amplitude 2.2e-4
(a 0.004 nm sideways shift: the mesh is not symmetric), n = 2..6 below 2e-5.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from constrict.config import load_config

CONFIG = Path(__file__).resolve().parents[1] / "benchmarks" / "neck3d_cap_quick.toml"


def test_unpinched_3d_cap_is_the_hemisphere():
    from studies import neck3d

    cfg = load_config(CONFIG)
    model = neck3d.build_model(cfg)
    first = model.solve_at(0.0)
    assert first.converged, first.reason_name
    assert model.residual_norm() < cfg.fem.newton_atol
    rec = model.record()
    exact = math.sqrt(cfg.geometry.radius ** 2 - cfg.collar.position ** 2)
    assert rec["collar_radius_nm"] == pytest.approx(exact, rel=1e-3)
    assert abs(rec["tension_pN_per_nm"]) < 0.01                   # exact 0; the discrete 0.0073
    assert rec["mode1_amplitude"] < 5e-4 and max(rec[f"mode{n}_amplitude"] for n in range(2, 7)) < 1e-4
    assert abs(rec["area_error"]) < 1e-10                         # the area constraint holds
