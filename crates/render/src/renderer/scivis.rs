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
//! transmittance of the transparent tubes they cross instead of a yes/no visibility.

use gtubes_math::{Ray, Vec3};
use gtubes_scene::{Hit, Surface, Traceable, PACKET};
use std::f32::consts::FRAC_1_PI;

use super::spawn::{spawn, Spawned};
use super::transparency::composite;
use super::{primary, PixelSample, Setup};
use crate::light::LightSample;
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
    composite(scene, &ray, mode, s, jitter, |h| {
        shade(scene, s, h, -ray.dir, &mut rng)
    })
}

/// The samples of the pixels `lanes` of a packet (bit `i` for `pixels[i]`) of an opaque scene:
/// the primary rays traced together ([`Traceable::closest_packet`]), then each hit shaded as
/// [`sample`] shades it, with the pixel's own generator in the same state, so the same image
/// (up to the choice between two pieces hit at exactly the same `t`).
pub(super) fn sample_packet<S: Traceable>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    pixels: &[(u32, u32); PACKET],
    lanes: u32,
    index: u32,
    out: &mut [PixelSample; PACKET],
) {
    let first = pixels[lanes.trailing_zeros() as usize % PACKET];
    // Lanes outside the packet get a copy of a pixel in it (never traced).
    let px: [(u32, u32); PACKET] = std::array::from_fn(|i| {
        if lanes >> i & 1 == 1 {
            pixels[i]
        } else {
            first
        }
    });
    let mut rngs = px.map(|(x, y)| Rng::for_pixel(x, y, index, s.seed));
    let rays: [Ray; PACKET] = if index == 0 {
        cam.rays(&px.map(|p| p.0), &px.map(|p| p.1))
    } else {
        std::array::from_fn(|i| primary(cam, px[i].0, px[i].1, index, &mut rngs[i]))
    };
    let mut hits = [None; PACKET];
    scene.closest_packet(&rays, lanes, 0.0, f32::INFINITY, &mut hits);
    let rgb = shade_packet(scene, s, &hits, &rays, lanes, &mut rngs);
    for (i, o) in out.iter_mut().enumerate() {
        if lanes >> i & 1 == 0 {
            continue;
        }
        *o = match &hits[i] {
            None => PixelSample::miss(s.background),
            Some(h) => PixelSample {
                rgb: rgb[i],
                depth: h.t,
                normal: h.normal,
                albedo: Vec3::from(h.color),
                alpha: 1.0,
            },
        };
    }
}

/// Most spawned rays per pixel sample (one per light that is not a sky, plus the AO samples)
/// that [`shade_packet`] traces as packets; with more it shades one pixel at a time.
const MAX_QUERIES: usize = 8;

