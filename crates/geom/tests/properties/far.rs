//! A link 10⁵ radii from the origin must be hit as cleanly as the same link at the origin
//! (OSPRay #274, #315, #600): same hits and misses, same distances to a small fraction of the
//! radius, no holes inside the silhouette.
//!
//! With `exact`, the far scene is an exact translation of the near one: near coordinates are
//! snapped to the grid of f32 numbers near the shift, so `near + shift` rounds nothing, and the
//! kernel, which only ever works on offsets, must give bit-identical answers. Without it the
//! translation rounds (as real data does) and the answers must agree to a small fraction of
//! the radius. Either way they are checked against the exact oracle. f32 spaces numbers near
//! 10⁵ r by 2⁻⁷ r ≈ 0.008 r, the floor the tolerances sit on.

use crate::common::*;
use gtubes_geom::{hull_distance, intersect_link, link_normal_on_ray, occludes_link};
use gtubes_math::{Sphere, Vec3};

fn snap(v: Vec3, grid: f32) -> Vec3 {
    (v / grid).round() * grid
}

#[derive(Debug)]
struct Worst {
    /// Largest |t_far - t_near| · |cos| / unit (radii are 0.3 to 1.5 units).
    t: f32,
    /// Largest |n_far - n_near| · r · |cos| / unit: the normal error as a position error
    /// across the ray (a t error moves a grazing hit along the surface by t / |cos|).
    normal: f32,
    /// Largest |t_far - t_oracle| · |cos| / unit.
    oracle: f32,
}

/// `unit` is a power of two (exact scaling). `camera_far`: rays start ~10⁵ r before the tube;
/// otherwise the camera is next to the far tube.
fn check(seed: u64, unit: f32, camera_far: bool, exact: bool) -> Worst {
    let mut rng = Rng::new(seed);
    // In [2^16, 2^17) units: there f32 steps are 2^-7 units. Inexact: 10⁵ along (1, 2, 3).
    let (shift, grid) = if exact {
        (
            unit * Vec3::new(70_000.0, 90_000.0, 110_000.0),
            unit / 128.0,
        )
    } else {
        (1e5 * unit * Vec3::new(1.0, 2.0, 3.0).normalize(), 0.0)
    };
    let snap = |v: Vec3, g: f32| if exact { snap(v, g) } else { v };
    let (mut hits, mut misses) = (0, 0);
    let mut worst = Worst {
        t: 0.0,
        normal: 0.0,
        oracle: 0.0,
    };
    for _ in 0..200 {
        let r0 = unit * rng.range(0.3, 1.5);
        let r1 = unit * rng.range(0.3, 1.5);
        let a = Sphere::new(Vec3::ZERO, r0);
        let b = Sphere::new(snap(unit * rng.range(2.0, 8.0) * rng.unit(), grid), r1);
        let (fa, fb) = (
            Sphere::new(a.center + shift, r0),
            Sphere::new(b.center + shift, r1),
        );
        assert!(
            !exact || fb.center - shift == b.center,
            "translation must be exact"
        );
        let r = r0.min(r1);
        for _ in 0..20 {
            let (org, dir) = random_ray(&mut rng, a, b);
            let (org, far_org) = if camera_far {
                // Back the origin off by 10⁵ units on the coarser grid of numbers up to 2^18.
                let far_org = snap(org + shift - 1e5 * unit * dir, 2.0 * grid);
                (far_org - shift, far_org)
            } else {
                let org = snap(org, grid);
                (org, org + shift)
            };
            assert!(
                !exact || far_org - shift == org,
                "translation must be exact"
            );
            // The reference, decided by the exact oracle in the near frame.
            let d = |t: f32| hull_distance(org + t * dir, a, b);
            let reach = (org - a.center).length() + 20.0 * unit;
            let (t_star, d_min) = convex_min(d, 0.0, reach);
            let got = combined_hit(far_org, dir, fa, fb, 0.0);
            let near = combined_hit(org, dir, a, b, 0.0);
            if d_min > 0.05 * r {
                assert!(got.is_none(), "ghost hit far away: {got:?}");
                assert!(!occludes_link(
                    far_org,
                    dir,
                    fa,
                    Some(fb),
                    0.0,
                    f32::INFINITY
                ));
                misses += 1;
                continue;
            }
            if d_min > -0.05 * r {
                continue; // the silhouette's rim, ambiguous at this distance
            }
            let (t_far, n_far) = got.unwrap_or_else(|| panic!("hole inside the silhouette"));
            let (t_near, n_near) = near.expect("near case must hit");
            let cos = n_near.dot(dir).abs().max(0.2);
            worst.t = worst.t.max((t_far - t_near).abs() * cos / unit);
            worst.normal = worst.normal.max((n_far - n_near).length() * r * cos / unit);
            let t_ref = bisect(d, 0.0, t_star);
            worst.oracle = worst.oracle.max((t_far - t_ref).abs() * cos / unit);
            hits += 1;
        }
    }
    assert!(hits > 1500 && misses > 300, "{hits} {misses}");
    worst
}

