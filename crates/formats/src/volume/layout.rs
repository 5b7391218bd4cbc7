//! Where each voxel of one 3-D volume lies in a file, and reading them into canonical
//! x-fastest storage in their own type.
//!
//! A file stores voxel `(i, j, k)` at byte `base + size·(i·s₀ + j·s₁ + k·s₂)` with signed
//! element strides `s`; a reversed axis (MRtrix `-` in `layout`) has a negative stride and a
//! `base` at its far end. NIfTI and VTK are always `(1, nx, nx·ny)`, read in one bulk
//! conversion; anything else is gathered voxel by voxel.

use gtubes_volume::Voxels;

use crate::bytes::{arr, Endian};
use crate::{ErrorKind, FormatError, Location};

/// The voxel types a volume keeps as they are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum VoxelType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl VoxelType {
    pub(crate) fn size(self) -> usize {
        match self {
            VoxelType::U8 | VoxelType::I8 => 1,
            VoxelType::U16 | VoxelType::I16 => 2,
            VoxelType::U32 | VoxelType::I32 | VoxelType::F32 => 4,
            VoxelType::F64 => 8,
        }
    }
}

/// One 3-D volume's place in a file.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Grid {
    pub dims: [u32; 3],
    pub ty: VoxelType,
    pub endian: Endian,
    /// Byte offset of voxel (0, 0, 0).
    pub base: u64,
    /// Element strides per axis (negative: the axis is stored reversed).
    pub strides: [i64; 3],
}

impl Grid {
    /// A canonical x-fastest grid at `base`.
    pub(crate) fn canonical(dims: [u32; 3], ty: VoxelType, endian: Endian, base: u64) -> Grid {
        let s = [1, dims[0] as i64, dims[0] as i64 * dims[1] as i64];
        Grid {
            dims,
            ty,
            endian,
            base,
            strides: s,
        }
    }

    /// The byte range `[lo, hi)` the voxels occupy, or an error when it cannot be computed
    /// (overflow, or an offset before the start of the file).
    pub(crate) fn span(&self, name: &str) -> Result<(u64, u64), FormatError> {
        let too_large = || {
            let msg = format!(
                "a volume of {:?} voxels of {} bytes does not fit in memory offsets",
                self.dims,
                self.ty.size()
            );
            FormatError::new(name, Location::None, ErrorKind::TooLarge(msg))
        };
        let size = self.ty.size() as i128;
        let mut lo = self.base as i128;
        let mut hi = self.base as i128;
        for a in 0..3 {
            let reach = (self.dims[a] as i128 - 1) * self.strides[a] as i128 * size;
            if reach < 0 {
                lo += reach;
            } else {
                hi += reach;
            }
        }
        hi += size;
        if lo < 0 {
            let msg = format!("the voxels would start {} bytes before the file does", -lo);
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::BadHeader(msg),
            ));
        }
        let lo = u64::try_from(lo).map_err(|_| too_large())?;
        let hi = u64::try_from(hi).map_err(|_| too_large())?;
        if usize::try_from(hi).is_err() {
            return Err(too_large());
        }
        Ok((lo, hi))
    }

    /// Reads the voxels; `bytes` must reach past [`Grid::span`]'s end (the caller checked).
    pub(crate) fn read(&self, bytes: &[u8]) -> Voxels {
        let n = self.dims.iter().map(|&d| d as usize).product::<usize>();
        let size = self.ty.size();
        let canonical = self.strides
            == [
                1,
                self.dims[0] as i64,
                self.dims[0] as i64 * self.dims[1] as i64,
            ];
        if canonical {
            let at = self.base as usize;
            return decode(self.ty, self.endian, &bytes[at..at + n * size]);
        }
        let [nx, ny, nz] = self.dims;
        let (base, st, size) = (self.base as i64, self.strides, size as i64);
        let offsets = (0..nz as i64).flat_map(move |k| {
            (0..ny as i64).flat_map(move |j| {
                let row = base + (j * st[1] + k * st[2]) * size;
                (0..nx as i64).map(move |i| (row + i * st[0] * size) as usize)
            })
        });
        gather(self.ty, self.endian, bytes, offsets)
    }
}

