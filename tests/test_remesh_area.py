"""A remesh of a fixed-area shell keeps its area change, not the area number, and its clamped edges where
they were (solvers/remesh.py ``remesh``).

With ``geometry.tension = "area"`` the constraint is A(u) = A₀, A₀ measured by the first mesh on the
unpinched surface. Another mesh measures the same surface differently where its boundary nodes differ
(without ``fem.exact_edges`` the clamped edges' mid-edge nodes sag along the chart's chords), and the
fixed-area neck is stiff in area: holding the old number made a remesh add or take area in the interior
that the state did not have. Measured on the CI tube (8/2 nm, L = 40 nm) remeshed at a collar radius of
19.75 nm, before the edges were fixed (below): the new mesh measured the moved surface at 4998.03 nm², the
old one at 5012.18 nm² (−14.1 nm², −0.28 %); held to the old number, the remeshed tube's line load was
13.6 % above the unremeshed one a step later (`constrict run neck3d_buckling_ci --set
fem.remesh_quality=0.99`: remeshed after every step).

Most of that difference was a defect of the transfer: the new chart's boundary nodes took the old surface
on the old chart's edge *circle*, which at the inner edge (a hole) lies inside the old boundary cells, so
the remeshed top edge left z = L (39.850–40 nm with exact edges). Now they take it on the old edge's chords
(:class:`geometry.transfer.ChartEdge`), and the two meshes differ by the outer edge's sag alone (1.63 nm²
here).

Here the CI tube (whose forms the CI run has compiled) is squeezed to 19.75 nm, remeshed with the study's
size rule and solved again at the same collar radius, once with the area change carried and once with the
old number held. The first must give the state it had, to the change of discretisation, and come nearer
the state that a fresh mesh of the same kind (the remesh's chart and sizes, on the exact cylinder) finds
on its own; the second is off by the area stiffness times the 1.63 nm². And on the unpinched tube with
exact edges, a remesh must leave both clamped edges and the area where they were.
"""
from __future__ import annotations

import pytest
from mpi4py import MPI

from constrict.config import load_config

RADIUS = 19.75        # nm, the collar radius of the remesh


@pytest.fixture(scope="module")
def squeezed_tube():
    from studies import neck3d

    cfg = load_config("neck3d_buckling_ci")
    return cfg, _squeezed(neck3d.build_model(cfg, comm=MPI.COMM_SELF))


def _squeezed(model):
    model.set_control("pressure")
    assert model.solve_at(0.0).converged
    model.set_control("radius")
    for radius in (0.5 * (20.0 + RADIUS), RADIUS):
        assert model.solve_at(radius).converged
    return model


def _fresh(cfg, model):
    """The remesh's kind of mesh (its conformal chart and sizes) on the exact unpinched cylinder, squeezed."""
    import numpy as np
    from geometry import surfaces
    from solvers.remesh import model_on_profile
    from studies import neck3d

    f, s_ring, size = cfg.fem, cfg.collar.position, neck3d._size_of_distance(cfg)
    fresh = model_on_profile(model, surfaces.RevolvedProfile.cylinder(cfg.geometry.radius, cfg.geometry.tube_length),
                             s_ring, lambda s: size(np.abs(s - s_ring)), f.neck_elements_around, None, f.mesh_symmetry,
                             slaved_midedges=f.remesh_slaved_midedges, mesh_equation=f.remesh_mesh_equation)
    return _squeezed(fresh)


def _remeshed(cfg, model, hold_number: bool):
    from solvers.remesh import remesh, settle
    from studies import neck3d

    f = cfg.fem
    new, _ = remesh(model, neck3d._size_of_distance(cfg), f.neck_elements_around, f.remesh_transfer,
                    f.mesh_symmetry, slaved_midedges=f.remesh_slaved_midedges, mesh_equation=f.remesh_mesh_equation)
    if hold_number:
        new.reference_area = model.reference_area
    result = settle(new, RADIUS)
    assert result.converged, result.reason_name
    return new


