//! The keys: what each one does to the view, the render settings or the scene's style (see
//! the README's table). Fly keys only set flags here; the event loop moves the camera.

use std::time::Instant;

use winit::event::{ElementState, KeyEvent};
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::{Key, KeyCode, NamedKey, PhysicalKey};

use super::title::{rebuild_label, style_flags};
use super::App;
use crate::worker::{self, Style};
use crate::{renderer_name, transparency_name, RENDERERS, TRANSPARENCY};

/// Radius scale step of `+` and `−`.
const RADIUS_STEP: f32 = 1.25;
/// Opacity step of `O` and `o`.
const OPACITY_STEP: f32 = 1.25;

/// Which fly keys are held: forward, back, left, right, down, up.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct FlyKeys(pub(super) [bool; 6]);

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
    pub(super) fn any(&self) -> bool {
        self.0.iter().any(|&k| k)
    }
    /// (forward, right, up) in {−1, 0, 1}.
    pub(super) fn axes(&self) -> (f64, f64, f64) {
        let k = |i: usize| self.0[i] as i32 as f64;
        (k(0) - k(1), k(3) - k(2), k(5) - k(4))
    }
}

impl App {
    pub(super) fn on_key(&mut self, event_loop: &ActiveEventLoop, ev: &KeyEvent) {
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
        // Slice and clip moves by physical key: `[` with shift is `{` on many layouts.
        let ten = if self.modifiers.shift_key() {
            10.0
        } else {
            1.0
        };
        if let PhysicalKey::Code(code) = ev.physical_key {
            match code {
                KeyCode::BracketLeft | KeyCode::PageDown => return self.move_slice(-ten),
                KeyCode::BracketRight | KeyCode::PageUp => return self.move_slice(ten),
                KeyCode::Comma => return self.move_clip(-ten),
                KeyCode::Period => return self.move_clip(ten),
                _ => {}
            }
        }
        match &ev.logical_key {
            Key::Named(NamedKey::Escape) => event_loop.exit(),
            Key::Named(NamedKey::Home) => self.reset_view(),
            Key::Named(NamedKey::PageUp) => self.move_slice(ten),
            Key::Named(NamedKey::PageDown) => self.move_slice(-ten),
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
                "v" if !ev.repeat => self.toggle_volume(),
                "n" if !ev.repeat => self.next_slice(),
                "h" if !ev.repeat => self.toggle_slice_hides(),
                "g" if !ev.repeat => self.next_clip(),
                "x" if !ev.repeat => self.flip_clip(),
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

    /// `V`: the volume on or off (the slices stay).
    fn toggle_volume(&mut self) {
        let Some(v) = &mut self.volume else {
            println!("volume: none loaded (give --volume FILE)");
            return;
        };
        v.show = !v.show;
        println!("volume: {}", if v.show { "on" } else { "off" });
        self.compose();
    }

    /// `N`: the next slice becomes the active one.
    fn next_slice(&mut self) {
        let Some(v) = &self.volume else {
            println!("slice: none (give --volume FILE --slice SPEC)");
            return;
        };
        if v.slices.is_empty() {
            println!("slice: none (give --slice SPEC)");
            return;
        }
        self.active_slice = (self.active_slice + 1) % v.slices.len();
        let s = &v.slices[self.active_slice];
        println!(
            "slice {}: {}",
            self.active_slice,
            gtubes_request::volume::slice_label(s.plane())
        );
    }

    /// `[` / `]` (PageDown / PageUp): the active slice `voxels` voxels along its normal. Only
    /// the plane changes: no BVH is built, the accumulation restarts.
    fn move_slice(&mut self, voxels: f64) {
        let i = self.active_slice;
        let Some(s) = self.volume.as_ref().and_then(|v| v.slices.get(i)) else {
            println!("slice: none (give --volume FILE --slice SPEC)");
            return;
        };
        let v = self.volume.as_ref().expect("a slice has a volume");
        match gtubes_request::volume::moved_slice(s, v.medium.volume(), voxels) {
            Ok(moved) => {
                println!(
                    "slice {i}: {}",
                    gtubes_request::volume::slice_label(moved.plane())
                );
                self.volume.as_mut().expect("checked").slices[i] = moved;
                self.compose();
            }
            Err(e) => println!("slice {i}: not moved: {e}"),
        }
    }

    /// `H`: whether the active slice hides what lies behind it (opaque), or shows it through
    /// (its given opacity, or 0.5 when it was given opaque).
    fn toggle_slice_hides(&mut self) {
        use gtubes_volume::SliceOpacity;
        let i = self.active_slice;
        let given = self
            .slice_given
            .get(i)
            .copied()
            .unwrap_or(SliceOpacity::Constant(1.0));
        let Some(s) = self.volume.as_mut().and_then(|v| v.slices.get_mut(i)) else {
            println!("slice: none (give --volume FILE --slice SPEC)");
            return;
        };
        let see_through = if given == SliceOpacity::Constant(1.0) {
            SliceOpacity::Constant(0.5)
        } else {
            given
        };
        s.opacity = if s.is_opaque() {
            see_through
        } else {
            SliceOpacity::Constant(1.0)
        };
        let hides = s.is_opaque();
        println!(
            "slice {i}: {}",
            if hides {
                "hides what lies behind it"
            } else {
                "shows what lies behind it"
            }
        );
        self.compose();
    }

    /// The plane clips' indices.
    fn plane_clips(&self) -> Vec<usize> {
        self.world.as_ref().map_or(Vec::new(), |w| {
            (0..w.clips().len())
                .filter(|&k| w.clips()[k].flipped().is_some())
                .collect()
        })
    }

    /// `G`: the next clip plane becomes the active one.
    fn next_clip(&mut self) {
        let planes = self.plane_clips();
        if planes.is_empty() {
            println!("clip: no clip plane (give --clip plane:X,Y,Z:NX,NY,NZ)");
            return;
        }
        let next = planes
            .iter()
            .copied()
            .find(|&k| k > self.active_clip)
            .unwrap_or(planes[0]);
        self.active_clip = next;
        println!("clip {next}: active");
    }

    /// The active clip plane's index, if there is one.
    fn active_plane(&mut self) -> Option<usize> {
        let planes = self.plane_clips();
        if planes.is_empty() {
            println!("clip: no clip plane (give --clip plane:X,Y,Z:NX,NY,NZ)");
            return None;
        }
        if !planes.contains(&self.active_clip) {
            self.active_clip = planes[0];
        }
        Some(self.active_clip)
    }

    /// Replaces clip `k` of the world (no BVH is built).
    fn set_clip(&mut self, k: usize, clip: gtubes_world::Clip, what: &str) {
        let Some(w) = &self.world else { return };
        let mut clips = w.clips().to_vec();
        clips[k] = clip;
        match w.with_clips(clips) {
            Ok(w) => {
                self.world = Some(w);
                println!("clip {k}: {what}");
                self.compose();
            }
            Err(e) => println!("clip {k}: not changed: {e}"),
        }
    }

    /// `,` / `.`: the active clip plane along its normal by `steps` steps: one voxel of the
    /// volume, or a hundredth of the scene's half-diagonal without a volume.
    fn move_clip(&mut self, steps: f64) {
        let Some(k) = self.active_plane() else { return };
        let step = match &self.volume {
            Some(v) => {
                let s = v.medium.volume().voxel_size();
                s[0].min(s[1]).min(s[2])
            }
            None => 0.01 * self.scene_radius(),
        };
        let w = self.world.as_ref().expect("a clip has a world");
        let moved = w.clips()[k].moved((steps * step) as f32).expect("a plane");
        let what = match moved.shape {
            gtubes_world::ClipShape::Plane { point: p, .. } => {
                format!("through {:.3}, {:.3}, {:.3}", p.x, p.y, p.z)
            }
            _ => String::new(),
        };
        self.set_clip(k, moved, &what);
    }

    /// `X`: the active clip plane removes the other side.
    fn flip_clip(&mut self) {
        let Some(k) = self.active_plane() else { return };
        let w = self.world.as_ref().expect("a clip has a world");
        let flipped = w.clips()[k].flipped().expect("a plane");
        self.set_clip(k, flipped, "flipped");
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
        let mut i = TRANSPARENCY
            .iter()
            .position(|&k| k == self.settings.transparency)
            .map_or(0, |i| (i + 1) % TRANSPARENCY.len());
        if TRANSPARENCY[i] == gtubes_render::Transparency::Off && self.marching() {
            println!("transparency: off is skipped: the volume is composited by the surface sweep");
            i = (i + 1) % TRANSPARENCY.len();
        }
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
        let renderer = renderer_name(self.settings.renderer);
        println!(
            "{}",
            style_flags(self.shown_color.as_deref(), &self.style, &renderer)
        );
    }

    /// `L`: minimum projected tube width on or off.
    fn toggle_min_width(&mut self) {
        if self.refuse_fixed("min pixel width") {
            return;
        }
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
    pub(super) fn rewiden(&mut self) {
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
        if self.refuse_fixed("radius") {
            return;
        }
        let radius_scale = scale.clamp(1e-3, 1e3);
        self.restyle(Style {
            radius_scale,
            ..self.wanted()
        });
    }

    /// `K`: the input's own colours, then each source of [`Self::sources`], then round again.
    fn next_color_source(&mut self) {
        if self.refuse_fixed("colour source") {
            return;
        }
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
        if self.refuse_fixed("colour map") {
            return;
        }
        let want = self.wanted();
        let colormap = next_colormap(want.colormap);
        println!("colour map: {colormap}");
        self.restyle(Style { colormap, ..want });
    }

    /// For a prebuilt scene, whose radii, colours and widths are fixed: says that `what`
    /// cannot change (stderr and the title) and returns true.
    fn refuse_fixed(&mut self, what: &str) -> bool {
        if !self.fixed {
            return false;
        }
        let n = format!("{what}: fixed in a prebuilt scene");
        eprintln!(
            "{}: {n} (give it to `gtubes build`, or view the input instead)",
            self.name
        );
        self.notice = Some((n, Instant::now()));
        self.title_dirty = true;
        true
    }

    /// Asks the scene thread for a rebuild with `style` (coalesced there with later ones).
    pub(super) fn restyle(&mut self, style: Style) {
        if self.fixed || (self.scene.is_none() && self.pending.is_none()) {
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

#[cfg(test)]
mod tests {
    use super::*;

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
