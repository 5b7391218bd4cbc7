//! `gtubes.Scene`: tubes styled, merged and built once, through `gtubes_request` (the CLI's
//! path: `Request::load_given` for arrays, `Request::load` for a scene file), and rendered by
//! the CLI's renderers into numpy arrays.

use std::sync::{Arc, Mutex};

use gtubes_formats::Loaded;
use gtubes_render::{Buffers, Frame, SurfaceMode};
use gtubes_request::info::FileInfo;
use gtubes_request::volume::LoadedVolumeScene;
use gtubes_request::{DataSpec, Overrides, RenderRequest, Report, Request};
use gtubes_scene::Traceable;
use gtubes_tubes::TubeSet;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::camera::{self, Camera};
use crate::error;
use crate::options::{self, Accept, Options};
use crate::run::interruptible;
use crate::tubes::{Source, Tubes};

/// Emits `msg` as a Python `UserWarning`.
pub fn warn(py: Python<'_>, msg: &str) -> PyResult<()> {
    py.import("warnings")?
        .call_method1("warn", (format!("gtubes: {msg}"),))?;
    Ok(())
}

/// Collects the library's notes and warnings (from worker threads) to emit as Python warnings.
#[derive(Default)]
struct Collect(Mutex<Vec<String>>);

impl Report for Collect {
    type Stage = ();
    fn stage(&self, _: String) {}
    fn note(&self, m: &str) {
        self.0
            .lock()
            .expect("not poisoned")
            .push(format!("note: {m}"));
    }
    fn warning(&self, m: &str) {
        self.0.lock().expect("not poisoned").push(m.to_string());
    }
}

impl Collect {
    fn emit(self, py: Python<'_>) -> PyResult<()> {
        for m in self.0.into_inner().expect("not poisoned") {
            warn(py, &m)?;
        }
        Ok(())
    }
}

/// A scene: one or more ``Tubes`` styled with the CLI's style options, merged, and built once
/// (the BVH); then rendered from any camera.
///
/// ``Scene(tubes_or_list, **style)``: the style keywords are the CLI's flags with ``_`` for
/// ``-`` (``radius=``, ``radius_scale=``, ``radius_by=``, ``radius_range=``, ``color_by=``
/// (an attribute, ``"direction"``, ``"type"``, ``"line"``), ``colormap=``, ``color_range=``,
/// ``color=``, ``types=``, ``opacity_by=``, ``opacity_range=``, ``opacity_tf=``,
/// ``emission_by=``, ``emission_range=``, and ``opacity=`` of the data); render keywords
/// (``renderer=``, ``spp=``, ...) given here are the defaults of every render. A scene file's
/// context (``[[mesh]]``, ``[[clip]]``, ``[volume]``, ``[[slice]]``) is loaded and drawn as
/// ``gtubes render`` draws it (the same composition, camera fit and AOVs).
#[pyclass(frozen, subclass, module = "gtubes._gtubes")]
pub struct Scene {
    req: Request,
    defaults: Options,
    pub tubes: Arc<TubeSet>,
    scene: Arc<gtubes_scene::Scene>,
    /// The meshes and clips around the tubes (a scene file's `[[mesh]]`, `[[clip]]`) or just
    /// the tubes when there is a volume only: the CLI's composition, `None` without context.
    world: Option<gtubes_world::World>,
    /// The volume and slices (a scene file's `[volume]`, `[[slice]]`).
    volume: Option<LoadedVolumeScene>,
    /// What the fitted camera frames beside the tubes (meshes, the volume or its slices).
    extent: (gtubes_math::Aabb, Vec<([f64; 3], f64)>),
    file: Option<FileInfo>,
    label: String,
    /// Frame and accumulation memory kept between renders (80 MB at 1024²: allocating it per
    /// frame costs page faults comparable to the render, as `gtubes bench` notes); a render
    /// that finds it in use by another thread allocates its own.
    buffers: Mutex<Buffers>,
}

