//! What the scivis renderer and the path tracer must get right, each against a number that
//! follows from the physics: a white furnace, ambient occlusion of a plane and of a sphere
//! resting on it, a shadow where the geometry puts it, energy conservation per material, and
//! thread-count independence. Fixed seeds; small images, so the tests run in seconds.

use gtubes_math::{Sphere, Vec3};
use gtubes_render::{render, Camera, Light, Material, RenderSettings, RendererKind, Sky};
use gtubes_scene::{Scene, SceneOptions};
use gtubes_tubes::TubeSet;

fn white(mut set: TubeSet) -> Scene {
    set.set_colors(Vec::new()).unwrap();
    let opts = SceneOptions {
        default_color: [1.0; 3],
        ..SceneOptions::default()
    };
    Scene::build_with(&set, &opts)
}

fn spheres(s: &[(Vec3, f32)]) -> Scene {
    let pts = s.iter().map(|&(c, r)| Sphere::new(c, r)).collect();
    white(TubeSet::new(pts, &vec![-1; s.len()]).unwrap())
}

/// Mean and standard error of the mean of one channel over the pixels (independent samples:
/// every pixel has its own generator).
fn mean_se(v: &[f32]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn furnace(material: Material, spp: u32) -> Vec<f32> {
    let scene = white(gtubes_gen::y_branch());
    let cam = Camera::fit(scene.bounds(), 64, 48, 40.0);
    let s = RenderSettings {
        renderer: RendererKind::PathTracer,
        lights: vec![Light::Sky(Sky::Uniform(Vec3::splat(0.5)))],
        materials: vec![material],
        spp,
        max_depth: 200,
        seed: 11,
        ..RenderSettings::default()
    };
    let f = render(&scene, &cam, &s);
    // only pixels that see the tubes (the sky itself is exactly 0.5)
    let hit: Vec<f32> = (0..f.depth.len())
        .filter(|&i| f.depth[i].is_finite())
        .map(|i| f.rgb[3 * i])
        .collect();
    assert!(hit.len() > 100, "{} tube pixels", hit.len());
    hit
}

/// Albedo-1 diffuse tubes under a uniform sky of radiance L: every pixel converges to L.
#[test]
fn white_furnace_diffuse_converges_to_the_sky() {
    let v = furnace(Material::Diffuse, 8);
    let (m, se) = mean_se(&v);
    eprintln!("diffuse furnace: {} pixels, mean {m}, se {se}", v.len());
    assert!((m - 0.5).abs() < 4.0 * se + 1e-4, "mean {m}, se {se}");
    let worst = v.iter().map(|x| (x - 0.5).abs()).fold(0.0, f32::max);
    assert!(worst < 0.2, "worst pixel off by {worst}");
}

/// Clear glass is lossless: also L (refraction, Fresnel and interior crossings included).
#[test]
fn white_furnace_glass_converges_to_the_sky() {
    let v = furnace(Material::Glass, 8);
    let (m, se) = mean_se(&v);
    eprintln!("glass furnace: {} pixels, mean {m}, se {se}", v.len());
    assert!((m - 0.5).abs() < 4.0 * se + 1e-3, "mean {m}, se {se}");
}

/// Glossy lobes never reflect more than they receive.
#[test]
fn white_furnace_glossy_never_gains_energy() {
    for m in [
        Material::Metal { roughness: 0.3 },
        Material::Metal { roughness: 0.05 },
        Material::Plastic { roughness: 0.3 },
        Material::Plastic { roughness: 0.05 },
    ] {
        let v = furnace(m, 4);
        let (mean, se) = mean_se(&v);
        eprintln!("{m:?} furnace: mean {mean}, se {se}");
        assert!(mean <= 0.5 + 4.0 * se, "{m:?}: mean {mean}, se {se}");
        assert!(mean > 0.3, "{m:?}: mean {mean}");
    }
}

/// A plane seen locally: a sphere of radius 1000 (the render sees only its cap near the top).
const GROUND: (Vec3, f32) = (Vec3::new(0.0, -1000.0, 0.0), 1000.0);

fn ao_settings(ao: u32) -> RenderSettings {
    RenderSettings {
        renderer: RendererKind::Scivis,
        lights: vec![Light::Sky(Sky::Uniform(Vec3::ONE))],
        spp: 1,
        ao_samples: ao,
        ao_distance: Some(f32::INFINITY),
        seed: 3,
        ..RenderSettings::default()
    }
}

/// Nothing above an open plane: every AO ray escapes, so AO is exactly 1 everywhere (no ray
/// meets the surface it leaves, although the ground's f32 error is far above the offset).
#[test]
fn ambient_occlusion_of_an_open_plane_is_one() {
    let scene = spheres(&[GROUND]);
    let cam = Camera::look_at([0.0, 12.0, 20.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0, 48, 32).unwrap();
    let f = render(&scene, &cam, &ao_settings(16));
    assert!(f.hits() > 500);
    for i in 0..f.depth.len() {
        if f.depth[i].is_finite() {
            assert_eq!(f.rgb[3 * i], 1.0, "pixel {i}");
        }
    }
}

/// A sphere of radius R resting on the plane, seen from a point of the plane at distance x from
/// the contact point: it fills the cone of half-angle α with sin α = R/d, d = √(x² + R²), whose
/// axis makes the angle θ with the normal, cos θ = R/d (so θ + α = π/2: the cone just touches
/// the horizon, at the contact point). The projected solid angle of a cap above the horizon is
/// π sin²α cos θ, so the occluded cosine-weighted fraction is (R/d)³ and AO = 1 − R³/(x² + R²)^{3/2}.
#[test]
fn ambient_occlusion_of_a_sphere_on_a_plane_is_analytic() {
    let scene = spheres(&[GROUND, (Vec3::new(0.0, 1.0, 0.0), 1.0)]);
    let cam = Camera::look_at([0.0, 30.0, 0.0], [0.0; 3], [0.0, 0.0, -1.0], 20.0, 64, 64).unwrap();
    let n = 256;
    let f = render(&scene, &cam, &ao_settings(n));
    // rings of x: sum of (rendered − analytic) and of the Bernoulli variances a(1 − a)/n
    let rings = [1.05f32, 1.5, 2.0, 3.0, 5.0];
    let mut acc = vec![(0.0f64, 0.0f64, 0usize); rings.len() - 1];
    for y in 0..64 {
        for x in 0..64 {
            let i = (y * 64 + x) as usize;
            let p = cam.ray(x, y).at(f.depth[i]);
            if !f.depth[i].is_finite() || p.y > 0.05 {
                continue; // the small sphere, or nothing
            }
            let r = (p.x * p.x + p.z * p.z).sqrt();
            let Some(k) = rings.windows(2).position(|w| r >= w[0] && r < w[1]) else {
                continue;
            };
            let a = 1.0 - 1.0 / ((r * r + 1.0) as f64).powf(1.5);
            acc[k].0 += f.rgb[3 * i] as f64 - a;
            acc[k].1 += a * (1.0 - a) / n as f64;
            acc[k].2 += 1;
        }
    }
    for (k, (diff, var, count)) in acc.into_iter().enumerate() {
        assert!(count > 20, "ring {k}: {count} pixels");
        let (bias, se) = (diff / count as f64, var.sqrt() / count as f64);
        assert!(
            bias.abs() < 4.0 * se + 2e-3,
            "ring {k}: mean error {bias}, se {se}"
        );
    }
}

/// A sphere between a directional light and a bigger sphere casts a shadow exactly over the
/// disc of the occluder's radius: lit points with horizontal distance ρ < 1 from the axis are
/// black (no ambient light), those with ρ > 1 are lit. Hard light, then the same with a soft one
/// (the umbra shrinks, the far region stays lit).
#[test]
fn shadow_falls_where_the_geometry_puts_it() {
    let scene = spheres(&[(Vec3::ZERO, 2.0), (Vec3::new(0.0, 5.0, 0.0), 1.0)]);
    let cam = Camera::look_at(
        [0.0, 6.0, 12.0],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        30.0,
        96,
        96,
    )
    .unwrap();
    for cos_max in [1.0, 0.9999] {
        let s = RenderSettings {
            renderer: RendererKind::Scivis,
            lights: vec![Light::Directional {
                dir: -Vec3::Y,
                irradiance: Vec3::splat(std::f32::consts::PI),
                cos_max,
            }],
            spp: 4,
            ..RenderSettings::default()
        };
        let f = render(&scene, &cam, &s);
        let (mut dark, mut lit) = (0, 0);
        for y in 0..96 {
            for x in 0..96 {
                let i = (y * 96 + x) as usize;
                if !f.depth[i].is_finite() {
                    continue;
                }
                let p = cam.ray(x, y).at(f.depth[i]);
                if (p.length() - 2.0).abs() > 0.01 || p.y < 0.4 {
                    continue; // the occluder, or B's side away from the light
                }
                let rho = (p.x * p.x + p.z * p.z).sqrt();
                if rho < 0.85 {
                    assert_eq!(
                        f.rgb[3 * i],
                        0.0,
                        "pixel ({x},{y}) rho {rho} should be dark"
                    );
                    dark += 1;
                } else if rho > 1.15 {
                    assert!(
                        f.rgb[3 * i] > 0.1,
                        "pixel ({x},{y}) rho {rho} should be lit"
                    );
                    lit += 1;
                }
            }
        }
        assert!(dark > 30 && lit > 30, "{dark} dark, {lit} lit pixels");
    }
}

/// The same seed gives the same image on 1 and 3 threads, for both stochastic renderers.
#[test]
fn identical_images_for_any_thread_count() {
    let scene = Scene::build(&gtubes_gen::demo_neuron(7));
    let cam = Camera::fit(scene.bounds(), 48, 32, 40.0);
    for (renderer, material) in [
        (RendererKind::Scivis, Material::Diffuse),
        (
            RendererKind::PathTracer,
            Material::Plastic { roughness: 0.2 },
        ),
        (RendererKind::PathTracer, Material::Glass),
    ] {
        let s = RenderSettings {
            renderer,
            materials: vec![material],
            spp: 3,
            seed: 42,
            ..RenderSettings::default()
        };
        let on = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| render(&scene, &cam, &s))
        };
        let (a, b) = (on(1), on(3));
        assert_eq!(a.samples, 3);
        assert!(a == b, "{renderer:?} differs between 1 and 3 threads");
        let other = render(
            &scene,
            &cam,
            &RenderSettings {
                seed: 43,
                ..s.clone()
            },
        );
        assert!(
            other.rgb != a.rgb,
            "{renderer:?}: the seed changes the noise"
        );
    }
}

