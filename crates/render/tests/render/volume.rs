//! A volume between the surfaces, against the analytic composite: an opaque tube at depth `t`
//! inside a homogeneous medium of extinction σ shows `(1 − e^{−σL}) c_vol + e^{−σL} c_tube`
//! (`L` the path inside the volume before the tube), a transparent tube the three-segment
//! composite (in front, inside, behind), and progressive jitter converges to the finely sampled
//! integral. Slices: the depth is the analytic plane depth, and a tube crossing a slice is cut
//! exactly on the analytic intersection curve.

use std::sync::Arc;

use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_render::{render, Camera, Frame, RenderSettings, RendererKind};
use gtubes_scene::{Scene, WithVolume};
use gtubes_tubes::TubeSet;
use gtubes_volume::{
    Affine, Medium, MediumOptions, Slice, SliceColor, SliceOpacity, SlicePlane, TransferFunction,
    Volume, Voxels,
};

const VOL_COLOR: [f32; 3] = [0.2, 0.5, 0.9];
const TUBE_COLOR: [f32; 3] = [0.9, 0.3, 0.1];

/// 40³ voxels of 1 mm, value 200 everywhere (or `value(k)` per slice k), box [−20, 20]³.
fn volume(value: impl Fn(u32) -> u8) -> Volume {
    let n = 40u32;
    let a = Affine([
        [1.0, 0.0, 0.0, -19.5],
        [0.0, 1.0, 0.0, -19.5],
        [0.0, 0.0, 1.0, -19.5],
    ]);
    let raw = (0..n * n * n).map(|i| value(i / (n * n))).collect();
    Volume::new([n; 3], Voxels::U8(raw), a, 1.0, 0.0).unwrap()
}

/// The TF: constant colour, opacity `alpha` per mm at every value.
fn medium(vol: Volume, alpha: f32, step: f32) -> Medium {
    let tf = TransferFunction::new((0.0, 255.0), 1.0, |_| VOL_COLOR, move |_| alpha).unwrap();
    let opts = MediumOptions {
        step,
        ..MediumOptions::default()
    };
    Medium::new(Arc::new(vol), tf, opts)
}

/// A straight tube of radius `r` from `a` to `b` (equal radii: an exact cylinder between the
/// end spheres).
fn tube(a: Vec3, b: Vec3, r: f32, alpha: f32) -> Scene {
    let set = TubeSet::new(vec![Sphere::new(a, r), Sphere::new(b, r)], &[-1, 0])
        .unwrap()
        .with_colors(vec![TUBE_COLOR; 2])
        .unwrap()
        .with_opacity(vec![alpha; 2])
        .unwrap();
    Scene::build(&set)
}

fn settings(spp: u32) -> RenderSettings {
    RenderSettings {
        renderer: RendererKind::Raycast,
        spp,
        seed: 7,
        ..RenderSettings::default()
    }
}

fn camera(pos: [f64; 3], size: u32) -> Camera {
    Camera::look_at(pos, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 40.0, size, size).unwrap()
}

/// Entry and exit of the box [−20, 20]³.
fn box_span(r: &Ray) -> Option<(f32, f32)> {
    let (mut a, mut b) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        let (o, d) = (r.origin[k], r.dir[k]);
        let (p, q) = ((-20.0 - o) / d, (20.0 - o) / d);
        a = a.max(p.min(q));
        b = b.min(p.max(q));
    }
    (b > a).then_some((a, b))
}

/// Both roots of the ray with the infinite cylinder of radius `r` about the x axis at
/// height `z` (y = 0).
fn cylinder_x(r: &Ray, z: f32, rad: f32) -> Option<(f32, f32)> {
    let (oy, oz) = (r.origin.y as f64, (r.origin.z - z) as f64);
    let (dy, dz) = (r.dir.y as f64, r.dir.z as f64);
    let a = dy * dy + dz * dz;
    let b = 2.0 * (oy * dy + oz * dz);
    let c = oy * oy + oz * oz - (rad * rad) as f64;
    let disc = b * b - 4.0 * a * c;
    if disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some((((-b - s) / (2.0 * a)) as f32, ((-b + s) / (2.0 * a)) as f32))
}

fn px(f: &Frame, i: usize) -> Vec3 {
    Vec3::new(f.rgb[3 * i], f.rgb[3 * i + 1], f.rgb[3 * i + 2])
}

