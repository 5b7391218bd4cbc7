//! The pinhole camera, in exactly the convention the project's tests, the peer programs in
//! `shared/peers` and users' scripts rely on:
//! pixel (x, y) with y = 0 the top row; u = (x+0.5)/W·2−1, v = 1−(y+0.5)/H·2;
//! f = normalize(target − pos), r = normalize(f × up), up' = r × f;
//! dir = normalize(f + u·tan(fovy/2)·(W/H)·r + v·tan(fovy/2)·up').
//! Set-up and per-pixel directions are computed in f64, as the peers do, so the f32 rays are
//! bit-comparable with theirs.

use gtubes_math::{Aabb, Ray, Vec3};

/// Why camera parameters are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Position equals target.
    #[error("camera position equals the target: no view direction")]
    NoDirection,
    /// `up` is zero or parallel to the view direction.
    #[error("camera up vector is zero or parallel to the view direction")]
    BadUp,
    /// Field of view outside (0, 180).
    #[error("field of view {0} degrees is outside (0, 180)")]
    BadFov(f64),
    /// Zero image size.
    #[error("image size {0}x{1} is empty")]
    EmptyImage(u32, u32),
    /// A non-finite number.
    #[error("camera parameters contain NaN or infinity")]
    NonFinite,
}

/// Eye, target and up of a view, before an image size makes it a [`Camera`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Eye position.
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Up vector (not parallel to `target - eye` when it comes from [`usable_up`]).
    pub up: [f64; 3],
}

/// The one rule for fitting a view to bounds, used by `gtubes render`, the request crate's
/// camera presets and the viewer: the bounding sphere of the box (centre, half-diagonal R; a unit
/// box when empty) just fills the vertical field of view from distance `R / sin(fovy / 2)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// Centre of the bounds.
    pub center: [f64; 3],
    /// Half-diagonal of the bounds (at least 1e-30).
    pub radius: f64,
    /// Distance from the centre at which the bounding sphere fills the field of view.
    pub distance: f64,
}

impl Fit {
    /// The fit of `bounds` for a vertical field of view of `fovy` degrees.
    pub fn new(bounds: Aabb, fovy: f64) -> Fit {
        let b = if bounds.is_empty() {
            Aabb::new(Vec3::splat(-1.0), Vec3::ONE)
        } else {
            bounds
        };
        let lo = [b.min.x as f64, b.min.y as f64, b.min.z as f64];
        let hi = [b.max.x as f64, b.max.y as f64, b.max.z as f64];
        let center = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let radius = norm([0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]))).max(1e-30);
        let distance = radius / (0.5 * fovy.to_radians()).sin();
        Fit {
            center,
            radius,
            distance,
        }
    }

    /// Looking at `target` from `distance` along `view` (towards the eye), with
    /// [`usable_up`]`(view, up)`.
    pub fn pose_at(target: [f64; 3], distance: f64, view: [f64; 3], up: [f64; 3]) -> Pose {
        let v = scale(view, 1.0 / norm(view));
        Pose {
            eye: [0, 1, 2].map(|k| target[k] + distance * v[k]),
            target,
            up: usable_up(v, up),
        }
    }

    /// The fitted pose: looking at the centre from [`Fit::distance`] along `view`.
    pub fn pose(&self, view: [f64; 3], up: [f64; 3]) -> Pose {
        Fit::pose_at(self.center, self.distance, view, up)
    }
}

/// The up vector for a view along `dir` (either sign): `up` unless it is nearly parallel to
/// `dir`, then z, or y when `up` itself is z. The only place this choice is made.
pub fn usable_up(dir: [f64; 3], up: [f64; 3]) -> [f64; 3] {
    let (d, u) = (scale(dir, 1.0 / norm(dir)), scale(up, 1.0 / norm(up)));
    if (d[0] * u[0] + d[1] * u[1] + d[2] * u[2]).abs() > 0.999 {
        if u[2].abs() > 0.999 {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        }
    } else {
        up
    }
}

/// Pinhole camera for a fixed image size.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// Eye position.
    pub eye: [f64; 3],
    f: [f64; 3],
    r: [f64; 3],
    up: [f64; 3],
    tan_half: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

impl Camera {
    /// Camera at `pos` looking at `target`.
    pub fn look_at(
        pos: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        fovy_deg: f64,
        width: u32,
        height: u32,
    ) -> Result<Camera, CameraError> {
        if pos.iter().chain(&target).chain(&up).any(|v| !v.is_finite()) || !fovy_deg.is_finite() {
            return Err(CameraError::NonFinite);
        }
        if width == 0 || height == 0 {
            return Err(CameraError::EmptyImage(width, height));
        }
        if !(fovy_deg > 0.0 && fovy_deg < 180.0) {
            return Err(CameraError::BadFov(fovy_deg));
        }
        let d = sub(target, pos);
        let len = norm(d);
        if len == 0.0 {
            return Err(CameraError::NoDirection);
        }
        let f = scale(d, 1.0 / len);
        let r = cross(f, up);
        let rl = norm(r);
        if rl <= 1e-12 * norm(up).max(f64::MIN_POSITIVE) || rl == 0.0 {
            return Err(CameraError::BadUp);
        }
        let r = scale(r, 1.0 / rl);
        let up = cross(r, f);
        let tan_half = (0.5 * fovy_deg.to_radians()).tan();
        Ok(Camera {
            eye: pos,
            f,
            r,
            up,
            tan_half,
            width,
            height,
        })
    }

