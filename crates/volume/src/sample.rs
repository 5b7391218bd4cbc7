//! Point sampling of a [`Volume`]: trilinear and nearest, in index space or at a world point.
//!
//! The volume's box is the union of its voxels: voxel `(i, j, k)` covers `[i − ½, i + ½] × …`,
//! so the box is `[−½, n − ½]` along each index axis. Inside the box a sample is defined
//! everywhere: between voxel centres it interpolates, and in the half voxel between the outer
//! centres and the box face it is clamped to the edge voxels (the value does not fall off
//! towards zero at the border). Outside the box there is no value: the samplers return `None`,
//! and each caller says what that means (the tube sampler writes NaN or a user's constant; the
//! volume march sees nothing there).
//!
//! Interpolation runs on the stored values and scales once at the end; scaling is affine, so
//! that equals interpolating the scaled values. A NaN voxel poisons the samples that touch it.

use gtubes_math::Vec3;

use crate::{Volume, Voxels};

impl Volume {
    /// True when the continuous index `index` lies inside the volume's box `[−½, n − ½]³`
    /// (faces included); false for a NaN index.
    #[inline]
    pub fn contains_index(&self, index: [f64; 3]) -> bool {
        (0..3).all(|a| index[a] >= -0.5 && index[a] <= self.dims()[a] as f64 - 0.5)
    }

    /// The trilinearly interpolated, scaled value at continuous index `index` (voxel centres at
    /// integers), clamped to the edge voxels inside the box; `None` outside the box.
    #[inline]
    pub fn sample_trilinear(&self, index: [f64; 3]) -> Option<f64> {
        if !self.contains_index(index) {
            return None;
        }
        let raw = match self.voxels() {
            Voxels::U8(v) => trilinear(v, self.dims(), index),
            Voxels::I8(v) => trilinear(v, self.dims(), index),
            Voxels::U16(v) => trilinear(v, self.dims(), index),
            Voxels::I16(v) => trilinear(v, self.dims(), index),
            Voxels::U32(v) => trilinear(v, self.dims(), index),
            Voxels::I32(v) => trilinear(v, self.dims(), index),
            Voxels::F32(v) => trilinear(v, self.dims(), index),
            Voxels::F64(v) => trilinear(v, self.dims(), index),
        };
        let (slope, inter) = self.scaling();
        Some(raw * slope + inter)
    }

    /// The scaled value of the voxel that contains `index` (the nearest centre; a tie at a
    /// voxel face goes to the higher index), `None` outside the box.
    #[inline]
    pub fn sample_nearest(&self, index: [f64; 3]) -> Option<f64> {
        if !self.contains_index(index) {
            return None;
        }
        let d = self.dims();
        let ijk = [0, 1, 2].map(|a| ((index[a] + 0.5).floor() as i64).clamp(0, d[a] as i64 - 1));
        Some(self.value(ijk[0] as u32, ijk[1] as u32, ijk[2] as u32))
    }

    /// [`Volume::sample_trilinear`] at a world point (RAS+ mm).
    #[inline]
    pub fn sample_world(&self, p: Vec3) -> Option<f64> {
        self.sample_trilinear(self.index_of(p))
    }

    /// [`Volume::sample_nearest`] at a world point (RAS+ mm).
    #[inline]
    pub fn sample_world_nearest(&self, p: Vec3) -> Option<f64> {
        self.sample_nearest(self.index_of(p))
    }
}

/// The lower corner, the weight and the step to the upper corner (0 on the last voxel) along
/// one axis of `n` voxels, the index clamped to `[0, n − 1]`. After the clamp the index is
/// non-negative, so truncation is the floor (`f64::floor` is a libm call on baseline x86-64).
#[inline]
fn axis(x: f64, n: u32) -> (usize, f64, usize) {
    let x = x.clamp(0.0, (n - 1) as f64);
    let i0 = (x as usize).min(n as usize - 1);
    let step = usize::from(i0 + 1 < n as usize);
    (i0, x - i0 as f64, step)
}