#[test]
fn far_tube_near_camera() {
    for (seed, unit) in [(10, 1.0), (11, 1.0 / 64.0)] {
        // Exact translation: bit-identical to the tube at the origin, and exact.
        let w = check(seed, unit, false, true);
        assert!(w.t == 0.0 && w.normal == 0.0 && w.oracle < 1e-4, "{w:?}");
        // Rounded translation: only the rounding of the inputs (~0.004 units each) shows.
        let w = check(seed + 100, unit, false, false);
        assert!(w.t < 0.02 && w.normal < 0.04 && w.oracle < 0.02, "{w:?}");
    }
}

#[test]
fn far_tube_far_camera() {
    for (seed, unit) in [(12, 1.0), (13, 1.0 / 64.0)] {
        // Rays 10⁵ units long: t itself has steps of 0.008 units; hits are good to a few.
        let w = check(seed, unit, true, true);
        assert!(w.t == 0.0 && w.normal == 0.0 && w.oracle < 0.05, "{w:?}");
        // Normals have a second floor here. Just inside the tangent circle, sphere b's surface
        // runs inside the stump, a gap growing as δ²/r with the distance δ from the circle. When
        // the gap is below the 0.008 step of t, either surface may come first, and their
        // normals differ by δ/r ~ sqrt(2 · 0.008 / r) ≈ 0.13 for r = 1. (Seen: sphere b first
        // in one frame, the stump in the other, 3 ulps of t apart.) The neighbour CSG of §4.3
        // removes that inner sphere surface.
        let w = check(seed + 100, unit, true, false);
        assert!(w.t < 0.04 && w.normal < 0.2 && w.oracle < 0.05, "{w:?}");
    }
}

#[test]
fn far_cylinder_shading_is_stable() {
    // OSPRay #600: a cylinder from (0,0,0) to (x,0,0) breaks for x beyond 1e4..3e4. Walk a
    // row of rays across a unit-radius cylinder at x = 1e5: every ray inside |y| < 0.95 hits,
    // at the analytic distance, with a normal whose y is the offset (no acne, no holes).
    let a = Sphere::new(Vec3::new(1e5, 0.0, 0.0), 1.0);
    let b = Sphere::new(Vec3::new(1e5 + 10.0, 0.0, 0.0), 1.0);
    for i in 0..=190 {
        let y = -0.95 + 0.01 * i as f32;
        let org = Vec3::new(1e5 + 5.0, y, -10.0);
        let h = intersect_link(org, Vec3::Z, a, Some(b), 0.0, f32::INFINITY).expect("hole");
        let expect = 10.0 - (1.0 - y * y).sqrt();
        assert!((h.t - expect).abs() < 1e-4, "y {y}: t {} vs {expect}", h.t);
        let n = link_normal_on_ray(a, Some(b), h.surface, org, Vec3::Z, h.t);
        assert!(
            (n.y - y).abs() < 1e-4 && n.x.abs() < 1e-4,
            "y {y}: normal {n}"
        );
    }
}
