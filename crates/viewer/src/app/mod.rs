//! The event loop: input, scheduling of frames, presenting them. The keys are in [`keys`], the
//! window title in [`title`].
//!
//! Scheduling keeps **one render request in flight**. When a frame comes back the UI looks at
//! the camera it has now and asks for the next frame: at the motion factor while the camera
//! moves (see [`crate::pacing`]), then finer frames once it rests, until a full-resolution frame
//! of the current camera is shown. A frame whose camera generation is outdated is dropped if it
//! is a refinement (the user moved on), and shown if it is a motion frame newer than what is on
//! screen (during a drag every frame is one step behind; dropping those would freeze the view).

use std::num::NonZeroU32;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::mpsc::{channel, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gtubes_render::RenderSettings;
use gtubes_request::volume::LoadedVolumeScene;
use gtubes_world::World;
use winit::application::ApplicationHandler;
use winit::dpi::{PhysicalPosition, PhysicalSize};
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::ModifiersState;
use winit::window::{Window, WindowId};

mod keys;
mod title;

use keys::FlyKeys;
use title::{rebuild_label, TITLE_INTERVAL};

use crate::pacing::{self, FpsCounter, RayRate};
use crate::present::Packed;
use crate::worker::{self, Drawn, RenderRequest, Rendered, Style, ToUi, Tubes};
use crate::{samples_at_rest, InitialView, View, ViewerError, ViewerOptions, RENDERERS};

/// Window background before the first frame (and behind the loading state): dark grey.
const LOADING_BACKGROUND: u32 = 0x0020_2024;
/// Fly key repeat while held (60 Hz).
const FLY_TICK: Duration = Duration::from_millis(16);
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drag {
    Orbit,
    Pan,
}

/// What is on screen.
#[derive(Clone, Copy, Debug)]
struct Shown {
    generation: u64,
    factor: u32,
    samples: u32,
}

struct Gfx {
    window: Rc<Window>,
    surface: softbuffer::Surface<Rc<Window>, Rc<Window>>,
}

struct App {
    opts: ViewerOptions,
    name: String,
    gfx: Option<Gfx>,
    size: (u32, u32),
    settings: RenderSettings,
    // Scene and its state.
    scene: Option<Tubes>,
    /// A prebuilt scene is shown: its radii, colours and widths are fixed (the keys that
    /// would rebuild say so).
    fixed: bool,
    /// A message for the title (a key that cannot act), and since when it shows.
    notice: Option<(String, Instant)>,
    /// When `run` started (the time to the first frame is measured from it).
    started: Instant,
    /// The world around the tubes (meshes, clips) as the keys left it.
    world: Option<World>,
    /// The volume and its slices as the keys left them.
    volume: Option<LoadedVolumeScene>,
    /// Each slice's opacity as given (`H` toggles between it and opaque).
    slice_given: Vec<gtubes_volume::SliceOpacity>,
    /// The slice `[`/`]` move and `H` toggles.
    active_slice: usize,
    /// The clip `,`/`.` move and `X` flips.
    active_clip: usize,
    /// What is rendered: the tubes, or the world and volume composed from the above.
    drawn: Option<Drawn>,
    stage: Option<(String, Instant)>,
    /// The style the scene on screen was built with.
    style: Style,
    /// Style asked for but not yet built.
    pending: Option<Style>,
    /// The colour source the scene on screen shows (`None`: the input's own colours).
    shown_color: Option<String>,
    /// `L`: whether tubes are widened to [`App::min_width`] pixels for the camera at rest.
    widen: bool,
    /// The minimum projected width in pixels `L` switches on.
    min_width: f32,
    /// Colour sources of the input (`K` cycles through them, after the input's own colours).
    sources: Arc<Vec<String>>,
    home: Option<View>,
    view: Option<View>,
    // Frames.
    generation: u64,
    in_flight: bool,
    shown: Option<Shown>,
    image: Option<Packed>,
    /// Linear RGB of the image when it is full resolution (exact screenshots).
    linear: Option<Vec<f32>>,
    frames_shown: u64,
    /// A full-resolution frame was shown.
    full_shown: bool,
    fps: FpsCounter,
    /// Ray rate per entry of [`RENDERERS`]: their costs differ by orders of magnitude.
    rates: Vec<RayRate>,
    last_title: Instant,
    title_dirty: bool,
    // Input.
    last_input: Instant,
    drag: Option<Drag>,
    cursor: Option<PhysicalPosition<f64>>,
    modifiers: ModifiersState,
    fly: FlyKeys,
    last_fly: Instant,
    // Output.
    screenshot: Option<PathBuf>,
    screenshots_taken: u32,
    script_screenshot_done: bool,
    error: Option<ViewerError>,
    render_tx: Sender<RenderRequest>,
    rebuild_tx: Sender<Style>,
    /// The stages of every frame, when [`crate::trace::ENV`] is set.
    trace: Option<crate::trace::Trace>,
}

/// Sets up the threads and runs the event loop until the window closes.
pub fn run(mut opts: ViewerOptions) -> Result<(), ViewerError> {
    let started = Instant::now();
    let event_loop = EventLoop::<ToUi>::with_user_event().build()?;
    let mut pool = rayon::ThreadPoolBuilder::new().thread_name(|i| format!("gtubes-view {i}"));
    if let Some(n) = opts.threads {
        pool = pool.num_threads(n);
    }
    let pool = Arc::new(
        pool.build()
            .map_err(|e| ViewerError::Threads(e.to_string()))?,
    );
    let (render_tx, render_rx) = channel();
    let (rebuild_tx, rebuild_rx) = channel();
    let threads = |e: std::io::Error| ViewerError::Threads(e.to_string());
    worker::spawn_render_thread(pool.clone(), render_rx, event_loop.create_proxy())
        .map_err(threads)?;
    let name = opts.input.name();
    let fixed = matches!(opts.input, worker::Input::Prebuilt(_));
    // The scene thread owns the input (no second copy of caller-given tubes).
    let input = std::mem::replace(&mut opts.input, worker::Input::Demo);
    let context = std::mem::take(&mut opts.context);
    worker::spawn_scene_thread(
        pool,
        input,
        context,
        Style::new(opts.radius_scale),
        rebuild_rx,
        event_loop.create_proxy(),
    )
    .map_err(threads)?;
    let now = Instant::now();
    let mut app = App {
        name,
        size: (opts.width, opts.height),
        settings: RenderSettings {
            renderer: opts.renderer,
            background: opts.background,
            opacity: opts.opacity,
            transparency: opts.transparency,
            ..RenderSettings::default()
        },
        style: Style::new(opts.radius_scale),
        pending: None,
        shown_color: None,
        widen: opts.min_pixel_width > 0.0,
        min_width: if opts.min_pixel_width > 0.0 {
            opts.min_pixel_width
        } else {
            1.0
        },
        sources: Arc::new(Vec::new()),
        opts,
        gfx: None,
        scene: None,
        fixed,
        notice: None,
        started,
        world: None,
        volume: None,
        slice_given: Vec::new(),
        active_slice: 0,
        active_clip: 0,
        drawn: None,
        stage: Some(("starting".into(), now)),
        home: None,
        view: None,
        generation: 0,
        in_flight: false,
        shown: None,
        image: None,
        linear: None,
        frames_shown: 0,
        full_shown: false,
        fps: FpsCounter::default(),
        rates: vec![RayRate::default(); RENDERERS.len() + 1],
        last_title: now,
        title_dirty: true,
        last_input: now,
        drag: None,
        cursor: None,
        modifiers: ModifiersState::empty(),
        fly: FlyKeys::default(),
        last_fly: now,
        screenshot: None,
        screenshots_taken: 0,
        script_screenshot_done: false,
        error: None,
        render_tx,
        rebuild_tx,
        trace: crate::trace::enabled().then(Default::default),
    };
    event_loop.run_app(&mut app)?;
    if let Some(report) = app.trace.as_ref().and_then(|t| t.report()) {
        eprint!("{report}");
    }
    match app.error.take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

impl App {
    fn fail(&mut self, event_loop: &ActiveEventLoop, e: ViewerError) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        event_loop.exit();
    }

    /// The camera (or the settings, or the scene) changed: frames of older generations are
    /// outdated from now on.
    fn changed(&mut self) {
        self.generation += 1;
        self.last_input = Instant::now();
    }

    /// The camera changed less than [`pacing::REST_SECONDS`] ago (held fly keys change it on
    /// every tick; a mouse button held still does not count as motion).
    /// The measured ray rate of the current renderer (the last slot: one not in RENDERERS).
    fn rate(&mut self) -> &mut RayRate {
        let i = self.rate_slot();
        &mut self.rates[i]
    }

    fn rate_slot(&self) -> usize {
        RENDERERS
            .iter()
            .position(|&k| k == self.settings.renderer)
            .unwrap_or(RENDERERS.len())
    }

    fn moving(&self, now: Instant) -> bool {
        self.fly.any() || now.duration_since(self.last_input).as_secs_f64() < pacing::REST_SECONDS
    }

    /// The scene half-diagonal (fly speed unit).
    fn scene_radius(&self) -> f64 {
        self.scene
            .as_ref()
            .map(|s| {
                let b = s.bounds();
                if b.is_empty() {
                    1.0
                } else {
                    0.5 * (b.max - b.min).length() as f64
                }
            })
            .unwrap_or(1.0)
    }

    /// Asks for the next frame when none is in flight and the screen is not final.
    fn schedule(&mut self, now: Instant) {
        if self.in_flight {
            return;
        }
        let (Some(scene), Some(view)) = (self.drawn.clone(), self.view) else {
            return;
        };
        let current = self.shown.filter(|s| s.generation == self.generation);
        let rays_per_second = self.rate().rays_per_second;
        let motion = if let Some(f) = self.opts.motion_factor {
            f.max(1)
        } else if rays_per_second == 0.0 {
            4 // nothing measured yet: a quick first look
        } else {
            pacing::motion_factor(
                self.size.0,
                self.size.1,
                rays_per_second,
                pacing::MOTION_FRAME_SECONDS,
            )
        };
        let mut accumulate = false;
        let motion_frame = self.moving(now);
        if !motion_frame {
            self.rewiden(); // at rest: widen for this camera (a background rebuild)
        }
        let factor = if motion_frame {
            if current.is_some() {
                return; // the latest camera is on screen; refine once it rests
            }
            motion
        } else {
            match current {
                Some(s) if s.factor == 1 => {
                    if s.samples >= samples_at_rest(self.settings.renderer) {
                        return; // converged: nothing left to do until something changes
                    }
                    accumulate = true;
                    1
                }
                Some(s) => pacing::refine_factor(s.factor).min(motion),
                None => motion,
            }
        };
        let (w, h) = pacing::reduced_size(self.size.0, self.size.1, factor);
        let Ok(camera) = view.camera(w, h) else {
            return; // cannot happen for views the orbit produces; keep what is shown
        };
        worker::send(
            &self.render_tx,
            RenderRequest {
                generation: self.generation,
                factor,
                camera,
                settings: self.settings.clone(),
                accumulate,
                motion: motion_frame,
                scene,
                submitted: Instant::now(),
            },
        );
        self.in_flight = true;
        if let Some(t) = &mut self.trace {
            t.submitted(Instant::now());
        }
    }

    /// A frame came back: show it, and ask for the next one at once, before the frame is
    /// blitted and presented (the redraw follows this event), so the pool renders the next
    /// frame while this one goes to the window.
    fn on_frame(&mut self, event_loop: &ActiveEventLoop, r: Rendered) {
        self.take_frame(event_loop, r);
        if !event_loop.exiting() {
            self.schedule(Instant::now());
        }
    }

    fn take_frame(&mut self, event_loop: &ActiveEventLoop, r: Rendered) {
        self.in_flight = false;
        self.rate().add(r.rays, r.seconds);
        if let Some(t) = &mut self.trace {
            t.arrived(r.timing, r.factor, Instant::now());
        }
        let newer = self.shown.is_none_or(|s| r.generation > s.generation);
        let show = r.generation == self.generation || (r.motion && newer);
        if !show {
            return; // a refinement of a camera the user has left
        }
        self.shown = Some(Shown {
            generation: r.generation,
            factor: r.factor,
            samples: r.samples,
        });
        self.image = Some(r.image);
        self.linear = r.linear;
        self.frames_shown += 1;
        let now = Instant::now();
        if self.frames_shown == 1 || (r.factor == 1 && !self.full_shown) {
            // Time to the first frame (a reduced one) and to the first full-resolution one.
            eprintln!(
                "{}: first {}frame {:.3} s after start",
                self.name,
                if r.factor == 1 {
                    "full-resolution "
                } else {
                    ""
                },
                now.duration_since(self.started).as_secs_f64()
            );
            self.full_shown |= r.factor == 1;
        }
        self.fps.tick(now);
        self.title_dirty = true;
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
        // Scripted screenshot: due after N frames, taken from the next final frame.
        let script = &self.opts.script;
        if !self.script_screenshot_done
            && self.screenshot.is_none()
            && script
                .screenshot_after_frames
                .is_some_and(|n| self.frames_shown >= n)
        {
            if let Some(p) = script.screenshot.clone() {
                self.screenshot = Some(p);
                self.script_screenshot_done = true;
            }
        }
        self.try_save_screenshot(event_loop);
        let script = &self.opts.script;
        let due = script
            .exit_after_frames
            .is_some_and(|n| self.frames_shown >= n);
        let waiting = self.screenshot.is_some()
            || (script.screenshot.is_some() && !self.script_screenshot_done);
        if due && !waiting {
            event_loop.exit();
        }
    }

    /// Saves the pending screenshot if a full-resolution frame of the current view is shown.
    fn try_save_screenshot(&mut self, event_loop: &ActiveEventLoop) {
        let final_now = self
            .shown
            .is_some_and(|s| s.generation == self.generation && s.factor == 1);
        let (Some(path), Some(img), true) = (self.screenshot.clone(), &self.image, final_now)
        else {
            return;
        };
        self.screenshot = None;
        let rgb8: Vec<u8> = match &self.linear {
            Some(l) => l
                .iter()
                .map(|&v| gtubes_math::srgb::linear_to_srgb8(v))
                .collect(),
            None => img.to_rgb8(),
        };
        match gtubes_formats::write_png_rgb8(&path, img.width, img.height, &rgb8) {
            Ok(()) => println!("saved {}", path.display()),
            Err(e) if self.opts.script.screenshot.as_ref() == Some(&path) => {
                self.fail(event_loop, ViewerError::Screenshot(e))
            }
            Err(e) => eprintln!("error: {e}"),
        }
    }

    fn next_screenshot_path(&mut self) -> PathBuf {
        loop {
            self.screenshots_taken += 1;
            let p = self
                .opts
                .screenshot_dir
                .join(format!("gtubes-view-{:03}.png", self.screenshots_taken));
            if !p.exists() {
                return p;
            }
        }
    }

    fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        let Some(g) = &mut self.gfx else { return };
        let (w, h) = self.size;
        let (Some(nw), Some(nh)) = (NonZeroU32::new(w), NonZeroU32::new(h)) else {
            return; // minimised
        };
        let t0 = Instant::now();
        let result = g.surface.resize(nw, nh).and_then(|()| {
            let mut buf = g.surface.buffer_mut()?;
            match &self.image {
                Some(img) => img.blit_nearest(&mut buf, w, h),
                None => buf.fill(LOADING_BACKGROUND),
            }
            buf.present()
        });
        if let Some(t) = &mut self.trace {
            t.presented(t0.elapsed().as_secs_f64());
        }
        if let Err(e) = result {
            self.fail(event_loop, ViewerError::Surface(e.to_string()));
        }
    }

    /// Composes what is rendered from the tubes, the world and the volume (no BVH is built:
    /// the world shares the tube scene and the meshes), and outdates the frames on screen.
    pub(super) fn compose(&mut self) {
        let Some(scene) = &self.scene else { return };
        self.drawn = Some(match (&self.world, &self.volume) {
            (Some(w), Some(v)) => {
                let twin = w.secondary_twin();
                Drawn::Volume(Arc::new(v.clone().around(
                    w.clone(),
                    twin,
                    &mut self.settings,
                )))
            }
            (Some(w), None) => Drawn::World(Arc::new(w.clone())),
            (None, _) => scene.drawn(),
        });
        if self.marching() && self.settings.transparency == gtubes_render::Transparency::Off {
            // The march needs the surface sweep (`gtubes render` refuses the combination).
            println!("transparency: auto (off cannot draw the volume)");
            self.settings.transparency = gtubes_render::Transparency::Auto;
        }
        self.generation += 1;
        self.title_dirty = true;
    }

    /// Whether the scene on screen marches a volume.
    pub(super) fn marching(&self) -> bool {
        matches!(&self.drawn, Some(Drawn::Volume(_)))
            && self.volume.as_ref().is_some_and(|v| v.show)
    }

    #[allow(clippy::too_many_arguments)] // the fields of `ToUi::Scene`, unpacked
    fn on_scene(
        &mut self,
        scene: Tubes,
        around: Box<worker::Around>,
        outline: Arc<Vec<([f64; 3], f64)>>,
        style: Style,
        sources: Arc<Vec<String>>,
        shown_color: Option<String>,
        (load, build): (f64, Option<f64>),
    ) {
        let worker::Around {
            world,
            volume,
            materials,
            fit_bounds,
            home,
        } = *around;
        let radius_scale = style.radius_scale;
        let first = self.scene.is_none();
        let m = scene.memory();
        let timing = match build {
            Some(b) => format!("load {load:.2} s, build {b:.2} s"),
            None => format!("prebuilt, mapped in {load:.3} s"),
        };
        eprintln!(
            "{}: {} points, {} links, {:.1} MB; {timing}{}",
            self.name,
            scene.points(),
            scene.links(),
            (m.geometry + m.bvh + m.attributes) as f64 / 1e6,
            if radius_scale != 1.0 {
                format!(" (radius x{radius_scale:.3})")
            } else {
                String::new()
            }
        );
        if first {
            let aspect = self.size.0.max(1) as f64 / self.size.1.max(1) as f64;
            let fovy = self.opts.fovy;
            let fit = |from, up| View::fit(fit_bounds, &outline, from, up, fovy, aspect);
            let home = match (home, self.opts.view) {
                // Resolved and checked by the request; a degenerate pose falls back to the fit.
                (Some(p), _) => View::new(p.eye, p.target, p.up, fovy)
                    .unwrap_or_else(|_| fit([0.0, 0.0, 1.0], [0.0, 1.0, 0.0])),
                (None, InitialView::Fit { from, up }) => fit(from, up),
                (None, InitialView::LookAt { pos, target, up }) => {
                    View::new(pos, target, up, fovy).expect("checked in run")
                }
            };
            self.home = Some(home);
            self.view = Some(home);
        }
        self.scene = Some(scene);
        self.settings.materials = materials;
        if let Some(v) = volume {
            self.slice_given = v.slices.iter().map(|s| s.opacity).collect();
            self.volume = Some(v);
        }
        if let Some(w) = world {
            // A rebuilt tube scene keeps the clips as the keys left them.
            let clips = self.world.as_ref().map(|o| o.clips().to_vec());
            self.world = Some(match clips {
                Some(c) => w.with_clips(c).unwrap_or(w),
                None => w,
            });
        }
        self.compose();
        if self.pending.as_ref() == Some(&style) {
            self.pending = None;
        }
        self.style = style;
        self.shown_color = shown_color;
        self.sources = sources;
        self.stage = self
            .pending
            .as_ref()
            .map(|s| (format!("rebuilding ({})", rebuild_label(s)), Instant::now()));
        self.generation += 1; // new geometry: every frame on screen is outdated
        self.title_dirty = true;
    }
}

