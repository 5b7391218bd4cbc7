//! The interactive gtubes viewer: a window (winit 0.30 + softbuffer 0.4, no GPU) showing the
//! CPU renderers of `gtubes-render`, with orbit, pan, zoom and fly controls.
//!
//! The event loop only handles input and copies finished frames to the window. Loading, the BVH
//! build and rendering run on worker threads over one rayon pool ([`worker`]); while the camera
//! moves, frames are rendered at a reduced resolution picked from the measured ray rate and
//! refined to full resolution when it rests ([`pacing`]). The controls are listed in the crate
//! README and in [`CONTROLS`].
//!
//! ```no_run
//! use gtubes_viewer::{run, Input, ViewerOptions};
//! let mut opts = ViewerOptions::new(Input::Demo);
//! opts.width = 800;
//! opts.height = 600;
//! run(opts).expect("viewer");
//! ```
//!
//! `run` must be called on the main thread (winit's rule on every platform it supports) and at
//! most once per process.
#![deny(missing_docs)]

mod app;
pub mod orbit;
pub mod pacing;
pub mod present;
pub mod trace;
pub mod worker;

use std::path::PathBuf;

pub use orbit::View;
pub use worker::{Context, Input};

use gtubes_render::{CameraError, RendererKind, Transparency};

/// The renderers `R` cycles through, in order. One place to extend when `gtubes-render` gains a
/// [`RendererKind`] variant.
pub const RENDERERS: &[RendererKind] = &[
    RendererKind::Raycast,
    RendererKind::Scivis,
    RendererKind::PathTracer,
];

/// Samples per pixel a resting view accumulates before the viewer stops rendering: the ray
/// caster is exact with one; scivis' shadows and occlusion and the path tracer's noise converge
/// over passes.
pub fn samples_at_rest(kind: RendererKind) -> u32 {
    match kind {
        RendererKind::Raycast => 1,
        RendererKind::Scivis => 64,
        _ => 1024,
    }
}

/// The transparency modes `T` cycles through.
pub const TRANSPARENCY: [Transparency; 4] = [
    Transparency::Auto,
    Transparency::Exact,
    Transparency::Csg,
    Transparency::Off,
];

/// Display name of a transparency mode (window title, messages): the CLI's names.
pub fn transparency_name(t: Transparency) -> &'static str {
    match t {
        Transparency::Auto => "auto",
        Transparency::Exact => "exact",
        Transparency::Csg => "csg",
        Transparency::Off => "off",
    }
}

/// Display name of a renderer (window title, messages).
pub fn renderer_name(kind: RendererKind) -> String {
    format!("{kind:?}").to_lowercase()
}

/// The controls, as listed in the crate README (and `gtubes view --help` in short).
pub const CONTROLS: &str = "\
  left drag            orbit around the target
  right/middle drag,
  shift + left drag    pan
  wheel                zoom (dolly towards the target)
  W A S D / Q E        fly forward, left, back, right / down, up (hold shift: 4x faster)
  R                    next renderer
  + / -                radius x1.25 / /1.25 (the BVH is rebuilt in the background)
  K                    next colour source: file colours, each attribute, direction, type, line
  M                    next colour map (viridis, magma, ..., greys) for scalar attributes
  L                    minimum tube width on/off (--min-pixel-width, 1 px by default; the
                       tubes are widened for the camera whenever it comes to rest)
  O / shift+O          opacity of every tube /1.25 / x1.25 (composited exactly, no seams)
  T                    transparency: auto -> exact -> csg (the paper's reference) -> off
  P                    screenshot (PNG, full resolution)
  C                    print the camera (target: the orbit centre) and the style as options
  V                    volume on/off (--volume; the slices stay)
  N                    next slice is the active one
  ] / [, PgUp / PgDn   active slice one voxel along its normal (shift: ten; no BVH rebuild)
  H                    active slice hides what lies behind it / shows it through
  G                    next clip plane (--clip plane:...) is the active one
  . / ,                active clip plane along its normal (shift: ten steps)
  X                    flip the active clip plane
  Home / F             reset the view
  Esc / Ctrl+Q         quit";

/// How the first view is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InitialView {
    /// Fitted to the scene bounds (as `gtubes render` without camera options: the tight fit of
    /// `gtubes_render::Fit::tight`), seen from this direction (centre towards the eye);
    /// `[0, 0, 1]` with up y is the default.
    Fit {
        /// Direction from the scene centre towards the eye.
        from: [f64; 3],
        /// Up vector (a named view's: z for sagittal and coronal).
        up: [f64; 3],
    },
    /// An explicit pinhole camera (the `--camera-pos/--camera-target/--camera-up` convention).
    LookAt {
        /// Eye position.
        pos: [f64; 3],
        /// Point looked at (and orbited around).
        target: [f64; 3],
        /// Up vector, not parallel to the view direction.
        up: [f64; 3],
    },
}

