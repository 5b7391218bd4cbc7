//! Renderers and the tile loop they share.
//!
//! The frame is cut into bands of [`TILE`] rows (contiguous memory, so rayon hands each worker
//! disjoint slices with no locking) and each band is walked in TILE × TILE blocks so that
//! neighbouring rays, which visit the same BVH nodes, run back to back.
//!
//! **Progressive refinement.** Every renderer takes one sample per pixel per frame and adds it
//! to a linear f32 accumulation buffer; after `spp` frames (or
//! when `time_limit` has passed at the end of a frame) the buffer divided by the frame count is
//! the image. Sample 0 goes through the pixel centre (so depth and the one-sample image line up
//! with the peers); sample k ≥ 1 through a uniform point of the pixel (a box filter), which
//! anti-aliases edges in every renderer, the ray caster included. With `spp > 1` the depth
//! buffer stays the centre ray's (sample 0's, exact and comparable pixel by pixel), while
//! colour, normal and albedo are the means over all samples.
//!
//! **Determinism.** Every pixel sample draws from its own generator seeded by
//! (pixel, sample index, seed), see [`crate::sampling`], and depends on nothing else, so the
//! image is bit-identical for any thread count.

mod path;
mod raycast;
mod scivis;
pub mod spawn;
pub mod transparency;

use gtubes_math::{Ray, Vec3};
use gtubes_scene::Traceable;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::light::{cos_of_degrees, Light, Sky};
use crate::material::Material;
use crate::sampling::Rng;
use crate::{Camera, Frame};
use gtubes_scene::{SurfaceMode, PACKET};
pub use transparency::Transparency;

/// Side of a square block of pixels traced together.
pub const TILE: u32 = 8;

/// Samples per pixel the opaque ray caster and path tracer trace in one pass over the frame,
/// block by block (`spp > 1`): a block's nodes and links are fetched once for all of them.
const SAMPLES_PER_PASS: u32 = 8;

/// Which renderer to run. An enum, not a trait object: it is matched once per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RendererKind {
    /// Primary rays with eye-light shading.
    #[default]
    Raycast,
    /// Direct light with shadows, ambient occlusion and Blinn–Phong (OSPRay's "scivis").
    Scivis,
    /// Unidirectional path tracer with next-event estimation and MIS.
    PathTracer,
}

/// Settings shared by the renderers.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Which renderer.
    pub renderer: RendererKind,
    /// Background colour (linear RGB) of rays that miss (when no sky is seen).
    pub background: [f32; 3],
    /// Lights; empty means the renderer's defaults ([`default_lights`]).
    pub lights: Vec<Light>,
    /// Path tracer materials, indexed by the points' material ids (one per data file of a scene
    /// file; a single entry when every tube shares one). An id past the end shades as
    /// [`Material::Diffuse`] rather than panicking mid-frame; [`RenderSettings::check`] turns
    /// that case into an error before rendering.
    pub materials: Vec<Material>,
    /// Frames (samples per pixel) to accumulate, for every renderer (the ray caster's frames
    /// anti-alias: sample 0 through the pixel centre, the others jittered).
    pub spp: u32,
    /// Stop after the first whole frame that ends past this many seconds.
    pub time_limit: Option<f64>,
    /// Seed of the per-pixel generators.
    pub seed: u64,
    /// Most bounces of a path.
    pub max_depth: u32,
    /// Ambient-occlusion rays per pixel sample (scivis); 0 turns occlusion off.
    pub ao_samples: u32,
    /// Ambient-occlusion ray length; `None`: a tenth of the scene diagonal.
    pub ao_distance: Option<f32>,
    /// How opacity is rendered ([`Transparency`]).
    pub transparency: Transparency,
    /// Opacity of every tube in `[0, 1]`, multiplied into the per-point opacity (1: as the data
    /// says). [`RenderSettings::check`] refuses other values.
    pub opacity: f32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            renderer: RendererKind::Raycast,
            background: [0.0, 0.0, 0.0],
            lights: Vec::new(),
            materials: vec![Material::Diffuse],
            spp: 1,
            time_limit: None,
            seed: 0,
            max_depth: 16,
            ao_samples: 1,
            ao_distance: None,
            transparency: Transparency::Auto,
            opacity: 1.0,
        }
    }
}

impl RenderSettings {
    /// Fails when a point of `scene` names a material this list does not have (only the path
    /// tracer reads materials, so the other renderers accept any list), or when these settings
    /// composite through surfaces that `scene` cannot list ([`Traceable::surfaces_supported`]),
    /// or when [`RenderSettings::opacity`] is not in `[0, 1]` (checked here once; the renderers
    /// rely on it). Rendering without this check shades unknown ids diffuse and such a scene
    /// opaque.
    pub fn check<S: Traceable>(&self, scene: &S) -> Result<(), SetupError> {
        let needed = scene.material_count();
        if self.renderer == RendererKind::PathTracer
            && (self.materials.len() as u64) < needed as u64
        {
            return Err(SetupError::Material(MaterialError {
                id: needed - 1,
                count: self.materials.len(),
            }));
        }
        if !(0.0..=1.0).contains(&self.opacity) {
            return Err(SetupError::Opacity(self.opacity));
        }
        if !scene.surfaces_supported() {
            if let Some(mode) = self.transparency.resolve(scene, self.opacity) {
                return Err(SetupError::NoSurfaces(mode));
            }
        }
        if scene.has_medium() && self.transparency.resolve(scene, self.opacity).is_none() {
            return Err(SetupError::OpaqueMedium);
        }
        Ok(())
    }
}

