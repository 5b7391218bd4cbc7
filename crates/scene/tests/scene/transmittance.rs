//! The any-order transmittance of shadow and AO rays (`Scene::transmittance`, the compact
//! layout's) against the product over the surfaces `Traceable::surfaces` hands out front to
//! back, which the brute-force tests of `surfaces.rs` check: random rays and segments through random neurons
//! (bifurcations, per-point opacity), crossing lines, and two real tractograms at the radius of
//! the benchmarks' dense bundles, from outside the tubes and from inside them.

use gtubes_gen::{branching_polyline, demo_neuron, y_branch, Pcg32};
use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_scene::{CompactScene, Scene, SurfaceMode, SurfaceScratch, Traceable};
use gtubes_tubes::TubeSet;
use std::path::Path;

/// The floor of the renderers' sweep (`gtubes_render::T_MIN`, 2⁻¹⁰).
const FLOOR: f32 = 1.0 / 1024.0;

/// `Π (1 − α·opacity)` over the front-to-back surfaces of `(t0, t1)`, 0 once below `floor`.
/// Through the windowed sweep (the collect-all path is what `transmittance` mostly takes on a
/// fresh or shared scratch, so the two are compared).
fn ordered<S: Traceable>(s: &S, ray: &Ray, t0: f32, t1: f32, opacity: f32, floor: f32) -> f32 {
    let mut scratch = SurfaceScratch::windows_first();
    let mut tr = 1.0f32;
    s.surfaces(ray, t0, t1, SurfaceMode::Sweep, &mut scratch, |h| {
        tr *= 1.0 - s.surface_alpha(ray, h) * opacity;
        if tr < floor {
            tr = 0.0;
            return false;
        }
        true
    });
    tr
}

/// Random per-point opacities in [0.05, 1], a fifth of them opaque.
fn with_opacity(set: TubeSet, seed: u64) -> TubeSet {
    let mut rng = Pcg32::new(seed);
    let a = (0..set.points().len())
        .map(|_| match rng.below(5) {
            0 => 1.0,
            _ => 0.05 + 0.95 * rng.f32(),
        })
        .collect();
    set.with_opacity(a).unwrap()
}

/// Compares `count` rays of each kind; returns how many ended strictly between 0 and 1 and how
/// many at 0 (so the caller can check the cases were all met).
fn compare<S: Traceable>(name: &str, s: &S, rays: usize, seed: u64) -> (usize, usize) {
    let b = s.bounds();
    let c = (b.min + b.max) * 0.5;
    let rad = (b.max - b.min).length() * 0.5;
    let mut rng = Pcg32::new(seed);
    let mut scratch = SurfaceScratch::default();
    let (mut partial, mut zero) = (0, 0);
    for k in 0..rays {
        let inside = k % 3 == 0;
        let dir = rng.unit_vector();
        let aim = b.min + (b.max - b.min) * Vec3::new(rng.f32(), rng.f32(), rng.f32());
        let ray = if inside {
            // From a hit point a little inside the surface, out through the scene (a ray
            // entering a tube, as a refraction or a sweep starting at ε would).
            let from = c + rng.unit_vector() * (rad * 1.5);
            let probe = Ray::new(from, aim - from);
            match s.closest(&probe, 0.0, f32::INFINITY) {
                Some(h) => Ray::new(h.position - h.normal * (0.3 * rng.f32() * rad * 1e-3), dir),
                None => Ray::new(aim, dir),
            }
        } else {
            let from = c + rng.unit_vector() * (rad * 1.5);
            Ray::new(from, aim - from)
        };
        // Whole rays, AO-length segments, segments that end anywhere (inside a tube too).
        let t1 = match k % 4 {
            0 => f32::INFINITY,
            1 => rad * 0.05 * rng.f32(),
            2 => rad * 0.3 * rng.f32(),
            _ => rad * 3.0 * rng.f32(),
        };
        let t0 = if k % 5 == 4 {
            rad * 0.1 * rng.f32()
        } else {
            0.0
        };
        for &opacity in &[0.1f32, 0.3, 0.5, 1.0] {
            for &floor in &[FLOOR, 0.0] {
                let want = ordered(s, &ray, t0, t1, opacity, floor);
                let got = s.transmittance(&ray, t0, t1, opacity, floor, &mut scratch);
                assert!(
                    (got - want).abs() <= 1e-6 * want.max(got),
                    "{name} ray {k} ({ray:?}, {t0}..{t1}) opacity {opacity} floor {floor}: \
                     {got} vs ordered {want}"
                );
                // Both of its paths: everything collected at once, and the windows.
                for mut fresh in [SurfaceScratch::default(), SurfaceScratch::windows_first()] {
                    let got = s.transmittance(&ray, t0, t1, opacity, floor, &mut fresh);
                    assert!(
                        (got - want).abs() <= 1e-6 * want.max(got),
                        "{name} ray {k} ({ray:?}, {t0}..{t1}) opacity {opacity} floor \
                         {floor}, fresh scratch: {got} vs ordered {want}"
                    );
                }
                if floor > 0.0 {
                    partial += (want > 0.0 && want < 1.0) as usize;
                    zero += (want == 0.0) as usize;
                }
            }
        }
    }
    (partial, zero)
}

