//! Closest-hit and any-hit traversal.
//!
//! Both loops keep one "current" child code and an explicit fixed-size stack, so they never
//! allocate or recurse. A leaf code is handled when it becomes current, so leaves and inner nodes
//! share one front-to-back order.
//!
//! Each query has one loop, written once over the node width `W` and its slab test
//! ([`SlabTest`]) as an `#[inline(always)]` function, as Embree's `BVHNIntersector1<N>` is one
//! template for every width. The entry points are thin wrappers that pick the test: `closest4`
//! and `any4` (SSE, or the portable test off x86-64) and `closest8` and `any8` (AVX), the
//! latter compiled with `#[target_feature(enable = "avx2")]` so that the loop and the slab test
//! are inlined into one function built for AVX2. The leaf closure is called out of line
//! ([`leaf_out_of_line`]), as it always was with the hand-written loops (measured, crate README).
//!
//! Stack bound: a node pushes at most `W - 1` children (the last becomes current), and the tree
//! depth is at most [`MAX_DEPTH`], so `(W - 1) * MAX_DEPTH + 1` entries always suffice. Closest
//! hit sorts all hit children on the stack before popping the nearest, so its peak is
//! `(W - 1) (MAX_DEPTH - 1) + W`, the same bound. One size, [`STACK`] = 540 entries (4.3 KB)
//! for the widest node, serves both widths: the array is left uninitialised, so the 4-wide loop
//! pays nothing for the spare room (the 8-wide depth is within the same [`MAX_DEPTH`]: each wide
//! node spans at least one binary split).
//!
//! Closest hit sorts the hit children by entry distance (an insertion sort, on the stack itself)
//! and leaves the farther ones there with their distance; a popped entry farther than the
//! current `t_max` is skipped, which is where the shrinking `t_max` pays off. Any hit skips the
//! sort: shadow rays stop at the first hit anywhere, and the order rarely changes how soon that is.
//!
//! Measured on the 1M-link scenes (2 threads, CPU seconds, crate README): 8-wide +32% Mrays_cpu
//! on neuron, +17% on streamvar over the 4-wide SSE loop. Sorting the hit children on the stack
//! itself rather than in a staging array: +1-2% on neuron, within noise on streamvar (kept; the
//! 4-wide loop used the staging array until the loops were merged). Tried: a one-compare path
//! for exactly two hits on top of it: 1-5% slower on both scenes, dropped. The generic loop
//! against the two hand-written copies it replaced: see the crate README.
//!
//! Measured on the 1M-segment bench (crate README): ~50 node visits and ~55 primitive tests per
//! primary ray, ~1.25 us per ray on one core, insensitive to leaf size, so node visits dominate.
//! Tried: a one-compare fast path for two hit children instead of the insertion sort: no
//! measurable change (within the machine's noise), so it was dropped.

use crate::build::MAX_DEPTH;
use crate::node::{is_leaf, leaf_range, Node4, EMPTY};
use crate::simd::{RayPre, SlabTest};
#[cfg(target_arch = "x86_64")]
use crate::{node::Node8, simd::avx::RayAvx};
use gtubes_math::Ray;
use std::mem::MaybeUninit;

/// Widest node, for the stack bound.
const MAX_W: usize = 8;

/// Traversal stack entries for any width up to [`MAX_W`]; see the module docs for the bound.
pub(crate) const STACK: usize = (MAX_W - 1) * MAX_DEPTH as usize + 1;

/// Calls the closest-hit leaf closure through a function of its own, so that the compiler does
/// not inline the scene's leaf kernel into the AVX2 loop: once the loops were generic it did so
/// for the primary-ray leaf (never before), which cost neuron_1m ~3% CPU (crate README).
#[inline(never)]
fn leaf_out_of_line<F: FnMut(u32, u32, &mut f32)>(
    leaf: &mut F,
    first: u32,
    count: u32,
    t_max: &mut f32,
) {
    leaf(first, count, t_max)
}

/// [`leaf_out_of_line`] for the any-hit closure.
#[inline(never)]
fn any_leaf_out_of_line<F: FnMut(u32, u32, f32) -> bool>(
    leaf: &mut F,
    first: u32,
    count: u32,
    t_max: f32,
) -> bool {
    leaf(first, count, t_max)
}

