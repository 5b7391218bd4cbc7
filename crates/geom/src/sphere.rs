//! Ray against a sphere, the joint primitive of a tube.
//!
//! The ray is first moved to its point closest to the centre, `t_shift = (c - o)·d` (unit `d`).
//! From there the offset `q = (o - c) + t_shift d` is perpendicular to `d`, so the quadratic
//! `t² + 2 (q·d) t + q·q - r² = 0` has `q·d ≈ 0` and the roots are simply
//! `t = t_shift ± sqrt(r² - q·q)`: one square root, no division, and `q·q - r²` is formed from
//! numbers of the sphere's own size however far the sphere is from the ray origin. Without the
//! shift, `o·o - r²` at 10⁵ radii from the origin would lose every bit of `r²` (OSPRay #600).
//!
//! The order of operations matters as much: `(o - c) + t_shift d` keeps the digits of a nearby
//! camera looking at a far sphere, while `(o + t_shift d) - c` first rounds the shifted point to
//! the coarse grid of world coordinates there (0.008 at 10⁵), which the far-tube tests catch.

use crate::Interval;
use gtubes_math::{Sphere, Vec3};

/// Both ray distances where the line meets the sphere surface, `t0 <= t1`; `None` when it misses
/// or only grazes (a zero-radius sphere is never hit, so pointed tube ends stay invisible).
#[inline(always)]
pub(crate) fn sphere_roots(org: Vec3, dir: Vec3, s: Sphere) -> Option<(f32, f32)> {
    let rel = org - s.center;
    let t_shift = -rel.dot(dir);
    let q = rel + t_shift * dir;
    let disc = s.radius * s.radius - q.dot(q);
    // `!(disc > 0)` also rejects NaN input.
    if !(disc > 0.0) {
        return None;
    }
    let h = disc.sqrt();
    Some((t_shift - h, t_shift + h))
}

/// Solid interval of a ray through a sphere; `dir` must be unit length.
///
/// Re-centred as the module docs derive, so it stays exact far from the origin.
#[inline]
pub fn sphere_interval(org: Vec3, dir: Vec3, s: Sphere) -> Option<Interval> {
    sphere_roots(org, dir, s).map(|(t_in, t_out)| Interval { t_in, t_out })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_sphere_on_axis() {
        let s = Sphere::new(Vec3::ZERO, 1.0);
        let i = sphere_interval(Vec3::new(0.0, 0.0, -5.0), Vec3::Z, s).unwrap();
        assert_eq!((i.t_in, i.t_out), (4.0, 6.0));
        assert!(sphere_interval(Vec3::new(0.0, 1.5, -5.0), Vec3::Z, s).is_none());
    }

    #[test]
    fn origin_inside_gives_negative_entry() {
        let s = Sphere::new(Vec3::new(1.0, 2.0, 3.0), 2.0);
        let i = sphere_interval(s.center, Vec3::X, s).unwrap();
        assert_eq!((i.t_in, i.t_out), (-2.0, 2.0));
    }

    #[test]
    fn zero_radius_is_invisible() {
        let s = Sphere::new(Vec3::ZERO, 0.0);
        assert!(sphere_interval(Vec3::new(0.0, 0.0, -1.0), Vec3::Z, s).is_none());
    }

    #[test]
    fn far_sphere_keeps_its_radius() {
        // Radius 1 at 1e5 from the origin: the chord through the centre must still be 2.
        let s = Sphere::new(Vec3::new(1.0e5, 0.0, 0.0), 1.0);
        let i = sphere_interval(Vec3::ZERO, Vec3::X, s).unwrap();
        assert!((i.t_out - i.t_in - 2.0).abs() < 0.02, "{i:?}");
        // Off-centre by 0.6: half chord 0.8.
        let i = sphere_interval(Vec3::new(0.0, 0.6, 0.0), Vec3::X, s).unwrap();
        assert!((i.t_out - i.t_in - 1.6).abs() < 0.02, "{i:?}");
    }
}
