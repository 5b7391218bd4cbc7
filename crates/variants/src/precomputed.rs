//! Precomputed cone data: the paper module's way (its 104-byte records), here in 28 bytes.
//!
//! The shipped kernel (`gtubes-geom` `cone.rs`) derives everything from the two spheres at each
//! test: `D`, `L²`, `g`, one division `1 / L²`, and works with the unnormalised axis. Here the
//! build stores what the ray test reads, so the test does no set-up division at all:
//!
//! * `axis` `e` (unit), `slope` `k = dr / sqrt(g)`;
//! * `mid = (s0 + s1) / 2` and `half = (s1 - s0) / 2`, the stump's slab about its centre;
//! * `radius_mid = R0 + k mid`, the cone radius at the centre.
//!
//! The apex point `p0` is not in the record: it is the centre of sphere `a`, which the combined
//! record holds anyway and the separate stump record stores beside it. Keeping the exact sphere
//! centre (not a precomputed stump centre, which would round once more in world coordinates)
//! keeps the far-from-origin precision of the shipped kernel.
//!
//! # Ray test
//!
//! Re-centred at the stump centre `c = p0 + mid e`: `O = (org - p0) - mid e + t_shift d` with
//! `t_shift = -((org - p0) - mid e)·d`, so `O` is of the link's size. With `u = e × O`,
//! `w = e × d`, `h(t) = radius_mid + k (O·e + t d·e)`, the cone `|e × x|² = h²` is
//! `A t² + 2 B t + C = 0`, `A = w·w - (k d·e)²`, `B = u·w - h(0) k d·e`, `C = u·u - h(0)²`, and a
//! root is on the stump when `|O·e + t d·e| <= half`. One square root and two divisions (in the
//! quadratic), against the on-the-fly kernel's one more division and ~15 more multiply-adds.

use gtubes_geom::TangentCone;
use gtubes_math::{solve_quadratic, Sphere, Vec3};

/// What the stump test reads, apart from the apex point `p0`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct ConeData {
    /// Unit axis from `a` towards `b`.
    pub axis: Vec3,
    /// `k = dr / sqrt(g)`.
    pub slope: f32,
    /// Axial coordinate of the stump centre, from `p0`.
    pub mid: f32,
    /// Half the stump's axial length; negative marks a link with no stump (`g <= 0`, or both
    /// radii zero: nothing visible beyond the spheres).
    pub half: f32,
    /// Cone radius at `mid`.
    pub radius_mid: f32,
}

const _: () = assert!(std::mem::size_of::<ConeData>() == 28);

impl ConeData {
    /// The marker for "no stump".
    pub const NONE: ConeData = ConeData {
        axis: Vec3::ZERO,
        slope: 0.0,
        mid: 0.0,
        half: -1.0,
        radius_mid: 0.0,
    };

    /// The stump from `a` to `b`, or [`ConeData::NONE`] where the on-the-fly kernel would skip it.
    pub fn new(a: Sphere, b: Sphere) -> ConeData {
        if !(a.radius > 0.0 || b.radius > 0.0) {
            return ConeData::NONE;
        }
        match TangentCone::new(a, b) {
            Some(c) => {
                let mid = 0.5 * (c.s0 + c.s1);
                ConeData {
                    axis: c.axis,
                    slope: c.slope,
                    mid,
                    half: 0.5 * (c.s1 - c.s0),
                    radius_mid: c.radius_at(mid),
                }
            }
            None => ConeData::NONE,
        }
    }

    /// True when there is a stump to test.
    #[inline(always)]
    pub fn exists(&self) -> bool {
        self.half >= 0.0
    }

    /// Nearest `t` in `(t_min, t_max)` on the lateral surface (module docs); `dir` unit.
    #[inline(always)]
    pub fn hit(&self, org: Vec3, dir: Vec3, p0: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        if !self.exists() {
            return None;
        }
        let e = self.axis;
        let rel = (org - p0) - self.mid * e;
        let t_shift = -rel.dot(dir);
        let o = rel + t_shift * dir;
        let (oe, de) = (o.dot(e), dir.dot(e));
        let (u, w) = (e.cross(o), e.cross(dir));
        let h0 = self.radius_mid + self.slope * oe;
        let h1 = self.slope * de;
        let qa = w.dot(w) - h1 * h1;
        let qb = u.dot(w) - h0 * h1;
        let qc = u.dot(u) - h0 * h0;
        let (r0, r1) = solve_quadratic(qa, qb, qc)?;
        for r in [r0, r1] {
            let t = t_shift + r;
            if t > t_min && t < t_max && (oe + r * de).abs() <= self.half {
                return Some(t);
            }
        }
        None
    }