/// Converts contiguous values (a whole number of them) in bulk.
pub(crate) fn decode(ty: VoxelType, e: Endian, bytes: &[u8]) -> Voxels {
    fn bulk<const N: usize, T>(bytes: &[u8], f: impl Fn([u8; N]) -> T) -> Vec<T> {
        bytes.chunks_exact(N).map(|c| f(arr(c, 0))).collect()
    }
    macro_rules! go {
        ($n:expr, $f:expr) => {
            bulk::<$n, _>(bytes, $f)
        };
    }
    match (ty, e) {
        (VoxelType::U8, _) => Voxels::U8(bytes.to_vec()),
        (VoxelType::I8, _) => Voxels::I8(bytes.iter().map(|&b| b as i8).collect()),
        (VoxelType::U16, Endian::Little) => Voxels::U16(go!(2, u16::from_le_bytes)),
        (VoxelType::U16, Endian::Big) => Voxels::U16(go!(2, u16::from_be_bytes)),
        (VoxelType::I16, Endian::Little) => Voxels::I16(go!(2, i16::from_le_bytes)),
        (VoxelType::I16, Endian::Big) => Voxels::I16(go!(2, i16::from_be_bytes)),
        (VoxelType::U32, Endian::Little) => Voxels::U32(go!(4, u32::from_le_bytes)),
        (VoxelType::U32, Endian::Big) => Voxels::U32(go!(4, u32::from_be_bytes)),
        (VoxelType::I32, Endian::Little) => Voxels::I32(go!(4, i32::from_le_bytes)),
        (VoxelType::I32, Endian::Big) => Voxels::I32(go!(4, i32::from_be_bytes)),
        (VoxelType::F32, Endian::Little) => Voxels::F32(go!(4, f32::from_le_bytes)),
        (VoxelType::F32, Endian::Big) => Voxels::F32(go!(4, f32::from_be_bytes)),
        (VoxelType::F64, Endian::Little) => Voxels::F64(go!(8, f64::from_le_bytes)),
        (VoxelType::F64, Endian::Big) => Voxels::F64(go!(8, f64::from_be_bytes)),
    }
}

/// Reads one value at each byte offset.
fn gather(ty: VoxelType, e: Endian, bytes: &[u8], offsets: impl Iterator<Item = usize>) -> Voxels {
    macro_rules! pick {
        ($n:expr, $f:expr) => {
            offsets
                .map(|o| {
                    let a: [u8; $n] = arr(bytes, o);
                    #[allow(clippy::redundant_closure_call)]
                    $f(a)
                })
                .collect()
        };
    }
    match (ty, e) {
        (VoxelType::U8, _) => Voxels::U8(pick!(1, |a: [u8; 1]| a[0])),
        (VoxelType::I8, _) => Voxels::I8(pick!(1, |a: [u8; 1]| a[0] as i8)),
        (VoxelType::U16, Endian::Little) => Voxels::U16(pick!(2, u16::from_le_bytes)),
        (VoxelType::U16, Endian::Big) => Voxels::U16(pick!(2, u16::from_be_bytes)),
        (VoxelType::I16, Endian::Little) => Voxels::I16(pick!(2, i16::from_le_bytes)),
        (VoxelType::I16, Endian::Big) => Voxels::I16(pick!(2, i16::from_be_bytes)),
        (VoxelType::U32, Endian::Little) => Voxels::U32(pick!(4, u32::from_le_bytes)),
        (VoxelType::U32, Endian::Big) => Voxels::U32(pick!(4, u32::from_be_bytes)),
        (VoxelType::I32, Endian::Little) => Voxels::I32(pick!(4, i32::from_le_bytes)),
        (VoxelType::I32, Endian::Big) => Voxels::I32(pick!(4, i32::from_be_bytes)),
        (VoxelType::F32, Endian::Little) => Voxels::F32(pick!(4, f32::from_le_bytes)),
        (VoxelType::F32, Endian::Big) => Voxels::F32(pick!(4, f32::from_be_bytes)),
        (VoxelType::F64, Endian::Little) => Voxels::F64(pick!(8, f64::from_le_bytes)),
        (VoxelType::F64, Endian::Big) => Voxels::F64(pick!(8, f64::from_be_bytes)),
    }
}
