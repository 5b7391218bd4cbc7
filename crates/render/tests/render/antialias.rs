//! Anti-aliasing in the ray caster: `spp 1` is the centre ray, more samples change the pixels
//! on silhouettes (and barely those inside a tube), the depth buffer stays the centre ray's, the
//! mean converges to a 16×16 supersampled reference, and the seed fixes the image on any number
//! of threads.

use gtubes_math::{Sphere, Vec3};
use gtubes_render::{render, Camera, Frame, RenderSettings, RendererKind};
use gtubes_scene::{Scene, SceneOptions};
use gtubes_tubes::TubeSet;

const W: u32 = 48;
const H: u32 = 32;

/// A bent tube of varying radius: curved silhouettes at every angle.
fn scene() -> Scene {
    let pts: Vec<Sphere> = (0..9)
        .map(|k| {
            let t = k as f32 / 8.0;
            let c = Vec3::new(-4.0 + 8.0 * t, 2.5 * (3.0 * t).sin() - 1.0, 0.0);
            Sphere::new(c, 0.5 + 0.6 * t)
        })
        .collect();
    let parents: Vec<i64> = (0..9).map(|k| k - 1).collect();
    let set = TubeSet::new(pts, &parents).unwrap();
    Scene::build_with(&set, &SceneOptions::default())
}

fn camera(scale: u32) -> Camera {
    Camera::look_at(
        [0.0, 0.0, 14.0],
        [0.0; 3],
        [0.0, 1.0, 0.0],
        40.0,
        W * scale,
        H * scale,
    )
    .unwrap()
}

fn raycast(spp: u32, seed: u64) -> RenderSettings {
    RenderSettings {
        renderer: RendererKind::Raycast,
        spp,
        seed,
        background: [1.0, 0.9, 0.8],
        ..RenderSettings::default()
    }
}

fn grey(f: &Frame, i: usize) -> f32 {
    f.rgb[3 * i..3 * i + 3].iter().sum::<f32>() / 3.0
}

/// Pixel `i` of the centre-ray depth buffer has a neighbour (3×3) that the ray misses or hits
/// differently: it lies on a silhouette.
fn on_edge(f: &Frame, i: usize) -> bool {
    let (w, h) = (f.width as i64, f.height as i64);
    let (x, y) = (i as i64 % w, i as i64 / w);
    let hit = f.depth[i].is_finite();
    (-1..=1).any(|dy| {
        (-1..=1).any(|dx| {
            let (u, v) = (x + dx, y + dy);
            (0..w).contains(&u) && (0..h).contains(&v) && {
                f.depth[(v * w + u) as usize].is_finite() != hit
            }
        })
    })
}

#[test]
fn one_sample_is_the_centre_ray_and_more_change_only_edges() {
    let scene = scene();
    let cam = camera(1);
    let one = render(&scene, &cam, &raycast(1, 0));
    let four = render(&scene, &cam, &raycast(4, 0));
    assert_eq!((one.samples, four.samples), (1, 4));
    // Depth is the centre ray's whatever the sample count (the peers compare it pixel by pixel).
    assert_eq!(one.depth, four.depth);
    for (i, &d) in one.depth.iter().enumerate() {
        let ray = cam.ray(i as u32 % W, i as u32 / W);
        assert_eq!(
            scene
                .closest(&ray, 0.0, f32::INFINITY)
                .map_or(f32::INFINITY, |h| h.t),
            d
        );
    }
    let (mut edge_changed, mut edges, mut most) = (0, 0, 0f32);
    for i in 0..(W * H) as usize {
        let diff = (grey(&one, i) - grey(&four, i)).abs();
        if on_edge(&one, i) {
            edges += 1;
            edge_changed += (diff > 0.05) as usize;
            most = most.max(diff);
        } else {
            // Inside a tube the eye-light shading varies little across a pixel; over the
            // background nothing varies at all.
            assert!(
                diff < 0.04,
                "pixel {i} away from any edge changed by {diff}"
            );
            if one.depth[i].is_infinite() {
                assert_eq!(diff, 0.0);
            }
        }
    }
    assert!(edges > 50, "{edges} edge pixels");
    // An edge pixel here is any pixel next to a silhouette, most of them nearly covered.
    assert!(
        edge_changed * 10 > edges && most > 0.2,
        "only {edge_changed} of {edges} edge pixels changed, at most by {most}"
    );
}

