//! The event loop: input, scheduling of frames, presenting them, the title and the keys.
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
use gtubes_scene::Scene;
use winit::application::ApplicationHandler;
use winit::dpi::{PhysicalPosition, PhysicalSize};
use winit::event::{ElementState, KeyEvent, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, KeyCode, ModifiersState, NamedKey, PhysicalKey};
use winit::window::{Window, WindowId};

use crate::pacing::{self, FpsCounter, RayRate};
use crate::present::Packed;
use crate::worker::{self, RenderRequest, Rendered, Style, ToUi};
use crate::{
    renderer_name, samples_at_rest, transparency_name, InitialView, View, ViewerError,
    ViewerOptions, RENDERERS, TRANSPARENCY,
};

/// Window background before the first frame (and behind the loading state): dark grey.
const LOADING_BACKGROUND: u32 = 0x0020_2024;
/// Title refresh interval while loading, building or rendering.
const TITLE_INTERVAL: Duration = Duration::from_millis(250);
/// Fly key repeat while held (60 Hz).
const FLY_TICK: Duration = Duration::from_millis(16);
/// Radius scale step of `+` and `−`.
const RADIUS_STEP: f32 = 1.25;
/// Opacity step of `O` and `o`.
const OPACITY_STEP: f32 = 1.25;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drag {
    Orbit,
    Pan,
}

/// Which fly keys are held: forward, back, left, right, down, up.
#[derive(Clone, Copy, Debug, Default)]
struct FlyKeys([bool; 6]);

impl FlyKeys {
    fn slot(code: KeyCode) -> Option<usize> {
        Some(match code {
            KeyCode::KeyW => 0,
            KeyCode::KeyS => 1,
            KeyCode::KeyA => 2,
            KeyCode::KeyD => 3,
            KeyCode::KeyQ => 4,
            KeyCode::KeyE => 5,
            _ => return None,
        })
    }
    fn any(&self) -> bool {
        self.0.iter().any(|&k| k)
    }
    /// (forward, right, up) in {−1, 0, 1}.
    fn axes(&self) -> (f64, f64, f64) {
        let k = |i: usize| self.0[i] as i32 as f64;
        (k(0) - k(1), k(3) - k(2), k(5) - k(4))
    }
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
    scene: Option<Arc<Scene>>,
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
}

