//! A material per point (per data file of a scene file) in the path tracer: an emissive file
//! glows while its diffuse neighbour is lit by the lights only, glass and diffuse files each
//! change only their own pixels, glass stays lossless next to and around other materials, a
//! diffuse core inside glass is seen through it, one material renders exactly as the
//! single-material settings do, and missing materials are an error, not a panic.

use gtubes_math::{Sphere, Vec3};
use gtubes_render::{render, Camera, Frame, Light, Material, RenderSettings, RendererKind, Sky};
use gtubes_scene::{Scene, SceneOptions};
use gtubes_tubes::TubeSet;

/// One data file: spheres joined in a chain, one colour and one material id.
struct Part {
    spheres: Vec<(Vec3, f32)>,
    color: [f32; 3],
    material: u16,
}

/// The parts merged as a scene file merges its files: indices offset, ids kept per point.
fn scene(parts: &[Part]) -> Scene {
    let (mut pts, mut parents, mut colors, mut ids) = (vec![], vec![], vec![], vec![]);
    for p in parts {
        let start = pts.len() as i64;
        for (k, &(c, r)) in p.spheres.iter().enumerate() {
            pts.push(Sphere::new(c, r));
            parents.push(if k == 0 { -1 } else { start + k as i64 - 1 });
            colors.push(p.color);
            ids.push(p.material);
        }
    }
    let set = TubeSet::new(pts, &parents)
        .and_then(|s| s.with_colors(colors))
        .and_then(|s| s.with_materials(ids))
        .unwrap();
    Scene::build_with(&set, &SceneOptions::default())
}

fn ball(x: f32, r: f32, color: [f32; 3], material: u16) -> Part {
    Part {
        spheres: vec![(Vec3::new(x, 0.0, 0.0), r)],
        color,
        material,
    }
}

const W: u32 = 64;
const H: u32 = 32;

