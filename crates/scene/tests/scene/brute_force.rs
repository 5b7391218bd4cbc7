//! The scene against two independent references:
//! 1. a linear scan over every primitive with the same intersector (checks the BVH: it may
//!    never lose or change a hit), and
//! 2. the exact distance function of the convex hull of two spheres (checks the geometry and
//!    watertightness without sharing any intersector code). The distance to a convex set is a
//!    convex function along a line, so its minimum over the ray is found by golden-section
//!    search, and the first root by bisection.

use gtubes_gen::{branching_polyline, demo_neuron, Pcg32};
use gtubes_geom::{hull_distance, intersect_link};
use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_scene::Scene;
use gtubes_tubes::{TubeSet, NO_PARENT};

fn prims(set: &TubeSet) -> Vec<(Sphere, Option<Sphere>)> {
    (0..set.len())
        .map(|i| {
            let p = set.parent()[i];
            (
                set.points()[i],
                (p != NO_PARENT).then(|| set.points()[p as usize]),
            )
        })
        .collect()
}

fn scan(set: &TubeSet, ray: &Ray) -> Option<f32> {
    let mut best = f32::INFINITY;
    for (a, b) in prims(set) {
        if let Some(h) = intersect_link(ray.origin, ray.dir, a, b, 0.0, best) {
            best = h.t;
        }
    }
    best.is_finite().then_some(best)
}

/// Distance from the ray point at t to the primitive's solid (sphere, or hull of both spheres).
fn solid_distance(a: Sphere, b: Option<Sphere>, p: Vec3) -> f32 {
    match b {
        Some(b) => hull_distance(p, a, b),
        None => (p - a.center).length() - a.radius,
    }
}

