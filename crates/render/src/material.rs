//! Materials of the path tracer: diffuse, metal (GGX), plastic (diffuse base under a dielectric
//! coat), smooth dielectric glass, and emissive. The base colour is the hit's per-point colour.
//!
//! All lobes work in the local shading frame (z = normal), with `wo` towards the viewer and
//! `wi` towards the light. `eval` returns `f(wo, wi) |cos θi|` and the pdf of `sample`;
//! `sample` returns the throughput weight `f |cos θi| / pdf` directly, so a perfectly energy
//! conserving lobe has weight 1 (the white furnace test relies on it).
//!
//! # GGX / Trowbridge–Reitz (pbrt-v4 §9.6; Heitz 2014, 2018)
//!
//! With α = roughness² the microfacet distribution is
//! `D(h) = α² / (π (cos²θh (α² − 1) + 1)²)`, Smith's `Λ(w) = (√(1 + α² tan²θ) − 1) / 2`,
//! masking `G1 = 1 / (1 + Λ(wo))` and height-correlated masking-shadowing
//! `G2 = 1 / (1 + Λ(wo) + Λ(wi))`. Reflection `f = F(wo·h) D G2 / (4 cos θo cos θi)`.
//! Half vectors are drawn from the distribution of *visible* normals
//! `D_wo(h) = G1(wo) max(0, wo·h) D(h) / cos θo` (Heitz 2018: stretch the view to the α = 1
//! configuration, sample the projected hemisphere, unstretch), so `pdf(wi) = D_wo(h) / (4 wo·h)`
//! and the sample weight reduces to `F G2 / G1`, which never exceeds F: the lobe never reflects
//! more than it receives (it loses the energy of multiple scattering between microfacets).
//!
//! # Dielectric Fresnel (exact, unpolarised)
//!
//! For relative index η = ηt/ηi and cos θi: sin²θt = (1 − cos²θi)/η² (≥ 1: total internal
//! reflection), `r∥ = (η cos θi − cos θt)/(η cos θi + cos θt)`,
//! `r⊥ = (cos θi − η cos θt)/(cos θi + η cos θt)`, F = (r∥² + r⊥²)/2. Glass reflects with
//! probability F and refracts otherwise (weights 1 and `tint / η²`: radiance is compressed by η²
//! across the boundary, pbrt-v4 §9.5.2; the tint is √colour per crossing, so one pass through a
//! tube multiplies by the colour).
//!
//! # Plastic
//!
//! A GGX dielectric coat (η = 1.5) over a Lambertian base:
//! `f = F(wo·h) D G2 / (4 cos θo cos θi) + (1 − F(cos θo)) (1 − F(cos θi)) colour / π`.
//! Light enters the base through the coat and leaves through it again, losing the reflected
//! fraction each way, so the sum stays ≤ 1 (tested in the furnace).

use gtubes_math::Vec3;
use std::f32::consts::{FRAC_1_PI, PI};

use crate::light::Rgb;
use crate::sampling::cosine_hemisphere;

/// Index of refraction of glass and of the plastic coat.
pub const IOR: f32 = 1.5;
/// Smallest GGX α: below it the lobe is a mirror to within f32 precision anyway.
const ALPHA_MIN: f32 = 2e-3;

/// A path tracer material: [`crate::RenderSettings::materials`] holds one per material id.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Material {
    /// Lambertian.
    #[default]
    Diffuse,
    /// Conductor: GGX with Schlick's Fresnel, F0 = base colour.
    Metal {
        /// Perceptual roughness in [0, 1] (α = roughness²).
        roughness: f32,
    },
    /// Diffuse base under a GGX dielectric coat.
    Plastic {
        /// Roughness of the coat in [0, 1].
        roughness: f32,
    },
    /// Smooth dielectric (η = 1.5), tinted by the base colour.
    Glass,
    /// Emits `strength × colour` and reflects nothing. (Later: strength from a point attribute.)
    Emissive {
        /// Radiance scale.
        strength: f32,
    },
}

/// A sampled scattering direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Local direction towards the light.
    pub wi: Vec3,
    /// `f |cos θi| / pdf`.
    pub weight: Rgb,
    /// Solid-angle pdf (meaningless when `specular`).
    pub pdf: f32,
    /// Drawn from a delta lobe: no MIS with lights.
    pub specular: bool,
}

/// A material instantiated at a hit: the lobe and its colour.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    /// Which lobe.
    pub material: Material,
    /// Base colour.
    pub color: Rgb,
}

#[inline]
fn alpha(roughness: f32) -> f32 {
    (roughness * roughness).max(ALPHA_MIN)
}

#[inline]
fn ggx_d(h: Vec3, a: f32) -> f32 {
    let a2 = a * a;
    let c2 = h.z * h.z;
    let k = c2 * (a2 - 1.0) + 1.0;
    a2 / (PI * k * k)
}

