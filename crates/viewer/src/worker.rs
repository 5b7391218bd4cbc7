//! The two threads that do the work, so the event loop never waits on a load, a build or a
//! frame.
//!
//! - The **scene thread** loads the input, builds the [`Scene`] and then waits for rebuild
//!   requests ([`Style`]: a new radius scale, colour source or colour map; the scene has no way
//!   to change colours in place, so a recolouring is a rebuild too). It keeps the loaded file
//!   (its attributes) and recolours from it with `gtubes-style`, the rules of `gtubes render
//!   --color-by`. Requests that pile up during a build are coalesced: only the newest is built.
//!   A prebuilt scene ([`Input::Prebuilt`], `.gtscene`) is mapped, not built: its geometry
//!   and colours are fixed, so it is sent once and the keys that would rebuild say so.
//! - The **render thread** renders one [`RenderRequest`] at a time and packs the frame for the
//!   window. The UI keeps at most one request in flight, so there is never a queue of outdated
//!   cameras: when a frame comes back the UI submits the camera it has *now*. For the sampling
//!   renderers it also accumulates: a request marked `accumulate` for the same generation and
//!   size as the previous one adds a pass (one sample per pixel, seeded by the pass number) to
//!   the running sum, so a resting view converges while every pass stays a short, separate
//!   frame (the UI can move on between any two).
//!
//! Both run their parallel work on one rayon pool owned by the viewer; results go back to the
//! event loop as [`ToUi`] user events through an [`EventLoopProxy`], which wakes it up.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::Instant;

use gtubes_formats::Loaded;
use gtubes_render::{render_into, Buffers, Camera, Frame, Material, RenderSettings};
use gtubes_request::context::ContextSpec;
use gtubes_request::layout::TubeScene;
use gtubes_request::volume::{LoadedVolumeScene, VolumeRequest};
use gtubes_request::{MaterialSpec, RequestError};
use gtubes_scene::{CompactScene, MemoryReport, Scene, WithVolume};
use gtubes_tubes::{TubeError, TubeSet};
use gtubes_world::World;
use rayon::prelude::*;
use rayon::ThreadPool;
use winit::event_loop::EventLoopProxy;

use crate::present::Packed;

/// What the viewer shows.
#[derive(Clone, Debug)]
pub enum Input {
    /// The built-in demo neuron (`gtubes_gen::demo_neuron(7)`).
    Demo,
    /// A file in any format `gtubes_formats::load` reads.
    Path(PathBuf),
    /// A prebuilt scene (`.gtscene` of either layout, `gtubes build`), memory-mapped: no parse,
    /// no build. Its radii and colours are those it was built with.
    Prebuilt(PathBuf),
    /// Tubes the caller already loaded and styled (radius, colour, selection flags).
    Tubes {
        /// The geometry.
        tubes: Arc<TubeSet>,
        /// Name for the window title.
        name: String,
    },
}

impl Input {
    /// Name for the window title: the file name, `demo`, or the given name.
    pub fn name(&self) -> String {
        match self {
            Input::Demo => "demo".into(),
            Input::Path(p) | Input::Prebuilt(p) => p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string()),
            Input::Tubes { name, .. } => name.clone(),
        }
    }
}

/// What the viewer draws beside the tubes, as a request gives it (`gtubes_request`: the
/// `--mesh`, `--clip`, `--clip-shadows`, `--volume*` and `--slice` flags and the scene-file
/// tables), and the materials of the tubes the render settings start from.
#[derive(Clone, Debug)]
pub struct Context {
    /// Meshes and clips.
    pub spec: ContextSpec,
    /// The volume and its slices.
    pub volume: Option<VolumeRequest>,
    /// The tubes' materials in id order (`RenderSettings::materials`).
    pub materials: Vec<Material>,
    /// The render's material, for the meshes that name none.
    pub base_material: MaterialSpec,
    /// A camera request that needs the scene (a preset, `--orbit`, `--elevation`): resolved
    /// against the tubes and everything beside them once they are loaded, as `gtubes render`
    /// resolves it; it replaces [`crate::ViewerOptions::view`].
    pub pose: Option<gtubes_request::CameraRequest>,
}

