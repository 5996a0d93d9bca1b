"""The 3D fluid shell in arbitrary Lagrangian–Eulerian (ALE) statics: the mesh is not the material.

Why (benchmarks/neck3d.md, "Why the quick run stops at 15.5 nm"): on a
Lagrangian mesh of a fluid membrane the area-preserving flows are zero-energy
motions that only a shear stabilisation holds; its bias (+12 % line load
without relaxation), the creep its relaxation lets through (Newton stalls at
a collar radius of 15.5 nm), the tangential modes it leaves in the stability
count (benchmarks/stability.md) and the 100:1 elements a tenfold-narrowed
material neck would need all come from asking the mesh to follow the
material.  In statics a fluid membrane's equilibrium is a condition on its
*shape* only, so here the unknown u ∈ [P2]³ carries two equations per node,
split along a transversal field N̂ (the unit normal of the last converged
state, L2-projected onto [P2]³, unit at the nodes, frozen during a solve):

    physics, tested along N̂:  D Π[(v·N̂) N̂] = 0,
    mesh, tested across N̂:    k ∫ ∇_ξX : ∇_ξ(v − (v·N̂) N̂) dξ = 0        ∀ v,

with the physical potential (uniform tension σ: the "reservoir" of the
axisymmetric model; the collar force has no tangential part, so the tangential
balance ∇_s λ = −f_t of a fluid gives λ ≡ σ)

    Π(u) = ∫ [W(H, K) + σ] dA + Π_IP + Π_edges + P V_c,
    V_c  = ∫ ½ φ(z) (x n_x + y n_y) dA = ∫_Ω φ(z) dV,

Ω the region inside the tube between its (fixed, flat) end sections.  δV_c =
∫ φ(z) n·δx dA, so P V_c is the potential of the collar force −Pφ(z) n per
*current* area: a band in the current height z, along the normal (the
axisymmetric collar of measure "spatial", direction "normal").  It is
conservative, so the Hessian of Π is symmetric.

The test direction must follow the normal inside each element: the discrete
physics residual has a tangential part (P2 is not reparametrisation-
invariant; the interior-penalty consistency term −{M}θ is first-order
sensitive to tangential node motion), and a constant direction per node,
which the normal leaves by O(hκ) over the node's support, mixes a fraction of
it into the shape equation. Measured on the quick mesh (unpinched collar
radius, exact 20 nm): 20.03 nm tested as here, 20.13 nm with every term
tested along the nodal N̂ (a nodal projector applied to the assembled
residual), 20.09 nm with only the edge terms so. The price is the compile:
the model with (v·N̂)N̂-tested edge terms took 519 s to build cold at -O1 (168 s at -O0,
with kernels 4× slower), against 163 s for the whole Lagrangian model.

The mesh equation makes the chart map X(ξ) harmonic in the tangent plane:
the Dirichlet energy ½∫|∇_ξX|² dξ ≥ area, with equality for conformal
maps, so the mesh stays as close to conformal (isotropic elements) as the
fixed chart allows.  N̂ only has to be transversal: Π is invariant under
reparametrisation, so its residual has no tangential part in the continuum
and testing it along N̂ imposes the shape equation wherever n·N̂ ≠ 0; the
residual does not depend on u through N̂, so the Jacobian is exact and
Newton quadratic.

The harmonic equation is soft at the element scale (k(π/h)² ≈ 0.6 pN/nm³ for
k = 1 pN/nm, h = 4 nm), and the discrete energy is strongly indefinite in the
tangential motion of the P2 mid-edge nodes (≈ 4400 negative pivots on the
quick tube, against ≈ 2000 with only the vertices' motion allowed and 6–65
with only the mid-edge nodes'): left to that equation they distorted the
elements until Newton stalled at a collar radius of 14.6 nm; stiffening it
instead (k = 10, 100) held them but pinned the C0 penalty's kinks and biased
the line load by +7.1 % and +9.3 % at 17 nm. So the mid-edge nodes follow a
rule of their own (:class:`MidEdgeRule`: at the midpoint of their edge's
chord, in their tangent plane), and the harmonic equation moves the vertices
only (it is still assembled over all nodes; the rule's stiffness, 100 pN/nm,
dominates it on the mid-edge rows). Measured in benchmarks/ale3d.md.

Options that take the tube further (benchmarks/ale3d.md, "Past 11 nm"; quick mesh). With
``slaved_midedges`` the vertices solve the mesh energy's stationarity with the mid-edge nodes
following their chords (:class:`SlavedMeshEquation`: the mid-edge rows' mesh force moves to their
edge's vertices, by the chain rule) instead of its vertex rows alone; ``mesh_equation`` chooses
the energy (:func:`mesh_energy_density`). Slaved, the harmonic tube reaches 9.44 nm, the
"stretched" one 9.25 nm (line load within 0.02 % of the twin at 10 nm, element quality 0.63 there
against 0.51), the "winslow" one 8.63 nm, against 11.0 nm unslaved; the price is the unpinched
radius, 20.014 nm slaved (stretched, harmonic) and 19.955 nm (winslow) against 20.0007, so the
default stays the harmonic, unslaved mesh. The stretched and Winslow energies need the slaving:
without it the vertices, solving only their own rows while the mid-edge nodes sit off the
energy's optimum, slid along the tube (−8 nm at a collar radius of 17 nm), taking the chart's
refined band away from the collar.

Past what any fixed chart allows: :mod:`solvers.remesh` gives the surface a new conformal chart of its
current shape and moves the state onto it (:meth:`AleShellModel.rebuilt`), which the physics allows
exactly because it depends on the surface only (the tension reservoir, the collar in the current height).

Tension. With ``tension = "reservoir"`` λ ≡ σ is given (the axisymmetric tube of tension "reservoir": area
free). With ``tension = "area"`` the total area is fixed instead, A(u) = A₀, and the uniform tension Λ is one
more unknown (its multiplier): Π above with σ → Λ, and the constraint a :class:`solvers.newton.Border` of
every solve. That is the study's 3D tube (clamped ends, J = 1): a fluid's local incompressibility fixes
only the total area of the shape (the material flows to any area-preserving parametrisation), and the
tangential balance ∇_s λ = 0 makes λ uniform. Squeezing that tube leaves it area to spare: its tension
falls below zero and its ends are pushed apart (the axisymmetric twin: λ = −0.16 pN/nm and an axial force
of +0.6 pN at a collar radius of 17.4 nm, −44 pN at 12.8 nm, from +0.2 and +50 pN unpinched), so it can
buckle: the study's 40 nm tube does, into the n = 2 pair, at a collar radius of 19.02 nm, while the 100 nm
one stays round to 6 nm (benchmarks/ale3d.md, "The study's tube: area fixed"). The stability tangent then
holds the area's gradient as one more constraint row (:meth:`AleShellModel.constraint_rows`).

Normal passes. The discrete state depends on N̂, the last converged state's normal, hence on the step
that led to it: tested along a direction that differs from the state's own normal, the P2 residual's
tangential part (above) enters the shape equation. ``fem.normal_passes`` re-solves each step with N̂ moved
to the state's normal (:meth:`ShellModel.equilibrate`'s passes, :meth:`accept`) until the response changes
by less than ``fem.normal_rtol``: the fixed point N̂ = n(state) does not depend on the path. Measured on the
quick base at a collar radius of 20 nm (benchmarks/neck3d_base.md): 2 nm steps +2.40 % and 0.5 nm steps
+1.14 % from the axisymmetric line load without passes; both +1.18 % with them (2–3 Newton iterations a pass).
On the tube, whose normal turns less under the band, the effect is 2e-4 after a 1 nm step.

The normal mesh equation on the step. The "normal" mesh equation (:func:`mesh_energy_density`) holds the
vertices free of motion across N̂; ``fem.normal_displacement`` says of which displacement. "total": u, from
the reference X0. "step": u − u_a, the anchor u_a moved at each :meth:`accept` to u − t, t = (I − N̂N̂ᵀ)(u − u_a)
with the N̂ of the step just converged (:meth:`_carry_mesh_offset`). So at :meth:`accept` the mesh rows
keep their force (t balances the physics rows' tangential part at the vertices) and drop the step's
motion along N̂, which with "total" turns tangential when N̂ does: the rows then jump by |u| times the
angle N̂ turned. On the tube's buckled branch, where the neck had moved 1.4 nm and the branch is soft, that
jump was 40.6 pN at the start of every step, whatever its size, and the step's first update raised |F| to
2287 pN (benchmarks/ale3d.md). Measured on the CI tube's round path (20 → 19.25 nm in 0.25 nm steps):
at each accept the mesh rows change by 0.13 %, 0.23 %, 2.3 % ("total": 2.4 %, 300 %, 150 %), the line
loads within 4.3e-4 of "total"'s. An anchor u_a = u (t dropped) is not enough: the rows then lose their
balancing force at every accept, and the vertices creep by the tangential leak over the rows' stiffness
each step (measured: viscous flows from the buckled branch's saddles, an accept per flow step, failed
after 6–9 steps at any friction). The mesh then depends on the path, as any ALE mesh's tangential
placement does; the remesh trigger keeps its quality.

Steps by a flow. On the tube's buckled branch the softest mode has θ ≈ 1e-4 pN/nm³ (the round tube's
2.6e-2), and from a state there every step failed, whatever its size, its first update large along that
mode ("residual not finite", or a failed factorization; measured on the 4/1 nm mesh at 18.50 nm).
``fem.step_flow`` c₀ > 0 makes such a step a viscous flow instead (:func:`solvers.relaxation.relax`:
implicit Euler steps c M Δu + F = 0 under the step's constraints, the friction lowered as the flow
settles, then a frictionless solve): J + cM damps the soft mode, and the step ends at an equilibrium of
the model itself, as a Newton step does.

The turn held. That softest mode is the buckled neck's turn about the axis (its normal part 0.994 of
ẑ × x's; free on the exact tube, 1e-4 pN/nm³ on the 8-fold mesh), and a Newton update along it turns
the neck along the turn's tangent, off the circle it turns on. ``fem.phase_condition`` holds the turn
in :meth:`AleShellModel.equilibrate`'s solves (a phase condition, solvers/phase.py: one more border,
its multiplier the holding torque) and then solves without it from the held solution
(:meth:`AleShellModel._pinned_solve`), so the state is the model's own equilibrium; the homotopy of a
remesh holds it throughout (:meth:`AleShellModel.turn_held`). Measured on the 4/1 mesh at 18.50 nm, the
step to 18.25 nm that Newton alone cannot do: 4 + 7 iterations (31 s), against a flow of 55 (338 s).
On a mirrored mesh (``fem.mesh_mirror``, solvers/mirror.py) the branch keeps a mirror plane of the mesh
instead, and the turn, antisymmetric about it, takes no part in the solves: there the held and the free
solve are one (measured: the same states to 1e-10 with and without the condition).

The collar ring's nodes follow a rule too (:class:`RingRule`: at the collar's height z_c): radius
control holds their mean radius, and the band acts at the current height, so the ring must stay
under the band, whatever the mesh equation does along the tube.

Stability (``stability_tangent``): the state is a minimum of Π over shapes, and in this model a
shape change δa N̂ carries the tangential motion its mesh rules give it: δu ∈ ker C, C the mesh rows
of the Newton Jacobian (the harmonic equation, the mid-edge and ring rules; two rows per free node
in its tangent plane). "reduced" counts the negative pivots of the saddle point
[[Hess Π, Cᵀ], [C, 0]] (Hess Π symmetric: a conservative load), which exceed C's rows by the
number of energy-lowering shape changes (:class:`solvers.stability.ReducedInertia`): no parameter
enters. With the "normal" mesh equation ker C has a nodal basis Z (:meth:`AleShellModel.mesh_rule_kernel`:
a vertex moves along N̂, a mid-edge node along N̂ and with its chord), and the same count is that of ZᵀHZ,
a third of the unknowns with no constraint rows (``stability_basis`` "nodal", the default where it
applies): measured on the short tube (benchmarks/stability.md) the same θ to 5–7 digits and the same
counts, at 0.6–0.8 of one Newton iteration against 1.8–4.4 for the saddle point (24k–53k dofs; 1.0
on the whole tubule, whose nine-block Hessian's assembly is most of it). The older "penalty" tangent, Hess Π + k_t ∫|δu − (δu·n)n|² dA, lifts every tangential motion, the part
a shape change needs as well, so its verdict and θ depend on k_t. Measured at a collar radius of
11.2 nm (quick mesh; benchmarks/ale3d.md): "penalty" counts 109 tangential negatives at k_t = 100
pN/nm³ and none at 10⁴, with lowest θ 1.73e-3 and 2.33e-3 pN/nm³; "reduced" counts none, θ 1.67e-3
pN/nm³ (the n = 1 pair in both). Stable
when the negative pivots equal C's rows ("reduced") or zero ("penalty"), plus one under radius
control (the bordered constraint).
"""
from __future__ import annotations