/// Sets up the threads and runs the event loop until the window closes.
pub fn run(mut opts: ViewerOptions) -> Result<(), ViewerError> {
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
    // The scene thread owns the input (no second copy of caller-given tubes).
    let input = std::mem::replace(&mut opts.input, worker::Input::Demo);
    worker::spawn_scene_thread(
        pool,
        input,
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
        stage: Some(("starting".into(), now)),
        home: None,
        view: None,
        generation: 0,
        in_flight: false,
        shown: None,
        image: None,
        linear: None,
        frames_shown: 0,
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
    };
    event_loop.run_app(&mut app)?;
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
        let (Some(scene), Some(view)) = (self.scene.clone(), self.view) else {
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
            },
        );
        self.in_flight = true;
    }

    fn on_frame(&mut self, event_loop: &ActiveEventLoop, r: Rendered) {
        self.in_flight = false;
        self.rate().add(r.rays, r.seconds);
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
        self.fps.tick(Instant::now());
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

    fn update_title(&mut self, now: Instant) {
        let Some(g) = &self.gfx else { return };
        let mut t = format!("gtubes view - {}", self.name);
        if let Some(s) = &self.scene {
            t += &format!(
                " - {} points, {} links - {}",
                thousands(s.points()),
                thousands(s.links()),
                renderer_name(self.settings.renderer)
            );
            if self.style.radius_scale != 1.0 {
                t += &format!(" - radius x{:.3}", self.style.radius_scale);
            }
            if let Some((w, _)) = self.style.min_width {
                t += &format!(" - min width {w} px");
            }
            if self.settings.opacity < 1.0
                || self.settings.transparency != gtubes_render::Transparency::Auto
            {
                t += &format!(
                    " - opacity {:.2} ({})",
                    self.settings.opacity,
                    transparency_name(self.settings.transparency)
                );
            }
            t += &format!(
                " - {}",
                color_label(self.shown_color.as_deref(), self.style.colormap)
            );
            let rate = self.rates[self.rate_slot()].rays_per_second;
            t += &format!(" - {:.1} fps, {:.1} Mrays/s", self.fps.fps(now), rate / 1e6);
            if let Some(sh) = self.shown {
                if sh.factor > 1 {
                    t += &format!(" - 1/{}", sh.factor);
                }
                if sh.samples > 1 {
                    t += &format!(" - {} spp", sh.samples);
                }
            }
        }
        if let Some((stage, since)) = &self.stage {
            t += &format!(
                " - {stage}... {:.1} s",
                now.duration_since(*since).as_secs_f64()
            );
        }
        g.window.set_title(&t);
        self.last_title = now;
        self.title_dirty = false;
    }

    fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        let Some(g) = &mut self.gfx else { return };
        let (w, h) = self.size;
        let (Some(nw), Some(nh)) = (NonZeroU32::new(w), NonZeroU32::new(h)) else {
            return; // minimised
        };
        let result = g.surface.resize(nw, nh).and_then(|()| {
            let mut buf = g.surface.buffer_mut()?;
            match &self.image {
                Some(img) => img.blit_nearest(&mut buf, w, h),
                None => buf.fill(LOADING_BACKGROUND),
            }
            buf.present()
        });
        if let Err(e) = result {
            self.fail(event_loop, ViewerError::Surface(e.to_string()));
        }
    }

    fn on_key(&mut self, event_loop: &ActiveEventLoop, ev: &KeyEvent) {
        if let PhysicalKey::Code(code) = ev.physical_key {
            if let Some(i) = FlyKeys::slot(code) {
                let ctrl_q = code == KeyCode::KeyQ && self.modifiers.control_key();
                if ev.state == ElementState::Released {
                    self.fly.0[i] = false;
                    return;
                }
                if !ctrl_q {
                    if !self.fly.any() {
                        self.last_fly = Instant::now();
                    }
                    self.fly.0[i] = true;
                    return;
                }
            }
        }
        if ev.state != ElementState::Pressed {
            return;
        }
        match &ev.logical_key {
            Key::Named(NamedKey::Escape) => event_loop.exit(),
            Key::Named(NamedKey::Home) => self.reset_view(),
            Key::Character(c) => match c.to_lowercase().as_str() {
                "q" if self.modifiers.control_key() => event_loop.exit(),
                "f" => self.reset_view(),
                "r" if !ev.repeat => self.next_renderer(),
                "c" if !ev.repeat => self.print_camera(),
                "p" if !ev.repeat => {
                    self.screenshot = Some(self.next_screenshot_path());
                    self.try_save_screenshot(event_loop);
                }
                "+" | "=" => self.rescale(self.wanted().radius_scale * RADIUS_STEP),
                "-" | "_" => self.rescale(self.wanted().radius_scale / RADIUS_STEP),
                "k" if !ev.repeat => self.next_color_source(),
                "l" if !ev.repeat => self.toggle_min_width(),
                "m" if !ev.repeat => self.next_colormap(),
                "t" if !ev.repeat => self.next_transparency(),
                // `o` lowers, `O` (shift) raises the opacity of every tube.
                "o" => self.set_opacity(if c.as_str() == "O" {
                    self.settings.opacity * OPACITY_STEP
                } else {
                    self.settings.opacity / OPACITY_STEP
                }),
                _ => {}
            },
            _ => {}
        }
    }

    fn reset_view(&mut self) {
        if let Some(h) = self.home {
            self.view = Some(h);
            self.changed();
        }
    }

    fn next_renderer(&mut self) {
        let i = RENDERERS
            .iter()
            .position(|&k| k == self.settings.renderer)
            .map_or(0, |i| (i + 1) % RENDERERS.len());
        self.settings.renderer = RENDERERS[i];
        self.title_dirty = true;
        println!("renderer: {}", renderer_name(self.settings.renderer));
        self.changed();
    }

    fn next_transparency(&mut self) {
        let i = TRANSPARENCY
            .iter()
            .position(|&k| k == self.settings.transparency)
            .map_or(0, |i| (i + 1) % TRANSPARENCY.len());
        self.settings.transparency = TRANSPARENCY[i];
        self.title_dirty = true;
        println!(
            "transparency: {}",
            transparency_name(self.settings.transparency)
        );
        self.changed();
    }

    /// Opacity of every tube, a render setting: no rebuild, the next frame shows it.
    fn set_opacity(&mut self, opacity: f32) {
        // Steps of 1.25 from 1 reach 0.8, 0.64, ...; snap back to exactly 1 (opaque, fast).
        let o = if opacity > 0.99 {
            1.0
        } else {
            opacity.max(0.01)
        };
        if o == self.settings.opacity {
            return;
        }
        self.settings.opacity = o;
        self.title_dirty = true;
        println!("opacity: {o:.3}");
        self.changed();
    }

    /// `C`: the camera as `gtubes render` flags (the target is the orbit centre), then the
    /// style state of the scene on screen as flags.
    fn print_camera(&self) {
        if let Some(Ok(cam)) = self.view.map(|v| v.camera(self.size.0, self.size.1)) {
            println!("--size {}x{} {}", self.size.0, self.size.1, cam.to_args());
        }
        println!(
            "{}",
            style_flags(
                self.shown_color.as_deref(),
                &self.style,
                &self.renderer_flag()
            )
        );
    }

    fn renderer_flag(&self) -> String {
        renderer_name(self.settings.renderer)
    }

    /// `L`: minimum projected tube width on or off.
    fn toggle_min_width(&mut self) {
        self.widen = !self.widen;
        if self.widen {
            println!("min pixel width: {} px", self.min_width);
        } else {
            println!("min pixel width: off");
        }
        self.rewiden();
    }

    /// Asks for a rebuild when the widening the scene has (or will have) is not the one for
    /// the current full-resolution camera.
    fn rewiden(&mut self) {
        let want = self.wanted();
        let min_width = if self.widen {
            let Some(Ok(cam)) = self.view.map(|v| v.camera(self.size.0, self.size.1)) else {
                return;
            };
            Some((self.min_width, cam))
        } else {
            None
        };
        if want.min_width != min_width {
            self.restyle(Style { min_width, ..want });
        }
    }

    /// The style the scene will have once pending rebuilds are done.
    fn wanted(&self) -> Style {
        self.pending.clone().unwrap_or_else(|| self.style.clone())
    }

    fn rescale(&mut self, scale: f32) {
        let radius_scale = scale.clamp(1e-3, 1e3);
        self.restyle(Style {
            radius_scale,
            ..self.wanted()
        });
    }

    /// `K`: the input's own colours, then each source of [`Self::sources`], then round again.
    fn next_color_source(&mut self) {
        let want = self.wanted();
        let next = next_source(&self.sources, want.color_by.as_deref());
        println!("colour: {}", next.as_deref().unwrap_or("file"));
        self.restyle(Style {
            color_by: next,
            ..want
        });
    }

    /// `M`: the next map of [`gtubes_render::COLORMAPS`] (used by scalar attributes).
    fn next_colormap(&mut self) {
        let want = self.wanted();
        let colormap = next_colormap(want.colormap);
        println!("colour map: {colormap}");
        self.restyle(Style { colormap, ..want });
    }

    /// Asks the scene thread for a rebuild with `style` (coalesced there with later ones).
    fn restyle(&mut self, style: Style) {
        if self.scene.is_none() && self.pending.is_none() {
            return; // the first build is still running
        }
        if style == self.wanted() {
            return;
        }
        self.stage = Some((
            format!("rebuilding ({})", rebuild_label(&style)),
            Instant::now(),
        ));
        self.pending = Some(style.clone());
        worker::send(&self.rebuild_tx, style);
        self.title_dirty = true;
    }

    fn on_scene(
        &mut self,
        scene: Arc<Scene>,
        outline: Arc<Vec<([f64; 3], f64)>>,
        style: Style,
        sources: Arc<Vec<String>>,
        shown_color: Option<String>,
        (load, build): (f64, f64),
    ) {
        let radius_scale = style.radius_scale;
        let first = self.scene.is_none();
        let m = scene.memory();
        eprintln!(
            "{}: {} points, {} links, {:.1} MB; load {:.2} s, build {:.2} s{}",
            self.name,
            scene.points(),
            scene.links(),
            (m.geometry + m.bvh + m.attributes) as f64 / 1e6,
            load,
            build,
            if radius_scale != 1.0 {
                format!(" (radius x{radius_scale:.3})")
            } else {
                String::new()
            }
        );
        if first {
            let home = match self.opts.view {
                InitialView::Fit { from, up } => View::fit(
                    scene.bounds(),
                    &outline,
                    from,
                    up,
                    self.opts.fovy,
                    self.size.0.max(1) as f64 / self.size.1.max(1) as f64,
                ),
                InitialView::LookAt { pos, target, up } => {
                    View::new(pos, target, up, self.opts.fovy).expect("checked in run")
                }
            };
            self.home = Some(home);
            self.view = Some(home);
        }
        self.scene = Some(scene);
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
                outline,
                style,
                sources,
                shown_color,
                load_seconds,
                build_seconds,
            } => self.on_scene(
                scene,
                outline,
                style,
                sources,
                shown_color,
                (load_seconds, build_seconds),
            ),
            ToUi::LoadFailed(e) => self.fail(event_loop, e.into()),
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

