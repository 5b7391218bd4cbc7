//! Camera presets of the paper's evaluation, and orbits about them.
//!
//! A view is a pose (eye, target, up) plus a field of view:
//!
//! - `far` (default): the tight fit of `gtubes_render::Fit::tight`: seen from `--view`, the
//!   points' spheres (or, past 65536 points, the boxes of runs of points: `Fit::outline`) fill
//!   the frame in width or height, with a 5% margin on each side, centred; the target is on the
//!   view axis at the depth of the bounds' centre.
//! - `peers`: the fit of the peer programs in `shared/peers` and of the paper's tables. The eye
//!   sits at distance `d = R / sin(fovy / 2)` from the centre of the bounds along `--view`, R the
//!   half-diagonal, so the bounding sphere just fills the vertical field of view (the data then
//!   covers the middle 30-50% of the image). `gtubes bench` uses it unless told otherwise.
//! - `near`: looks at the centroid of the control points (the mean centre, which lies where the
//!   points are densest for a neuron's soma or a bundle's core) from `NEAR_FRACTION · d`.
//!
//! `--view` is a vector or a named view of the RAS+ frame (`value::NAMED_VIEWS`: `axial`,
//! `sagittal`, `coronal` and the six sides); a named view brings its up vector, which a given
//! `--camera-up` replaces.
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
    /// The tight fit: the bounds fill the frame with a 5% margin.
    #[default]
    Far,
    /// The peers' fit: the bounding sphere just fills the vertical field of view.
    Peers,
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
    /// Up vector as given; `None`: the named view's, else y.
    pub up: Option<[f64; 3]>,
    /// Vertical field of view in degrees, in (0, 180).
    pub fovy: f64,
    /// Direction from the centre towards the eye for the presets.
    pub view: [f64; 3],
    /// The up vector of a named `view` (used when `up` is `None`).
    pub view_up: Option<[f64; 3]>,
    /// Preset without `pos`.
    pub preset: CameraPreset,
    /// Degrees about the up axis through the target.
    pub orbit: f64,
    /// Degrees towards the up axis.
    pub elevation: f64,
}

