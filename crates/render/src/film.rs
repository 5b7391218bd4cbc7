//! The rendered frame and its conversion to display pixels.
//!
//! # Tone mapping
//!
//! `to_srgb8_tonemapped` scales linear radiance by `2^exposure` (stops, as in Blender and
//! Mitsuba), maps it to display range with the chosen [`Tonemap`], then applies the sRGB
//! transfer curve (IEC 61966-2-1):
//!
//! * `Clamp`: `min(x, 1)`, what the ray caster and scivis images are designed for;
//! * `Aces`: Narkowicz's 2015 rational fit of the ACES filmic reference rendering transform,
//!   `x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)` per channel: a toe, a soft shoulder that
//!   rolls highlights off instead of clipping them, 1 reached only as x → ∞.

/// One rendered frame: linear RGB and the AOVs, row-major, top row first.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear RGB, 3 floats per pixel (the mean of `samples` frames).
    pub rgb: Vec<f32>,
    /// Distance along the unit primary ray through the pixel centre to the first hit, +inf on
    /// a miss.
    pub depth: Vec<f32>,
    /// Mean world-space unit normal (outward) of the first hit, 3 floats per pixel, 0 on a miss.
    pub normal: Vec<f32>,
    /// Mean base colour (albedo) of the first hit, 3 floats per pixel, 0 on a miss.
    pub albedo: Vec<f32>,
    /// Coverage: 1 − the transmittance left behind the pixel's surfaces (1 on an opaque hit, 0
    /// on a miss, between through transparent tubes), the mean over samples. The colour is
    /// composited over the background with it: `rgb = C + (1 − alpha) · background`, so a
    /// render on a black background is the premultiplied colour `C` (what data-parallel
    /// compositing blends).
    pub alpha: Vec<f32>,
    /// Frames (samples per pixel) accumulated.
    pub samples: u32,
}

/// How linear radiance becomes display values in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Tonemap {
    /// Clip at 1.
    #[default]
    Clamp,
    /// ACES filmic (Narkowicz fit).
    Aces,
}

impl Tonemap {
    /// Maps one linear value.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        let x = x.max(0.0);
        match self {
            Tonemap::Clamp => x.min(1.0),
            Tonemap::Aces => (x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)).min(1.0),
        }
    }
}

impl Frame {
    /// Black frame, all misses.
    pub fn new(width: u32, height: u32) -> Frame {
        let n = width as usize * height as usize;
        Frame {
            width,
            height,
            rgb: vec![0.0; 3 * n],
            depth: vec![f32::INFINITY; n],
            normal: vec![0.0; 3 * n],
            albedo: vec![0.0; 3 * n],
            alpha: vec![0.0; n],
            samples: 0,
        }
    }

    /// sRGB-encoded 8-bit RGB for PNG output (IEC 61966-2-1 transfer curve), values clipped.
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .map(|&v| gtubes_math::srgb::linear_to_srgb8(v))
            .collect()
    }

    /// sRGB 8-bit RGB after exposure (in stops) and tone mapping.
    pub fn to_srgb8_tonemapped(&self, exposure: f32, tonemap: Tonemap) -> Vec<u8> {
        let k = exposure.exp2();
        self.rgb
            .iter()
            .map(|&v| gtubes_math::srgb::linear_to_srgb8(tonemap.apply(v * k)))
            .collect()
    }

    /// Number of pixels whose primary ray hit something.
    pub fn hits(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tone_curves() {
        assert_eq!(Tonemap::Clamp.apply(2.0), 1.0);
        assert_eq!(Tonemap::Aces.apply(0.0), 0.0);
        let (a, b) = (Tonemap::Aces.apply(1.0), Tonemap::Aces.apply(4.0));
        assert!(a > 0.7 && a < 0.85 && b > a && b <= 1.0, "{a} {b}");
        let mut f = Frame::new(1, 1);
        f.rgb = vec![0.25, 0.5, 1.0];
        assert_eq!(
            f.to_srgb8_tonemapped(1.0, Tonemap::Clamp),
            vec![188, 255, 255]
        );
    }
}
