//! Closest-hit and any-hit traversal.
//!
//! Both loops keep one "current" child code and an explicit fixed-size stack, so they never
//! allocate or recurse. A leaf code is handled when it becomes current, so leaves and inner nodes
//! share one front-to-back order.
//!
//! Stack bound: a node pushes at most `W - 1` children (the last becomes current), and the tree
//! depth is at most [`MAX_DEPTH`], so `(W - 1) * MAX_DEPTH + 1` entries always suffice ([`STACK`]
//! for 4-wide, `STACK8` = 540 entries, 4.3 KB, for 8-wide).
//!
//! The 8-wide loops (`closest8`, `any8`) are the 4-wide ones with the AVX test, compiled with
//! `#[target_feature(enable = "avx2")]`; the leaf closure is inlined into them. Measured on the
//! 1M-link scenes (2 threads, CPU seconds, crate README): 8-wide +32% Mrays_cpu on neuron,
//! +17% on streamvar over the 4-wide SSE loop. Sorting the hit children on the stack itself
//! rather than in a staging array: +1-2% on neuron, within noise on streamvar (kept). Tried: a
//! one-compare path for exactly two hits on top of it: 1-5% slower on both scenes, dropped.
//!
//! Closest hit sorts the hit children by entry distance (at most 4, an insertion sort) and pushes
//! the farther ones with their distance; a popped entry farther than the current `t_max` is
//! skipped, which is where the shrinking `t_max` pays off. Any hit skips the sort: shadow rays
//! stop at the first hit anywhere, and the order rarely changes how soon that is.
//!
//! Measured on the 1M-segment bench (crate README): ~50 node visits and ~55 primitive tests per
//! primary ray, ~1.25 us per ray on one core, insensitive to leaf size, so node visits dominate.
//! Tried: a one-compare fast path for two hit children instead of the insertion sort: no
//! measurable change (within the machine's noise), so it was dropped.

use crate::build::MAX_DEPTH;
use crate::node::{is_leaf, leaf_range, Node4, EMPTY};
use crate::simd::RayPre;
#[cfg(target_arch = "x86_64")]
use crate::{node::Node8, simd::avx::RayAvx};
use gtubes_math::Ray;
use std::mem::MaybeUninit;

/// Traversal stack entries; see the module docs for the bound.
const STACK: usize = 3 * MAX_DEPTH as usize + 1;

pub(crate) fn closest<F: FnMut(u32, u32, &mut f32)>(
    nodes: &[Node4],
    ray: &Ray,
    t_min: f32,
    mut t_max: f32,
    mut leaf: F,
) {
    let pre = RayPre::new(ray);
    let mut stack = [MaybeUninit::<(u32, f32)>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                leaf(first, count, &mut t_max);
            }
        } else {
            let node = &nodes[cur as usize];
            let (mask, tn) = pre.hit(node, t_min, t_max);
            if mask != 0 {
                let i = mask.trailing_zeros() as usize;
                let rest = mask & (mask - 1);
                if rest == 0 {
                    cur = node.child[i];
                    continue;
                }
                // Two or more hits: sort by entry distance, descending, then push all but the nearest.
                let mut ks = [(0u32, 0f32); 4];
                let mut k = 0;
                let mut m = mask;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let e = (node.child[i], tn[i]);
                    let mut j = k;
                    while j > 0 && ks[j - 1].1 < e.1 {
                        ks[j] = ks[j - 1];
                        j -= 1;
                    }
                    ks[j] = e;
                    k += 1;
                }
                for e in &ks[..k - 1] {
                    stack[sp] = MaybeUninit::new(*e);
                    sp += 1;
                }
                cur = ks[k - 1].0;
                continue;
            }
        }
        // Pop the nearest pending entry that can still hold a closer hit.
        loop {
            if sp == 0 {
                return;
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

pub(crate) fn any<F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[Node4],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    mut leaf: F,
) -> bool {
    let pre = RayPre::new(ray);
    let mut stack = [MaybeUninit::<u32>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                if leaf(first, count, t_max) {
                    return true;
                }
            }
        } else {
            let node = &nodes[cur as usize];
            let (mut mask, _) = pre.hit(node, t_min, t_max);
            if mask != 0 {
                // Descend into the first hit child, push the others.
                cur = node.child[mask.trailing_zeros() as usize];
                mask &= mask - 1;
                while mask != 0 {
                    stack[sp] = MaybeUninit::new(node.child[mask.trailing_zeros() as usize]);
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

/// Stack entries for the 8-wide traversal: a node leaves at most 7 children on the stack, and
/// the 8-wide depth is within the same [`MAX_DEPTH`] (each wide node spans at least one binary
/// split). `closest8` sorts all hit children on the stack before popping the nearest, so its
/// peak is `7 (MAX_DEPTH - 1) + 8`, the same `7 MAX_DEPTH + 1`.
#[cfg(target_arch = "x86_64")]
const STACK8: usize = 7 * MAX_DEPTH as usize + 1;

/// [`closest`] over 8-wide nodes with the AVX slab test; compiled for AVX2 (the leaf closure is
/// inlined into it).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn closest8<F: FnMut(u32, u32, &mut f32)>(
    nodes: &[Node8],
    ray: &Ray,
    t_min: f32,
    mut t_max: f32,
    mut leaf: F,
) {
    use std::arch::x86_64::*;
    let pre = RayAvx::new(ray);
    let tmin = _mm256_set1_ps(t_min);
    let mut stack = [MaybeUninit::<(u32, f32)>::uninit(); STACK8];
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                leaf(first, count, &mut t_max);
            }
        } else {
            let node = &nodes[cur as usize];
            let (mask, tv) = pre.hit(node, tmin, t_max);
            if mask != 0 {
                let i = mask.trailing_zeros() as usize;
                let rest = mask & (mask - 1);
                if rest == 0 {
                    cur = node.child[i];
                    continue;
                }
                let mut tn = [0f32; 8];
                // SAFETY: `tn` holds 8 floats; the store is unaligned.
                unsafe { _mm256_storeu_ps(tn.as_mut_ptr(), tv) };
                // Two or more hits: insertion-sort them onto the stack itself, farthest lowest,
                // then pop the nearest as the current node (no staging array to copy from).
                let base = sp;
                let mut m = mask;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let e = (node.child[i], tn[i]);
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
        // Pop the nearest pending entry that can still hold a closer hit.
        loop {
            if sp == 0 {
                return;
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

/// [`any`] over 8-wide nodes with the AVX slab test; compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn any8<F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[Node8],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    mut leaf: F,
) -> bool {
    use std::arch::x86_64::*;
    let pre = RayAvx::new(ray);
    let tmin = _mm256_set1_ps(t_min);
    let mut stack = [MaybeUninit::<u32>::uninit(); STACK8];
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                if leaf(first, count, t_max) {
                    return true;
                }
            }
        } else {
            let node = &nodes[cur as usize];
            let (mut mask, _) = pre.hit(node, tmin, t_max);
            if mask != 0 {
                cur = node.child[mask.trailing_zeros() as usize];
                mask &= mask - 1;
                while mask != 0 {
                    stack[sp] = MaybeUninit::new(node.child[mask.trailing_zeros() as usize]);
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