impl Default for CameraRequest {
    /// 1024x768, the tight fitted view from +z with y up, fovy 40.
    fn default() -> CameraRequest {
        CameraRequest {
            size: (1024, 768),
            pos: None,
            target: None,
            up: None,
            fovy: 40.0,
            view: [0.0, 0.0, 1.0],
            view_up: None,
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
pub(crate) fn centroid(tubes: &TubeSet) -> Option<[f64; 3]> {
    centroid_of(tubes.points(), || {})
}

/// [`centroid`] of borrowed points (the same sum in the same order), calling `consumed` after
/// each run of `gtubes_tubes::STATS_RUN` points.
pub(crate) fn centroid_of(
    points: &[gtubes_math::Sphere],
    mut consumed: impl FnMut(),
) -> Option<[f64; 3]> {
    if points.is_empty() {
        return None;
    }
    let mut s = [0.0f64; 3];
    for run in points.chunks(gtubes_tubes::STATS_RUN) {
        for p in run {
            s = add(s, [p.center.x as f64, p.center.y as f64, p.center.z as f64]);
        }
        consumed();
    }
    Some(scale(s, 1.0 / points.len() as f64))
}

fn bad(msg: String) -> RequestError {
    RequestError::Invalid(msg)
}

impl CameraRequest {
    /// The up vector in use: the given one, else the named view's, else y.
    pub fn up(&self) -> [f64; 3] {
        self.up.or(self.view_up).unwrap_or([0.0, 1.0, 0.0])
    }

    /// Sets the view direction (and a named view's up).
    pub fn set_view(&mut self, v: crate::value::ViewDir) {
        self.view = v.dir;
        self.view_up = v.up;
    }

    /// Whether resolving needs the points themselves (the near preset's centroid, an orbit or an
    /// elevation) or a rule the viewer's own fit lacks (`peers`), not only the bounds.
    pub fn is_posed(&self) -> bool {
        self.preset != CameraPreset::Far || self.orbit != 0.0 || self.elevation != 0.0
    }

    /// The pose for `tubes` with `bounds` (the scene's, radii included; see the module docs).
    pub fn pose(&self, tubes: &TubeSet, bounds: Aabb) -> Result<Pose, RequestError> {
        self.pose_with(tubes, bounds, &[])
    }

    /// [`CameraRequest::pose`] with `extra` points in the tight fit's outline beside the tubes'
    /// (the corners of context meshes' boxes: `crate::context`).
    pub fn pose_with(
        &self,
        tubes: &TubeSet,
        bounds: Aabb,
        extra: &[([f64; 3], f64)],
    ) -> Result<Pose, RequestError> {
        self.pose_from(
            bounds,
            || {
                let mut outline = Fit::outline(tubes.points());
                outline.extend_from_slice(extra);
                outline
            },
            || centroid(tubes),
        )
    }

    /// The camera for a `.gtubes` file read in parts through its brick index (data-parallel
    /// MPI): the pose [`CameraRequest::camera_with`] gives for the whole tube set, from the
    /// index alone: the chunk boxes' union (the links' bounds), the outline from the stored
    /// run boxes (or, for a file of at most `OUTLINE_SPHERES` points, its spheres, read whole)
    /// and the stored centroid.
    pub fn camera_from_index(
        &self,
        ix: &gtubes_formats::NativeIndex,
    ) -> Result<Camera, RequestError> {
        let mut failed = None;
        let p = self.pose_from(
            ix.bounds(),
            || match ix.outline_spheres() {
                Ok(Some(s)) => Fit::outline(s),
                Ok(None) => ix
                    .outline_boxes()
                    .iter()
                    .flat_map(|&(lo, hi)| Fit::run_corners(lo, hi))
                    .collect(),
                Err(e) => {
                    failed = Some(e);
                    Vec::new()
                }
            },
            || ix.centroid(),
        )?;
        if let Some(e) = failed {
            return Err(e.into());
        }
        let (w, h) = self.size;
        Camera::look_at(p.eye, p.target, p.up, self.fovy, w, h).map_err(RequestError::Camera)
    }

    /// The camera for a prebuilt scene (`crate::prebuilt`): the same pose as
    /// [`CameraRequest::camera_with`] gives for the tubes, from what the scene file keeps of
    /// them (their bounds, their outline in input order and their centroid).
    pub fn camera_from(
        &self,
        bounds: Aabb,
        outline: &[([f64; 3], f64)],
        centroid: Option<[f64; 3]>,
    ) -> Result<Camera, RequestError> {
        let p = self.pose_from(bounds, || outline.to_vec(), || centroid)?;
        let (w, h) = self.size;
        Camera::look_at(p.eye, p.target, p.up, self.fovy, w, h).map_err(RequestError::Camera)
    }

    /// The pose [`CameraRequest::camera_from`] looks from: for a scene known by its bounds, its
    /// outline and its centroid (a prebuilt scene's, context included), not its tubes.
    pub fn pose_of(
        &self,
        bounds: Aabb,
        outline: &[([f64; 3], f64)],
        centroid: Option<[f64; 3]>,
    ) -> Result<Pose, RequestError> {
        self.pose_from(bounds, || outline.to_vec(), || centroid)
    }

    /// The pose from the tubes' bounds, their outline and their centroid (each computed only
    /// when the preset needs it).
    fn pose_from(
        &self,
        bounds: Aabb,
        outline: impl FnOnce() -> Vec<([f64; 3], f64)>,
        centroid: impl FnOnce() -> Option<[f64; 3]>,
    ) -> Result<Pose, RequestError> {
        let a = self;
        let up = a.up();
        if !(a.fovy > 0.0 && a.fovy < 180.0) {
            return Err(bad(format!(
                "--fovy {} is outside (0, 180) degrees",
                a.fovy
            )));
        }
        if dot(up, up) == 0.0 {
            return Err(bad("--camera-up must not be the zero vector".into()));
        }
        let fit = Fit::new(bounds, a.fovy);
        let mut p = match a.pos {
            Some(eye) => Pose {
                eye,
                target: a.target.unwrap_or(fit.center),
                up,
            },
            None => {
                if a.target.is_some() {
                    return Err(bad("--camera-target needs --camera-pos".into()));
                }
                if a.view.iter().all(|&v| v == 0.0) {
                    return Err(bad("--view must not be the zero vector".into()));
                }
                match a.preset {
                    CameraPreset::Far => {
                        let (w, h) = a.size;
                        let outline = outline();
                        let aspect = w.max(1) as f64 / h.max(1) as f64;
                        Fit::tight(bounds, &outline, a.view, up, a.fovy, aspect)
                    }
                    CameraPreset::Peers => fit.pose(a.view, up),
                    CameraPreset::Near => Fit::pose_at(
                        centroid().unwrap_or(fit.center),
                        NEAR_FRACTION * fit.distance,
                        a.view,
                        up,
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
        self.camera_with(tubes, bounds, &[])
    }

    /// [`CameraRequest::camera`] with `extra` outline points ([`CameraRequest::pose_with`]).
    pub fn camera_with(
        &self,
        tubes: &TubeSet,
        bounds: Aabb,
        extra: &[([f64; 3], f64)],
    ) -> Result<Camera, RequestError> {
        let p = self.pose_with(tubes, bounds, extra)?;
        let (w, h) = self.size;
        Camera::look_at(p.eye, p.target, p.up, self.fovy, w, h).map_err(RequestError::Camera)
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    /// The camera from a `.gtubes` brick index (chunk boxes, stored outline runs or the
    /// spheres, stored centroid) is the camera of the whole tube set, bit for bit, for every
    /// preset, below and above `OUTLINE_SPHERES` points; the index's outline rule is
    /// `Fit::outline`'s.
    #[test]
    fn camera_from_a_brick_index_is_the_whole_sets() {
        assert_eq!(
            gtubes_formats::OUTLINE_SPHERES as usize,
            gtubes_render::OUTLINE_SPHERES
        );
        let dir = std::env::temp_dir().join(format!("gtubes-cam-ix-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Below OUTLINE_SPHERES (outline: the spheres), above but with runs that do not fit
        // the index (the spheres, read whole), and with the runs stored.
        for (n, runs) in [(5_000usize, false), (70_001, false), (250_001, true)] {
            let pts: Vec<gtubes_math::Sphere> = (0..n)
                .map(|i| {
                    let t = i as f32 * 7e-4;
                    gtubes_math::Sphere::new(
                        gtubes_math::Vec3::new(t.cos() * 3.0, (3.0 * t).sin(), t * 0.2),
                        0.01 + (i % 5) as f32 * 1e-3,
                    )
                })
                .collect();
            let parent: Vec<i64> = (0..n as i64)
                .map(|i| if i % 1000 == 0 { -1 } else { i - 1 })
                .collect();
            let set = TubeSet::new(pts, &parent).unwrap();
            let path = dir.join(format!("c{n}.gtubes"));
            gtubes_formats::save(&path, &gtubes_formats::Loaded::from_tubes(set.clone())).unwrap();
            let ix = gtubes_formats::NativeIndex::open(&path).unwrap().unwrap();
            assert_eq!(!ix.outline_boxes().is_empty(), runs, "{n} points");
            // The chunk boxes' union is the links' bounds (checked in the formats tests).
            let bounds = ix.bounds();
            for preset in [CameraPreset::Far, CameraPreset::Peers, CameraPreset::Near] {
                let req = CameraRequest {
                    size: (64, 48),
                    preset,
                    orbit: 30.0,
                    ..CameraRequest::default()
                };
                let whole = req.camera(&set, bounds).unwrap();
                let part = req.camera_from_index(&ix).unwrap();
                assert_eq!(
                    format!("{whole:?}"),
                    format!("{part:?}"),
                    "{n} points, {preset:?}"
                );
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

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
    fn peers_is_fit_view_and_far_is_tighter() {
        let b = Aabb::new(
            gtubes_math::Vec3::new(-1.0, 0.0, 2.0),
            gtubes_math::Vec3::new(3.0, 1.0, 5.0),
        );
        let t = gtubes_gen::y_branch();
        for view in [[0.0, 0.0, 1.0], [0.3, 1.0, 0.0], [0.0, -1.0, 0.0]] {
            let req = CameraRequest {
                size: (8, 6),
                view,
                preset: CameraPreset::Peers,
                ..CameraRequest::default()
            };
            let ours = req.camera(&t, b).unwrap();
            let fit = Camera::fit_view(b, view, 8, 6, 40.0);
            assert_eq!((ours.eye, ours.basis()), (fit.eye, fit.basis()), "{view:?}");
            let far = CameraRequest {
                preset: CameraPreset::Far,
                ..req
            }
            .camera(&t, b)
            .unwrap();
            let [f, _, _] = far.basis();
            assert!(f
                .iter()
                .zip(fit.basis()[0])
                .all(|(a, b)| (a - b).abs() < 1e-12));
        }
    }

    #[test]
    fn named_views_bring_their_up() {
        let b = Aabb::new(
            gtubes_math::Vec3::new(-60.0, -90.0, -40.0),
            gtubes_math::Vec3::new(60.0, 70.0, 80.0),
        );
        let t = gtubes_gen::y_branch();
        let mut req = CameraRequest::default();
        req.set_view(crate::value::parse_view("sagittal").unwrap());
        let c = req.camera(&t, b).unwrap();
        let [f, r, u] = c.basis();
        // From the left: looking along +x, superior up, anterior on the image's left.
        assert!(
            (f[0] - 1.0).abs() < 1e-12 && (u[2] - 1.0).abs() < 1e-12,
            "{f:?} {u:?}"
        );
        assert!((r[1] + 1.0).abs() < 1e-12, "{r:?}");
        // A given up replaces the named view's.
        req.up = Some([0.0, 1.0, 0.0]);
        assert!((req.camera(&t, b).unwrap().basis()[2][1] - 1.0).abs() < 1e-12);
        // Axial: from superior, anterior up, the subject's right on the image's right.
        req.up = None;
        req.set_view(crate::value::parse_view("Axial").unwrap());
        let [f, r, u] = req.camera(&t, b).unwrap().basis();
        assert_eq!((f[2], r[0], u[1]), (-1.0, 1.0, 1.0));
        assert!(crate::value::parse_view("sideways").is_err());
        assert!(crate::value::parse_view("0,0,0").is_err());
    }
}
