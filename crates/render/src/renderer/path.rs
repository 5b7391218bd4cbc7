//! Unidirectional path tracer with next-event estimation and multiple importance sampling.
//!
//! # The estimator (pbrt-v4 §13.4)
//!
//! The pixel value is `L = ∫ W_e L_i`, and one sample of it follows a path
//! `x0 (eye) → x1 → x2 → …`, carrying the throughput `β = Π f |cos| / pdf`. At every non-specular
//! vertex two strategies estimate the light that arrives directly:
//!
//! * **light sampling**: each light proposes ωl with pdf `p_l`; the contribution
//!   `β f(ωo, ωl) |cos θl| L_e / p_l` counts if a shadow ray sees the light, weighted by the
//!   power heuristic `w_l = p_l² / (p_l² + p_f²)` (p_f the BSDF's pdf for ωl); delta lights get
//!   `w_l = 1` (BSDF sampling can never find them);
//! * **BSDF sampling**: the next path direction ωf, if it reaches an emitter (a sphere light, or
//!   escapes into the sky or a soft directional light's disc), adds `β L_e w_f` with
//!   `w_f = p_f² / (p_f² + p_l²)`; after a specular bounce, or at the camera, `w_f = 1`.
//!
//! Since `w_l + w_f = 1` for every direction both can produce, the sum is unbiased. Emissive
//! tubes are found by BSDF sampling only (weight 1).
//!
//! **Russian roulette** from the fourth vertex on: the path survives with probability
//! `q = min(1, max_channel(β))` and β is divided by q, so the expectation is unchanged; a path
//! whose throughput stays 1 (a white furnace) is never cut short. `--max-depth` bounds the
//! number of bounces (the only bias, and none while paths end before it).
//!
//! **Glass tubes are solids**: the tube is a union of spheres and stumps, and a ray inside it
//! crosses interior surfaces (joint spheres inside stumps, overlapping pieces) before it reaches
//! the union's boundary. Inside glass, a crossing into a piece (d·n < 0) is interior and skipped;
//! a crossing out of a piece is the real exit unless the next crossing along the ray is also out
//! of a piece (then we were still inside another one). Known limit: an exit from one piece
//! followed by an entry into an overlapping one is taken as the exit.
//!
//! **Materials per hit**: each hit shades with the material of its point's id (one per data
//! file of a scene file), so the state above is the *id* of the glass the path is inside, not a
//! flag. Only crossings of that id's pieces count as interior or exit; a surface of any other
//! id met inside the glass is a real surface (a diffuse tube embedded in glass is shaded, and
//! the path stays inside the glass after it). Known limit: glass of another id inside glass
//! is entered as if from air (no stack of nested media).
//!
//! **Transparent tubes** (`transparency.rs`): the path walks the exterior surfaces of the union
//! and stops at each with probability `α` (stochastic transparency: unbiased for the composite
//! the ray caster computes, with no branching); shadow rays carry the transmittance `Π (1 − α)`
//! of the surfaces they cross. The sweep reports no interior surface, so a glass path inside a
//! transparent tube needs no `glass_exit` bookkeeping there.
//!
//! **A medium** (a volume, `Traceable::has_medium`) is emission–absorption only: every path
//! segment adds the light the volume emits along it (`β C_seg`, the same integral the ray
//! caster composites) and multiplies the throughput by its transmittance; shadow rays carry
//! its transmittance too. Nothing scatters in the volume (no in-scattering, no volume shadows
//! on the volume itself), so the volume lights the tubes only through BSDF-sampled paths that
//! cross it, and is itself unlit. The depth AOV is taken as in the ray caster
//! (`transparency.rs`).
//!
//! Each sample also records the denoiser's AOVs: first-hit normal and albedo (base colour).
//!
//! **Primary rays in packets** (opaque scenes without a medium): the camera rays of a 4 × 4
//! block, or of a 4 × 2 block at up to 8 samples per pass, are traced as one packet walk
//! ([`sample_packets`]), as the ray caster traces them; each pixel then follows its path alone
//! with its own generator in the state the primary ray left it, so the numbers, the order in
//! which they are drawn and the sample are those of [`sample`] (a primary ray that meets two
//! pieces at exactly the same `t` may report the other one). Bounce and shadow rays stay single:
//! their origins and directions scatter (docs/benchmarks.md, scivis' shadow packets).

use gtubes_math::{Ray, Vec3};
use gtubes_scene::{Hit, Traceable, PACKET};

