//! Closest-hit and any-hit traversal of the quantized tree: the loops of `gtubes-bvh`'s
//! `traverse.rs` (one current child, a fixed stack, hit children insertion-sorted onto the
//! stack by entry distance, popped entries beyond `t_max` skipped), over [`QNode`]s whose
//! children are expanded from the two bases. Each loop is written once, `#[inline(always)]`,
//! and instantiated twice: inside a function compiled for AVX2 (chosen at run time) and in a
//! portable one.

use std::mem::MaybeUninit;

use gtubes_math::Ray;

use super::qnode::{Child, QNode, RayQ};

/// Deepest tree the stack serves (checked when the tree is converted).
pub(crate) const MAX_DEPTH: usize = 128;

/// A node pushes at most 7 children; see `gtubes-bvh`'s `traverse.rs` for the bound.
pub(crate) const STACK: usize = 7 * MAX_DEPTH + 1;

pub(crate) const ROOT: Child = Child { index: 0, count: 0 };

#[inline(never)]
fn leaf_out_of_line<F: FnMut(u32, u32, &mut f32)>(leaf: &mut F, c: Child, t_max: &mut f32) {
    leaf(c.index, c.count, t_max)
}

#[inline(never)]
fn any_leaf_out_of_line<F: FnMut(u32, u32, f32) -> bool>(leaf: &mut F, c: Child, t: f32) -> bool {
    leaf(c.index, c.count, t)
}

#[inline(always)]
fn test<const AVX: bool>(pre: &RayQ, n: &QNode, t_max: f32) -> (u32, [f32; 8]) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: `AVX` is true only inside `closest_avx2`/`any_avx2`, reached after detection.
        return unsafe { pre.hit_avx2(n, t_max) };
    }
    pre.hit_scalar(n, t_max)
}

/// The closest-hit walk of the subtree `start` (a node or a leaf); returns the final `t_max`.
#[inline(always)]
pub(crate) fn closest_loop<const AVX: bool, F: FnMut(u32, u32, &mut f32)>(
    nodes: &[QNode],
    start: Child,
    ray: &Ray,
    t_min: f32,
    mut t_max: f32,
    mut leaf: F,
) -> f32 {
    if nodes.is_empty() {
        return t_max;
    }
    let pre = RayQ::new(ray, t_min);
    let mut stack = [MaybeUninit::<(Child, f32)>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = start;
    loop {
        if cur.count > 0 {
            leaf_out_of_line(&mut leaf, cur, &mut t_max);
        } else {
            let node = &nodes[cur.index as usize];
            let (mask, tn) = test::<AVX>(&pre, node, t_max);
            if mask != 0 {
                let rest = mask & (mask - 1);
                if rest == 0 {
                    cur = node.child(mask.trailing_zeros() as usize);
                    continue;
                }
                let base = sp;
                let mut m = mask;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let e = (node.child(i), tn[i]);
                    let mut j = sp;
                    // SAFETY: entries in `base..sp` were written in this loop.
                    while j > base && unsafe { stack[j - 1].assume_init().1 } < e.1 {
                        stack[j] = stack[j - 1];
                        j -= 1;
                    }
                    stack[j] = MaybeUninit::new(e);
                    sp += 1;
                }
                sp -= 1;
                // SAFETY: written just above.
                cur = unsafe { stack[sp].assume_init().0 };
                continue;
            }
        }
        loop {
            if sp == 0 {
                return t_max;
            }
            sp -= 1;
            // SAFETY: entries below `sp` were all written by the pushes above.
            let (c, t) = unsafe { stack[sp].assume_init() };
            if t <= t_max {
                cur = c;
                break;
            }
        }
    }
}

#[inline(always)]
fn any_loop<const AVX: bool, F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[QNode],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    mut leaf: F,
) -> bool {
    if nodes.is_empty() {
        return false;
    }
    let pre = RayQ::new(ray, t_min);
    let mut stack = [MaybeUninit::<Child>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = ROOT;
    loop {
        if cur.count > 0 {
            if any_leaf_out_of_line(&mut leaf, cur, t_max) {
                return true;
            }
        } else {
            let node = &nodes[cur.index as usize];
            let (mut mask, _) = test::<AVX>(&pre, node, t_max);
            if mask != 0 {
                cur = node.child(mask.trailing_zeros() as usize);
                mask &= mask - 1;
                while mask != 0 {
                    stack[sp] = MaybeUninit::new(node.child(mask.trailing_zeros() as usize));
                    sp += 1;
                    mask &= mask - 1;
                }
                continue;
            }
        }
        if sp == 0 {
            return false;
        }
        sp -= 1;
        // SAFETY: entries below `sp` were all written by the pushes above.
        cur = unsafe { stack[sp].assume_init() };
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn closest_avx2<F: FnMut(u32, u32, &mut f32)>(
    nodes: &[QNode],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) {
    closest_loop::<true, F>(nodes, ROOT, ray, t_min, t_max, leaf);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn any_avx2<F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[QNode],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) -> bool {
    any_loop::<true, F>(nodes, ray, t_min, t_max, leaf)
}

/// Closest-hit traversal: `leaf(first, count, &mut t_max)` as `gtubes_bvh::Bvh::closest`.
#[inline]
pub(crate) fn closest<F: FnMut(u32, u32, &mut f32)>(
    nodes: &[QNode],
    avx2: bool,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is set only where the CPU has AVX2 and POPCNT.
        return unsafe { closest_avx2(nodes, ray, t_min, t_max, leaf) };
    }
    let _ = avx2;
    closest_loop::<false, F>(nodes, ROOT, ray, t_min, t_max, leaf);
}

/// Any-hit traversal: stops when `leaf(first, count, t_max)` returns true, as
/// `gtubes_bvh::Bvh::any`.
#[inline]
pub(crate) fn any<F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[QNode],
    avx2: bool,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is set only where the CPU has AVX2 and POPCNT.
        return unsafe { any_avx2(nodes, ray, t_min, t_max, leaf) };
    }
    let _ = avx2;
    any_loop::<false, F>(nodes, ray, t_min, t_max, leaf)
}
