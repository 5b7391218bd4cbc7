//! Exterior surfaces of the union against an independent brute force: the sign changes of the
//! exact signed distance to the union, sampled densely along each ray.
//!
//! The distance to the union is the minimum over links of `hull_distance` (the convex hull of a
//! link's two spheres is exactly its sphere + stump + sphere) and over lone points of the sphere
//! distance; it shares no formula with the interval kernels or the sweep. A ray whose count at
//! 4,000 samples differs from the sweep is resampled at 64,000; only a ray that still differs
//! and does not graze the surface (`|d|` dips below 1e-4 of the radius without a sign change)
//! counts as a failure, and none may fail.

use gtubes_gen::{branching_polyline, y_branch, Pcg32};
use gtubes_geom::hull_distance;
use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_scene::{Scene, SurfaceHit, SurfaceMode, SurfaceScratch};
use gtubes_tubes::{TubeSet, NO_PARENT};

fn distance(set: &TubeSet, p: Vec3) -> f32 {
    let mut d = f32::INFINITY;
    for (i, &a) in set.points().iter().enumerate() {
        let b = match set.parent()[i] {
            NO_PARENT => a,
            q => set.points()[q as usize],
        };
        d = d.min(hull_distance(p, a, b));
    }
    d
}

/// Sign changes of the distance on `n` samples over `[0, t_end]`, and whether a sample came
/// within `graze` of the surface without the sign changing around it.
fn brute(set: &TubeSet, ray: &Ray, t_end: f32, n: usize, graze: f32) -> (u32, bool) {
    let mut count = 0;
    let mut near = false;
    let mut prev = distance(set, ray.origin);
    let mut prev_prev = prev;
    for k in 1..=n {
        let t = t_end * k as f32 / n as f32;
        let d = distance(set, ray.at(t));
        if (d < 0.0) != (prev < 0.0) {
            count += 1;
        } else if prev.abs() < graze && (prev_prev < 0.0) == (prev < 0.0) {
            near = true;
        }
        prev_prev = prev;
        prev = d;
    }
    (count, near)
}

fn surfaces(scene: &Scene, ray: &Ray, mode: SurfaceMode) -> Vec<SurfaceHit> {
    surfaces_with(scene, ray, mode, SurfaceScratch::default())
}

/// The surfaces through `scratch` (a fresh one collects every piece first in sweep mode;
/// [`SurfaceScratch::windows_first`] takes the windows).
fn surfaces_with(
    scene: &Scene,
    ray: &Ray,
    mode: SurfaceMode,
    mut scratch: SurfaceScratch,
) -> Vec<SurfaceHit> {
    let mut v = Vec::new();
    scene.surfaces(ray, 0.0, f32::INFINITY, mode, &mut scratch, |s| {
        v.push(s);
        true
    });
    v
}

/// Rays from a sphere around the scene towards random points of its bounds.
fn check(name: &str, set: &TubeSet, rays: usize, seed: u64) {
    let scene = Scene::build(set);
    let b = scene.bounds();
    let c = (b.min + b.max) * 0.5;
    let rad = (b.max - b.min).length() * 0.5;
    let r_min = set
        .points()
        .iter()
        .map(|p| p.radius)
        .filter(|&r| r > 0.0)
        .fold(f32::INFINITY, f32::min);
    let mut rng = Pcg32::new(seed);
    let (mut hit, mut layered, mut failures) = (0, 0, Vec::new());
    for k in 0..rays {
        let from = c + rng.unit_vector() * (rad * 1.5);
        // Aim near a random control point, so most rays meet the tubes (grazing ones included).
        // Not exactly at a radius-0 end: a ray through a cone's apex meets a double root, whose
        // rounding (sqrt of an ulp) is a sliver no sampling can resolve.
        let q = set.points()[rng.below(set.points().len() as u32) as usize];
        let aim = q.center + rng.unit_vector() * (q.radius.max(0.1) * 1.2 * rng.f32());
        let ray = Ray::new(from, aim - from);
        let sweep = surfaces(&scene, &ray, SurfaceMode::Sweep);
        let csg = surfaces(&scene, &ray, SurfaceMode::Csg);
        assert_eq!(sweep, csg, "{name} ray {k}: the two modes differ");
        let windows = surfaces_with(
            &scene,
            &ray,
            SurfaceMode::Sweep,
            SurfaceScratch::windows_first(),
        );
        assert_eq!(
            windows, csg,
            "{name} ray {k}: the windows and the CSG differ"
        );
        // Alternating entries and exits, in order, each on the surface.
        for (i, s) in sweep.iter().enumerate() {
            assert_eq!(s.entering, i % 2 == 0, "{name} ray {k}: {sweep:?}");
            assert!(
                i == 0 || s.t >= sweep[i - 1].t,
                "{name} ray {k}: order {sweep:?}"
            );
            let d = distance(set, ray.at(s.t));
            assert!(
                d.abs() < 2e-4 * (1.0 + s.t),
                "{name} ray {k}: {s:?} is {d} off the surface"
            );
        }
        let got = sweep.len() as u32;
        let t_end = 3.0 * rad;
        let (mut want, _) = brute(set, &ray, t_end, 4_000, 0.0);
        if want != got {
            let (fine, near) = brute(set, &ray, t_end, 64_000, 1e-4 * r_min);
            want = fine;
            if want != got && !near {
                failures.push((k, got, want));
            }
        }
        hit += (got > 0) as usize;
        layered += (got > 2) as usize;
    }
    assert!(
        failures.is_empty(),
        "{name}: (ray, sweep, brute) {failures:?}"
    );
    assert!(
        hit > rays / 2,
        "{name}: only {hit} of {rays} rays meet the tubes"
    );
    assert!(
        layered >= 10,
        "{name}: only {layered} rays cross several surfaces"
    );
}

