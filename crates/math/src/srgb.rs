//! The sRGB transfer curve (IEC 61966-2-1). Renderers work in linear RGB; colour tables,
//! per-point colours and PNG files are sRGB.

/// Linear value in [0, 1] (clamped; NaN gives 0) to an sRGB byte, rounded to nearest.
#[inline]
pub fn linear_to_srgb8(v: f32) -> u8 {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// sRGB byte to linear value, by table: colours are decoded for every hit, and a `powf` per
/// channel costs more than a link test.
#[inline]
pub fn srgb8_to_linear(b: u8) -> f32 {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|b| {
            let s = b as f32 / 255.0;
            if s <= 0.04045 {
                s / 12.92
            } else {
                ((s + 0.055) / 1.055).powf(2.4)
            }
        })
    })[b as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve() {
        assert_eq!((linear_to_srgb8(0.0), linear_to_srgb8(1.0)), (0, 255));
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!((srgb8_to_linear(0), srgb8_to_linear(255)), (0.0, 1.0));
        assert!((srgb8_to_linear(188) - 0.5029).abs() < 1e-3);
        for b in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(b)), b);
        }
    }
}