fn close(got: Vec3, want: Vec3, what: &str) {
    let err = (got - want).abs().max_element();
    assert!(
        err <= 0.01 * want.max_element() + 1e-3,
        "{what}: got {got:?}, want {want:?}"
    );
}

/// Raycast shading of the tube at a point with outward normal `n` seen along `d`.
fn shade(n: Vec3, d: Vec3) -> Vec3 {
    Vec3::from(TUBE_COLOR) * (0.2 + 0.8 * n.dot(d).abs())
}

fn normal_x(p: Vec3, z: f32) -> Vec3 {
    Vec3::new(0.0, p.y, p.z - z).normalize()
}

#[test]
fn opaque_tube_inside_a_homogeneous_volume() {
    let alpha = 0.03f32;
    let sigma = -(1.0 - alpha).ln();
    let (z, r) = (-4.0, 3.0);
    let scene = WithVolume::new(
        tube(Vec3::new(-30.0, 0.0, z), Vec3::new(30.0, 0.0, z), r, 1.0),
        medium(volume(|_| 200), alpha, 0.5),
        true,
        vec![],
    )
    .unwrap();
    let cam = camera([3.0, 8.0, 70.0], 64);
    let f = render(&scene, &cam, &settings(1));
    let (mut on_tube, mut off_tube, mut deep) = (0, 0, 0);
    for y in 0..64 {
        for x in 0..64 {
            let i = (y * 64 + x) as usize;
            let ray = cam.ray(x, y);
            let Some((te, tx)) = box_span(&ray) else {
                if cylinder_x(&ray, z, r).is_none() {
                    assert_eq!(px(&f, i), Vec3::ZERO, "pixel {x},{y} misses everything");
                }
                continue;
            };
            let want = match cylinder_x(&ray, z, r) {
                Some((t, _)) if t > te && ray.at(t).x.abs() < 19.0 => {
                    on_tube += 1;
                    let tr = (-sigma * (t - te)).exp();
                    let s = shade(normal_x(ray.at(t), z), ray.dir);
                    // Depth: the tube where the volume in front is less than half opaque,
                    // else the march sample where it passes one half (within a step).
                    if tr > 0.51 {
                        assert!((f.depth[i] - t).abs() < 1e-3 * t, "{} vs {t}", f.depth[i]);
                    } else if tr < 0.49 {
                        let half = te + std::f32::consts::LN_2 / sigma;
                        assert!((f.depth[i] - half).abs() < 0.51, "{} vs {half}", f.depth[i]);
                        deep += 1;
                    }
                    Vec3::from(VOL_COLOR) * (1.0 - tr) + s * tr
                }
                Some(_) => continue, // past the end spheres or grazing: not analytic here
                None => {
                    off_tube += 1;
                    let half = te + std::f32::consts::LN_2 / sigma;
                    if half < tx - 0.6 {
                        assert!((f.depth[i] - half).abs() < 0.51, "{} vs {half}", f.depth[i]);
                        deep += 1;
                    } else if half > tx + 0.6 {
                        assert_eq!(f.depth[i], f32::INFINITY);
                    }
                    Vec3::from(VOL_COLOR) * (1.0 - (-sigma * (tx - te)).exp())
                }
            };
            close(px(&f, i), want, &format!("pixel {x},{y}"));
        }
    }
    assert!(
        on_tube > 200 && off_tube > 1000 && deep > 100,
        "{on_tube} {off_tube} {deep}"
    );
}

