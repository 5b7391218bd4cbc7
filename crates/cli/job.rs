//! What the commands share around the library: the worker pool, the BVH build with progress,
//! and the [`Report`](gtubes_request::Report) that prints notes and shows slow stages.

use anyhow::{Context, Result};
use gtubes_tubes::TubeSet;

/// Notes and warnings on stderr, slow stages as a spinner.
pub struct Stderr;

impl gtubes_request::Report for Stderr {
    type Stage = crate::progress::Stage;
    fn stage(&self, message: String) -> crate::progress::Stage {
        crate::progress::Stage::new(message)
    }
    fn note(&self, message: &str) {
        if crate::dist::quiet() {
            return;
        }
        eprintln!("gtubes: note: {message}");
    }
    fn warning(&self, message: &str) {
        if crate::dist::quiet() {
            return;
        }
        eprintln!("gtubes: warning: {message}");
    }
}

/// Runs `f` on a rayon pool of `threads` workers (all cores by default).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            anyhow::bail!("--threads must be at least 1");
        }
        b = b.num_threads(n);
    }
    Ok(b.build().context("cannot start worker threads")?.install(f))
}

/// Builds the scene, showing progress for big inputs.
pub fn build_scene(tubes: &TubeSet) -> gtubes_scene::Scene {
    let _stage =
        crate::progress::Stage::new(format!("building the BVH over {} links", tubes.len()));
    gtubes_scene::Scene::build(tubes)
}

/// What a command renders: the plain tube scene (no context: the tube-only path, unchanged), or
/// the world of tubes, context meshes and clips.
pub enum Built {
    Tubes(Box<gtubes_scene::Scene>),
    World(Box<gtubes_world::World>),
    /// The plain tube scene in the compact layout (`--layout`).
    Compact(Box<gtubes_scene::CompactScene>),
}

/// Builds the scene for `tubes` and the loaded context meshes (the tube scene alone when the
/// request has no context), and adds the meshes' materials to `settings`.
pub fn build(
    req: &gtubes_request::Request,
    tubes: &TubeSet,
    meshes: Vec<gtubes_world::ContextMesh>,
    settings: &mut gtubes_render::RenderSettings,
) -> Result<Built> {
    if req
        .layout
        .is_compact(tubes, gtubes_request::layout::physical_memory())
    {
        if !req.context.is_empty() || req.volume.is_some() {
            anyhow::bail!(
                "the compact layout renders the plain tube scene: not with --mesh, --clip or \
                 --volume (use --layout f32)"
            );
        }
        let _stage = crate::progress::Stage::new(format!(
            "building the compact scene over {} links",
            tubes.len()
        ));
        return Ok(Built::Compact(Box::new(gtubes_scene::CompactScene::build(
            tubes,
        )?)));
    }
    assemble(req, build_scene(tubes), meshes, settings)
}

/// [`build`] for a scene already built (a prebuilt `.gtscene`).
pub fn assemble(
    req: &gtubes_request::Request,
    scene: gtubes_scene::Scene,
    meshes: Vec<gtubes_world::ContextMesh>,
    settings: &mut gtubes_render::RenderSettings,
) -> Result<Built> {
    if req.context.is_empty() {
        return Ok(Built::Tubes(Box::new(scene)));
    }
    let tube_materials = gtubes_render::Traceable::material_count(&scene);
    settings.materials = req.context.materials(
        std::mem::take(&mut settings.materials),
        tube_materials,
        req.render.material,
    );
    Ok(Built::World(Box::new(req.context.world(scene, meshes)?)))
}

/// `scene` with the volume and slices of `v` (see `LoadedVolumeScene::around`: the slices'
/// material is added to `settings`); secondary rays see `scene` itself.
pub fn with_volume<S: gtubes_render::Traceable>(
    scene: S,
    v: gtubes_request::volume::LoadedVolumeScene,
    settings: &mut gtubes_render::RenderSettings,
) -> gtubes_scene::WithVolume<S> {
    v.around(scene, None, settings)
}

