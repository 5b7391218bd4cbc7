//! Lights: directional (optionally with an angular radius, for soft shadows), point, sphere,
//! and a sky (uniform or gradient) around the scene.
//!
//! # Units and what each light contributes (pbrt-v4 chapter 12)
//!
//! * **Directional**, travelling along `dir` (the OSPRay/Mitsuba convention: `0,-1,0` shines
//!   down), with irradiance `E` on a surface facing it. With angular radius θmax = 0 it is a
//!   delta light: incident radiance `E` from the single direction `−dir`. With θmax > 0 it is a
//!   disc of uniform radiance `L` filling the cone of half-angle θmax around `−dir`; the
//!   irradiance at normal incidence of such a cone is `∫ L cos θ dω = π L sin²θmax`, so
//!   `L = E / (π sin²θmax)` keeps `E` fixed while the shadows soften. Sampled uniformly in the
//!   cone (pdf `1 / (2π (1 − cos θmax))`).
//! * **Point** at `p` with intensity `I` (per steradian): incident radiance `I / d²` from one
//!   direction (delta).
//! * **Sphere** of centre `c`, radius `r`, uniform radiance `L`. Seen from distance `d` it fills
//!   the cone with `sin θmax = r / d`; sampled uniformly in that cone (pbrt's cone sampling of
//!   spheres: every sample hits the sphere and the pdf is the cone's). Not part of the tube
//!   scene: rays test it analytically.
//! * **Sky**: radiance `L(ω)` from every direction at infinity; `uniform` is constant, `gradient`
//!   blends ground → horizon → zenith along an up axis. Sampled cosine-weighted about the shading
//!   normal (pdf `cos θ / π`), which matches a diffuse surface's cosine and is exact for it under
//!   a uniform sky.

use gtubes_math::{Ray, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

use crate::sampling::{cosine_hemisphere, uniform_cone, uniform_cone_pdf, Frame};

/// Linear RGB.
pub type Rgb = Vec3;

/// Radiance from every direction at infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sky {
    /// The same radiance from every direction.
    Uniform(Rgb),
    /// Ground (below the horizon) → horizon → zenith along `up`.
    Gradient {
        /// Unit up axis.
        up: Vec3,
        /// Radiance straight up.
        zenith: Rgb,
        /// Radiance at the horizon.
        horizon: Rgb,
        /// Radiance below the horizon.
        ground: Rgb,
    },
}

impl Sky {
    /// The default gradient: pale blue zenith, white horizon, grey ground.
    pub fn gradient(up: Vec3, scale: f32) -> Sky {
        Sky::Gradient {
            up: up.normalize(),
            zenith: Vec3::new(0.35, 0.5, 0.8) * scale,
            horizon: Vec3::new(0.9, 0.9, 0.9) * scale,
            ground: Vec3::new(0.25, 0.24, 0.22) * scale,
        }
    }

    /// Radiance arriving from direction `w` (pointing away from the scene).
    #[inline]
    pub fn radiance(&self, w: Vec3) -> Rgb {
        match *self {
            Sky::Uniform(l) => l,
            Sky::Gradient {
                up,
                zenith,
                horizon,
                ground,
            } => {
                let c = w.dot(up);
                if c >= 0.0 {
                    horizon.lerp(zenith, c.sqrt())
                } else {
                    horizon.lerp(ground, (-4.0 * c).min(1.0))
                }
            }
        }
    }
}

/// One light source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Distant light travelling along unit `dir`.
    Directional {
        /// Unit direction of travel.
        dir: Vec3,
        /// Irradiance on a surface facing the light.
        irradiance: Rgb,
        /// Cosine of the angular radius (1 for a hard, delta light).
        cos_max: f32,
    },
    /// Isotropic point light.
    Point {
        /// Position.
        position: Vec3,
        /// Radiant intensity per steradian.
        intensity: Rgb,
    },
    /// Spherical area light (not part of the tube scene).
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius, > 0.
        radius: f32,
        /// Uniform emitted radiance.
        radiance: Rgb,
    },
    /// Environment.
    Sky(Sky),
}