/// The closest-hit loop for every width, from the node or leaf code `start` (0: the root; the
/// packet traversal hands single rays a subtree) with the ray's current `t_max`; returns the
/// final `t_max`.
///
/// # Safety
/// The CPU must support the instruction set `P` is compiled for (see [`SlabTest`]).
#[inline(always)]
pub(crate) unsafe fn closest_loop<const W: usize, P, F>(
    nodes: &[P::Node],
    start: u32,
    ray: &Ray,
    t_min: f32,
    mut t_max: f32,
    mut leaf: F,
) -> f32
where
    P: SlabTest<W>,
    F: FnMut(u32, u32, &mut f32),
{
    const { assert!(W <= MAX_W) };
    // SAFETY (all `P` calls): the caller's contract.
    let pre = unsafe { P::new(ray, t_min) };
    let mut stack = [MaybeUninit::<(u32, f32)>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = start;
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                leaf_out_of_line(&mut leaf, first, count, &mut t_max);
            }
        } else {
            let node = &nodes[cur as usize];
            let (mask, tv) = unsafe { pre.hit(node, t_max) };
            if mask != 0 {
                let child = P::children(node);
                let i = mask.trailing_zeros() as usize;
                let rest = mask & (mask - 1);
                if rest == 0 {
                    cur = child[i];
                    continue;
                }
                let tn = unsafe { P::dists(tv) };
                // Two or more hits: insertion-sort them onto the stack itself, farthest lowest,
                // then pop the nearest as the current node (no staging array to copy from).
                let base = sp;
                let mut m = mask;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let e = (child[i], tn[i]);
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

/// The any-hit loop for every width.
///
/// # Safety
/// The CPU must support the instruction set `P` is compiled for (see [`SlabTest`]).
#[inline(always)]
unsafe fn any_loop<const W: usize, P, F>(
    nodes: &[P::Node],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    mut leaf: F,
) -> bool
where
    P: SlabTest<W>,
    F: FnMut(u32, u32, f32) -> bool,
{
    const { assert!(W <= MAX_W) };
    // SAFETY (all `P` calls): the caller's contract.
    let pre = unsafe { P::new(ray, t_min) };
    let mut stack = [MaybeUninit::<u32>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                if any_leaf_out_of_line(&mut leaf, first, count, t_max) {
                    return true;
                }
            }
        } else {
            let node = &nodes[cur as usize];
            let (mut mask, _) = unsafe { pre.hit(node, t_max) };
            if mask != 0 {
                let child = P::children(node);
                // Descend into the first hit child, push the others.
                cur = child[mask.trailing_zeros() as usize];
                mask &= mask - 1;
                while mask != 0 {
                    stack[sp] = MaybeUninit::new(child[mask.trailing_zeros() as usize]);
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

/// Closest hit over 4-wide nodes: SSE on x86-64, the portable test elsewhere.
pub(crate) fn closest4<F: FnMut(u32, u32, &mut f32)>(
    nodes: &[Node4],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) {
    // SAFETY: the 4-wide test needs only the baseline target.
    unsafe { closest_loop::<4, RayPre, F>(nodes, 0, ray, t_min, t_max, leaf) };
}

/// Any hit over 4-wide nodes: SSE on x86-64, the portable test elsewhere.
pub(crate) fn any4<F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[Node4],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) -> bool {
    // SAFETY: the 4-wide test needs only the baseline target.
    unsafe { any_loop::<4, RayPre, F>(nodes, ray, t_min, t_max, leaf) }
}

/// Closest hit over 8-wide nodes with the AVX test; compiled for AVX2 (the loop and the leaf
/// closure are inlined into it).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn closest8<F: FnMut(u32, u32, &mut f32)>(
    nodes: &[Node8],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) {
    // SAFETY: this function runs only where AVX2 is enabled.
    unsafe { closest_loop::<8, RayAvx, F>(nodes, 0, ray, t_min, t_max, leaf) };
}

/// Any hit over 8-wide nodes with the AVX test; compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn any8<F: FnMut(u32, u32, f32) -> bool>(
    nodes: &[Node8],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    leaf: F,
) -> bool {
    // SAFETY: this function runs only where AVX2 is enabled.
    unsafe { any_loop::<8, RayAvx, F>(nodes, ray, t_min, t_max, leaf) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::RayScalar;
    use crate::{BuildOptions, Bvh, Nodes};
    use gtubes_math::{Aabb, Vec3};
    use gtubes_testkit::Rng;

    /// Random short segments' boxes in `[-1, 1]^3`.
    fn boxes(rng: &mut Rng, n: usize) -> Vec<Aabb> {
        (0..n)
            .map(|_| {
                let p = rng.vec3();
                let q = p + 0.1 * rng.vec3();
                Aabb::new(p.min(q), p.max(q))
            })
            .collect()
    }

    /// Every leaf visit, in order, with the `t_max` it was given; the leaf lowers `t_max` to
    /// the box's entry, so culling is exercised.
    type Trace = Vec<(u32, u32, f32)>;

    fn closest_trace<const W: usize, P: SlabTest<W>>(
        nodes: &[P::Node],
        slot: &[Aabb],
        ray: &Ray,
    ) -> Trace {
        let mut trace = Vec::new();
        let leaf = |first: u32, count: u32, t_max: &mut f32| {
            trace.push((first, count, *t_max));
            for s in first..first + count {
                if let Some((t, _)) = slot[s as usize].intersect(ray, *t_max) {
                    *t_max = t;
                }
            }
        };
        // SAFETY: called only with tests the CPU supports (checked by the callers).
        unsafe { closest_loop::<W, P, _>(nodes, 0, ray, 0.0, f32::INFINITY, leaf) };
        trace
    }

    fn any_trace<const W: usize, P: SlabTest<W>>(nodes: &[P::Node], ray: &Ray) -> Trace {
        let mut trace = Vec::new();
        let leaf = |first: u32, count: u32, t_max: f32| {
            trace.push((first, count, t_max));
            false
        };
        // SAFETY: as above.
        unsafe { any_loop::<W, P, _>(nodes, ray, 0.0, 100.0, leaf) };
        trace
    }

    /// The loops visit the same leaves in the same order with every test of a width: the
    /// portable test against the one traversal uses (SSE on x86-64), and against AVX for 8-wide
    /// trees where the CPU has AVX2.
    #[test]
    fn each_test_gives_the_same_traversal() {
        let mut rng = Rng::new(3);
        let prims = boxes(&mut rng, 3000);
        for wide8 in [false, true] {
            let opts = BuildOptions {
                wide8,
                ..BuildOptions::default()
            };
            let bvh = Bvh::build(&prims, &opts);
            let slot: Vec<Aabb> = bvh.order().iter().map(|&i| prims[i as usize]).collect();
            let mut visits = 0;
            for _ in 0..300 {
                // From around the scene towards its middle.
                let o = rng.vec3() * 2.0;
                let ray = Ray::new(o, (rng.vec3() * 0.5 - o).normalize_or(Vec3::X));
                match &bvh.nodes {
                    Nodes::N4(n) => {
                        let s = closest_trace::<4, RayScalar>(n, &slot, &ray);
                        assert_eq!(s, closest_trace::<4, RayPre>(n, &slot, &ray));
                        let a = any_trace::<4, RayScalar>(n, &ray);
                        assert_eq!(a, any_trace::<4, RayPre>(n, &ray));
                        visits += s.len() + a.len();
                    }
                    #[cfg(target_arch = "x86_64")]
                    Nodes::N8(n) => {
                        let s = closest_trace::<8, RayScalar>(n, &slot, &ray);
                        assert_eq!(s, closest_trace::<8, RayAvx>(n, &slot, &ray));
                        let a = any_trace::<8, RayScalar>(n, &ray);
                        assert_eq!(a, any_trace::<8, RayAvx>(n, &ray));
                        visits += s.len() + a.len();
                    }
                    #[cfg(not(target_arch = "x86_64"))]
                    Nodes::N8(_) => unreachable!(),
                }
            }
            assert!(
                visits > 1000,
                "{visits} leaf visits: the rays miss the scene"
            );
        }
    }
}
