//! The tangent cone that joins two spheres (Han et al. 2019, §3.2.2) and its ray test (§4.1).
//!
//! # Geometry
//!
//! Spheres `a = (p0, r0)` and `b = (p1, r1)`; `D = p1 - p0`, `L = |D|`, axis `e = D / L`,
//! `dr = r1 - r0`, `g = L² - dr²`. In the half-plane of axial coordinate `s = (x - p0)·e` and
//! radial distance `ρ = |x - p0 - s e|`, the spheres are discs of radius `r0` at `(0, 0)` and `r1`
//! at `(L, 0)`, and the cone is their common outer tangent `ρ = R0 + k s`. Being at distance `r0`
//! from `(0, 0)` and `r1` from `(L, 0)` means
//!
//! ```text
//! R0 / sqrt(1 + k²) = r0,   (R0 + k L) / sqrt(1 + k²) = r1
//! => k L = dr sqrt(1 + k²)  => k² g = dr²  => k = dr / sqrt(g),  sqrt(1 + k²) = L / sqrt(g),
//!    R0 = r0 L / sqrt(g).
//! ```
//!
//! A real tangent exists only for `g > 0`; `g <= 0` (including `L = 0`) means one sphere holds the
//! other and the link is just the bigger sphere. The foot of the perpendicular from a disc centre
//! to the line is `centre + r (-k, 1) / sqrt(1 + k²)`, which gives the tangent circles at
//! `s0 = -r0 dr / L` and `s1 = L - r1 dr / L`, with radii `w0 = r0 sqrt(g) / L`,
//! `w1 = r1 sqrt(g) / L`. The stump is `s ∈ [s0, s1]`; there `R0 + k s` runs linearly from `w0`
//! to `w1`, so it is never negative and the stump lies on one nappe. Equal radii give the
//! cylinder `k = 0, R0 = r0, s0 = 0, s1 = L`, with no special case.
//!
//! The outward normal is the gradient of `ρ² - (R0 + k s)²`: `(x - s e) - k (R0 + k s) e`. At the
//! tangent circle it equals the sphere normal, so sphere and cone join without a crease.
//!
//! # Ray test
//!
//! For `x(t) = O + t d` (`O` relative to `p0`, unit `d`), `ρ² = |e × x|²` and
//! `ρ² = (R0 + k s)²` is the quadratic `A t² + 2 B t + C = 0` with, for `u = e × O`, `w = e × d`,
//! `h = R0 + k (O·e)`:
//!
//! ```text
//! A = w·w - k² (d·e)²,   B = u·w - k (d·e) h,   C = u·u - h²
//! ```
//!
//! which is the textbook `A = d·d - (1 + k²)(d·e)²`, `B = O·d - (O·e)(d·e) - k (d·e) h`,
//! `C = O·O - (O·e)² - h²` with the perpendicular parts formed by cross products. That matters:
//! `O·O - (O·e)²` cancels catastrophically for a long thin link, `|e × O|²` does not.
//! A root is on the stump when its axial coordinate lies in `[s0, s1]`.
//!
//! The hot kernel [`lateral_hit`] needs neither `L` nor `sqrt(g)`. Scaling the cone equation by
//! `sqrt(g) / L` gives `ĝ ρ² = (r0 + dr s / L)²` with `ĝ = g / L²`, and with the unnormalised
//! axis `D`: `ρ² = |D × x|² / L²`, `s / L = (D·x) / L²`, slab `D·x ∈ [-r0 dr, L² - r1 dr]`.
//! One division `1 / L²` remains; all coefficients are then of size `r²`, like the sphere's.
//! (Multiplying through by `L⁴` would remove it, but coefficients of size `L⁴ r²` underflow f32
//! for micrometre tubes in metre units.)
//!
//! # Precision
//!
//! Every solve starts from the point of the ray closest to the stump's centre (`t_shift`), so
//! `O`, `u`, `C` are of the link's size, not of its distance from the ray origin; the result is
//! `t_shift + t_local`. Without the shift, `C` for a radius-1 tube at 10⁵ from the origin is
//! `10¹⁰ - 10¹⁰`: the acne, holes and lost hits reported against OSPRay (#274, #315, #600).
//! The shifted origin is formed as an offset, `(org - p0) + t_shift d`, never as a world point:
//! for a camera near a far tube, a world point is rounded to the 0.008 grid of coordinates near
//! 10⁵ while the offset keeps full precision (see `sphere.rs`).