// TEMPORARY measurement switch (GTUBES_SR_PACKETS: bit 0 shadow packets, bit 1 AO packets).
fn packet_mode() -> u32 {
    static M: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    *M.get_or_init(|| {
        std::env::var("GTUBES_SR_PACKETS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(3)
    })
}

/// [`shade`] of the opaque hits of a packet (`hits[i]` for the lanes of `lanes`, generators in
/// `rngs`), with the spawned rays of each light traced as packets: first every pixel draws its
/// light and AO samples in [`shade`]'s order, then the `k`-th rays of all pixels are traced
/// together ([`Traceable::occluded_leaving_packet`]), then the visible ones are summed in
/// [`shade`]'s order, so the result is [`shade`]'s bit for bit.
fn shade_packet<S: Traceable>(
    scene: &S,
    s: &Setup,
    hits: &[Option<Hit>; PACKET],
    rays: &[Ray; PACKET],
    lanes: u32,
    rngs: &mut [Rng; PACKET],
) -> [Vec3; PACKET] {
    let mut out = [Vec3::ZERO; PACKET];
    let queries: usize = s
        .lights
        .iter()
        .map(|l| match l.sky() {
            Some(_) => s.ao_samples as usize,
            None => 1,
        })
        .sum();
    let emissive = |h: &Hit| matches!(s.material(h.material), crate::Material::Emissive { .. });
    if queries > MAX_QUERIES || s.layered.is_some() {
        for i in 0..PACKET {
            if let (true, Some(h)) = (lanes >> i & 1 == 1, &hits[i]) {
                out[i] = shade(scene, s, h, -rays[i].dir, &mut rngs[i]);
            }
        }
        return out;
    }
    // The spawned rays, `q`-th of each pixel in row `q`, and what each adds when visible.
    let mut spawned: [[Option<Spawned>; PACKET]; MAX_QUERIES] = [[None; PACKET]; MAX_QUERIES];
    let mut sampled: [[Option<(LightSample, f32)>; PACKET]; MAX_QUERIES] =
        [[None; PACKET]; MAX_QUERIES];
    let mut sky_rad = [[Vec3::ZERO; PACKET]; MAX_QUERIES];
    let mut normal = [Vec3::ZERO; PACKET];
    let mut shaded = 0u32;
    for i in 0..PACKET {
        let Some(h) = hits[i].as_ref().filter(|_| lanes >> i & 1 == 1) else {
            continue;
        };
        if emissive(h) {
            out[i] = shade(scene, s, h, -rays[i].dir, &mut rngs[i]);
            continue;
        }
        shaded |= 1 << i;
        let wo = -rays[i].dir;
        let n = if h.normal.dot(wo) < 0.0 {
            -h.normal
        } else {
            h.normal
        };
        normal[i] = n;
        let rng = &mut rngs[i];
        let mut q = 0;
        for light in &s.lights {
            if let Some(sky) = light.sky() {
                if s.ao_samples == 0 {
                    continue;
                }
                let frame = Frame::new(n);
                for _ in 0..s.ao_samples {
                    let wi = frame.to_world(cosine_hemisphere(rng.f2()));
                    spawned[q][i] = Some(spawn(h, wi));
                    sky_rad[q][i] = sky.radiance(wi);
                    q += 1;
                }
                continue;
            }
            if let Some(ls) = light.sample(h.position, n, rng.f2()) {
                let cos = n.dot(ls.wi);
                if cos > 0.0 {
                    spawned[q][i] = Some(spawn(h, ls.wi));
                    sampled[q][i] = Some((ls, cos));
                }
            }
            q += 1;
        }
    }
    // Visibility, row by row: the rays leaving outward as one packet, the others one by one.
    let mut visible = [0u32; MAX_QUERIES];
    let mut q = 0;
    for light in &s.lights {
        let (rows, dist) = match light.sky() {
            Some(_) => (s.ao_samples as usize, s.ao_distance),
            None => (1, f32::NAN),
        };
        let packets = packet_mode() >> (light.sky().is_some() as u32) & 1 == 1;
        for _ in 0..rows {
            let row = &spawned[q];
            let dist_of = |i: usize| match &sampled[q][i] {
                Some((ls, _)) => ls.dist,
                None => dist,
            };
            let mut lone = 0u32;
            let mut pack = 0u32;
            for (i, sp) in row.iter().enumerate() {
                match sp.map(|sp| sp.leaving().is_some()) {
                    Some(true) if packets => pack |= 1 << i,
                    Some(_) => lone |= 1 << i,
                    None => {}
                }
            }
            if pack.count_ones() == 1 {
                lone |= pack;
                pack = 0;
            }
            let mut vis = 0u32;
            if pack != 0 {
                let sec = scene.for_secondary_rays();
                let ray_of = |i: usize| row[i].map_or(rays[i], |sp| sp.ray);
                let prays: [Ray; PACKET] = std::array::from_fn(ray_of);
                let t_max: [f32; PACKET] = std::array::from_fn(dist_of);
                let from: [(u32, Surface); PACKET] = std::array::from_fn(|i| {
                    row[i]
                        .and_then(|sp| sp.leaving())
                        .unwrap_or((u32::MAX, Surface::Sphere))
                });
                vis |= pack & !sec.occluded_leaving_packet(&prays, pack, &t_max, &from);
            }
            let mut m = lone;
            while m != 0 {
                let i = m.trailing_zeros() as usize;
                m &= m - 1;
                if let Some(sp) = &row[i] {
                    vis |= (sp.unoccluded(scene, dist_of(i)) as u32) << i;
                }
            }
            visible[q] = vis;
            q += 1;
        }
    }
    // The sums, in `shade`'s order (a visible ray's visibility is 1.0, which changes no bit).
    let spec_norm = KS * (SHININESS + 8.0) / (8.0 * std::f32::consts::PI);
    for i in 0..PACKET {
        if shaded >> i & 1 == 0 {
            continue;
        }
        let h = hits[i].as_ref().expect("a shaded lane has a hit");
        let (n, wo, c) = (normal[i], -rays[i].dir, Vec3::from(h.color));
        let mut l = Vec3::ZERO;
        let mut q = 0;
        for light in &s.lights {
            if let Some(sky) = light.sky() {
                if s.ao_samples == 0 {
                    l += c * sky.radiance(n);
                    continue;
                }
                let mut open = Vec3::ZERO;
                for _ in 0..s.ao_samples {
                    if visible[q] >> i & 1 == 1 {
                        open += sky_rad[q][i];
                    }
                    q += 1;
                }
                l += c * open / s.ao_samples as f32;
                continue;
            }
            let this = q;
            q += 1;
            let Some((ls, cos)) = sampled[this][i] else {
                continue;
            };
            if visible[this] >> i & 1 == 0 {
                continue;
            }
            let e = ls.li * (cos / ls.pdf);
            let hv = (ls.wi + wo).normalize();
            let spec = spec_norm * n.dot(hv).max(0.0).powf(SHININESS);
            l += e * (c * FRAC_1_PI + Vec3::splat(spec));
        }
        out[i] = l;
    }
    out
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
