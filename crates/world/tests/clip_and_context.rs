//! The world against analytic cases and brute force: capped cuts are the exact cross-section
//! (disk, ellipse, the union of a Y-branch's sections with no inner walls), an open cut shows
//! the far inner wall, a fully transparent mesh changes no tube pixel, an opaque mesh hides
//! exactly the pixels its triangles cover.

use gtubes_formats::MeshData;
use gtubes_geom::hull_distance;
use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_mesh::triangle::ShearedRay;
use gtubes_render::{render, Camera, RenderSettings, RendererKind, Transparency};
use gtubes_scene::{Scene, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};
use gtubes_tubes::{TubeSet, NO_PARENT};
use gtubes_world::{
    cap_of, member_of, Clip, ClipShape, ContextMesh, MeshLook, SecondaryRays, Targets, World,
};

fn cylinder() -> TubeSet {
    let pts = vec![
        Sphere::new(Vec3::new(0.0, 0.0, -5.0), 1.0),
        Sphere::new(Vec3::new(0.0, 0.0, 5.0), 1.0),
    ];
    TubeSet::new(pts, &[-1, 0]).unwrap()
}

fn plane(point: Vec3, normal: Vec3, cap: bool) -> Clip {
    Clip {
        shape: ClipShape::Plane { point, normal },
        invert: false,
        cap,
        targets: Targets::All,
    }
}

fn world(set: &TubeSet, clips: Vec<Clip>) -> World {
    World::new(Scene::build(set), Vec::new(), clips, SecondaryRays::Clipped).unwrap()
}

fn surfaces<S: Traceable>(s: &S, ray: &Ray) -> Vec<SurfaceHit> {
    let mut out = Vec::new();
    let mut scratch = SurfaceScratch::default();
    s.surfaces(
        ray,
        0.0,
        f32::INFINITY,
        SurfaceMode::Sweep,
        &mut scratch,
        |h| {
            out.push(h);
            true
        },
    );
    out
}

/// Seen head-on, the capped cut of a cylinder of radius 1 by z = 0 is the unit disk at depth
/// 10, facing the camera; an open cut shows the far inner wall, the inside of the end sphere.
#[test]
fn capped_cut_head_on_is_the_disk_and_open_shows_the_far_wall() {
    let set = cylinder();
    let capped = world(&set, vec![plane(Vec3::ZERO, Vec3::Z, true)]);
    let open = world(&set, vec![plane(Vec3::ZERO, Vec3::Z, false)]);
    let (mut inside, mut outside) = (0, 0);
    for i in 0..81 {
        for j in 0..81 {
            let (x, y) = (-1.5 + 3.0 * i as f32 / 80.0, -1.5 + 3.0 * j as f32 / 80.0);
            let rho = (x * x + y * y).sqrt();
            let ray = Ray::new(Vec3::new(x, y, 10.0), -Vec3::Z);
            let c = capped.closest(&ray, 0.0, f32::INFINITY);
            let o = open.closest(&ray, 0.0, f32::INFINITY);
            if rho < 1.0 - 1e-4 {
                inside += 1;
                let c = c.expect("the cap");
                assert!((c.t - 10.0).abs() < 1e-5, "{x} {y}: {}", c.t);
                assert_eq!(c.normal, Vec3::Z);
                assert_eq!(cap_of(c.slot), Some((0, 0)));
                let o = o.expect("the inner wall");
                let want = 15.0 + (1.0 - rho * rho).sqrt();
                assert!((o.t - want).abs() < 1e-4, "{x} {y}: {} vs {want}", o.t);
                // The wall faces away from the camera: it is the union's exit.
                assert!(o.normal.dot(ray.dir) > 0.0);
                let s = surfaces(&capped, &ray);
                assert_eq!(s.len(), 2, "cap and exit");
                assert!(s[0].entering && !s[1].entering);
                assert!((s[0].t - 10.0).abs() < 1e-5);
                let so = surfaces(&open, &ray);
                assert_eq!(so.len(), 1, "only the far wall");
            } else if rho > 1.0 + 1e-4 {
                outside += 1;
                assert!(c.is_none() && o.is_none(), "{x} {y}");
            }
        }
    }
    // π/9 and 1 − π/9 of the 81² rays.
    assert!(inside > 2200 && outside > 4000, "{inside} {outside}");
}