use super::spawn::{epsilon, spawn, Spawned};
use super::{
    jittered_packet, packet_pixels, packet_rays, primary, transparency, PixelSample, Setup,
};
use crate::material::{Bsdf, Material};
use crate::sampling::{power_heuristic, Frame, Rng};
use crate::Camera;

/// Bounces before Russian roulette may end a path.
const RR_START: u32 = 3;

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
    trace(scene, s, ray, None, rng)
}

/// The samples of `K` packets of pixels of an opaque scene without a medium, as [`sample`]
/// computes them: register `r` holds the pixels `pixels[r]` (lanes: byte `r` of `lanes`) at
/// sample `index[r]`. The primary rays are traced as one packet walk
/// ([`Traceable::closest_packets`]: a block's rays, and several samples of them, share their
/// node visits); each pixel then follows its path alone with its own generator, in the state
/// the primary ray left it (the jitter drawn, as in [`primary`]), so it draws the same numbers
/// in the same order and gives the same sample, up to the choice between two pieces hit at
/// exactly the same `t` by a primary ray.
#[inline]
pub(super) fn sample_packets<S: Traceable, const K: usize>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    pixels: &[[(u32, u32); PACKET]; K],
    lanes: u64,
    index: &[u32; K],
    out: &mut [[PixelSample; PACKET]; K],
) {
    debug_assert!(s.layered.is_none() && !scene.has_medium());
    let mut rngs: [[Rng; PACKET]; K] = std::array::from_fn(|r| {
        let m = (lanes >> (PACKET * r)) as u32 & 0xff;
        packet_pixels(&pixels[r], m).map(|(x, y)| Rng::for_pixel(x, y, index[r], s.seed))
    });
    let rays = packet_rays(cam, pixels, lanes, index, |r, px| {
        jittered_packet(cam, px, &mut rngs[r])
    });
    let mut hits = [[None; PACKET]; K];
    scene.closest_packets(&rays, lanes, 0.0, f32::INFINITY, &mut hits);
    for r in 0..K {
        for i in 0..PACKET {
            if lanes >> (PACKET * r + i) & 1 == 0 {
                continue;
            }
            let ray = &rays[r][i];
            out[r][i] = match hits[r][i] {
                // Most primary rays of a fitted view miss: the sky seen directly needs no
                // path state (nor the generator, whose later numbers nobody draws).
                None if s
                    .lights
                    .iter()
                    .all(|li| li.hit_distance(ray, f32::INFINITY).is_none()) =>
                {
                    primary_miss(s, ray.dir)
                }
                h => trace(scene, s, *ray, Some(h), rngs[r][i].clone()),
            };
        }
    }
}

/// What [`trace`] returns for a primary ray along `dir` that meets nothing, no sphere light
/// included: the background where no light is seen along `dir`, else the sum of the lights'
/// escaped radiance in the lights' order (at the camera β = 1 and the MIS weight is 1, so the
/// same sums bit for bit).
#[inline]
fn primary_miss(s: &Setup, dir: Vec3) -> PixelSample {
    let (mut l, mut seen) = (Vec3::ZERO, false);
    for light in &s.lights {
        let le = light.escaped(dir);
        if le != Vec3::ZERO {
            l += le;
            seen = true;
        }
    }
    if !seen {
        l += s.background;
    }
    PixelSample {
        rgb: if l.is_finite() { l } else { Vec3::ZERO },
        ..PixelSample::miss(Vec3::ZERO)
    }
}

