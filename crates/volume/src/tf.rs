//! The volume's transfer function: value → (linear RGB colour, extinction per world unit).
//!
//! A value window `[lo, hi]` (default: the 2nd–98th percentile of the volume,
//! [`percentile_window`]) is scaled to `x ∈ [0, 1]` (clamped outside it), and `x` goes through a
//! colour map and a piecewise-linear opacity, both given by the caller as functions of `x` (the
//! front end passes the tubes' colour maps and `--opacity-tf` parser, so the syntax and the maps
//! are the same; this crate depends on neither).
//!
//! # Opacity is an extinction
//!
//! The opacity `α(x) ∈ [0, 1]` the user writes is the opacity of a slab one `unit` thick (world
//! units, mm for brain images; default 1), so the extinction coefficient is
//! `σ(x) = −ln(1 − α(x)) / unit` per world unit, and a homogeneous slab of thickness `L`
//! transmits `e^{−σL} = (1 − α)^{L/unit}` whatever the sampling step or the voxel size (the
//! resolution dependence of ospray#308 cannot arise). `α = 1` is capped at `1 − 2⁻²⁰`
//! (σ ≈ 13.9 per unit: a unit slab transmits 10⁻⁶).
//!
//! Both are baked into a table of [`TABLE`] entries over `x`, interpolated linearly: exact for
//! the opacity at the table's nodes and for constant pieces, so a range where `α` is 0 on the
//! nodes around it is exactly empty, which the empty-space skipping relies on
//! ([`TransferFunction::max_extinction`] reads the same table).

/// Entries of the baked table (nodes at `x = i / (TABLE − 1)`).
pub const TABLE: usize = 1024;

/// Largest opacity per unit: see "Opacity is an extinction".
const ALPHA_MAX: f64 = 1.0 - 1.0 / 1_048_576.0;

/// Why a transfer function cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// The window is empty, reversed or not finite.
    #[error("volume value range {0}..{1} is not an increasing pair of finite numbers")]
    Window(f64, f64),
    /// The unit length is not a positive finite number.
    #[error("volume opacity unit {0} is not a positive length")]
    Unit(f64),
    /// The opacity function gave a value outside `[0, 1]`.
    #[error("volume opacity {0} at x = {1} is not in [0, 1]")]
    Opacity(f32, f32),
}

/// One baked transfer function (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    lo: f64,
    hi: f64,
    unit: f64,
    /// `[r, g, b, σ]` per node.
    table: Vec<[f32; 4]>,
    /// The user's opacity `α` per node (slices take it as a surface opacity).
    alpha: Vec<f32>,
}