#[test]
fn transparent_tube_is_the_three_segment_composite() {
    let alpha = 0.04f32;
    let sigma = -(1.0 - alpha).ln();
    let a = 0.5f32;
    let (z, r) = (2.0, 5.0);
    let scene = WithVolume::new(
        tube(Vec3::new(-30.0, 0.0, z), Vec3::new(30.0, 0.0, z), r, a),
        medium(volume(|_| 200), alpha, 0.7),
        true,
        vec![],
    )
    .unwrap();
    let cam = camera([-5.0, 12.0, 65.0], 64);
    let f = render(&scene, &cam, &settings(1));
    let c = Vec3::from(VOL_COLOR);
    let mut n = 0;
    for y in 0..64 {
        for x in 0..64 {
            let i = (y * 64 + x) as usize;
            let ray = cam.ray(x, y);
            let Some((te, tx)) = box_span(&ray) else {
                continue;
            };
            let Some((t1, t2)) = cylinder_x(&ray, z, r) else {
                continue;
            };
            if !(t1 > te && t2 < tx && ray.at(t1).x.abs() < 19.0 && ray.at(t2).x.abs() < 19.0) {
                continue;
            }
            n += 1;
            let seg = |l: f32| (-sigma * l).exp();
            let (tr1, tr2, tr3) = (seg(t1 - te), seg(t2 - t1), seg(tx - t2));
            let s1 = shade(normal_x(ray.at(t1), z), ray.dir);
            let s2 = shade(normal_x(ray.at(t2), z), ray.dir);
            // camera → front wall → inside → back wall → out, over a black background.
            let behind = c * (1.0 - tr3);
            let inside = c * (1.0 - tr2) + (s2 * a + behind * (1.0 - a)) * tr2;
            let want = c * (1.0 - tr1) + (s1 * a + inside * (1.0 - a)) * tr1;
            close(px(&f, i), want, &format!("pixel {x},{y}"));
        }
    }
    assert!(n > 300, "{n} pixels see the tube whole");
}

#[test]
fn progressive_jitter_converges_to_the_fine_integral() {
    // A ramp along z (value 6k), opacity rising with the value, a coarse step of 2.5 voxels.
    let ramp = |k: u32| (6 * k) as u8;
    let mk = |step: f32| {
        let tf = TransferFunction::new((0.0, 240.0), 1.0, |x| [x, 0.5, 1.0 - x], |x| 0.1 * x * x)
            .unwrap();
        let opts = MediumOptions {
            step,
            ..MediumOptions::default()
        };
        let m = Medium::new(Arc::new(volume(ramp)), tf, opts);
        WithVolume::new(
            tube(Vec3::splat(100.0), Vec3::splat(101.0), 0.1, 1.0),
            m,
            true,
            vec![],
        )
        .unwrap()
    };
    let cam = camera([0.0, 0.0, 60.0], 24);
    let fine = render(&mk(0.02), &cam, &settings(1));
    let coarse = mk(2.5);
    let err = |f: &Frame| {
        let mut e = 0.0f64;
        let mut n = 0;
        for y in 4..20 {
            for x in 4..20 {
                let i = (y * 24 + x) as usize;
                e += (px(f, i) - px(&fine, i)).abs().max_element() as f64;
                n += 1;
            }
        }
        e / n as f64
    };
    let one = err(&render(&coarse, &cam, &settings(1)));
    let many = err(&render(&coarse, &cam, &settings(64)));
    assert!(one > 2e-3, "one jittered sample is visibly off: {one}");
    // The error falls as 1/√N (a factor 8 for 64), down to the small bias of e^{−τ} averaged
    // over unbiased optical depths τ.
    assert!(
        many < one / 5.0 && many < 4e-3,
        "64 samples: {many}, 1 sample: {one}"
    );
}

/// A slice through a volume with no march: the depth is the analytic plane depth, exactly
/// where the crossing lies inside the box.
#[test]
fn slice_depth_is_the_plane_depth() {
    let vol = volume(|k| (k * 5) as u8);
    let m = medium(vol.clone(), 0.0, 0.5);
    // k = 25 is the world plane z = 5.5; an oblique plane through (1, 2, 3) too.
    let planes = [
        (
            SlicePlane::Index {
                axis: 2,
                index: 25.0,
            },
            Vec3::Z,
            5.5f32,
        ),
        (
            SlicePlane::Oblique {
                point: [1.0, 2.0, 3.0],
                normal: [0.3, -0.2, 1.0],
            },
            Vec3::new(0.3, -0.2, 1.0).normalize(),
            Vec3::new(0.3, -0.2, 1.0)
                .normalize()
                .dot(Vec3::new(1.0, 2.0, 3.0)),
        ),
    ];
    for (plane, n, off) in planes {
        let s = Slice::new(plane, SliceColor::Window, SliceOpacity::default(), &vol).unwrap();
        let far = tube(Vec3::splat(500.0), Vec3::splat(501.0), 0.1, 1.0);
        let scene = WithVolume::new(far, m.clone(), false, vec![s]).unwrap();
        let cam = camera([20.0, -15.0, 70.0], 48);
        let f = render(&scene, &cam, &settings(1));
        let (mut hit, mut miss) = (0, 0);
        for y in 0..48 {
            for x in 0..48 {
                let i = (y * 48 + x) as usize;
                let ray = cam.ray(x, y);
                let t = (off - n.dot(ray.origin)) / n.dot(ray.dir);
                let p = ray.at(t);
                let inside = p.abs().max_element() < 19.99;
                let outside = p.abs().max_element() > 20.01;
                if inside {
                    hit += 1;
                    assert!(
                        (f.depth[i] - t).abs() < 2e-5 * t,
                        "{x},{y}: {} vs {t}",
                        f.depth[i]
                    );
                } else if outside {
                    miss += 1;
                    assert_eq!(f.depth[i], f32::INFINITY, "{x},{y}");
                }
            }
        }
        assert!(hit > 500 && miss > 100, "{hit} {miss}");
    }
}