/// Why [`RenderSettings::check`] refuses a scene.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SetupError {
    /// A material id with no entry in the list.
    #[error(transparent)]
    Material(#[from] MaterialError),
    /// Transparency needs the surfaces along each ray and this scene cannot list them.
    #[error("this scene is opaque only: it cannot list surfaces along a ray for transparency ({0:?}); render it with opacity 1 and --transparency auto or off")]
    NoSurfaces(SurfaceMode),
    /// A volume is shown but the transparency mode draws surfaces only (`Transparency::Off`).
    #[error("a volume is composited through the surface sweep: --transparency off cannot show it (use auto, exact or csg, or hide the volume)")]
    OpaqueMedium,
    /// The render-wide opacity is not a number in `[0, 1]`.
    #[error("opacity {0} is not in [0, 1]")]
    Opacity(f32),
}

/// A point's material id with no entry in [`RenderSettings::materials`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("material id {id} is used by the scene but only {count} materials are given")]
pub struct MaterialError {
    /// The largest id the scene uses.
    pub id: u32,
    /// Length of the material list.
    pub count: usize,
}

/// The lights a renderer uses when none are given: a key light from the camera's upper left
/// (travelling from above-left-behind the eye into the scene) plus ambient light. Scivis: a hard
/// key light of irradiance 2.5 and a uniform ambient sky of 0.2 (a white surface facing the key
/// light reaches 0.8 + 0.2, the ray caster's weights). Path tracer: a key light of irradiance
/// 3 with a 1° angular radius (soft shadow edges) and a gradient sky about the camera's up.
pub fn default_lights(kind: RendererKind, cam: &Camera) -> Vec<Light> {
    let [f, r, u] = cam
        .basis()
        .map(|v| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32));
    let to_light = (-f * 0.8 + u * 0.7 - r * 0.5).normalize();
    match kind {
        RendererKind::Raycast => Vec::new(),
        RendererKind::Scivis => vec![
            Light::Directional {
                dir: -to_light,
                irradiance: Vec3::splat(2.5),
                cos_max: 1.0,
            },
            Light::Sky(Sky::Uniform(Vec3::splat(0.2))),
        ],
        RendererKind::PathTracer => vec![
            Light::Directional {
                dir: -to_light,
                irradiance: Vec3::splat(3.0),
                cos_max: cos_of_degrees(1.0),
            },
            Light::Sky(Sky::gradient(u, 0.6)),
        ],
    }
}

/// One pixel sample: radiance and the AOVs of the first hit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PixelSample {
    pub rgb: Vec3,
    pub depth: f32,
    pub normal: Vec3,
    pub albedo: Vec3,
    /// Coverage, 1 − the transmittance left behind the surfaces ([`Frame::alpha`]).
    pub alpha: f32,
}

impl PixelSample {
    pub fn miss(background: Vec3) -> PixelSample {
        PixelSample {
            rgb: background,
            depth: f32::INFINITY,
            normal: Vec3::ZERO,
            albedo: Vec3::ZERO,
            alpha: 0.0,
        }
    }
}

/// Settings resolved against the scene and camera once per render.
pub(crate) struct Setup {
    pub lights: Vec<Light>,
    pub background: Vec3,
    pub materials: Vec<Material>,
    pub seed: u64,
    pub max_depth: u32,
    pub ao_samples: u32,
    pub ao_distance: f32,
    /// `Some` when surfaces are composited through ([`Transparency::resolve`]).
    pub layered: Option<SurfaceMode>,
    pub opacity: f32,
    /// The camera is outside every tube, so primary rays may probe (`transparency::layers`).
    pub camera_outside: bool,
}

impl Setup {
    /// The material of a hit's id (see [`RenderSettings::materials`] for ids past the end).
    #[inline]
    pub fn material(&self, id: u16) -> Material {
        self.materials.get(id as usize).copied().unwrap_or_default()
    }