/// The world with the volume and slices of `v`; secondary rays see the world's own
/// secondary view (its unclipped twin with `--clip-shadows whole`) with the volume.
pub fn world_with_volume(
    world: gtubes_world::World,
    v: gtubes_request::volume::LoadedVolumeScene,
    settings: &mut gtubes_render::RenderSettings,
) -> gtubes_scene::WithVolume<gtubes_world::World> {
    let twin = world.secondary_twin();
    v.around(world, twin, settings)
}

/// Bytes of memory the system can give now: `MemAvailable` of /proc/meminfo (Linux); `None`
/// where that is unknown.
fn memory_available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Fails, before anything is loaded, when the buffers of a `width` × `height` image
/// (`extra_per_pixel` bytes of outputs beside the render's own buffers) need more memory than
/// is available: a clear message naming `--size` and the bytes, not an allocation abort
/// mid-render. Where the available memory is unknown, 2³¹ pixels is the limit.
pub fn check_image_memory(width: u32, height: u32, extra_per_pixel: u64) -> Result<()> {
    let pixels = width as u64 * height as u64;
    let render = gtubes_render::Buffers::bytes_for(width, height);
    let need = render.saturating_add(pixels.saturating_mul(extra_per_pixel));
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    match memory_available() {
        Some(avail) if need > avail => anyhow::bail!(
            "--size {width}x{height} needs {need} bytes ({:.1} GiB: {} B per pixel for the \
             render, {extra_per_pixel} for the outputs) but only {avail} bytes ({:.1} GiB) of \
             memory are available",
            gib(need),
            render / pixels.max(1),
            gib(avail)
        ),
        None if pixels > 1 << 31 => anyhow::bail!(
            "--size {width}x{height} is {pixels} pixels ({need} bytes of buffers); the limit is \
             2^31 pixels"
        ),
        _ => Ok(()),
    }
}

/// The camera of `req` for `tubes` (fitted to everything drawn: the tubes' bounds, radii
/// included, the bounds the BVH will have, computed without it; the context meshes' boxes; the
/// volume's box when it is drawn, else its slices' pieces of it), then
/// `--min-pixel-width` applied to `tubes` for that camera, so the scene is built once, from the
/// widened tubes.
pub fn camera(
    req: &gtubes_request::Request,
    tubes: &mut TubeSet,
    meshes: &[gtubes_world::ContextMesh],
    volume: Option<&gtubes_request::volume::LoadedVolumeScene>,
) -> Result<gtubes_render::Camera> {
    let (context, outline) = gtubes_request::context::fit_extent(meshes, volume);
    let bounds = gtubes_mesh::tube_bounds(tubes).union(&context);
    let cam = req.camera.camera_with(tubes, bounds, &outline)?;
    let grown = req.widen(tubes, &cam)?;
    if grown > 0 && !crate::dist::quiet() {
        eprintln!(
            "gtubes: note: --min-pixel-width {} widened {grown} of {} points",
            req.render.min_pixel_width,
            tubes.len()
        );
    }
    Ok(cam)
}

/// Opens `input` when it is a prebuilt scene (`.gtscene`), refusing what would change its
/// geometry (style flags, `--min-pixel-width`) or its layout (`--layout` other than the one
/// it was built in; `auto` takes it as it is): that is fixed when `gtubes build` built it.
pub fn open_prebuilt(
    req: &gtubes_request::Request,
    input: &str,
    layout: Option<gtubes_request::layout::Layout>,
) -> Result<Option<gtubes_request::prebuilt::Prebuilt>> {
    if !gtubes_request::prebuilt::is_prebuilt(input) {
        return Ok(None);
    }
    check_prebuilt(req, input)?;
    let p = gtubes_request::prebuilt::open(std::path::Path::new(input))?;
    let built = p.scene.layout();
    if let Some(l) = layout.filter(|&l| l != gtubes_request::layout::Layout::Auto && l != built) {
        anyhow::bail!(
            "{input}: a prebuilt scene in the {} layout, not {}: build it again with `gtubes \
             build --layout {}`",
            built.name(),
            l.name(),
            l.name()
        );
    }
    Ok(Some(p))
}

