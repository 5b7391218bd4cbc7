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

use gtubes_math::Aabb;
use gtubes_render::{Camera, Fit, Pose};
use gtubes_tubes::TubeSet;

use crate::RequestError;

/// Distance of the near preset, as a fraction of the fitted (far) distance.
pub const NEAR_FRACTION: f64 = 0.35;

/// Camera presets of the paper's evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraPreset {
    /// The fitted view: the bounding sphere just fills the field of view.
    #[default]
    Far,
    /// A close view into the densest part: looking at the centroid of the points from
    /// [`NEAR_FRACTION`] of the fitted distance.
    Near,
}

/// The camera as asked for: an explicit pose, or a preset fitted to the bounds, then an orbit
/// and an elevation; resolved against the scene by [`CameraRequest::pose`].
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRequest {
    /// Image size in pixels (each side 1..=65536, checked where it enters).
    pub size: (u32, u32),
    /// Explicit eye position; `None`: the preset.
    pub pos: Option<[f64; 3]>,
    /// Point looked at with `pos` (default: the centre of the bounds).
    pub target: Option<[f64; 3]>,
    /// Up vector.
    pub up: [f64; 3],
    /// Vertical field of view in degrees, in (0, 180).
    pub fovy: f64,
    /// Direction from the centre towards the eye for the presets.
    pub view: [f64; 3],
    /// Preset without `pos`.
    pub preset: CameraPreset,
    /// Degrees about the up axis through the target.
    pub orbit: f64,
    /// Degrees towards the up axis.
    pub elevation: f64,
}

impl Default for CameraRequest {
    /// 1024x768, the fitted far view from +z with y up, fovy 40 (the peers' camera).
    fn default() -> CameraRequest {
        CameraRequest {
            size: (1024, 768),
            pos: None,
            target: None,
            up: [0.0, 1.0, 0.0],
            fovy: 40.0,
            view: [0.0, 0.0, 1.0],
            preset: CameraPreset::Far,
            orbit: 0.0,
            elevation: 0.0,
        }
    }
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

fn bad(msg: String) -> RequestError {
    RequestError::Invalid(msg)
}

impl CameraRequest {
    /// Whether resolving needs the points themselves (the near preset's centroid, an orbit or an
    /// elevation), not only the bounds or nothing.
    pub fn is_posed(&self) -> bool {
        self.preset != CameraPreset::Far || self.orbit != 0.0 || self.elevation != 0.0
    }

    /// The pose for `tubes` with `bounds` (the scene's, radii included; see the module docs).
    pub fn pose(&self, tubes: &TubeSet, bounds: Aabb) -> Result<Pose, RequestError> {
        let a = self;
        if !(a.fovy > 0.0 && a.fovy < 180.0) {
            return Err(bad(format!(
                "--fovy {} is outside (0, 180) degrees",
                a.fovy
            )));
        }
        if dot(a.up, a.up) == 0.0 {
            return Err(bad("--camera-up must not be the zero vector".into()));
        }
        let fit = Fit::new(bounds, a.fovy);
        let mut p = match a.pos {
            Some(eye) => Pose {
                eye,
                target: a.target.unwrap_or(fit.center),
                up: a.up,
            },
            None => {
                if a.target.is_some() {
                    return Err(bad("--camera-target needs --camera-pos".into()));
                }
                if a.view.iter().all(|&v| v == 0.0) {
                    return Err(bad("--view must not be the zero vector".into()));
                }
                match a.preset {
                    CameraPreset::Far => fit.pose(a.view, a.up),
                    CameraPreset::Near => Fit::pose_at(
                        centroid(tubes).unwrap_or(fit.center),
                        NEAR_FRACTION * fit.distance,
                        a.view,
                        a.up,
                    ),
                }
            }
        };
        if a.orbit.rem_euclid(360.0) != 0.0 || a.elevation.rem_euclid(360.0) != 0.0 {
            let mut v = sub(p.eye, p.target);
            if dot(v, v) == 0.0 {
                return Err(bad("--orbit/--elevation: the eye is at the target".into()));
            }
            let k = unit(p.up);
            v = rotate(v, k, a.orbit);
            let axis = cross(v, k);
            if dot(axis, axis) == 0.0 {
                return Err(bad(
                    "--elevation: the view looks along the up axis; give --camera-up".into(),
                ));
            }
            v = rotate(v, unit(axis), a.elevation);
            if dot(unit(v), k).abs() > 0.999_999 {
                return Err(bad(format!(
                    "--elevation {}: the view would look along the up axis",
                    a.elevation
                )));
            }
            p.eye = add(p.target, v);
        }
        Ok(p)
    }

    /// The camera (see the module docs).
    pub fn camera(&self, tubes: &TubeSet, bounds: Aabb) -> Result<Camera, RequestError> {
        let p = self.pose(tubes, bounds)?;
        let (w, h) = self.size;
        Camera::look_at(p.eye, p.target, p.up, self.fovy, w, h).map_err(RequestError::Camera)
    }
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
    fn far_is_fit_view() {
        let b = Aabb::new(
            gtubes_math::Vec3::new(-1.0, 0.0, 2.0),
            gtubes_math::Vec3::new(3.0, 1.0, 5.0),
        );
        let t = gtubes_gen::y_branch();
        for view in [[0.0, 0.0, 1.0], [0.3, 1.0, 0.0], [0.0, -1.0, 0.0]] {
            let req = CameraRequest {
                size: (8, 6),
                view,
                ..CameraRequest::default()
            };
            let ours = req.camera(&t, b).unwrap();
            let fit = Camera::fit_view(b, view, 8, 6, 40.0);
            assert_eq!((ours.eye, ours.basis()), (fit.eye, fit.basis()), "{view:?}");
        }
    }
}