impl Default for Context {
    fn default() -> Context {
        Context {
            spec: ContextSpec::default(),
            volume: None,
            materials: RenderSettings::default().materials,
            base_material: MaterialSpec::default(),
            pose: None,
        }
    }
}

impl Context {
    /// No meshes, clips or volume: the plain tube scene is drawn.
    pub fn is_empty(&self) -> bool {
        self.spec.is_empty() && self.volume.is_none()
    }
}

/// The tube scene on screen, in the layout it was built or mapped in (a prebuilt scene may be
/// compact; the viewer's own builds are `f32`).
#[derive(Clone)]
pub enum Tubes {
    /// The exact input in `f32` ([`Scene`]).
    F32(Arc<Scene>),
    /// The compact layout ([`CompactScene`], from a prebuilt scene only).
    Compact(Arc<CompactScene>),
}

impl Tubes {
    /// Box of everything, radii included.
    pub fn bounds(&self) -> gtubes_math::Aabb {
        match self {
            Tubes::F32(s) => s.bounds(),
            Tubes::Compact(s) => s.bounds(),
        }
    }

    /// Control points.
    pub fn points(&self) -> usize {
        match self {
            Tubes::F32(s) => s.points(),
            Tubes::Compact(s) => s.points(),
        }
    }

    /// Links (points with a predecessor).
    pub fn links(&self) -> usize {
        match self {
            Tubes::F32(s) => s.links(),
            Tubes::Compact(s) => s.links(),
        }
    }

    /// Bytes held, by kind.
    pub fn memory(&self) -> MemoryReport {
        match self {
            Tubes::F32(s) => s.memory(),
            Tubes::Compact(s) => s.memory(),
        }
    }

    /// What the renderers draw of the tubes alone.
    pub fn drawn(&self) -> Drawn {
        match self {
            Tubes::F32(s) => Drawn::Tubes(s.clone()),
            Tubes::Compact(s) => Drawn::Compact(s.clone()),
        }
    }
}

/// The scene the renderers draw: the plain tube scene (either layout), the world of tubes,
/// meshes and clips, or that world with a volume and slices. One `match` per frame picks the monomorphised
/// renderer; nothing dynamic is left in the per-ray path.
#[derive(Clone)]
pub enum Drawn {
    /// Tubes only.
    Tubes(Arc<Scene>),
    /// Tubes only, in the compact layout (a prebuilt scene).
    Compact(Arc<CompactScene>),
    /// Tubes, meshes and clips.
    World(Arc<World>),
    /// The world with a volume and its slices.
    Volume(Arc<WithVolume<World>>),
}

impl Drawn {
    /// Renders one frame of `self` into `buffers`, which the render thread keeps from frame to
    /// frame: a 1024×768 frame's accumulation and AOV buffers are ~70 MB, and taking them
    /// fresh each frame cost a page fault per 4 KiB of them.
    pub fn render_into<'b>(
        &self,
        camera: &Camera,
        settings: &RenderSettings,
        buffers: &'b mut Buffers,
    ) -> &'b Frame {
        let none = |_, _| {};
        match self {
            Drawn::Tubes(s) => render_into(&**s, camera, settings, buffers, none),
            Drawn::Compact(s) => render_into(&**s, camera, settings, buffers, none),
            Drawn::World(s) => render_into(&**s, camera, settings, buffers, none),
            Drawn::Volume(s) => render_into(&**s, camera, settings, buffers, none),
        }
    }
}

/// How the scene is built: radius scale and colouring.
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    /// Radius scale (1 = as loaded).
    pub radius_scale: f32,
    /// Colour source (see `gtubes_style::color_by`: an attribute name, `direction`, `type` or
    /// `line`); `None` keeps the colours the input came with.
    pub color_by: Option<String>,
    /// Colour map for scalar sources, one of [`gtubes_render::COLORMAPS`].
    pub colormap: &'static str,
    /// `--min-pixel-width`: the width in pixels and the camera it is computed for
    /// (`gtubes_request::thin`); `None`: off.
    pub min_width: Option<(f32, Camera)>,
}

impl Style {
    /// The input as loaded: radius x`radius_scale`, its own colours, viridis for scalars.
    pub fn new(radius_scale: f32) -> Style {
        Style {
            radius_scale,
            color_by: None,
            colormap: gtubes_render::COLORMAPS[0],
            min_width: None,
        }
    }
}

