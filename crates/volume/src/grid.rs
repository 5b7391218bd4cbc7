//! The [`Volume`] value: dims, typed voxels, scaling, and the index → world affine.

use gtubes_math::Vec3;

/// The voxels of a volume, in the type the file stored them in, x fastest (`i + nx·(j + ny·k)`).
#[derive(Clone, Debug, PartialEq)]
pub enum Voxels {
    /// Unsigned 8-bit.
    U8(Vec<u8>),
    /// Signed 8-bit.
    I8(Vec<i8>),
    /// Unsigned 16-bit.
    U16(Vec<u16>),
    /// Signed 16-bit.
    I16(Vec<i16>),
    /// Unsigned 32-bit.
    U32(Vec<u32>),
    /// Signed 32-bit.
    I32(Vec<i32>),
    /// 32-bit float.
    F32(Vec<f32>),
    /// 64-bit float.
    F64(Vec<f64>),
}

impl Voxels {
    /// Number of voxels.
    pub fn len(&self) -> usize {
        match self {
            Voxels::U8(v) => v.len(),
            Voxels::I8(v) => v.len(),
            Voxels::U16(v) => v.len(),
            Voxels::I16(v) => v.len(),
            Voxels::U32(v) => v.len(),
            Voxels::I32(v) => v.len(),
            Voxels::F32(v) => v.len(),
            Voxels::F64(v) => v.len(),
        }
    }

    /// True when there are no voxels (a validated [`Volume`] never has none).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes per voxel.
    pub fn bytes_per_voxel(&self) -> usize {
        match self {
            Voxels::U8(_) | Voxels::I8(_) => 1,
            Voxels::U16(_) | Voxels::I16(_) => 2,
            Voxels::U32(_) | Voxels::I32(_) | Voxels::F32(_) => 4,
            Voxels::F64(_) => 8,
        }
    }

    /// The type's name as `gtubes info` prints it (`uint8`, `int16`, `float32`, ...).
    pub fn type_name(&self) -> &'static str {
        match self {
            Voxels::U8(_) => "uint8",
            Voxels::I8(_) => "int8",
            Voxels::U16(_) => "uint16",
            Voxels::I16(_) => "int16",
            Voxels::U32(_) => "uint32",
            Voxels::I32(_) => "int32",
            Voxels::F32(_) => "float32",
            Voxels::F64(_) => "float64",
        }
    }

    /// The stored (unscaled) value of voxel `n`, widened to f64. Panics when `n` is out of range.
    #[inline]
    pub fn raw(&self, n: usize) -> f64 {
        match self {
            Voxels::U8(v) => v[n] as f64,
            Voxels::I8(v) => v[n] as f64,
            Voxels::U16(v) => v[n] as f64,
            Voxels::I16(v) => v[n] as f64,
            Voxels::U32(v) => v[n] as f64,
            Voxels::I32(v) => v[n] as f64,
            Voxels::F32(v) => v[n] as f64,
            Voxels::F64(v) => v[n],
        }
    }
}

/// Runs `$body` with `$d` bound to the typed voxel slice of `$v` (a [`Voxels`]): the match on
/// the type stays outside the loops in `$body`, which are monomorphised per type.
macro_rules! with_voxels {
    ($v:expr, $d:ident => $body:expr) => {
        match $v {
            $crate::Voxels::U8($d) => $body,
            $crate::Voxels::I8($d) => $body,
            $crate::Voxels::U16($d) => $body,
            $crate::Voxels::I16($d) => $body,
            $crate::Voxels::U32($d) => $body,
            $crate::Voxels::I32($d) => $body,
            $crate::Voxels::F32($d) => $body,
            $crate::Voxels::F64($d) => $body,
        }
    };
}

/// An affine map `x ↦ M·x + t`, as three rows `[m0, m1, m2, t]` (f64: NIfTI's sform is f32 but
/// NIfTI-2 and MRtrix carry f64, and the inverse must not lose what the file said).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine(pub [[f64; 4]; 3]);

impl Affine {
    /// The identity.
    pub const IDENTITY: Affine = Affine([
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ]);

