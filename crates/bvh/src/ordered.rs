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
use crate::simd::{RayPre, SlabTest};
#[cfg(target_arch = "x86_64")]
use crate::{node::Node8, simd::avx::RayAvx};
use gtubes_math::Ray;

/// Reusable heap storage for [`crate::Bvh::ordered`].
#[derive(Clone, Debug, Default)]
pub struct OrderedScratch {
    heap: Vec<Entry>,
}

/// A waiting child: box entry and exit distances and its code.
#[derive(Clone, Copy, Debug)]
struct Entry {
    t_in: f32,
    t_out: f32,
    code: u32,
}

/// What the leaf closure of [`crate::Bvh::ordered`] may tighten as it learns about the ray.
#[derive(Clone, Copy, Debug)]
pub struct Cull {
    /// Boxes entered beyond this are not visited.
    pub t_max: f32,
    /// Boxes the ray leaves before this are not visited: the caller knows everything it
    /// needs up to here (a transparency sweep inside a run of overlapping tubes).
    pub covered: f32,
}

impl OrderedScratch {
    #[inline(always)]
    fn push(&mut self, e: Entry) {
        let h = &mut self.heap;
        h.push(e);
        let mut i = h.len() - 1;
        while i > 0 {
            let p = (i - 1) / 2;
            if h[p].t_in <= e.t_in {
                break;
            }
            h[i] = h[p];
            i = p;
        }
        h[i] = e;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<Entry> {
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
            let c = if r < n && h[r].t_in < h[l].t_in { r } else { l };
            if h[c].t_in >= last.t_in {
                break;
            }
            h[i] = h[c];
            i = c;
        }
        h[i] = last;
        Some(top)
    }
}

/// Calls the leaf closure through a function of its own, as `traverse.rs` does and for the same
/// reason (the compiler otherwise inlines the scene's leaf into the AVX2 loop).
#[inline(never)]
fn leaf_out_of_line<F: FnMut(u32, u32, f32, &mut Cull) -> bool>(
    leaf: &mut F,
    first: u32,
    count: u32,
    t_in: f32,
    cull: &mut Cull,
) -> bool {
    leaf(first, count, t_in, cull)
}

/// The loop for every width (one loop, as in `traverse.rs`).
///
/// # Safety
/// The CPU must support the instruction set `P` is compiled for (see [`SlabTest`]).
#[inline(always)]
unsafe fn ordered_loop<const W: usize, P, F>(
    nodes: &[P::Node],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut OrderedScratch,
    mut leaf: F,
) where
    P: SlabTest<W>,
    F: FnMut(u32, u32, f32, &mut Cull) -> bool,
{
    // SAFETY (all `P` calls): the caller's contract.
    let pre = unsafe { P::new(ray, t_min) };
    let mut cull = Cull {
        t_max,
        covered: f32::NEG_INFINITY,
    };
    scratch.heap.clear();
    scratch.push(Entry {
        t_in: t_min,
        t_out: t_max,
        code: 0,
    });
    while let Some(e) = scratch.pop() {
        if e.t_in > cull.t_max {
            // Every other entry is at least as far: nothing left can matter.
            break;
        }
        if e.t_out < cull.covered {
            continue;
        }
        if is_leaf(e.code) {
            if e.code != EMPTY {
                let (first, count) = leaf_range(e.code);
                if !leaf_out_of_line(&mut leaf, first, count, e.t_in, &mut cull) {
                    break;
                }
            }
            continue;
        }
        let node = &nodes[e.code as usize];
        let (mut mask, tn, tf) = unsafe { pre.hit_range(node, cull.t_max) };
        let child = P::children(node);
        while mask != 0 {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            if tf[i] >= cull.covered {
                scratch.push(Entry {
                    t_in: tn[i],
                    t_out: tf[i],
                    code: child[i],
                });
            }
        }
    }
    scratch.heap.clear();
}

/// 4-wide (SSE or portable) ordered traversal.
pub(crate) fn ordered4<F: FnMut(u32, u32, f32, &mut Cull) -> bool>(
    nodes: &[Node4],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut OrderedScratch,
    leaf: F,
) {
    // SAFETY: the 4-wide test needs only the baseline target.
    unsafe { ordered_loop::<4, RayPre, F>(nodes, ray, t_min, t_max, scratch, leaf) }
}

/// 8-wide ordered traversal with the AVX slab test; compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn ordered8<F: FnMut(u32, u32, f32, &mut Cull) -> bool>(
    nodes: &[Node8],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut OrderedScratch,
    leaf: F,
) {
    // SAFETY: this function runs only where AVX2 is enabled.
    unsafe { ordered_loop::<8, RayAvx, F>(nodes, ray, t_min, t_max, scratch, leaf) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heap_pops_in_order() {
        let mut s = OrderedScratch::default();
        let mut rng = gtubes_testkit::Rng::new(12345);
        let mut v = Vec::new();
        for i in 0..500 {
            // Coarse values, so that ties occur.
            let t = rng.below(1000) as f32 / 4.0;
            v.push(t);
            s.push(Entry {
                t_in: t,
                t_out: t,
                code: i,
            });
        }
        v.sort_by(f32::total_cmp);
        let got: Vec<f32> = std::iter::from_fn(|| s.pop().map(|e| e.t_in)).collect();
        assert_eq!(got, v);
    }
}