/// Messages from the worker threads to the event loop.
pub enum ToUi {
    /// The scene thread started a stage ("loading", "building BVH"); shown in the title.
    Stage(String),
    /// A scene is ready (first build or rebuild with `style`).
    Scene {
        /// The tube scene (statistics, bounds).
        scene: Tubes,
        /// What goes around it.
        context: Box<Around>,
        /// The style it was built with (as asked for, even when the colouring failed and the
        /// input's colours were kept).
        style: Style,
        /// The colour source actually shown: `style.color_by` when it applied, `None` when the
        /// input's own colours are shown.
        shown_color: Option<String>,
        /// What the fitted view holds in the frame (`gtubes_render::Fit::outline` of the points
        /// as loaded), for the first scene; empty for rebuilds.
        outline: Arc<Vec<([f64; 3], f64)>>,
        /// The colour sources the input offers (`gtubes_style::color_sources`).
        sources: Arc<Vec<String>>,
        /// Seconds spent loading (0 for a rebuild) and building.
        load_seconds: f64,
        /// Seconds spent building the BVH (`None`: a prebuilt scene, mapped, not built).
        build_seconds: Option<f64>,
    },
    /// Loading failed; the viewer closes and `run` returns the error.
    LoadFailed(gtubes_formats::FormatError),
    /// Loading or joining the context (meshes, clips, volume) failed; as `LoadFailed`.
    ContextFailed(RequestError),
    /// A rendered frame.
    Frame(Rendered),
}

/// What a built scene comes with beside the tubes.
pub struct Around {
    /// The world around the tubes, when the request has context (meshes, clips or a volume).
    pub world: Option<World>,
    /// The loaded volume and slices, with the first scene only.
    pub volume: Option<LoadedVolumeScene>,
    /// The render materials in the world's id order (the meshes' after the tubes'; the
    /// slices' is added when the volume is composed).
    pub materials: Vec<Material>,
    /// What the fitted view frames, with the outline: the box of everything drawn (tubes,
    /// meshes, the volume's box or its slices' pieces of it).
    pub fit_bounds: gtubes_math::Aabb,
    /// The first view resolved from [`Context::pose`], with the first scene.
    pub home: Option<gtubes_render::Pose>,
}

/// A frame rendered for one request.
#[derive(Debug)]
pub struct Rendered {
    /// The request's camera generation.
    pub generation: u64,
    /// The request's reduction factor (1 = full resolution).
    pub factor: u32,
    /// Rendered for a moving camera (shown even when one step behind), not as a refinement.
    pub motion: bool,
    /// Samples per pixel averaged in the image (passes accumulated).
    pub samples: u32,
    /// The image, ready for the window.
    pub image: Packed,
    /// The linear (averaged) RGB, kept for full-resolution frames only: screenshots encode it
    /// exactly.
    pub linear: Option<Vec<f32>>,
    /// Primary rays traced (one per pixel).
    pub rays: u64,
    /// Render time in seconds (without packing).
    pub seconds: f64,
    /// When the request was sent, taken, rendered and packed ([`crate::trace`]).
    pub timing: crate::trace::RenderTiming,
}

/// One frame to render.
pub struct RenderRequest {
    /// Camera generation the UI was at when it asked; frames of older generations are stale.
    pub generation: u64,
    /// Reduction factor: the camera is `1/factor` of the window in each direction.
    pub factor: u32,
    /// The camera, already at the reduced size.
    pub camera: Camera,
    /// Renderer and background; `spp` is forced to 1 and `seed` to the pass number.
    pub settings: RenderSettings,
    /// Asked for while the camera moves (see [`Rendered::motion`]).
    pub motion: bool,
    /// Add this pass to the sum of the previous ones (same generation and size), or start over.
    pub accumulate: bool,
    /// The scene to render.
    pub scene: Drawn,
    /// When the UI sent it.
    pub submitted: Instant,
}