    /// Applies the map to a point.
    #[inline]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let m = &self.0;
        [0, 1, 2].map(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3])
    }

    /// Applies the linear part only (to a direction).
    #[inline]
    pub fn apply_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let m = &self.0;
        [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
    }

    /// Determinant of the linear part.
    pub fn det(&self) -> f64 {
        let m = &self.0;
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }

    /// The inverse map, or `None` when the linear part is singular or anything is not finite.
    pub fn inverse(&self) -> Option<Affine> {
        let m = &self.0;
        if m.iter().flatten().any(|x| !x.is_finite()) {
            return None;
        }
        let d = self.det();
        // Relative to the scale of the matrix, so a 1e-3 mm voxel is not called singular.
        let scale = (0..3)
            .map(|c| (0..3).map(|r| m[r][c] * m[r][c]).sum::<f64>().sqrt())
            .product::<f64>();
        if !(d.is_finite() && scale > 0.0 && d.abs() > 1e-12 * scale) {
            return None;
        }
        let c = |r0: usize, c0: usize, r1: usize, c1: usize| {
            m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
        };
        let inv = [
            [c(1, 1, 2, 2) / d, -c(0, 1, 2, 2) / d, c(0, 1, 1, 2) / d],
            [-c(1, 0, 2, 2) / d, c(0, 0, 2, 2) / d, -c(0, 0, 1, 2) / d],
            [c(1, 0, 2, 1) / d, -c(0, 0, 2, 1) / d, c(0, 0, 1, 1) / d],
        ];
        let t = [m[0][3], m[1][3], m[2][3]];
        let mut out = [[0.0; 4]; 3];
        for r in 0..3 {
            out[r][..3].copy_from_slice(&inv[r]);
            out[r][3] = -(inv[r][0] * t[0] + inv[r][1] * t[1] + inv[r][2] * t[2]);
        }
        Some(Affine(out))
    }

    /// Length of each column of the linear part: the voxel size along each index axis (mm).
    pub fn column_norms(&self) -> [f64; 3] {
        let m = &self.0;
        [0, 1, 2].map(|c| (0..3).map(|r| m[r][c] * m[r][c]).sum::<f64>().sqrt())
    }
}

/// Why a volume was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VolumeError {
    /// A dimension is zero, or their product overflows.
    #[error("volume dimensions {0:?} are not usable (zero, or too many voxels)")]
    Dims([u64; 3]),
    /// The voxel count does not match the dimensions.
    #[error("volume has {got} voxels, its dimensions {dims:?} need {want}")]
    Count {
        /// Dimensions.
        dims: [u32; 3],
        /// Voxels given.
        got: usize,
        /// Voxels the dimensions need.
        want: usize,
    },
    /// The affine has a non-finite entry or a singular linear part.
    #[error("volume's index-to-world affine is singular or not finite: {0:?}")]
    Affine([[f64; 4]; 3]),
    /// The scaling is zero or not finite.
    #[error("volume's value scaling (slope {slope}, intercept {inter}) is not usable")]
    Scaling {
        /// Slope.
        slope: f64,
        /// Intercept.
        inter: f64,
    },
}

/// One validated scalar volume (crate docs).
#[derive(Clone, Debug)]
pub struct Volume {
    dims: [u32; 3],
    voxels: Voxels,
    slope: f64,
    inter: f64,
    to_world: Affine,
    to_index: Affine,
}

impl Volume {
    /// Checks and wraps a volume. `voxels` is x fastest; `to_world` maps a voxel index (centres at
    /// integers) to RAS+ mm; value = raw · `slope` + `inter` (pass 1, 0 for none).
    pub fn new(
        dims: [u32; 3],
        voxels: Voxels,
        to_world: Affine,
        slope: f64,
        inter: f64,
    ) -> Result<Volume, VolumeError> {
        let want = Self::voxel_count(dims).ok_or(VolumeError::Dims(dims.map(|d| d as u64)))?;
        if voxels.len() != want {
            return Err(VolumeError::Count {
                dims,
                got: voxels.len(),
                want,
            });
        }
        let to_index = to_world.inverse().ok_or(VolumeError::Affine(to_world.0))?;
        if !(slope.is_finite() && inter.is_finite() && slope != 0.0) {
            return Err(VolumeError::Scaling { slope, inter });
        }
        Ok(Volume {
            dims,
            voxels,
            slope,
            inter,
            to_world,
            to_index,
        })
    }