/// [`assemble`] for a prebuilt scene of either layout (the compact one renders the plain tube
/// scene only, as [`build`] has it).
pub fn assemble_prebuilt(
    req: &gtubes_request::Request,
    scene: gtubes_request::layout::TubeScene,
    meshes: Vec<gtubes_world::ContextMesh>,
    settings: &mut gtubes_render::RenderSettings,
) -> Result<Built> {
    match scene {
        gtubes_request::layout::TubeScene::F32(s) => assemble(req, s, meshes, settings),
        gtubes_request::layout::TubeScene::Compact(c) => {
            if !req.context.is_empty() || req.volume.is_some() {
                anyhow::bail!(
                    "a compact prebuilt scene renders the plain tube scene: not with --mesh, \
                     --clip or --volume (build it with --layout f32)"
                );
            }
            Ok(Built::Compact(Box::new(c)))
        }
    }
}

/// [`open_prebuilt`] for reading a part of the scene (data-parallel MPI): the header and
/// metadata only.
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
pub fn open_prebuilt_file(
    req: &gtubes_request::Request,
    input: &str,
) -> Result<gtubes_request::prebuilt::PrebuiltFile> {
    check_prebuilt(req, input)?;
    Ok(gtubes_request::prebuilt::open_file(std::path::Path::new(
        input,
    ))?)
}

/// The brick index of `input` for a data-parallel rank that reads only its part of it
/// (`gtubes_formats::NativeIndex`): when the request renders the one `.gtubes` file as it lies
/// ([`gtubes_request::Request::plain_input`]: no style rule, sample or transform, and no
/// `--min-pixel-width`, which need the whole set) and the file has an index. `Ok(None)`
/// otherwise: the rank then loads the whole input (the note in `dist::Brick::new` says why).
/// A damaged header, TOC or index is an error.
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
pub fn open_native_index(
    req: &gtubes_request::Request,
) -> Result<Option<gtubes_formats::NativeIndex>> {
    use gtubes_request::Report;
    let Some(path) = req.plain_input() else {
        return Ok(None);
    };
    if req.render.min_pixel_width != 0.0 {
        return Ok(None);
    }
    let Some(ix) = gtubes_formats::NativeIndex::open(path)? else {
        return Ok(None);
    };
    // `style::apply` takes a per-point `*radius*` array as the radii of a file without.
    let radius_array = ix.radius_is_default()
        && ix
            .point_attributes()
            .iter()
            .any(|(n, c)| gtubes_formats::names_a_radius(n, *c));
    if radius_array {
        return Ok(None);
    }
    for w in ix.warnings() {
        Stderr.warning(w);
    }
    Ok(Some(ix))
}

/// What a prebuilt scene cannot honour.
pub fn check_prebuilt(req: &gtubes_request::Request, input: &str) -> Result<()> {
    if req.data.iter().any(|d| d.style.changes_anything()) {
        anyhow::bail!(
            "{input}: a prebuilt scene's geometry and colours are fixed; give the style flags \
             (radius, colour, selection) to `gtubes build`"
        );
    }
    if req.render.min_pixel_width != 0.0 {
        anyhow::bail!(
            "{input}: --min-pixel-width widens the tubes, which a prebuilt scene cannot; give \
             it the input instead"
        );
    }
    Ok(())
}

/// [`camera_prebuilt`] for a scene file read in parts (no context: data mode refuses it).
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
pub fn camera_prebuilt_file(
    req: &gtubes_request::Request,
    p: &gtubes_request::prebuilt::PrebuiltFile,
) -> Result<gtubes_render::Camera> {
    Ok(req
        .camera
        .camera_from(p.file.bounds(), &p.outline, p.centroid)?)
}

/// [`camera`] for a prebuilt scene: the pose `camera` gives for the tubes it was built from.
pub fn camera_prebuilt(
    req: &gtubes_request::Request,
    p: &gtubes_request::prebuilt::Prebuilt,
    meshes: &[gtubes_world::ContextMesh],
    volume: Option<&gtubes_request::volume::LoadedVolumeScene>,
) -> Result<gtubes_render::Camera> {
    let (context, extra) = gtubes_request::context::fit_extent(meshes, volume);
    let bounds = p.bounds().union(&context);
    let mut outline = p.outline.clone();
    outline.extend(extra);
    Ok(req.camera.camera_from(bounds, &outline, p.centroid)?)
}