def test_a_remesh_keeps_the_area_change_of_a_fixed_area_tube(squeezed_tube):
    """Measured (2026-12-24): tension −1.4853 pN/nm and line load 1.7555 pN/nm before the remesh (8,688
    dofs; 14,112 after); with the area change carried (1.634 nm² less) −1.4467 and 1.7214 (−1.9 %); with the
    old number held −1.5205 and 1.7929 (+4.2 % from the carried state); the fresh mesh (14,208 dofs)
    −1.4036 and 1.6890. Before the edges were fixed the carried state was −1.4581, 1.7297 and the held one
    −2.0715, 2.3205 (14.1 nm² apart): the tension's shift per nm² is the same, 0.044 pN/nm."""
    from solvers.newton import assemble_scalar

    cfg, model = squeezed_tube
    before = model.record()
    carried = _remeshed(cfg, model, hold_number=False)
    held = _remeshed(cfg, model, hold_number=True)
    rows = {"before": before, "carried": carried.record(), "held": held.record(),
            "fresh": _fresh(cfg, model).record()}
    for name, rec in rows.items():
        print(f"{name}: tension {rec['tension_pN_per_nm']:.5f} pN/nm, line load {rec['line_load_pN_per_nm']:.5f} "
              f"pN/nm, collar radius {rec['collar_radius_nm']:.6f} nm")
    assert carried.num_dofs != model.num_dofs                 # another mesh, not the same one again
    # the reference moved by the change of discretisation, and the transferred state met it
    shift = carried.reference_area - model.reference_area
    print(f"reference area {model.reference_area:.4f} nm², carried {carried.reference_area:.4f} nm²")
    assert abs(shift) > 1.0                                    # nm²: the two meshes measure the surface apart
    assert assemble_scalar(carried.scalar_forms["area"]) == pytest.approx(carried.reference_area, rel=1e-9)
    for rec in rows.values():
        assert rec["collar_radius_nm"] == pytest.approx(RADIUS, abs=1e-6)
    t0, p0 = before["tension_pN_per_nm"], before["line_load_pN_per_nm"]
    # carried: the same state, to the change of discretisation (measured 2.6 % in tension, 1.9 % in line load)
    assert rows["carried"]["tension_pN_per_nm"] == pytest.approx(t0, rel=0.03)
    assert rows["carried"]["line_load_pN_per_nm"] == pytest.approx(p0, rel=0.025)
    # and between the first mesh's state and the fresh mesh's (line load measured 1.9 % off the fresh
    # one, the first mesh 3.9 %): the new mesh's discretisation, not a change of the state
    for key in ("tension_pN_per_nm", "line_load_pN_per_nm"):
        ends = sorted((before[key], rows["fresh"][key]))
        assert ends[0] < rows["carried"][key] < ends[1], key
    # held: the area the new mesh does not see is forced into the tube, and its tension falls (measured
    # by 0.074 pN/nm, 0.045 per nm² of the shift)
    held_shift = rows["carried"]["tension_pN_per_nm"] - rows["held"]["tension_pN_per_nm"]
    assert 0.03 * abs(shift) < held_shift < 0.06 * abs(shift)
    assert rows["held"]["line_load_pN_per_nm"] > 1.02 * rows["carried"]["line_load_pN_per_nm"]


def test_a_remesh_leaves_the_clamped_edges_where_they_were():
    """The unpinched CI tube with ``fem.exact_edges`` (edges on the exact circles: area 5026.5533 nm²,
    2πRL = 5026.5482) remeshed. Measured: the top edge's nodes at z = 40 nm to 1.4e-14 (on the old edge's
    circle: 39.850–40 nm), the new mesh's area 4.5e-4 nm² from the old (on the circle: −12.52 nm²)."""
    import numpy as np
    from dolfinx import fem

    from constrict import compat
    from geometry import charts
    from solvers.remesh import _area, remesh
    from studies import neck3d

    cfg = load_config("neck3d_buckling_ci", ["fem.exact_edges=true"])
    model = neck3d.build_model(cfg, comm=MPI.COMM_SELF)
    model.set_control("pressure")
    assert model.solve_at(0.0).converged
    f = cfg.fem
    new, _ = remesh(model, neck3d._size_of_distance(cfg), f.neck_elements_around, f.remesh_transfer,
                    f.mesh_symmetry, slaved_midedges=f.remesh_slaved_midedges, mesh_equation=f.remesh_mesh_equation)
    assert new.num_dofs != model.num_dofs
    for tag, height in ((charts.INNER, cfg.geometry.tube_length), (charts.OUTER, 0.0)):
        nodes = fem.locate_dofs_topological(new.V_u, 1, compat.tag_indices(new.chart.facet_tags, tag))
        x = new.positions()[np.asarray(nodes)]
        assert np.abs(x[:, 2] - height).max() < 1e-9
        # the old edge is a P2 curve through the circle's points: within h³-small of it
        assert np.abs(np.hypot(x[:, 0], x[:, 1]) - cfg.geometry.radius).max() < 5e-4
    assert _area(new) == pytest.approx(_area(model), abs=1e-2)