/// Starts the render thread; it ends when `requests` is closed.
pub fn spawn_render_thread(
    pool: Arc<ThreadPool>,
    requests: Receiver<RenderRequest>,
    proxy: EventLoopProxy<ToUi>,
) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("gtubes-view render".into())
        .spawn(move || {
            let mut acc = Accumulator::default();
            // Colour only: the viewer shows nothing else, and the AOVs were 4/5 of the final
            // pass's stores.
            let mut buffers = Buffers::colour_only();
            for req in requests {
                let taken = Instant::now();
                let (w, h) = (req.camera.width, req.camera.height);
                let key = (req.generation, w, h);
                if !(req.accumulate && acc.key == key && acc.summed) {
                    // Started over in place: the sum's memory is kept.
                    acc.key = key;
                    acc.samples = 0;
                }
                let mut settings = req.settings.clone();
                settings.spp = 1;
                settings.time_limit = None;
                settings.seed = acc.samples as u64;
                let t0 = Instant::now();
                let frame =
                    pool.install(|| req.scene.render_into(&req.camera, &settings, &mut buffers));
                let rendered_at = Instant::now();
                let seconds = rendered_at.duration_since(t0).as_secs_f64();
                let rays = w as u64 * h as u64;
                // Packed on the pool too: the pool would wait for the one thread otherwise.
                let keep_sum = crate::samples_at_rest(settings.renderer) > 1;
                let (image, linear) = pool.install(|| acc.add(frame, req.factor == 1, keep_sum));
                let rendered = Rendered {
                    generation: req.generation,
                    factor: req.factor,
                    motion: req.motion,
                    samples: acc.samples,
                    image,
                    linear,
                    rays,
                    seconds,
                    timing: crate::trace::RenderTiming {
                        submitted: req.submitted,
                        taken,
                        rendered: rendered_at,
                        packed: Instant::now(),
                    },
                };
                if proxy.send_event(ToUi::Frame(rendered)).is_err() {
                    break; // the window is gone
                }
            }
        })
        .map(|_| ())
}

/// Running sum of the passes of one view: their linear RGB, in memory kept between views.
#[derive(Default)]
struct Accumulator {
    key: (u64, u32, u32),
    samples: u32,
    sum: Vec<f32>,
    /// `sum` holds the passes (a first pass of a renderer that never accumulates is not
    /// copied into it).
    summed: bool,
}

impl Accumulator {
    /// Adds a pass; returns the packed mean and, if `keep`, the linear mean RGB. With
    /// `keep_sum` false (a renderer that never accumulates: the ray caster) a first pass is
    /// packed straight from the frame and not copied into the sum. In parallel on the current
    /// rayon pool.
    fn add(&mut self, frame: &Frame, keep: bool, keep_sum: bool) -> (Packed, Option<Vec<f32>>) {
        const CHUNK: usize = 3 * 4096;
        let first = self.samples == 0;
        if first && keep_sum {
            self.sum.resize(frame.rgb.len(), 0.0);
            self.sum
                .par_chunks_mut(CHUNK)
                .zip(frame.rgb.par_chunks(CHUNK))
                .for_each(|(s, v)| s.copy_from_slice(v));
        } else if !first {
            self.sum
                .par_chunks_mut(CHUNK)
                .zip(frame.rgb.par_chunks(CHUNK))
                .for_each(|(s, v)| s.iter_mut().zip(v).for_each(|(s, v)| *s += v));
        }
        self.samples += 1;
        self.summed = !first || keep_sum;
        let (src, k) = if first {
            (&frame.rgb, 1.0)
        } else {
            (&self.sum, 1.0 / self.samples as f32)
        };
        let image = Packed::from_linear(frame.width, frame.height, src, k);
        let mean = keep.then(|| {
            let mut m = vec![0.0; src.len()];
            m.par_chunks_mut(CHUNK)
                .zip(src.par_chunks(CHUNK))
                .for_each(|(m, s)| m.iter_mut().zip(s).for_each(|(m, s)| *m = s * k));
            m
        });
        (image, mean)
    }
}

/// Notes and warnings of the request's loaders on stderr (the viewer is a terminal program
/// too); stages go to the window title through the proxy.
struct ViewReport<'a>(&'a EventLoopProxy<ToUi>);

impl gtubes_request::Report for ViewReport<'_> {
    type Stage = ();
    fn stage(&self, message: String) {
        let _ = self.0.send_event(ToUi::Stage(message));
    }
    fn note(&self, message: &str) {
        eprintln!("note: {message}");
    }
    fn warning(&self, message: &str) {
        eprintln!("warning: {message}");
    }
}

