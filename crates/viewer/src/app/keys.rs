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
        let renderer = renderer_name(self.settings.renderer);
        println!(
            "{}",
            style_flags(self.shown_color.as_deref(), &self.style, &renderer)
        );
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
    pub(super) fn restyle(&mut self, style: Style) {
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