/// The `Tubes` in `obj` (one, or a list or tuple of them).
fn items(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Py<Tubes>>> {
    if let Ok(t) = obj.cast::<Tubes>() {
        return Ok(vec![t.clone().unbind()]);
    }
    let mut out = Vec::new();
    for (k, x) in obj.try_iter()?.enumerate() {
        let x = x?;
        let t = x.cast::<Tubes>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "item {k}: expected gtubes.Tubes, got {}",
                x.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
        out.push(t.clone().unbind());
    }
    if out.is_empty() {
        return Err(error::value("Scene: no tubes given"));
    }
    Ok(out)
}

/// Bytes of memory the system can give now (`MemAvailable`, Linux), if known.
fn memory_available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Refuses an image whose buffers do not fit in memory (a `MemoryError`, not an abort).
fn check_memory((w, h): (u32, u32)) -> PyResult<()> {
    let need = Buffers::bytes_for(w, h).saturating_add(w as u64 * h as u64 * 16);
    let limit = memory_available().unwrap_or(1 << 34);
    if need > limit {
        return Err(pyo3::exceptions::PyMemoryError::new_err(format!(
            "size=({w}, {h}) needs {need} bytes of image buffers; {limit} bytes are available"
        )));
    }
    Ok(())
}

impl Scene {
    /// Renders one frame with the scene's defaults and `kwargs`; `spp_one` for the depth AOV
    /// (the centre ray's, the same for any number of samples).
    fn frame<T: Send>(
        &self,
        py: Python<'_>,
        camera: &Camera,
        size: (u32, u32),
        kwargs: Option<&Bound<'_, PyDict>>,
        spp_one: bool,
        take: impl FnOnce(&Frame) -> T + Send,
    ) -> PyResult<T> {
        let o = options::parse(kwargs, Accept::Render)?;
        let mut req = self.req.clone();
        req.apply(&o.render);
        let given = |f: &str| o.given.iter().chain(&self.defaults.given).any(|g| g == f);
        gtubes_request::check_used(req.render.renderer, given).map_err(error::request)?;
        if spp_one {
            req.render.spp = Some(1);
            req.render.time_limit = None;
        }
        let size = camera::size(size)?;
        check_memory(size)?;
        let cam = camera.at(size)?;
        let mut settings = req.settings(&cam).map_err(error::request)?;
        let widen = req.render.min_pixel_width > 0.0;
        let scene = self.scene.clone();
        let tubes = self.tubes.clone();
        let threads = o.threads.or(self.defaults.threads);
        let out = interruptible(py, threads, |cancel| {
            let widened = if widen {
                let mut t = (*tubes).clone();
                if let Err(e) = req.widen(&mut t, &cam) {
                    return Some(Err(error::request(e).to_string()));
                }
                Some(t)
            } else {
                None
            };
            let mut own;
            let mut shared = self.buffers.try_lock().ok();
            let b: &mut Buffers = match shared.as_deref_mut() {
                Some(b) => b,
                None => {
                    own = Buffers::default();
                    &mut own
                }
            };
            let Some(world) = &self.world else {
                let owned;
                let scene: &gtubes_scene::Scene = match &widened {
                    Some(t) => {
                        owned = gtubes_scene::Scene::build(t);
                        &owned
                    }
                    None => &scene,
                };
                return draw(scene, &cam, &settings, b, cancel).map(|r| r.map(take));
            };
            // The CLI's composition (`gtubes render`): the world around the tubes (rebuilt
            // around the widened ones), its meshes' materials, the volume around the world.
            let world = match widened {
                Some(t) => match world.with_tubes(gtubes_scene::Scene::build(&t)) {
                    Ok(w) => w,
                    Err(e) => return Some(Err(e.to_string())),
                },
                None => world.clone(),
            };
            settings.materials = req.context.materials(
                std::mem::take(&mut settings.materials),
                world.tubes().material_count(),
                req.render.material,
            );
            match &self.volume {
                None => draw(&world, &cam, &settings, b, cancel).map(|r| r.map(take)),
                Some(v) => {
                    let twin = world.secondary_twin();
                    let s = v.clone().around(world, twin, &mut settings);
                    draw(&s, &cam, &settings, b, cancel).map(|r| r.map(take))
                }
            }
        })?;
        out.map_err(error::value)
    }
}

/// One frame of `scene` (any of the composed scene types), its settings checked first.
fn draw<'b, S: Traceable>(
    scene: &S,
    cam: &gtubes_render::Camera,
    settings: &gtubes_render::RenderSettings,
    b: &'b mut Buffers,
    cancel: &std::sync::atomic::AtomicBool,
) -> Option<Result<&'b Frame, String>> {
    if let Err(e) = settings.check(scene) {
        return Some(Err(e.to_string()));
    }
    let f = gtubes_render::render_cancellable(scene, cam, settings, b, |_, _| {}, cancel)?;
    Some(Ok(f))
}

