/// One rendered frame: linear RGB and the depth AOV, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear RGB, 3 floats per pixel.
    pub rgb: Vec<f32>,
    /// Distance along the unit primary ray to the first hit, +inf on a miss.
    pub depth: Vec<f32>,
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
        }
    }

    /// sRGB-encoded 8-bit RGB for PNG output (IEC 61966-2-1 transfer curve).
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .map(|&v| gtubes_math::srgb::linear_to_srgb8(v))
            .collect()
    }

    /// Number of pixels whose primary ray hit something.
    pub fn hits(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }
}
