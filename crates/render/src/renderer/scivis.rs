//! The "scivis" renderer (OSPRay's name): direct light with shadows, ambient occlusion and
//! Blinn–Phong highlights on the per-point colour. One sample per pixel per frame; progressive
//! frames average shadow, AO and pixel-position samples into soft shadows, smooth AO and
//! anti-aliased edges.
//!
//! # What one sample computes
//!
//! For the first hit `p` with normal `n` turned towards the viewer `wo`, colour `c`:
//!
//! `L = Σ_lights V(p, ωl) E_l(ωl) (n·ωl) / pdf(ωl) · (c/π + ks (s + 8)/(8π) (n·h)^s)`
//! ` + c · (1/N) Σ_k V_D(p, ωk) L_sky(ωk)`
//!
//! * The first sum is one sample per non-sky light: the delta direction of a hard directional
//!   or point light (pdf 1), or a uniform direction in the cone of a soft directional or sphere
//!   light, so penumbrae converge over frames. `V` is a shadow ray. The diffuse term is
//!   Lambert's `c/π` (a white surface facing a light of irradiance E is E/π bright); the
//!   specular term is energy-normalised Blinn–Phong with half vector `h = normalize(ωl + wo)`.
//! * The second is ambient occlusion under the sky lights: `N = --ao-samples` cosine-weighted
//!   directions ωk (pdf cos/π, which cancels the cosine and the 1/π of Lambert), each visible
//!   if nothing lies within `D = --ao-distance`. Under a uniform sky of radiance `La` this is
//!   `c · La · AO(p)` with `AO = (1/π) ∫ V_D cos dω`, the fraction of the cosine-weighted
//!   hemisphere that is open: 1 on an open plane, `1 − R³/(x² + R²)^{3/2}` on a plane at
//!   distance x from where a sphere of radius R touches it (tested). With N = 0 the sky is
//!   unoccluded: `c · L_sky(n)`.
//!
//! Misses show the background colour. A surface of an emissive material shows its emission
//! (colour × strength) unlit: the slices through a volume are drawn so.
//!
//! With transparent tubes every exterior surface on the primary ray is shaded this way and the
//! results are composited front to back (`transparency.rs`); shadow and AO rays then carry the
//! transmittance of the transparent tubes they cross instead of a yes/no visibility. Each
//! transparent surface draws its light and AO samples from a generator of its own, seeded by
//! the pixel sample and the bits of its distance `t` ([`Rng::for_surface`]), not from the
//! pixel's generator in front-to-back order: its samples then depend only on what every
//! data-parallel rank knows alike (the pixel, the sample, the surface), never on how many
//! surfaces lie in front of it, in other bricks, and no rank needs another's counts. An opaque
//! surface (which ends the pixel) draws from the pixel's generator as on the opaque path.

use gtubes_math::{Ray, Vec3};
use gtubes_scene::{Hit, Traceable, PACKET};
use std::f32::consts::FRAC_1_PI;

use super::spawn::{spawn, Spawned};
use super::transparency::composite;
use super::{jittered_packet, packet_pixels, primary, PixelSample, Setup};
use crate::sampling::{cosine_hemisphere, Frame, Rng};
use crate::Camera;

/// Blinn–Phong specular weight.
const KS: f32 = 0.1;
/// Blinn–Phong exponent.
const SHININESS: f32 = 24.0;

pub(super) fn sample<S: Traceable>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    x: u32,
    y: u32,
    index: u32,
) -> PixelSample {
    let mut rng = Rng::for_pixel(x, y, index, s.seed);
    let ray = primary(cam, x, y, index, &mut rng);
    let Some(mode) = s.layered else {
        let Some(h) = scene.closest(&ray, 0.0, f32::INFINITY) else {
            return PixelSample::miss(s.background);
        };
        return PixelSample {
            rgb: shade(scene, s, &h, -ray.dir, &mut rng),
            depth: h.t,
            normal: h.normal,
            albedo: Vec3::from(h.color),
            alpha: 1.0,
        };
    };
    // Transparent tubes: every exterior surface is shaded, with shadows and occlusion that
    // themselves pass through transparent tubes, and composited front to back.
    let jitter = || super::transparency::pixel_jitter(x, y, index, s.seed);
    // A transparent surface draws from its own generator, seeded by the pixel sample and its
    // distance `t`, so its samples are the same whatever lies in front of it (a data-parallel
    // rank sees only the surfaces in its brick). An opaque one (at most one shows: it ends the
    // pixel) draws from the pixel's generator in the state the primary ray left it, as on the
    // opaque path, so opaque tubes through this path give the opaque image bit for bit.
    composite(scene, &ray, mode, s, jitter, |h| {
        if h.alpha * s.opacity >= 1.0 {
            shade(scene, s, h, -ray.dir, &mut rng.clone())
        } else {
            let mut own = Rng::for_surface(x, y, index, s.seed, h.t);
            shade(scene, s, h, -ray.dir, &mut own)
        }
    })
}