/// The path of one pixel sample from its primary ray `ray`, with `rng` in the state the
/// primary ray left it. `first`: the primary ray's closest hit when the caller traced it
/// already (opaque scenes without a medium only).
#[inline]
fn trace<S: Traceable>(
    scene: &S,
    s: &Setup,
    mut ray: Ray,
    mut first: Option<Option<Hit>>,
    mut rng: Rng,
) -> PixelSample {
    let mut out = PixelSample::miss(Vec3::ZERO);
    let (mut beta, mut l) = (Vec3::ONE, Vec3::ZERO);
    let mut spawned: Option<Spawned> = None;
    let (mut specular, mut prev_pdf) = (true, 0.0f32);
    let (mut prev_p, mut prev_n) = (Vec3::ZERO, Vec3::ZERO);
    // Id of the glass solid the path is inside.
    let mut in_glass: Option<u16> = None;
    for depth in 0..=s.max_depth {
        let hit = match s.layered {
            None => {
                let hit = match (first.take(), &spawned) {
                    (Some(h), _) => h,
                    (None, None) => scene.closest(&ray, 0.0, f32::INFINITY),
                    (None, Some(sp)) => sp.closest(scene, f32::INFINITY),
                };
                match in_glass {
                    Some(id) => hit.and_then(|h| glass_exit(scene, &ray, h, id)),
                    None => hit,
                }
            }
            // Transparent tubes: the next surface of the union that the path stops at. The
            // sweep never reports an interior surface, so no glass bookkeeping is needed.
            Some(mode) => {
                let (t_min, outside) = match &spawned {
                    None => (0.0, s.camera_outside),
                    Some(sp) => (sp.sweep_t_min(), false),
                };
                transparency::choose(scene, &ray, t_min, mode, s.opacity, outside, &mut rng)
            }
        };
        // A medium (emission–absorption, no scattering) between the path's origin and the
        // surface it stops at, or the volume's end on a miss: its light is added with the
        // throughput, which it then attenuates.
        if scene.has_medium() {
            let t0 = spawned.as_ref().map_or(0.0, |sp| sp.sweep_t_min());
            let t1 = hit.map_or(f32::INFINITY, |h| h.t);
            let q = transparency::march_query(rng.f32(), beta.max_element().min(1.0), false);
            let m = scene.march(&ray, t0, t1, &q);
            l += beta * Vec3::from(m.color);
            beta *= m.transmittance;
            if depth == 0 && m.t_depth < out.depth {
                out.depth = m.t_depth;
                out.albedo = Vec3::from(m.color) / (1.0 - m.transmittance).max(1e-6);
            }
        }
        let mis = |pdf_light: f32| {
            if specular {
                1.0
            } else {
                power_heuristic(prev_pdf, pdf_light)
            }
        };
        // Sphere lights in front of the surface end the path.
        let t_geo = hit.map_or(f32::INFINITY, |h| h.t);
        let mut lit: Option<(usize, f32)> = None;
        for (i, light) in s.lights.iter().enumerate() {
            if let Some(t) = light.hit_distance(&ray, lit.map_or(t_geo, |(_, t)| t)) {
                lit = Some((i, t));
            }
        }
        if let Some((i, _)) = lit {
            let light = &s.lights[i];
            l += beta * light.emitted() * mis(light.pdf(prev_p, prev_n, ray.dir));
            break;
        }
        let Some(h) = hit else {
            if depth == 0 && !s.lights.iter().any(|li| li.escaped(ray.dir) != Vec3::ZERO) {
                l += beta * s.background;
            }
            for light in &s.lights {
                let le = light.escaped(ray.dir);
                if le != Vec3::ZERO {
                    l += beta * le * mis(light.pdf(prev_p, prev_n, ray.dir));
                }
            }
            break;
        };
        let color = Vec3::from(h.color);
        if depth == 0 && out.depth == f32::INFINITY {
            out.depth = h.t;
            out.normal = h.normal;
            out.albedo = color;
            out.alpha = 1.0;
        }
        let material = s.material(h.material);
        if let Material::Emissive { strength } = material {
            l += beta * color * strength;
            break;
        }
        if depth == s.max_depth {
            break;
        }
        let glass = material == Material::Glass;
        let bsdf = Bsdf { material, color };
        let wo_w = -ray.dir;
        // Opaque lobes are two-sided (shade the side the ray came from); glass needs the
        // outward normal to tell entering from leaving.
        let n = if glass || h.normal.dot(wo_w) >= 0.0 {
            h.normal
        } else {
            -h.normal
        };
        let frame = Frame::new(n);
        let wo = frame.to_local(wo_w);
        if !bsdf.is_specular() {
            for light in &s.lights {
                let Some(ls) = light.sample(h.position, n, rng.f2()) else {
                    continue;
                };
                let (f, pdf_f) = bsdf.eval(wo, frame.to_local(ls.wi));
                if f == Vec3::ZERO {
                    continue;
                }
                let sp = spawn(&h, ls.wi);
                // Light through transparent tubes arrives attenuated by `Π (1 − α)`.
                let v = match s.layered {
                    None => sp.unoccluded(scene, ls.dist) as u32 as f32,
                    Some(mode) => sp.transmittance(scene, ls.dist, mode, s.opacity),
                };
                if v <= 0.0 {
                    continue;
                }
                let w = if ls.delta {
                    1.0
                } else {
                    power_heuristic(ls.pdf, pdf_f)
                };
                l += beta * f * ls.li * (w * v / ls.pdf);
            }
        }
        let Some(bs) = bsdf.sample(wo, rng.f32(), rng.f2()) else {
            break;
        };
        beta *= bs.weight;
        specular = bs.specular;
        prev_pdf = bs.pdf;
        prev_p = h.position;
        prev_n = n;
        let wi = frame.to_world(bs.wi).normalize();
        if glass && (wi.dot(h.normal) < 0.0) != (wo_w.dot(h.normal) < 0.0) {
            in_glass = if in_glass == Some(h.material) {
                None
            } else {
                Some(h.material)
            };
        }
        let sp = spawn(&h, wi);
        ray = sp.ray;
        spawned = Some(sp);
        if depth >= RR_START {
            let q = beta.max_element().min(1.0);
            if q <= 0.0 || rng.f32() >= q {
                break;
            }
            beta /= q;
        }
    }
    out.rgb = if l.is_finite() { l } else { Vec3::ZERO };
    out
}