import contextlib
import dataclasses
import logging
import math

import numpy as np
import ufl
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from petsc4py import PETSc

from constrict import compat
from solvers.newton import Border, BorderedNewton, NewtonResult, NewtonSolver, assemble_scalar
from solvers.split_forms import SplitBilinearForm
from solvers.shell3d import (PETSC_PREFIX, BandLoad, ShellModel, chart_measures, collar_measure, element_sizes,
                             shell_surface)
from weakforms import collar as collar_band
from weakforms import helfrich as hf

__all__ = ["SpatialCollar", "MidEdgeRule", "RingRule", "AleShellModel", "SlavedMeshEquation", "STABILITY_TANGENTS",
           "STABILITY_BASES", "turn_towards",
           "MESH_EQUATIONS", "NORMAL_DISPLACEMENTS", "TENSIONS", "mesh_energy_density"]

log = logging.getLogger(__name__)

#: the tangents of :meth:`AleShellModel.stability` (module docstring, "Stability")
STABILITY_TANGENTS = ("reduced", "penalty")
#: how the "reduced" tangent is restricted to the mesh rules' kernel (:attr:`AleShellModel.stability_reduction`)
STABILITY_BASES = ("nodal", "saddle")
#: the mesh energies of :func:`mesh_energy_density`
MESH_EQUATIONS = ("harmonic", "stretched", "winslow", "normal")
#: what the "normal" mesh equation holds along N̂ (:meth:`AleShellModel._mesh_displacement`)
NORMAL_DISPLACEMENTS = ("total", "step")
#: k_r of :class:`RingRule` (pN/nm; ``fem.ring_stiffness``'s default: why 1e4 there)
RING_STIFFNESS = 1e4
#: the tension of :class:`AleShellModel` (module docstring, "Tension"): σ given, or the area fixed
TENSIONS = ("reservoir", "area")

#: basix's P2 triangle: dofs 3, 4, 5 sit on the edges (1, 2), (0, 2), (0, 1) of the vertex dofs 0, 1, 2
_P2_EDGE_VERTICES = ((1, 2), (0, 2), (0, 1))


def mesh_energy_density(kind: str, x, xi, stretch=None, length: float = 20.0, displacement=None,
                        reference_density=None, cell_size=None):
    """The mesh energy per chart area and unit stiffness k (nm²); the chart ξ a planar annulus about 0.

    "harmonic": ½|∇_ξX|², the Dirichlet energy of the map chart → surface (conformally invariant in ξ;
    ≥ the area, equal for a conformal map). On a surface of revolution its harmonic maps satisfy
    m′² − r² = C along the chart's log-radius t = ln ρ (m the meridian's arc length): C > 0 once the
    surface's conformal modulus ∫dm/r exceeds the chart's, and the meridional stretch √(1 + C/r²)
    of the elements is then worst where r is smallest, at the neck (benchmarks/ale3d.md).

    "stretched": ½(|∂_ρX|²/a + a|∂_⊥X|²), with ∂_ρ, ∂_⊥ the chart's radial and azimuthal
    derivatives and ``stretch`` a > 0: the Dirichlet energy of the map from the chart with the
    metric ρ²(a² dt² + dφ²), the chart stretched by a along its meridians. On a surface of
    revolution (a = a(t)) m′ = a r solves its Euler–Lagrange equation d/dt(m′/a) = a r dr/dm: the
    elements' meridional/azimuthal aspect is a, wherever ∫a dt equals the surface's ∫dm/r
    (otherwise m′² = a²(r² + C)). a ≡ 1 is "harmonic". :class:`AleShellModel` makes a ≈ 1 where
    the neck is narrow and > 1 along the wide tube, so the surplus modulus is taken up where the
    shape varies slowly and the neck's elements stay isotropic.

    "winslow": ½ℓ²|∇_ξX|²/(ρ²J), J = dA/dξ: the Dirichlet energy of the *inverse* map, surface →
    the flat cylinder (ln ρ, φ) (Winslow 1966; scale-free, ≥ 2ℓ², equal for a conformal map). A
    harmonic map into a flat convex target is unique (Radó–Kneser–Choquet), where "harmonic" and
    "stretched" map into the surface itself, whose shoulders (K > 0) soften them. On a surface of
    revolution its minimiser is t ∝ ∫dm/r (Beltrami identity of ∫(m′/r + r/m′) dt): the same
    aspect m′/r everywhere. ℓ (``length``, nm) makes its shear stiffness on a cylinder of radius ℓ
    that of "harmonic" with the same k.

    "normal": ½(π/h)²|u|² J₀, u = ``displacement``, J₀ = dA₀/dξ (``reference_density``), h the
    reference cell size (``cell_size``): tested across N̂ its stationarity is ∫(π/h)² u·(v − (v·N̂)N̂) dA₀
    = 0, integrated at the vertices only (:class:`AleShellModel`): no tangential motion of the vertices;
    the mid-edge nodes stay on their chords (:class:`MidEdgeRule`). So the nodes move along N̂ only and
    the mesh stays the reference's (a fresh conformal chart of the current surface, :mod:`solvers.remesh`)
    as seen along the normal. No soft mode: the rows are a lumped mass, weighted to the stiffness k(π/h)²
    that "harmonic" has at the element scale (with 1/(1 nm)² instead of (π/h)² the rows at the 1 nm
    collar cells were 6× softer than that, and the physics rows' indefinite tangential leak made Newton
    diverge). A neck narrowing by a factor f shrinks its elements by f around and not along the meridian,
    so it needs remeshing (the quality trigger), where "harmonic" spreads the change along the tube.
    """
    grad = ufl.grad(x)
    if kind == "harmonic":
        return 0.5 * ufl.inner(grad, grad)
    if kind == "stretched":
        rho = ufl.sqrt(xi[0] ** 2 + xi[1] ** 2)
        radial = grad * ufl.as_vector([xi[0] / rho, xi[1] / rho])
        azimuthal = grad * ufl.as_vector([-xi[1] / rho, xi[0] / rho])
        return 0.5 * (ufl.dot(radial, radial) / stretch + stretch * ufl.dot(azimuthal, azimuthal))
    if kind == "winslow":
        J = ufl.sqrt(ufl.det(grad.T * grad))
        return 0.5 * length ** 2 * ufl.inner(grad, grad) / ((xi[0] ** 2 + xi[1] ** 2) * J)
    if kind == "normal":
        return 0.5 * (math.pi / cell_size) ** 2 * ufl.dot(displacement, displacement) * reference_density
    raise ValueError(f"unknown mesh equation {kind!r}; one of {MESH_EQUATIONS}")


def turn_towards(n: np.ndarray, x: np.ndarray, anchors: np.ndarray, length: float, target) -> None:
    """N̂ ∝ (1 − w) n + w t near a set of points: w = exp(−(d/ℓ)²), d the distance (nm) from each node at
    ``x`` (nodes × 3) to the nearest of ``anchors`` (all processes' points × 3), ℓ = ``length``;
    t = ``target(nearest)``, unit per node (``nearest``: the index of each node's nearest anchor), turned to
    the side of n. ``n`` (nodes × 3, unit) changed in place; nothing when there are no anchors."""
    if not len(anchors) or length <= 0.0:
        return
    from scipy.spatial import cKDTree

    distance, nearest = cKDTree(anchors).query(x)
    t = target(nearest)
    t *= np.where(np.einsum("ij,ij->i", t, n) < 0.0, -1.0, 1.0)[:, None]
    weight = np.exp(-(distance / length) ** 2)[:, None]
    turned = (1.0 - weight) * n + weight * t
    n[:] = turned / np.linalg.norm(turned, axis=1)[:, None]


def _global_nodes(V) -> np.ndarray:
    """The global node number of each local node (owned, then ghosts) of the blocked space V."""
    index_map = V.dofmap.index_map
    local = np.arange(index_map.size_local + index_map.num_ghosts, dtype=np.int32)
    return index_map.local_to_global(local).astype(PETSc.IntType)


