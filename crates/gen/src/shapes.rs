//! Small analytic test shapes.

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;

use crate::Pcg32;

/// A Y: a trunk of radius 1 from the origin up to (0, 4, 0), forking into two branches of
/// different radii. Five points, four links, one bifurcation.
pub fn y_branch() -> TubeSet {
    let p = |x, y, r| Sphere::new(Vec3::new(x, y, 0.0), r);
    let pts = vec![
        p(0.0, 0.0, 1.0),
        p(0.0, 4.0, 0.9),
        p(-3.0, 7.0, 0.5),
        p(3.0, 7.5, 0.7),
        p(3.5, 10.0, 0.2),
    ];
    TubeSet::new(pts, &[-1, 0, 1, 1, 3]).expect("valid")
}

/// A long random polyline with smoothly varying radius (including near-zero radii and sudden
/// radius jumps) and side branches every few points: the watertightness test scene.
pub fn branching_polyline(n: usize, seed: u64) -> TubeSet {
    let mut rng = Pcg32::new(seed);
    let mut pts: Vec<Sphere> = Vec::with_capacity(n);
    let mut parent = Vec::with_capacity(n);
    let mut pos = Vec3::ZERO;
    let mut dir = Vec3::X;
    let mut trunk_last: i64 = -1;
    for i in 0..n {
        let branch = i % 7 == 6 && trunk_last >= 0;
        let phase = i as f32 * 0.37;
        let mut r = 0.5 + 0.4 * phase.sin();
        if i % 11 == 5 {
            r *= 2.5; // an abrupt jump: steep cones
        }
        if branch {
            let origin = pts[trunk_last as usize];
            let side = rng.unit_vector();
            pts.push(Sphere::new(origin.center + side * 2.0, r * 0.5));
            parent.push(trunk_last);
            continue;
        }
        dir = (dir + rng.unit_vector() * 0.5).normalize();
        pos += dir * 1.2;
        pts.push(Sphere::new(pos, r));
        parent.push(trunk_last);
        trunk_last = i as i64;
    }
    TubeSet::new(pts, &parent).expect("valid")
}