/// A plane tilted by 40° about x, seen along its normal: the cap is the ellipse of semi-axes
/// 1 (along x) and 1 / cos 40° (in the plane, across x).
#[test]
fn tilted_capped_cut_is_the_ellipse() {
    let th = 40f32.to_radians();
    let n = Vec3::new(0.0, th.sin(), th.cos());
    let e2 = Vec3::new(0.0, th.cos(), -th.sin());
    let w = world(&cylinder(), vec![plane(Vec3::ZERO, n, true)]);
    let mut caps = 0;
    for i in 0..61 {
        for j in 0..61 {
            let (u, v) = (-1.6 + 3.2 * i as f32 / 60.0, -1.6 + 3.2 * j as f32 / 60.0);
            let p = Vec3::X * u + e2 * v;
            let ray = Ray::new(p + n * 20.0, -n);
            let q = u * u + (v * th.cos()).powi(2);
            let h = w.closest(&ray, 0.0, f32::INFINITY);
            if q < 1.0 - 1e-3 {
                let h = h.expect("cap");
                assert!(cap_of(h.slot).is_some(), "{u} {v}");
                assert!((h.t - 20.0).abs() < 2e-5, "{u} {v}: {}", h.t);
                assert!((h.normal - n).length() < 1e-6);
                caps += 1;
            } else if q > 1.0 + 1e-3 {
                assert!(h.is_none_or(|h| cap_of(h.slot).is_none()), "{u} {v}");
            }
        }
    }
    // The ellipse's area, π · 1 · 1/cos θ, over the cell area (3.2/60)².
    let want = std::f32::consts::PI / th.cos() / (3.2f32 / 60.0).powi(2);
    assert!((caps as f32 - want).abs() < 0.03 * want, "{caps} vs {want}");
}

/// Inside the union of tubes by brute force: the exact signed distance to each piece.
fn inside_union(set: &TubeSet, p: Vec3) -> f32 {
    (0..set.len())
        .map(|i| {
            let a = set.points()[i];
            let b = match set.parent()[i] {
                NO_PARENT => a,
                q => set.points()[q as usize],
            };
            hull_distance(p, a, b)
        })
        .fold(f32::INFINITY, f32::min)
}

/// The Y-branch cut just above its fork (y = 4.3), seen from above: the cap is the union of
/// the joint sphere's, the trunk's and both branches' cross-sections — one surface where the
/// point is in any of them, never an inner wall — and behind it the surfaces are the uncut
/// union's.
#[test]
fn capped_y_branch_is_the_union_of_sections_without_inner_walls() {
    let set = gtubes_gen::y_branch();
    let y0 = 4.3;
    let w = world(&set, vec![plane(Vec3::new(0.0, y0, 0.0), Vec3::Y, true)]);
    let whole = Scene::build(&set);
    let (mut caps, mut checked) = (0, 0);
    for i in 0..121 {
        for j in 0..61 {
            let (x, z) = (-2.0 + 4.0 * i as f32 / 120.0, -1.2 + 2.4 * j as f32 / 60.0);
            let ray = Ray::new(Vec3::new(x, 20.0, z), -Vec3::Y);
            let d = inside_union(&set, Vec3::new(x, y0, z));
            if d.abs() < 1e-3 {
                continue;
            }
            checked += 1;
            let t0 = 20.0 - y0;
            let got = surfaces(&w, &ray);
            let mut want: Vec<(f32, bool)> = surfaces(&whole, &ray)
                .into_iter()
                .filter(|s| s.t > t0)
                .map(|s| (s.t, s.entering))
                .collect();
            if d < 0.0 {
                want.insert(0, (t0, true));
                caps += 1;
                assert_eq!(cap_of(got[0].slot), Some((0, 0)), "{x} {z}");
            }
            let got_t: Vec<(f32, bool)> = got.iter().map(|s| (s.t, s.entering)).collect();
            assert_eq!(got_t.len(), want.len(), "{x} {z}: {got_t:?} vs {want:?}");
            for (g, w) in got_t.iter().zip(&want) {
                assert!(
                    (g.0 - w.0).abs() < 1e-4 && g.1 == w.1,
                    "{x} {z}: {got_t:?} vs {want:?}"
                );
            }
            // The closest hit is the first surface.
            let c = w.closest(&ray, 0.0, f32::INFINITY);
            match (c, got.first()) {
                (Some(h), Some(s)) => assert!((h.t - s.t).abs() < 1e-4, "{x} {z}"),
                (h, s) => assert!(h.is_none() && s.is_none(), "{x} {z}"),
            }
        }
    }
    assert!(caps > 500 && checked > 6000, "{caps} {checked}");
}