    /// The fitted far view the peers use without camera options: looking down −z at the centre of
    /// the bounds from distance R / sin(fovy/2), R the half-diagonal, so the bounding sphere just
    /// fills the vertical field of view. An empty scene gets a unit box.
    pub fn fit(bounds: Aabb, width: u32, height: u32, fovy_deg: f64) -> Camera {
        Self::fit_view(bounds, [0.0, 0.0, 1.0], width, height, fovy_deg)
    }

    /// Fitted view from direction `view` (from the centre towards the eye): the pose of
    /// [`Fit::pose`] with world up y.
    pub fn fit_view(bounds: Aabb, view: [f64; 3], width: u32, height: u32, fovy: f64) -> Camera {
        let p = Fit::new(bounds, fovy).pose(view, [0.0, 1.0, 0.0]);
        Camera::look_at(p.eye, p.target, p.up, fovy, width.max(1), height.max(1))
            .expect("fitted camera is valid")
    }

    /// Primary ray through the centre of pixel (x, y), y = 0 the top row.
    #[inline]
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        self.ray_at(x as f64 + 0.5, y as f64 + 0.5)
    }

    /// Primary ray through film position (px, py) in pixel units: (0, 0) is the top-left corner
    /// of the image, (x + 0.5, y + 0.5) the centre of pixel (x, y).
    #[inline]
    pub fn ray_at(&self, px: f64, py: f64) -> Ray {
        let u = px * (2.0 / self.width as f64) - 1.0;
        let v = 1.0 - py * (2.0 / self.height as f64);
        let ku = u * self.tan_half * (self.width as f64 / self.height as f64);
        let kv = v * self.tan_half;
        let d = [0, 1, 2].map(|k| self.f[k] + ku * self.r[k] + kv * self.up[k]);
        let il = 1.0 / norm(d);
        Ray {
            origin: Vec3::new(self.eye[0] as f32, self.eye[1] as f32, self.eye[2] as f32),
            dir: Vec3::new((d[0] * il) as f32, (d[1] * il) as f32, (d[2] * il) as f32),
        }
    }

    /// Unit view direction.
    pub fn forward(&self) -> [f64; 3] {
        self.f
    }

    /// The camera frame: forward, right and up, unit and orthogonal.
    pub fn basis(&self) -> [[f64; 3]; 3] {
        [self.f, self.r, self.up]
    }

    /// The camera as command-line options, for printing a view users can reproduce.
    pub fn to_args(&self) -> String {
        let t = [0, 1, 2].map(|k| self.eye[k] + self.f[k]);
        let fovy = 2.0 * self.tan_half.atan().to_degrees();
        format!(
            "--camera-pos {},{},{} --camera-target {},{},{} --camera-up {},{},{} --fovy {}",
            self.eye[0],
            self.eye[1],
            self.eye[2],
            t[0],
            t[1],
            t[2],
            self.up[0],
            self.up[1],
            self.up[2],
            fovy
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convention() {
        let c = Camera::look_at([0.0, 0.0, 5.0], [0.0; 3], [0.0, 1.0, 0.0], 90.0, 2, 2).unwrap();
        // top-left pixel looks up and to the left: u = -0.5, v = +0.5
        let r = c.ray(0, 0);
        let e = Vec3::new(-0.5, 0.5, -1.0).normalize();
        assert!((r.dir - e).length() < 1e-6, "{:?}", r.dir);
        let r = c.ray(1, 1);
        assert!((r.dir - Vec3::new(0.5, -0.5, -1.0).normalize()).length() < 1e-6);
        assert!((c.ray(0, 0).dir.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn errors() {
        let up = [0.0, 1.0, 0.0];
        assert_eq!(
            Camera::look_at([0.0; 3], [0.0; 3], up, 40.0, 8, 8).unwrap_err(),
            CameraError::NoDirection
        );
        assert_eq!(
            Camera::look_at([0.0, 5.0, 0.0], [0.0; 3], up, 40.0, 8, 8).unwrap_err(),
            CameraError::BadUp
        );
        assert_eq!(
            Camera::look_at([0.0, 0.0, 5.0], [0.0; 3], up, 180.0, 8, 8).unwrap_err(),
            CameraError::BadFov(180.0)
        );
        assert!(Camera::look_at([0.0, 0.0, 5.0], [0.0; 3], up, 40.0, 0, 8).is_err());
        assert!(Camera::look_at([f64::NAN, 0.0, 5.0], [0.0; 3], up, 40.0, 8, 8).is_err());
    }

    #[test]
    fn fitted_view_sees_the_whole_bounding_sphere() {
        let b = Aabb::new(Vec3::new(-1.0, -2.0, -3.0), Vec3::new(3.0, 2.0, 1.0));
        let c = Camera::fit(b, 100, 100, 40.0);
        let centre = [1.0, 0.0, -1.0];
        let d = norm(sub(c.eye, centre));
        let radius = norm([2.0, 2.0, 2.0]);
        assert!((d - radius / 20f64.to_radians().sin()).abs() < 1e-9);
        assert!((c.eye[2] - (centre[2] + d)).abs() < 1e-9);
    }
}