use crate::Interval;
use gtubes_math::{solve_quadratic, Sphere, Vec3};

/// The stump of the cone tangent to two spheres, in the normalised form derived in the module
/// docs. Built once per query where a caller wants solid intervals or normals; the leaf kernel
/// [`crate::intersect_link`] does not build it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentCone {
    /// Centre of sphere `a`: the origin of the axial coordinate `s`.
    pub p0: Vec3,
    /// Unit axis from `a` towards `b`.
    pub axis: Vec3,
    /// Distance between the sphere centres, `> 0`.
    pub length: f32,
    /// `k = dr / sqrt(g)`: how fast the cone radius grows with `s` (0 for a cylinder).
    pub slope: f32,
    /// `R0 = r0 L / sqrt(g)`: the cone radius in the plane `s = 0` through `p0`.
    pub radius0: f32,
    /// Axial coordinate of the tangent circle on sphere `a`, `s0 < s1`.
    pub s0: f32,
    /// Axial coordinate of the tangent circle on sphere `b`.
    pub s1: f32,
    /// `sqrt(g) / L = 1 / sqrt(1 + k²)`: converts a radial gap into a distance to the surface.
    pub cos_half_angle: f32,
}

impl TangentCone {
    /// The tangent stump from `a` to `b`, or `None` when one sphere holds the other (`g <= 0`)
    /// and no tangent cone exists.
    #[inline]
    pub fn new(a: Sphere, b: Sphere) -> Option<TangentCone> {
        let d = b.center - a.center;
        let len2 = d.dot(d);
        let dr = b.radius - a.radius;
        let g = len2 - dr * dr;
        if !(g > 0.0) {
            return None;
        }
        let length = len2.sqrt();
        let sqrt_g = g.sqrt();
        let cos_half_angle = sqrt_g / length;
        Some(TangentCone {
            p0: a.center,
            axis: d / length,
            length,
            slope: dr / sqrt_g,
            radius0: a.radius / cos_half_angle,
            s0: -a.radius * dr / length,
            s1: length - b.radius * dr / length,
            cos_half_angle,
        })
    }

    /// Cone radius at axial coordinate `s`.
    #[inline]
    pub fn radius_at(&self, s: f32) -> f32 {
        self.radius0 + self.slope * s
    }

    /// Signed distance from `p` to the infinite lateral surface, measured perpendicular to it
    /// (negative inside). Exact near the surface, which is what tangency and hit checks need.
    pub fn lateral_distance(&self, p: Vec3) -> f32 {
        let x = p - self.p0;
        let s = x.dot(self.axis);
        let rho = self.axis.cross(x).length();
        (rho - self.radius_at(s)) * self.cos_half_angle
    }