/// Trilinear interpolation of the raw values around `index` (already known to be in the box).
#[inline]
fn trilinear<T: Copy + Into<f64>>(data: &[T], dims: [u32; 3], index: [f64; 3]) -> f64 {
    let (x0, fx, sx) = axis(index[0], dims[0]);
    let (y0, fy, sy) = axis(index[1], dims[1]);
    let (z0, fz, sz) = axis(index[2], dims[2]);
    let nx = dims[0] as usize;
    let nxy = nx * dims[1] as usize;
    let (sy, sz) = (sy * nx, sz * nxy);
    let b = x0 + nx * y0 + nxy * z0;
    let at = |o: usize| -> f64 { data[b + o].into() };
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let c00 = lerp(at(0), at(sx), fx);
    let c10 = lerp(at(sy), at(sy + sx), fx);
    let c01 = lerp(at(sz), at(sz + sx), fx);
    let c11 = lerp(at(sz + sy), at(sz + sy + sx), fx);
    lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Affine;

    /// value = 2i + 3j + 5k + 1 (raw i + 1.5j + 2.5k, slope 2, inter 1) on an oblique grid.
    fn linear_volume() -> Volume {
        let dims = [4u32, 3, 5];
        let mut raw = Vec::new();
        for k in 0..5 {
            for j in 0..3 {
                for i in 0..4 {
                    raw.push(i as f32 + 1.5 * j as f32 + 2.5 * k as f32);
                }
            }
        }
        let a = Affine([
            [0.0, -2.0, 0.5, 10.0],
            [1.5, 0.0, 0.0, -4.0],
            [0.0, 0.3, 3.0, 7.0],
        ]);
        Volume::new(dims, Voxels::F32(raw), a, 2.0, 1.0).unwrap()
    }

    fn exact(p: [f64; 3]) -> f64 {
        2.0 * p[0] + 3.0 * p[1] + 5.0 * p[2] + 1.0
    }

    #[test]
    fn trilinear_reproduces_a_linear_field_and_hits_centres() {
        let v = linear_volume();
        // A linear field is reproduced exactly between centres.
        for p in [
            [0.0, 0.0, 0.0],
            [0.25, 1.5, 3.75],
            [2.9, 0.1, 2.2],
            [3.0, 2.0, 4.0],
        ] {
            let s = v.sample_trilinear(p).unwrap();
            assert!((s - exact(p)).abs() < 1e-9, "{p:?}: {s} vs {}", exact(p));
        }
        // At a centre it is the voxel's value.
        assert_eq!(v.sample_trilinear([2.0, 1.0, 3.0]), Some(v.value(2, 1, 3)));
        // The world sampler inverts the affine first.
        let p = [1.25, 0.5, 2.75];
        let w = v.world_of(p);
        let s = v.sample_world(w).unwrap();
        assert!((s - exact(p)).abs() < 1e-4, "{s} vs {}", exact(p));
    }

    #[test]
    fn clamped_inside_the_box_none_outside() {
        let v = linear_volume();
        // Between the last centre and the face: the edge value.
        assert_eq!(
            v.sample_trilinear([-0.5, 0.0, 0.0]),
            v.sample_trilinear([0.0, 0.0, 0.0])
        );
        let edge = v.sample_trilinear([3.4, 2.5, 4.49]).unwrap();
        assert!((edge - exact([3.0, 2.0, 4.0])).abs() < 1e-9);
        for p in [
            [-0.51, 0.0, 0.0],
            [0.0, 2.51, 0.0],
            [0.0, 0.0, 4.6],
            [f64::NAN, 0.0, 0.0],
        ] {
            assert_eq!(v.sample_trilinear(p), None, "{p:?}");
            assert_eq!(v.sample_nearest(p), None, "{p:?}");
        }
    }

    #[test]
    fn nearest_picks_the_containing_voxel() {
        let v = linear_volume();
        assert_eq!(v.sample_nearest([1.49, 0.51, 3.0]), Some(v.value(1, 1, 3)));
        assert_eq!(v.sample_nearest([1.5, -0.5, 4.5]), Some(v.value(2, 0, 4)));
        let w = v.world_of([3.2, 2.3, 0.1]);
        assert_eq!(v.sample_world_nearest(w), Some(v.value(3, 2, 0)));
    }

    #[test]
    fn integer_types_and_single_voxel_axes() {
        // A 2x1x1 u8 volume: 10 and 250. The flat axes clamp to their one voxel.
        let v = Volume::new(
            [2, 1, 1],
            Voxels::U8(vec![10, 250]),
            Affine::IDENTITY,
            1.0,
            0.0,
        )
        .unwrap();
        assert_eq!(v.sample_trilinear([0.5, 0.3, -0.4]), Some(130.0));
        assert_eq!(v.sample_trilinear([0.25, 0.0, 0.0]), Some(70.0));
        let n = Volume::new(
            [2, 1, 1],
            Voxels::I16(vec![-300, 100]),
            Affine::IDENTITY,
            0.5,
            0.0,
        )
        .unwrap();
        assert_eq!(n.sample_trilinear([0.75, 0.0, 0.0]), Some(0.0));
    }
}
