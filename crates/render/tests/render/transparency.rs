//! Transparency as the renderers composite it: a transparent Y-branch shows no seam (each
//! pixel's transmittance is `(1 − α)ⁿ` for the `n` exterior surfaces its ray crosses, and `n`
//! is 2 wherever the ray crosses the Y once), opaque tubes through the transparent path give the
//! opaque image, and the exact sweep and the paper's CSG give the same image.

use gtubes_gen::{branching_polyline, demo_neuron, y_branch};
use gtubes_math::Vec3;
use gtubes_render::{
    render, surface_counts, Camera, Frame, RenderSettings, RendererKind, SurfaceMode, Transparency,
};
use gtubes_scene::Scene;

/// Two samples for the stochastic renderers; one for the ray caster, whose images here are
/// compared per centre ray (against the surface counts, and exactly across modes): its later
/// samples are jittered for anti-aliasing and would blend silhouette pixels.
fn settings(renderer: RendererKind, t: Transparency, opacity: f32, bg: f32) -> RenderSettings {
    RenderSettings {
        renderer,
        transparency: t,
        opacity,
        background: [bg; 3],
        spp: if renderer == RendererKind::Raycast {
            1
        } else {
            2
        },
        seed: 3,
        ..RenderSettings::default()
    }
}

fn max_diff(a: &Frame, b: &Frame) -> f32 {
    a.rgb
        .iter()
        .zip(&b.rgb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Pixel transmittance from two renders over black and white backgrounds: `I = Σ + T · bg`.
#[test]
fn transparent_y_branch_has_no_seams() {
    let scene = Scene::build(&y_branch());
    let cam = Camera::fit_view(scene.bounds(), [0.0, 0.0, 1.0], 160, 160, 40.0);
    let alpha = 0.4;
    let black = render(
        &scene,
        &cam,
        &settings(RendererKind::Raycast, Transparency::Auto, alpha, 0.0),
    );
    let white = render(
        &scene,
        &cam,
        &settings(RendererKind::Raycast, Transparency::Auto, alpha, 1.0),
    );
    let counts = surface_counts(&scene, &cam, SurfaceMode::Sweep);
    let (mut hit, mut two) = (0, 0);
    for (i, &n) in counts.iter().enumerate() {
        let t = white.rgb[3 * i] - black.rgb[3 * i];
        let want = (1.0f32 - alpha).powi(n as i32);
        assert!(
            (t - want).abs() < 1e-4,
            "pixel {i}: T = {t}, (1-a)^{n} = {want}"
        );
        if n > 0.0 {
            hit += 1;
            two += (n == 2.0) as usize;
        }
    }
    // Seen flat on, every ray that meets the Y crosses it exactly once: in and out, with no
    // surface at the joints (a seam would add two more) except at grazing silhouette pixels.
    assert!(hit > 1500, "{hit} pixels see the Y");
    assert!(
        two as f64 > 0.995 * hit as f64,
        "{two} of {hit} pixels cross two surfaces"
    );
}

/// Opaque tubes rendered through the transparency path give the opaque image.
#[test]
fn opaque_through_the_transparent_path_is_the_opaque_image() {
    let scene = Scene::build(&demo_neuron(2));
    let cam = Camera::fit(scene.bounds(), 160, 120, 40.0);
    for r in [
        RendererKind::Raycast,
        RendererKind::Scivis,
        RendererKind::PathTracer,
    ] {
        let opaque = render(&scene, &cam, &settings(r, Transparency::Off, 1.0, 0.1));
        for t in [Transparency::Exact, Transparency::Csg] {
            let f = render(&scene, &cam, &settings(r, t, 1.0, 0.1));
            // Identical up to rounding, except that the CSG's shadow and AO rays find surfaces
            // by intervals rather than by the closest-hit kernel: a ray grazing a tube may then
            // be judged the other way. Bound both.
            let d = max_diff(&opaque, &f);
            let off = (0..f.rgb.len())
                .filter(|&i| (f.rgb[i] - opaque.rgb[i]).abs() > 1.0 / 1024.0)
                .count();
            eprintln!("{r:?} {t:?}: max {d}, {off} values off");
            assert!(
                d < 0.02 && off <= f.rgb.len() / 2000,
                "{r:?} {t:?}: {off} off, max {d}"
            );
            if r == RendererKind::Raycast {
                assert!(d < 1e-3, "{r:?} {t:?}: differs by {d}");
            }
        }
    }
}

/// The default sweep and the paper's CSG give the same image (the sweep stops once what is left
/// could change a pixel by a quarter of an 8-bit step; the CSG composites everything).
#[test]
fn sweep_and_csg_agree() {
    let scene = Scene::build(&branching_polyline(400, 9));
    let cam = Camera::fit(scene.bounds(), 120, 90, 40.0);
    for (r, alpha) in [(RendererKind::Raycast, 0.3), (RendererKind::Scivis, 0.5)] {
        let a = render(&scene, &cam, &settings(r, Transparency::Exact, alpha, 0.2));
        let b = render(&scene, &cam, &settings(r, Transparency::Csg, alpha, 0.2));
        let d = max_diff(&a, &b);
        assert!(d < 2.0 / 1024.0, "{r:?}: sweep and csg differ by {d}");
        // And transparency did something.
        let o = render(&scene, &cam, &settings(r, Transparency::Off, alpha, 0.2));
        assert!(max_diff(&a, &o) > 0.1);
    }
}

/// Shadows through a transparent tube: a scivis light behind a transparent tube lets
/// `1 − α` per crossed surface through, so a floor sphere's shadow is lighter than opaque.
#[test]
fn shadows_pass_through_transparent_tubes() {
    use gtubes_math::Sphere;
    use gtubes_render::Light;
    // A big ground sphere and a small sphere between it and a light straight above.
    let pts = vec![
        Sphere::new(Vec3::new(0.0, -100.0, 0.0), 100.0),
        Sphere::new(Vec3::new(0.0, 2.0, 0.0), 1.0),
    ];
    let set = gtubes_tubes::TubeSet::new(pts, &[-1, -1])
        .unwrap()
        .with_opacity(vec![1.0, 0.5])
        .unwrap();
    let scene = Scene::build(&set);
    let cam = Camera::look_at([0.0, 5.0, 8.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0, 64, 64).unwrap();
    let lit = |tr: Transparency| {
        let s = RenderSettings {
            renderer: RendererKind::Scivis,
            transparency: tr,
            lights: vec![Light::Directional {
                dir: -Vec3::Y,
                irradiance: Vec3::ONE,
                cos_max: 1.0,
            }],
            ao_samples: 0,
            spp: 1,
            ..RenderSettings::default()
        };
        // Mean red of the ground pixels right below the small sphere (in its shadow).
        let f = render(&scene, &cam, &s);
        let (mut sum, mut n) = (0.0, 0);
        for y in 0..64 {
            for x in 0..64 {
                let i = (y * 64 + x) as usize;
                let p = cam.ray(x, y).at(f.depth[i]);
                if f.depth[i].is_finite() && p.y.abs() < 0.01 && p.x.hypot(p.z) < 0.4 {
                    sum += f.rgb[3 * i];
                    n += 1;
                }
            }
        }
        assert!(n > 3, "{n} shadow pixels");
        sum / n as f32
    };
    let (opaque, through) = (lit(Transparency::Off), lit(Transparency::Auto));
    // Two surfaces of alpha 0.5: a quarter of the light gets through.
    assert!(opaque < 1e-6, "opaque shadow {opaque}");
    let full = 0.9 / std::f32::consts::PI; // default colour 0.9 red, Lambert, E = 1
    assert!(
        (through - 0.25 * full).abs() < 0.02,
        "shadow through glass {through}"
    );
}

/// A white furnace through transparent tubes: whether a path stops at a surface (albedo 1) or
/// passes it, it ends in the sky, so every pixel still converges to the sky's radiance.
#[test]
fn path_traced_furnace_through_transparent_tubes() {
    use gtubes_render::{Light, Sky};
    use gtubes_scene::SceneOptions;
    let mut set = y_branch();
    set.set_colors(Vec::new()).unwrap();
    let scene = Scene::build_with(
        &set,
        &SceneOptions {
            default_color: [1.0; 3],
            ..SceneOptions::default()
        },
    );
    let cam = Camera::fit(scene.bounds(), 64, 48, 40.0);
    let s = RenderSettings {
        renderer: RendererKind::PathTracer,
        lights: vec![Light::Sky(Sky::Uniform(Vec3::splat(0.5)))],
        opacity: 0.5,
        spp: 8,
        max_depth: 200,
        seed: 5,
        ..RenderSettings::default()
    };
    let f = render(&scene, &cam, &s);
    let v: Vec<f64> = (0..f.depth.len())
        .filter(|&i| f.depth[i].is_finite())
        .map(|i| f.rgb[3 * i] as f64)
        .collect();
    assert!(v.len() > 100);
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let se = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    assert!((m - 0.5).abs() < 4.0 * se + 1e-3, "mean {m} +- {se}");
}

/// The path tracer's transparency is stochastic, but its mean over a plain background is what
/// the ray caster composites: a transparent tube over a black background with a bright sky
/// behind lets `(1 − α)ⁿ` of the sky through.
#[test]
fn path_traced_transparency_lets_the_right_fraction_through() {
    use gtubes_render::{Light, Material, Sky};
    let scene = Scene::build(&y_branch());
    let cam = Camera::fit_view(scene.bounds(), [0.0, 0.0, 1.0], 96, 96, 40.0);
    // Black tubes: all light reaching the camera through a pixel is sky seen through them.
    let s = RenderSettings {
        renderer: RendererKind::PathTracer,
        lights: vec![Light::Sky(Sky::Uniform(Vec3::ONE))],
        materials: vec![Material::Emissive { strength: 0.0 }],
        opacity: 0.3,
        spp: 64,
        seed: 2,
        ..RenderSettings::default()
    };
    let f = render(&scene, &cam, &s);
    let counts = surface_counts(&scene, &cam, SurfaceMode::Sweep);
    let (mut sum, mut want, mut n) = (0.0f64, 0.0f64, 0);
    for (i, &c) in counts.iter().enumerate() {
        if c == 2.0 {
            sum += f.rgb[3 * i] as f64;
            want += 0.49;
            n += 1;
        }
    }
    assert!(n > 300, "{n} pixels");
    let (got, want) = (sum / n as f64, want / n as f64);
    assert!(
        (got - want).abs() < 0.02,
        "sky through two surfaces: {got}, want {want}"
    );
}