    /// Solid interval of the ray through the stump (cone solid ∩ slab `s0..s1`, caps included);
    /// `dir` must be unit length. The stump is convex, so the result is one interval.
    #[inline]
    pub fn interval(&self, org: Vec3, dir: Vec3) -> Option<Interval> {
        // Re-centre at the stump's centre (module docs, "Precision").
        let rel = org - self.p0;
        let t_shift = (self.axis * (0.5 * (self.s0 + self.s1)) - rel).dot(dir);
        let o = rel + t_shift * dir;
        let (oe, de) = (o.dot(self.axis), dir.dot(self.axis));

        // Slab s0 <= oe + t de <= s1.
        let (ta, tb) = if de != 0.0 {
            let inv = 1.0 / de;
            let (t0, t1) = ((self.s0 - oe) * inv, (self.s1 - oe) * inv);
            (t0.min(t1), t0.max(t1))
        } else if oe >= self.s0 && oe <= self.s1 {
            (f32::NEG_INFINITY, f32::INFINITY)
        } else {
            return None;
        };

        // Cone solid: F(t) = A t² + 2 B t + C <= 0.
        let (u, w) = (self.axis.cross(o), self.axis.cross(dir));
        let h0 = self.radius_at(oe);
        let h1 = self.slope * de;
        let qa = w.dot(w) - h1 * h1;
        let qb = u.dot(w) - h0 * h1;
        let qc = u.dot(u) - h0 * h0;
        let (lo, hi) = match solve_quadratic(qa, qb, qc) {
            // No sign change: inside everywhere (A < 0, or A = B = 0 with C <= 0) or nowhere.
            None => {
                if qa < 0.0 || (qa == 0.0 && qc <= 0.0) {
                    (ta, tb)
                } else {
                    return None;
                }
            }
            Some((t0, t1)) if qa > 0.0 => (ta.max(t0), tb.min(t1)),
            // A = 0: the linear root bounds a half line.
            Some((t0, _)) if qa == 0.0 => {
                if qb > 0.0 {
                    (ta, tb.min(t0))
                } else {
                    (ta.max(t0), tb)
                }
            }
            // A < 0: inside outside the roots, one piece per nappe. The far nappe lies outside
            // the slab, so at most one piece survives; rounding may leave a sliver of the other.
            Some((t0, t1)) => {
                let first = (ta, tb.min(t0));
                let second = (ta.max(t1), tb);
                if first.1 - first.0 >= second.1 - second.0 {
                    first
                } else {
                    second
                }
            }
        };
        (lo <= hi).then_some(Interval {
            t_in: t_shift + lo,
            t_out: t_shift + hi,
        })
    }

    /// Unit outward normal of the lateral surface at `p` (meant for points on it; elsewhere it is
    /// the normal of the coaxial cone through `p`). Where it vanishes (on the axis of a cylinder,
    /// at the apex) every radial direction is as good, and one is returned.
    pub fn normal_at(&self, p: Vec3) -> Vec3 {
        let x = p - self.p0;
        let s = x.dot(self.axis);
        let radial = x - s * self.axis;
        let n = radial - self.slope * self.radius_at(s) * self.axis;
        n.try_normalize()
            .unwrap_or_else(|| self.axis.any_orthonormal_vector())
    }
}