class SpatialCollar(BandLoad):
    """The collar band in the current height: force −P φ(z − z_c) n per current area (pN/nm²).

    ``position`` z_c (nm), ``width`` h and ``edge_width`` w of :func:`weakforms.collar.band_ufl`
    (∫φ dz = h, so a straight tube takes the line load P·h).  Potential P V_c
    (module docstring); ``direction`` is always "normal".
    """

    direction = "normal"

    def __init__(self, mesh, position: float, width: float, edge_width: float, side: str = "centred",
                 nominal_height: float = 1.0, direction: str = "normal"):
        if direction != "normal":
            raise ValueError(f"the ALE collar pushes along the normal (direction 'normal'), got {direction!r}")
        super().__init__(mesh, position, width, edge_width, nominal_height)
        self.side = side

    def density(self, x):
        """φ(z − z_c) at the current position x (UFL)."""
        return collar_band.band_ufl(x[2] - self.position, self.width, self.edge_width, self.side)

    def energy(self, x, kin, dx, pressure=None):
        """P V_c = P ∫ ½ φ(z) (x n_x + y n_y) dA, per chart area (n dA/dξ = a1 × a2)."""
        P = self.pressure if pressure is None else pressure
        c = kin.normal * kin.area_density
        return P * 0.5 * self.density(x) * (x[0] * c[0] + x[1] * c[1]) * dx