fn quad(z: f32, lo: f32, hi: f32) -> MeshData {
    MeshData {
        positions: vec![
            Vec3::new(lo, lo, z),
            Vec3::new(hi, lo, z),
            Vec3::new(hi, hi, z),
            Vec3::new(lo, hi, z),
        ],
        colors: Vec::new(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        warnings: Vec::new(),
    }
}

fn camera() -> Camera {
    Camera::look_at(
        [1.0, 5.0, 18.0],
        [0.0, 5.0, 0.0],
        [0.0, 1.0, 0.0],
        45.0,
        96,
        96,
    )
    .unwrap()
}

/// A fully transparent mesh in front of half-transparent tubes: every pixel is the tube-only
/// pixel, bit for bit.
#[test]
fn a_fully_transparent_mesh_changes_no_tube_pixel() {
    let set = gtubes_gen::y_branch();
    let look = MeshLook {
        color: Some([1.0, 0.0, 0.0]),
        opacity: 0.0,
    };
    let mesh = ContextMesh::new(&quad(3.0, -3.0, 8.0), look).unwrap();
    let w = World::new(
        Scene::build(&set),
        vec![mesh],
        Vec::new(),
        SecondaryRays::Clipped,
    )
    .unwrap();
    assert!(w.has_transparency());
    let settings = RenderSettings {
        renderer: RendererKind::Raycast,
        opacity: 0.5,
        transparency: Transparency::Exact,
        ..RenderSettings::default()
    };
    let a = render(&w, &camera(), &settings);
    let b = render(&Scene::build(&set), &camera(), &settings);
    assert!(b.hits() > 500);
    assert_eq!(a.rgb, b.rgb);
}

/// An opaque quad in front of the tubes: a pixel shows the quad exactly when its centre ray
/// crosses one of the quad's triangles (brute force), and the tube-only pixel otherwise.
#[test]
fn an_opaque_mesh_hides_exactly_the_pixels_its_triangles_cover() {
    let set = gtubes_gen::y_branch();
    let q = quad(3.0, 0.5, 6.0);
    let look = MeshLook {
        color: Some([0.2, 0.4, 0.9]),
        opacity: 1.0,
    };
    let w = World::new(
        Scene::build(&set),
        vec![ContextMesh::new(&q, look).unwrap()],
        Vec::new(),
        SecondaryRays::Clipped,
    )
    .unwrap();
    let cam = camera();
    let settings = RenderSettings::default();
    let a = render(&w, &cam, &settings);
    let b = render(&Scene::build(&set), &cam, &settings);
    let (mut covered, mut tube_behind) = (0, 0);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let ray = cam.ray(x, y);
            let sr = ShearedRay::new(&ray);
            let hit = q.triangles.iter().find_map(|t| {
                let [p0, p1, p2] = t.map(|i| q.positions[i as usize]);
                sr.intersect(p0, p1, p2, 0.0, f32::INFINITY)
            });
            let i = (y * cam.width + x) as usize;
            match hit {
                Some((t, _)) => {
                    covered += 1;
                    tube_behind += b.depth[i].is_finite() as usize;
                    assert!((a.depth[i] - t).abs() < 1e-4 * t, "{x} {y}");
                    assert_eq!(
                        member_of(w.closest(&ray, 0.0, f32::INFINITY).unwrap().slot),
                        Some(1)
                    );
                }
                None => {
                    assert_eq!(a.depth[i].to_bits(), b.depth[i].to_bits(), "{x} {y}");
                    assert_eq!(a.rgb[3 * i..3 * i + 3], b.rgb[3 * i..3 * i + 3], "{x} {y}");
                }
            }
        }
    }
    assert!(covered > 500 && tube_behind > 50, "{covered} {tube_behind}");
}