/// (min distance along the ray within [0, t_far], its argmin), by golden-section search.
fn min_along(f: &dyn Fn(f32) -> f32, mut lo: f32, mut hi: f32) -> (f32, f32) {
    let g = 0.618_034_f32;
    for _ in 0..80 {
        let m1 = hi - g * (hi - lo);
        let m2 = lo + g * (hi - lo);
        if f(m1) < f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let t = 0.5 * (lo + hi);
    (f(t), t)
}

/// Oracle: `Some(t)` of the first entry if the ray clearly penetrates the union, `None` if it
/// clearly misses, `Err(())` when it grazes within `margin` (ambiguous in f32, not checked).
fn oracle(set: &TubeSet, ray: &Ray, t_far: f32, margin: f32) -> Result<Option<f32>, ()> {
    let mut first = f32::INFINITY;
    let mut grazing = false;
    for (a, b) in prims(set) {
        let f = |t: f32| solid_distance(a, b, ray.at(t));
        // Only the stretch of ray near this primitive matters: clip to its bounding sphere.
        let (c, r) = match b {
            Some(b) => (
                (a.center + b.center) * 0.5,
                (a.center - b.center).length() * 0.5 + a.radius.max(b.radius),
            ),
            None => (a.center, a.radius),
        };
        let tc = (c - ray.origin).dot(ray.dir);
        let (lo, hi) = ((tc - r).max(0.0), (tc + r).min(t_far));
        if lo > hi {
            continue;
        }
        let (dmin, tmin) = min_along(&f, lo, hi);
        if dmin > margin {
            continue;
        }
        if dmin > -margin {
            grazing = true;
            continue;
        }
        // bisection for the entry between lo (outside, unless the origin is inside) and tmin
        let (mut x0, mut x1) = (lo, tmin);
        for _ in 0..60 {
            let m = 0.5 * (x0 + x1);
            if f(m) > 0.0 {
                x0 = m;
            } else {
                x1 = m;
            }
        }
        first = first.min(0.5 * (x0 + x1));
    }
    if first.is_finite() {
        Ok(Some(first))
    } else if grazing {
        Err(())
    } else {
        Ok(None)
    }
}

fn random_rays(set: &TubeSet, n: usize, seed: u64) -> Vec<Ray> {
    let b = set.stats().bounds;
    let (c, r) = (b.center(), b.extent().length() * 0.5);
    let mut rng = Pcg32::new(seed);
    (0..n)
        .map(|_| {
            let o = c + rng.unit_vector() * r * 1.5;
            // aim near a random control point (within twice its radius) so that about half the
            // rays hit and many graze
            let s = set.points()[rng.below(set.len() as u32) as usize];
            let target = s.center + rng.unit_vector() * (2.0 * s.radius * rng.f32());
            Ray::new(o, target - o)
        })
        .collect()
}

#[test]
fn bvh_equals_linear_scan() {
    let set = demo_neuron(11);
    let scene = Scene::build(&set);
    let mut hits = 0;
    for ray in random_rays(&set, 3000, 5) {
        let want = scan(&set, &ray);
        let got = scene.closest(&ray, 0.0, f32::INFINITY).map(|h| h.t);
        assert_eq!(got, want, "ray {ray:?}");
        assert_eq!(scene.occluded(&ray, 0.0, f32::INFINITY), want.is_some());
        if let Some(t) = want {
            hits += 1;
            // occlusion respects t_max
            assert!(!scene.occluded(&ray, 0.0, t * 0.999));
        }
    }
    assert!(hits > 300, "too few hits to test anything: {hits}");
}

/// Packets of eight coherent rays (a pinhole's 4 × 2 block, pixel pitch varied) and a few
/// incoherent ones find exactly the linear scan's nearest hits, and the single-ray query's hit
/// records wherever both name the same piece.
#[test]
fn packets_equal_linear_scan() {
    use gtubes_scene::PACKET;
    let set = demo_neuron(11);
    let scene = Scene::build(&set);
    let mut rng = Pcg32::new(21);
    let targets = random_rays(&set, 400, 13);
    let (mut hits, mut same_piece) = (0, 0);
    for (k, aim) in targets.iter().enumerate() {
        let pitch = [1e-4, 1e-3, 2e-2, 0.3][k % 4];
        let (right, up) = (
            aim.dir.cross(Vec3::Y).normalize_or(Vec3::X),
            aim.dir.cross(Vec3::X).normalize_or(Vec3::Z),
        );
        let rays: [Ray; PACKET] = std::array::from_fn(|i| {
            let (x, y) = ((i % 4) as f32 - 1.5, (i / 4) as f32 - 0.5);
            let jitter = if k % 9 == 0 { rng.f32() } else { 0.0 };
            Ray::new(
                aim.origin,
                aim.dir + pitch * ((x + jitter) * right + y * up),
            )
        });
        let lanes = if k % 5 == 0 { 0b1011_0110 } else { 0xff };
        let mut got = [None; PACKET];
        scene.closest_packet(&rays, lanes, 0.0, f32::INFINITY, &mut got);
        for (i, ray) in rays.iter().enumerate() {
            if lanes >> i & 1 == 0 {
                assert!(got[i].is_none());
                continue;
            }
            let want = scan(&set, ray);
            assert_eq!(got[i].map(|h| h.t), want, "packet {k} ray {i}: {ray:?}");
            let one = scene.closest(ray, 0.0, f32::INFINITY);
            if let (Some(p), Some(o)) = (got[i], one) {
                hits += 1;
                if (p.slot, p.surface) == (o.slot, o.surface) {
                    same_piece += 1;
                    assert_eq!((p.normal, p.position, p.u), (o.normal, o.position, o.u));
                }
            }
        }
    }
    assert!(hits > 500, "too few hits to test anything: {hits}");
    assert!(
        same_piece * 100 >= hits * 99,
        "{same_piece} of {hits} on the same piece"
    );
}

#[test]
fn scene_matches_distance_function_oracle() {
    let set = branching_polyline(120, 3);
    let scene = Scene::build(&set);
    let rmin = set
        .points()
        .iter()
        .map(|s| s.radius)
        .fold(f32::INFINITY, f32::min);
    let margin = 1e-3 * rmin.max(1e-3);
    let (mut checked, mut hits) = (0, 0);
    for ray in random_rays(&set, 1500, 9) {
        let Ok(want) = oracle(&set, &ray, 1e6, margin) else {
            continue;
        };
        checked += 1;
        let got = scene.closest(&ray, 0.0, f32::INFINITY);
        match (want, got) {
            (None, None) => {}
            (Some(t), Some(h)) => {
                hits += 1;
                assert!(
                    (h.t - t).abs() < 1e-3 * t.max(1.0),
                    "t {} vs oracle {t} for {ray:?}",
                    h.t
                );
                // the normal is the outward unit normal of the union there
                assert!((h.normal.length() - 1.0).abs() < 1e-3);
                assert!(
                    h.normal.dot(ray.dir) < 0.0,
                    "hit from outside faces the ray"
                );
            }
            (w, g) => panic!("oracle {w:?} but scene {:?} for {ray:?}", g.map(|h| h.t)),
        }
    }
    assert!(
        checked > 1300 && hits > 400,
        "checked {checked}, hits {hits}"
    );
}

/// Watertightness: a long varying-radius polyline with bifurcations and radius jumps, seen
/// from many directions; inside its silhouette (where the oracle says the ray clearly enters
/// the union) no pixel may miss.
#[test]
fn watertight_from_many_angles() {
    let set = branching_polyline(60, 21);
    let scene = Scene::build(&set);
    let b = set.stats().bounds;
    let (c, r) = (b.center(), b.extent().length() * 0.5);
    let mut rng = Pcg32::new(77);
    let mut inside = 0;
    for _view in 0..12 {
        let eye = c + rng.unit_vector() * r * 2.5;
        let f = (c - eye).normalize();
        let up = if f.y.abs() > 0.9 { Vec3::Z } else { Vec3::Y };
        let rt = f.cross(up).normalize();
        let u = rt.cross(f);
        let n = 48;
        for py in 0..n {
            for px in 0..n {
                let x = (px as f32 + 0.5) / n as f32 * 2.0 - 1.0;
                let y = 1.0 - (py as f32 + 0.5) / n as f32 * 2.0;
                let ray = Ray::new(eye, f + rt * (x * 0.3) + u * (y * 0.3));
                let margin = 0.02;
                if let Ok(Some(_)) = oracle(&set, &ray, 1e6, margin) {
                    inside += 1;
                    assert!(
                        scene.closest(&ray, 0.0, f32::INFINITY).is_some(),
                        "hole at {ray:?}"
                    );
                }
            }
        }
    }
    assert!(inside > 1000, "silhouettes too small to test: {inside}");
}

/// A scene 10^5 radii from the origin renders like the same scene at the origin. Points and ray
/// origins sit on a 1/64 grid and the offset is 2^17 per axis, so the translation is exact in
/// f32 and any difference comes from the intersector's own precision, not from the input.
#[test]
fn far_from_origin_renders_like_at_origin() {
    let q = |v: Vec3| (v * 64.0).round() / 64.0;
    let base = branching_polyline(40, 4);
    let parent: Vec<i64> = base
        .parent()
        .iter()
        .map(|&p| if p == NO_PARENT { -1 } else { p as i64 })
        .collect();
    let near: Vec<Sphere> = base
        .points()
        .iter()
        .map(|s| Sphere::new(q(s.center), s.radius))
        .collect();
    let offset = Vec3::splat(131072.0);
    let far: Vec<Sphere> = near
        .iter()
        .map(|s| Sphere::new(s.center + offset, s.radius))
        .collect();
    let set = TubeSet::new(near, &parent).unwrap();
    let moved = TubeSet::new(far, &parent).unwrap();
    let (s0, s1) = (Scene::build(&set), Scene::build(&moved));
    let (mut both, mut disagree) = (0, 0);
    for ray in random_rays(&set, 3000, 8) {
        let ray = Ray {
            origin: q(ray.origin),
            dir: ray.dir,
        };
        let r1 = Ray {
            origin: ray.origin + offset,
            dir: ray.dir,
        };
        let (h0, h1) = (
            s0.closest(&ray, 0.0, f32::INFINITY),
            s1.closest(&r1, 0.0, f32::INFINITY),
        );
        match (h0, h1) {
            (Some(a), Some(b)) => {
                both += 1;
                assert!(
                    (a.t - b.t).abs() < 1e-3 * a.t,
                    "t {} vs {} for {ray:?}",
                    a.t,
                    b.t
                );
                assert!(
                    a.normal.dot(b.normal) > 0.999,
                    "{:?} vs {:?}",
                    a.normal,
                    b.normal
                );
            }
            (None, None) => {}
            _ => disagree += 1,
        }
    }
    assert!(both > 500, "{both}");
    assert_eq!(disagree, 0, "rays that hit one scene and miss the other");
}