fn check_both(name: &str, set: &TubeSet, rays: usize, seed: u64) -> (usize, usize) {
    let scene = Scene::build(set);
    let r = compare(name, &scene, rays, seed);
    let compact = CompactScene::from_scene(&scene).unwrap();
    compare(&format!("{name} (compact)"), &compact, rays / 4, seed + 1);
    r
}

#[test]
fn any_order_transmittance_is_the_ordered_product_on_random_tubes() {
    let sets = [
        ("y-branch", with_opacity(y_branch(), 1)),
        ("polyline", with_opacity(branching_polyline(80, 7), 2)),
        ("neuron", with_opacity(demo_neuron(3), 3)),
        ("neuron-uniform", demo_neuron(4)),
    ];
    for (i, (name, set)) in sets.iter().enumerate() {
        let (partial, zero) = check_both(name, set, 1500, 10 + i as u64);
        eprintln!("{name}: {partial} partial, {zero} zero");
        assert!(partial > 100, "{name}: only {partial} rays partly through");
        assert!(zero > 0, "{name}: only {zero} rays below the floor");
    }
}

#[test]
fn any_order_transmittance_through_crossing_tubes() {
    // A bundle of parallel lines crossed by another at right angles, overlapping at the
    // crossings (merged intervals the windows must not split), with lone spheres among them.
    let mut pts = Vec::new();
    let mut parent = Vec::new();
    for i in 0..8 {
        for j in 0..8 {
            let (x, y) = (i as f32 * 0.9, j as f32 * 0.9);
            parent.push(-1);
            pts.push(Sphere::new(Vec3::new(x, y, -4.0), 0.5));
            parent.push(pts.len() as i64 - 1);
            pts.push(Sphere::new(Vec3::new(x, y + 0.2, 4.0), 0.45));
        }
        let z = i as f32 - 3.5;
        parent.push(-1);
        pts.push(Sphere::new(Vec3::new(-2.0, 3.0, z), 0.6));
        parent.push(pts.len() as i64 - 1);
        pts.push(Sphere::new(Vec3::new(9.0, 3.5, z), 0.6));
        parent.push(-1);
        pts.push(Sphere::new(Vec3::new(3.0, 3.0 + 0.3 * z, z), 0.7));
    }
    let set = TubeSet::new(pts, &parent).unwrap();
    let (partial, zero) = check_both("crossing", &with_opacity(set.clone(), 5), 3000, 20);
    assert!(partial > 100 && zero > 50, "{partial} {zero}");
    check_both("crossing-uniform", &set, 1500, 21);
}

/// The real tractograms of the test data, at the radius that makes them dense.
#[test]
fn any_order_transmittance_through_real_tractograms() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    for (file, radius) in [
        ("trk/dipy_tracks300.trk", 0.8f32),
        ("tck/mrtrix_test_data_tracks.tck", 0.4),
    ] {
        let l = gtubes_formats::load(&root.join(file)).unwrap();
        let pts: Vec<Sphere> = l
            .tubes
            .points()
            .iter()
            .map(|p| Sphere::new(p.center, radius))
            .collect();
        let set = TubeSet::from_indices(pts, l.tubes.parent().to_vec()).unwrap();
        let (partial, zero) = check_both(file, &set, 1200, 30);
        eprintln!("{file}: {partial} partial, {zero} zero");
        assert!(partial > 50 && zero > 20, "{file}: {partial} {zero}");
    }
}