    fn new<S: Traceable>(scene: &S, cam: &Camera, s: &RenderSettings) -> Setup {
        let lights = if s.lights.is_empty() {
            default_lights(s.renderer, cam)
        } else {
            s.lights.clone()
        };
        let diag = scene.bounds().extent().length();
        let diag = if diag.is_finite() && diag > 0.0 {
            diag
        } else {
            1.0
        };
        let layered = if scene.surfaces_supported() {
            s.transparency.resolve(scene, s.opacity)
        } else {
            None
        };
        Setup {
            lights,
            background: Vec3::from(s.background),
            materials: s.materials.clone(),
            seed: s.seed,
            max_depth: s.max_depth,
            ao_samples: s.ao_samples,
            ao_distance: s.ao_distance.unwrap_or(0.1 * diag),
            layered,
            opacity: s.opacity,
            // Read only on the layered paths; a scene without surfaces is rendered opaque.
            camera_outside: layered.is_none() || !transparency::inside(scene, cam.ray(0, 0).origin),
        }
    }
}

/// The primary ray of sample `index` of pixel (x, y): the centre for sample 0, a uniform point
/// of the pixel after that.
#[inline]
pub(crate) fn primary(cam: &Camera, x: u32, y: u32, index: u32, rng: &mut Rng) -> Ray {
    if index == 0 {
        cam.ray(x, y)
    } else {
        let [a, b] = rng.f2();
        cam.ray_at(x as f64 + a as f64, y as f64 + b as f64)
    }
}

/// The pixels of a packet's lanes, each lane outside `lanes` given a copy of a pixel in it
/// (traced along but never used).
#[inline]
pub(crate) fn packet_pixels(pixels: &[(u32, u32); PACKET], lanes: u32) -> [(u32, u32); PACKET] {
    let first = pixels[lanes.trailing_zeros() as usize % PACKET];
    std::array::from_fn(|i| {
        if lanes >> i & 1 == 1 {
            pixels[i]
        } else {
            first
        }
    })
}

/// [`primary`] of a packet's pixels `px` at sample `index > 0`: the film positions drawn from
/// each pixel's generator, the rays made together ([`Camera::rays_at`], the same rays bit for
/// bit).
#[inline]
pub(crate) fn jittered_packet(
    cam: &Camera,
    px: &[(u32, u32); PACKET],
    rngs: &mut [Rng; PACKET],
) -> [Ray; PACKET] {
    let jitter: [[f32; 2]; PACKET] = std::array::from_fn(|i| rngs[i].f2());
    cam.rays_at(
        &std::array::from_fn(|i| px[i].0 as f64 + jitter[i][0] as f64),
        &std::array::from_fn(|i| px[i].1 as f64 + jitter[i][1] as f64),
    )
}

/// The primary rays of `K` packets of pixels (register `r`: the pixels `pixels[r]`, lanes byte
/// `r` of `lanes`, at sample `index[r]`), as the packet renderers trace them: the centre rays
/// ([`Camera::rays`]) at sample 0, `jittered(r, px)` (a [`jittered_packet`] with the caller's
/// generators) after that; a register with no lanes gets placeholder rays that are never traced.
#[inline(always)]
pub(crate) fn packet_rays<const K: usize>(
    cam: &Camera,
    pixels: &[[(u32, u32); PACKET]; K],
    lanes: u64,
    index: &[u32; K],
    mut jittered: impl FnMut(usize, &[(u32, u32); PACKET]) -> [Ray; PACKET],
) -> [[Ray; PACKET]; K] {
    std::array::from_fn(|r| {
        let m = (lanes >> (PACKET * r)) as u32 & 0xff;
        if m == 0 {
            return [Ray::new(Vec3::ZERO, Vec3::Z); PACKET];
        }
        let px = packet_pixels(&pixels[r], m);
        if index[r] == 0 {
            cam.rays(&px.map(|p| p.0), &px.map(|p| p.1))
        } else {
            jittered(r, &px)
        }
    })
}

/// Renders on the current rayon pool: `spp` accumulated frames (or fewer, with `time_limit`).
pub fn render<S: Traceable>(scene: &S, cam: &Camera, settings: &RenderSettings) -> Frame {
    render_progressive(scene, cam, settings, |_, _| {})
}

/// [`render`], calling `on_frame(done, planned)` after each accumulated frame.
pub fn render_progressive<S: Traceable>(
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    on_frame: impl FnMut(u32, u32),
) -> Frame {
    let mut buffers = Buffers::default();
    render_into(scene, cam, settings, &mut buffers, on_frame);
    buffers.frame
}

/// The `--surface-count` AOV: for each pixel's centre ray, the number of exterior surfaces of
/// the union it crosses (entries plus exits; 0 for a miss), row-major from the top row. Counts
/// every surface, with no early termination.
pub fn surface_counts<S: Traceable>(scene: &S, cam: &Camera, mode: SurfaceMode) -> Vec<f32> {
    let w = cam.width as usize;
    let mut out = vec![0f32; w * cam.height as usize];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, v) in row.iter_mut().enumerate() {
            *v = transparency::count(scene, &cam.ray(x as u32, y as u32), mode) as f32;
        }
    });
    out
}