/// A clip that names the meshes leaves the tubes whole; one that names the tubes leaves the
/// mesh; secondary rays see the clipped world, or the whole one on request.
#[test]
fn targets_and_secondary_rays() {
    let set = cylinder();
    let q = quad(2.0, -3.0, 3.0);
    let mk = |targets: Targets, sec: SecondaryRays| {
        World::new(
            Scene::build(&set),
            vec![ContextMesh::new(&q, MeshLook::default()).unwrap()],
            vec![Clip {
                targets,
                ..plane(Vec3::ZERO, Vec3::Z, true)
            }],
            sec,
        )
        .unwrap()
    };
    let ray = Ray::new(Vec3::new(0.2, 0.1, 10.0), -Vec3::Z);
    let meshes_only = mk(Targets::Meshes, SecondaryRays::Clipped);
    let h = meshes_only.closest(&ray, 0.0, f32::INFINITY).unwrap();
    assert_eq!(member_of(h.slot), Some(0), "the mesh at z = 2 is cut away");
    assert!((h.t - (10.0 - 5.0 - (1.0f32 - 0.05).sqrt())).abs() < 1e-4);
    let tubes_only = mk(Targets::Tubes, SecondaryRays::Clipped);
    let h = tubes_only.closest(&ray, 0.0, f32::INFINITY).unwrap();
    assert_eq!(member_of(h.slot), Some(1));
    let mesh1 = mk(Targets::Mesh(vec![0]), SecondaryRays::Clipped);
    assert_eq!(
        member_of(mesh1.closest(&ray, 0.0, f32::INFINITY).unwrap().slot),
        Some(0)
    );
    assert!(World::new(
        Scene::build(&set),
        Vec::new(),
        vec![Clip {
            targets: Targets::Mesh(vec![0]),
            ..plane(Vec3::ZERO, Vec3::Z, true)
        }],
        SecondaryRays::Clipped
    )
    .is_err());
    // From the cap of a tubes-only cut, towards +z: the clipped world is open above it, the
    // whole world has the rest of the tube (and the mesh) there.
    let up = Ray::new(Vec3::new(0.2, 0.1, 1e-3), Vec3::Z);
    let clipped = mk(Targets::All, SecondaryRays::Clipped);
    assert!(!clipped
        .for_secondary_rays()
        .occluded(&up, 0.0, f32::INFINITY));
    let whole = mk(Targets::All, SecondaryRays::Whole);
    assert!(whole.for_secondary_rays().occluded(&up, 0.0, f32::INFINITY));
    assert!(!whole.occluded(&up, 0.0, f32::INFINITY));
}

/// Surfaces of a transparent mesh inside a transparent tube come between the tube's entry and
/// exit, each once, with the member in the slot; a cap and a mesh crossing interleave too.
#[test]
fn members_merge_in_depth_order() {
    let set = cylinder();
    let look = MeshLook {
        color: None,
        opacity: 0.5,
    };
    let mesh = || ContextMesh::new(&quad(-1.0, -3.0, 3.0), look).unwrap();
    let w = World::new(
        Scene::build(&set),
        vec![mesh()],
        Vec::new(),
        SecondaryRays::Clipped,
    )
    .unwrap();
    let ray = Ray::new(Vec3::new(0.2, 0.1, 10.0), -Vec3::Z);
    let s = surfaces(&w, &ray);
    let tags: Vec<(Option<usize>, bool)> =
        s.iter().map(|s| (member_of(s.slot), s.entering)).collect();
    assert_eq!(tags, [(Some(0), true), (Some(1), true), (Some(0), false)]);
    assert!((s[1].t - 11.0).abs() < 1e-5);
    assert_eq!(w.surface_record(&ray, s[1]).alpha, 0.5);
    // Cut the tube at z = 0 with a cap: cap, mesh, exit.
    let c = World::new(
        Scene::build(&set),
        vec![mesh()],
        vec![Clip {
            targets: Targets::Tubes,
            ..plane(Vec3::ZERO, Vec3::Z, true)
        }],
        SecondaryRays::Clipped,
    )
    .unwrap();
    let s = surfaces(&c, &ray);
    assert_eq!(s.len(), 3);
    assert_eq!(cap_of(s[0].slot), Some((0, 0)));
    assert_eq!(member_of(s[1].slot), Some(1));
    assert!((s[0].t - 10.0).abs() < 1e-5 && s[2].t > 15.0);
    // The cap takes the tube's colour and opacity.
    let cap = c.surface_record(&ray, s[0]);
    let exit = c.surface_record(&ray, s[2]);
    assert_eq!((cap.color, cap.alpha), (exit.color, exit.alpha));
    assert_eq!(cap.normal, Vec3::Z);
}

