//! [`Store`]: an immutable array that is either owned (built in memory) or borrowed from a
//! memory-mapped file (a prebuilt `.gtscene`), with the same `&[T]` for both.
//!
//! The hot paths (BVH traversal, the leaf kernel) index the slice a `Store` derefs to, exactly
//! as they indexed a `Vec`: the pointer and length are stored in the `Store` itself, so a
//! deref is two loads and no branch on where the memory came from. The owner (the `Vec`'s
//! buffer, or the mapping) is kept alive as long as the `Store`.

use std::sync::Arc;

/// Types whose every bit pattern is a valid value and that have no padding: safe to view
/// straight from the bytes of a file, and to write as bytes.
///
/// # Safety
/// An implementor must be `repr(C)` (or a primitive) without padding bytes, with no invalid
/// bit patterns (no `bool`, enum, reference or pointer inside).
pub unsafe trait Plain: Copy + Send + Sync + 'static {}

// SAFETY: primitives and arrays of them have no padding and no invalid bit patterns.
unsafe impl Plain for u8 {}
// SAFETY: as above.
unsafe impl Plain for u16 {}
// SAFETY: as above.
unsafe impl Plain for u32 {}
// SAFETY: as above.
unsafe impl Plain for f32 {}
// SAFETY: as above.
unsafe impl Plain for [u8; 4] {}
// SAFETY: as above.
unsafe impl Plain for [u16; 4] {}
// SAFETY: `Sphere` is `repr(C)`: a `Vec3` (three `f32`, `repr(C)` in glam) and an `f32`,
// 16 bytes (asserted in `sphere.rs`), no padding.
unsafe impl Plain for crate::Sphere {}

/// What keeps a `Store`'s memory alive.
enum Keep<T> {
    /// A boxed slice made from a `Vec`; rebuilt and freed on drop.
    Owned,
    /// Bytes owned by something else (a file mapping), shared by every `Store` viewing it.
    Shared(
        #[allow(dead_code)] Arc<dyn Send + Sync>,
        std::marker::PhantomData<T>,
    ),
}

/// An immutable array of `T`: owned, or a typed view into shared bytes (a memory map) that
/// keeps them alive. Derefs to `&[T]`.
pub struct Store<T: Plain> {
    ptr: std::ptr::NonNull<T>,
    len: usize,
    keep: Keep<T>,
}

// SAFETY: a `Store` is an immutable `[T]` plus an owner that is `Send + Sync`.
unsafe impl<T: Plain> Send for Store<T> {}
// SAFETY: as above; nothing is mutated through a shared `Store`.
unsafe impl<T: Plain> Sync for Store<T> {}

impl<T: Plain> Store<T> {
    /// A typed view of `count` values at `bytes`, kept alive by `owner`.
    ///
    /// Fails when `bytes` is not `count * size_of::<T>()` long or not aligned for `T`.
    ///
    /// # Safety
    /// `bytes` must lie in memory that `owner` owns and that neither moves nor changes while
    /// `owner` is alive (a read-only file mapping; the file not rewritten in place).
    pub unsafe fn view(
        owner: Arc<dyn Send + Sync>,
        bytes: &[u8],
        count: usize,
    ) -> Result<Store<T>, String> {
        let size = std::mem::size_of::<T>();
        if count.checked_mul(size) != Some(bytes.len()) {
            return Err(format!(
                "{} bytes for {count} values of {size} bytes",
                bytes.len()
            ));
        }
        if !(bytes.as_ptr() as usize).is_multiple_of(std::mem::align_of::<T>()) {
            return Err(format!(
                "data not aligned to {} bytes",
                std::mem::align_of::<T>()
            ));
        }
        let ptr = if count == 0 {
            std::ptr::NonNull::dangling()
        } else {
            std::ptr::NonNull::new(bytes.as_ptr() as *mut T).expect("a slice is not null")
        };
        Ok(Store {
            ptr,
            len: count,
            keep: Keep::Shared(owner, std::marker::PhantomData),
        })
    }

    /// True when the values live in shared (mapped) memory rather than an owned buffer.
    pub fn is_shared(&self) -> bool {
        matches!(self.keep, Keep::Shared(..))
    }