/// The samples of the pixels `lanes` of a packet (bit `i` for `pixels[i]`) of an opaque scene:
/// the primary rays traced together ([`Traceable::closest_packet`]), then each hit shaded as
/// [`sample`] shades it, with the pixel's own generator in the same state, so the same image
/// (up to the choice between two pieces hit at exactly the same `t`). The shadow and AO rays
/// stay one at a time: traced as packets of the block's `k`-th rays
/// ([`Traceable::occluded_leaving_packet`]) they cost more, not less (docs/benchmarks.md:
/// their origins differ, so the packet walk has no frustum test, and AO directions scatter).
pub(super) fn sample_packet<S: Traceable>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    pixels: &[(u32, u32); PACKET],
    lanes: u32,
    index: u32,
    out: &mut [PixelSample; PACKET],
) {
    let px = packet_pixels(pixels, lanes);
    let mut rngs = px.map(|(x, y)| Rng::for_pixel(x, y, index, s.seed));
    let rays: [Ray; PACKET] = if index == 0 {
        cam.rays(&px.map(|p| p.0), &px.map(|p| p.1))
    } else {
        jittered_packet(cam, &px, &mut rngs)
    };
    let mut hits = [None; PACKET];
    scene.closest_packet(&rays, lanes, 0.0, f32::INFINITY, &mut hits);
    for (i, o) in out.iter_mut().enumerate() {
        if lanes >> i & 1 == 0 {
            continue;
        }
        *o = match &hits[i] {
            None => PixelSample::miss(s.background),
            Some(h) => PixelSample {
                rgb: shade(scene, s, h, -rays[i].dir, &mut rngs[i]),
                depth: h.t,
                normal: h.normal,
                albedo: Vec3::from(h.color),
                alpha: 1.0,
            },
        };
    }
}

/// Light leaving hit `h` towards `wo` (module docs): one sample per light, AO under the sky.
fn shade<S: Traceable>(scene: &S, s: &Setup, h: &Hit, wo: Vec3, rng: &mut Rng) -> Vec3 {
    // Emissive surfaces show their emission, unlit (the slices through a volume are emissive:
    // their grey levels are the data's and do not depend on the lights).
    if let crate::Material::Emissive { strength } = s.material(h.material) {
        return Vec3::from(h.color) * strength;
    }
    let n = if h.normal.dot(wo) < 0.0 {
        -h.normal
    } else {
        h.normal
    };
    // Fraction of light that gets through to `h` along a spawned ray: all or nothing for
    // opaque tubes, the product of `1 - alpha` through transparent ones.
    let visible = |sp: Spawned, dist: f32| match s.layered {
        None => sp.unoccluded(scene, dist) as u32 as f32,
        Some(mode) => sp.transmittance(scene, dist, mode, s.opacity),
    };
    let c = Vec3::from(h.color);
    let spec_norm = KS * (SHININESS + 8.0) / (8.0 * std::f32::consts::PI);
    let mut l = Vec3::ZERO;
    for light in &s.lights {
        if let Some(sky) = light.sky() {
            if s.ao_samples == 0 {
                l += c * sky.radiance(n);
                continue;
            }
            let frame = Frame::new(n);
            let mut open = Vec3::ZERO;
            for _ in 0..s.ao_samples {
                let wi = frame.to_world(cosine_hemisphere(rng.f2()));
                let v = visible(spawn(h, wi), s.ao_distance);
                if v > 0.0 {
                    open += sky.radiance(wi) * v;
                }
            }
            l += c * open / s.ao_samples as f32;
            continue;
        }
        let Some(ls) = light.sample(h.position, n, rng.f2()) else {
            continue;
        };
        let cos = n.dot(ls.wi);
        if cos <= 0.0 {
            continue;
        }
        let v = visible(spawn(h, ls.wi), ls.dist);
        if v <= 0.0 {
            continue;
        }
        let e = ls.li * (cos * v / ls.pdf);
        let hv = (ls.wi + wo).normalize();
        let spec = spec_norm * n.dot(hv).max(0.0).powf(SHININESS);
        l += e * (c * FRAC_1_PI + Vec3::splat(spec));
    }
    l
}