/// The colour source after `current` in the cycle file colours → `sources`... → file colours.
fn next_source(sources: &[String], current: Option<&str>) -> Option<String> {
    let i = match current {
        None => 0,
        Some(c) => sources.iter().position(|s| s == c).map_or(0, |i| i + 1),
    };
    sources.get(i).cloned()
}

/// The colour map after `current` in [`gtubes_render::COLORMAPS`], round again at the end.
fn next_colormap(current: &str) -> &'static str {
    let maps = &gtubes_render::COLORMAPS;
    let i = maps.iter().position(|m| *m == current).map_or(0, |i| i + 1);
    maps[i % maps.len()]
}

/// Title text for the colouring shown: `colour file, map viridis`, `colour fa, map magma`.
fn color_label(shown: Option<&str>, colormap: &str) -> String {
    format!("colour {}, map {colormap}", shown.unwrap_or("file"))
}

/// What a rebuild is for, in the title while it runs.
fn rebuild_label(s: &Style) -> String {
    let mut l = format!(
        "radius x{:.3}, {}",
        s.radius_scale,
        color_label(s.color_by.as_deref(), s.colormap)
    );
    if let Some((w, _)) = s.min_width {
        l += &format!(", min width {w} px");
    }
    l
}

/// The style state as `gtubes render` flags (`C`): colour source (omitted for the input's own
/// colours), map, radius scale, minimum width and renderer.
fn style_flags(shown: Option<&str>, s: &Style, renderer: &str) -> String {
    let mut f = String::new();
    if let Some(by) = shown {
        f += &format!("--color-by {by} ");
    }
    f += &format!(
        "--colormap {} --radius-scale {} --renderer {renderer}",
        s.colormap, s.radius_scale
    );
    if let Some((w, _)) = s.min_width {
        f += &format!(" --min-pixel-width {w}");
    }
    f
}