impl TransferFunction {
    /// Bakes `color(x)` (linear RGB) and `opacity(x)` (opacity of a `unit`-thick slab) over the
    /// value window `lo..hi`.
    pub fn new(
        (lo, hi): (f64, f64),
        unit: f64,
        color: impl Fn(f32) -> [f32; 3],
        opacity: impl Fn(f32) -> f32,
    ) -> Result<TransferFunction, TfError> {
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(TfError::Window(lo, hi));
        }
        if !(unit.is_finite() && unit > 0.0) {
            return Err(TfError::Unit(unit));
        }
        let mut table = Vec::with_capacity(TABLE);
        let mut alpha = Vec::with_capacity(TABLE);
        for i in 0..TABLE {
            let x = i as f32 / (TABLE - 1) as f32;
            let a = opacity(x);
            if !(0.0..=1.0).contains(&a) {
                return Err(TfError::Opacity(a, x));
            }
            let sigma = -(1.0 - (a as f64).min(ALPHA_MAX)).ln() / unit;
            let [r, g, b] = color(x);
            table.push([r, g, b, sigma as f32]);
            alpha.push(a);
        }
        Ok(TransferFunction {
            lo,
            hi,
            unit,
            table,
            alpha,
        })
    }

    /// The value window.
    pub fn window(&self) -> (f64, f64) {
        (self.lo, self.hi)
    }

    /// The unit length of the opacities.
    pub fn unit(&self) -> f64 {
        self.unit
    }

    /// `x` of a value: `(v − lo) / (hi − lo)`, not clamped.
    #[inline]
    pub fn x_of(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }

    /// `[r, g, b, σ]` at `x` (clamped to `[0, 1]`; NaN gives all zeros: no colour, no extinction).
    #[inline]
    pub fn at_x(&self, x: f32) -> [f32; 4] {
        if x.is_nan() {
            return [0.0; 4];
        }
        let f = x.clamp(0.0, 1.0) * (TABLE - 1) as f32;
        let i = (f as usize).min(TABLE - 2);
        self.node_lerp(i, f - i as f32)
    }

    /// Nodes `i` and `i + 1` of the table interpolated at weight `w` (`i ≤ TABLE − 2`).
    #[inline(always)]
    pub(crate) fn node_lerp(&self, i: usize, w: f32) -> [f32; 4] {
        let (a, b) = (self.table[i], self.table[i + 1]);
        // Spelled out: the march's hottest line (an array `map` was not inlined).
        [
            a[0] + (b[0] - a[0]) * w,
            a[1] + (b[1] - a[1]) * w,
            a[2] + (b[2] - a[2]) * w,
            a[3] + (b[3] - a[3]) * w,
        ]
    }

    /// The baked table, [`TABLE`] entries `[r, g, b, σ]`.
    #[inline]
    pub(crate) fn table(&self) -> &[[f32; 4]] {
        &self.table
    }

    /// `[r, g, b, σ]` of a (scaled) value.
    #[inline]
    pub fn at(&self, v: f64) -> [f32; 4] {
        self.at_x(self.x_of(v) as f32)
    }

    /// The user's opacity `α` of a value (what a slice shows with `opacity=tf`); 0 for NaN.
    pub fn alpha(&self, v: f64) -> f32 {
        let x = self.x_of(v) as f32;
        if x.is_nan() {
            return 0.0;
        }
        let f = x.clamp(0.0, 1.0) * (TABLE - 1) as f32;
        let i = (f as usize).min(TABLE - 2);
        let w = f - i as f32;
        self.alpha[i] + (self.alpha[i + 1] - self.alpha[i]) * w
    }

    /// The largest extinction [`TransferFunction::at`] gives for any value in `vlo..=vhi`
    /// (0 means the range is exactly empty).
    pub fn max_extinction(&self, vlo: f64, vhi: f64) -> f32 {
        if vlo.is_nan() || vhi.is_nan() || vlo > vhi {
            return 0.0;
        }
        // A value between nodes i and i + 1 interpolates them: the nodes from below `vlo` to
        // above `vhi` bound every value in between.
        let f = |v: f64| self.x_of(v).clamp(0.0, 1.0) * (TABLE - 1) as f64;
        let (i0, i1) = (
            f(vlo).floor() as usize,
            (f(vhi).ceil() as usize).min(TABLE - 1),
        );
        self.table[i0..=i1].iter().map(|e| e[3]).fold(0.0, f32::max)
    }
}

