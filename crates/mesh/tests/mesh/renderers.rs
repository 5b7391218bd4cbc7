//! The mesh through the shipped renderers (`Traceable`): the ray caster gives the image the
//! mesh's own deleted frame loop gave (computed here per pixel from the closest-hit query and
//! that loop's shading); scivis and the path tracer on a fine tessellation of a cylinder agree
//! with the exact cylinder; transparency shows every triangle crossing, inner walls included.

use gtubes_math::{Sphere, Vec3};
use gtubes_mesh::{tessellate, MeshScene, Quality};
use gtubes_render::{render, surface_counts, Camera, RenderSettings, RendererKind, SurfaceMode};
use gtubes_scene::Scene;
use gtubes_tubes::TubeSet;

fn mesh(set: &TubeSet, q: Quality) -> MeshScene {
    MeshScene::build(tessellate(set, q).unwrap(), set.stats().links).unwrap()
}

/// The deleted `render.rs` loop's pixel: `c (0.2 + 0.8 |n · d|)` with the hit's colour `c`,
/// depth, normal and albedo; the background and zeros on a miss.
#[test]
fn raycast_gives_the_old_mesh_image() {
    let set = gtubes_gen::y_branch();
    let scene = mesh(&set, Quality::PAPER);
    let cam = Camera::fit_view(
        gtubes_mesh::tube_bounds(&set),
        [0.2, 0.4, 1.0],
        96,
        72,
        40.0,
    );
    let bg = [0.1, 0.2, 0.3];
    let f = render(
        &scene,
        &cam,
        &RenderSettings {
            background: bg,
            ..Default::default()
        },
    );
    let mut hits = 0;
    for y in 0..cam.height {
        for x in 0..cam.width {
            let i = (y * cam.width + x) as usize;
            let ray = cam.ray(x, y);
            let (c, n, al, t) = match scene.closest(&ray, 0.0, f32::INFINITY) {
                Some(h) => {
                    hits += 1;
                    let k = 0.2 + 0.8 * h.normal.dot(ray.dir).abs();
                    let al = Vec3::from(h.color);
                    (al * k, h.normal, al, h.t)
                }
                None => (Vec3::from(bg), Vec3::ZERO, Vec3::ZERO, f32::INFINITY),
            };
            assert_eq!(&f.rgb[3 * i..3 * i + 3], &c.to_array(), "({x}, {y})");
            assert_eq!(&f.normal[3 * i..3 * i + 3], &n.to_array(), "({x}, {y})");
            assert_eq!(&f.albedo[3 * i..3 * i + 3], &al.to_array(), "({x}, {y})");
            assert_eq!(f.depth[i].to_bits(), t.to_bits(), "({x}, {y})");
        }
    }
    assert!(hits > 400, "{hits} hits");
    assert_eq!(f.hits(), hits);
}

/// A cylinder of radius 1 and length 6 (with its end spheres).
fn cylinder() -> TubeSet {
    let pts = vec![
        Sphere::new(Vec3::new(-3.0, 0.0, 0.0), 1.0),
        Sphere::new(Vec3::new(3.0, 0.0, 0.0), 1.0),
    ];
    TubeSet::new(pts, &[-1, 0]).unwrap()
}

#[test]
fn scivis_and_path_tracer_on_a_fine_mesh_agree_with_the_exact_cylinder() {
    let set = cylinder();
    let exact = Scene::build(&set);
    let fine = mesh(&set, Quality::new(128, 64, true).unwrap());
    let coarse = mesh(&set, Quality::new(6, 3, true).unwrap());
    let cam = Camera::fit_view(exact.bounds(), [0.0, 0.6, 1.0], 64, 48, 40.0);
    for renderer in [RendererKind::Scivis, RendererKind::PathTracer] {
        let settings = RenderSettings {
            renderer,
            spp: 4,
            ao_samples: 2,
            background: [0.2; 3],
            ..Default::default()
        };
        let want = render(&exact, &cam, &settings);
        let diff = |m: &MeshScene| {
            let got = render(m, &cam, &settings);
            let d: f32 = want
                .rgb
                .iter()
                .zip(&got.rgb)
                .map(|(a, b)| (a - b).abs())
                .sum();
            d / want.rgb.len() as f32
        };
        let (d_fine, d_coarse) = (diff(&fine), diff(&coarse));
        eprintln!("{renderer:?}: mean |diff| fine {d_fine:e}, coarse {d_coarse:e}");
        assert!(d_fine < 2e-3, "{renderer:?}: fine mesh {d_fine}");
        // The tolerance is not loose: a hexagonal tube is visibly different.
        assert!(
            d_coarse > 3.0 * d_fine,
            "{renderer:?}: {d_coarse} vs {d_fine}"
        );
    }
}

/// Seen through, the mesh shows every triangle crossing: 2 through a lone sphere, as the exact
/// sphere (here through its pole, where 32 triangles meet: still one crossing on each side), but more than the union's 2 through the Y-branch's fork, where the joint sphere and
/// the stumps overlap (the tessellation baseline's inner walls).
#[test]
fn transparency_shows_every_crossing() {
    let ball = TubeSet::new(vec![Sphere::new(Vec3::ZERO, 1.0)], &[-1]).unwrap();
    let m = mesh(&ball, Quality::PAPER);
    let cam = Camera::look_at([0.0, 0.0, 6.0], [0.0; 3], [0.0, 1.0, 0.0], 32.0, 9, 9).unwrap();
    let counts = surface_counts(&m, &cam, SurfaceMode::Sweep);
    assert_eq!(counts[4 * 9 + 4], 2.0);
    let f = render(
        &m,
        &cam,
        &RenderSettings {
            opacity: 0.5,
            background: [1.0; 3],
            ..Default::default()
        },
    );
    // Front wall (α = 0.5) over the back wall (the same shade, both face the eye) over white:
    // 0.5 o + 0.25 o + 0.25 with o the opaque pixel.
    let o = render(&m, &cam, &RenderSettings::default()).rgb[3 * (4 * 9 + 4)];
    let centre = f.rgb[3 * (4 * 9 + 4)];
    assert!((centre - (0.75 * o + 0.25)).abs() < 1e-3, "{centre} vs {o}");

    let set = gtubes_gen::y_branch();
    let (tubes, m) = (Scene::build(&set), mesh(&set, Quality::PAPER));
    // Just below the fork, through the trunk's stump and the joint sphere inside it.
    let ray = gtubes_math::Ray::new(Vec3::new(0.0, 3.8, 10.0), -Vec3::Z);
    let mut scratch = gtubes_scene::SurfaceScratch::default();
    use gtubes_scene::Traceable;
    let n_tubes = tubes.surface_count(&ray, 0.0, f32::INFINITY, SurfaceMode::Sweep, &mut scratch);
    let n_mesh = m.surface_count(&ray, 0.0, f32::INFINITY, SurfaceMode::Sweep, &mut scratch);
    assert_eq!(n_tubes, 2);
    assert_eq!(n_mesh, 4);
}