/// 1234567 -> "1,234,567".
fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::with_capacity(s.len() + s.len() / 3);
    for (i, c) in s.chars().enumerate() {
        if i > 0 && i % 3 == s.len() % 3 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_separators() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(1234567), "1,234,567");
    }

    #[test]
    fn colour_keys_cycle() {
        let src = vec!["fa".to_string(), "direction".to_string()];
        assert_eq!(next_source(&src, None).as_deref(), Some("fa"));
        assert_eq!(next_source(&src, Some("fa")).as_deref(), Some("direction"));
        assert_eq!(next_source(&src, Some("direction")), None);
        assert_eq!(next_source(&[], None), None);
        assert_eq!(next_colormap("viridis"), "magma");
        let last = gtubes_render::COLORMAPS[gtubes_render::COLORMAPS.len() - 1];
        assert_eq!(next_colormap(last), "viridis");
    }

    #[test]
    fn fly_axes() {
        let mut k = FlyKeys::default();
        k.0[FlyKeys::slot(KeyCode::KeyW).unwrap()] = true;
        k.0[FlyKeys::slot(KeyCode::KeyA).unwrap()] = true;
        k.0[FlyKeys::slot(KeyCode::KeyE).unwrap()] = true;
        assert_eq!(k.axes(), (1.0, -1.0, 1.0));
        assert!(FlyKeys::slot(KeyCode::KeyR).is_none());
    }
}
