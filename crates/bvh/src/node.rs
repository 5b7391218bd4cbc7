//! The 4- and 8-wide nodes and their child encoding.
//!
//! A [`Node4`] stores the boxes of its four children as a structure of arrays, so one SSE load
//! fetches one plane of all four boxes and the slab test runs on four children at once
//! (the layout of Embree's `BVH4::AABBNode` and obvhs' wide nodes).
//!
//! A child is one `u32`:
//! * bit 31 clear: index of an internal node in [`crate::Bvh`]'s node array;
//! * bit 31 set: a leaf. Bits 28..=30 hold `count - 1` (1..=8 primitives), bits 0..=27 the first
//!   slot, so at most [`MAX_PRIMITIVES`] = 2^28 primitives can be addressed;
//! * [`EMPTY`] (`u32::MAX`): unused slot. Its box is inverted (`min = +inf, max = -inf`), so the
//!   slab test rejects it without a branch and traversal never reads the code.

/// Most primitives one [`crate::Bvh`] can address (2^28 = 268,435,456): the leaf code keeps 28 bits
/// for the first slot. At 40 B per link this is 10 GiB of tubes, beyond what gtubes targets.
pub const MAX_PRIMITIVES: usize = 1 << 28;

/// Largest leaf the encoding can hold (3 bits of `count - 1`).
pub const MAX_LEAF: u32 = 8;

/// Code of an unused child slot.
pub(crate) const EMPTY: u32 = u32::MAX;

pub(crate) const LEAF_BIT: u32 = 1 << 31;
const FIRST_MASK: u32 = (1 << 28) - 1;

/// Plane index of `min_x` in [`Node4::planes`]; `max_x` is `+1`, then y, then z.
pub(crate) const fn plane(axis: usize, max: bool) -> usize {
    2 * axis + max as usize
}

/// A 4-wide BVH node: 112 bytes, 16-aligned for SSE loads.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct Node4 {
    /// `[min_x, max_x, min_y, max_y, min_z, max_z]`, each for the four children. Invariant: a used
    /// child's box contains everything below it; an unused child's box is inverted.
    pub planes: [[f32; 4]; 6],
    /// Child codes (see the module docs): internal node index, leaf, or `EMPTY`.
    pub child: [u32; 4],
}

const _: () = assert!(std::mem::size_of::<Node4>() == 112);
const _: () = assert!(std::mem::align_of::<Node4>() == 16);

impl Node4 {
    /// Writes child `i`'s box and code.
    #[cfg(test)]
    pub(crate) fn set(&mut self, i: usize, b: &gtubes_math::Aabb, code: u32) {
        for a in 0..3 {
            self.planes[plane(a, false)][i] = b.min[a];
            self.planes[plane(a, true)][i] = b.max[a];
        }
        self.child[i] = code;
    }

    /// Child `i`'s box (inverted for an unused slot).
    pub fn child_box(&self, i: usize) -> gtubes_math::Aabb {
        let p = &self.planes;
        gtubes_math::Aabb::new(
            gtubes_math::Vec3::new(p[0][i], p[2][i], p[4][i]),
            gtubes_math::Vec3::new(p[1][i], p[3][i], p[5][i]),
        )
    }
}

/// An 8-wide BVH node: 224 bytes, 32-aligned for AVX loads. Same layout and invariants as
/// [`Node4`] with eight lanes per plane row; built and traversed only on CPUs with AVX2.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct Node8 {
    /// `[min_x, max_x, min_y, max_y, min_z, max_z]`, each for the eight children. Invariant: a
    /// used child's box contains everything below it; an unused child's box is inverted.
    pub planes: [[f32; 8]; 6],
    /// Child codes (see the module docs): internal node index, leaf, or `EMPTY`.
    pub child: [u32; 8],
}

const _: () = assert!(std::mem::size_of::<Node8>() == 224);

// SAFETY: `repr(C)` arrays of `f32` and `u32` filling the size exactly (112 and 224 bytes, the
// alignment dividing both), so no padding and no invalid bit patterns.
unsafe impl gtubes_math::Plain for Node4 {}
// SAFETY: as above.
unsafe impl gtubes_math::Plain for Node8 {}
const _: () = assert!(std::mem::align_of::<Node8>() == 32);