// The volume in the world: clips cut the march and the slices (`WithVolume` asks the world
// for the pieces it keeps), and secondary rays see the world's unclipped twin with the volume.

mod volume {
    use super::*;
    use gtubes_scene::WithVolume;
    use gtubes_volume::{
        Affine, MarchQuery, Medium, MediumOptions, Slice, SliceColor, SliceOpacity, SlicePlane,
        TransferFunction, Volume, Voxels,
    };
    use std::sync::Arc;

    /// 40³ voxels of 1 mm, box [−20, 20]³, opacity `alpha` per mm everywhere.
    fn medium(alpha: f32) -> Medium {
        let n = 40u32;
        let a = Affine([
            [1.0, 0.0, 0.0, -19.5],
            [0.0, 1.0, 0.0, -19.5],
            [0.0, 0.0, 1.0, -19.5],
        ]);
        let vol = Volume::new(
            [n; 3],
            Voxels::U8(vec![200; (n * n * n) as usize]),
            a,
            1.0,
            0.0,
        )
        .unwrap();
        let tf =
            TransferFunction::new((0.0, 255.0), 1.0, |_| [0.2, 0.5, 0.9], move |_| alpha).unwrap();
        let opts = MediumOptions {
            step: 0.25,
            ..MediumOptions::default()
        };
        Medium::new(Arc::new(vol), tf, opts)
    }

    /// A tube far outside the volume (the world needs tubes).
    fn far_tubes() -> TubeSet {
        let pts = vec![
            Sphere::new(Vec3::new(100.0, 100.0, 100.0), 0.5),
            Sphere::new(Vec3::new(101.0, 100.0, 100.0), 0.5),
        ];
        TubeSet::new(pts, &[-1, 0]).unwrap()
    }

    fn query() -> MarchQuery {
        MarchQuery {
            jitter: 0.5,
            tr_in: 1.0,
            tr_floor: 0.0,
            depth_tr: 0.0,
            coarse: false,
        }
    }

    fn half_plane(targets: Targets) -> Clip {
        Clip {
            targets,
            ..plane(Vec3::ZERO, Vec3::Z, false)
        }
    }

    /// A homogeneous volume of extinction σ, 40 mm thick along the ray, transmits e^{−40σ};
    /// clipped by the plane z = 0 it transmits e^{−20σ} (within 1%), whether the clip names
    /// the volume or everything; a clip of the tubes only leaves the volume whole.
    #[test]
    fn a_clip_halfway_through_a_homogeneous_volume_halves_its_optical_depth() {
        let alpha = 0.05f32;
        let sigma = -(1.0 - alpha).ln();
        let ray = Ray::new(Vec3::new(0.3, -0.2, 100.0), -Vec3::Z);
        let tr = |clips: Vec<Clip>| {
            let w = world(&far_tubes(), clips);
            let s = WithVolume::new(w, medium(alpha), true, vec![]).unwrap();
            s.march(&ray, 0.0, f32::INFINITY, &query()).transmittance
        };
        let close = |got: f32, want: f32| (got / want - 1.0).abs() < 0.01;
        let whole = tr(vec![]);
        assert!(close(whole, (-40.0 * sigma).exp()), "{whole}");
        for t in [Targets::All, Targets::Volume] {
            let half = tr(vec![half_plane(t.clone())]);
            assert!(close(half, (-20.0 * sigma).exp()), "{t:?}: {half}");
        }
        let tubes_only = tr(vec![half_plane(Targets::Tubes)]);
        assert!(close(tubes_only, whole), "{tubes_only} vs {whole}");
        // A sphere clip of radius 10 around the centre removes 20 mm of the 40 in two pieces
        // (in front of and behind it): the pieces are composited.
        let ball = Clip {
            shape: ClipShape::Sphere {
                center: Vec3::new(0.3, -0.2, 0.0),
                radius: 10.0,
            },
            ..half_plane(Targets::All)
        };
        let two = tr(vec![ball]);
        assert!(close(two, (-20.0 * sigma).exp()), "{two}");
    }