/// Starts the scene thread: loads `input` and the `context`, builds with `style`, then
/// rebuilds the tubes for every style received on `rebuilds` (newest first) until it is
/// closed; the meshes, clips and volume are loaded once and kept.
pub fn spawn_scene_thread(
    pool: Arc<ThreadPool>,
    input: Input,
    context: Context,
    style: Style,
    rebuilds: Receiver<Style>,
    proxy: EventLoopProxy<ToUi>,
) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("gtubes-view scene".into())
        .spawn(move || {
            let t0 = Instant::now();
            if let Input::Prebuilt(path) = &input {
                return serve_prebuilt(&pool, path, &context, style, &proxy);
            }
            let loaded: Loaded = match input {
                Input::Demo => {
                    let _ = proxy.send_event(ToUi::Stage("generating demo".into()));
                    let (tubes, types) = pool.install(|| gtubes_gen::demo_neuron_typed(7));
                    let mut l = Loaded::from_tubes(tubes);
                    l.point_type = types;
                    l
                }
                Input::Path(path) => {
                    let _ = proxy.send_event(ToUi::Stage("loading".into()));
                    match gtubes_formats::load(&path) {
                        Ok(loaded) => {
                            for w in &loaded.warnings {
                                eprintln!("warning: {w}");
                            }
                            loaded
                        }
                        Err(e) => {
                            let _ = proxy.send_event(ToUi::LoadFailed(e));
                            return;
                        }
                    }
                }
                Input::Tubes { tubes, .. } => {
                    Loaded::from_tubes(Arc::try_unwrap(tubes).unwrap_or_else(|t| (*t).clone()))
                }
                Input::Prebuilt(_) => unreachable!("served above"),
            };
            let sources = Arc::new(gtubes_style::color_sources(&loaded));
            // The context, through the request's loaders (the same as `gtubes render`).
            let (mut meshes, mut volume) = match load_context(&pool, &context, &proxy) {
                Ok(x) => x,
                Err(e) => {
                    let _ = proxy.send_event(ToUi::ContextFailed(e));
                    return;
                }
            };
            let extent = gtubes_request::context::fit_extent(&meshes, volume.as_ref());
            let mut template: Option<World> = None;
            let load_seconds = t0.elapsed().as_secs_f64();
            let mut style = style;
            let mut first = true;
            // The line of every point, computed once when a colouring needs it.
            let mut lines = None;
            loop {
                let scale = style.radius_scale;
                let msg = if scale == 1.0 {
                    format!("building BVH ({} points)", loaded.tubes.len())
                } else {
                    format!(
                        "building BVH ({} points, radius x{scale:.3})",
                        loaded.tubes.len()
                    )
                };
                if proxy.send_event(ToUi::Stage(msg)).is_err() {
                    return;
                }
                let t1 = Instant::now();
                let mut shown_color = None;
                let scene = pool.install(|| {
                    let colors = style.color_by.as_deref().and_then(|by| {
                        gtubes_style::color_by(&loaded, by, style.colormap, None, &mut lines)
                            .map_err(|e| eprintln!("error: colour by {by}: {e:#}"))
                            .ok()
                    });
                    if colors.is_some() {
                        shown_color = style.color_by.clone();
                    }
                    if scale == 1.0 && colors.is_none() && style.min_width.is_none() {
                        Scene::build(&loaded.tubes)
                    } else {
                        let styled = scaled(&loaded.tubes, scale).and_then(|mut t| {
                            if let Some(c) = colors {
                                t.set_colors(c)?; // one per point: color_by's contract
                            }
                            if let Some((w, cam)) = &style.min_width {
                                gtubes_request::thin::min_pixel_width(&mut t, cam, *w)?;
                            }
                            Ok(t)
                        });
                        match styled {
                            Ok(t) => Scene::build(&t),
                            Err(e) => {
                                eprintln!("error: radius scale {scale}: {e}");
                                Scene::build(&loaded.tubes)
                            }
                        }
                    }
                });
                let mut outline = if first && scale == 1.0 {
                    gtubes_render::Fit::outline(loaded.tubes.points())
                } else if first {
                    let p = loaded.tubes.points();
                    let p: Vec<_> = p
                        .iter()
                        .map(|s| gtubes_math::Sphere::new(s.center, s.radius * scale))
                        .collect();
                    gtubes_render::Fit::outline(&p)
                } else {
                    Vec::new()
                };
                if first {
                    outline.extend_from_slice(&extent.1);
                }
                let fit_bounds = scene.bounds().union(&extent.0);
                let home = match (&context.pose, first) {
                    (Some(c), true) => match c.pose_with(&loaded.tubes, fit_bounds, &extent.1) {
                        Ok(p) => Some(p),
                        Err(e) => {
                            let _ = proxy.send_event(ToUi::ContextFailed(e));
                            return;
                        }
                    },
                    _ => None,
                };
                let tube_materials = gtubes_render::Traceable::material_count(&scene);
                let mut materials = context.materials.clone();
                let (scene, world) = if context.is_empty() {
                    (Tubes::F32(Arc::new(scene)), None)
                } else {
                    materials =
                        context
                            .spec
                            .materials(materials, tube_materials, context.base_material);
                    let world = match &template {
                        Some(w) => w
                            .with_tubes(scene)
                            .map_err(|e| RequestError::Invalid(format!("--clip/--mesh: {e}"))),
                        None => context.spec.world(scene, std::mem::take(&mut meshes)),
                    };
                    let world = match world {
                        Ok(w) => w,
                        Err(e) => {
                            let _ = proxy.send_event(ToUi::ContextFailed(e));
                            return;
                        }
                    };
                    template = Some(world.clone());
                    (Tubes::F32(world.tubes_shared()), Some(world))
                };
                let event = ToUi::Scene {
                    scene,
                    context: Box::new(Around {
                        world,
                        volume: volume.take(),
                        materials,
                        fit_bounds,
                        home,
                    }),
                    outline: Arc::new(outline),
                    style: style.clone(),
                    shown_color,
                    sources: sources.clone(),
                    load_seconds: if first { load_seconds } else { 0.0 },
                    build_seconds: Some(t1.elapsed().as_secs_f64()),
                };
                first = false;
                if proxy.send_event(event).is_err() {
                    return;
                }
                // Wait for the next rebuild; take the newest of any that queued up meanwhile.
                let Ok(mut next) = rebuilds.recv() else {
                    return;
                };
                while let Ok(newer) = rebuilds.try_recv() {
                    next = newer;
                }
                style = next;
            }
        })
        .map(|_| ())
}