/// Reusable frame and accumulation memory. A 1024² frame holds 80 MB of buffers; allocating
/// them afresh every frame costs more in page faults than tracing an empty scene, so loops that
/// render many frames (bench, viewer) keep one `Buffers` and call [`render_into`].
///
/// A render of one sample per pixel writes its samples straight into the frame (no
/// accumulation buffer, no final pass over it); a render of several adds them up in the
/// accumulation buffer and divides once at the end.
#[derive(Default)]
pub struct Buffers {
    acc: Vec<Accum>,
    frame: Frame,
    aovs: Aovs,
}

/// Which of a [`Frame`]'s buffers a render fills besides the colour (`rgb` and `samples` are
/// always filled); the others are left empty. A front end asks for what it writes out: every
/// buffer stored is a stream of stores per pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Aovs {
    /// [`Frame::depth`].
    pub depth: bool,
    /// [`Frame::normal`].
    pub normal: bool,
    /// [`Frame::albedo`].
    pub albedo: bool,
    /// [`Frame::alpha`].
    pub alpha: bool,
}

impl Aovs {
    /// Every buffer of the frame.
    pub const ALL: Aovs = Aovs {
        depth: true,
        normal: true,
        albedo: true,
        alpha: true,
    };
    /// The colour alone.
    pub const NONE: Aovs = Aovs {
        depth: false,
        normal: false,
        albedo: false,
        alpha: false,
    };
    /// The colour and the depth (what the peers' harnesses write).
    pub const DEPTH: Aovs = Aovs {
        depth: true,
        ..Aovs::NONE
    };
}

impl Default for Aovs {
    fn default() -> Self {
        Aovs::ALL
    }
}

impl Buffers {
    /// Bytes a render of `width` × `height` allocates (the accumulation buffer and the
    /// [`Frame`]'s colour, depth, normal, albedo and alpha), so a front end can refuse a size that does
    /// not fit in memory before allocating. Saturates instead of overflowing.
    pub fn bytes_for(width: u32, height: u32) -> u64 {
        let per_pixel = std::mem::size_of::<Accum>() as u64 + 11 * 4;
        (width as u64 * height as u64).saturating_mul(per_pixel)
    }

    /// Buffers whose frames hold the buffers of `aovs` and the colour; the others are left
    /// empty. The values filled are those of a full frame, bit for bit.
    pub fn with_aovs(aovs: Aovs) -> Buffers {
        Buffers {
            aovs,
            ..Buffers::default()
        }
    }

    /// Buffers whose frames hold the colour only: `rgb` and `samples` are filled, `depth`,
    /// `normal`, `albedo` and `alpha` are left empty. For a display loop (the viewer) that
    /// shows the colour and nothing else. The colour is the same as a full frame's, bit for bit.
    pub fn colour_only() -> Buffers {
        Buffers::with_aovs(Aovs::NONE)
    }

    /// The last frame rendered into these buffers.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// The last frame rendered into these buffers, to be completed in place (the bands of
    /// [`render_bands`] that other processes rendered).
    pub fn frame_mut(&mut self) -> &mut Frame {
        &mut self.frame
    }

    /// The last frame rendered into these buffers, kept without a copy.
    pub fn into_frame(self) -> Frame {
        self.frame
    }
}

/// [`render_progressive`] into reused buffers; returns the finished frame.
pub fn render_into<'b, S: Traceable>(
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    buffers: &'b mut Buffers,
    on_frame: impl FnMut(u32, u32),
) -> &'b Frame {
    let never = AtomicBool::new(false);
    render_cancellable(scene, cam, settings, buffers, on_frame, &never)
        .expect("a render that is never cancelled finishes")
}

/// [`render_into`] that stops soon after `cancel` becomes true (checked before each band of
/// [`TILE`] rows, so within one band's time per worker), for front ends that interrupt a long
/// render (the Python binding's Ctrl+C). Returns `None` when cancelled: the buffers then hold
/// a partial frame and the last finished frame is lost.
pub fn render_cancellable<'b, S: Traceable>(
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    buffers: &'b mut Buffers,
    on_frame: impl FnMut(u32, u32),
    cancel: &AtomicBool,
) -> Option<&'b Frame> {
    render_filtered(scene, cam, settings, buffers, on_frame, cancel, &|_| true)
}

/// [`render_into`] of the bands of [`TILE`] rows whose index `band` (rows `TILE * band ..`)
/// passes `keep`: the others are not traced and hold stale values in the returned frame. Every
/// pixel is a function of its position, the sample index and the seed only, so the bands of
/// several such renders (an image-parallel render over processes) put together are the full
/// render bit for bit. Refuses nothing: a `time_limit` makes each render stop on its own clock.
pub fn render_bands<'b, S: Traceable>(
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    buffers: &'b mut Buffers,
    keep: &(dyn Fn(u32) -> bool + Sync),
) -> &'b Frame {
    let never = AtomicBool::new(false);
    render_filtered(scene, cam, settings, buffers, |_, _| {}, &never, keep)
        .expect("a render that is never cancelled finishes")
}