    /// A slice is clipped like a surface: the ray crosses the slice z = 10.5 (index k = 30) in
    /// the removed half z > 0 and sees nothing; the slice z = −9.5 (k = 10) in the kept half
    /// is hit at its analytic depth.
    #[test]
    fn slices_in_the_removed_half_are_not_drawn() {
        let m = medium(0.05);
        let slice = |k: f64| {
            Slice::new(
                SlicePlane::Index { axis: 2, index: k },
                SliceColor::Window,
                SliceOpacity::Constant(1.0),
                m.volume(),
            )
            .unwrap()
        };
        let ray = Ray::new(Vec3::new(0.3, -0.2, 100.0), -Vec3::Z);
        let mk = |k: f64| {
            let w = world(&far_tubes(), vec![half_plane(Targets::All)]);
            WithVolume::new(w, m.clone(), false, vec![slice(k)]).unwrap()
        };
        let removed = mk(30.0);
        assert!(removed.closest(&ray, 0.0, f32::INFINITY).is_none());
        assert!(!removed.occluded(&ray, 0.0, f32::INFINITY));
        assert!(surfaces(&removed, &ray).is_empty());
        let kept = mk(10.0);
        let h = kept.closest(&ray, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 109.5).abs() < 1e-4, "{}", h.t);
        assert_eq!(surfaces(&kept, &ray).len(), 1);
        // Unclipped, the slice in the upper half is there.
        let w = world(&far_tubes(), vec![]);
        let open = WithVolume::new(w, m.clone(), false, vec![slice(30.0)]).unwrap();
        let h = open.closest(&ray, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 89.5).abs() < 1e-4, "{}", h.t);
    }

    /// `--clip-shadows whole` under a volume: primary rays see the clipped world, secondary
    /// rays (`for_secondary_rays`) the whole one, with the same volume and slices.
    #[test]
    fn secondary_rays_see_the_whole_world_under_a_volume() {
        let alpha = 0.05f32;
        let w = World::new(
            Scene::build(&cylinder()),
            Vec::new(),
            vec![half_plane(Targets::All)],
            SecondaryRays::Whole,
        )
        .unwrap();
        let twin = w.secondary_twin().expect("a twin for whole secondary rays");
        let s = WithVolume::new(w, medium(alpha), true, vec![])
            .unwrap()
            .with_secondary(twin);
        // Across the removed half of the cylinder (z = 3).
        let ray = Ray::new(Vec3::new(-10.0, 0.0, 3.0), Vec3::X);
        assert!(!s.occluded(&ray, 0.0, 20.0));
        assert!(s.closest(&ray, 0.0, 20.0).is_none());
        let sec = s.for_secondary_rays();
        assert!(sec.occluded(&ray, 0.0, 20.0));
        assert!((sec.closest(&ray, 0.0, 20.0).unwrap().t - 9.0).abs() < 1e-4);
        // The volume is there for both, clipped for the primary rays only.
        let down = Ray::new(Vec3::new(5.3, -4.2, 100.0), -Vec3::Z);
        let sigma = -(1.0 - alpha).ln();
        let q = query();
        let t_prim = s.march(&down, 0.0, f32::INFINITY, &q).transmittance;
        let t_sec = sec.march(&down, 0.0, f32::INFINITY, &q).transmittance;
        assert!(
            (t_prim / (-20.0 * sigma).exp() - 1.0).abs() < 0.01,
            "{t_prim}"
        );
        assert!(
            (t_sec / (-40.0 * sigma).exp() - 1.0).abs() < 0.01,
            "{t_sec}"
        );
        // Hiding the volume hides it for both.
        let mut s = s;
        s.set_show_volume(false);
        assert!(!s.for_secondary_rays().has_medium());
        // Without the twin, secondary rays see the clipped scene (what WithVolume did before).
        let w = World::new(
            Scene::build(&cylinder()),
            Vec::new(),
            vec![half_plane(Targets::All)],
            SecondaryRays::Whole,
        )
        .unwrap();
        let plain = WithVolume::new(w, medium(alpha), true, vec![]).unwrap();
        assert!(!plain.for_secondary_rays().occluded(&ray, 0.0, 20.0));
    }
}
