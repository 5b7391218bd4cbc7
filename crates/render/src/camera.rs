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

/// Margin of the tight fit ([`Fit::tight`]) on each side of the frame, as a fraction of the
/// image's width and height: the data spans at most 90% of each.
pub const FIT_MARGIN: f64 = 0.05;

/// Most entries of [`Fit::outline`].
pub const OUTLINE_SPHERES: usize = 1 << 16;

impl Fit {
    /// The tight fit: the view from direction `view` (from the data towards the eye) whose frame
    /// just holds `outline` (spheres: centre and radius, from [`Fit::outline`]; empty: the 8
    /// corners of `bounds`) in width and height with [`FIT_MARGIN`] on each side, for an image of
    /// aspect `width / height`. The target is the point on the view axis at the depth of the
    /// bounds' centre (the orbit centre). Empty or zero-sized data get the sphere fit of
    /// [`Fit::new`] (a unit box when empty).
    pub fn tight(
        bounds: Aabb,
        outline: &[([f64; 3], f64)],
        view: [f64; 3],
        up: [f64; 3],
        fovy: f64,
        aspect: f64,
    ) -> Pose {
        let fit = Fit::new(bounds, fovy);
        if bounds.is_empty() {
            return fit.pose(view, up);
        }
        if !outline.is_empty() {
            return Fit::frame_spheres(outline, fit.center, view, up, fovy, aspect, FIT_MARGIN)
                .unwrap_or_else(|| fit.pose(view, up));
        }
        let (lo, hi) = (bounds.min, bounds.max);
        let corners: [([f64; 3], f64); 8] = std::array::from_fn(|i| {
            let pick = |bit: usize, a: f32, b: f32| (if i & bit == 0 { a } else { b }) as f64;
            (
                [
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                ],
                0.0,
            )
        });
        Fit::frame_spheres(&corners, fit.center, view, up, fovy, aspect, FIT_MARGIN)
            .unwrap_or_else(|| fit.pose(view, up))
    }

    /// What the tight fit holds in the frame for these control points: each sphere itself up
    /// to [`OUTLINE_SPHERES`] points; beyond, the 8 corners of the box of each run of
    /// consecutive points (tubes are coherent along their lines, so these boxes hug the data),
    /// at most [`OUTLINE_SPHERES`] / 8 runs. O(n) once; the fit then costs O(outline).
    pub fn outline(points: &[gtubes_math::Sphere]) -> Vec<([f64; 3], f64)> {
        Fit::outline_with(points, || {})
    }

    /// [`Fit::outline`], calling `consumed` after each run of 2^24 points or so read (a
    /// memory-mapped input drops the pages read from the process there).
    pub fn outline_with(
        points: &[gtubes_math::Sphere],
        mut consumed: impl FnMut(),
    ) -> Vec<([f64; 3], f64)> {
        let v = |p: Vec3| [p.x as f64, p.y as f64, p.z as f64];
        if points.len() <= OUTLINE_SPHERES {
            return points
                .iter()
                .map(|p| (v(p.center), p.radius as f64))
                .collect();
        }
        let run = points.len().div_ceil(OUTLINE_SPHERES / 8);
        let mut out = Vec::with_capacity(OUTLINE_SPHERES);
        let every = ((1 << 24) / run).max(1);
        for (k, chunk) in points.chunks(run).enumerate() {
            if k % every == every - 1 {
                consumed();
            }
            let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for p in chunk {
                lo = lo.min(p.center - Vec3::splat(p.radius));
                hi = hi.max(p.center + Vec3::splat(p.radius));
            }
            out.extend(Fit::run_corners(lo, hi));
        }
        consumed();
        out
    }

    /// The outline entries of one run of [`Fit::outline`] whose spheres' box is `lo..hi`: its
    /// 8 corners (radius 0). A `.gtubes` brick index stores the runs' boxes, so a rank that
    /// reads a part rebuilds the whole set's outline from them.
    pub fn run_corners(lo: Vec3, hi: Vec3) -> [([f64; 3], f64); 8] {
        std::array::from_fn(|i| {
            let pick = |bit: usize, a: f32, b: f32| (if i & bit == 0 { a } else { b }) as f64;
            (
                [
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                ],
                0.0,
            )
        })
    }