/// What the collapse, the flatten and `validate` need of a wide node, for both widths.
pub(crate) trait WideNode: Copy + Send + Sync {
    /// Child slots.
    const W: usize;
    /// A node whose slots are all unused.
    const UNUSED: Self;
    /// Writes child `i`'s box, given as its min and max corners, and code.
    fn set_planes(&mut self, i: usize, lo: &[f32; 3], hi: &[f32; 3], code: u32);
    /// The child codes.
    fn codes(&self) -> &[u32];
    /// The child codes, mutable.
    fn codes_mut(&mut self) -> &mut [u32];
    /// Child `i`'s box (inverted for an unused slot).
    fn child_aabb(&self, i: usize) -> gtubes_math::Aabb;
}

macro_rules! wide_node {
    ($t:ty, $w:expr) => {
        impl WideNode for $t {
            const W: usize = $w;
            const UNUSED: Self = Self {
                planes: [
                    [f32::INFINITY; $w],
                    [f32::NEG_INFINITY; $w],
                    [f32::INFINITY; $w],
                    [f32::NEG_INFINITY; $w],
                    [f32::INFINITY; $w],
                    [f32::NEG_INFINITY; $w],
                ],
                child: [EMPTY; $w],
            };
            #[inline]
            fn set_planes(&mut self, i: usize, lo: &[f32; 3], hi: &[f32; 3], code: u32) {
                for a in 0..3 {
                    self.planes[plane(a, false)][i] = lo[a];
                    self.planes[plane(a, true)][i] = hi[a];
                }
                self.child[i] = code;
            }
            fn codes(&self) -> &[u32] {
                &self.child
            }
            fn codes_mut(&mut self) -> &mut [u32] {
                &mut self.child
            }
            fn child_aabb(&self, i: usize) -> gtubes_math::Aabb {
                let p = &self.planes;
                gtubes_math::Aabb::new(
                    gtubes_math::Vec3::new(p[0][i], p[2][i], p[4][i]),
                    gtubes_math::Vec3::new(p[1][i], p[3][i], p[5][i]),
                )
            }
        }
    };
}
wide_node!(Node4, 4);
wide_node!(Node8, 8);

/// Leaf code for `count` (1..=8) slots starting at `first` (< 2^28).
#[inline]
pub(crate) fn leaf_code(first: u32, count: u32) -> u32 {
    debug_assert!((1..=MAX_LEAF).contains(&count) && (first as usize) < MAX_PRIMITIVES);
    LEAF_BIT | ((count - 1) << 28) | first
}

/// True for leaf codes and `EMPTY`.
#[inline(always)]
pub(crate) fn is_leaf(code: u32) -> bool {
    code & LEAF_BIT != 0
}

/// What a child code names (the module docs), for readers of a stored tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Child {
    /// An unused slot.
    Empty,
    /// The internal node of this index.
    Inner(u32),
    /// A leaf: `count` (1..=8) slots from `first`.
    Leaf {
        /// First slot.
        first: u32,
        /// Number of slots.
        count: u32,
    },
}

/// Decodes a child code.
#[inline]
pub fn decode_child(code: u32) -> Child {
    if code == EMPTY {
        Child::Empty
    } else if is_leaf(code) {
        let (first, count) = leaf_range(code);
        Child::Leaf { first, count }
    } else {
        Child::Inner(code)
    }
}

/// `(first, count)` of a leaf code.
#[inline(always)]
pub(crate) fn leaf_range(code: u32) -> (u32, u32) {
    (code & FIRST_MASK, ((code >> 28) & 7) + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leaf_codes_round_trip() {
        for (first, count) in [(0, 1), (5, 8), (MAX_PRIMITIVES as u32 - 8, 8), (123_456, 3)] {
            let c = leaf_code(first, count);
            assert!(is_leaf(c));
            assert_ne!(c, EMPTY);
            assert_eq!(leaf_range(c), (first, count));
        }
        assert!(!is_leaf(0) && !is_leaf((1 << 31) - 1));
        assert!(is_leaf(EMPTY));
    }
}
