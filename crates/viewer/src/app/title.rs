//! The window title: the scene, the renderer, the rates and the colouring, refreshed at most
//! every [`TITLE_INTERVAL`] (and ticking while a stage such as a rebuild runs).

use std::time::{Duration, Instant};

use super::App;
use crate::worker::Style;
use crate::{renderer_name, transparency_name};

/// Title refresh interval while loading, building or rendering.
pub(super) const TITLE_INTERVAL: Duration = Duration::from_millis(250);
/// How long a notice (a key that cannot act) stays in the title.
const NOTICE_SECONDS: Duration = Duration::from_secs(5);
impl App {
    pub(super) fn update_title(&mut self, now: Instant) {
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
        if let Some((n, since)) = &self.notice {
            if now.duration_since(*since) < NOTICE_SECONDS {
                t += &format!(" - {n}");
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
}

/// Title text for the colouring shown: `colour file, map viridis`, `colour fa, map magma`.
fn color_label(shown: Option<&str>, colormap: &str) -> String {
    format!("colour {}, map {colormap}", shown.unwrap_or("file"))
}

/// What a rebuild is for, in the title while it runs.
pub(super) fn rebuild_label(s: &Style) -> String {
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
pub(super) fn style_flags(shown: Option<&str>, s: &Style, renderer: &str) -> String {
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
}
