//! Camera presets of the paper's evaluation, and orbits about them.
//!
//! A view is a pose (eye, target, up) plus a field of view:
//!
//! - `far` (default): the fitted view of `Camera::fit_view`. The eye sits at distance
//!   `d = R / sin(fovy / 2)` from the centre of the bounds along `--view`, R the half-diagonal,
//!   so the bounding sphere just fills the vertical field of view.
//! - `near`: looks at the centroid of the control points (the mean centre, which lies where the
//!   points are densest for a neuron's soma or a bundle's core) from `NEAR_FRACTION · d`.
//! - `--camera-pos` replaces either with an explicit eye (target: `--camera-target` or the centre
//!   of the bounds).
//!
//! `--orbit` then turns the eye about the up axis through the target (Rodrigues' formula) and
//! `--elevation` about the axis `view × up`, which raises the eye towards up for positive angles.
//! Angles are reduced modulo 360° first, so `--orbit 360` is exactly `--orbit 0`.

use anyhow::{bail, Context, Result};
use gtubes_math::Aabb;
use gtubes_render::Camera;
use gtubes_tubes::TubeSet;

use crate::flags::{CameraArgs, CameraPreset};

/// Distance of the near preset, as a fraction of the fitted (far) distance.
pub const NEAR_FRACTION: f64 = 0.35;

/// Eye, target and up of a view.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    a.map(|v| v * s)
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    scale(a, 1.0 / dot(a, a).sqrt())
}

/// Rotates `v` about the unit axis `k` by `deg` degrees (Rodrigues).
fn rotate(v: [f64; 3], k: [f64; 3], deg: f64) -> [f64; 3] {
    let (s, c) = deg.rem_euclid(360.0).to_radians().sin_cos();
    let kxv = cross(k, v);
    let kv = dot(k, v);
    [0, 1, 2].map(|i| v[i] * c + kxv[i] * s + k[i] * kv * (1.0 - c))
}

/// Centre and half-diagonal of `bounds` (a unit box when empty), as `Camera::fit_view` takes them.
fn centre_radius(bounds: Aabb) -> ([f64; 3], f64) {
    let b = if bounds.is_empty() {
        Aabb::new(gtubes_math::Vec3::splat(-1.0), gtubes_math::Vec3::ONE)
    } else {
        bounds
    };
    let lo = [b.min.x as f64, b.min.y as f64, b.min.z as f64];
    let hi = [b.max.x as f64, b.max.y as f64, b.max.z as f64];
    let c = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let half = [0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]));
    (c, dot(half, half).sqrt().max(1e-30))
}

/// Mean of the control points' centres, or `None` without points.
fn centroid(tubes: &TubeSet) -> Option<[f64; 3]> {
    if tubes.is_empty() {
        return None;
    }
    let mut s = [0.0f64; 3];
    for p in tubes.points() {
        s = add(s, [p.center.x as f64, p.center.y as f64, p.center.z as f64]);
    }
    Some(scale(s, 1.0 / tubes.len() as f64))
}

/// The up vector for a view along `dir`: `up` unless nearly parallel to it, then z (or y when up
/// is z), as `Camera::fit_view` does.
fn usable_up(dir: [f64; 3], up: [f64; 3]) -> [f64; 3] {
    if dot(unit(dir), unit(up)).abs() > 0.999 {
        if unit(up)[2].abs() > 0.999 {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        }
    } else {
        up
    }
}

/// The pose the camera flags describe for `tubes` with `bounds` (the scene's, radii included).
pub fn pose(a: &CameraArgs, tubes: &TubeSet, bounds: Aabb) -> Result<Pose> {
    if !(a.fovy > 0.0 && a.fovy < 180.0) {
        bail!("--fovy {} is outside (0, 180) degrees", a.fovy);
    }
    if dot(a.camera_up, a.camera_up) == 0.0 {
        bail!("--camera-up must not be the zero vector");
    }
    let (c, radius) = centre_radius(bounds);
    let mut p = match a.camera_pos {
        Some(eye) => Pose {
            eye,
            target: a.camera_target.unwrap_or(c),
            up: a.camera_up,
        },
        None => {
            if a.camera_target.is_some() {
                bail!("--camera-target needs --camera-pos");
            }
            if a.view.iter().all(|&v| v == 0.0) {
                bail!("--view must not be the zero vector");
            }
            let v = unit(a.view);
            let dist = radius / (0.5 * a.fovy.to_radians()).sin();
            let (target, dist) = match a.camera_preset {
                CameraPreset::Far => (c, dist),
                CameraPreset::Near => (centroid(tubes).unwrap_or(c), NEAR_FRACTION * dist),
            };
            Pose {
                eye: add(target, scale(v, dist)),
                target,
                up: usable_up(v, a.camera_up),
            }
        }
    };
    if a.orbit.rem_euclid(360.0) != 0.0 || a.elevation.rem_euclid(360.0) != 0.0 {
        let mut v = sub(p.eye, p.target);
        if dot(v, v) == 0.0 {
            bail!("--orbit/--elevation: the eye is at the target");
        }
        let k = unit(p.up);
        v = rotate(v, k, a.orbit);
        let axis = cross(v, k);
        if dot(axis, axis) == 0.0 {
            bail!("--elevation: the view looks along the up axis; give --camera-up");
        }
        v = rotate(v, unit(axis), a.elevation);
        if dot(unit(v), k).abs() > 0.999_999 {
            bail!(
                "--elevation {}: the view would look along the up axis",
                a.elevation
            );
        }
        p.eye = add(p.target, v);
    }
    Ok(p)
}

/// The camera the flags describe (see the module docs).
pub fn camera(a: &CameraArgs, tubes: &TubeSet, bounds: Aabb) -> Result<Camera> {
    let p = pose(a, tubes, bounds)?;
    let (w, h) = a.size;
    Camera::look_at(p.eye, p.target, p.up, a.fovy, w, h).context("invalid camera")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_about_up() {
        let v = rotate([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 90.0);
        assert!((v[0]).abs() < 1e-12 && (v[2] + 1.0).abs() < 1e-12, "{v:?}");
        assert_eq!(
            rotate([1.0, 2.0, 3.0], [0.0, 1.0, 0.0], 360.0),
            [1.0, 2.0, 3.0]
        );
        // Raising: about view x up, the eye moves towards up.
        let v = [0.0, 0.0, 1.0];
        let e = rotate(v, unit(cross(v, [0.0, 1.0, 0.0])), 30.0);
        assert!(e[1] > 0.49 && e[1] < 0.51, "{e:?}");
    }

    #[test]
    fn far_matches_fit_view() {
        let b = Aabb::new(
            gtubes_math::Vec3::new(-1.0, 0.0, 2.0),
            gtubes_math::Vec3::new(3.0, 1.0, 5.0),
        );
        let (c, r) = centre_radius(b);
        let fit = Camera::fit_view(b, [0.0, 0.0, 1.0], 8, 6, 40.0);
        let d = r / (20.0f64).to_radians().sin();
        assert!((fit.eye[2] - (c[2] + d)).abs() < 1e-9);
    }
}