impl ApplicationHandler<ToUi> for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        let attrs = Window::default_attributes()
            .with_title(format!("gtubes view - {} - starting", self.name))
            .with_inner_size(PhysicalSize::new(self.opts.width, self.opts.height));
        let window = match event_loop.create_window(attrs) {
            Ok(w) => Rc::new(w),
            Err(e) => return self.fail(event_loop, e.into()),
        };
        let surface = softbuffer::Context::new(window.clone())
            .and_then(|ctx| softbuffer::Surface::new(&ctx, window.clone()));
        match surface {
            Ok(surface) => {
                let s = window.inner_size();
                self.size = (s.width, s.height);
                window.request_redraw();
                self.gfx = Some(Gfx { window, surface });
                self.update_title(Instant::now());
            }
            Err(e) => self.fail(event_loop, ViewerError::Surface(e.to_string())),
        }
    }

    fn user_event(&mut self, event_loop: &ActiveEventLoop, event: ToUi) {
        match event {
            ToUi::Stage(s) => {
                if self.scene.is_none() || self.pending.is_some() {
                    self.stage = Some((s, Instant::now()));
                }
            }
            ToUi::Scene {
                scene,
                context,
                outline,
                style,
                sources,
                shown_color,
                load_seconds,
                build_seconds,
            } => self.on_scene(
                scene,
                context,
                outline,
                style,
                sources,
                shown_color,
                (load_seconds, build_seconds),
            ),
            ToUi::LoadFailed(e) => self.fail(event_loop, e.into()),
            ToUi::ContextFailed(e) => self.fail(event_loop, e.into()),
            ToUi::Frame(r) => self.on_frame(event_loop, r),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::RedrawRequested => self.redraw(event_loop),
            WindowEvent::Resized(s) => {
                if (s.width, s.height) != self.size {
                    self.size = (s.width, s.height);
                    self.changed();
                }
                if let Some(g) = &self.gfx {
                    g.window.request_redraw();
                }
            }
            WindowEvent::ModifiersChanged(m) => self.modifiers = m.state(),
            WindowEvent::Focused(false) => {
                self.drag = None;
                self.fly = FlyKeys::default();
            }
            WindowEvent::KeyboardInput { event, .. } => self.on_key(event_loop, &event),
            WindowEvent::MouseInput { state, button, .. } => {
                self.drag = match (state, button) {
                    (ElementState::Pressed, MouseButton::Left) if self.modifiers.shift_key() => {
                        Some(Drag::Pan)
                    }
                    (ElementState::Pressed, MouseButton::Left) => Some(Drag::Orbit),
                    (ElementState::Pressed, MouseButton::Right | MouseButton::Middle) => {
                        Some(Drag::Pan)
                    }
                    (ElementState::Released, _) => None,
                    _ => self.drag,
                };
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let (Some(drag), Some(last), Some(view)) =
                    (self.drag, self.cursor, &mut self.view)
                {
                    let (dx, dy) = (position.x - last.x, position.y - last.y);
                    match drag {
                        Drag::Orbit => view.orbit(dx, dy),
                        Drag::Pan => view.pan(dx, dy, self.size.1),
                    }
                    self.changed();
                }
                self.cursor = Some(position);
            }
            WindowEvent::CursorLeft { .. } => self.cursor = None,
            WindowEvent::MouseWheel { delta, .. } => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 50.0,
                };
                if let Some(v) = &mut self.view {
                    v.zoom(steps);
                    self.changed();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let now = Instant::now();
        // Fly: move by the time since the last tick (frame-rate independent).
        if self.fly.any() {
            let dt = now.duration_since(self.last_fly).as_secs_f64().min(0.1);
            self.last_fly = now;
            let speed =
                0.5 * self.scene_radius() * if self.modifiers.shift_key() { 4.0 } else { 1.0 };
            let (f, r, u) = self.fly.axes();
            if let Some(v) = &mut self.view {
                v.fly(f * speed * dt, r * speed * dt, u * speed * dt);
                self.changed();
            }
        }
        self.schedule(now);
        // The title: refreshed at most every TITLE_INTERVAL, and ticking while a stage runs.
        let title_due = self.title_dirty || self.stage.is_some();
        if title_due && now.duration_since(self.last_title) >= TITLE_INTERVAL {
            self.update_title(now);
        }
        let title_due = self.title_dirty || self.stage.is_some();
        // Wake-ups: the next fly tick, the moment the camera comes to rest (to refine), the
        // next title refresh. Frames and scenes wake the loop through the proxy.
        let mut wake: Option<Instant> = None;
        let mut at = |t: Instant| wake = Some(wake.map_or(t, |w: Instant| w.min(t)));
        if self.fly.any() {
            at(now + FLY_TICK);
        }
        if !self.in_flight && self.scene.is_some() && self.moving(now) {
            at(self.last_input + Duration::from_secs_f64(pacing::REST_SECONDS));
        }
        if title_due {
            at(self.last_title + TITLE_INTERVAL);
        }
        event_loop.set_control_flow(match wake {
            Some(t) => ControlFlow::WaitUntil(t.max(now + Duration::from_millis(1))),
            None => ControlFlow::Wait,
        });
    }
}