/// The meshes and the volume of `context`, through the request's loaders (the same as
/// `gtubes render`).
fn load_context(
    pool: &ThreadPool,
    context: &Context,
    proxy: &EventLoopProxy<ToUi>,
) -> Result<(Vec<gtubes_world::ContextMesh>, Option<LoadedVolumeScene>), RequestError> {
    let report = ViewReport(proxy);
    pool.install(|| {
        let meshes = context.spec.load_meshes(&report)?;
        let volume = match &context.volume {
            Some(v) => Some(v.load(&report)?),
            None => None,
        };
        Ok((meshes, volume))
    })
}

/// The scene thread for a prebuilt scene: maps `path` (`gtubes_request::prebuilt::open`: the
/// header, checksums and tree are checked, the arrays are paged in as rays reach them), loads
/// the context, and sends the one scene. The camera fit reads the outline and centroid the file
/// keeps, as `gtubes render` of the scene file does. Nothing is rebuilt afterwards: the keys
/// that would rebuild refuse in the window (see the app's `fixed`).
fn serve_prebuilt(
    pool: &ThreadPool,
    path: &Path,
    context: &Context,
    style: Style,
    proxy: &EventLoopProxy<ToUi>,
) {
    let t0 = Instant::now();
    let failed = |e: RequestError| {
        let _ = proxy.send_event(ToUi::ContextFailed(e));
    };
    let _ = proxy.send_event(ToUi::Stage("mapping the prebuilt scene".into()));
    let p = match pool.install(|| gtubes_request::prebuilt::open(path)) {
        Ok(p) => p,
        Err(e) => return failed(e),
    };
    let (meshes, volume) = match load_context(pool, context, proxy) {
        Ok(x) => x,
        Err(e) => return failed(e),
    };
    let (extent, extra) = gtubes_request::context::fit_extent(&meshes, volume.as_ref());
    let fit_bounds = p.bounds().union(&extent);
    let mut outline = p.outline;
    outline.extend_from_slice(&extra);
    let home = match &context.pose {
        Some(c) => match c.pose_of(fit_bounds, &outline, p.centroid) {
            Ok(pose) => Some(pose),
            Err(e) => return failed(e),
        },
        None => None,
    };
    let mut materials = context.materials.clone();
    let (scene, world) = match p.scene {
        TubeScene::Compact(c) if context.is_empty() => (Tubes::Compact(Arc::new(c)), None),
        TubeScene::Compact(_) => {
            return failed(RequestError::Invalid(format!(
                "{}: a compact prebuilt scene is drawn as the plain tube scene: not with                  --mesh, --clip or --volume (build it with --layout f32)",
                path.display()
            )))
        }
        TubeScene::F32(s) if context.is_empty() => (Tubes::F32(Arc::new(s)), None),
        TubeScene::F32(s) => {
            let tube_materials = gtubes_render::Traceable::material_count(&s);
            materials = context
                .spec
                .materials(materials, tube_materials, context.base_material);
            match context.spec.world(s, meshes) {
                Ok(w) => (Tubes::F32(w.tubes_shared()), Some(w)),
                Err(e) => return failed(e),
            }
        }
    };
    let _ = proxy.send_event(ToUi::Scene {
        scene,
        context: Box::new(Around {
            world,
            volume,
            materials,
            fit_bounds,
            home,
        }),
        outline: Arc::new(outline),
        style,
        shown_color: None,
        sources: Arc::new(Vec::new()),
        load_seconds: t0.elapsed().as_secs_f64(),
        build_seconds: None,
    });
}