    /// Unit outward normal at `x` (relative to `p0`) on the lateral surface: the gradient of
    /// `ρ² - R(s)²`, `x_perp - k R(s) e`.
    pub fn normal(&self, x: Vec3) -> Vec3 {
        let s = x.dot(self.axis);
        let radial = x - s * self.axis;
        let r = self.radius_mid + self.slope * (s - self.mid);
        let n = radial - self.slope * r * self.axis;
        n.try_normalize()
            .unwrap_or_else(|| self.axis.any_orthonormal_vector())
    }
}

/// Nearest `t` in `(t_min, t_max)` on sphere `s`, or `None`: the shipped sphere kernel (a link
/// primitive with no predecessor is its sphere alone).
#[inline(always)]
pub fn sphere_hit(org: Vec3, dir: Vec3, s: Sphere, t_min: f32, t_max: f32) -> Option<f32> {
    gtubes_geom::intersect_link(org, dir, s, None, t_min, t_max).map(|h| h.t)
}

/// Unit outward normal of sphere `s` at `org + t dir`, formed from the offset (as the shipped
/// shader does) so far-away spheres shade cleanly.
pub fn sphere_normal(s: Sphere, org: Vec3, dir: Vec3, t: f32) -> Vec3 {
    ((org - s.center) + t * dir)
        .try_normalize()
        .unwrap_or(Vec3::Z)
}

#[cfg(test)]
mod tests {
    use super::*;

    const INF: f32 = f32::INFINITY;

    #[test]
    fn record_matches_the_on_the_fly_kernel() {
        let a = Sphere::new(Vec3::new(0.5, -1.0, 2.0), 1.0);
        let b = Sphere::new(Vec3::new(6.0, 2.0, 1.0), 0.4);
        let c = ConeData::new(a, b);
        let mut hits = 0;
        for i in 0..40 {
            for j in 0..40 {
                let org = Vec3::new(-4.0 + 0.3 * i as f32, -4.0 + 0.25 * j as f32, 20.0);
                let dir = Vec3::new(0.05, 0.02, -1.0).normalize();
                let fly = gtubes_geom::intersect_stump(org, dir, a, b, 0.0, INF);
                let pre = c.hit(org, dir, a.center, 0.0, INF);
                match (fly, pre) {
                    (Some(x), Some(y)) => {
                        hits += 1;
                        assert!((x - y).abs() <= 1e-5 * x, "{x} vs {y}");
                    }
                    (None, None) => {}
                    other => panic!("flip at {i},{j}: {other:?}"),
                }
            }
        }
        assert!(hits > 100, "{hits}");
    }

    #[test]
    fn normal_matches_the_shipped_shader() {
        let a = Sphere::new(Vec3::ZERO, 1.0);
        let b = Sphere::new(Vec3::new(5.0, 0.0, 0.0), 3.0);
        let c = ConeData::new(a, b);
        let org = Vec3::new(2.0, 10.0, 0.0);
        let t = c.hit(org, -Vec3::Y, a.center, 0.0, INF).unwrap();
        let n = c.normal(org - t * Vec3::Y);
        let want = gtubes_geom::link_normal_on_ray(
            a,
            Some(b),
            gtubes_geom::Surface::Cone,
            org,
            -Vec3::Y,
            t,
        );
        assert!((n - want).length() < 1e-5, "{n} vs {want}");
    }

    #[test]
    fn degenerate_links_have_no_record() {
        let a = Sphere::new(Vec3::ZERO, 2.0);
        for b in [a, Sphere::new(Vec3::X * 0.3, 1.0)] {
            assert!(!ConeData::new(a, b).exists());
        }
        let line = ConeData::new(Sphere::new(Vec3::ZERO, 0.0), Sphere::new(Vec3::X, 0.0));
        assert!(!line.exists());
        assert_eq!(
            ConeData::NONE.hit(Vec3::ZERO, Vec3::X, Vec3::ZERO, -INF, INF),
            None
        );
    }
}