/// A sampled direction towards a light.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the shaded point towards the light.
    pub wi: Vec3,
    /// Incident radiance along `wi` (for delta lights: irradiance at normal incidence).
    pub li: Rgb,
    /// Solid-angle pdf of `wi`; 1 for delta lights.
    pub pdf: f32,
    /// Distance to the light (∞ for distant lights and the sky).
    pub dist: f32,
    /// The light is a delta distribution (BSDF sampling can never hit it).
    pub delta: bool,
}

/// cos θmax of a directional light of angular radius `deg` degrees.
pub fn cos_of_degrees(deg: f32) -> f32 {
    deg.to_radians().cos()
}

impl Light {
    /// Samples a direction towards the light from point `p` with shading normal `n`.
    #[inline]
    pub fn sample(&self, p: Vec3, n: Vec3, u: [f32; 2]) -> Option<LightSample> {
        match *self {
            Light::Directional {
                dir,
                irradiance,
                cos_max,
            } => {
                if cos_max >= 1.0 {
                    return Some(LightSample {
                        wi: -dir,
                        li: irradiance,
                        pdf: 1.0,
                        dist: f32::INFINITY,
                        delta: true,
                    });
                }
                let wi = Frame::new(-dir).to_world(uniform_cone(u, cos_max));
                Some(LightSample {
                    wi,
                    li: cone_radiance(irradiance, cos_max),
                    pdf: uniform_cone_pdf(cos_max),
                    dist: f32::INFINITY,
                    delta: false,
                })
            }
            Light::Point {
                position,
                intensity,
            } => {
                let d = position - p;
                let d2 = d.length_squared();
                if d2 == 0.0 {
                    return None;
                }
                let dist = d2.sqrt();
                Some(LightSample {
                    wi: d / dist,
                    li: intensity / d2,
                    pdf: 1.0,
                    dist,
                    delta: true,
                })
            }
            Light::Sphere {
                center,
                radius,
                radiance,
            } => {
                let d = center - p;
                let dc2 = d.length_squared();
                let sin2 = radius * radius / dc2;
                if sin2 >= 1.0 {
                    return None; // inside the light
                }
                let dc = dc2.sqrt();
                let cos_max = (1.0 - sin2).sqrt();
                let wi = Frame::new(d / dc).to_world(uniform_cone(u, cos_max));
                // Distance to the near side along wi: t = dc cos − √(r² − dc² sin²).
                let c = wi.dot(d) / dc;
                let disc = (radius * radius - dc2 * (1.0 - c * c)).max(0.0);
                let dist = (dc * c - disc.sqrt()).max(0.0);
                Some(LightSample {
                    wi,
                    li: radiance,
                    pdf: cone_pdf_from_sin2(sin2),
                    dist,
                    delta: false,
                })
            }
            Light::Sky(sky) => {
                let wi = Frame::new(n).to_world(cosine_hemisphere(u));
                let pdf = wi.dot(n).max(0.0) * FRAC_1_PI;
                if pdf <= 0.0 {
                    return None;
                }
                Some(LightSample {
                    wi,
                    li: sky.radiance(wi),
                    pdf,
                    dist: f32::INFINITY,
                    delta: false,
                })
            }
        }
    }

    /// Solid-angle pdf with which [`Light::sample`] from (p, n) returns direction `wi`
    /// (0 for delta lights and directions that miss the light).
    #[inline]
    pub fn pdf(&self, p: Vec3, n: Vec3, wi: Vec3) -> f32 {
        match *self {
            Light::Directional { dir, cos_max, .. } => {
                if cos_max < 1.0 && wi.dot(-dir) >= cos_max {
                    uniform_cone_pdf(cos_max)
                } else {
                    0.0
                }
            }
            Light::Point { .. } => 0.0,
            Light::Sphere { center, radius, .. } => {
                let d = center - p;
                let dc2 = d.length_squared();
                let sin2 = radius * radius / dc2;
                if sin2 >= 1.0 {
                    return 0.0;
                }
                let c = wi.dot(d);
                if c > 0.0 && c * c >= dc2 * (1.0 - sin2) {
                    cone_pdf_from_sin2(sin2)
                } else {
                    0.0
                }
            }
            Light::Sky(_) => wi.dot(n).max(0.0) * FRAC_1_PI,
        }
    }