fn render_filtered<'b, S: Traceable>(
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    buffers: &'b mut Buffers,
    mut on_frame: impl FnMut(u32, u32),
    cancel: &AtomicBool,
    keep: &(dyn Fn(u32) -> bool + Sync),
) -> Option<&'b Frame> {
    let setup = Setup::new(scene, cam, settings);
    let planned = settings.spp.max(1);
    let (w, h) = (cam.width, cam.height);
    let n = w as usize * h as usize;
    let band = (w * TILE) as usize;
    let aovs = buffers.aovs;
    let frame = &mut buffers.frame;
    frame.shape(w, h, aovs);
    if planned == 1 {
        // One sample: straight into the frame, which then needs no pass of its own.
        frame.samples = 1;
        run_pass(
            scene,
            cam,
            settings,
            &setup,
            frame.bands(band),
            0..1,
            cancel,
            keep,
        );
        on_frame(1, 1);
        return (!cancel.load(Ordering::Relaxed)).then_some(&*frame);
    }
    // Sample 0 assigns instead of adding, so the buffer needs no clearing between frames.
    buffers.acc.resize(n, Accum::default());
    let acc = &mut buffers.acc;
    let start = Instant::now();
    let mut done = 0;
    while done < planned {
        let index = done;
        // The ray caster's samples go [`SAMPLES_PER_PASS`] to a pass (a block's samples while
        // it is in cache); one per pass under a time limit, which is checked between passes.
        // So do the path tracer's on opaque scenes without a medium, whose primary rays go
        // through the same packets.
        let group = if packet_primaries(scene, settings, &setup) && settings.time_limit.is_none() {
            SAMPLES_PER_PASS.min(planned - done)
        } else {
            1
        };
        let bands = acc.par_chunks_mut(band);
        run_pass(
            scene,
            cam,
            settings,
            &setup,
            bands,
            index..index + group,
            cancel,
            keep,
        );
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        done += group;
        on_frame(done, planned);
        if settings
            .time_limit
            .is_some_and(|t| start.elapsed().as_secs_f64() >= t)
        {
            break;
        }
    }
    let k = 1.0 / done as f32;
    frame.samples = done;
    frame
        .bands(band)
        .zip(acc.par_chunks(band))
        .for_each(|(mut out, acc)| {
            for (i, a) in acc.iter().enumerate() {
                if done == 1 {
                    out.set(i, a.rgb, a.depth, a.normal, a.albedo, a.alpha);
                } else {
                    out.set(
                        i,
                        a.rgb * k,
                        a.depth,
                        a.normal * k,
                        a.albedo * k,
                        a.alpha * k,
                    );
                }
            }
        });
    Some(frame)
}

/// One pass over the frame's bands at the samples `samples` (several only for the opaque ray
/// caster), each pixel's samples put into its band's [`Sink`].
#[allow(clippy::too_many_arguments)]
fn run_pass<S: Traceable, B: Sink>(
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    setup: &Setup,
    bands: impl IndexedParallelIterator<Item = B>,
    samples: std::ops::Range<u32>,
    cancel: &AtomicBool,
    keep: &(dyn Fn(u32) -> bool + Sync),
) {
    let index = samples.start;
    let at = || Packed { scene, cam, setup };
    match settings.renderer {
        RendererKind::Raycast => match setup.layered {
            None => pass_grouped::<Raycast, _, _>(cam, bands, samples, cancel, keep, at()),
            Some(mode) => pass(cam, bands, index, cancel, keep, |x, y| {
                raycast::sample_layered(scene, cam, setup, x, y, index, mode)
            }),
        },
        RendererKind::Scivis => match setup.layered {
            None => pass_packets(cam, bands, samples, cancel, keep, |px, lanes, i, out| {
                scivis::sample_packet(scene, cam, setup, px, lanes, i, out)
            }),
            Some(_) => pass(cam, bands, index, cancel, keep, |x, y| {
                scivis::sample(scene, cam, setup, x, y, index)
            }),
        },
        RendererKind::PathTracer if packet_primaries(scene, settings, setup) => {
            pass_grouped::<PathTracer, _, _>(cam, bands, samples, cancel, keep, at())
        }
        RendererKind::PathTracer => pass(cam, bands, index, cancel, keep, |x, y| {
            path::sample(scene, cam, setup, x, y, index)
        }),
    }
}

/// Whether the renderer's primary rays go through the packets, several samples to a pass:
/// the opaque ray caster's, and the path tracer's on opaque scenes without a medium.
fn packet_primaries<S: Traceable>(scene: &S, settings: &RenderSettings, setup: &Setup) -> bool {
    setup.layered.is_none()
        && (settings.renderer == RendererKind::Raycast
            || settings.renderer == RendererKind::PathTracer && !scene.has_medium())
}