#[pymethods]
impl Scene {
    #[new]
    #[pyo3(signature = (tubes, **style))]
    fn new(
        py: Python<'_>,
        tubes: &Bound<'_, PyAny>,
        style: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Scene> {
        let list = items(tubes)?;
        let o = options::parse(style, Accept::StyleAndRender)?;
        let report = Collect::default();
        let render_only = Overrides {
            style: Default::default(),
            ..o.render.clone()
        };
        let first = list[0].get();
        let (req, given, label, file) = match (&first.source, list.len()) {
            (Source::SceneFile(path, req), 1) => {
                // As `gtubes render scene.toml --radius 2`: the typed values replace the file's.
                let mut req = (**req).clone();
                let mut typed = first.style.clone();
                merge_style(&mut typed, &o.style);
                req.apply(&Overrides {
                    style: typed,
                    ..o.render.clone()
                });
                if let Some(a) = o.data_opacity.or(first.opacity) {
                    req.data.iter_mut().for_each(|d| d.opacity = a);
                }
                (req, None, path.clone(), None)
            }
            _ => {
                let mut data = Vec::new();
                let mut given: Vec<Loaded> = Vec::new();
                for (k, t) in list.iter().enumerate() {
                    let t = t.get();
                    if let Source::SceneFile(p, _) = &t.source {
                        return Err(error::value(format!(
                            "{p}: a scene file must be the only item of a Scene"
                        )));
                    }
                    let label = if list.len() == 1 {
                        t.label()
                    } else {
                        format!("tubes[{k}] ({})", t.label())
                    };
                    let mut d = DataSpec::new(&label);
                    t.style.apply(&mut d.style);
                    o.style.apply(&mut d.style);
                    d.opacity = o.data_opacity.or(t.opacity).unwrap_or(1.0);
                    data.push(d);
                    given.push((*t.loaded).clone());
                }
                let mut req = Request {
                    scene_file: None,
                    data,
                    camera: Default::default(),
                    render: RenderRequest::default(),
                    context: Default::default(),
                    notes: Vec::new(),
                    volume: None,
                    layout: Default::default(),
                };
                req.apply(&render_only);
                let file = (list.len() == 1).then(|| gtubes_request::info::describe(&first.loaded));
                let label = if list.len() == 1 {
                    first.label()
                } else {
                    format!("{} tube sets", list.len())
                };
                (req, Some(given), label, file)
            }
        };
        for n in &req.notes {
            warn(py, n)?;
        }
        let (tubes, scene, world, volume, extent) = interruptible(py, o.threads, |_| {
            let run = || -> Result<_, gtubes_request::RequestError> {
                let l = match given {
                    Some(g) => req.load_given(g, &report)?,
                    None => req.load(&report)?,
                };
                // The context through the request's loaders, joined as `gtubes render` does.
                let meshes = req.context.load_meshes(&report)?;
                let volume = match &req.volume {
                    Some(v) => Some(v.load(&report)?),
                    None => None,
                };
                let extent = gtubes_request::context::fit_extent(&meshes, volume.as_ref());
                let scene = gtubes_scene::Scene::build(&l.tubes);
                if req.context.is_empty() && volume.is_none() {
                    return Ok((l.tubes, Arc::new(scene), None, None, extent));
                }
                let world = req.context.world(scene, meshes)?;
                Ok((l.tubes, world.tubes_shared(), Some(world), volume, extent))
            };
            Some(run())
        })?
        .map_err(error::request)?;
        report.emit(py)?;
        Ok(Scene {
            req,
            defaults: o,
            tubes: Arc::new(tubes),
            scene,
            world,
            volume,
            extent,
            file,
            label,
            buffers: Mutex::new(Buffers::default()),
        })
    }

    /// Renders an image: (H, W, 4) float32, linear RGB composited over the background (as the
    /// CLI's ``.npy``/``.exr`` output) and alpha = 1 where the pixel's centre ray hits a tube,
    /// 0 where it misses. Rows from the top. ``**settings``: the CLI's render flags
    /// (``renderer="raycast"|"scivis"|"pathtracer"``, ``spp=``, ``seed=``, ``time_limit=``,
    /// ``light=[...]``, ``ao_samples=``, ``material=``, ``opacity=``, ``transparency=``,
    /// ``background=``, ``min_pixel_width=``, ``threads=``, ...). The GIL is released and
    /// Ctrl+C interrupts it.
    #[pyo3(signature = (camera, size=(1024, 768), **settings))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        size: (u32, u32),
        settings: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (w, h, rgba) = self.frame(py, camera, size, settings, false, |f| {
            let mut rgba = Vec::with_capacity(f.depth.len() * 4);
            for (c, d) in f.rgb.chunks_exact(3).zip(&f.depth) {
                rgba.extend_from_slice(c);
                rgba.push(if d.is_finite() { 1.0 } else { 0.0 });
            }
            (f.width as usize, f.height as usize, rgba)
        })?;
        let a = Array3::from_shape_vec((h, w, 4), rgba).map_err(|e| error::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// (H, W) float32: distance along each pixel's centre ray to the first hit, inf on a miss
    /// (the CLI's ``--depth``, bit for bit).
    #[pyo3(signature = (camera, size=(1024, 768), **settings))]
    fn depth<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        size: (u32, u32),
        settings: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (shape, v) = self.frame(py, camera, size, settings, true, |f| {
            ((f.height as usize, f.width as usize), f.depth.clone())
        })?;
        let a = Array2::from_shape_vec(shape, v).map_err(|e| error::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// (H, W, 3) float32 mean world-space unit normal of the first hit (0 on a miss), as
    /// ``--normal``.
    #[pyo3(signature = (camera, size=(1024, 768), **settings))]
    fn normal<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        size: (u32, u32),
        settings: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (shape, v) = self.frame(py, camera, size, settings, false, |f| {
            ((f.height as usize, f.width as usize, 3), f.normal.clone())
        })?;
        let a = Array3::from_shape_vec(shape, v).map_err(|e| error::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// (H, W, 3) float32 mean base colour of the first hit (0 on a miss), as ``--albedo``.
    #[pyo3(signature = (camera, size=(1024, 768), **settings))]
    fn albedo<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        size: (u32, u32),
        settings: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (shape, v) = self.frame(py, camera, size, settings, false, |f| {
            ((f.height as usize, f.width as usize, 3), f.albedo.clone())
        })?;
        let a = Array3::from_shape_vec(shape, v).map_err(|e| error::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// (H, W) float32: exterior surfaces of the union each centre ray crosses (entries plus
    /// exits), as ``--surface-count`` (``transparency="csg"`` counts with the paper's CSG
    /// traversal, anything else with the sweep).
    #[pyo3(signature = (camera, size=(1024, 768), transparency=None))]
    fn surface_count<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        size: (u32, u32),
        transparency: Option<&str>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let mode = match transparency.map(str::to_ascii_lowercase).as_deref() {
            Some("csg") => SurfaceMode::Csg,
            None | Some("auto" | "exact" | "off") => SurfaceMode::Sweep,
            Some(t) => {
                return Err(error::value(format!(
                    "transparency: `{t}` is not one of auto, exact, csg, off"
                )))
            }
        };
        let size = camera::size(size)?;
        let cam = camera.at(size)?;
        let scene = self.scene.clone();
        let counts = interruptible(py, self.defaults.threads, |_| {
            Some(match (&self.world, &self.volume) {
                (None, _) => gtubes_render::surface_counts(&*scene, &cam, mode),
                (Some(w), None) => gtubes_render::surface_counts(w, &cam, mode),
                (Some(w), Some(v)) => {
                    let mut settings = gtubes_render::RenderSettings::default();
                    let s = v.clone().around(w.clone(), None, &mut settings);
                    gtubes_render::surface_counts(&s, &cam, mode)
                }
            })
        })?;
        let a = Array2::from_shape_vec((size.1 as usize, size.0 as usize), counts)
            .map_err(|e| error::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// The camera the CLI uses for this scene without camera flags (a scene file's
    /// ``[camera]``, else the tight fit from +z), for an image of ``size``.
    #[pyo3(signature = (size=(1024, 768)))]
    fn camera(&self, size: (u32, u32)) -> PyResult<Camera> {
        let mut req = self.req.camera.clone();
        req.size = camera::size(size)?;
        let bounds = gtubes_mesh::tube_bounds(&self.tubes).union(&self.extent.0);
        Camera::resolve_with(&req, &self.tubes, bounds, &self.extent.1)
    }

    /// The description ``gtubes info --json`` prints, as a dict with the same keys.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut v = gtubes_request::info::summary(&self.label, &self.tubes, &self.scene.memory());
        if let Some(f) = &self.file {
            f.add_to(&mut v);
        }
        py.import("json")?.call_method1("loads", (v.to_string(),))
    }

    /// Number of links.
    #[getter]
    fn n_links(&self) -> usize {
        self.tubes.stats().links
    }

    /// Number of control points.
    fn __len__(&self) -> usize {
        self.tubes.len()
    }

    /// ((xmin, ymin, zmin), (xmax, ymax, zmax)) of the scene (radii included); None if empty.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let b = self.scene.bounds();
        if b.is_empty() {
            return Ok(None);
        }
        Some(PyTuple::new(py, [b.min.to_array(), b.max.to_array()])).transpose()
    }

    /// Opens the interactive viewer window on this scene (where a display exists; raises
    /// ``RuntimeError`` otherwise) and returns when it is closed. ``size``: the window.
    #[pyo3(signature = (size=(1024, 768), camera=None))]
    fn show(&self, py: Python<'_>, size: (u32, u32), camera: Option<&Camera>) -> PyResult<()> {
        let mut opts = gtubes_viewer::ViewerOptions::new(gtubes_viewer::Input::Tubes {
            tubes: self.tubes.clone(),
            name: self.label.clone(),
        });
        (opts.width, opts.height) = camera::size(size)?;
        opts.renderer = self.req.render.renderer.kind();
        opts.opacity = self.req.render.opacity;
        opts.transparency = self.req.render.transparency.mode();
        opts.background = self.req.render.background;
        opts.threads = self.defaults.threads;
        opts.context = gtubes_viewer::Context {
            spec: self.req.context.clone(),
            volume: self.req.volume.clone(),
            materials: self.req.materials().iter().map(|m| m.material()).collect(),
            base_material: self.req.render.material,
            pose: None,
        };
        if opts.context.materials.is_empty() {
            opts.context.materials = gtubes_viewer::Context::default().materials;
        }
        if let Some(c) = camera {
            opts.view = gtubes_viewer::InitialView::LookAt {
                pos: [c.pos.0, c.pos.1, c.pos.2],
                target: [c.target.0, c.target.1, c.target.2],
                up: [c.up.0, c.up.1, c.up.2],
            };
            opts.fovy = c.fovy;
        }
        py.detach(|| gtubes_viewer::run(opts))
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(error::chain(&e)))
    }

    fn __repr__(&self) -> String {
        let s = self.tubes.stats();
        format!(
            "gtubes.Scene({} points, {} links, from {})",
            s.points, s.links, self.label
        )
    }
}

/// `o` over `base`: each style value given in `o` replaces `base`'s.
fn merge_style(base: &mut gtubes_request::StyleOverrides, o: &gtubes_request::StyleOverrides) {
    macro_rules! m {
        ($($f:ident),*) => { $( if o.$f.is_some() { base.$f = o.$f.clone(); } )* };
    }
    m!(
        radius,
        radius_scale,
        radius_by,
        radius_range,
        color_by,
        colormap,
        color_range,
        color,
        types,
        opacity_by,
        opacity_range,
        opacity_tf,
        emission_by,
        emission_range
    );
}