    /// Radiance seen along a ray that escapes the scene in direction `w` (the sky, and discs of
    /// directional lights with an angular radius).
    #[inline]
    pub fn escaped(&self, w: Vec3) -> Rgb {
        match *self {
            Light::Directional {
                dir,
                irradiance,
                cos_max,
            } if cos_max < 1.0 && w.dot(-dir) >= cos_max => cone_radiance(irradiance, cos_max),
            Light::Sky(sky) => sky.radiance(w),
            _ => Vec3::ZERO,
        }
    }

    /// Distance along `ray` to a sphere light's surface, if it is hit before `t_max`.
    #[inline]
    pub fn hit_distance(&self, ray: &Ray, t_max: f32) -> Option<f32> {
        let Light::Sphere { center, radius, .. } = *self else {
            return None;
        };
        // From the point of the ray nearest the centre (no cancellation of large terms).
        let oc = center - ray.origin;
        let tc = oc.dot(ray.dir);
        let h2 = (oc - ray.dir * tc).length_squared();
        let r2 = radius * radius;
        if h2 > r2 {
            return None;
        }
        let half = (r2 - h2).sqrt();
        let t = if tc - half > 0.0 {
            tc - half
        } else {
            tc + half
        };
        (t > 0.0 && t < t_max).then_some(t)
    }

    /// Radiance a sphere light emits (zero for the others).
    pub fn emitted(&self) -> Rgb {
        match *self {
            Light::Sphere { radiance, .. } => radiance,
            _ => Vec3::ZERO,
        }
    }

    /// The sky, if this is one.
    pub fn sky(&self) -> Option<Sky> {
        match *self {
            Light::Sky(s) => Some(s),
            _ => None,
        }
    }
}

/// Radiance of a uniform cone of half-angle acos(cos_max) with irradiance `e` at normal incidence.
#[inline]
fn cone_radiance(e: Rgb, cos_max: f32) -> Rgb {
    let sin2 = (1.0 - cos_max * cos_max).max(1e-12);
    e / (PI * sin2)
}

/// Uniform cone pdf from sin²θmax, with 1 − cos θmax = sin² / (1 + cos) (no cancellation for
/// small, far lights).
#[inline]
fn cone_pdf_from_sin2(sin2: f32) -> f32 {
    let cos_max = (1.0 - sin2).sqrt();
    (1.0 + cos_max) / (2.0 * PI * sin2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    /// Irradiance on a surface facing the light, estimated by sampling, equals E for a soft
    /// directional light; a sphere light of radiance L subtends π L sin²θmax.
    #[test]
    fn sampled_irradiance_matches_the_definitions() {
        let mut rng = Rng::new(3, 3);
        let n = Vec3::Y;
        let soft = Light::Directional {
            dir: -Vec3::Y,
            irradiance: Vec3::splat(2.0),
            cos_max: cos_of_degrees(10.0),
        };
        let sphere = Light::Sphere {
            center: Vec3::new(0.0, 10.0, 0.0),
            radius: 2.0,
            radiance: Vec3::ONE,
        };
        for (light, expect) in [(soft, 2.0), (sphere, PI * 0.04)] {
            let m = 20_000;
            let mut e = 0.0f64;
            for _ in 0..m {
                let s = light.sample(Vec3::ZERO, n, rng.f2()).unwrap();
                assert!((light.pdf(Vec3::ZERO, n, s.wi) - s.pdf).abs() <= 1e-3 * s.pdf);
                e += (s.li.x * s.wi.dot(n) / s.pdf) as f64;
            }
            let e = e / m as f64;
            // A cap about the normal has projected solid angle π sin²θmax: E comes back.
            assert!(
                (e - expect as f64).abs() < 0.01 * expect as f64,
                "{e} vs {expect}"
            );
        }
        let r = Ray::new(Vec3::ZERO, Vec3::Y);
        assert_eq!(sphere.hit_distance(&r, 100.0), Some(8.0));
        assert_eq!(sphere.hit_distance(&r, 5.0), None);
    }
}
