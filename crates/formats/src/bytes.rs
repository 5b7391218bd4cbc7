//! Fixed-size binary values from byte slices, in either byte order, for the binary readers.
//!
//! Bulk conversions go through `chunks_exact` and `from_le_bytes`/`from_be_bytes`, which the
//! compiler turns into straight loads (little-endian) or vectorised byte swaps (big-endian):
//! no per-value bounds checks and no per-point allocation.

/// Byte order of a binary field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Endian {
    Little,
    Big,
}

impl Endian {
    #[inline]
    pub(crate) fn u32(self, b: [u8; 4]) -> u32 {
        match self {
            Endian::Little => u32::from_le_bytes(b),
            Endian::Big => u32::from_be_bytes(b),
        }
    }

    #[inline]
    pub(crate) fn i32(self, b: [u8; 4]) -> i32 {
        self.u32(b) as i32
    }

    #[inline]
    pub(crate) fn f32(self, b: [u8; 4]) -> f32 {
        f32::from_bits(self.u32(b))
    }

    #[inline]
    pub(crate) fn u64(self, b: [u8; 8]) -> u64 {
        match self {
            Endian::Little => u64::from_le_bytes(b),
            Endian::Big => u64::from_be_bytes(b),
        }
    }

    #[inline]
    pub(crate) fn i16(self, b: [u8; 2]) -> i16 {
        match self {
            Endian::Little => i16::from_le_bytes(b),
            Endian::Big => i16::from_be_bytes(b),
        }
    }
}

/// The `N` bytes at `at`; the caller has checked the length.
#[inline]
pub(crate) fn arr<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}

/// Element types of the binary arrays in TRX and VTK files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F16,
    F32,
    F64,
}

impl Scalar {
    /// Bytes per value.
    pub(crate) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 | Scalar::F16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// True for the integer types.
    pub(crate) fn is_int(self) -> bool {
        !matches!(self, Scalar::F16 | Scalar::F32 | Scalar::F64)
    }

    /// Converts `bytes` (a whole number of values) to `f32`, appending to `out`. Integers above
    /// 2^24 lose precision, as any `f32` attribute would.
    pub(crate) fn extend_f32(self, e: Endian, bytes: &[u8], out: &mut Vec<f32>) {
        out.reserve(bytes.len() / self.size());
        macro_rules! conv {
            ($n:expr, $f:expr) => {
                out.extend(bytes.chunks_exact($n).map(|c| {
                    let a: [u8; $n] = arr(c, 0);
                    #[allow(clippy::redundant_closure_call)]
                    $f(a)
                }))
            };
        }
        match (self, e) {
            (Scalar::I8, _) => conv!(1, |a: [u8; 1]| a[0] as i8 as f32),
            (Scalar::U8, _) => conv!(1, |a: [u8; 1]| a[0] as f32),
            (Scalar::I16, Endian::Little) => conv!(2, |a| i16::from_le_bytes(a) as f32),
            (Scalar::I16, Endian::Big) => conv!(2, |a| i16::from_be_bytes(a) as f32),
            (Scalar::U16, Endian::Little) => conv!(2, |a| u16::from_le_bytes(a) as f32),
            (Scalar::U16, Endian::Big) => conv!(2, |a| u16::from_be_bytes(a) as f32),
            (Scalar::I32, Endian::Little) => conv!(4, |a| i32::from_le_bytes(a) as f32),
            (Scalar::I32, Endian::Big) => conv!(4, |a| i32::from_be_bytes(a) as f32),
            (Scalar::U32, Endian::Little) => conv!(4, |a| u32::from_le_bytes(a) as f32),
            (Scalar::U32, Endian::Big) => conv!(4, |a| u32::from_be_bytes(a) as f32),
            (Scalar::I64, Endian::Little) => conv!(8, |a| i64::from_le_bytes(a) as f32),
            (Scalar::I64, Endian::Big) => conv!(8, |a| i64::from_be_bytes(a) as f32),
            (Scalar::U64, Endian::Little) => conv!(8, |a| u64::from_le_bytes(a) as f32),
            (Scalar::U64, Endian::Big) => conv!(8, |a| u64::from_be_bytes(a) as f32),
            (Scalar::F16, Endian::Little) => conv!(2, |a| half::f16::from_le_bytes(a).to_f32()),
            (Scalar::F16, Endian::Big) => conv!(2, |a| half::f16::from_be_bytes(a).to_f32()),
            (Scalar::F32, Endian::Little) => conv!(4, f32::from_le_bytes),
            (Scalar::F32, Endian::Big) => conv!(4, f32::from_be_bytes),
            (Scalar::F64, Endian::Little) => conv!(8, |a| f64::from_le_bytes(a) as f32),
            (Scalar::F64, Endian::Big) => conv!(8, |a| f64::from_be_bytes(a) as f32),
        }
    }

