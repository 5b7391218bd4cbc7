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
        eprintln!("gtubes: note: {message}");
    }
    fn warning(&self, message: &str) {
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

/// The camera of `req` for `tubes` (fitted to their bounds, radii included: the bounds the BVH
/// will have, computed without it), then `--min-pixel-width` applied to `tubes` for that camera,
/// so the scene is built once, from the widened tubes.
pub fn camera(req: &gtubes_request::Request, tubes: &mut TubeSet) -> Result<gtubes_render::Camera> {
    let cam = req.camera.camera(tubes, gtubes_mesh::tube_bounds(tubes))?;
    let grown = req.widen(tubes, &cam)?;
    if grown > 0 {
        eprintln!(
            "gtubes: note: --min-pixel-width {} widened {grown} of {} points",
            req.render.min_pixel_width,
            tubes.len()
        );
    }
    Ok(cam)
}