/// The `p_lo`–`p_hi` percentile window of a volume's scaled values (fractions in `[0, 1]`; NaN
/// voxels skipped), from a 4096-bin histogram over the value range (exact to a bin: for 8-bit
/// data, exactly the voxel values). `None` when no voxel is finite. A window that collapses
/// (a constant volume, a mask mostly of zeros) widens to the full range, then to `v ± 1/2`.
///
/// 8- and 16-bit data are counted per raw value first (256 or 65 536 counters, one pass with
/// no arithmetic), and each raw value's count goes to its bin once; the other types are binned
/// voxel by voxel, the loop monomorphised per type. Both give the same bins.
pub fn percentile_window(vol: &crate::Volume, p_lo: f64, p_hi: f64) -> Option<(f64, f64)> {
    let (slope, inter) = vol.scaling();
    let exact = match vol.voxels() {
        crate::Voxels::U8(d) => Some(raw_counts(d, 256, 0, |x| x as usize)),
        crate::Voxels::I8(d) => Some(raw_counts(d, 256, -128, |x| (x as i32 + 128) as usize)),
        crate::Voxels::U16(d) => Some(raw_counts(d, 65_536, 0, |x| x as usize)),
        crate::Voxels::I16(d) => Some(raw_counts(d, 65_536, -32_768, |x| {
            (x as i32 + 32_768) as usize
        })),
        _ => None,
    };
    let (lo, hi) = match &exact {
        // The same bounds as `Volume::range`: the smallest and largest raw value present.
        Some((counts, offset)) => {
            let first = counts.iter().position(|&c| c > 0)?;
            let last = counts.iter().rposition(|&c| c > 0)?;
            let (a, b) = (
                (first as i64 + offset) as f64 * slope + inter,
                (last as i64 + offset) as f64 * slope + inter,
            );
            (a.min(b), a.max(b))
        }
        None => vol.range()?,
    };
    if hi <= lo {
        return Some((lo - 0.5, hi + 0.5));
    }
    const BINS: usize = 4096;
    let mut hist = vec![0u64; BINS];
    let k = (BINS - 1) as f64 / (hi - lo);
    let bin = |v: f64| (((v - lo) * k).round() as usize).min(BINS - 1);
    let mut n = 0u64;
    match &exact {
        Some((counts, offset)) => {
            for (r, &c) in counts.iter().enumerate() {
                let v = (r as i64 + offset) as f64 * slope + inter;
                if c == 0 || v.is_nan() {
                    continue;
                }
                hist[bin(v)] += c;
                n += c;
            }
        }
        None => with_voxels!(vol.voxels(), d => {
            for &x in d.iter() {
                let v = Into::<f64>::into(x) * slope + inter;
                if v.is_nan() {
                    continue;
                }
                hist[bin(v)] += 1;
                n += 1;
            }
        }),
    }
    let value_at = |p: f64| {
        let want = (p.clamp(0.0, 1.0) * n as f64).ceil().max(1.0) as u64;
        let mut acc = 0;
        for (b, &c) in hist.iter().enumerate() {
            acc += c;
            if acc >= want {
                return lo + b as f64 / k;
            }
        }
        hi
    };
    let (a, b) = (value_at(p_lo), value_at(p_hi));
    Some(if b > a { (a, b) } else { (lo, hi) })
}

