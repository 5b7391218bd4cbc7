//! Exact signed distance to the convex hull of two spheres: the test oracle.
//!
//! Derived from convexity, not from the cone construction, so it shares no formula with the
//! intersector. For a convex body `K` with support function `σ(n) = max_{x∈K} n·x`, the signed
//! distance is `d(q) = max_{|n|=1} (n·q - σ(n))`, outside (distance to the nearest point) and
//! inside (minus the distance to the nearest supporting plane, which for a convex body is the
//! nearest boundary point) alike. The hull of two balls has
//! `σ(n) = max(n·c_a + r_a, n·c_b + r_b)`, so
//!
//! ```text
//! d(q) = max_n min(f_a(n), f_b(n)),   f_a(n) = n·(q - c_a) - r_a,   f_b(n) = n·(q - c_b) - r_b.
//! ```
//!
//! By rotational symmetry the best `n` lies in the plane of the axis and `q`, so the problem is
//! 2-D in (axial, radial) coordinates `(s, ρ)`, `ρ >= 0`. The maximum of a min of two functions
//! on the circle is at a maximiser of one of them, `n_a = (q - c_a)/|q - c_a|` or `n_b`, or where
//! they are equal, `n·(c_b - c_a) = r_a - r_b`; in 2-D the better of those two directions has
//! positive radial part. Evaluating `min(f_a, f_b)` at the (up to) three candidates and taking
//! the maximum gives `d(q)` exactly, with no case analysis that could be wrong.

use gtubes_math::{Sphere, Vec3};

/// Signed distance from `p` to the convex hull of spheres `a` and `b` (negative inside).
///
/// Exact for every pair, including one sphere inside the other and zero radii; meant for tests
/// and checks, not for the hot path (it takes several square roots).
pub fn hull_distance(p: Vec3, a: Sphere, b: Sphere) -> f32 {
    // 2-D coordinates: a at (0, 0), b at (len, 0), p at (s, rho).
    let axis = b.center - a.center;
    let len = axis.length();
    let x = p - a.center;
    let (s, rho) = if len > 0.0 {
        let e = axis / len;
        let s = x.dot(e);
        (s, (x - s * e).length())
    } else {
        (0.0, x.length())
    };
    let q = [s, rho];
    let f = |n: [f32; 2]| {
        let fa = n[0] * q[0] + n[1] * q[1] - a.radius;
        let fb = n[0] * (q[0] - len) + n[1] * q[1] - b.radius;
        fa.min(fb)
    };
    let unit = |v: [f32; 2]| {
        let l = (v[0] * v[0] + v[1] * v[1]).sqrt();
        if l > 0.0 {
            [v[0] / l, v[1] / l]
        } else {
            [0.0, 1.0]
        }
    };
    let mut best = f(unit(q)).max(f(unit([q[0] - len, q[1]])));
    // Switching directions n·(len, 0) = r_a - r_b: n_s = (r_a - r_b) / len.
    if len > 0.0 {
        let ns = (a.radius - b.radius) / len;
        if ns.abs() < 1.0 {
            best = best.max(f([ns, (1.0 - ns * ns).sqrt()]));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_distances() {
        let a = Sphere::new(Vec3::ZERO, 1.0);
        let b = Sphere::new(Vec3::new(4.0, 0.0, 0.0), 1.0);
        let d = |p: Vec3| hull_distance(p, a, b);
        assert!((d(Vec3::new(2.0, 3.0, 0.0)) - 2.0).abs() < 1e-6);
        assert!((d(Vec3::new(2.0, 0.0, 0.0)) + 1.0).abs() < 1e-6);
        assert!((d(Vec3::new(-3.0, 0.0, 0.0)) - 2.0).abs() < 1e-6);
        assert!((d(Vec3::new(7.0, 0.0, 4.0)) - 4.0).abs() < 1e-6);
        assert!((d(Vec3::new(0.0, 0.0, 0.5)) + 0.5).abs() < 1e-6);
    }

    #[test]
    fn contained_sphere_is_ignored() {
        let a = Sphere::new(Vec3::ZERO, 3.0);
        let b = Sphere::new(Vec3::X, 1.0);
        for p in [
            Vec3::new(5.0, 0.0, 0.0),
            Vec3::new(-1.0, 2.0, 7.0),
            Vec3::new(0.5, 0.2, 0.0),
        ] {
            let expect = p.length() - 3.0;
            assert!((hull_distance(p, a, b) - expect).abs() < 1e-5);
            assert!((hull_distance(p, b, a) - expect).abs() < 1e-5);
        }
    }

    #[test]
    fn cone_wall_distance() {
        // r0 = 1, r1 = 4, L = 5: the wall's unit normal is (-0.6, 0.8) and passes at distance 1
        // from a's centre; a point 2 out along that normal from the wall midpoint.
        let a = Sphere::new(Vec3::ZERO, 1.0);
        let b = Sphere::new(Vec3::new(5.0, 0.0, 0.0), 4.0);
        let foot = Vec3::new(1.0, 2.0, 0.0); // on the wall: n·foot = -0.6 + 1.6 = 1
        let p = foot + 2.0 * Vec3::new(-0.6, 0.8, 0.0);
        assert!((hull_distance(p, a, b) - 2.0).abs() < 1e-5);
        assert!(hull_distance(foot, a, b).abs() < 1e-6);
    }
}