    /// The voxel count of `dims`, or `None` when a dimension is 0 or the product overflows
    /// `usize` (readers call this before they allocate).
    pub fn voxel_count(dims: [u32; 3]) -> Option<usize> {
        if dims.contains(&0) {
            return None;
        }
        dims.iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d as usize))
    }

    /// Dimensions (x, y, z) in voxels.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// The stored voxels.
    pub fn voxels(&self) -> &Voxels {
        &self.voxels
    }

    /// `(slope, inter)`: value = raw · slope + inter.
    pub fn scaling(&self) -> (f64, f64) {
        (self.slope, self.inter)
    }

    /// Index → world (RAS+ mm).
    pub fn to_world(&self) -> &Affine {
        &self.to_world
    }

    /// World → index (the inverse of [`Volume::to_world`]).
    pub fn to_index(&self) -> &Affine {
        &self.to_index
    }

    /// Voxel size along each index axis (mm): the affine's column norms.
    pub fn voxel_size(&self) -> [f64; 3] {
        self.to_world.column_norms()
    }

    /// Linear index of voxel `(i, j, k)`; panics when out of range.
    #[inline]
    pub fn linear(&self, i: u32, j: u32, k: u32) -> usize {
        let [nx, ny, nz] = self.dims;
        assert!(
            i < nx && j < ny && k < nz,
            "voxel ({i}, {j}, {k}) outside {:?}",
            self.dims
        );
        i as usize + nx as usize * (j as usize + ny as usize * k as usize)
    }

    /// Scaled value of voxel `(i, j, k)`; panics when out of range.
    #[inline]
    pub fn value(&self, i: u32, j: u32, k: u32) -> f64 {
        self.voxels.raw(self.linear(i, j, k)) * self.slope + self.inter
    }

    /// World position of voxel centre `(i, j, k)` (need not be inside the grid).
    pub fn world_of(&self, index: [f64; 3]) -> Vec3 {
        let p = self.to_world.apply(index);
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)
    }

    /// Continuous index of a world point.
    pub fn index_of(&self, p: Vec3) -> [f64; 3] {
        self.to_index.apply([p.x as f64, p.y as f64, p.z as f64])
    }

    /// Bytes the voxels take.
    pub fn voxel_bytes(&self) -> usize {
        self.voxels.len() * self.voxels.bytes_per_voxel()
    }

    /// Smallest and largest scaled value; NaN voxels (float data) are skipped, `None` when every
    /// voxel is NaN.
    pub fn range(&self) -> Option<(f64, f64)> {
        let (lo, hi) = with_voxels!(&self.voxels, d => raw_range(d));
        if lo > hi {
            return None;
        }
        let (a, b) = (lo * self.slope + self.inter, hi * self.slope + self.inter);
        Some((a.min(b), a.max(b)))
    }
}

/// Smallest and largest raw value of `data`, NaNs skipped (`lo > hi` when all are NaN).
fn raw_range<T: Copy + Into<f64>>(data: &[T]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &x in data {
        let v: f64 = x.into();
        // A NaN compares false both ways and changes neither bound.
        if v < lo {
            lo = v;
        }
        if v > hi {
            hi = v;
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn affine() -> Affine {
        // LAS-like with a rotation about z and 2x2x2.2 mm voxels.
        let (s, c) = (0.3f64.sin(), 0.3f64.cos());
        Affine([
            [-2.0 * c, -2.0 * s, 0.0, 117.0],
            [2.0 * s, -2.0 * c, 0.0, -35.0],
            [0.0, 0.0, 2.2, -7.0],
        ])
    }

    #[test]
    fn inverse_round_trips_and_norms_are_voxel_sizes() {
        let a = affine();
        let inv = a.inverse().unwrap();
        for p in [[0.0, 0.0, 0.0], [3.5, -2.0, 10.0], [127.0, 95.0, 23.0]] {
            let q = inv.apply(a.apply(p));
            for d in 0..3 {
                assert!((q[d] - p[d]).abs() < 1e-9, "{p:?} -> {q:?}");
            }
        }
        let n = a.column_norms();
        assert!(
            (n[0] - 2.0).abs() < 1e-12 && (n[1] - 2.0).abs() < 1e-12 && (n[2] - 2.2).abs() < 1e-12
        );
    }

    #[test]
    fn refuses_bad_volumes() {
        let v = || Voxels::U8(vec![0; 24]);
        assert!(matches!(
            Volume::new([0, 4, 6], v(), Affine::IDENTITY, 1.0, 0.0),
            Err(VolumeError::Dims(_))
        ));
        assert!(matches!(
            Volume::new([2, 3, 5], v(), Affine::IDENTITY, 1.0, 0.0),
            Err(VolumeError::Count { .. })
        ));
        let mut flat = Affine::IDENTITY;
        flat.0[2][2] = 0.0;
        assert!(matches!(
            Volume::new([2, 3, 4], v(), flat, 1.0, 0.0),
            Err(VolumeError::Affine(_))
        ));
        let mut nan = Affine::IDENTITY;
        nan.0[0][3] = f64::NAN;
        assert!(matches!(
            Volume::new([2, 3, 4], v(), nan, 1.0, 0.0),
            Err(VolumeError::Affine(_))
        ));
        assert!(matches!(
            Volume::new([2, 3, 4], v(), Affine::IDENTITY, 0.0, 0.0),
            Err(VolumeError::Scaling { .. })
        ));
        assert_eq!(Volume::voxel_count([u32::MAX, u32::MAX, u32::MAX]), None);
    }

    #[test]
    fn values_are_scaled_and_x_fastest() {
        let raw: Vec<i16> = (0..24).collect();
        let vol = Volume::new([2, 3, 4], Voxels::I16(raw), affine(), 0.5, 10.0).unwrap();
        assert_eq!(vol.value(1, 0, 0), 10.5);
        assert_eq!(vol.value(0, 1, 0), 11.0);
        assert_eq!(vol.value(1, 2, 3), (1 + 2 * 2 + 6 * 3) as f64 * 0.5 + 10.0);
        assert_eq!(vol.range(), Some((10.0, 21.5)));
        assert_eq!(vol.voxel_bytes(), 48);
    }
}