/// Where a pass puts a band's samples: the accumulation buffer's band, or for a one-sample
/// render the frame's band itself ([`FrameBand`]).
trait Sink: Send {
    /// Pixels in the band.
    fn pixels(&self) -> usize;
    /// Puts sample `index` of pixel `i` of the band.
    fn put(&mut self, i: usize, s: &PixelSample, index: u32);
}

impl Sink for &mut [Accum] {
    #[inline]
    fn pixels(&self) -> usize {
        self.len()
    }
    #[inline]
    fn put(&mut self, i: usize, s: &PixelSample, index: u32) {
        self[i].add(s, index);
    }
}

/// One band of a frame's buffers; the buffers a render leaves out are empty slices.
pub(crate) struct FrameBand<'a> {
    rgb: &'a mut [f32],
    depth: &'a mut [f32],
    normal: &'a mut [f32],
    albedo: &'a mut [f32],
    alpha: &'a mut [f32],
}

impl FrameBand<'_> {
    #[inline]
    fn set(&mut self, i: usize, rgb: Vec3, depth: f32, normal: Vec3, albedo: Vec3, alpha: f32) {
        self.rgb[3 * i..3 * i + 3].copy_from_slice(&rgb.to_array());
        if !self.depth.is_empty() {
            self.depth[i] = depth;
        }
        if !self.normal.is_empty() {
            self.normal[3 * i..3 * i + 3].copy_from_slice(&normal.to_array());
        }
        if !self.albedo.is_empty() {
            self.albedo[3 * i..3 * i + 3].copy_from_slice(&albedo.to_array());
        }
        if !self.alpha.is_empty() {
            self.alpha[i] = alpha;
        }
    }
}

impl Sink for FrameBand<'_> {
    #[inline]
    fn pixels(&self) -> usize {
        self.rgb.len() / 3
    }
    /// The one sample of a one-sample render (the first sample replaces, as
    /// [`Accum::add`] does).
    #[inline]
    fn put(&mut self, i: usize, s: &PixelSample, _index: u32) {
        self.set(i, s.rgb, s.depth, s.normal, s.albedo, s.alpha);
    }
}

impl Frame {
    /// Gives the frame the size `w` × `h` with the buffers of `aovs` (the colour always), the
    /// others emptied; keeps the memory when the shape is unchanged.
    fn shape(&mut self, w: u32, h: u32, aovs: Aovs) {
        let n = w as usize * h as usize;
        self.width = w;
        self.height = h;
        let fit = |v: &mut Vec<f32>, on: bool, per: usize| {
            if on {
                v.resize(per * n, 0.0);
            } else {
                *v = Vec::new();
            }
        };
        fit(&mut self.rgb, true, 3);
        fit(&mut self.depth, aovs.depth, 1);
        fit(&mut self.normal, aovs.normal, 3);
        fit(&mut self.albedo, aovs.albedo, 3);
        fit(&mut self.alpha, aovs.alpha, 1);
    }

    /// The frame cut into bands of `band` pixels, for a pass over them in parallel.
    fn bands(&mut self, band: usize) -> rayon::vec::IntoIter<FrameBand<'_>> {
        fn cut(v: &mut [f32], per: usize, band: usize, bands: usize) -> Vec<&mut [f32]> {
            if v.is_empty() {
                (0..bands).map(|_| <&mut [f32]>::default()).collect()
            } else {
                v.chunks_mut(per * band).collect()
            }
        }
        let n = self.rgb.len() / 3;
        let bands = n.div_ceil(band.max(1));
        let rgb = self.rgb.chunks_mut(3 * band);
        let depth = cut(&mut self.depth, 1, band, bands);
        let normal = cut(&mut self.normal, 3, band, bands);
        let albedo = cut(&mut self.albedo, 3, band, bands);
        let alpha = cut(&mut self.alpha, 1, band, bands);
        rgb.zip(depth)
            .zip(normal)
            .zip(albedo)
            .zip(alpha)
            .map(|((((rgb, depth), normal), albedo), alpha)| FrameBand {
                rgb,
                depth,
                normal,
                albedo,
                alpha,
            })
            .collect::<Vec<_>>()
            .into_par_iter()
    }
}

/// Per-pixel sums.
#[derive(Clone, Copy, Debug)]
struct Accum {
    rgb: Vec3,
    normal: Vec3,
    albedo: Vec3,
    depth: f32,
    alpha: f32,
}

impl Accum {
    /// Adds sample `index` of the pixel: the first one replaces what was there (depth too),
    /// later ones add their colour, normal, albedo and alpha (the depth stays the first's).
    #[inline]
    fn add(&mut self, s: &PixelSample, index: u32) {
        if index == 0 {
            *self = Accum {
                rgb: s.rgb,
                normal: s.normal,
                albedo: s.albedo,
                depth: s.depth,
                alpha: s.alpha,
            };
        } else {
            self.rgb += s.rgb;
            self.normal += s.normal;
            self.albedo += s.albedo;
            self.alpha += s.alpha;
        }
    }
}