#[inline]
fn ggx_lambda(w: Vec3, a: f32) -> f32 {
    let c2 = w.z * w.z;
    if c2 <= 0.0 {
        return f32::INFINITY;
    }
    let tan2 = ((1.0 - c2) / c2).max(0.0);
    0.5 * ((1.0 + a * a * tan2).sqrt() - 1.0)
}

/// Visible-normal sample (Heitz 2018) for `wo` in the upper hemisphere.
#[inline]
fn sample_vndf(wo: Vec3, a: f32, u: [f32; 2]) -> Vec3 {
    let vh = Vec3::new(a * wo.x, a * wo.y, wo.z).normalize();
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        Vec3::X
    };
    let t2 = vh.cross(t1);
    let r = u[0].sqrt();
    let phi = 2.0 * PI * u[1];
    let p1 = r * phi.cos();
    let mut p2 = r * phi.sin();
    let s = 0.5 * (1.0 + vh.z);
    p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
    let nh = t1 * p1 + t2 * p2 + vh * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
    Vec3::new(a * nh.x, a * nh.y, nh.z.max(1e-7)).normalize()
}

/// Exact dielectric Fresnel reflectance for cos θi ≥ 0 and relative index `eta` = ηt/ηi.
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_par = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_par * r_par + r_perp * r_perp)
}

#[inline]
fn schlick(f0: Rgb, c: f32) -> Rgb {
    let m = (1.0 - c).clamp(0.0, 1.0);
    let m5 = m * m * m * m * m;
    f0 + (Vec3::ONE - f0) * m5
}

#[inline]
fn reflect(wo: Vec3, h: Vec3) -> Vec3 {
    -wo + h * (2.0 * wo.dot(h))
}

/// Microfacet reflection `(f cos θi, pdf)` with Fresnel `fr(wo·h)`, both directions above.
#[inline]
fn ggx_eval(wo: Vec3, wi: Vec3, a: f32, fr: impl Fn(f32) -> Rgb) -> (Rgb, f32) {
    let h = (wo + wi).normalize();
    let (lo, li) = (ggx_lambda(wo, a), ggx_lambda(wi, a));
    let d = ggx_d(h, a);
    let oh = wo.dot(h).max(1e-7);
    let g2 = 1.0 / (1.0 + lo + li);
    let f = fr(oh) * (d * g2 / (4.0 * wo.z));
    let pdf = d / (1.0 + lo) / (4.0 * wo.z);
    (f, pdf)
}

impl Bsdf {
    /// True for lobes that are delta distributions (no light sampling).
    pub fn is_specular(&self) -> bool {
        matches!(self.material, Material::Glass | Material::Emissive { .. })
    }

    /// `f(wo, wi) |cos θi|` and the pdf of [`Bsdf::sample`] returning `wi`. Opaque lobes
    /// expect `wo.z > 0` (the caller turns the normal towards the viewer).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> (Rgb, f32) {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return (Vec3::ZERO, 0.0);
        }
        match self.material {
            Material::Diffuse => (self.color * (wi.z * FRAC_1_PI), wi.z * FRAC_1_PI),
            Material::Metal { roughness } => {
                let c = self.color;
                ggx_eval(wo, wi, alpha(roughness), |x| schlick(c, x))
            }
            Material::Plastic { roughness } => {
                let (fs, ps) = ggx_eval(wo, wi, alpha(roughness), |x| {
                    Vec3::splat(fresnel_dielectric(x, IOR))
                });
                let fo = fresnel_dielectric(wo.z, IOR);
                let fi = fresnel_dielectric(wi.z, IOR);
                let fd = self.color * ((1.0 - fo) * (1.0 - fi) * wi.z * FRAC_1_PI);
                let p = plastic_spec_prob(fo);
                (fs + fd, p * ps + (1.0 - p) * wi.z * FRAC_1_PI)
            }
            Material::Glass | Material::Emissive { .. } => (Vec3::ZERO, 0.0),
        }
    }

    /// Samples `wi` given `wo`; `uc` picks a lobe, `u` the direction.
    pub fn sample(&self, wo: Vec3, uc: f32, u: [f32; 2]) -> Option<BsdfSample> {
        match self.material {
            Material::Diffuse => {
                if wo.z <= 0.0 {
                    return None;
                }
                let wi = cosine_hemisphere(u);
                (wi.z > 0.0).then_some(BsdfSample {
                    wi,
                    weight: self.color,
                    pdf: wi.z * FRAC_1_PI,
                    specular: false,
                })
            }
            Material::Metal { roughness } => {
                if wo.z <= 0.0 {
                    return None;
                }
                let a = alpha(roughness);
                let h = sample_vndf(wo, a, u);
                let wi = reflect(wo, h);
                if wi.z <= 0.0 {
                    return None;
                }
                let (f, pdf) = ggx_eval(wo, wi, a, |x| schlick(self.color, x));
                (pdf > 0.0).then(|| BsdfSample {
                    wi,
                    weight: f / pdf,
                    pdf,
                    specular: false,
                })
            }
            Material::Plastic { roughness } => {
                if wo.z <= 0.0 {
                    return None;
                }
                let p = plastic_spec_prob(fresnel_dielectric(wo.z, IOR));
                let wi = if uc < p {
                    reflect(wo, sample_vndf(wo, alpha(roughness), u))
                } else {
                    cosine_hemisphere(u)
                };
                if wi.z <= 0.0 {
                    return None;
                }
                let (f, pdf) = self.eval(wo, wi);
                (pdf > 0.0).then(|| BsdfSample {
                    wi,
                    weight: f / pdf,
                    pdf,
                    specular: false,
                })
            }
            Material::Glass => Some(sample_glass(wo, uc, self.color)),
            Material::Emissive { .. } => None,
        }
    }
}