fn camera() -> Camera {
    Camera::look_at([0.0, 0.0, 14.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0, W, H).unwrap()
}

fn path(materials: Vec<Material>, lights: Vec<Light>, spp: u32) -> RenderSettings {
    RenderSettings {
        renderer: RendererKind::PathTracer,
        materials,
        lights,
        spp,
        max_depth: 64,
        seed: 3,
        ..RenderSettings::default()
    }
}

/// Pixels whose centre ray hits the scene, with the hit's x coordinate (spp 1: one sample per
/// pixel, through its centre, so depth, colour and AOVs all belong to that one hit).
fn hits(f: &Frame, cam: &Camera) -> Vec<(usize, f32)> {
    (0..f.depth.len())
        .filter(|&i| f.depth[i].is_finite())
        .map(|i| {
            let (x, y) = (i as u32 % f.width, i as u32 / f.width);
            (i, cam.ray(x, y).at(f.depth[i]).x)
        })
        .collect()
}

fn rgb(f: &Frame, i: usize) -> Vec3 {
    Vec3::new(f.rgb[3 * i], f.rgb[3 * i + 1], f.rgb[3 * i + 2])
}

fn albedo(f: &Frame, i: usize) -> Vec3 {
    Vec3::new(f.albedo[3 * i], f.albedo[3 * i + 1], f.albedo[3 * i + 2])
}

/// The paper's Fig. 7 set-up in miniature: one file emissive (glowing neurons), one diffuse.
/// The emissive pixels are exactly strength × colour; the diffuse ones are what the key light
/// gives them (they would be 4 × colour if the first file's material were used for both).
#[test]
fn emissive_file_glows_and_diffuse_file_is_lit_by_the_lights() {
    let (red, grey) = ([1.0, 0.4, 0.2], [0.8, 0.8, 0.8]);
    let sc = scene(&[ball(-3.0, 1.5, red, 0), ball(3.0, 1.5, grey, 1)]);
    let cam = camera();
    let key = vec![Light::Directional {
        dir: -Vec3::Z,
        irradiance: Vec3::splat(std::f32::consts::PI),
        cos_max: 1.0,
    }];
    let glow = Material::Emissive { strength: 4.0 };
    let mixed = render(
        &sc,
        &cam,
        &path(vec![glow, Material::Diffuse], key.clone(), 1),
    );
    let plain = render(&sc, &cam, &path(vec![Material::Diffuse; 2], key, 1));
    let (mut a, mut b) = (0, 0);
    let (mut b_mixed, mut b_plain) = (0.0f64, 0.0f64);
    for (i, x) in hits(&mixed, &cam) {
        // The albedo AOV is each file's own base colour.
        let want = Vec3::from(if x < 0.0 { red } else { grey });
        assert!((albedo(&mixed, i) - want).abs().max_element() < 0.01);
        if x < 0.0 {
            assert_eq!(rgb(&mixed, i), albedo(&mixed, i) * 4.0, "pixel {i}");
            a += 1;
        } else {
            // Facing the key light: (0.8 / π) π cos θ plus the glow it sees, far below 3.2.
            assert!(rgb(&mixed, i).max_element() < 1.2, "pixel {i}");
            b_mixed += rgb(&mixed, i).x as f64;
            b_plain += rgb(&plain, i).x as f64;
            b += 1;
        }
    }
    assert!(a > 50 && b > 50, "{a} emissive, {b} diffuse pixels");
    // The glow adds light to its neighbour (found by BSDF sampling), but little at this range.
    assert!(
        b_mixed >= b_plain && b_mixed < 1.15 * b_plain,
        "{b_mixed} vs {b_plain}"
    );
}

/// Swapping one file's material changes that file's pixels and leaves most of the other's
/// untouched (every pixel has its own random stream; only paths that bounce over differ).
#[test]
fn glass_and_diffuse_files_change_only_their_own_pixels() {
    let white = [0.9; 3];
    let sc = scene(&[ball(-3.0, 1.5, white, 0), ball(3.0, 1.5, white, 1)]);
    let cam = camera();
    let sky = vec![
        Light::Sky(Sky::gradient(Vec3::Y, 0.6)),
        Light::Directional {
            dir: Vec3::new(-0.3, -1.0, -0.5).normalize(),
            irradiance: Vec3::splat(2.0),
            cos_max: 1.0,
        },
    ];
    let (d, g) = (Material::Diffuse, Material::Glass);
    let base = render(&sc, &cam, &path(vec![d, d], sky.clone(), 1));
    for (materials, changed_left) in [(vec![g, d], true), (vec![d, g], false)] {
        let f = render(&sc, &cam, &path(materials, sky.clone(), 1));
        let (mut own, mut own_diff, mut other, mut other_same) = (0, 0, 0, 0);
        for (i, x) in hits(&base, &cam) {
            let same = rgb(&f, i) == rgb(&base, i);
            if (x < 0.0) == changed_left {
                own += 1;
                own_diff += usize::from(!same);
            } else {
                other += 1;
                other_same += usize::from(same);
            }
        }
        assert!(
            own_diff * 10 > own * 9,
            "{own_diff} of {own} glass pixels changed"
        );
        assert!(
            other_same * 2 > other,
            "{other_same} of {other} diffuse pixels unchanged"
        );
    }
}

/// White furnace with a glass file and a diffuse file side by side, and a white diffuse core
/// inside a glass shell: glass is tracked per material, so every pixel still converges to the
/// sky's radiance (entering one file's glass and leaving it, bouncing off a diffuse surface
/// inside it, never mistaking the other file's surfaces for the glass's own).
#[test]
fn white_furnace_with_glass_beside_and_around_diffuse() {
    let white = [1.0; 3];
    let chain = |x: f32, id: u16| Part {
        spheres: vec![
            (Vec3::new(x, -3.0, 0.0), 0.8),
            (Vec3::new(x + 0.5, 0.0, 0.3), 0.6),
            (Vec3::new(x, 3.0, 0.0), 0.9),
        ],
        color: white,
        material: id,
    };
    let sc = scene(&[
        chain(-6.0, 1),           // glass tube with interior joint spheres
        chain(-3.5, 0),           // diffuse tube beside it
        ball(3.0, 2.5, white, 1), // glass shell ...
        ball(3.0, 1.0, white, 0), // ... around a diffuse core
    ]);
    let cam = camera();
    let s = RenderSettings {
        max_depth: 200,
        ..path(
            vec![Material::Diffuse, Material::Glass],
            vec![Light::Sky(Sky::Uniform(Vec3::splat(0.5)))],
            8,
        )
    };
    let f = render(&sc, &cam, &s);
    let v: Vec<f64> = hits(&f, &cam)
        .into_iter()
        .map(|(i, _)| f.rgb[3 * i] as f64)
        .collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let se = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    eprintln!("mixed furnace: {n} pixels, mean {mean}, se {se}");
    assert!(
        n > 300.0 && (mean - 0.5).abs() < 4.0 * se + 1e-3,
        "mean {mean}, se {se}"
    );
}

/// A black diffuse core inside a clear glass shell shows through it: a hit of another material
/// inside glass is a real surface, not an interior crossing to skip. With the shell's own id the
/// core is part of the same solid (an interior surface) and vanishes.
#[test]
fn black_core_is_seen_through_glass() {
    let core = |id| scene(&[ball(0.0, 3.0, [1.0; 3], 1), ball(0.0, 1.2, [0.0; 3], id)]);
    let cam = camera();
    let s = path(
        vec![Material::Diffuse, Material::Glass],
        vec![Light::Sky(Sky::Uniform(Vec3::splat(0.5)))],
        4,
    );
    let centre = |f: &Frame| {
        let (cx, cy) = (W / 2, H / 2);
        let mut sum = 0.0;
        for y in cy - 2..cy + 2 {
            for x in cx - 2..cx + 2 {
                sum += f.rgb[3 * (y * W + x) as usize];
            }
        }
        sum / 16.0
    };
    let diffuse_core = centre(&render(&core(0), &cam, &s));
    let same_solid = centre(&render(&core(1), &cam, &s));
    assert!(
        diffuse_core < 0.1,
        "core seen through glass: {diffuse_core}"
    );
    assert!(same_solid > 0.3, "one glass solid: {same_solid}");
}

/// With one material id for all points the material list is read at that id only, and the
/// image is bit-identical to the one-entry list over a set without ids.
#[test]
fn one_material_id_renders_like_one_material() {
    let set = gtubes_gen::demo_neuron(7);
    let n = set.len();
    let cam = Camera::fit(Scene::build(&set).bounds(), 48, 32, 40.0);
    let lights = vec![Light::Sky(Sky::gradient(Vec3::Y, 0.6))];
    let plain = render(
        &Scene::build(&set),
        &cam,
        &path(vec![Material::Glass], lights.clone(), 2),
    );
    let tagged = Scene::build(&set.with_materials(vec![2; n]).unwrap());
    assert_eq!(
        tagged.memory().attributes,
        Scene::build(&gtubes_gen::demo_neuron(7))
            .memory()
            .attributes
    );
    let d = Material::Diffuse;
    let f = render(&tagged, &cam, &path(vec![d, d, Material::Glass], lights, 2));
    assert!(f == plain);
}

/// Ids the list does not cover are an error for the path tracer (the others ignore
/// materials), and rendering anyway shades them diffuse instead of panicking.
#[test]
fn missing_materials_are_an_error_not_a_panic() {
    let sc = scene(&[ball(-3.0, 1.5, [1.0; 3], 0), ball(3.0, 1.5, [1.0; 3], 2)]);
    assert_eq!(sc.material_count(), 3);
    let s = path(vec![Material::Glass; 2], vec![], 1);
    let e = s.check(&sc).unwrap_err();
    assert_eq!(
        e.to_string(),
        "material id 2 is used by the scene but only 2 materials are given"
    );
    let raycast = RenderSettings {
        renderer: RendererKind::Raycast,
        ..s.clone()
    };
    assert!(raycast.check(&sc).is_ok());
    let f = render(&sc, &camera(), &s);
    assert!(f.rgb.iter().all(|v| v.is_finite()));
    let three = RenderSettings {
        materials: vec![Material::Glass; 3],
        ..s
    };
    assert!(three.check(&sc).is_ok());
}

/// The render-wide opacity is checked once, at setup: outside `[0, 1]` (or NaN) it is an error
/// naming the value, so the renderers multiply it in without clamping.
#[test]
fn render_wide_opacity_outside_0_1_is_an_error() {
    let sc = scene(&[ball(0.0, 1.5, [1.0; 3], 0)]);
    let ok = path(vec![Material::Diffuse], vec![], 1);
    for o in [0.0, 0.3, 1.0] {
        let s = RenderSettings {
            opacity: o,
            ..ok.clone()
        };
        assert!(s.check(&sc).is_ok(), "{o}");
    }
    for o in [-0.1, 1.5, f32::NAN, f32::INFINITY] {
        let s = RenderSettings {
            opacity: o,
            ..ok.clone()
        };
        let e = s.check(&sc).unwrap_err().to_string();
        assert_eq!(e, format!("opacity {o} is not in [0, 1]"));
    }
}