/// From a hit reached inside the glass of material `id`, the crossing where the ray really
/// leaves that solid, or the first surface of another material on the way.
fn glass_exit<S: Traceable>(scene: &S, ray: &Ray, first: Hit, id: u16) -> Option<Hit> {
    let mut cur = first;
    for _ in 0..64 {
        if cur.material != id {
            return Some(cur);
        }
        let next = scene.closest(ray, cur.t + epsilon(&cur), f32::INFINITY);
        if cur.normal.dot(ray.dir) < 0.0 {
            // Into a piece while inside: an interior surface.
            cur = next?;
            continue;
        }
        match next {
            Some(n) if n.material == id && n.normal.dot(ray.dir) > 0.0 => cur = n,
            _ => return Some(cur),
        }
    }
    Some(cur)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{Light, Sky};
    use crate::{render, RenderSettings, RendererKind};
    use gtubes_scene::Scene;

    /// The packet pass (primary rays of a block, and several samples of it, in one walk)
    /// gives every pixel the sum of the single-ray samples of [`sample`], bit for bit: each
    /// pixel draws the same numbers in the same order. One sample (4 × 4 blocks), three (a
    /// pass of three), eleven (a pass of eight, then three); diffuse, plastic and glass;
    /// an image size that cuts blocks at the edges.
    #[test]
    fn packet_pass_equals_single_rays() {
        let scene = Scene::build(&gtubes_gen::demo_neuron(7));
        let cam = Camera::fit(scene.bounds(), 101, 77, 40.0);
        for (material, spp) in [
            (Material::Diffuse, 1),
            (Material::Diffuse, 11),
            (Material::Plastic { roughness: 0.2 }, 3),
            (Material::Glass, 3),
        ] {
            let settings = RenderSettings {
                renderer: RendererKind::PathTracer,
                materials: vec![material],
                lights: if material == Material::Diffuse && spp == 11 {
                    vec![Light::Sky(Sky::Uniform(Vec3::ONE))]
                } else {
                    Vec::new()
                },
                max_depth: 1000,
                spp,
                seed: 5,
                ..RenderSettings::default()
            };
            let frame = render(&scene, &cam, &settings);
            assert_eq!(frame.samples, spp);
            let setup = Setup::new(&scene, &cam, &settings);
            let (mut hits, mut differ) = (0, 0);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let mut sum = Vec3::ZERO;
                    let mut depth = f32::INFINITY;
                    for index in 0..spp {
                        let s = sample(&scene, &cam, &setup, x, y, index);
                        sum += s.rgb;
                        if index == 0 {
                            depth = s.depth;
                        }
                    }
                    let want = if spp == 1 {
                        sum
                    } else {
                        sum * (1.0 / spp as f32)
                    };
                    let i = (y * cam.width + x) as usize;
                    let got = Vec3::from_slice(&frame.rgb[3 * i..3 * i + 3]);
                    hits += depth.is_finite() as u32;
                    if got != want || frame.depth[i].to_bits() != depth.to_bits() {
                        differ += 1;
                    }
                }
            }
            assert!(
                hits > 50,
                "{material:?}: the fit sees the neuron ({hits} hits)"
            );
            assert_eq!(differ, 0, "{material:?}, {spp} spp: {differ} pixels differ");
        }
    }
}