#[test]
fn y_branch_matches_brute_force() {
    check("y-branch", &y_branch(), 600, 1);
}

#[test]
fn rapidly_changing_radius_and_branches_match_brute_force() {
    check("polyline", &branching_polyline(60, 7), 400, 2);
}

#[test]
fn crossing_lines_and_degenerate_links_match_brute_force() {
    let p = |x: f32, y: f32, z: f32, r: f32| Sphere::new(Vec3::new(x, y, z), r);
    let pts = vec![
        // Line 1 along x.
        p(-5.0, 0.0, 0.0, 0.8),
        p(0.0, 0.0, 0.0, 1.0),
        p(5.0, 0.0, 0.0, 0.6),
        // Line 2 crossing it at an angle, overlapping it at the middle.
        p(0.0, -5.0, 0.5, 0.7),
        p(0.0, 5.0, -0.5, 0.9),
        // Degenerate: a sphere inside its predecessor, a zero-length link, a zero radius end.
        p(0.0, 0.0, 6.0, 1.5),
        p(0.3, 0.2, 6.2, 0.4),
        p(0.3, 0.2, 6.2, 0.4),
        p(3.0, 1.0, 6.0, 0.0),
        // A lone sphere overlapping line 1's end.
        p(5.5, 0.4, 0.0, 0.7),
    ];
    let parent = [-1, 0, 1, -1, 3, -1, 5, 6, 7, -1];
    let set = TubeSet::new(pts, &parent).unwrap();
    check("crossing", &set, 800, 3);
}

/// Opaque scenes: the first surface of the sweep is the closest hit.
#[test]
fn first_surface_is_the_closest_hit() {
    let set = branching_polyline(200, 11);
    let scene = Scene::build(&set);
    let mut rng = Pcg32::new(5);
    let mut scratch = SurfaceScratch::default();
    let b = scene.bounds();
    for _ in 0..3000 {
        let from = (b.min + b.max) * 0.5 + rng.unit_vector() * 200.0;
        let aim = b.min + (b.max - b.min) * Vec3::new(rng.f32(), rng.f32(), rng.f32());
        let ray = Ray::new(from, aim - from);
        let mut first = None;
        scene.surfaces(
            &ray,
            0.0,
            f32::INFINITY,
            SurfaceMode::Sweep,
            &mut scratch,
            |s| {
                first = Some(s);
                false
            },
        );
        let hit = scene.closest(&ray, 0.0, f32::INFINITY);
        match (first, hit) {
            (None, None) => {}
            (Some(s), Some(h)) => {
                assert!(s.entering);
                assert!((s.t - h.t).abs() <= 1e-5 * h.t, "{s:?} vs {h:?}");
            }
            other => panic!("{other:?}"),
        }
    }
}

/// From inside a tube the first surface is the exit, with no entry reported at the origin, and
/// the joint sphere the ray passes inside the trunk is not a surface.
#[test]
fn ray_from_inside_reports_the_exit_only() {
    let scene = Scene::build(&y_branch());
    // Up the trunk's axis from its base sphere's centre: leaves the union at the fork's far
    // side, crossing the joint sphere at y = 4 and the branch stumps inside the union.
    let ray = Ray::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0));
    let s = surfaces(&scene, &ray, SurfaceMode::Sweep);
    assert_eq!(s.len(), 1, "{s:?}");
    assert!(!s[0].entering && (s[0].t - 1.0).abs() < 1e-6, "{s:?}");
    let ray = Ray::new(Vec3::new(0.0, 0.5, 0.0), Vec3::Y);
    let s = surfaces(&scene, &ray, SurfaceMode::Csg);
    assert_eq!(s.len(), 1, "{s:?}");
    assert!(!s[0].entering && s[0].t > 4.0, "{s:?}");
}