impl Default for Accum {
    fn default() -> Self {
        Accum {
            rgb: Vec3::ZERO,
            normal: Vec3::ZERO,
            albedo: Vec3::ZERO,
            depth: f32::INFINITY,
            alpha: 0.0,
        }
    }
}

/// [`pass`] for renderers that trace a packet of pixels at once: each TILE × TILE block is
/// traced as 4 × 2 packets, `packet(pixels, lanes, index, out)` filling `out[i]` for the
/// pixels of `lanes` (bit `i` for `pixels[i]`; pixels past the image edge are left out) at
/// sample `index`. Every sample of `samples` is traced block by block (a block's samples one
/// after another while its nodes and links are in cache), each pixel's in increasing order,
/// so the sums are those of one pass per sample.
fn pass_packets<F, B: Sink>(
    cam: &Camera,
    bands: impl IndexedParallelIterator<Item = B>,
    samples: std::ops::Range<u32>,
    cancel: &AtomicBool,
    keep: &(dyn Fn(u32) -> bool + Sync),
    packet: F,
) where
    F: Fn(&[(u32, u32); PACKET], u32, u32, &mut [PixelSample; PACKET]) + Sync,
{
    const PW: u32 = 4;
    const PH: u32 = PACKET as u32 / PW;
    let w = cam.width;
    bands.enumerate().for_each(|(bi, mut acc)| {
        if cancel.load(Ordering::Relaxed) || !keep(bi as u32) {
            return;
        }
        let y0 = bi as u32 * TILE;
        let rows = (acc.pixels() / w as usize) as u32;
        let mut out = [PixelSample::miss(Vec3::ZERO); PACKET];
        for x0 in (0..w).step_by(TILE as usize) {
            for index in samples.clone() {
                for dy in (0..rows).step_by(PH as usize) {
                    for px in (x0..(x0 + TILE).min(w)).step_by(PW as usize) {
                        let pixels: [(u32, u32); PACKET] =
                            std::array::from_fn(|i| (px + i as u32 % PW, dy + i as u32 / PW));
                        let lanes = (0..PACKET)
                            .filter(|&i| pixels[i].0 < w && pixels[i].1 < rows)
                            .fold(0u32, |m, i| m | 1 << i);
                        let pixels = pixels.map(|(x, y)| (x, y0 + y));
                        packet(&pixels, lanes, index, &mut out);
                        for (i, (&(x, y), s)) in pixels.iter().zip(&out).enumerate() {
                            if lanes >> i & 1 == 0 {
                                continue;
                            }
                            acc.put(((y - y0) * w + x) as usize, s, index);
                        }
                    }
                }
            }
        }
    });
}

/// What [`pass_grouped`] needs to trace a renderer's packets.
struct Packed<'a, S> {
    scene: &'a S,
    cam: &'a Camera,
    setup: &'a Setup,
}

/// A renderer whose samples of `K` packets of pixels are computed together ([`pass_wide`]'s
/// `packet`).
trait PacketRenderer {
    fn sample<S: Traceable, const K: usize>(
        at: &Packed<'_, S>,
        pixels: &[[(u32, u32); PACKET]; K],
        lanes: u64,
        index: &[u32; K],
        out: &mut [[PixelSample; PACKET]; K],
    );
}

/// The opaque ray caster ([`raycast::sample_packets`]).
struct Raycast;

impl PacketRenderer for Raycast {
    #[inline]
    fn sample<S: Traceable, const K: usize>(
        at: &Packed<'_, S>,
        pixels: &[[(u32, u32); PACKET]; K],
        lanes: u64,
        index: &[u32; K],
        out: &mut [[PixelSample; PACKET]; K],
    ) {
        raycast::sample_packets(at.scene, at.cam, at.setup, pixels, lanes, index, out)
    }
}

/// The path tracer on opaque scenes without a medium ([`path::sample_packets`]).
struct PathTracer;

impl PacketRenderer for PathTracer {
    #[inline]
    fn sample<S: Traceable, const K: usize>(
        at: &Packed<'_, S>,
        pixels: &[[(u32, u32); PACKET]; K],
        lanes: u64,
        index: &[u32; K],
        out: &mut [[PixelSample; PACKET]; K],
    ) {
        path::sample_packets(at.scene, at.cam, at.setup, pixels, lanes, index, out)
    }
}

