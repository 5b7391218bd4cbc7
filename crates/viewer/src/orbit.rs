//! The interactive camera: an orbit around a target point, with pan, dolly (zoom) and fly.
//!
//! The state is the pinhole of `gtubes-render` before it is fixed to an image size: eye, target,
//! a world "up" and the vertical field of view. All of it is f64, like [`Camera`], so a printed
//! camera (`C`) reproduces the view exactly in `gtubes render`.
//!
//! - **Orbit** turns the offset `eye − target` about the world up (yaw) and about the camera's
//!   right axis (pitch). Pitch stops [`POLE_MARGIN`] short of the poles, where `f × up` vanishes
//!   and [`Camera::look_at`] would refuse the camera.
//! - **Pan** moves eye and target together in the image plane, scaled so that the point at the
//!   target's depth follows the cursor: one pixel is `2 d tan(fovy/2) / H` world units.
//! - **Dolly** scales the eye–target distance (the target stays put, so orbiting stays centred).
//! - **Fly** moves eye and target together along the view, right and up axes.

use glam::{DQuat, DVec3};
use gtubes_math::Aabb;
use gtubes_render::{Camera, CameraError};

/// Smallest angle (radians) between the view direction and ±up the orbit allows.
pub const POLE_MARGIN: f64 = 0.02;

/// Orbit speed: radians per pixel of mouse motion.
pub const ORBIT_RAD_PER_PIXEL: f64 = 0.008;

/// An unsized pinhole view (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Eye position.
    pub eye: DVec3,
    /// Point looked at and orbited around; never equal to `eye`.
    pub target: DVec3,
    /// World up, unit length; never parallel to `target − eye`.
    pub up: DVec3,
    /// Vertical field of view in degrees, in (0, 180).
    pub fovy: f64,
}

impl View {
    /// A view from explicit parameters, validated the way [`Camera::look_at`] validates them.
    pub fn new(
        eye: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        fovy: f64,
    ) -> Result<View, CameraError> {
        Camera::look_at(eye, target, up, fovy, 1, 1)?;
        Ok(View {
            eye: DVec3::from(eye),
            target: DVec3::from(target),
            up: DVec3::from(up).normalize(),
            fovy,
        })
    }

    /// The fitted view of `gtubes render` ([`gtubes_render::Fit::tight`], the one fitting rule):
    /// `outline` (`Fit::outline` of the points) fills a frame of aspect `width / height` with a
    /// 5% margin, seen from direction `from` (centre towards the eye), with `up` (another axis
    /// when looking along it).
    pub fn fit(
        bounds: Aabb,
        outline: &[([f64; 3], f64)],
        from: [f64; 3],
        up: [f64; 3],
        fovy: f64,
        aspect: f64,
    ) -> View {
        let p = gtubes_render::Fit::tight(bounds, outline, from, up, fovy, aspect);
        View {
            eye: DVec3::from(p.eye),
            target: DVec3::from(p.target),
            up: DVec3::from(p.up).normalize(),
            fovy,
        }
    }

    /// Distance from the eye to the target.
    pub fn distance(&self) -> f64 {
        (self.target - self.eye).length()
    }