    /// The closest eye looking along `-view` whose frustum, shrunk by `margin` of the frame on
    /// each side, contains every sphere (centre, radius), centred so that the extreme spheres
    /// touch opposite sides symmetrically; the target is on the view axis at the depth of
    /// `center`. `None` when the spheres have no extent (the eye would sit on them).
    ///
    /// In the camera frame (r, u, f) a point has coordinates (x, y, z) and the eye (ex, ey, ez).
    /// A sphere lies inside the right half-space of the frustum when its centre is at least ρ
    /// from the plane x − ex = t (z − ez), t = tan(fovy/2)·aspect·(1 − 2·margin):
    /// x − t·z + ρ·√(1 + t²) ≤ ex − t·ez; the left plane gives the same with −x. With A and B the
    /// maxima of the two left sides, the closest eye is ez = −(A + B) / 2t, ex = (A − B) / 2, and
    /// likewise for y with t = tan(fovy/2)·(1 − 2·margin); the eye takes the smaller ez (the
    /// other axis then has room to spare, still centred). The half-spaces are convex, so tubes
    /// between spheres inside them are inside too.
    pub fn frame_spheres(
        spheres: &[([f64; 3], f64)],
        center: [f64; 3],
        view: [f64; 3],
        up: [f64; 3],
        fovy: f64,
        aspect: f64,
        margin: f64,
    ) -> Option<Pose> {
        let v = scale(view, 1.0 / norm(view));
        let up = usable_up(v, up);
        let f = scale(v, -1.0);
        let r = cross(f, up);
        let r = scale(r, 1.0 / norm(r));
        let u = cross(r, f);
        let ty = (0.5 * fovy.to_radians()).tan() * (1.0 - 2.0 * margin);
        let tx = ty * aspect;
        let fits = [axis_fit(spheres, r, f, tx), axis_fit(spheres, u, f, ty)];
        let ez = fits[0].0.min(fits[1].0);
        let mut lateral = [fits[0].1, fits[1].1];
        // The axis with room to spare: the half-angle (by bisection; the closest depth grows
        // with it) at which it binds at the same depth, so it is centred too.
        let spare = usize::from(fits[1].0 > fits[0].0);
        let axis = [r, u][spare];
        let (mut lo, mut hi) = (0.0, [tx, ty][spare]);
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            if axis_fit(spheres, axis, f, m).0 < ez {
                lo = m;
            } else {
                hi = m;
            }
        }
        lateral[spare] = axis_fit(spheres, axis, f, hi).1;
        let (ex, ey) = (lateral[0], lateral[1]);
        let eye = [0, 1, 2].map(|k| ex * r[k] + ey * u[k] + ez * f[k]);
        let depth = dot(center, f) - ez;
        let scale_ref = spheres
            .iter()
            .map(|(p, rho)| norm(sub(*p, center)) + rho)
            .fold(0.0, f64::max);
        if depth.is_nan() || depth <= 1e-9 * scale_ref || !eye.iter().all(|e| e.is_finite()) {
            return None;
        }
        Some(Pose {
            eye,
            target: [0, 1, 2].map(|k| eye[k] + depth * f[k]),
            up,
        })
    }
}