/// Counts of each raw value of `data` (`slot(x)` in `0..len`, raw value `slot + offset`), and
/// the offset.
fn raw_counts<T: Copy>(
    data: &[T],
    len: usize,
    offset: i64,
    slot: impl Fn(T) -> usize,
) -> (Vec<u64>, i64) {
    let mut counts = vec![0u64; len];
    for &x in data {
        counts[slot(x)] += 1;
    }
    (counts, offset)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Affine, Volume, Voxels};

    fn ramp(x: f32) -> f32 {
        (x - 0.25).max(0.0) / 0.75 * 0.5
    }

    #[test]
    fn extinction_is_per_unit_and_table_is_exact_at_nodes() {
        let tf = TransferFunction::new((10.0, 20.0), 2.0, |x| [x, 0.0, 1.0 - x], ramp).unwrap();
        // x = 1 (value 20 and above): α = 0.5 per 2 units → σ = ln 2 / 2.
        let [r, _, b, s] = tf.at(25.0);
        assert!((s - std::f32::consts::LN_2 / 2.0).abs() < 1e-6, "{s}");
        assert_eq!((r, b), (1.0, 0.0));
        // Below the ramp's foot nothing at all, and the range query agrees.
        assert_eq!(tf.at(12.0)[3], 0.0);
        assert_eq!(tf.max_extinction(0.0, 12.4), 0.0);
        assert!(tf.max_extinction(0.0, 12.6) > 0.0);
        assert_eq!(tf.max_extinction(f64::NAN, 1.0), 0.0);
        assert_eq!(tf.at(f64::NAN), [0.0; 4]);
        assert!((tf.alpha(20.0) - 0.5).abs() < 1e-6);
        // Opacity 1 is capped, not infinite.
        let opaque = TransferFunction::new((0.0, 1.0), 1.0, |_| [1.0; 3], |_| 1.0).unwrap();
        assert!((opaque.at(0.5)[3] - 20.0 * std::f32::consts::LN_2).abs() < 1e-3);
        assert!(TransferFunction::new((1.0, 1.0), 1.0, |_| [0.0; 3], ramp).is_err());
        assert!(TransferFunction::new((0.0, 1.0), 0.0, |_| [0.0; 3], ramp).is_err());
        assert!(TransferFunction::new((0.0, 1.0), 1.0, |_| [0.0; 3], |_| 1.5).is_err());
    }

    #[test]
    fn baked_table_is_the_piecewise_linear_tf_within_a_node_step() {
        // The default TF (0:0, 0.3:0, 1:0.05) and a steep one with kinks between nodes.
        let pl = |pts: &'static [(f32, f32)]| {
            move |x: f32| {
                let k = pts
                    .iter()
                    .position(|p| p.0 >= x)
                    .unwrap_or(pts.len() - 1)
                    .max(1);
                let ((x0, a0), (x1, a1)) = (pts[k - 1], pts[k]);
                (a0 + (a1 - a0) * ((x - x0) / (x1 - x0)).clamp(0.0, 1.0)).clamp(0.0, 1.0)
            }
        };
        for pts in [
            &[(0.0, 0.0), (0.3, 0.0), (1.0, 0.05)][..],
            &[
                (0.0, 0.0),
                (0.41234, 0.0),
                (0.4567, 0.9),
                (0.7001, 0.2),
                (1.0, 0.6),
            ][..],
        ] {
            let alpha = pl(pts);
            let tf = TransferFunction::new((0.0, 1.0), 2.0, |x| [x, 0.5, 1.0 - x], alpha).unwrap();
            let sigma = |x: f32| -(1.0 - alpha(x) as f64).ln() / 2.0;
            let h = 1.0 / (TABLE - 1) as f64;
            let mut x = 0.3141f64;
            for _ in 0..20_000 {
                x = (x * 4271.0 + 0.123).fract();
                let got = tf.at_x(x as f32);
                // Between two nodes the table interpolates σ at the nodes, so it lies between
                // their values: off by at most the farther node value (exact at the nodes).
                let i = (x / h).floor();
                let (lo, hi) = ((i * h) as f32, ((i + 1.0) * h).min(1.0) as f32);
                let want = sigma(x as f32);
                let bound = (sigma(lo) - want).abs().max((sigma(hi) - want).abs()) + 1e-6;
                assert!(bound < 0.15, "{bound}");
                assert!(
                    (got[3] as f64 - want).abs() <= bound,
                    "x {x}: {} vs {want} (bound {bound})",
                    got[3]
                );
                assert!(
                    (got[0] as f64 - x).abs() < 1e-5 && (got[2] as f64 - (1.0 - x)).abs() < 1e-5
                );
            }
            // Where α is 0 on an interval (and at the nodes around it), σ is exactly 0.
            assert_eq!(tf.at_x(0.2)[3], 0.0);
            assert_eq!(tf.max_extinction(0.0, 0.29), 0.0);
        }
    }

    #[test]
    fn percentiles_of_a_u8_volume() {
        // Values 0..=99 once each: the 2nd and 98th percentiles are 1 and 97.
        let v = Volume::new(
            [10, 10, 1],
            Voxels::U8((0..100).collect()),
            Affine::IDENTITY,
            1.0,
            0.0,
        )
        .unwrap();
        let (a, b) = percentile_window(&v, 0.02, 0.98).unwrap();
        assert!((a - 1.0).abs() < 0.03 && (b - 97.0).abs() < 0.03, "{a} {b}");
        // A constant volume gets a unit window around its value.
        let c = Volume::new(
            [2, 1, 1],
            Voxels::U8(vec![7, 7]),
            Affine::IDENTITY,
            1.0,
            0.0,
        )
        .unwrap();
        assert_eq!(percentile_window(&c, 0.02, 0.98), Some((6.5, 7.5)));
    }

    /// The window the sort gives: the values of ranks `⌈p n⌉` of the sorted finite values.
    fn sorted_window(values: &[f64], p_lo: f64, p_hi: f64) -> (f64, f64) {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        v.sort_by(f64::total_cmp);
        let at = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        (at(p_lo), at(p_hi))
    }

    #[test]
    fn histogram_percentiles_equal_the_sorted_ones_on_random_data() {
        let mut x = 0.8123f64;
        let mut rnd = || {
            x = (x * 7717.0 + 0.2719).fract();
            x
        };
        let dims = [13u32, 11, 7];
        let n = 13 * 11 * 7;
        for round in 0..6 {
            // Skewed values (most near the low end, as in a head image), a random scaling.
            let raw: Vec<f64> = (0..n).map(|_| rnd().powi(3)).collect();
            let (slope, inter) = if round % 2 == 0 {
                (1.0, 0.0)
            } else {
                (-0.5 - rnd(), 100.0 * rnd())
            };
            let (p_lo, p_hi) = (0.02 + 0.1 * rnd(), 0.9 + 0.09 * rnd());
            let vols = [
                Voxels::U8(raw.iter().map(|&r| (r * 255.0) as u8).collect()),
                Voxels::I8(raw.iter().map(|&r| (r * 255.0 - 128.0) as i8).collect()),
                Voxels::U16(raw.iter().map(|&r| (r * 65535.0) as u16).collect()),
                Voxels::I16(
                    raw.iter()
                        .map(|&r| (r * 60000.0 - 30000.0) as i16)
                        .collect(),
                ),
                Voxels::I32(raw.iter().map(|&r| (r * 1e6) as i32 - 7).collect()),
                Voxels::F32(raw.iter().map(|&r| r as f32).collect()),
                Voxels::F64(raw.clone()),
            ];
            for voxels in vols {
                let v = Volume::new(dims, voxels, Affine::IDENTITY, slope, inter).unwrap();
                let values: Vec<f64> = (0..n).map(|i| v.voxels().raw(i) * slope + inter).collect();
                let (lo, hi) = v.range().unwrap();
                let half_bin = 0.5 * (hi - lo) / 4095.0;
                let (a, b) = percentile_window(&v, p_lo, p_hi).unwrap();
                let (sa, sb) = sorted_window(&values, p_lo, p_hi);
                let name = v.voxels().type_name();
                assert!(
                    (a - sa).abs() <= half_bin * (1.0 + 1e-9)
                        && (b - sb).abs() <= half_bin * (1.0 + 1e-9),
                    "{name} round {round}: ({a}, {b}) vs sorted ({sa}, {sb}), half bin {half_bin}"
                );
                // The same raw values as floats take the per-voxel path: the same bins.
                let floats = Volume::new(
                    dims,
                    Voxels::F64((0..n).map(|i| v.voxels().raw(i)).collect()),
                    Affine::IDENTITY,
                    slope,
                    inter,
                )
                .unwrap();
                assert_eq!(
                    percentile_window(&floats, p_lo, p_hi),
                    Some((a, b)),
                    "{name}"
                );
            }
        }
        // NaN voxels are skipped; all NaN gives no window.
        let mut raw: Vec<f32> = (0..100).map(|i| i as f32).collect();
        raw[3] = f32::NAN;
        raw[50] = f32::NAN;
        let v = Volume::new([10, 10, 1], Voxels::F32(raw), Affine::IDENTITY, 1.0, 0.0).unwrap();
        let values: Vec<f64> = (0..100).map(|i| v.voxels().raw(i)).collect();
        let (a, b) = percentile_window(&v, 0.1, 0.9).unwrap();
        let (sa, sb) = sorted_window(&values, 0.1, 0.9);
        assert!(
            (a - sa).abs() < 0.02 && (b - sb).abs() < 0.02,
            "{a} {b} vs {sa} {sb}"
        );
        let nan = Volume::new(
            [2, 1, 1],
            Voxels::F32(vec![f32::NAN; 2]),
            Affine::IDENTITY,
            1.0,
            0.0,
        )
        .unwrap();
        assert_eq!(percentile_window(&nan, 0.02, 0.98), None);
    }
}