/// Probability of sampling the coat rather than the base.
#[inline]
fn plastic_spec_prob(fo: f32) -> f32 {
    (fo + 0.1).min(0.9)
}

/// Smooth dielectric: `wo.z > 0` is outside (the normal is outward).
fn sample_glass(wo: Vec3, uc: f32, color: Rgb) -> BsdfSample {
    let entering = wo.z > 0.0;
    let eta = if entering { IOR } else { 1.0 / IOR };
    let cos_o = wo.z.abs();
    let f = fresnel_dielectric(cos_o, eta);
    let spec = |wi, weight| BsdfSample {
        wi,
        weight,
        pdf: 1.0,
        specular: true,
    };
    if uc < f {
        return spec(Vec3::new(-wo.x, -wo.y, wo.z), Vec3::ONE);
    }
    // Refraction about the normal on wo's side: wt = −wo/η + (cos θo/η − cos θt) n.
    let n = if entering { Vec3::Z } else { -Vec3::Z };
    let sin2_t = (1.0 - cos_o * cos_o) / (eta * eta);
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let wi = (-wo / eta + n * (cos_o / eta - cos_t)).normalize();
    let tint = Vec3::new(color.x.sqrt(), color.y.sqrt(), color.z.sqrt());
    spec(wi, tint / (eta * eta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    fn albedo(b: &Bsdf, wo: Vec3, n: usize) -> f32 {
        let mut rng = Rng::new(5, 5);
        let mut sum = 0.0f64;
        for _ in 0..n {
            if let Some(s) = b.sample(wo, rng.f32(), rng.f2()) {
                sum += s.weight.x as f64;
            }
        }
        (sum / n as f64) as f32
    }

    #[test]
    fn lobes_conserve_energy_and_agree_with_eval() {
        let white = Vec3::ONE;
        for m in [
            Material::Diffuse,
            Material::Metal { roughness: 0.05 },
            Material::Metal { roughness: 0.5 },
            Material::Metal { roughness: 1.0 },
            Material::Plastic { roughness: 0.1 },
            Material::Plastic { roughness: 0.7 },
        ] {
            let b = Bsdf {
                material: m,
                color: white,
            };
            for cz in [0.95f32, 0.5, 0.1] {
                let wo = Vec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
                let a = albedo(&b, wo, 40_000);
                assert!(a <= 1.01, "{m:?} cos {cz}: albedo {a}");
                assert!(a > 0.3, "{m:?} cos {cz}: albedo {a}");
                // sample weights equal eval / pdf (the MIS code relies on it)
                let mut rng = Rng::new(1, 7);
                for _ in 0..100 {
                    if let Some(s) = b.sample(wo, rng.f32(), rng.f2()) {
                        let (f, pdf) = b.eval(wo, s.wi);
                        assert!((pdf - s.pdf).abs() <= 1e-3 * pdf, "{m:?}");
                        let w = f / pdf;
                        assert!((w - s.weight).abs().max_element() <= 1e-3 * w.max_element());
                    }
                }
            }
        }
        // Diffuse and smooth glass are exactly 1 (every sample's weight, on average).
        let d = Bsdf {
            material: Material::Diffuse,
            color: white,
        };
        assert!((albedo(&d, Vec3::Z, 1000) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn fresnel_limits() {
        assert!((fresnel_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
        assert_eq!(fresnel_dielectric(0.1, 1.0 / 1.5), 1.0); // total internal reflection
        assert!((fresnel_dielectric(0.0, 1.5) - 1.0).abs() < 1e-6);
        // Refraction obeys Snell's law.
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let s = sample_glass(wo, 0.99, Vec3::ONE);
        assert!(s.wi.z < 0.0);
        assert!((s.wi.x.abs() - 0.6 / 1.5).abs() < 1e-5);
    }
}