class MidEdgeRule:
    """The mesh rule of the P2 mid-edge nodes: each sits, in its tangent plane, at the midpoint of its
    edge's chord. The tangential part of d_m = x_m − ½(x_a + x_b) vanishes (a, b the edge's vertices),
    imposed by the nodal force k_e (I − N̂_m N̂_mᵀ) d_m on the node's rows (``stiffness`` k_e, pN/nm),
    with N̂ the splitting field; it has no part along N̂_m, so the shape equation is not touched, and
    the vertices keep the harmonic mesh equation.

    Why (benchmarks/ale3d.md, "Why Newton stopped at 14.6 nm"): the discrete Helfrich energy with the
    C0 interior penalty is strongly indefinite in the tangential motion of the mid-edge nodes (the
    Hessian of the quick tube has ≈ 4400 negative pivots; holding only the mid-edge nodes leaves
    6–65, holding only the vertices ≈ 2000), and the harmonic equation, soft at the element scale,
    let those modes distort the elements until Newton stalled. Held by this rule, the unpinched
    radius is 20.0007 nm (exact 20; 20.036 without) and the line load stays within 0.15 % of the
    axisymmetric twin from 17 to 12 nm, through the old stall (quick mesh). ``stiffness`` 0 turns the
    rule off. Not a form: :class:`solvers.newton.NewtonSolver` ``nodal``.
    """

    def __init__(self, V, X0, w, N, fixed_dofs, stiffness: float = 100.0):
        self.w, self.X0, self.N = w, X0, N
        self.stiffness = float(stiffness)
        dofs = compat.cell_dofs(V)                  # all local cells, ghosts included: (cells, 6)
        edge = {}
        for k, (i, j) in enumerate(_P2_EDGE_VERTICES):
            for m, a, b in zip(dofs[:, 3 + k], dofs[:, i], dofs[:, j]):
                edge[int(m)] = (int(a), int(b))
        fixed = set((np.asarray(fixed_dofs) // 3).tolist())
        index_map = V.dofmap.index_map
        owned = index_map.size_local
        mids = np.array(sorted(m for m in edge if m < owned and m not in fixed), dtype=np.int64)
        self.mids = mids
        self.ends = np.array([edge[m] for m in mids], dtype=np.int64).reshape(-1, 2)
        self.owned, self.fixed = owned, fixed
        self.global_index = _global_nodes(V)
        # the free components of each end vertex (a vertex of the cap's pole hole has z free: its column counts)
        free_dofs = np.ones(3 * (index_map.size_local + index_map.num_ghosts), dtype=bool)
        free_dofs[np.asarray(fixed_dofs, dtype=np.int64)] = False
        self.end_free = free_dofs.reshape(-1, 3)[self.ends.reshape(-1)].reshape(-1, 2, 3)

    def _projectors(self):
        n = self.N.x.array.reshape(-1, 3)[self.mids]
        return np.eye(3)[None, :, :] - n[:, :, None] * n[:, None, :]

    def add_residual(self, b):
        """b ← b + k_e (I − N̂N̂ᵀ) d on the rows of the owned mid-edge nodes (w current, ghosts updated)."""
        if self.stiffness == 0.0:
            return
        x = (self.X0.x.array + self.w.x.array).reshape(-1, 3)
        d = x[self.mids] - 0.5 * (x[self.ends[:, 0]] + x[self.ends[:, 1]])
        force = self.stiffness * np.einsum("nij,nj->ni", self._projectors(), d)
        rows = b.array.reshape(-1, 3)
        rows[self.mids] += force

    def add_jacobian(self, A):
        """A ← A + ∂(k_e (I − N̂N̂ᵀ) d)/∂x: k_e P on the node's block, −k_e P/2 on each vertex's free
        components (the Dirichlet columns stay empty, as the assembled forms leave them)."""
        if self.stiffness == 0.0:
            return
        blocks = self.stiffness * self._projectors()
        comp = np.arange(3, dtype=PETSc.IntType)
        for m, (a, b), (free_a, free_b), p in zip(self.mids, self.ends, self.end_free, blocks):
            rows = 3 * self.global_index[m] + comp
            A.setValues(rows, rows, p.ravel(), addv=PETSc.InsertMode.ADD_VALUES)
            for v, free in ((a, free_a), (b, free_b)):
                if free.any():
                    A.setValues(rows, 3 * self.global_index[v] + comp[free], (-0.5 * p[:, free]).ravel(),
                                addv=PETSc.InsertMode.ADD_VALUES)
        A.assemble()


class SlavedMeshEquation:
    """The mesh equation with the mid-edge nodes slaved to their chords (a nodal term of
    :class:`solvers.newton.NewtonSolver`): the stationarity, over the vertices' tangential motion, of
    the mesh energy E with each mid-edge node's tangential position following its edge,
    P_m x_m = P_m ½(x_a + x_b) (:class:`MidEdgeRule`). By the chain rule its vertex rows are

        F_v + ½ Σ_{m on an edge of v} P_m F_m,      F = ∂E/∂x tested across N̂ (the mesh form),

    and its mid-edge rows are empty (the rule is their equation): b ← b + R F, A ← A + R ∂F/∂u with R
    that row transfer (zero on Dirichlet rows). Without the transfer (the mesh form added as it is)
    the vertices solve ∂E/∂x_v = 0 with the mid-edge nodes held off E's optimum, which biases them
    wherever E's optimal P2 map has its mid-edge nodes off the chords' midpoints.
    """

    def __init__(self, forms, bcs, w, rule):
        self.residual_form, self.jacobian_form = forms
        self.bcs, self.w, self.rule = bcs, w, rule
        self.vector = fem_petsc.create_vector(self.residual_form)
        self.matrix = fem_petsc.create_matrix(self.jacobian_form)
        self._transfer = None
        self._transfer_normal = None

    def transfer(self):
        """R (rebuilt when N̂ has changed)."""
        normal = self.rule.N.x.array
        if self._transfer is not None and np.array_equal(normal, self._transfer_normal):
            return self._transfer
        if self._transfer is not None:
            self._transfer.destroy()
        rule = self.rule
        A = self.matrix
        R = PETSc.Mat().createAIJ(A.getSizes(), nnz=(60, 30), comm=A.getComm())
        R.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        R.setUp()
        comp = np.arange(3, dtype=PETSc.IntType)
        owned = rule.owned
        skip = set(rule.mids.tolist()) | rule.fixed
        eye = np.eye(3).ravel()
        for node in range(owned):
            if node not in skip:
                rows = 3 * rule.global_index[node] + comp
                R.setValues(rows, rows, eye, addv=PETSc.InsertMode.ADD_VALUES)
        for m, ends, free, p in zip(rule.mids, rule.ends, rule.end_free, rule._projectors()):
            cols = 3 * rule.global_index[m] + comp
            for v, is_free in zip(ends, free):
                if is_free.all():     # a vertex with a component fixed (the pole hole's) has physics rows only
                    R.setValues(3 * rule.global_index[v] + comp, cols, (0.5 * p).ravel(),
                                addv=PETSc.InsertMode.ADD_VALUES)
        R.assemble()
        self._transfer, self._transfer_normal = R, normal.copy()
        return R

    def add_residual(self, b):
        v = self.vector
        with v.localForm() as local:
            local.set(0.0)
        fem_petsc.assemble_vector(v, self.residual_form)
        fem_petsc.apply_lifting(v, [self.jacobian_form], [self.bcs], [compat.petsc_vec(self.w)], -1.0)
        v.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(v, self.bcs, None, 0.0)
        self.transfer().multAdd(v, b, b)

    def add_jacobian(self, A):
        M = self.matrix
        M.zeroEntries()
        fem_petsc.assemble_matrix(M, self.jacobian_form, self.bcs, diagonal=0.0)
        M.assemble()
        RM = self.transfer().matMult(M)
        A.axpy(1.0, RM, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
        RM.destroy()


class RingRule:
    """The mesh rule of the collar ring's nodes: each stays at the collar's height z_c, moving only
    around the neck and across it. The meridional part of the mesh equation on those nodes is replaced
    by the nodal force k_r (I − N̂N̂ᵀ) e_z (z − z_c) (``stiffness`` k_r, pN/nm): no part along N̂, so the
    shape equation is not touched.

    Why: radius control holds the mean radius of the chart's ring nodes (the collar radius), and
    the collar band acts at the current height z_c (:class:`SpatialCollar`). Nothing else ties the
    one to the other: a mesh equation that lets the mesh slide along the tube (measured:
    benchmarks/ale3d.md) would hold the radius somewhere beside the collar and report a wrong line
    load. With the rule, the ring measures the neck under the collar, and the refined band of the
    chart stays there. ``stiffness`` 0 turns it off. Not a form: :class:`solvers.newton.NewtonSolver`
    ``nodal``.

    The rule is added to the mesh equation's rows, not put in their place, so it is a penalty: the ring
    sits off z_c by the mesh equation's meridional force over k_r, and where the surface slopes at the
    collar (dr/dz = −0.58 on the cap at z_c = 10 nm; 0 on the tube's centre) the collar radius is measured
    that far off. Measured on the quick cap (benchmarks/neck3d_cap.md): k_r = 100 pN/nm left the ring
    0.9e-3 nm above z_c unpinched and 2.8e-3 nm below it after 0.125 nm of constriction (the collar radius
    1.6e-3 nm off, the line load +1.4 %); k_r = 1e4 leaves 5e-5 nm, and 1e5 changes the line load by 1e-4.
    """

    def __init__(self, V, X0, w, N, nodes, height, stiffness: float = RING_STIFFNESS):
        self.X0, self.w, self.N = X0, w, N
        self.nodes = np.asarray(nodes, dtype=np.int64)
        self.height = height                    # fem.Constant: the collar's z_c (nm)
        self.stiffness = float(stiffness)
        self._global = _global_nodes(V)

    def _directions(self):
        """(I − N̂N̂ᵀ) e_z per node."""
        n = self.N.x.array.reshape(-1, 3)[self.nodes]
        return np.array([0.0, 0.0, 1.0])[None, :] - n[:, 2:3] * n

    def add_residual(self, b):
        """b ← b + k_r (I − N̂N̂ᵀ) e_z (z − z_c) on the ring nodes' rows."""
        if self.stiffness == 0.0 or not len(self.nodes):
            return
        z = (self.X0.x.array + self.w.x.array).reshape(-1, 3)[self.nodes, 2]
        gap = z - float(self.height.value)
        b.array.reshape(-1, 3)[self.nodes] += self.stiffness * gap[:, None] * self._directions()

    def add_jacobian(self, A):
        """A ← A + k_r (I − N̂N̂ᵀ) e_z e_zᵀ on each ring node's block."""
        if self.stiffness == 0.0:
            return
        comp = np.arange(3, dtype=PETSc.IntType)
        for node, d in zip(self.nodes, self._directions()):
            rows = 3 * self._global[node] + comp
            block = np.zeros((3, 3))
            block[:, 2] = self.stiffness * d
            A.setValues(rows, rows, block.ravel(), addv=PETSc.InsertMode.ADD_VALUES)
        A.assemble()


class AleShellModel(ShellModel):
    """:class:`solvers.shell3d.ShellModel` in ALE statics (module docstring): u ∈ [P2]³ only,
    the tension uniform (σ given, or Λ unknown with the area fixed: ``tension``, :data:`TENSIONS`), the
    collar a :class:`SpatialCollar`.

    ``mesh_stiffness`` k (pN/nm) scales the mesh equation; it does not enter the
    physics.  ``tangential_stiffness`` k_t (pN/nm³) is the stability penalty.
    ``midedge_stiffness`` k_e (pN/nm) holds the mid-edge nodes to :class:`MidEdgeRule`, ``ring_stiffness``
    k_r (pN/nm) the collar ring's to :class:`RingRule`; ``stability_tangent`` "reduced" or "penalty"
    (:meth:`stability`); ``slaved_midedges`` (:class:`SlavedMeshEquation`) and ``mesh_equation``
    (:func:`mesh_energy_density`; ``mesh_length`` ℓ, nm, scales its stretch a = 1 + β(r/ℓ)²) as the
    module docstring says; ``pole_blend`` (nm) turns N̂ towards the free direction of a partly fixed edge
    (the cap's pole hole) near it (:meth:`_free_direction_at_partial_nodes`), ``ring_blend`` (nm) towards the
    horizontal near the collar ring (:meth:`_horizontal_near_ring`).
    The collar dict's ``position`` is the band's height z_c (nm).
    """

    warn_unsettled_passes = True

    def __init__(self, chart, embedding, coordinate, membrane, fem_options, edges: dict, collar: dict,
                 comm=None, mesh_stiffness: float = 1.0, tangential_stiffness: float = 100.0,
                 midedge_stiffness: float = 100.0, stability_tangent: str = "reduced", stability_basis: str = "nodal",
                 ring_stiffness: float = RING_STIFFNESS,
                 slaved_midedges: bool = False, mesh_equation: str = "harmonic", mesh_length: float = 20.0,
                 tension: str = "reservoir", pole_blend: float = 0.0, ring_blend: float = 0.0,
                 held_normal=None):
        if tension not in TENSIONS:
            raise ValueError(f"tension must be one of {TENSIONS}, got {tension!r}")
        self.tension_mode = tension
        self._partial_nodes = None          # nodes with some components fixed (_free_direction_at_partial_nodes)
        if mesh_equation not in MESH_EQUATIONS:
            raise ValueError(f"mesh_equation must be one of {MESH_EQUATIONS}, got {mesh_equation!r}")
        # "normal" is integrated at the vertices, where the P2 mid-edge basis functions vanish: its mid-edge
        # rows are exactly zero, so the slaving's transfer would add nothing (and cost a matrix per step)
        self._slaved = bool(slaved_midedges) and mesh_equation != "normal"
        self._mesh_equation = mesh_equation
        self._normal_displacement = str(getattr(fem_options, "normal_displacement", "total"))
        if self._normal_displacement not in NORMAL_DISPLACEMENTS:
            raise ValueError(f"normal_displacement must be one of {NORMAL_DISPLACEMENTS}, "
                             f"got {self._normal_displacement!r}")
        self._mesh_length = float(mesh_length)
        self._stability_tangent = None
        self.set_stability_tangent(stability_tangent)
        self.set_stability_basis(stability_basis)
        self._mesh_jacobian = None
        self._mesh_stiffness = float(mesh_stiffness)
        self._midedge_stiffness = float(midedge_stiffness)
        self._ring_stiffness = float(ring_stiffness)
        self._pole_blend = float(pole_blend)
        self._ring_blend = float(ring_blend)
        self._tangential_stiffness = float(tangential_stiffness)
        #: the Jacobian and the stability Hessian compiled whole (1) or in component blocks (3, 9):
        #: solvers/split_forms.py (a short cold compile, a longer assembly)
        self.jacobian_blocks = int(getattr(fem_options, "jacobian_blocks", 1))
        # what rebuilt() needs to make the same model on another chart (a remeshed surface)
        self._setup = dict(membrane=membrane, fem_options=fem_options, edges=edges, collar=collar, comm=comm,
                           mesh_stiffness=mesh_stiffness, tangential_stiffness=tangential_stiffness,
                           midedge_stiffness=midedge_stiffness, stability_tangent=stability_tangent,
                           stability_basis=stability_basis,
                           ring_stiffness=ring_stiffness, slaved_midedges=slaved_midedges,
                           mesh_equation=mesh_equation, mesh_length=mesh_length, tension=tension,
                           pole_blend=pole_blend, ring_blend=ring_blend)
        super().__init__(chart, embedding, coordinate, membrane, fem_options, edges, collar, comm=comm)
        self._hold_normals(held_normal)
        # no shear stabilisation to relax; the passes of equilibrate() move N̂ instead (module docstring,
        # "Normal passes"): fem.normal_passes, until the response changes by less than fem.normal_rtol
        self.relax_passes = int(getattr(fem_options, "normal_passes", 0))
        self.relax_rtol = float(getattr(fem_options, "normal_rtol", 1e-5))
        self.relax_name = "normal"
        # a failed step's fallback (solve_at): the viscous flow with this initial friction (pN/nm³; 0: none)
        self._step_flow = float(getattr(fem_options, "step_flow", 0.0))
        # hold a buckled state's turn about the axis in equilibrate()'s solves (solvers/phase.py; _pinned_solve)
        self._phase_condition = bool(getattr(fem_options, "phase_condition", False))
        self._pinning = False          # equilibrate()'s solves are _pinned_solve()
        self._held = None              # within turn_held(): (its PhaseCondition, its BorderedNewton)
        self._mirrors = None           # record()'s solvers.mirror.MeshMirrors of a mirrored chart, made once
        self._area_gradient = None
        self._area_border = (Border(self.tension, self.tension_load_form, self._area_constraint,
                                    ctol=1e-10 * self.reference_area, name="area")
                             if tension == "area" else None)
        self.accept()

    def _hold_normals(self, held_normal):
        """The normal the held edges hold (:attr:`held_normal_target`, nodal, local nodes × 3): the reference's
        own (its L2 projection onto the nodes), or ``held_normal(points)`` (chart points 2 × N → unit
        normals 3 × N), the first model's held normal carried onto a remeshed one (:func:`solvers.remesh.remesh`);
        the form then holds ref.normal + I(target − P ref.normal), I the nodal interpolant and P the projection.
        Collective; at u = 0.

        Why: a remesh makes the current surface the new reference, and an edge whose normal is held would
        then hold the normal it has now instead of the one it was given. Where the state is round the two
        differ by the penalty's small deviation only; where it is not, they do not: measured on the quick cap's
        buckled state at 13.80 nm (the neck 0.84 nm off the axis, the polar cap tilted), a model rebuilt on the
        same mesh with the current surface as its reference had a residual of 861 pN, up to 178 pN per node in a
        couple on the pole hole's edge, and the remesh's homotopy failed (benchmarks/neck3d_cap.md)."""
        raw = self._projected_normal().copy()
        if held_normal is None:
            self.held_normal_target = raw
            return
        target = np.asarray(held_normal(self.V_u.tabulate_dof_coordinates().T[:2]), dtype=float).T
        target /= np.linalg.norm(target, axis=1)[:, None]
        self.held_normal_shift.x.array[:] = (target - raw).ravel()
        self.held_normal_target = target

    def rebuilt(self, chart, embedding, coordinate, **changes) -> "AleShellModel":
        """The same model (membrane, options, edges, collar, mesh rules) on another chart, its reference
        X0 = ``embedding``: a remeshed surface (:mod:`solvers.remesh`; collective, unsolved).
        ``changes``: keyword arguments of the constructor to set otherwise (e.g. ``slaved_midedges``, or
        ``held_normal``: :meth:`_hold_normals`)."""
        unknown = set(changes) - set(self._setup) - {"membrane", "fem_options", "edges", "collar", "held_normal"}
        if unknown:
            raise TypeError(f"rebuilt: unknown model options {sorted(unknown)}")
        setup = {**self._setup, **changes}
        new = type(self)(chart, embedding, coordinate, setup.pop("membrane"), setup.pop("fem_options"),
                         setup.pop("edges"), setup.pop("collar"), **setup)
        new.pinch_measure = self.pinch_measure
        return new

    # ------------------------------------------------------------------ parts
    def _build_spaces(self):
        self.W = self.V_u = compat.lagrange_space(self.mesh, 2, (3,))
        self.V_l = compat.lagrange_space(self.mesh, 1)      # output only: the (uniform) tension
        n_local = (self.V_u.dofmap.index_map.size_local + self.V_u.dofmap.index_map.num_ghosts) * 3
        self.map_u = np.arange(n_local)
        self.map_l = np.zeros(0, dtype=np.int64)

    def _make_collar(self, collar: dict):
        return SpatialCollar(self.mesh, **collar)

    @staticmethod
    def _displacement(f):
        return f

    def _displacement_space(self):
        return self.W

    def _build_forms(self, quadrature_degree: int):
        mesh = self.mesh
        dx, dS, ds = chart_measures(self.chart, quadrature_degree)
        self._dx = dx
        u = self.w
        x = self.X0 + u
        kin = hf.kinematics(x)
        ref = hf.kinematics(self.X0)
        p = self.params
        nu = ufl.FacetNormal(mesh)
        h_cell, h_edge = element_sizes(mesh, ref)
        const = lambda v: fem.Constant(mesh, PETSc.ScalarType(v))  # noqa: E731
        self.tension = const(self.sigma)
        self.V_dg0 = compat.dg0_space(mesh)
        self.mesh_stiffness = const(self._mesh_stiffness)
        self.tangential_stiffness = const(self._tangential_stiffness)

        energy = (hf.helfrich_density(kin, p) + self.tension) * kin.area_density * dx
        edge_terms = hf.interior_penalty_terms(hf.restricted(kin, "+"), hf.restricted(kin, "-"),
                                               nu("+"), nu("-"), p, h_edge) * dS
        held = [tag for tag, cond in self.edges.items() if cond.hold_normal]
        # the held edges' normal: the reference's own, plus the shift of a remeshed model (_hold_normals)
        self.held_normal_shift = fem.Function(self.V_u)
        if held:
            edge_terms += hf.rotation_condition_terms(kin, nu, ref.normal + self.held_normal_shift, p,
                                                      h_cell) * ds(tuple(held))
        energy += edge_terms
        # the membrane's discrete energy without the tension's and the collar's terms: Helfrich plus the
        # C0 interior-penalty and held-normal edge terms (at fixed area the tension's term is constant)
        internal_energy = hf.bending_energy(kin, p, dx) + edge_terms
        dx_collar = collar_measure(mesh, self.collar_quadrature_degree)
        energy += self.collar.energy(x, kin, dx_collar)

        # the splitting field N̂: the normal of the last converged state, L2-projected onto [P2]³
        # (M N = ∫ n·φ dA, CG on the mass matrix of the current surface) and made unit at the nodes
        self.N = fem.Function(self.V_u)
        dn, vn = ufl.TrialFunction(self.V_u), ufl.TestFunction(self.V_u)
        self._normal_mass_form = compat.form(ufl.inner(dn, vn) * kin.area_density * dx, optimize=False)
        self._normal_mass = fem_petsc.assemble_matrix(self._normal_mass_form)
        self._normal_mass.assemble()
        self._normal_rhs = compat.form(ufl.inner(kin.normal, vn) * kin.area_density * dx, optimize=False)
        self._normal_ksp = PETSc.KSP().create(mesh.comm)
        self._normal_ksp.setType("cg")
        self._normal_ksp.getPC().setType("jacobi")
        self._normal_ksp.setTolerances(rtol=1e-10, max_it=2000)
        v, du = ufl.TestFunction(self.V_u), ufl.TrialFunction(self.V_u)
        N = self.N
        v_n = ufl.dot(v, N) * N
        physics = ufl.derivative(energy, self.w, v)
        residual = ufl.replace(physics, {v: v_n})
        # the mesh equation across N̂: the stationarity of the mesh energy (compiled apart from the physics:
        # NewtonSolver's ``extra``, or the nodal SlavedMeshEquation)
        mesh_energy = mesh_energy_density(self._mesh_equation, x, ufl.SpatialCoordinate(mesh),
                                          self._build_stretch(x, kin, dx), self._mesh_length,
                                          displacement=self._mesh_displacement(u),
                                          reference_density=ref.area_density, cell_size=h_cell)
        # "normal" is a nodal condition: integrated at the vertices only (the P2 mass matrix, with the mid-edge
        # nodes on their chords, acts on the vertices as a graph Laplacian, zero row sums: a soft mode again)
        dx_mesh = (ufl.Measure("dx", domain=mesh, metadata={"quadrature_rule": "vertex", "quadrature_degree": 1})
                   if self._mesh_equation == "normal" else dx)
        mesh_eq = ufl.replace(ufl.derivative(self.mesh_stiffness * mesh_energy * dx_mesh, self.w, v), {v: v - v_n})
        unit = const(1.0)
        self.energy = energy
        self._kinematics = kin
        self.residual_form = compat.form(residual)
        self.jacobian_form = SplitBilinearForm.compile(ufl.derivative(residual, self.w, du), self.jacobian_blocks)
        self.mesh_forms = (compat.form(mesh_eq), compat.form(ufl.derivative(mesh_eq, self.w, du)))
        self.reaction_form = compat.form(physics)       # ∂Π/∂u: the edge reactions (axial force)
        self._hessian = ufl.derivative(physics, self.w, du)   # compiled by stability() only
        collar_at_unit = self.collar.energy(x, kin, dx_collar, unit)
        self.load_form = compat.form(ufl.replace(ufl.derivative(collar_at_unit, self.w, v), {v: v_n}))
        # the fixed-area tube: ∂F/∂Λ (the area's variation tested along N̂) and the area's full gradient
        self.tension_load_form = self._area_gradient_form = None
        if self.tension_mode == "area":
            area_variation = ufl.derivative(kin.area_density * dx, self.w, v)
            self.tension_load_form = compat.form(ufl.replace(area_variation, {v: v_n}))
            self._area_gradient_form = compat.form(area_variation)
        self.scalar_forms = {
            "bending": compat.form(hf.bending_energy(kin, p, dx)),
            "area": compat.form(kin.area_density * dx),
            "collar_volume": compat.form(collar_at_unit),
            "internal": compat.form(internal_energy, optimize=False),     # assembled once per record
        }
        q = ufl.TestFunction(self.V_dg0)
        self._cell_H = compat.form(kin.mean_curvature * kin.area_density * q * dx)
        self._cell_A = compat.form(kin.area_density * q * dx)

    def _mesh_displacement(self, u):
        """The displacement the "normal" mesh equation holds free of any part across N̂: u itself
        (``normal_displacement`` "total", from the reference X0) or u − u_a ("step"), u_a the anchor
        (:attr:`mesh_anchor`) that :meth:`accept` moves (module docstring, "The normal mesh
        equation on the step")."""
        self.mesh_anchor = None
        if self._normal_displacement == "total" or self._mesh_equation != "normal":
            return u
        self.mesh_anchor = fem.Function(self.V_u)
        return u - self.mesh_anchor

    def _build_stretch(self, x, kin, dx):
        """The chart stretch a = 1 + β (r/ℓ)² of the "stretched" mesh energy (None for "harmonic").

        r is the distance from the axis at the last converged state (per cell; ℓ = ``mesh_length``),
        so a ≈ 1 in a narrow neck and 1 + β along the tube; β is set at each :meth:`accept` so that
        ∫a dt over the chart's log-radius equals the surface's conformal modulus, as the conformal
        solution m′ = a r of :func:`mesh_energy_density` needs: β = (M − M₀)/∫(r/ℓ)² dt, with
        M = (1/2π)∫ dA/r² (= ∫dm/r on a surface of revolution; M₀ at the reference, where a ≡ 1 and
        the map is the reference's own conformal one) and ∫ · dt = (1/2π)∫ · dξ/ρ².
        """
        if self._mesh_equation != "stretched":
            self._stretch_forms = None
            return None
        mesh = self.mesh
        xi = ufl.SpatialCoordinate(mesh)
        r2 = x[0] ** 2 + x[1] ** 2
        q = ufl.TestFunction(self.V_dg0)
        self._stretch_g = fem.Function(self.V_dg0)
        self._stretch_beta = fem.Constant(mesh, PETSc.ScalarType(0.0))
        self._stretch_forms = {
            "cell_r2": compat.form(r2 / self._mesh_length ** 2 * q * dx),
            "cell_area": compat.form(q * dx),
            "modulus": compat.form(kin.area_density / r2 / (2.0 * math.pi) * dx),
            "chart_g": compat.form(self._stretch_g / (xi[0] ** 2 + xi[1] ** 2) / (2.0 * math.pi) * dx),
        }
        self._modulus_reference = None
        return 1.0 + self._stretch_beta * self._stretch_g

    def _update_stretch(self):
        """(r/ℓ)² per cell and β of :meth:`_build_stretch` at the current state (collective)."""
        if self._stretch_forms is None:
            return
        f = self._stretch_forms
        num, den = (fem_petsc.assemble_vector(f[k]) for k in ("cell_r2", "cell_area"))
        owned = self.V_dg0.dofmap.index_map.size_local
        self._stretch_g.x.array[:owned] = num.array_r[:owned] / den.array_r[:owned]
        self._stretch_g.x.scatter_forward()
        num.destroy()
        den.destroy()
        modulus = assemble_scalar(f["modulus"])
        if self._modulus_reference is None:
            self._modulus_reference = modulus
        self._stretch_beta.value = (modulus - self._modulus_reference) / assemble_scalar(f["chart_g"])

    @property
    def chart_stretch(self) -> float:
        """β of the "stretched" mesh energy (the wide tube's elements' aspect ≈ 1 + β; 0 for "harmonic")."""
        return 0.0 if self._stretch_forms is None else float(self._stretch_beta.value)

    def _make_newton(self, options: dict):
        self.midedge_rule = MidEdgeRule(self.V_u, self.X0, self.w, self.N, self.fixed_dofs,
                                        self._midedge_stiffness)
        self.ring_rule = RingRule(self.V_u, self.X0, self.w, self.N, self._ring_nodes, self.collar.position,
                                  self._ring_stiffness)
        if self._slaved:
            self.mesh_term = SlavedMeshEquation(self.mesh_forms, self.bcs, self.w, self.midedge_rule)
            self.mesh_rules = [self.mesh_term, self.midedge_rule, self.ring_rule]
            extra = []
        else:
            self.mesh_term = None
            self.mesh_rules = [self.midedge_rule, self.ring_rule]
            extra = [self.mesh_forms]
        return NewtonSolver(self.residual_form, self.jacobian_form, self.w, self.bcs, prefix=PETSC_PREFIX,
                            options=options, extra=extra, nodal=self.mesh_rules)

    # ------------------------------------------------------------- solving
    def accept(self):
        """The splitting field N̂ becomes the current state's normal (nodal values, P2); with
        ``normal_displacement`` "step" the mesh rows' anchor moves first (:meth:`_carry_mesh_offset`)."""
        if self.mesh_anchor is not None:
            self._carry_mesh_offset()
        n = self._projected_normal()
        self._horizontal_near_ring(n)
        self._free_direction_at_partial_nodes(n)
        self._update_stretch()

    def _carry_mesh_offset(self):
        """u_a ← u − t, t = (I − N̂N̂ᵀ)(u − u_a) with the N̂ of the step just converged (nodal; before N̂ moves):
        the "step" normal mesh equation's rows keep the tangential offset t that balances the physics rows'
        tangential part at the vertices, and lose the step's motion along N̂ (module docstring, "The normal
        mesh equation on the step"). Local: the nodal arrays, ghosts included."""
        u = self.w.x.array.reshape(-1, 3)
        anchor = self.mesh_anchor.x.array.reshape(-1, 3)
        n = self.N.x.array.reshape(-1, 3)
        d = u - anchor
        anchor[:] = u - (d - np.einsum("ij,ij->i", d, n)[:, None] * n)

    def _projected_normal(self) -> np.ndarray:
        """The current state's normal, L2-projected onto [P2]³ and made unit at the nodes, into N̂; returns
        N̂'s nodal array (local nodes × 3, a view). Collective."""
        # the mass matrix of the current surface (dA changes with the state)
        self._normal_mass.zeroEntries()
        fem_petsc.assemble_matrix(self._normal_mass, self._normal_mass_form)
        self._normal_mass.assemble()
        b = fem_petsc.assemble_vector(self._normal_rhs)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        self._normal_ksp.setOperators(self._normal_mass)
        self._normal_ksp.solve(b, compat.petsc_vec(self.N))
        b.destroy()
        self.N.x.scatter_forward()
        n = self.N.x.array.reshape(-1, 3)
        n /= np.linalg.norm(n, axis=1)[:, None]
        return n

    def _free_direction_at_partial_nodes(self, n):
        """At the nodes that an edge condition fixes in some components only (the cap's pole hole: x and y),
        N̂ becomes the unit vector of the free ones (there: ±e_z), so that the free rows are the physics alone;
        within ``pole_blend`` ℓ of them it turns towards that direction, N̂ ∝ (1 − w) n + w f with
        w = exp(−(d/ℓ)²), d the distance (nm, current surface) to the nearest such node and f its free direction.

        Why the free direction at the hole: a node's rows are the physics along N̂ plus the mesh equation across
        it, and the Dirichlet rows replace only the fixed components. With N̂ the surface normal, 2.9° from the
        vertical at the cap's 1 nm pole hole, the free z row would hold 5 % of the mesh equation's meridional
        force there, a force the membrane does not feel. Measured on the quick cap (4/1 nm): unpinched collar
        radius 17.3280 → 17.3254 nm against the exact 17.3205.

        Why the blend: a squeezed cap's pole rises (0.35 nm in the first 0.125 nm of constriction, a
        translation of the polar region). Moved along the normal, a node at r rises and moves out by r/R of
        that (the sphere's normal is radial), the hole's nodes only rise, and the first ring of elements,
        0.1–0.26 nm wide, takes the difference as a 14 % radial strain in one step. Measured on the quick cap
        (3451 cells, k_r = 1e4): without the blend the first 0.125 nm step diverged (the second Newton
        update moved the first ring's nodes 87 nm sideways; MUMPS then failed on a matrix that was not
        finite), a 0.0625 nm step took 6 iterations; with ℓ = 1.5, 3, 6 nm the 0.125 nm step converges in
        3 (quadratically) and the line load there is 0.44912, 0.44916, 0.44920 pN/nm: N̂ only has to be
        transversal, and ℓ changes the load by 2e-4 over a factor of 4. ``n``: the nodal array of N̂ (local
        nodes × 3), changed in place. Collective."""
        if self._partial_nodes is None:
            free = self._free_components()
            count = 3 - free.sum(axis=1)
            nodes = np.nonzero((count > 0) & (count < 3))[0]
            self._partial_nodes, self._partial_free = nodes, free[nodes]
            self._partial_count = self.comm.allreduce(len(nodes))
        free = n[self._partial_nodes] * self._partial_free
        free /= np.linalg.norm(free, axis=1)[:, None]
        if self._pole_blend > 0.0 and self._partial_count:
            x = self.positions()
            points = np.concatenate(self.comm.allgather(x[self._partial_nodes]))
            directions = np.concatenate(self.comm.allgather(free))
            turn_towards(n, x, points, self._pole_blend, lambda nearest: directions[nearest].copy())
        n[self._partial_nodes] = free

    def _horizontal_near_ring(self, n):
        """Within ``ring_blend`` ℓ of the collar ring N̂ turns to the horizontal part of the normal
        (:func:`turn_towards`), the direction in which the ring, held at z_c by :class:`RingRule`, moves.

        Why: where the surface slopes at the collar (the cap: n 30° from the horizontal at z_c = 10 nm)
        the ring slides in along z = z_c while its neighbours move along the normal, by half as much
        downwards again; the row of elements beside the ring takes the difference. Measured on the quick
        cap (4/1 nm): its least element quality there, 0.73 after 0.125 nm of constriction, fell to 0.46
        after 0.7 nm and the next step failed; with ℓ = 3 nm it is 0.69 after 0.9 nm. On the tube the
        normal is horizontal at the ring itself (by symmetry), not beside it once a neck forms.
        ``n``: the nodal array of N̂ (local nodes × 3), changed in place; collective."""
        if self._ring_blend <= 0.0:
            return
        x = self.positions()
        ring = np.concatenate(self.comm.allgather(x[self._ring_nodes]))
        horizontal = n.copy()
        horizontal[:, 2] = 0.0
        length = np.linalg.norm(horizontal, axis=1)
        flat = length < 0.1                      # a nearly horizontal surface: keep its normal
        horizontal[flat] = n[flat]
        horizontal[~flat] /= length[~flat, None]
        turn_towards(n, x, ring, self._ring_blend, lambda nearest: horizontal.copy())

    def solve_at(self, load: float, line_search: str | None = None) -> NewtonResult:
        """:meth:`ShellModel.solve_at`; where it fails and ``fem.step_flow`` c₀ > 0, the viscous flow of
        :func:`solvers.relaxation.relax` from the step's start instead, at ``load``, to an equilibrium of the
        model itself (the flow's last, frictionless solve; module docstring, "Steps by a flow"). Collective."""
        self.set_load(load)
        start = self.save()
        result = self.equilibrate(line_search)
        if result.converged or self._step_flow <= 0.0:
            return result
        from solvers.relaxation import RelaxationRules, solve_by_flow

        return solve_by_flow(self, RelaxationRules(initial=self._step_flow), start, result, "step")

    def equilibrate(self, line_search: str | None = None) -> NewtonResult:
        """:meth:`ShellModel.equilibrate`; with ``fem.phase_condition`` its solves are :meth:`_pinned_solve`
        (the flows' own steps, which call :meth:`_solve_once` directly, are not: their friction damps the
        turn)."""
        self._pinning = self._phase_condition and self._held is None
        try:
            return super().equilibrate(line_search)
        finally:
            self._pinning = False

    @contextlib.contextmanager
    def turn_held(self):
        """With ``fem.phase_condition``, within the block every :meth:`_solve_once` holds the turn about the
        axis that the state has on entry (solvers/phase.py; nothing is held for a round state, or without
        the option): e.g. the homotopy of a remesh (:func:`solvers.remesh.settle`), whose states on the way
        need not be the model's equilibria; a solve of the model itself after the block is not held. Yields
        the :class:`solvers.phase.PhaseCondition`, or None. Collective."""
        from solvers.phase import phase_condition

        phase = phase_condition(self) if self._phase_condition and self._held is None else None
        if phase is None:
            yield None
            return
        plain = tuple(self.newton.nodal)
        self.newton.nodal = plain + (phase,)
        self._held = (phase, BorderedNewton(self.newton, self.borders() + [phase.border], self.fixed_dofs))
        try:
            yield phase
        finally:
            self.newton.nodal = tuple(term for term in self.newton.nodal if term is not phase)
            self._held[1].destroy()
            self._held = None
            phase.destroy()

    def _solve_once(self, line_search: str | None = None) -> NewtonResult:
        if self._held is not None:
            return self._held[1].solve()
        return self._pinned_solve(line_search) if self._pinning else super()._solve_once(line_search)

    def _pinned_solve(self, line_search: str | None = None) -> NewtonResult:
        """A solve of a state that is not round with its turn about the axis held (:meth:`turn_held`), then
        one without the condition from the held solution: the result is the second's, with both solves'
        iterations. Where either fails, the model goes back to the start and solves as without the
        condition (the iterations of all three are counted). A round state is solved as it is. Collective.

        Measured (the step 18.50 → 18.25 nm of ``neck3d_buckling_quick``'s buckled branch, which Newton
        alone cannot do: the flow that does it took 55 iterations and 338 s): held, 4 iterations (torque
        T = 0.029 pN·nm, |F| = 1.8e-4 pN without the condition), then 7 without it; 11 iterations, 31 s.
        Where Newton alone converges the condition can cost more: on the CI tube's branch at 18.753 nm the
        solve from the held solution (|F| = 1.1e-3 pN, T = 0.044 pN·nm) failed, and the fallback took the 8
        iterations Newton alone takes (28 in all). Newton on the turn alone (solves at ψ − T/(dT/dψ)) did not
        balance the torque there: T hardly changed over 6 mrad, and on the next step it went 0.8 rad."""
        start = self.save()
        with self.turn_held() as phase:
            if phase is None:
                return super()._solve_once(line_search)
            held = self._solve_once()
            torque = float(phase.torque.value)
        spent = held.iterations
        if held.converged:
            log.debug("turn held: %d iterations, torque %.3e pN·nm", held.iterations, torque)
            free = super()._solve_once(line_search)
            if free.converged:
                return dataclasses.replace(free, iterations=spent + free.iterations)
            spent += free.iterations
            failure = f"the solve from the held solution: {free.reason_name}"
        else:
            failure = f"the solve with the turn held: {held.reason_name}"
        log.info("turn held: %s; solving from the start without the condition", failure)
        self.restore(start)
        plain_result = super()._solve_once(line_search)
        return dataclasses.replace(plain_result, iterations=spent + plain_result.iterations)

    def _step_state(self):
        """The splitting field N̂ (saved and restored with the state)."""
        return self.N

    def borders(self) -> list:
        """As :meth:`ShellModel.borders`, and with ``tension = "area"`` the tension Λ with the area
        constraint A(u) = A₀ (:meth:`_area_constraint`) under either control."""
        return super().borders() + ([self._area_border] if self.tension_mode == "area" else [])

    def _area_constraint(self):
        """(c, g): c = A(u) − A₀ (nm², A₀ = ``reference_area``), g = ∂A/∂u (a PETSc Vec, zero at the
        Dirichlet dofs; collective)."""
        if self._area_gradient is None:
            self._area_gradient = fem_petsc.create_vector(self._area_gradient_form)
        g = self._area_gradient
        with g.localForm() as local:
            local.set(0.0)
        fem_petsc.assemble_vector(g, self._area_gradient_form)
        g.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        g.array[self.fixed_dofs[self.fixed_dofs < g.getLocalSize()]] = 0.0
        return assemble_scalar(self.scalar_forms["area"]) - self.reference_area, g

    def save(self):
        """As :meth:`ShellModel.save`, with the tension, the "step" mesh rows' anchor (:meth:`_carry_mesh_offset`)
        and the "stretched" chart's stretch (per-cell (r/ℓ)² and β of :meth:`_build_stretch`): everything
        :meth:`accept` sets, so that a restore after another state's accept (a failed flow step, a bisection
        solve, a remesh's fallback) brings back the mesh equation of the saved state too."""
        anchor = None if self.mesh_anchor is None else self.mesh_anchor.x.array.copy()
        stretch = None if self._stretch_forms is None else (self._stretch_g.x.array.copy(),
                                                            float(self._stretch_beta.value))
        return super().save(), float(self.tension.value), anchor, stretch

    def restore(self, snapshot):
        state, tension, anchor, stretch = snapshot
        super().restore(state)
        self.tension.value = tension
        if anchor is not None:
            self.mesh_anchor.x.array[:] = anchor
        if stretch is not None:
            self._stretch_g.x.array[:] = stretch[0]
            self._stretch_beta.value = stretch[1]

    def shear_force_norm(self) -> float:
        """No shear stabilisation in ALE: not applicable (nan)."""
        return math.nan

    def record(self, window: float = 10.0) -> dict:
        """As :meth:`ShellModel.record`, with the tension Λ (pN/nm), the collar's work P·V_c (pN·nm) and the
        discrete internal energy Π_int (pN·nm): the Helfrich energy plus the interior-penalty and held-normal
        edge terms, the part of Π the equilibrium is stationary for besides the tension's and the collar's
        (``bending_energy_pNnm`` is its Helfrich part alone; at fixed area dΠ_int = P dV_c along a path of
        equilibria, up to the tangential residual ALE leaves to the mesh equation). With the tension
        reservoir the area is free, so ``area_change`` replaces ``area_error``. On a mirrored mesh
        (``fem.mesh_mirror``) ``mirror_asymmetry``: the least relative antisymmetric part of the state
        about the mesh's mirrors (:meth:`solvers.mirror.MeshMirrors.asymmetry`; ~1e-12 for a state that
        keeps a mirror)."""
        rec = super().record(window)
        rec["tension_pN_per_nm"] = float(self.tension.value)
        if self.chart.mirror_angles():
            from solvers.mirror import MeshMirrors

            if self._mirrors is None:
                self._mirrors = MeshMirrors(self)
            owned = self.V_u.dofmap.index_map.size_local * 3
            rec["mirror_asymmetry"] = float(np.min(self._mirrors.asymmetry(self.w.x.array[:owned])))
        if self.tension_mode == "reservoir":
            rec["area_change"] = rec.pop("area_error")
        rec["chart_stretch"] = self.chart_stretch
        rec["collar_potential_pNnm"] = float(self.collar.pressure.value) * assemble_scalar(
            self.scalar_forms["collar_volume"])
        rec["internal_energy_pNnm"] = self.internal_energy()
        return rec

    def internal_energy(self) -> float:
        """Π_int (pN·nm): Helfrich plus the C0 interior-penalty and held-normal edge terms at the current
        state (:meth:`record`; collective)."""
        return assemble_scalar(self.scalar_forms["internal"])

    # ------------------------------------------------------------ stability
    def stability(self):
        """Inertia of the stability tangent at the current state (collective; module docstring).

        ``stability_tangent`` "reduced": Hess Π on the motions the mesh rules allow, the saddle point
        of :class:`solvers.stability.ReducedInertia` with C the mesh rows of the Newton Jacobian
        (:meth:`mesh_rule_rows`): stable when the negative pivots equal C's rows (+1 under radius
        control); or, :attr:`stability_reduction` "nodal", ZᵀHZ on the nodal basis of ker C
        (:meth:`mesh_rule_kernel`), stable when they equal the rows left (the area's, +1). "penalty":
        Hess Π + k_t ∫|P_t δu|² dA, stable with no negative pivot (+1).
        """
        from solvers.stability import InertiaCheck, ReducedInertia

        if self._inertia is None:
            if self._stability_tangent == "reduced" and self.stability_reduction == "nodal":
                self._inertia = ReducedInertia([self._compiled_hessian()], self.bcs, self._nodal_rows,
                                               self.comm, prefix=PETSC_PREFIX + "ale_stability_",
                                               basis=self.mesh_rule_kernel)
            elif self._stability_tangent == "reduced":
                self._inertia = ReducedInertia([self._compiled_hessian()], self.bcs, self.constraint_rows,
                                               self.comm, prefix=PETSC_PREFIX + "ale_stability_")
            else:
                v, du = ufl.TestFunction(self.V_u), ufl.TrialFunction(self.V_u)
                n = self._kinematics.normal

                def tangential(f):
                    return f - ufl.dot(f, n) * n
                penalty = (self.tangential_stiffness * ufl.dot(tangential(du), tangential(v))
                           * self._kinematics.area_density * self._dx)
                self._inertia = InertiaCheck([self._compiled_hessian(), compat.form(penalty)], self.bcs, 0,
                                             self.comm, prefix=PETSC_PREFIX + "ale_stability_")
        border = self._radius_constraint()[1] if self.control == "radius" else None
        return self._inertia.count(border)

    @property
    def stability_reduction(self) -> str:
        """How the "reduced" tangent is restricted to ker C: "nodal" (ZᵀHZ with Z = :meth:`mesh_rule_kernel`,
        bordered by the area row under ``tension = "area"``), where ``stability_basis`` is "nodal" and
        :attr:`nodal_kernel_applies`; else "saddle" (the saddle point with C's rows)."""
        return "nodal" if self._stability_basis == "nodal" and self.nodal_kernel_applies else "saddle"

    @property
    def stability_test(self) -> str:
        """What :meth:`stability` counts, in words (the run's summary.json)."""
        if self._stability_tangent == "penalty":
            return "LDLT inertia of Hess Pi + tangential penalty (k_t = %g pN/nm^3)" % float(
                self.tangential_stiffness.value)
        turn = ("; the turn about the axis a constraint row where the state is not round"
                if self._phase_condition else "")
        if self.stability_reduction == "nodal":
            return "LDLT inertia of Z^T Hess Pi Z, Z the nodal basis of the mesh rules' kernel" + turn
        return "LDLT inertia of the saddle point [Hess Pi, C^T; C, 0], C the mesh rules' rows" + turn

    def _nodal_rows(self):
        """The rows that the nodal basis leaves to the reduced tangent (a new Mat, or None for none): those of
        :meth:`_stack_rows` on none. Collective."""
        return self._stack_rows(None)

    def _stack_rows(self, C):
        """C (a Mat, or None) with the constraint rows besides the mesh rules' stacked under it: the area
        gradient gᵀ (``tension = "area"``) and the turn's row (:meth:`_turn_gradient`). A new Mat (C is
        destroyed), or None for None and no row. Collective."""
        from solvers.stability import append_row, row_matrix

        turn = self._turn_gradient()
        for g in ((self._area_constraint()[1] if self.tension_mode == "area" else None), turn):
            if g is None:
                continue
            if C is None:
                C = row_matrix(g)
            else:
                stacked = append_row(C, g)
                C.destroy()
                C = stacked
        if turn is not None:
            turn.destroy()
        return C

    def _turn_gradient(self):
        """With ``fem.phase_condition``, the gradient g of the turn about the axis at the current state
        (solvers/phase.py; a new Vec), else None, and None for a round state. As a constraint row of the
        stability tangent it leaves the turn out of the count: on the exact tube the turn of a buckled
        state is a zero mode (every case is axisymmetric), and on the mesh its θ, ±1e-5 to 1e-4 pN/nm³,
        is the mesh's (measured on ``neck3d_buckling_quick``: −1.06e-5 on the state remeshed at 18.0 nm,
        whose flow along it then failed in 120 steps). Collective."""
        if not self._phase_condition:
            return None
        from solvers.phase import turn_gradient

        return turn_gradient(self)

    def _compiled_hessian(self):
        """Hess Π (``_hessian``), compiled as the Jacobian is (``jacobian_blocks``)."""
        return SplitBilinearForm.compile(self._hessian, self.jacobian_blocks)

    @property
    def stability_tangent(self) -> str:
        """The tangent of :meth:`stability`: "reduced" or "penalty"."""
        return self._stability_tangent

    def set_stability_tangent(self, kind: str):
        """Choose the tangent of :meth:`stability`: "reduced" or "penalty" (its next call rebuilds it)."""
        self._stability_tangent = self._stability_choice("stability_tangent", kind, STABILITY_TANGENTS,
                                                         self._stability_tangent)

    def set_stability_basis(self, kind: str):
        """Choose how the "reduced" tangent is restricted (:attr:`stability_reduction`): "nodal" or "saddle"."""
        self._stability_basis = self._stability_choice("stability_basis", kind, STABILITY_BASES,
                                                       getattr(self, "_stability_basis", None))

    def _stability_choice(self, name: str, kind: str, allowed: tuple, current):
        """``kind`` checked against ``allowed`` (ValueError naming ``name``); a change drops the built check."""
        if kind not in allowed:
            raise ValueError(f"{name} must be one of {allowed}, got {kind!r}")
        if kind != current and getattr(self, "_inertia", None) is not None:
            self._inertia.destroy()
            self._inertia = None
        return kind

    def constraint_rows(self):
        """The rows C of the reduced stability tangent: :meth:`mesh_rule_rows`, with ``tension = "area"`` the
        area gradient gᵀ (the tension's constraint; the Hessian already holds Λ Hess A), and the turn's row
        (:meth:`_turn_gradient`; both :meth:`_stack_rows`). A new Mat."""
        return self._stack_rows(self.mesh_rule_rows())

    def mesh_rule_rows(self, jacobian=None):
        """C = Tᵀ ∂(mesh equation + mid-edge rule)/∂u at the current state: two rows per node that
        Dirichlet conditions leave free, T = (T₁, T₂) an orthonormal basis of the plane across N̂ at
        the node (the mesh rows of the Newton Jacobian, in the tangent plane where they act; Dirichlet
        columns zero). A PETSc Mat, new at each call (collective). ``jacobian``: that derivative, if the
        caller has just assembled it (:meth:`_mesh_rule_jacobian`)."""
        J = self._mesh_rule_jacobian() if jacobian is None else jacobian
        T = self._tangent_rows()
        C = T.matMult(J)
        T.destroy()
        return C

    @property
    def nodal_kernel_applies(self) -> bool:
        """Whether :meth:`mesh_rule_kernel` gives ker C: the "normal" mesh equation, mid-edge nodes not slaved
        (each node's mesh rows then involve the node itself and, for a mid-edge node, its edge's vertices)."""
        return self._mesh_equation == "normal" and self.mesh_term is None

    def mesh_rule_kernel(self):
        """Z, a basis of ker C (C = :meth:`mesh_rule_rows`) with one column per node that has mesh rows and one
        per free component of a node that Dirichlet conditions fix in part (a PETSc Mat, unknowns × reduced;
        new at each call; collective). Only where :attr:`nodal_kernel_applies`.

        With J the mesh rows' Jacobian (:meth:`_mesh_rule_jacobian`), c the nodes with mesh rows, f the free
        components of the partly fixed nodes, δu ∈ ker C iff Tᵀ(J_cc δu_c + J_cf δu_f) = 0. J's rows lie in the
        plane across N̂ (every mesh row is tested there), so that is J_cc δu_c + J_cf δu_f = 0, and adding the
        node's N̂N̂ᵀ to J_cc's diagonal blocks (D̃ = D + N̂N̂ᵀ; TᵀN̂ = 0) makes it solvable:

            δu_c = J̃⁻¹ (N̂ a − J_cf δu_f),     a ∈ ℝ^c, δu_f free,     J̃⁻¹ = D̃⁻¹ − D̃⁻¹ E D̃⁻¹,

        E the off-diagonal blocks, nilpotent (E² = 0): the "normal" equation's vertex rows (integrated at the
        vertices) hold only their own node, and a mid-edge node's rows (:class:`MidEdgeRule`) hold its two
        vertices besides. So a vertex's column is d = D̃⁻¹N̂ on its own rows (N̂ itself when no ring rule acts
        there) and −D̃_m⁻¹E_mv d on each of its edges' mid-edge rows (½(I − N̂_mN̂_mᵀ)d): the mid-edge nodes
        follow their chords. The result is checked: ‖CZ‖ must vanish to rounding, else RuntimeError."""
        if not self.nodal_kernel_applies:
            raise RuntimeError("the nodal kernel basis needs the 'normal' mesh equation with unslaved mid-edge nodes")
        owned, glob = self.midedge_rule.owned, self.midedge_rule.global_index
        n_local = len(glob)
        free = self._free_components()
        rows_node = free.all(axis=1)                    # the nodes with mesh rows (no component fixed)
        width = np.where(rows_node, 1, free.sum(axis=1))    # reduced columns per node
        width_owned = width[:owned]
        first = self.comm.exscan(int(width_owned.sum())) or 0
        column = np.zeros(n_local)
        column[:owned] = first + np.cumsum(width_owned) - width_owned
        J = self._mesh_rule_jacobian()
        diagonal, pairs, blocks = self._mesh_rule_blocks(J, rows_node)
        normal = self.N.x.array.reshape(-1, 3)
        tilde = diagonal + normal[:owned, :, None] * normal[:owned, None, :]
        tilde[~rows_node[:owned]] = np.eye(3)           # no mesh rows there: not used
        tilde_inv = np.linalg.inv(tilde)
        direction = np.zeros((n_local, 3))
        direction[:owned] = np.einsum("nij,nj->ni", tilde_inv, normal[:owned])
        direction[:owned][~rows_node[:owned]] = 0.0
        shared = self._kernel_scratch()
        direction, column = shared(direction), shared(np.repeat(column[:, None], 3, axis=1))[:, 0]
        column = np.rint(column).astype(PETSc.IntType)
        Z = PETSc.Mat().createAIJ(((3 * owned, None), (int(width_owned.sum()), None)), nnz=(12, 12), comm=self.comm)
        Z.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        Z.setUp()
        comp = np.arange(3, dtype=PETSc.IntType)
        for i in range(owned):
            rows = 3 * glob[i] + comp
            if rows_node[i]:
                Z.setValues(rows, [column[i]], direction[i], addv=PETSc.InsertMode.ADD_VALUES)
            else:
                for k, dof in enumerate(np.flatnonzero(free[i])):
                    Z.setValues([rows[dof]], [column[i] + k], [1.0], addv=PETSc.InsertMode.ADD_VALUES)
        for (i, j), E in zip(pairs, blocks):
            rows = 3 * glob[i] + comp
            correction = -tilde_inv[i] @ E
            if rows_node[j]:
                Z.setValues(rows, [column[j]], correction @ direction[j], addv=PETSc.InsertMode.ADD_VALUES)
            else:
                for k, dof in enumerate(np.flatnonzero(free[j])):
                    Z.setValues(rows, [column[j] + k], correction[:, dof], addv=PETSc.InsertMode.ADD_VALUES)
        Z.assemble()
        self._check_kernel(Z, J)
        return Z

    def _free_components(self) -> np.ndarray:
        """(local nodes × 3) bool: the components that no Dirichlet condition fixes."""
        n_local = self.V_u.dofmap.index_map.size_local + self.V_u.dofmap.index_map.num_ghosts
        free = np.ones((n_local, 3), dtype=bool)
        free.reshape(-1)[np.asarray(self.fixed_dofs, dtype=np.int64)] = False
        return free

    def _mesh_rule_blocks(self, J, rows_node):
        """The 3 × 3 blocks of J (:meth:`_mesh_rule_jacobian`) on the owned nodes' rows: ``diagonal`` (owned
        nodes × 3 × 3), and the nonzero off-diagonal blocks E_ij of the rows of the nodes with mesh rows
        (``rows_node``, local nodes): ``pairs`` (local i, local j) and ``blocks`` (pairs × 3 × 3)."""
        owned, glob = self.midedge_rule.owned, self.midedge_rule.global_index
        indptr, indices, values = J.getValuesCSR()      # the owned rows, global columns
        row_of = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        order = np.argsort(glob)
        col_node = order[np.searchsorted(glob, indices // 3, sorter=order)]
        keep = values != 0.0
        rn, rc = row_of[keep] // 3, row_of[keep] % 3
        cn, cc, val = col_node[keep], indices[keep] % 3, values[keep]
        diagonal = np.zeros((owned, 3, 3))
        own = cn == rn
        np.add.at(diagonal, (rn[own], rc[own], cc[own]), val[own])
        off = ~own & rows_node[rn]
        pairs, inverse = np.unique(np.stack([rn[off], cn[off]], axis=1), axis=0, return_inverse=True)
        blocks = np.zeros((len(pairs), 3, 3))
        np.add.at(blocks, (inverse.reshape(-1), rc[off], cc[off]), val[off])
        return diagonal, pairs, blocks

    def _kernel_scratch(self):
        """f(values): a (local nodes × 3) array with its ghost rows taken from their owners (collective)."""
        if getattr(self, "_scratch", None) is None:
            self._scratch = fem.Function(self.V_u)

        def shared(values):
            self._scratch.x.array[:] = np.ascontiguousarray(values).reshape(-1)
            self._scratch.x.scatter_forward()
            return self._scratch.x.array.reshape(-1, 3).copy()
        return shared

    def _check_kernel(self, Z, J):
        """RuntimeError unless ‖CZ‖_max ≤ 1e-9 ‖C‖_max ‖Z‖_max, C = TᵀJ with J the mesh rows' Jacobian
        just assembled (collective)."""
        C = self.mesh_rule_rows(J)
        CZ = C.matMult(Z)
        residual, scale = CZ.norm(PETSc.NormType.INFINITY), C.norm(PETSc.NormType.INFINITY)
        size = Z.norm(PETSc.NormType.INFINITY)
        CZ.destroy()
        C.destroy()
        if not residual <= 1e-9 * scale * size:
            raise RuntimeError(f"the nodal kernel basis is not in ker C: |CZ| = {residual:.3e} against "
                               f"|C||Z| = {scale * size:.3e} (the mesh rows couple more nodes than it assumes)")

    def _mesh_rule_jacobian(self):
        """J = ∂(mesh equation + mid-edge and ring rules)/∂u at the current state (Dirichlet rows and columns
        zero): the model's own Mat, refilled at each call (collective)."""
        if self._mesh_jacobian is None:
            # the mesh form's pattern (it holds the rules' and the slaving's entries: a vertex's row and
            # its edges' mid-edge rows share the vertex's cells), filled once: a preallocated but never
            # assembled PETSc matrix has no nonzeros yet, and additions must land in existing ones
            self._mesh_jacobian = fem_petsc.create_matrix(self.mesh_forms[1])
            fem_petsc.assemble_matrix(self._mesh_jacobian, self.mesh_forms[1], self.bcs)
            self._mesh_jacobian.assemble()
        J = self._mesh_jacobian
        J.zeroEntries()
        if self.mesh_term is None:
            fem_petsc.assemble_matrix(J, self.mesh_forms[1], self.bcs, diagonal=0.0)
        J.assemble()
        for rule in self.mesh_rules:
            rule.add_jacobian(J)
        return J

    def _tangent_rows(self):
        """The (2 free owned nodes) × (unknowns) matrix of rows T₁ᵀ, T₂ᵀ per free owned node."""
        rule = self.midedge_rule                # its owned/fixed node sets and global numbering
        owned = rule.owned
        nodes = np.array([i for i in range(owned) if i not in rule.fixed], dtype=np.int64)
        n = self.N.x.array.reshape(-1, 3)[nodes]
        seed = np.eye(3)[np.argmin(np.abs(n), axis=1)]        # the axis least aligned with N̂
        t1 = seed - np.sum(seed * n, axis=1)[:, None] * n
        t1 /= np.linalg.norm(t1, axis=1)[:, None]
        t2 = np.cross(n, t1)
        rows_local = 2 * len(nodes)
        first = self.comm.exscan(rows_local) or 0
        T = PETSc.Mat().createAIJ(((rows_local, None), (3 * owned, None)), nnz=(3, 0), comm=self.comm)
        T.setUp()
        cols = 3 * rule.global_index[nodes]
        comp = np.arange(3, dtype=PETSc.IntType)
        for k, (c, a, b) in enumerate(zip(cols, t1, t2)):
            T.setValues([first + 2 * k], c + comp, a)
            T.setValues([first + 2 * k + 1], c + comp, b)
        T.assemble()
        return T

    # ---------------------------------------------------------------- output
    def _surface(self, points: np.ndarray):
        n_p1 = self.V_l.dofmap.index_map.size_local + self.V_l.dofmap.index_map.num_ghosts
        return shell_surface(self.V_u, self.V_l, self.V_dg0, points, np.full(n_p1, float(self.tension.value)),
                             self._cell_H, self._cell_A)