    /// Converts integer `bytes` to `i64`, appending to `out`; `None` for a float type or a
    /// `u64` above `i64::MAX`.
    pub(crate) fn extend_i64(self, e: Endian, bytes: &[u8], out: &mut Vec<i64>) -> Option<()> {
        out.reserve(bytes.len() / self.size());
        macro_rules! conv {
            ($n:expr, $f:expr) => {
                out.extend(bytes.chunks_exact($n).map(|c| {
                    let a: [u8; $n] = arr(c, 0);
                    #[allow(clippy::redundant_closure_call)]
                    $f(a)
                }))
            };
        }
        match (self, e) {
            (Scalar::I8, _) => conv!(1, |a: [u8; 1]| a[0] as i8 as i64),
            (Scalar::U8, _) => conv!(1, |a: [u8; 1]| a[0] as i64),
            (Scalar::I16, Endian::Little) => conv!(2, |a| i16::from_le_bytes(a) as i64),
            (Scalar::I16, Endian::Big) => conv!(2, |a| i16::from_be_bytes(a) as i64),
            (Scalar::U16, Endian::Little) => conv!(2, |a| u16::from_le_bytes(a) as i64),
            (Scalar::U16, Endian::Big) => conv!(2, |a| u16::from_be_bytes(a) as i64),
            (Scalar::I32, Endian::Little) => conv!(4, |a| i32::from_le_bytes(a) as i64),
            (Scalar::I32, Endian::Big) => conv!(4, |a| i32::from_be_bytes(a) as i64),
            (Scalar::U32, Endian::Little) => conv!(4, |a| u32::from_le_bytes(a) as i64),
            (Scalar::U32, Endian::Big) => conv!(4, |a| u32::from_be_bytes(a) as i64),
            (Scalar::I64, Endian::Little) => conv!(8, i64::from_le_bytes),
            (Scalar::I64, Endian::Big) => conv!(8, i64::from_be_bytes),
            (Scalar::U64, _) => {
                for c in bytes.chunks_exact(8) {
                    let v = e.u64(arr(c, 0));
                    out.push(i64::try_from(v).ok()?);
                }
            }
            _ => return None,
        }
        Some(())
    }
}

/// Little-endian values of `T` (spheres, `u32`, `f32`: [`gtubes_math::Plain`] types made of
/// 4-byte fields) copied from `b` into a new `Vec`, in parallel pieces: on a little-endian CPU
/// the bytes are the values, so this is a memory copy at the memory's speed (the `.gtubes`
/// arrays, which are used in place where a map is, and copied here once). `b.len()` must be a
/// multiple of `size_of::<T>()`.
pub(crate) fn copy_le<T: gtubes_math::Plain>(b: &[u8]) -> Vec<T> {
    use rayon::prelude::*;
    let size = std::mem::size_of::<T>();
    debug_assert!(size.is_multiple_of(4) && b.len().is_multiple_of(size));
    let n = b.len() / size;
    let mut out: Vec<T> = Vec::with_capacity(n);
    // SAFETY: `out` has room for `n` values; each piece writes whole values of its own
    // disjoint range, every byte of `out[..n]` is written before `set_len`, and `T: Plain` has
    // no invalid bit patterns. The spare capacity is viewed as bytes only to write it.
    unsafe {
        let dst = std::slice::from_raw_parts_mut(out.as_mut_ptr() as *mut u8, n * size);
        const PIECE: usize = 1 << 22;
        dst.par_chunks_mut(PIECE)
            .zip(b.par_chunks(PIECE))
            .for_each(|(d, s)| {
                d.copy_from_slice(s);
                #[cfg(target_endian = "big")]
                for w in d.chunks_exact_mut(4) {
                    w.reverse();
                }
            });
        out.set_len(n);
    }
    out
}