/// For one image axis and half-angle tangent `t`: the closest eye depth along `f` and the eye's
/// coordinate along `axis` at which every sphere is inside both planes (see
/// [`Fit::frame_spheres`]).
fn axis_fit(spheres: &[([f64; 3], f64)], axis: [f64; 3], f: [f64; 3], t: f64) -> (f64, f64) {
    let st = (1.0 + t * t).sqrt();
    let (mut a, mut b) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &(p, rho) in spheres {
        let (x, z) = (dot(p, axis), dot(p, f));
        a = a.max(x - t * z + rho * st);
        b = b.max(-x - t * z + rho * st);
    }
    (-(a + b) / (2.0 * t), 0.5 * (a - b))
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
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: [f64; 3],
    /// Point looked at (the orbit centre a printed camera names).
    pub target: [f64; 3],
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
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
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
            target,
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

    /// [`Camera::ray`] of the pixels `(xs[i], ys[i])` at once: the same rays bit for bit
    /// ([`Camera::rays_at`] of the pixels' centres).
    #[inline]
    pub fn rays<const N: usize>(&self, xs: &[u32; N], ys: &[u32; N]) -> [Ray; N] {
        self.rays_at(&xs.map(|x| x as f64 + 0.5), &ys.map(|y| y as f64 + 0.5))
    }

    /// [`Camera::ray_at`] of the film positions `(px[i], py[i])` at once: the same rays bit
    /// for bit (the same `f64` operations lane by lane, which IEEE arithmetic rounds alike at
    /// any vector width), written as loops over arrays so that the square roots and divisions
    /// of several rays run per instruction: two with the SSE2 baseline, four where the CPU has
    /// AVX (detected at run time; no fused multiply-add, so the bits stay those of
    /// [`Camera::ray_at`]).
    #[inline]
    pub fn rays_at<const N: usize>(&self, px: &[f64; N], py: &[f64; N]) -> [Ray; N] {
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above).
            return unsafe { self.rays_at_avx(px, py) };
        }
        self.rays_at_lanes(px, py)
    }

    /// [`Camera::rays_at_lanes`] four lanes per AVX instruction (the compiler keeps the
    /// loops' square roots and divisions scalar): the same operations in the same order, each
    /// IEEE-rounded alike, and the same round-to-nearest conversion to `f32`, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn rays_at_avx<const N: usize>(&self, px: &[f64; N], py: &[f64; N]) -> [Ray; N] {
        use std::arch::x86_64::*;
        if !N.is_multiple_of(4) {
            return self.rays_at_lanes(px, py);
        }
        let set = |v: f64| _mm256_set1_pd(v);
        let (sx, sy) = (set(2.0 / self.width as f64), set(2.0 / self.height as f64));
        let aspect = set(self.width as f64 / self.height as f64);
        let (one, tan) = (set(1.0), set(self.tan_half));
        let (f, r, up) = (self.f.map(set), self.r.map(set), self.up.map(set));
        let mut dir = [[0.0f32; N]; 3];
        for c in (0..N).step_by(4) {
            // SAFETY: `c + 4 <= N` for the loads and the stores (N is a multiple of 4).
            let (x, y) = unsafe {
                (
                    _mm256_loadu_pd(px.as_ptr().add(c)),
                    _mm256_loadu_pd(py.as_ptr().add(c)),
                )
            };
            let ku = _mm256_mul_pd(
                _mm256_mul_pd(_mm256_sub_pd(_mm256_mul_pd(x, sx), one), tan),
                aspect,
            );
            let kv = _mm256_mul_pd(_mm256_sub_pd(one, _mm256_mul_pd(y, sy)), tan);
            let d: [__m256d; 3] = std::array::from_fn(|k| {
                _mm256_add_pd(
                    _mm256_add_pd(f[k], _mm256_mul_pd(ku, r[k])),
                    _mm256_mul_pd(kv, up[k]),
                )
            });
            let sq = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
                _mm256_mul_pd(d[2], d[2]),
            );
            let il = _mm256_div_pd(one, _mm256_sqrt_pd(sq));
            for k in 0..3 {
                let v = _mm256_cvtpd_ps(_mm256_mul_pd(d[k], il));
                // SAFETY: as above.
                unsafe { _mm_storeu_ps(dir[k].as_mut_ptr().add(c), v) };
            }
        }
        let origin = Vec3::new(self.eye[0] as f32, self.eye[1] as f32, self.eye[2] as f32);
        std::array::from_fn(|i| Ray {
            origin,
            dir: Vec3::new(dir[0][i], dir[1][i], dir[2][i]),
        })
    }

    /// The body of [`Camera::rays_at`], lane by lane in the order of [`Camera::ray_at`].
    #[inline(always)]
    pub(crate) fn rays_at_lanes<const N: usize>(&self, px: &[f64; N], py: &[f64; N]) -> [Ray; N] {
        let (sx, sy) = (2.0 / self.width as f64, 2.0 / self.height as f64);
        let aspect = self.width as f64 / self.height as f64;
        let mut d = [[0.0f64; N]; 3];
        for i in 0..N {
            let ku = (px[i] * sx - 1.0) * self.tan_half * aspect;
            let kv = (1.0 - py[i] * sy) * self.tan_half;
            for (k, dk) in d.iter_mut().enumerate() {
                dk[i] = self.f[k] + ku * self.r[k] + kv * self.up[k];
            }
        }
        let mut il = [0.0f64; N];
        for i in 0..N {
            il[i] = 1.0 / (d[0][i] * d[0][i] + d[1][i] * d[1][i] + d[2][i] * d[2][i]).sqrt();
        }
        let mut dir = [[0.0f32; N]; 3];
        for k in 0..3 {
            for i in 0..N {
                dir[k][i] = (d[k][i] * il[i]) as f32;
            }
        }
        let origin = Vec3::new(self.eye[0] as f32, self.eye[1] as f32, self.eye[2] as f32);
        std::array::from_fn(|i| Ray {
            origin,
            dir: Vec3::new(dir[0][i], dir[1][i], dir[2][i]),
        })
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

    /// World-space size of one pixel at `depth` along the view direction:
    /// `2 · depth · tan(fovy/2) / height`.
    pub fn pixel_size_at(&self, depth: f64) -> f64 {
        2.0 * depth * self.tan_half / self.height as f64
    }

    /// The camera as command-line options, for printing a view users can reproduce; the target
    /// is the one looked at (the orbit centre), so a later `--orbit` turns about it.
    pub fn to_args(&self) -> String {
        let t = self.target;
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
    fn rays_at_are_ray_at_bit_for_bit() {
        // An oblique camera, a non-square film and positions all over it, off the centres.
        let c = Camera::look_at(
            [3.1, -2.7, 9.3],
            [0.4, 0.2, -0.7],
            [0.1, 1.0, 0.3],
            37.0,
            97,
            61,
        )
        .unwrap();
        let mut u = 0.123_f64;
        for _ in 0..64 {
            let px: [f64; 8] = std::array::from_fn(|_| {
                u = (u * 7919.0 + 0.3719).fract();
                u * 97.0
            });
            let py: [f64; 8] = std::array::from_fn(|i| (px[i] * 1.618).fract() * 61.0);
            let plain = c.rays_at_lanes(&px, &py);
            for (i, r) in c.rays_at(&px, &py).iter().chain(&plain).enumerate() {
                let one = c.ray_at(px[i % 8], py[i % 8]);
                assert_eq!(
                    r.origin.to_array().map(f32::to_bits),
                    one.origin.to_array().map(f32::to_bits)
                );
                assert_eq!(
                    r.dir.to_array().map(f32::to_bits),
                    one.dir.to_array().map(f32::to_bits)
                );
            }
            let xs = px.map(|x| x as u32);
            let ys = py.map(|y| y as u32);
            for (i, r) in c.rays(&xs, &ys).iter().enumerate() {
                assert_eq!(
                    r.dir.to_array().map(f32::to_bits),
                    c.ray(xs[i], ys[i]).dir.to_array().map(f32::to_bits)
                );
            }
        }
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

    /// Image-plane coordinates (u, v) in [-1, 1] of `p` for camera `c`.
    fn project(c: &Camera, p: [f64; 3]) -> (f64, f64) {
        let [f, r, u] = c.basis();
        let d = sub(p, c.eye);
        let z = dot(d, f);
        let aspect = c.width as f64 / c.height as f64;
        (
            dot(d, r) / (z * c.tan_half * aspect),
            dot(d, u) / (z * c.tan_half),
        )
    }

    #[test]
    fn tight_fit_fills_the_frame_with_the_margin() {
        let b = Aabb::new(Vec3::new(-1.0, -2.0, -3.0), Vec3::new(9.0, 2.0, 1.0));
        for (view, (w, h)) in [
            ([0.0, 0.0, 1.0], (100, 100)),
            ([0.3, 1.0, -0.2], (160, 90)),
            ([-1.0, 0.0, 0.0], (90, 160)),
            ([0.0, 1.0, 0.0], (64, 48)),
        ] {
            let p = Fit::tight(b, &[], view, [0.0, 1.0, 0.0], 40.0, w as f64 / h as f64);
            let c = Camera::look_at(p.eye, p.target, p.up, 40.0, w, h).unwrap();
            let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
            for i in 0..8 {
                let pick = |bit: usize, a: f32, z: f32| (if i & bit == 0 { a } else { z }) as f64;
                let q = [
                    pick(1, b.min.x, b.max.x),
                    pick(2, b.min.y, b.max.y),
                    pick(4, b.min.z, b.max.z),
                ];
                let (x, y) = project(&c, q);
                lo = [lo[0].min(x), lo[1].min(y)];
                hi = [hi[0].max(x), hi[1].max(y)];
            }
            let edge = 1.0 - 2.0 * FIT_MARGIN;
            // Inside the margin, centred, and touching it on one axis.
            for k in 0..2 {
                assert!(
                    hi[k] <= edge + 1e-9 && lo[k] >= -edge - 1e-9,
                    "{view:?} {lo:?} {hi:?}"
                );
                assert!(
                    (hi[k] + lo[k]).abs() < 1e-9,
                    "{view:?} not centred: {lo:?} {hi:?}"
                );
            }
            assert!((hi[0].max(hi[1]) - edge).abs() < 1e-9, "{view:?} {hi:?}");
            // The target is at the depth of the bounds' centre, on the axis.
            let fit = Fit::new(b, 40.0);
            let d = norm(sub(p.target, p.eye));
            let depth = dot(sub(fit.center, p.eye), c.forward());
            assert!((d - depth).abs() < 1e-9, "{d} {depth}");
        }
    }

    #[test]
    fn printed_target_is_the_target() {
        let c = Camera::look_at(
            [1.0, 2.0, 30.0],
            [1.0, 2.0, 3.0],
            [0.0, 1.0, 0.0],
            40.0,
            8,
            8,
        )
        .unwrap();
        assert!(
            c.to_args().contains("--camera-target 1,2,3 "),
            "{}",
            c.to_args()
        );
        let p = Fit::tight(
            Aabb::new(Vec3::ZERO, Vec3::ZERO),
            &[],
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            40.0,
            1.0,
        );
        assert!(Camera::look_at(p.eye, p.target, p.up, 40.0, 8, 8).is_ok());
    }
}
