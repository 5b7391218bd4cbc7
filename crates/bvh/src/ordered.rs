//! Ordered traversal: leaves in increasing order of the distance at which the ray enters their
//! box. Transparency needs it.
//!
//! Closest-hit traversal visits leaves roughly front to back, which is all a single nearest hit
//! needs. Compositing the exterior surfaces of a union front to back needs more: before a
//! surface at distance `t` may be composited, every primitive that could still begin before `t`
//! must have been seen (it could hide that surface inside itself). A primitive inside a box
//! begins no earlier than the ray enters the box, so if leaves come in order of box entry, the
//! entry of the leaf about to be visited is a *frontier*: every interval starting before it is
//! already known. The leaf closure receives that frontier.
//!
//! The order comes from a binary min-heap of (entry distance, child code) instead of a stack.
//! Its size is not bounded by the tree depth (every box the ray pierces can wait in it), so the
//! caller lends a `Vec` that is reused from ray to ray: no allocation once it has grown.
//!
//! Entry distances are the slab test's, rounded like any other: a box's computed entry may
//! exceed the true one by a few ulps. Callers that finalise boundaries against the frontier
//! allow that slack (the scene's surface sweep does).

use crate::node::{is_leaf, leaf_range, Node4, EMPTY};
use crate::simd::RayPre;
#[cfg(target_arch = "x86_64")]
use crate::{node::Node8, simd::avx::RayAvx};
use gtubes_math::Ray;

/// Reusable heap storage for [`crate::Bvh::ordered`].
#[derive(Clone, Debug, Default)]
pub struct OrderedScratch {
    heap: Vec<(f32, u32)>,
}

impl OrderedScratch {
    #[inline(always)]
    fn push(&mut self, e: (f32, u32)) {
        let h = &mut self.heap;
        h.push(e);
        let mut i = h.len() - 1;
        while i > 0 {
            let p = (i - 1) / 2;
            if h[p].0 <= e.0 {
                break;
            }
            h[i] = h[p];
            i = p;
        }
        h[i] = e;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(f32, u32)> {
        let h = &mut self.heap;
        let last = h.pop()?;
        if h.is_empty() {
            return Some(last);
        }
        let top = h[0];
        let n = h.len();
        let mut i = 0;
        loop {
            let l = 2 * i + 1;
            if l >= n {
                break;
            }
            let r = l + 1;
            let c = if r < n && h[r].0 < h[l].0 { r } else { l };
            if h[c].0 >= last.0 {
                break;
            }
            h[i] = h[c];
            i = c;
        }
        h[i] = last;
        Some(top)
    }
}

/// The shared loop: `test(node)` returns the hit mask, the entry distances and the child codes.
#[inline(always)]
fn run<const W: usize, T, F>(
    scratch: &mut OrderedScratch,
    t_min: f32,
    mut t_max: f32,
    mut test: T,
    mut leaf: F,
) where
    T: FnMut(u32, f32) -> (u32, [f32; W], [u32; W]),
    F: FnMut(u32, u32, f32, &mut f32) -> bool,
{
    scratch.heap.clear();
    scratch.push((t_min, 0));
    while let Some((t, code)) = scratch.pop() {
        if t > t_max {
            // Every other entry is at least as far: nothing left can matter.
            break;
        }
        if is_leaf(code) {
            if code != EMPTY {
                let (first, count) = leaf_range(code);
                if !leaf(first, count, t, &mut t_max) {
                    break;
                }
            }
            continue;
        }
        let (mut mask, tn, child) = test(code, t_max);
        while mask != 0 {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            scratch.push((tn[i], child[i]));
        }
    }
    scratch.heap.clear();
}

/// 4-wide (SSE or portable) ordered traversal.
pub(crate) fn ordered4<F: FnMut(u32, u32, f32, &mut f32) -> bool>(
    nodes: &[Node4],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut OrderedScratch,
    leaf: F,
) {
    let pre = RayPre::new(ray);
    let test = |code: u32, t_max: f32| {
        let n = &nodes[code as usize];
        let (mask, tn) = pre.hit(n, t_min, t_max);
        (mask, tn, n.child)
    };
    run::<4, _, _>(scratch, t_min, t_max, test, leaf);
}

/// 8-wide ordered traversal with the AVX slab test; compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn ordered8<F: FnMut(u32, u32, f32, &mut f32) -> bool>(
    nodes: &[Node8],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut OrderedScratch,
    leaf: F,
) {
    use std::arch::x86_64::*;
    let pre = RayAvx::new(ray);
    let tmin = _mm256_set1_ps(t_min);
    let test = |code: u32, t_max: f32| {
        let n = &nodes[code as usize];
        let (mask, tv) = pre.hit(n, tmin, t_max);
        let mut tn = [0f32; 8];
        // SAFETY: `tn` holds 8 floats; the store is unaligned.
        unsafe { _mm256_storeu_ps(tn.as_mut_ptr(), tv) };
        (mask, tn, n.child)
    };
    run::<8, _, _>(scratch, t_min, t_max, test, leaf);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heap_pops_in_order() {
        let mut s = OrderedScratch::default();
        let mut x = 12345u32;
        let mut v = Vec::new();
        for i in 0..500 {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let t = (x >> 8) as f32 / 65536.0;
            v.push(t);
            s.push((t, i));
        }
        v.sort_by(f32::total_cmp);
        let got: Vec<f32> = std::iter::from_fn(|| s.pop().map(|e| e.0)).collect();
        assert_eq!(got, v);
    }
}