/// A tube along z crossing the slice z = 5.5 (k = 25): each pixel shows the nearer of the two
/// analytic surfaces, so the visible part of the tube ends on the plane–cylinder curve.
#[test]
fn tube_crossing_a_slice_is_cut_on_the_intersection_curve() {
    let vol = volume(|_| 200);
    let m = medium(vol.clone(), 0.0, 0.5);
    let s = Slice::new(
        SlicePlane::Index {
            axis: 2,
            index: 25.0,
        },
        SliceColor::Window,
        SliceOpacity::default(),
        &vol,
    )
    .unwrap();
    let r = 4.0f32;
    let t = tube(
        Vec3::new(0.0, 0.0, -80.0),
        Vec3::new(0.0, 0.0, 30.0),
        r,
        1.0,
    );
    let scene = WithVolume::new(t, m, false, vec![s]).unwrap();
    let cam = camera([45.0, 20.0, 40.0], 96);
    let f = render(&scene, &cam, &settings(1));
    let (mut tube_px, mut slice_px) = (0, 0);
    for y in 0..96 {
        for x in 0..96 {
            let i = (y * 96 + x) as usize;
            let ray = cam.ray(x, y);
            let tp = (5.5 - ray.origin.z) / ray.dir.z;
            let on_slice = ray.at(tp).abs().max_element() < 20.0;
            // The cylinder x² + y² = r² (its z range −80..30 covers every ray here: both end
            // spheres lie outside the view).
            let (ox, oy, dx, dy) = (ray.origin.x, ray.origin.y, ray.dir.x, ray.dir.y);
            let (a, b, c) = (
                dx * dx + dy * dy,
                2.0 * (ox * dx + oy * dy),
                ox * ox + oy * oy - r * r,
            );
            let disc = b * b - 4.0 * a * c;
            let tc = (disc > 0.0).then(|| (-b - disc.sqrt()) / (2.0 * a));
            let tc = tc.filter(|&t| (-79.0..29.0).contains(&ray.at(t).z));
            let want = match (on_slice, tc) {
                (true, Some(tc)) if (tc - tp).abs() < 1e-2 => continue, // on the curve itself
                (true, Some(tc)) => Some((tc.min(tp), tc < tp)),
                (true, None) => Some((tp, false)),
                (false, Some(tc)) => Some((tc, true)),
                (false, None) => None,
            };
            let g = f.rgb[3 * i + 1];
            match want {
                None => assert_eq!(f.depth[i], f32::INFINITY),
                Some((t, is_tube)) => {
                    assert!(
                        (f.depth[i] - t).abs() < 1e-3 * t,
                        "{x},{y}: {} vs {t}",
                        f.depth[i]
                    );
                    // The tube is orange (green 0.3 k), the slice grey (green = red).
                    let (r_, g_) = (f.rgb[3 * i], g);
                    if is_tube {
                        tube_px += 1;
                        assert!(r_ > 2.0 * g_, "{x},{y}: tube expected, {r_} {g_}");
                    } else {
                        slice_px += 1;
                        assert!((r_ - g_).abs() < 1e-4, "{x},{y}: slice expected, {r_} {g_}");
                    }
                }
            }
        }
    }
    assert!(tube_px > 300 && slice_px > 2000, "{tube_px} {slice_px}");
}