#[test]
fn mean_converges_to_a_supersampled_reference() {
    let scene = scene();
    // 16×16 centre rays per pixel: the box-filtered image, sampled on a regular grid.
    let big = render(&scene, &camera(16), &raycast(1, 0));
    let bw = (W * 16) as usize;
    let mut reference = vec![0f32; (W * H) as usize];
    for (i, v) in reference.iter_mut().enumerate() {
        let (x, y) = (i % W as usize, i / W as usize);
        let mut sum = 0.0;
        for sy in 0..16 {
            for sx in 0..16 {
                sum += grey(&big, (16 * y + sy) * bw + 16 * x + sx);
            }
        }
        *v = sum / 256.0;
    }
    let mean = |v: &mut dyn Iterator<Item = f32>| v.sum::<f32>() / (W * H) as f32;
    let want = mean(&mut reference.iter().copied());
    let err = |spp: u32| {
        let f = render(&scene, &camera(1), &raycast(spp, 7));
        let m = mean(&mut (0..(W * H) as usize).map(|i| grey(&f, i)));
        let l1 = mean(&mut (0..(W * H) as usize).map(|i| (grey(&f, i) - reference[i]).abs()));
        let worst = (0..(W * H) as usize)
            .map(|i| (grey(&f, i) - reference[i]).abs())
            .fold(0f32, f32::max);
        ((m - want).abs(), l1, worst)
    };
    let (_, l1_1, worst1) = err(1);
    let (mean64, l1_64, worst64) = err(64);
    assert!(mean64 < 2e-3, "mean off by {mean64} at 64 spp");
    assert!(worst64 < 0.25, "a pixel off by {worst64} at 64 spp");
    assert!(worst64 < worst1 / 2.0, "worst pixel {worst1} -> {worst64}");
    assert!(l1_64 < l1_1 / 3.0, "mean pixel error {l1_1} -> {l1_64}");
}

#[test]
fn same_seed_same_image_on_any_thread_count_and_seeds_differ() {
    let scene = scene();
    let cam = camera(1);
    let on = |threads: usize, seed: u64| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&scene, &cam, &raycast(4, seed)).rgb)
    };
    let a = on(1, 5);
    assert_eq!(a, on(3, 5));
    assert_ne!(a, on(2, 6));
}

/// The ray caster traces up to 8 samples per pass, block by block; under a time limit it
/// traces one per pass (the limit is checked between passes). Both sum every pixel's samples
/// in the same order: the same image bit for bit, whatever the count (1, 3, 8, 11: groups
/// short and long).
#[test]
fn samples_grouped_in_a_pass_equal_one_pass_per_sample() {
    let scene = scene();
    let cam = camera(1);
    for spp in [1, 3, 8, 11] {
        let grouped = render(&scene, &cam, &raycast(spp, 7));
        let one_by_one = render(
            &scene,
            &cam,
            &RenderSettings {
                time_limit: Some(1e9),
                ..raycast(spp, 7)
            },
        );
        assert_eq!(grouped.samples, spp);
        assert_eq!(one_by_one.samples, spp);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&grouped.rgb),
            bits(&one_by_one.rgb),
            "spp {spp}: colour"
        );
        assert_eq!(
            bits(&grouped.depth),
            bits(&one_by_one.depth),
            "spp {spp}: depth"
        );
        assert_eq!(
            bits(&grouped.normal),
            bits(&one_by_one.normal),
            "spp {spp}: normal"
        );
        assert_eq!(
            bits(&grouped.alpha),
            bits(&one_by_one.alpha),
            "spp {spp}: alpha"
        );
    }
}