def test_a_remesh_settled_by_the_flow_first_lands_where_the_homotopy_does(squeezed_tube):
    """Measured (2026-12-24): 8 Newton iterations by the homotopy, 6 by the flow (3 flow steps), 11 by the
    fallback (the flow's one step, then the homotopy); line load 1.72144 pN/nm for all three.

    ``settle(..., flow_first=True)`` (``fem.remesh_settle = "flow"``): the viscous flow from the transferred
    state, and the homotopy only where the flow fails. On the stable round tube both must end on the same
    equilibrium of the new mesh (it is the only one near): the flow's, the homotopy's, and the homotopy's after a
    flow that cannot finish (one step, no frictionless check: the fallback, which must start from the transferred
    state with its own N̂ and anchor, not the flow's)."""
    import numpy as np
    from solvers.relaxation import RelaxationRules
    from solvers.remesh import remesh, settle
    from studies import neck3d

    cfg, model = squeezed_tube
    f = cfg.fem

    def settled(**how):
        new, _ = remesh(model, neck3d._size_of_distance(cfg), f.neck_elements_around, f.remesh_transfer,
                        f.mesh_symmetry, slaved_midedges=f.remesh_slaved_midedges,
                        mesh_equation=f.remesh_mesh_equation)
        result = settle(new, RADIUS, **how)
        assert result.converged, result.reason_name
        rec = new.record()
        print(f"{how}: {result.iterations} Newton iterations, line load {rec['line_load_pN_per_nm']:.9f} pN/nm, "
              f"tension {rec['tension_pN_per_nm']:.9f} pN/nm")
        u = new.w.x.array[new.map_u].reshape(-1, 3)
        return rec, u.copy(), new.N.x.array.reshape(-1, 3)[: len(u)].copy()

    homotopy, u_homotopy, normal = settled()
    flow, u_flow, _ = settled(flow=RelaxationRules(initial=0.01), flow_first=True)
    fallback, u_fallback, _ = settled(flow=RelaxationRules(initial=0.01, max_steps=1), flow_first=True)
    motion = np.abs(np.sum(u_homotopy * normal, axis=1)).max()
    for rec, u in ((flow, u_flow), (fallback, u_fallback)):
        du = u - u_homotopy
        across = np.abs(np.sum(du * normal, axis=1)).max()
        print(f"largest |Δu·N̂| {across:.3e} nm, |Δu| {np.linalg.norm(du, axis=1).max():.3e} nm "
              f"(the state's normal motion on the new mesh {motion:.3e} nm)")
        for key in ("line_load_pN_per_nm", "tension_pN_per_nm", "collar_radius_nm"):
            assert rec[key] == pytest.approx(homotopy[key], rel=1e-6), key
    # measured: the flow's state 3.6e-8 nm from the homotopy's along N̂ (line load 6e-8 relative), its
    # vertices 1.1e-5 nm apart along the surface (the normal mesh equation keeps each route's tangential
    # positions; elements are 1-2 nm); the fallback's state is the homotopy's to the last bit
    du = u_flow - u_homotopy
    assert np.abs(np.sum(du * normal, axis=1)).max() < 1e-6
    assert np.linalg.norm(du, axis=1).max() < 1e-4
    assert np.linalg.norm(u_fallback - u_homotopy, axis=1).max() < 1e-12
