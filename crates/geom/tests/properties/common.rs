//! Shared helpers: generators of links and rays (over the workspace's test RNG).

use gtubes_geom::{hull_distance, intersect_link, link_normal_on_ray, sphere_interval, LinkHit};
use gtubes_math::{Sphere, Vec3};

pub use gtubes_testkit::Rng;

/// What kind of link a generator produced (for per-kind coverage counts).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    General,
    Cylinder,
    PointedA,
    PointedB,
    Degenerate,
    Line,
}

/// A random link around the origin: mostly proper cones of varied taper and length, plus the
/// special cases the kernel must survive.
pub fn random_link(rng: &mut Rng) -> (Sphere, Sphere, Kind) {
    let p0 = rng.in_box(1.0);
    let len = rng.range(0.05, 5.0);
    let p1 = p0 + len * rng.unit();
    let r = |rng: &mut Rng| rng.range(0.02, 1.0);
    let x = rng.f();
    let (r0, r1, kind) = if x < 0.08 {
        // One sphere inside (or touching from inside) the other.
        let big = rng.range(0.5, 1.5);
        let inner = rng.range(0.0, big);
        let c = p0 + rng.range(0.0, big - inner) * rng.unit();
        let (a, b) = (Sphere::new(p0, big), Sphere::new(c, inner));
        return if rng.f() < 0.5 {
            (a, b, Kind::Degenerate)
        } else {
            (b, a, Kind::Degenerate)
        };
    } else if x < 0.10 {
        (0.0, 0.0, Kind::Line)
    } else if x < 0.18 {
        (0.0, r(rng), Kind::PointedA)
    } else if x < 0.26 {
        (r(rng), 0.0, Kind::PointedB)
    } else if x < 0.36 {
        let v = r(rng);
        (v, v, Kind::Cylinder)
    } else {
        (r(rng), r(rng), Kind::General)
    };
    let (a, b) = (Sphere::new(p0, r0), Sphere::new(p1, r1));
    if len * len <= (r1 - r0) * (r1 - r0) {
        return (a, b, Kind::Degenerate);
    }
    (a, b, kind)
}

/// The size that tolerances scale with.
pub fn size(a: Sphere, b: Sphere) -> f32 {
    a.radius
        .max(b.radius)
        .max((b.center - a.center).length())
        .max(1e-3)
}

/// A ray from outside the hull aimed at a random point near the link (most rays hit).
pub fn random_ray(rng: &mut Rng, a: Sphere, b: Sphere) -> (Vec3, Vec3) {
    let s = size(a, b);
    let mid = 0.5 * (a.center + b.center);
    loop {
        let org = mid + rng.range(2.0, 6.0) * s * rng.unit();
        if hull_distance(org, a, b) <= 0.1 * s {
            continue;
        }
        let t = rng.f();
        let target = a.center.lerp(b.center, t)
            + rng.range(0.0, 1.3) * (a.radius.max(b.radius) + 1e-3) * rng.unit();
        if let Some(dir) = (target - org).try_normalize() {
            return (org, dir);
        }
    }
}

/// Closest hit of the whole hull as the scene sees it: link primitive a->b plus sphere b's own,
/// with the normal formed from offsets (precise for far-away tubes).
pub fn combined_hit(org: Vec3, dir: Vec3, a: Sphere, b: Sphere, t_min: f32) -> Option<(f32, Vec3)> {
    let link = intersect_link(org, dir, a, Some(b), t_min, f32::INFINITY);
    let sb = sphere_interval(org, dir, b)
        .and_then(|i| [i.t_in, i.t_out].into_iter().find(|&t| t > t_min));
    let b_normal = |t: f32| ((org - b.center) + t * dir).normalize();
    let link_n = |h: LinkHit| link_normal_on_ray(a, Some(b), h.surface, org, dir, h.t);
    match (link, sb) {
        (Some(h), Some(t)) if t < h.t => Some((t, b_normal(t))),
        (Some(h), _) => Some((h.t, link_n(h))),
        (None, Some(t)) => Some((t, b_normal(t))),
        (None, None) => None,
    }
}

/// Minimum of a convex function on [lo, hi] by golden-section search: (argmin, min).
pub fn convex_min(f: impl Fn(f32) -> f32, mut lo: f32, mut hi: f32) -> (f32, f32) {
    let g = 0.618_034_f32;
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    let t = 0.5 * (lo + hi);
    (t, f(t))
}

/// Root of `f` on [lo, hi] with f(lo) > 0 >= f(hi), by bisection.
pub fn bisect(f: impl Fn(f32) -> f32, mut lo: f32, mut hi: f32) -> f32 {
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if f(m) > 0.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}