/// A copy of `tubes` with every radius multiplied by `scale` (checked: see
/// [`TubeSet::scale_radii`]).
pub fn scaled(tubes: &TubeSet, scale: f32) -> Result<TubeSet, TubeError> {
    let mut t = tubes.clone();
    t.scale_radii(scale)?;
    Ok(t)
}

/// Sends to a thread that may have ended (the window keeps working without it).
pub fn send<T>(tx: &Sender<T>, value: T) {
    let _ = tx.send(value);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_radii_keeps_topology() {
        let t = gtubes_gen::y_branch();
        let s = scaled(&t, 2.0).unwrap();
        assert_eq!(s.parent(), t.parent());
        for (a, b) in s.points().iter().zip(t.points()) {
            assert_eq!(a.radius, 2.0 * b.radius);
            assert_eq!(a.center, b.center);
        }
    }

    #[test]
    fn accumulator_averages_passes() {
        let mut acc = Accumulator::default();
        let mut f = Frame::new(1, 1);
        f.rgb = vec![1.0, 0.0, 0.0];
        let (img, mean) = acc.add(&f, true, true);
        assert_eq!(img.pixels[0], 0x00FF0000);
        assert_eq!(mean.unwrap(), vec![1.0, 0.0, 0.0]);
        f.rgb = vec![0.0, 0.0, 0.0];
        let (_, mean) = acc.add(&f, true, true);
        assert_eq!(acc.samples, 2);
        assert_eq!(mean.unwrap(), vec![0.5, 0.0, 0.0]);
        // Started over in place (a new view): the kept sum is replaced, not added to.
        acc.samples = 0;
        f.rgb = vec![0.0, 0.25, 1.0];
        let (img, mean) = acc.add(&f, true, true);
        assert_eq!(mean.unwrap(), vec![0.0, 0.25, 1.0]);
        assert_eq!(img.pixels[0] & 0xFF, 0xFF);
        // A renderer that never accumulates: the pass is packed from the frame, the sum is
        // not kept, and a pass asked to accumulate onto it starts over instead.
        acc.samples = 0;
        f.rgb = vec![0.5, 1.0, 0.0];
        let (img, mean) = acc.add(&f, true, false);
        assert_eq!(img.pixels[0], (188 << 16) | 0xFF00);
        assert_eq!(mean.unwrap(), vec![0.5, 1.0, 0.0]);
        assert!(!acc.summed);
    }

    #[test]
    fn input_names() {
        assert_eq!(Input::Demo.name(), "demo");
        assert_eq!(Input::Path("/a/b/c.swc".into()).name(), "c.swc");
        assert_eq!(Input::Prebuilt("/a/b/c.gtscene".into()).name(), "c.gtscene");
    }
}
