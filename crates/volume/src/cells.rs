//! The coarse min/max grid for empty-space skipping.
//!
//! The index space is cut into cubes of [`CELL`]³ voxel positions: cell `c` along an axis holds
//! the continuous indices `[c·CELL, (c + 1)·CELL)` (the first cell also the half voxel below 0,
//! the last one up to the box face `n − ½`). A trilinear sample at `x` in cell `c` reads the
//! voxels `⌊x⌋` and `⌊x⌋ + 1` (clamped), a nearest one `round(x)`: both lie in
//! `c·CELL ..= (c + 1)·CELL`, so each cell keeps the smallest and largest scaled value over that
//! range (one voxel of overlap with the next cell). Where the transfer function's extinction is 0
//! over a cell's whole value range, every sample in the cell has extinction exactly 0 and the
//! march may jump to the cell's exit without changing the result.
//!
//! Memory: two f32 per cell and one flag byte per cell of the current transfer function, 9 bytes
//! per 512 voxels: 1.8% of an 8-bit volume.

use crate::tf::TransferFunction;
use crate::Volume;

/// Voxels per cell side.
pub const CELL: u32 = 8;

/// The min/max grid of one volume (module docs).
#[derive(Clone, Debug)]
pub struct Macrocells {
    /// Cells per axis.
    n: [u32; 3],
    /// `[min, max]` of the scaled values per cell, x fastest; `[+∞, −∞]` for a cell of NaNs.
    range: Vec<[f32; 2]>,
}

impl Macrocells {
    /// Builds the grid (one pass over the voxels, each read at most 8 times at cell corners).
    pub fn build(vol: &Volume) -> Macrocells {
        let d = vol.dims();
        let n = d.map(|x| x.div_ceil(CELL));
        let (slope, inter) = vol.scaling();
        let mut range = Vec::with_capacity(n.iter().map(|&x| x as usize).product());
        let span = |c: u32, axis: usize| {
            let lo = c * CELL;
            (lo, ((c + 1) * CELL).min(d[axis] - 1))
        };
        for cz in 0..n[2] {
            let (z0, z1) = span(cz, 2);
            for cy in 0..n[1] {
                let (y0, y1) = span(cy, 1);
                for cx in 0..n[0] {
                    let (x0, x1) = span(cx, 0);
                    let (lo, hi) = with_voxels!(vol.voxels(), v => {
                        cell_range(v, vol, [x0, x1], [y0, y1], [z0, z1])
                    });
                    if lo > hi {
                        range.push([f32::INFINITY, f32::NEG_INFINITY]);
                        continue;
                    }
                    let (a, b) = (lo * slope + inter, hi * slope + inter);
                    let (a, b) = (a.min(b), a.max(b));
                    // Widened by a relative 2⁻²⁰ so the f32 rounding can only make a cell
                    // look fuller than it is, never emptier.
                    let pad = |v: f64| v.abs() * (1.0 / 1_048_576.0);
                    range.push([(a - pad(a)) as f32, (b + pad(b)) as f32]);
                }
            }
        }
        Macrocells { n, range }
    }

    /// Cells per axis.
    pub fn dims(&self) -> [u32; 3] {
        self.n
    }

    /// `[min, max]` of cell `(cx, cy, cz)`.
    pub fn range(&self, c: [u32; 3]) -> [f32; 2] {
        self.range[(c[0] + self.n[0] * (c[1] + self.n[1] * c[2])) as usize]
    }

    /// One flag per cell, x fastest: 1 where `tf` gives some extinction in the cell's range.
    pub fn occupancy(&self, tf: &TransferFunction) -> Vec<u8> {
        self.range
            .iter()
            .map(|&[lo, hi]| (tf.max_extinction(lo as f64, hi as f64) > 0.0) as u8)
            .collect()
    }

    /// Bytes held (the ranges; the flags are counted by their owner).
    pub fn bytes(&self) -> usize {
        self.range.len() * std::mem::size_of::<[f32; 2]>()
    }

    /// Bytes of acceleration a [`crate::Medium`] of a volume of `dims` holds beside its voxels:
    /// the ranges and one occupancy flag per cell (what [`crate::Medium::acceleration_bytes`]
    /// reports, known before the grid is built).
    pub fn acceleration_bytes(dims: [u32; 3]) -> usize {
        let cells: usize = dims.iter().map(|&d| d.div_ceil(CELL) as usize).product();
        cells * (std::mem::size_of::<[f32; 2]>() + 1)
    }
}

/// Smallest and largest raw value over the voxels `x0..=x1 × y0..=y1 × z0..=z1`, NaNs skipped
/// (`lo > hi` when all are NaN); monomorphised per voxel type.
#[inline]
fn cell_range<T: Copy + Into<f64>>(
    data: &[T],
    vol: &Volume,
    [x0, x1]: [u32; 2],
    [y0, y1]: [u32; 2],
    [z0, z1]: [u32; 2],
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for z in z0..=z1 {
        for y in y0..=y1 {
            let row = vol.linear(0, y, z);
            for &x in &data[row + x0 as usize..=row + x1 as usize] {
                let v: f64 = x.into();
                // A NaN compares false both ways and changes neither bound.
                if v < lo {
                    lo = v;
                }
                if v > hi {
                    hi = v;
                }
            }
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Affine, Voxels};

    #[test]
    fn ranges_cover_the_overlap_voxel() {
        // 17 x 3 x 2 volume, value = x: cell 0 covers x 0..=8, cell 1 8..=16, cell 2 16..=16.
        let dims = [17u32, 3, 2];
        let raw: Vec<u16> = (0..17 * 3 * 2).map(|n| (n % 17) as u16).collect();
        let v = Volume::new(dims, Voxels::U16(raw), Affine::IDENTITY, 2.0, 1.0).unwrap();
        let m = Macrocells::build(&v);
        assert_eq!(m.dims(), [3, 1, 1]);
        let r = |c| m.range([c, 0, 0]).map(|x| x.round());
        assert_eq!(r(0), [1.0, 17.0]);
        assert_eq!(r(1), [17.0, 33.0]);
        assert_eq!(r(2), [33.0, 33.0]);
        assert!(m.range([0, 0, 0])[0] <= 1.0 && m.range([0, 0, 0])[1] >= 17.0);
        // A TF that is zero below 20 (x < 0.2 over 0..100) empties cell 0 only.
        let tf = TransferFunction::new(
            (0.0, 100.0),
            1.0,
            |_| [1.0; 3],
            |x| if x < 0.2 { 0.0 } else { 0.5 },
        )
        .unwrap();
        assert_eq!(m.occupancy(&tf), vec![0, 1, 1]);
    }

    #[test]
    fn grid_and_flags_fit_in_two_percent_of_an_8_bit_volume() {
        let dims = [197u32, 233, 189];
        let n = Volume::voxel_count(dims).unwrap();
        let v = Volume::new(dims, Voxels::U8(vec![7; n]), Affine::IDENTITY, 1.0, 0.0).unwrap();
        let m = Macrocells::build(&v);
        let flags = m.dims().iter().map(|&c| c as usize).product::<usize>();
        let extra = m.bytes() + flags;
        assert_eq!(extra, Macrocells::acceleration_bytes(dims));
        assert!(
            extra * 50 <= v.voxel_bytes(),
            "{extra} of {}",
            v.voxel_bytes()
        );
    }
}
