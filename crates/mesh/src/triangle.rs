//! Watertight ray–triangle intersection (Woop, Benthin, Wald, "Watertight Ray/Triangle
//! Intersection", JCGT 2013).
//!
//! A tessellated tube is millions of triangles sharing edges; a test that can miss a ray through
//! a shared edge (Möller–Trumbore does, by rounding both sides the same way) lets background
//! pixels through the mesh. This test cannot: it is exact in the sign of each edge function.
//!
//! # Derivation
//!
//! Translate so the ray starts at the origin. Let k_z be the axis where |d| is largest and
//! k_x, k_y the next two cyclically (swapped when d_kz < 0, so the winding seen along the ray is
//! kept). The shear S = (−d_kx/d_kz, −d_ky/d_kz, 1/d_kz) maps the ray onto +z with unit speed in
//! z: a vertex A becomes (A_x − S_x·A_z, A_y − S_y·A_z, S_z·A_z) (S_x, S_y stored with the
//! opposite sign below). The ray is now the z axis, so the hit is a 2-D point-in-triangle test
//! at (0, 0): the edge functions
//!
//! ```text
//! U = C_x B_y − C_y B_x,   V = A_x C_y − A_y C_x,   W = B_x A_y − B_y A_x
//! ```
//!
//! are twice the signed areas of (0, B, C), (0, C, A), (0, A, B), i.e. the unnormalised
//! barycentric weights of A, B and C. The ray hits when they share a sign (both windings are
//! accepted: tubes are seen from inside by nothing, but the mesh is not culled). The point's
//! depth interpolates the sheared z: t = (U·A_z + V·B_z + W·C_z)/(U + V + W). Each edge function
//! is a 2×2 determinant of the same rounded inputs for both triangles sharing the edge, with
//! opposite sign; it is only ambiguous when it rounds to exactly 0, and then it is recomputed in
//! f64, where the products of f32 inputs are exact. That is the whole watertightness argument.

use gtubes_math::{Ray, Vec3};

/// Per-ray constants of the shear, computed once before traversal.
#[derive(Clone, Copy, Debug)]
pub struct ShearedRay {
    org: Vec3,
    k: [usize; 3],
    s: [f32; 3],
}

impl ShearedRay {
    /// The shear of `ray` (any non-zero direction; it need not be unit: t is then in units of
    /// `ray.dir`).
    #[inline]
    pub fn new(ray: &Ray) -> ShearedRay {
        let d = ray.dir.to_array();
        let a = ray.dir.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        ShearedRay {
            org: ray.origin,
            k: [kx, ky, kz],
            s: [d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]],
        }
    }

    /// Distance `t` and barycentric weights (of v0, v1, v2) of the hit with `t_min < t < t_max`,
    /// if any.
    #[inline(always)]
    pub fn intersect(
        &self,
        v0: Vec3,
        v1: Vec3,
        v2: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, [f32; 3])> {
        let [kx, ky, kz] = self.k;
        let [sx, sy, sz] = self.s;
        let a = (v0 - self.org).to_array();
        let b = (v1 - self.org).to_array();
        let c = (v2 - self.org).to_array();
        let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
        let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
        let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            // Exact in f64: the products of two f32 values are representable.
            let f =
                |p: f32, q: f32, r: f32, s: f32| (p as f64 * q as f64 - r as f64 * s as f64) as f32;
            u = f(cx, by, cy, bx);
            v = f(ax, cy, ay, cx);
            w = f(bx, ay, by, ax);
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let (az, bz, cz) = (sz * a[kz], sz * b[kz], sz * c[kz]);
        let t_scaled = u * az + v * bz + w * cz;
        // Compare t·det against the range without dividing: flip by det's sign.
        let sign = det.signum();
        let ts = t_scaled * sign;
        let ad = det * sign;
        if ts <= t_min * ad || ts >= t_max * ad {
            return None;
        }
        let inv = 1.0 / det;
        Some((t_scaled * inv, [u * inv, v * inv, w * inv]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_inside_and_misses_outside() {
        let (a, b, c) = (
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        );
        let r = ShearedRay::new(&Ray::new(Vec3::new(0.25, 0.25, 5.0), -Vec3::Z));
        let (t, w) = r.intersect(a, b, c, 0.0, f32::INFINITY).unwrap();
        assert!((t - 5.0).abs() < 1e-6);
        assert!((w[0] - 0.5).abs() < 1e-6 && (w[1] - 0.25).abs() < 1e-6);
        // other winding too
        assert!(r.intersect(a, c, b, 0.0, f32::INFINITY).is_some());
        assert!(r.intersect(a, b, c, 0.0, 4.0).is_none());
        let miss = ShearedRay::new(&Ray::new(Vec3::new(0.75, 0.75, 5.0), -Vec3::Z));
        assert!(miss.intersect(a, b, c, 0.0, f32::INFINITY).is_none());
    }

    #[test]
    fn a_shared_edge_is_never_missed() {
        // Two triangles sharing the diagonal of a unit square; rays aimed at the diagonal.
        let (p0, p1, p2, p3) = (
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.1),
            Vec3::new(1.0, 1.0, 0.3),
            Vec3::new(0.0, 1.0, 0.2),
        );
        for i in 1..1000 {
            let s = i as f32 / 1000.0;
            let target = p0 + (p2 - p0) * s;
            let org = Vec3::new(0.3, -2.0, 4.0);
            let r = ShearedRay::new(&Ray::new(org, target - org));
            let h = r.intersect(p0, p1, p2, 0.0, f32::INFINITY).is_some()
                || r.intersect(p0, p2, p3, 0.0, f32::INFINITY).is_some();
            assert!(h, "ray {i} through the shared edge missed both");
        }
    }
}