/// Scripted runs, for tests and batch screenshots: count frames shown and act at a count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Script {
    /// After this many frames were shown, save the next full-resolution frame of the current
    /// view to `screenshot`.
    pub screenshot_after_frames: Option<u64>,
    /// Where the scripted screenshot goes (PNG).
    pub screenshot: Option<PathBuf>,
    /// Close the window after this many frames were shown (and after a scripted screenshot
    /// that is due was saved).
    pub exit_after_frames: Option<u64>,
}

/// Everything [`run`] needs. Build with [`ViewerOptions::new`] and set fields; new fields get
/// defaults, so callers keep compiling.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct ViewerOptions {
    /// What to show.
    pub input: Input,
    /// Window width in physical pixels (default 1024).
    pub width: u32,
    /// Window height in physical pixels (default 768).
    pub height: u32,
    /// First view (and the one Home/F returns to).
    pub view: InitialView,
    /// Vertical field of view in degrees (default 40, the peers' fitted view).
    pub fovy: f64,
    /// Renderer at start.
    pub renderer: RendererKind,
    /// Opacity of every tube at start (multiplies per-point opacity; `O`/`o` change it).
    pub opacity: f32,
    /// Transparency mode at start (`T` cycles).
    pub transparency: Transparency,
    /// Background colour, linear RGB.
    pub background: [f32; 3],
    /// Radius scale at start (1 = as loaded).
    pub radius_scale: f32,
    /// Minimum projected tube width in pixels (`--min-pixel-width`; 0: off at start). `L`
    /// toggles it (1 pixel when 0 was given); the scene is widened for the camera at rest.
    pub min_pixel_width: f32,
    /// Reduction factor while the camera moves; `None` picks it from the measured ray rate
    /// (see [`pacing`]), `Some(1)` always renders at full resolution.
    pub motion_factor: Option<u32>,
    /// Rendering and build threads; `None` = all cores.
    pub threads: Option<usize>,
    /// Folder for `P` screenshots (`gtubes-view-001.png`, ...), default the working directory.
    pub screenshot_dir: PathBuf,
    /// Scripted actions (tests).
    pub script: Script,
    /// Meshes, clips and a volume with slices beside the tubes (default none).
    pub context: Context,
}

impl ViewerOptions {
    /// Defaults for `input`: 1024x768, fitted view from +z, fovy 40, ray casting.
    pub fn new(input: Input) -> ViewerOptions {
        ViewerOptions {
            input,
            width: 1024,
            height: 768,
            view: InitialView::Fit {
                from: [0.0, 0.0, 1.0],
                up: [0.0, 1.0, 0.0],
            },
            min_pixel_width: 0.0,
            fovy: 40.0,
            renderer: RendererKind::default(),
            opacity: 1.0,
            transparency: Transparency::Auto,
            background: [0.0, 0.0, 0.0],
            radius_scale: 1.0,
            motion_factor: None,
            threads: None,
            screenshot_dir: PathBuf::from("."),
            script: Script::default(),
            context: Context::default(),
        }
    }
}