/// `Buffers::colour_only` (the viewer's frames) gives the colour of a full frame bit for bit,
/// for every renderer and for one sample or several, and leaves the AOVs empty; reused buffers
/// switch sizes and back.
#[test]
fn colour_only_frames_match_full_frames() {
    use gtubes_render::{render_into, Buffers};
    let scene = white(gtubes_gen::y_branch());
    let mut colour = Buffers::colour_only();
    for (renderer, spp) in [
        (RendererKind::Raycast, 1),
        (RendererKind::Raycast, 3),
        (RendererKind::Scivis, 2),
        (RendererKind::PathTracer, 2),
    ] {
        for (w, h) in [(40, 30), (17, 9), (40, 30)] {
            let cam = Camera::fit(scene.bounds(), w, h, 40.0);
            let s = RenderSettings {
                renderer,
                spp,
                background: [0.2, 0.3, 0.4],
                ..RenderSettings::default()
            };
            let full = render(&scene, &cam, &s);
            let f = render_into(&scene, &cam, &s, &mut colour, |_, _| {});
            assert_eq!((f.width, f.height, f.samples), (w, h, full.samples));
            assert_eq!(f.rgb, full.rgb, "{renderer:?} {spp} spp {w}x{h}");
            assert!(f.depth.is_empty() && f.normal.is_empty() && f.albedo.is_empty());
            assert!(f.alpha.is_empty());
            assert!(full.hits() > 0, "the fit sees the branch");
        }
    }
}
