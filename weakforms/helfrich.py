"""UFL forms of the Helfrich fluid shell on a planar chart (no solving here).

Conventions (model.md §1, §3). The surface is X(ξ) = X0(ξ) + u(ξ) over a planar
chart with coordinates ξ^α (α = 1, 2). Convected kinematics:

    a_α = ∂X/∂ξ^α,   n = a1×a2/|a1×a2|,   a_αβ = a_α·a_β,
    b_αβ = −n·X,αβ   (sign chosen so that H > 0 on a sphere or cylinder whose
                      normal points away from the centre/axis),
    H = ½ a^αβ b_αβ,  K = det b / det a,  J = |a1×a2| / |A1×A2|.

Energy, per chart area dξ (so J dA0 = |a1×a2| dξ = dA):

    Π = ∫ [ W(H, K) |a1×a2| + λ (|a1×a2| − |A1×A2|) + W_s |A1×A2| ] dξ
        + Π_IP − (boundary and collar work),
    W = (κ/2)(2H − C0)² + κ_G K                       (Helfrich 1973),
    W_s = (μ/2)(I1/J − 2),  I1 = A^αβ a_αβ             (Sauer et al. JCP 2017, "A-s"),

λ being the tension multiplier enforcing J = 1 (area incompressibility).

C0 interior penalty (Engel et al. CMAME 2002; the symmetric form of Brenner &
Sung): the P2 surface is only C0, its normal jumps across edges by an angle θ.
On every interior edge e (current length element ds = |∂X/∂τ| dτ),

    Π_IP = Σ_e ∫_e [ −{M_νν} θ + (α κ / 2h_e) θ² ] ds,
    M_νν = κ(2H − C0) + κ_G b_ττ,   θ = −½ (n⁻·m⁺ + n⁺·m⁻),

m^± the outward unit conormal of side ± (in its tangent plane, normal to the
edge). θ is the distributional part of b_νν across the edge, so the method is
consistent (penalty-only would not be). A prescribed normal n̂ on a boundary
edge (rotation condition, "held flat") uses the same terms with θ_b = −n̂·m
and penalty α κ / h_e.
"""
from __future__ import annotations

from dataclasses import dataclass

import ufl


@dataclass
class Kinematics:
    """Geometric quantities of the current surface (UFL expressions)."""

    grad_x: object      # 3×2, columns a_1, a_2
    normal: object      # unit normal n
    area_density: object  # |a1×a2|, dA/dξ
    metric: object      # a_αβ (2×2)
    curvature: object   # b_αβ (2×2)
    mean_curvature: object  # H
    gauss_curvature: object  # K


def kinematics(x) -> Kinematics:
    """Kinematics of the surface X(ξ) given as a UFL 3-vector on a 2D chart."""
    g = ufl.grad(x)  # (3, 2)
    a1 = ufl.as_vector([g[i, 0] for i in range(3)])
    a2 = ufl.as_vector([g[i, 1] for i in range(3)])
    c = ufl.cross(a1, a2)
    area = ufl.sqrt(ufl.dot(c, c))
    n = c / area
    metric = g.T * g
    hess = ufl.grad(g)  # (3, 2, 2): X_{i, αβ}
    b = ufl.as_matrix([[-sum(n[i] * hess[i, al, be] for i in range(3)) for be in range(2)]
                       for al in range(2)])
    metric_inv = ufl.inv(metric)
    H = 0.5 * ufl.inner(metric_inv, b)
    K = ufl.det(b) / ufl.det(metric)
    return Kinematics(g, n, area, metric, b, H, K)


@dataclass
class HelfrichParameters:
    """UFL constants (``dolfinx.fem.Constant``) of the model, so nothing recompiles.

    kappa : bending modulus κ (pN·nm); kappa_gauss : κ_G (pN·nm);
    c0 : spontaneous (total) curvature C0 in (2H − C0) (1/nm);
    shear : shear stabilisation modulus μ (pN/nm); alpha : interior-penalty α (–).
    """

    kappa: object
    kappa_gauss: object
    c0: object
    shear: object
    alpha: object


def helfrich_density(kin: Kinematics, p: HelfrichParameters):
    """W = (κ/2)(2H − C0)² + κ_G K per current area (pN/nm)."""
    return 0.5 * p.kappa * (2 * kin.mean_curvature - p.c0) ** 2 + p.kappa_gauss * kin.gauss_curvature


def shear_density(kin: Kinematics, ref: Kinematics, p: HelfrichParameters):
    """A-s shear stabilisation (μ/2)(I1/J − 2) per reference area; zero for pure dilation."""
    I1 = ufl.inner(ufl.inv(ref.metric), kin.metric)
    J = kin.area_density / ref.area_density
    return 0.5 * p.shear * (I1 / J - 2.0)


