//! The variants through the shipped renderers (`Traceable`): the ray caster gives the image the
//! variants' own deleted frame loop gave (computed here per pixel from the closest-hit query
//! and that loop's shading), scivis and the path tracer run on every variant and agree with the
//! shipped scene, and transparency is refused at setup rather than drawn wrong.

use gtubes_math::Vec3;
use gtubes_render::{render, Camera, RenderSettings, RendererKind, SetupError};
use gtubes_scene::Scene;
use gtubes_variants::{Variant, VariantScene, COLOR};

/// The Y-branch without colours: the shipped scene then shades with its default colour, the
/// variants' one.
fn branch() -> gtubes_tubes::TubeSet {
    let mut set = gtubes_gen::y_branch();
    set.set_colors(Vec::new()).unwrap();
    set
}

fn camera(scene: &Scene) -> Camera {
    Camera::fit_view(scene.bounds(), [0.3, 0.5, 1.0], 96, 80, 40.0)
}

/// The deleted `raycast.rs` loop's pixel: depth and `COLOR (0.2 + 0.8 |n · d|)`, black misses.
#[test]
fn raycast_gives_the_old_variant_image() {
    let set = branch();
    let cam = camera(&Scene::build(&set));
    for v in Variant::ALL {
        let scene = VariantScene::build(&set, v).unwrap();
        let f = scene.render(&cam, &RenderSettings::default());
        let mut hits = 0;
        for y in 0..cam.height {
            for x in 0..cam.width {
                let i = (y * cam.width + x) as usize;
                let ray = cam.ray(x, y);
                let (depth, rgb) = match scene.closest(&ray, 0.0, f32::INFINITY) {
                    Some(h) => {
                        hits += 1;
                        let k = 0.2 + 0.8 * h.normal.dot(ray.dir).abs();
                        (h.t, Vec3::from(COLOR) * k)
                    }
                    None => (f32::INFINITY, Vec3::ZERO),
                };
                assert_eq!(f.depth[i].to_bits(), depth.to_bits(), "{v} ({x}, {y})");
                assert_eq!(&f.rgb[3 * i..3 * i + 3], &rgb.to_array(), "{v} ({x}, {y})");
            }
        }
        assert!(hits > 300, "{v}: {hits} hits");
    }
}

/// Mean absolute difference of two images' channels.
fn mean_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.len() as f32
}

#[test]
fn scivis_and_path_tracer_run_on_every_variant() {
    let set = branch();
    let shipped = Scene::build(&set);
    let cam = camera(&shipped);
    for renderer in [RendererKind::Scivis, RendererKind::PathTracer] {
        let settings = RenderSettings {
            renderer,
            spp: 2,
            ao_samples: 2,
            max_depth: 4,
            ..Default::default()
        };
        let want = render(&shipped, &cam, &settings);
        let lit = want.rgb.iter().filter(|&&c| c > 0.01).count();
        assert!(lit > 900, "{renderer:?}: {lit} lit channels");
        for v in Variant::ALL {
            let scene = VariantScene::build(&set, v).unwrap();
            scene.check(&settings).unwrap();
            let got = scene.render(&cam, &settings);
            let d = mean_diff(&want.rgb, &got.rgb);
            eprintln!("{renderer:?} {v}: mean |diff| {d:e}");
            assert!(got.rgb.iter().all(|c| c.is_finite()), "{renderer:?} {v}");
            match v {
                // The same hits, slots and colour: the same image.
                Variant::CombinedOnTheFly | Variant::CombinedOnTheFlyScalar => {
                    assert!(got.rgb == want.rgb, "{renderer:?} {v}: {d:e}")
                }
                // Other slot numbers and rounding move a few noisy samples, not the image.
                _ => assert!(d < 1e-5, "{renderer:?} {v}: mean |diff| {d:e}"),
            }
        }
    }
}

#[test]
fn transparency_is_refused_at_setup() {
    let set = gtubes_gen::y_branch();
    let scene = VariantScene::build(&set, Variant::SeparateOnTheFly).unwrap();
    let see_through = RenderSettings {
        opacity: 0.5,
        ..Default::default()
    };
    let e = scene.check(&see_through).unwrap_err();
    assert!(matches!(e, SetupError::NoSurfaces(_)), "{e:?}");
    assert!(e.to_string().contains("opaque only"), "{e}");
    // The shipped scene lists its surfaces, so the same settings are fine there.
    let shipped = VariantScene::build(&set, Variant::CombinedOnTheFly).unwrap();
    shipped.check(&see_through).unwrap();
    // Opaque settings are fine for every variant.
    scene.check(&RenderSettings::default()).unwrap();
}
