//! Colour maps: the perceptual sequential maps of matplotlib (viridis, magma, inferno, plasma,
//! cividis), Google's turbo and a diverging red–blue map, from the `colorous` tables. The maps
//! are defined in sRGB; `eval` returns linear RGB, which is what the renderers shade with.

/// A named colour map.
#[derive(Clone, Copy)]
pub struct Colormap {
    name: &'static str,
    gradient: colorous::Gradient,
    reversed: bool,
}

impl std::fmt::Debug for Colormap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Colormap({}{})",
            self.name,
            if self.reversed { "_r" } else { "" }
        )
    }
}

/// Names accepted by [`Colormap::by_name`] (append `_r` to reverse any of them).
pub const COLORMAPS: [&str; 9] = [
    "viridis", "magma", "inferno", "plasma", "cividis", "turbo", "coolwarm", "spectral", "greys",
];

impl Colormap {
    /// Looks a map up by name, case-insensitively; `NAME_r` is the reversed map.
    pub fn by_name(name: &str) -> Option<Colormap> {
        let lower = name.to_ascii_lowercase();
        let (base, reversed) = match lower.strip_suffix("_r") {
            Some(b) => (b.to_string(), true),
            None => (lower, false),
        };
        let gradient = match base.as_str() {
            "viridis" => colorous::VIRIDIS,
            "magma" => colorous::MAGMA,
            "inferno" => colorous::INFERNO,
            "plasma" => colorous::PLASMA,
            "cividis" => colorous::CIVIDIS,
            "turbo" => colorous::TURBO,
            // Diverging: blue for low, red for high, as ParaView's "Cool to Warm" reads.
            "coolwarm" | "diverging" | "rdbu" => colorous::RED_BLUE,
            "spectral" => colorous::SPECTRAL,
            "greys" | "grey" | "gray" => colorous::GREYS,
            _ => return None,
        };
        let name = COLORMAPS
            .iter()
            .find(|n| **n == base)
            .copied()
            .unwrap_or("coolwarm");
        // RED_BLUE runs red → blue; flip it so that high values are warm.
        let reversed = reversed ^ (name == "coolwarm");
        Some(Colormap {
            name,
            gradient,
            reversed,
        })
    }

    /// Linear RGB at `t` in [0, 1] (clamped; NaN maps to 0).
    pub fn eval(&self, t: f32) -> [f32; 3] {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } as f64;
        let t = if self.reversed { 1.0 - t } else { t };
        let c = self.gradient.eval_continuous(t);
        [c.r, c.g, c.b].map(srgb_to_linear)
    }
}

pub use gtubes_math::srgb::srgb8_to_linear as srgb_to_linear;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_endpoints() {
        let v = Colormap::by_name("viridis").unwrap();
        // viridis runs from dark purple (#440154) to yellow (#fde725)
        let lo = v.eval(0.0);
        let hi = v.eval(1.0);
        assert!(
            lo[2] > lo[1] && hi[0] > hi[2] && hi[1] > hi[2],
            "{lo:?} {hi:?}"
        );
        let r = Colormap::by_name("VIRIDIS_r").unwrap();
        assert_eq!(r.eval(0.0), hi);
        let cw = Colormap::by_name("coolwarm").unwrap();
        assert!(cw.eval(0.0)[2] > cw.eval(0.0)[0] && cw.eval(1.0)[0] > cw.eval(1.0)[2]);
        assert!(Colormap::by_name("nope").is_none());
        for n in COLORMAPS {
            let m = Colormap::by_name(n).unwrap();
            assert!(m.eval(f32::NAN).iter().all(|c| c.is_finite()));
        }
    }
}