def surface_energy(kin: Kinematics, ref: Kinematics, tension, p: HelfrichParameters, dx,
                   shear_ref: Kinematics | None = None):
    """Bulk part of Π: bending + area multiplier + shear stabilisation (per chart area).

    ``shear_ref`` is the configuration the shear term is measured from: the
    reference ``ref`` (Sauer's A-s, default) or, e.g., the last converged state
    (an updated reference, so the stabilisation resists only the shear of the
    current load step and does not accumulate over a large in-plane flow).
    """
    shear_ref = ref if shear_ref is None else shear_ref
    return (helfrich_density(kin, p) * kin.area_density
            + tension * (kin.area_density - ref.area_density)
            + shear_density(kin, shear_ref, p) * shear_ref.area_density) * dx


def bending_energy(kin: Kinematics, p: HelfrichParameters, dx):
    """∫ W dA (pN·nm), elementwise (no edge terms)."""
    return helfrich_density(kin, p) * kin.area_density * dx


def _chart_tangent(nu):
    """Counter-clockwise chart tangent τ = (−ν₂, ν₁) of a chart facet normal ν."""
    return ufl.as_vector([-nu[1], nu[0]])


def _edge_tangent(kin: Kinematics, nu):
    """Current edge tangent t = (∂X/∂ξ)τ (per unit chart length) and its length |t|."""
    t = kin.grad_x * _chart_tangent(nu)
    return t, ufl.sqrt(ufl.dot(t, t))


def _conormal_projection(normal, kin: Kinematics, nu, t, t_len):
    """n̂·m for a unit vector n̂ ⟂ t, m the outward unit conormal of the side of ``kin``.

    m = g⊥/|g⊥| with g = (∂X/∂ξ)ν and g⊥ its part normal to the edge; since
    n̂·t = 0, n̂·m = n̂·g / |g × t̂| (no explicit projection needed).
    """
    g = kin.grad_x * nu
    g_perp = ufl.cross(g, t) / t_len
    return ufl.dot(normal, g) / ufl.sqrt(ufl.dot(g_perp, g_perp))


def _normal_moment(kin: Kinematics, p: HelfrichParameters, nu):
    """M_νν = κ(2H − C0) + κ_G b_ττ (pN), b_ττ the curvature along the edge."""
    tau = _chart_tangent(nu)
    b_tt = ufl.dot(tau, kin.curvature * tau) / ufl.dot(tau, kin.metric * tau)
    return p.kappa * (2 * kin.mean_curvature - p.c0) + p.kappa_gauss * b_tt


def restricted(kin: Kinematics, side: str) -> Kinematics:
    """Kinematics restricted to one side (``"+"`` or ``"-"``) of an interior facet."""
    return Kinematics(*(getattr(kin, f)(side) for f in kin.__dataclass_fields__))


def interior_penalty_terms(kin_plus: Kinematics, kin_minus: Kinematics, nu_plus, nu_minus,
                           p: HelfrichParameters, h_edge):
    """Integrand of Π_IP on an interior edge, per chart edge length.

    kin_plus/kin_minus: kinematics restricted to the two sides; nu_±: chart
    facet normals (outward of each side); h_edge: edge-averaged element size (nm).
    """
    t, t_len = _edge_tangent(kin_plus, nu_plus)
    theta = -0.5 * (_conormal_projection(kin_minus.normal, kin_plus, nu_plus, t, t_len)
                    + _conormal_projection(kin_plus.normal, kin_minus, nu_minus, t, t_len))
    moment = 0.5 * (_normal_moment(kin_plus, p, nu_plus) + _normal_moment(kin_minus, p, nu_minus))
    return (-moment * theta + 0.5 * p.alpha * p.kappa / h_edge * theta ** 2) * t_len


def rotation_condition_terms(kin: Kinematics, nu, target_normal, p: HelfrichParameters, h_edge):
    """Integrand (per chart edge length) holding the normal at ``target_normal`` on a boundary edge."""
    t, t_len = _edge_tangent(kin, nu)
    theta = -_conormal_projection(target_normal, kin, nu, t, t_len)
    return (-_normal_moment(kin, p, nu) * theta + 0.5 * p.alpha * p.kappa / h_edge * theta ** 2) * t_len


def enclosed_area_density(x, kin: Kinematics, nu):
    """½(X dY − Y dX) per chart edge length: ∮ gives the area enclosed by the edge's projection on z = 0."""
    t, _ = _edge_tangent(kin, nu)
    return 0.5 * (x[0] * t[1] - x[1] * t[0])


def edge_length_density(kin: Kinematics, nu):
    """|∂X/∂τ|: current edge length per chart edge length."""
    return _edge_tangent(kin, nu)[1]