    /// The values as bytes (for writing them to a file).
    pub fn as_bytes(&self) -> &[u8] {
        // SAFETY: `T: Plain` has no padding, so every byte of the slice is initialised.
        unsafe {
            std::slice::from_raw_parts(
                self.ptr.as_ptr() as *const u8,
                std::mem::size_of_val(&**self),
            )
        }
    }
}

impl<T: Plain> From<Vec<T>> for Store<T> {
    fn from(v: Vec<T>) -> Store<T> {
        let b: Box<[T]> = v.into_boxed_slice();
        let len = b.len();
        let ptr = std::ptr::NonNull::new(Box::into_raw(b) as *mut T).expect("a box is not null");
        Store {
            ptr,
            len,
            keep: Keep::Owned,
        }
    }
}

impl<T: Plain> Default for Store<T> {
    fn default() -> Store<T> {
        Store::from(Vec::new())
    }
}

impl<T: Plain> Drop for Store<T> {
    fn drop(&mut self) {
        if let Keep::Owned = self.keep {
            let raw = std::ptr::slice_from_raw_parts_mut(self.ptr.as_ptr(), self.len);
            // SAFETY: `ptr`/`len` came from `Box::into_raw` in `From<Vec<T>>` and are freed once.
            drop(unsafe { Box::from_raw(raw) });
        }
    }
}

impl<T: Plain> std::ops::Deref for Store<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` is valid for `len` values for as long as `keep` holds the memory
        // (owned box, or the owner's bytes per `Store::view`'s contract), and aligned.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Plain> Clone for Store<T> {
    fn clone(&self) -> Store<T> {
        match &self.keep {
            Keep::Owned => Store::from(self.to_vec()),
            Keep::Shared(owner, _) => Store {
                ptr: self.ptr,
                len: self.len,
                keep: Keep::Shared(owner.clone(), std::marker::PhantomData),
            },
        }
    }
}

impl<T: Plain + std::fmt::Debug> std::fmt::Debug for Store<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// CRC-32 (IEEE, as zlib's) of `b`: one pass for up to 16 MiB, above that in parallel pieces
/// combined with `crc32fast`'s `combine` (the same value). The checksum of the stored arrays
/// of `.gtubes` and `.gtscene` files.
pub fn crc32(b: &[u8]) -> u32 {
    use rayon::prelude::*;
    const PIECE: usize = 1 << 24;
    if b.len() <= PIECE {
        return crc32fast::hash(b);
    }
    b.par_chunks(PIECE)
        .map(|c| {
            let mut h = crc32fast::Hasher::new();
            h.update(c);
            h
        })
        .reduce_with(|mut a, h| {
            a.combine(&h);
            a
        })
        .map_or(0, |h| h.finalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owned_and_viewed_read_the_same_values() {
        let owned = Store::from(vec![1u32, 2, 3, 0xdead_beef]);
        assert_eq!(&owned[..], &[1, 2, 3, 0xdead_beef]);
        assert!(!owned.is_shared());
        let bytes: Arc<Vec<u8>> = Arc::new(owned.as_bytes().to_vec());
        let owner: Arc<dyn Send + Sync> = bytes.clone();
        // SAFETY: the Vec's buffer is kept alive by the Arc and never changed.
        let view = unsafe { Store::<u32>::view(owner, &bytes[..], 4) }.unwrap();
        assert!(view.is_shared());
        assert_eq!(&view[..], &owned[..]);
        let copy = view.clone();
        drop(view);
        assert_eq!(copy[3], 0xdead_beef);
        assert_eq!(&owned.clone()[..], &owned[..]);
    }

    #[test]
    fn wrong_length_and_misalignment_are_refused() {
        let bytes: Arc<Vec<u8>> = Arc::new(vec![0u8; 17]);
        let owner: Arc<dyn Send + Sync> = bytes.clone();
        // SAFETY: as above.
        let e = unsafe { Store::<u32>::view(owner.clone(), &bytes[..16], 3) }.unwrap_err();
        assert!(e.contains("16 bytes for 3 values"), "{e}");
        let start = if (bytes.as_ptr() as usize).is_multiple_of(4) {
            1
        } else {
            0
        };
        // SAFETY: as above.
        let e = unsafe { Store::<u32>::view(owner, &bytes[start..start + 8], 2) }.unwrap_err();
        assert!(e.contains("aligned"), "{e}");
    }
}