/// Why the viewer could not run, or what ended it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewerError {
    /// Neither `DISPLAY` nor `WAYLAND_DISPLAY` (nor `WAYLAND_SOCKET`) is set: there is no
    /// window system to open a window on.
    #[error("cannot open a window: no display (DISPLAY/WAYLAND_DISPLAY unset)")]
    NoDisplay,
    /// The display could not be reached, or the event loop failed (winit's message, without
    /// the location in winit's sources that it starts with; kept as text, not as a source
    /// error, so that error chains do not print that location again).
    #[error("cannot run the window system event loop: {0}")]
    EventLoop(String),
    /// The window could not be created (winit's message, as for [`ViewerError::EventLoop`]).
    #[error("cannot create the window: {0}")]
    Window(String),
    /// The window's pixel buffer failed.
    #[error("cannot draw into the window: {0}")]
    Surface(String),
    /// The input could not be read.
    #[error(transparent)]
    Load(#[from] gtubes_formats::FormatError),
    /// The context (meshes, clips, volume, slices) could not be loaded or joined.
    #[error(transparent)]
    Context(#[from] gtubes_request::RequestError),
    /// The initial camera is unusable.
    #[error("bad initial camera: {0}")]
    Camera(#[from] CameraError),
    /// Worker threads could not be started.
    #[error("cannot start worker threads: {0}")]
    Threads(String),
    /// A scripted screenshot could not be written.
    #[error("cannot save the screenshot: {0}")]
    Screenshot(gtubes_formats::FormatError),
    /// Bad options (window size, ...).
    #[error("{0}")]
    Options(String),
}

/// Opens the window and runs until it is closed. Returns at once with an error for a missing
/// input file or bad options, before any window opens; load errors found later close the
/// window and are returned.
pub fn run(opts: ViewerOptions) -> Result<(), ViewerError> {
    if opts.width == 0 || opts.height == 0 {
        return Err(ViewerError::Options(format!(
            "window size {}x{} is empty",
            opts.width, opts.height
        )));
    }
    if let Input::Path(p) | Input::Prebuilt(p) = &opts.input {
        use gtubes_formats::{ErrorKind, FormatError, Location};
        std::fs::metadata(p).map_err(|e| {
            FormatError::new(p.display().to_string(), Location::None, ErrorKind::Io(e))
        })?;
    }
    if let Input::Prebuilt(p) = &opts.input {
        if opts.radius_scale != 1.0 || opts.min_pixel_width != 0.0 {
            return Err(ViewerError::Options(format!(
                "{}: a prebuilt scene's radii are fixed: no radius scale or minimum pixel width \
                 (give them to `gtubes build`)",
                p.display()
            )));
        }
    }
    if let InitialView::LookAt { pos, target, up } = opts.view {
        View::new(pos, target, up, opts.fovy)?;
    } else {
        gtubes_render::Camera::look_at(
            [0.0, 0.0, 1.0],
            [0.0; 3],
            [0.0, 1.0, 0.0],
            opts.fovy,
            1,
            1,
        )?;
    }
    check_display()?;
    app::run(opts)
}

/// Fails with [`ViewerError::NoDisplay`] where winit would find no window system: on Linux and
/// the BSDs it needs `WAYLAND_DISPLAY`, `WAYLAND_SOCKET` or `DISPLAY` (the same variables it
/// reads), and its own error names one of its source files.
fn check_display() -> Result<(), ViewerError> {
    if cfg!(all(
        unix,
        not(any(
            target_os = "macos",
            target_os = "ios",
            target_os = "android"
        ))
    )) && ["WAYLAND_DISPLAY", "WAYLAND_SOCKET", "DISPLAY"]
        .iter()
        .all(|v| std::env::var_os(v).is_none())
    {
        return Err(ViewerError::NoDisplay);
    }
    Ok(())
}

impl From<winit::error::EventLoopError> for ViewerError {
    fn from(e: winit::error::EventLoopError) -> Self {
        ViewerError::EventLoop(os_message(&e))
    }
}

impl From<winit::error::OsError> for ViewerError {
    fn from(e: winit::error::OsError) -> Self {
        ViewerError::Window(os_message(&e))
    }
}

/// A winit error's message without the `os error at FILE:LINE: ` prefix winit puts before it
/// (a path in its own sources, of no use to a user).
fn os_message(e: &impl std::fmt::Display) -> String {
    let s = e.to_string();
    match s.strip_prefix("os error at ") {
        Some(rest) => match rest.find(": ") {
            Some(i) => rest[i + 2..].to_string(),
            None => s,
        },
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::os_message;

    #[test]
    fn winit_locations_are_dropped() {
        assert_eq!(
            os_message(&"os error at /x/winit/src/linux/mod.rs:788: Failed to open connection"),
            "Failed to open connection"
        );
        assert_eq!(os_message(&"exit code 3"), "exit code 3");
    }
}

/// Runs the README's examples as doctests, so they cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