/// The pass over `samples` (at most [`SAMPLES_PER_PASS`]) of a renderer whose primary rays
/// go through the packets (the opaque ray caster; the path tracer on opaque scenes): each
/// block's packets of 4 × 2 pixels are traced with all the pass's samples as one packet of up
/// to 64 rays ([`pass_wide`]), so the sub-pixel samples of the same pixels share their node
/// visits; a pass of one sample traces 4 × 4 pixels at once.
fn pass_grouped<R: PacketRenderer, S: Traceable, B: Sink>(
    cam: &Camera,
    bands: impl IndexedParallelIterator<Item = B>,
    samples: std::ops::Range<u32>,
    cancel: &AtomicBool,
    keep: &(dyn Fn(u32) -> bool + Sync),
    at: Packed<'_, S>,
) {
    macro_rules! wide {
        ($k:literal, $pairs:literal) => {
            pass_wide::<$k, _, _>(
                cam,
                bands,
                samples,
                $pairs,
                cancel,
                keep,
                |px, lanes, i, out| R::sample::<S, $k>(&at, px, lanes, i, out),
            )
        };
    }
    match samples.len() {
        0 => {}
        1 => wide!(2, 2),
        2 => wide!(2, 1),
        3 | 4 => wide!(4, 1),
        _ => wide!(8, 1),
    }
}

/// [`pass_packets`] with `K` packets traced as one: packet `r` of a group holds the 4 × 2
/// pixels of row pair `r % pairs` (`pairs` row pairs, 1 or 2, from the group's first row) at
/// sample `s + r / pairs`, the group's samples `s..` stepping through `samples` (registers
/// past its end have no lanes). `packet(pixels, lanes, index, out)` fills `out[r][i]` for the
/// bits `8 r + i` of `lanes` (pixels past the image edge are left out). Each pixel's samples
/// are added in increasing order, so the sums are those of one pass per sample.
fn pass_wide<const K: usize, F, B: Sink>(
    cam: &Camera,
    bands: impl IndexedParallelIterator<Item = B>,
    samples: std::ops::Range<u32>,
    pairs: u32,
    cancel: &AtomicBool,
    keep: &(dyn Fn(u32) -> bool + Sync),
    packet: F,
) where
    F: Fn(&[[(u32, u32); PACKET]; K], u64, &[u32; K], &mut [[PixelSample; PACKET]; K]) + Sync,
{
    const PW: u32 = 4;
    const PH: u32 = PACKET as u32 / PW;
    debug_assert!(
        pairs >= 1 && (K as u32).is_multiple_of(pairs) && TILE.is_multiple_of(PH * pairs)
    );
    let per = K as u32 / pairs;
    let w = cam.width;
    bands.enumerate().for_each(|(bi, mut acc)| {
        if cancel.load(Ordering::Relaxed) || !keep(bi as u32) {
            return;
        }
        let y0 = bi as u32 * TILE;
        let rows = (acc.pixels() / w as usize) as u32;
        let mut out = [[PixelSample::miss(Vec3::ZERO); PACKET]; K];
        for x0 in (0..w).step_by(TILE as usize) {
            for dy in (0..rows).step_by((PH * pairs) as usize) {
                for px in (x0..(x0 + TILE).min(w)).step_by(PW as usize) {
                    for s0 in samples.clone().step_by(per as usize) {
                        let mut lanes = 0u64;
                        let index: [u32; K] = std::array::from_fn(|r| s0 + r as u32 / pairs);
                        let pixels: [[(u32, u32); PACKET]; K] = std::array::from_fn(|r| {
                            let y = dy + PH * (r as u32 % pairs);
                            let p: [(u32, u32); PACKET] =
                                std::array::from_fn(|i| (px + i as u32 % PW, y + i as u32 / PW));
                            if index[r] < samples.end {
                                for (i, &(x, y)) in p.iter().enumerate() {
                                    if x < w && y < rows {
                                        lanes |= 1 << (PACKET * r + i);
                                    }
                                }
                            }
                            p.map(|(x, y)| (x, y0 + y))
                        });
                        packet(&pixels, lanes, &index, &mut out);
                        for r in 0..K {
                            for (i, (&(x, y), s)) in pixels[r].iter().zip(&out[r]).enumerate() {
                                if lanes >> (PACKET * r + i) & 1 == 1 {
                                    acc.put(((y - y0) * w + x) as usize, s, index[r]);
                                }
                            }
                        }
                    }
                }
            }
        }
    });
}

/// Adds one sample per pixel, `pixel(x, y)`, over the frame in parallel bands of blocks.
/// Bands left when `cancel` is set are skipped.
fn pass<F, B: Sink>(
    cam: &Camera,
    bands: impl IndexedParallelIterator<Item = B>,
    index: u32,
    cancel: &AtomicBool,
    keep: &(dyn Fn(u32) -> bool + Sync),
    pixel: F,
) where
    F: Fn(u32, u32) -> PixelSample + Sync,
{
    let w = cam.width;
    bands.enumerate().for_each(|(bi, mut acc)| {
        if cancel.load(Ordering::Relaxed) || !keep(bi as u32) {
            return;
        }
        let y0 = bi as u32 * TILE;
        let rows = (acc.pixels() / w as usize) as u32;
        for x0 in (0..w).step_by(TILE as usize) {
            for dy in 0..rows {
                for x in x0..(x0 + TILE).min(w) {
                    let s = pixel(x, y0 + dy);
                    acc.put((dy * w + x) as usize, &s, index);
                }
            }
        }
    });
}