    /// Unit view direction, right and true-up axes (the camera's `f`, `r`, `up'`).
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        let f = (self.target - self.eye).normalize();
        let r = f.cross(self.up).normalize();
        (f, r, r.cross(f))
    }

    /// The camera for an image of `width × height` pixels.
    pub fn camera(&self, width: u32, height: u32) -> Result<Camera, CameraError> {
        Camera::look_at(
            self.eye.to_array(),
            self.target.to_array(),
            self.up.to_array(),
            self.fovy,
            width.max(1),
            height.max(1),
        )
    }

    /// Orbits by a mouse motion of (dx, dy) pixels: dragging right turns the scene right,
    /// dragging down tilts it towards the viewer.
    pub fn orbit(&mut self, dx: f64, dy: f64) {
        let offset = self.eye - self.target;
        let (_, r, _) = self.basis();
        let yaw = DQuat::from_axis_angle(self.up, -dx * ORBIT_RAD_PER_PIXEL);
        // Pitch, clamped: the angle between the offset and up stays in [margin, π − margin].
        let polar = offset.normalize().dot(self.up).clamp(-1.0, 1.0).acos();
        let want = (polar - dy * ORBIT_RAD_PER_PIXEL)
            .clamp(POLE_MARGIN, std::f64::consts::PI - POLE_MARGIN);
        let pitch = DQuat::from_axis_angle(r, want - polar);
        let rotated = yaw * (pitch * offset);
        self.eye = self.target + rotated;
    }

    /// Pans by a mouse motion of (dx, dy) pixels in an image `height` pixels tall: the point at
    /// the target's depth moves with the cursor.
    pub fn pan(&mut self, dx: f64, dy: f64, height: u32) {
        let (_, r, u) = self.basis();
        let per_pixel =
            2.0 * self.distance() * (0.5 * self.fovy.to_radians()).tan() / height.max(1) as f64;
        let shift = (-dx * r + dy * u) * per_pixel;
        self.eye += shift;
        self.target += shift;
    }

    /// Dollies towards the target by `steps` wheel notches (negative: away); each notch is 10%
    /// of the distance. The distance never reaches zero.
    pub fn zoom(&mut self, steps: f64) {
        let d = self.distance();
        let new = (d * 0.9f64.powf(steps)).max(1e-9 * (1.0 + self.target.length()));
        self.eye = self.target + (self.eye - self.target) * (new / d);
    }

    /// Flies by `(forward, right, up)` world units along the camera axes.
    pub fn fly(&mut self, forward: f64, right: f64, up: f64) {
        let (f, r, u) = self.basis();
        let shift = forward * f + right * r + up * u;
        self.eye += shift;
        self.target += shift;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Vec3;

    fn view() -> View {
        View::new([0.0, 0.0, 10.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0).unwrap()
    }

    #[test]
    fn fit_matches_the_renderers_fitted_camera() {
        let b = Aabb::new(Vec3::new(-1.0, -2.0, -3.0), Vec3::new(3.0, 2.0, 1.0));
        let t = gtubes_gen::y_branch();
        let outline = gtubes_render::Fit::outline(t.points());
        let v = View::fit(
            b,
            &outline,
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            40.0,
            64.0 / 48.0,
        );
        let a = v.camera(64, 48).unwrap();
        // `gtubes render`'s default camera for the same bounds.
        let req = gtubes_request::CameraRequest {
            size: (64, 48),
            ..Default::default()
        };
        let c = req.camera(&t, b).unwrap();
        for (x, y) in [(0, 0), (31, 20), (63, 47)] {
            let (ra, rc) = (a.ray(x, y), c.ray(x, y));
            assert_eq!(ra.origin, rc.origin);
            assert!((ra.dir - rc.dir).length() < 1e-6);
        }
    }

    #[test]
    fn orbit_keeps_distance_and_target_and_stops_at_the_pole() {
        let mut v = view();
        v.orbit(100.0, 30.0);
        assert!((v.distance() - 10.0).abs() < 1e-9);
        assert_eq!(v.target, DVec3::ZERO);
        assert!(v.eye.x.abs() > 1.0, "{:?}", v.eye);
        // A huge vertical drag clamps short of the pole: the camera stays valid.
        v.orbit(0.0, -1e6);
        let (f, _, _) = v.basis();
        assert!(f.dot(v.up).abs() < (POLE_MARGIN * 0.99).cos());
        assert!(v.camera(8, 8).is_ok());
        v.orbit(0.0, 1e6);
        assert!(v.camera(8, 8).is_ok());
    }

    #[test]
    fn orbit_right_moves_the_eye_to_the_left() {
        // Dragging right turns the scene to the right, so the eye goes round to −x.
        let mut v = view();
        v.orbit(10.0, 0.0);
        assert!(v.eye.x < 0.0);
    }

    #[test]
    fn pan_moves_the_target_point_with_the_cursor() {
        let mut v = view();
        let h = 100;
        v.pan(10.0, 0.0, h);
        // The old target is now 10 pixels right of the centre: project it.
        let cam = v.camera(h, h).unwrap();
        let world_per_px = 2.0 * 10.0 * 20f64.to_radians().tan() / h as f64;
        assert!((v.target.x + 10.0 * world_per_px).abs() < 1e-9);
        assert!((v.distance() - 10.0).abs() < 1e-9);
        assert!(cam.ray(60, 50).dir.x > 0.0);
    }

    #[test]
    fn zoom_and_fly() {
        let mut v = view();
        v.zoom(1.0);
        assert!((v.distance() - 9.0).abs() < 1e-9);
        v.zoom(-1.0);
        assert!((v.distance() - 10.0).abs() < 1e-9);
        v.zoom(1e4);
        assert!(v.distance() > 0.0 && v.camera(4, 4).is_ok());
        let mut v = view();
        v.fly(2.0, 1.0, -1.0);
        assert!((v.eye - DVec3::new(1.0, -1.0, 8.0)).length() < 1e-12);
        assert!((v.target - DVec3::new(1.0, -1.0, -2.0)).length() < 1e-12);
    }

    #[test]
    fn bad_views_are_refused() {
        assert!(View::new([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0], 40.0).is_err());
        assert!(View::new([0.0, 5.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], 40.0).is_err());
    }
}
