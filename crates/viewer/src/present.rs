//! From a rendered [`Frame`] to window pixels.
//!
//! The render thread packs a frame once into softbuffer's `0x00RRGGBB` words (sRGB-encoded);
//! the UI thread only copies them to the window, upscaled nearest neighbour, which costs one
//! load and store per window pixel (about 1 ms for a megapixel on this machine's cores).
//!
//! Packing encodes through a table of [`LUT_SIZE`] entries instead of the exact curve (three
//! `powf` per pixel cost more than a fast frame's tracing); a value within 1/(2·LUT_SIZE) of a
//! byte boundary may round to the neighbouring byte. That is for the screen only: screenshots
//! encode the linear frame exactly (`Frame::to_srgb8`), as `gtubes render` does.

use std::sync::OnceLock;

use gtubes_render::Frame;
use rayon::prelude::*;

/// Entries of the display encoding table over linear [0, 1].
pub const LUT_SIZE: usize = 1 << 14;

fn lut() -> &'static [u8] {
    static LUT: OnceLock<Vec<u8>> = OnceLock::new();
    LUT.get_or_init(|| {
        (0..LUT_SIZE)
            .map(|i| gtubes_math::srgb::linear_to_srgb8(i as f32 / (LUT_SIZE - 1) as f32))
            .collect()
    })
}

/// Linear value to an sRGB byte through the table (clamped; NaN gives 0).
#[inline]
pub fn srgb8_fast(v: f32, table: &[u8]) -> u8 {
    // `as usize` saturates: negatives and NaN give 0, large values clamp below.
    let i = (v * (LUT_SIZE - 1) as f32 + 0.5) as usize;
    table[i.min(LUT_SIZE - 1)]
}

/// An sRGB image in softbuffer's pixel format, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Packed {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `0x00RRGGBB` per pixel, `width × height` of them.
    pub pixels: Vec<u32>,
}

impl Packed {
    /// Encodes a linear frame to sRGB (by table, for display) and packs it.
    pub fn from_frame(frame: &Frame) -> Packed {
        Self::from_linear(frame.width, frame.height, &frame.rgb, 1.0)
    }

    /// Packs linear RGB (`3·width·height` floats) multiplied by `scale` (1/samples for an
    /// accumulated sum).
    /// In parallel (on the current rayon pool) over blocks of pixels.
    pub fn from_linear(width: u32, height: u32, rgb: &[f32], scale: f32) -> Packed {
        const CHUNK: usize = 4096;
        let t = lut();
        let mut pixels = vec![0u32; rgb.len() / 3];
        pixels
            .par_chunks_mut(CHUNK)
            .zip(rgb.par_chunks(3 * CHUNK))
            .for_each(|(out, rgb)| {
                for (o, c) in out.iter_mut().zip(rgb.chunks_exact(3)) {
                    let [r, g, b] = [c[0], c[1], c[2]].map(|v| srgb8_fast(v * scale, t) as u32);
                    *o = (r << 16) | (g << 8) | b;
                }
            });
        Packed {
            width,
            height,
            pixels,
        }
    }

    /// A `width × height` image of one colour (`0x00RRGGBB`).
    pub fn solid(width: u32, height: u32, color: u32) -> Packed {
        Packed {
            width,
            height,
            pixels: vec![color; width as usize * height as usize],
        }
    }

    /// 8-bit RGB, three bytes per pixel, for PNG.
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|&p| [(p >> 16) as u8, (p >> 8) as u8, p as u8])
            .collect()
    }

    /// Copies the image into `dst` (`dw × dh`, row-major), scaled nearest neighbour: destination
    /// pixel (x, y) takes source pixel (x·w/dw, y·h/dh), so an image rendered at 1/s of the
    /// window's resolution fills it in s × s blocks.
    pub fn blit_nearest(&self, dst: &mut [u32], dw: u32, dh: u32) {
        debug_assert_eq!(dst.len(), dw as usize * dh as usize);
        if self.width == 0 || self.height == 0 {
            dst.fill(0);
            return;
        }
        // Source column of each destination column, computed once per blit, not per pixel.
        let cols: Vec<u32> = (0..dw)
            .map(|x| ((x as u64 * self.width as u64) / dw as u64) as u32)
            .collect();
        for (y, row) in dst.chunks_exact_mut(dw as usize).enumerate() {
            let sy = (y as u64 * self.height as u64 / dh as u64) as usize;
            let src = &self.pixels[sy * self.width as usize..(sy + 1) * self.width as usize];
            for (d, &sx) in row.iter_mut().zip(&cols) {
                *d = src[sx as usize];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packs_srgb_words() {
        let mut f = Frame::new(2, 1);
        f.rgb = vec![1.0, 0.0, 0.0, 0.0, 0.5, 1.0];
        let p = Packed::from_frame(&f);
        assert_eq!(p.pixels[0], 0x00FF0000);
        // linear 0.5 is sRGB 188
        assert_eq!(p.pixels[1], (188 << 8) | 0xFF);
        assert_eq!(p.to_rgb8(), vec![255, 0, 0, 0, 188, 255]);
    }

    #[test]
    fn table_encoding_is_within_one_step_of_the_curve() {
        let t = lut();
        for i in 0..=100_000 {
            let v = i as f32 / 100_000.0;
            let exact = gtubes_math::srgb::linear_to_srgb8(v) as i32;
            assert!((srgb8_fast(v, t) as i32 - exact).abs() <= 1, "{v}");
        }
        assert_eq!(srgb8_fast(f32::NAN, t), 0);
        assert_eq!(srgb8_fast(-1.0, t), 0);
        assert_eq!(srgb8_fast(7.0, t), 255);
        assert_eq!(srgb8_fast(f32::INFINITY, t), 255);
    }

    #[test]
    fn nearest_upscale_makes_blocks() {
        let p = Packed {
            width: 2,
            height: 2,
            pixels: vec![1, 2, 3, 4],
        };
        let mut dst = vec![0; 4 * 4];
        p.blit_nearest(&mut dst, 4, 4);
        assert_eq!(dst, vec![1, 1, 2, 2, 1, 1, 2, 2, 3, 3, 4, 4, 3, 3, 4, 4]);
        // Identity and a non-integer ratio stay in bounds.
        let mut same = vec![0; 4];
        p.blit_nearest(&mut same, 2, 2);
        assert_eq!(same, p.pixels);
        let mut odd = vec![0; 3 * 5];
        p.blit_nearest(&mut odd, 3, 5);
        assert_eq!(odd[0], 1);
        assert_eq!(odd[14], 4);
    }
}