/// Nearest ray distance in `(t_min, t_max)` where the ray meets the lateral surface of the stump
/// from `a` to `b`, or `None`; `dir` unit. The leaf kernel: sqrt-free set-up (module docs), one
/// division, then one square root and two divisions in the quadratic.
///
/// Public (as `intersect_stump`) for callers that keep stumps as primitives of their own, apart
/// from the spheres (`gtubes-variants`, the paper's "separate primitives"); `None` also for a
/// link with no cone (`g <= 0`) or with both radii zero.
#[inline(always)]
pub fn lateral_hit(
    org: Vec3,
    dir: Vec3,
    a: Sphere,
    b: Sphere,
    t_min: f32,
    t_max: f32,
) -> Option<f32> {
    let d = b.center - a.center;
    let len2 = d.dot(d);
    let dr = b.radius - a.radius;
    let g = len2 - dr * dr;
    // g <= 0: no cone (one sphere holds the other). Both radii 0: an invisible line.
    if !(g > 0.0) || !(a.radius > 0.0 || b.radius > 0.0) {
        return None;
    }
    let inv_len2 = 1.0 / len2;

    // Re-centre at the link midpoint; `o` is relative to it, so `D × o = D × (x - p0)`.
    let rel = (org - a.center) - 0.5 * d;
    let t_shift = -rel.dot(dir);
    let o = rel + t_shift * dir;

    // y = D·(x - p0) = s L along the ray; h = r0 + dr s / L = sqrt(ĝ) times the cone radius.
    let y0 = d.dot(o) + 0.5 * len2;
    let y1 = d.dot(dir);
    let kappa = dr * inv_len2;
    let h0 = a.radius + kappa * y0;
    let h1 = kappa * y1;

    // ĝ ρ² - h² with ρ² = |D × x|² / L²: both ĝ and 1 / L² folded into one factor.
    let (u, w) = (d.cross(o), d.cross(dir));
    let f = g * inv_len2 * inv_len2;
    let qa = f * w.dot(w) - h1 * h1;
    let qb = f * u.dot(w) - h0 * h1;
    let qc = f * u.dot(u) - h0 * h0;
    let (r0, r1) = solve_quadratic(qa, qb, qc)?;

    let (y_lo, y_hi) = (-a.radius * dr, len2 - b.radius * dr);
    for r in [r0, r1] {
        let t = t_shift + r;
        let y = y0 + r * y1;
        if t > t_min && t < t_max && y >= y_lo && y <= y_hi {
            return Some(t);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_parameters() {
        let c = TangentCone::new(
            Sphere::new(Vec3::ZERO, 0.5),
            Sphere::new(Vec3::new(0.0, 4.0, 0.0), 0.5),
        )
        .unwrap();
        assert_eq!((c.slope, c.radius0, c.s0, c.s1), (0.0, 0.5, 0.0, 4.0));
        assert_eq!(c.axis, Vec3::Y);
    }

    #[test]
    fn degenerate_pairs_have_no_cone() {
        let a = Sphere::new(Vec3::ZERO, 2.0);
        assert!(TangentCone::new(a, a).is_none());
        assert!(TangentCone::new(a, Sphere::new(Vec3::X, 1.0)).is_none()); // touching inside
        assert!(TangentCone::new(a, Sphere::new(Vec3::X, 0.5)).is_none());
        assert!(TangentCone::new(a, Sphere::new(Vec3::new(3.0, 0.0, 0.0), 0.5)).is_some());
    }

    #[test]
    fn known_cone() {
        // r0 = 1, r1 = 4, L = 5: g = 16, k = 3/4, R0 = 5/4, s0 = -3/5, s1 = 5 - 12/5.
        let c = TangentCone::new(
            Sphere::new(Vec3::ZERO, 1.0),
            Sphere::new(Vec3::new(5.0, 0.0, 0.0), 4.0),
        )
        .unwrap();
        assert_eq!((c.slope, c.radius0), (0.75, 1.25));
        assert!((c.s0 + 0.6).abs() < 1e-6 && (c.s1 - 2.6).abs() < 1e-6);
        // Lateral normal tilts against the growing radius.
        let n = c.normal_at(Vec3::new(0.0, c.radius_at(0.0), 0.0));
        assert!((n - Vec3::new(-0.6, 0.8, 0.0)).length() < 1e-6, "{n}");
    }

    #[test]
    fn pointed_cone_hit() {
        // Radius 0 at a: the cone to a point. A ray across the middle hits at radius 0.5.
        let a = Sphere::new(Vec3::ZERO, 0.0);
        let b = Sphere::new(Vec3::new(4.0, 0.0, 0.0), 1.0);
        let c = TangentCone::new(a, b).unwrap();
        let t = lateral_hit(Vec3::new(2.0, 5.0, 0.0), -Vec3::Y, a, b, 0.0, f32::INFINITY).unwrap();
        let expect = 5.0 - c.radius_at(2.0);
        assert!((t - expect).abs() < 1e-5, "{t} vs {expect}");
    }

    #[test]
    fn invisible_line_never_hit() {
        let a = Sphere::new(Vec3::ZERO, 0.0);
        let b = Sphere::new(Vec3::X, 0.0);
        let org = Vec3::new(0.5, -1.0, 0.0);
        assert!(lateral_hit(org, Vec3::Y, a, b, 0.0, f32::INFINITY).is_none());
    }
}
