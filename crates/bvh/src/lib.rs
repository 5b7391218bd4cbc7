//! gtubes-bvh: a wide bounding volume hierarchy over axis-aligned boxes: 8-wide nodes traced
//! with AVX2 where the CPU has it (detected at run time), 4-wide nodes traced with SSE (or a
//! portable loop off x86-64) elsewhere.
//!
//! The BVH never sees tube geometry: it is built from one [`Aabb`] per primitive and traversal
//! calls back into a closure for each leaf it reaches (the split Embree makes between builders and
//! primitive intersectors), so the scene crate alone joins boxes, tubes and intersectors.
//!
//! Leaves are contiguous ranges of *slots*; slot `k` holds original primitive [`Bvh::order`]`()[k]`.
//! The owner reorders its primitives into slot order once, so a leaf reads adjacent memory, then
//! calls [`Bvh::drop_order`].
//!
//! ```
//! use gtubes_bvh::{BuildOptions, Bvh};
//! use gtubes_math::{Aabb, Ray, Vec3};
//!
//! // Three unit boxes along x.
//! let boxes: Vec<Aabb> = (0..3).map(|i| Aabb::sphere(Vec3::new(3.0 * i as f32, 0.0, 0.0), 1.0)).collect();
//! let bvh = Bvh::build(&boxes, &BuildOptions::default());
//! bvh.validate(&boxes).unwrap();
//!
//! // Closest box along +x from x = -5: the leaf closure plays the primitive intersector.
//! let ray = Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X);
//! let mut best = None;
//! bvh.closest(&ray, 0.0, f32::INFINITY, |first, count, t_max| {
//!     for slot in first..first + count {
//!         let prim = bvh.order()[slot as usize];
//!         if let Some((t, _)) = boxes[prim as usize].intersect(&ray, *t_max) {
//!             *t_max = t;
//!             best = Some(prim);
//!         }
//!     }
//! });
//! assert_eq!(best, Some(0));
//! ```
#![deny(missing_docs)]

mod build;
mod cluster;
mod collapse;
mod join;
mod node;
#[cfg(target_arch = "x86_64")]
mod packet;
mod simd;
mod traverse;
mod validate;

use gtubes_math::{Aabb, Ray, Store};
pub use join::TopTree;
pub use node::{decode_child, Child, Node4, Node8, MAX_LEAF, MAX_PRIMITIVES};

/// Rays per packet of [`Bvh::closest_packet`] (a 4 × 2 block of primary rays).
pub const PACKET: usize = 8;

/// Build parameters. The defaults are the measured choice for thin-tube scenes (crate README).
#[derive(Clone, Debug)]
pub struct BuildOptions {
    /// Most primitives per leaf, 1..=[`MAX_LEAF`] (larger values are clamped). Larger leaves mean
    /// fewer nodes (bytes per primitive) but more primitive tests per ray.
    pub max_leaf: u32,
    /// SAH cost of one 4-wide node visit relative to one primitive test, used by the collapse
    /// into wide nodes. Higher values give larger leaves and fewer nodes. Measured on the 1M-link
    /// scenes (crate README): C_t = 4 gives ~17 B of nodes per link (full nodes, ~2.2 links per
    /// leaf), within the 20 B/link BVH budget; C_t = 3 needs ~23 B for ~3% more speed,
    /// C_t = 5 ~13 B at the same speed within noise. An 8-wide tree prices its node visit at
    /// 1.75 times this (measured, crate README).
    pub traversal_cost: f32,
    /// SAH bins per axis, 2..=32.
    pub bins: u32,
    /// Build 8-wide nodes ([`Node8`]) and trace them with AVX2 when the CPU has AVX2 (checked at
    /// run time). `false`, or a CPU without AVX2, or a non-x86 target, gives 4-wide nodes
    /// ([`Node4`]) and the SSE (x86-64) or portable test; tests set it to cover that fallback.
    pub wide8: bool,
    /// Split the top of the tree over grid cells of references (a clustered top, HLBVH-like,
    /// `src/cluster.rs`) instead of over the references themselves, for inputs of at least
    /// 32k primitives: fewer passes over the references. `false` gives the plain binned SAH
    /// all the way down.
    pub clustered_top: bool,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            max_leaf: 8,
            traversal_cost: 4.0,
            bins: 16,
            wide8: true,
            clustered_top: true,
        }
    }
}

/// The node array, root first, in the width chosen at build time.
#[derive(Clone, Debug)]
pub(crate) enum Nodes {
    /// 4-wide nodes: the SSE (x86-64) or portable traversal.
    N4(Store<Node4>),
    /// 8-wide nodes: built only when the CPU has AVX2, traced only with the AVX2 traversal.
    N8(Store<Node8>),
}

/// True when this CPU runs the 8-wide AVX2 traversal (AVX2 and POPCNT: the packet walks and
/// the leaf closures they call are compiled for both; every AVX2 CPU has POPCNT).
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// A built hierarchy: 4- or 8-wide nodes (node 0 is the root) and the slot order.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Nodes,
    order: Vec<u32>,
    n_slots: usize,
    bounds: Aabb,
}

impl Bvh {
    /// Binned-SAH build over primitive boxes, parallel with rayon; the tree is identical for any
    /// thread count. Empty (inverted or NaN) boxes are allowed: they sit in leaves but no ray
    /// reaches them through their own box.
    ///
    /// # Panics
    /// When `bounds.len() > MAX_PRIMITIVES` (2^28); [`Bvh::try_build`] returns an error instead.
    pub fn build(bounds: &[Aabb], opts: &BuildOptions) -> Bvh {
        let bvh = Self::build_raw(bounds.len(), |i| bounds[i], opts);
        debug_assert_eq!(bvh.validate(bounds), Ok(()));
        bvh
    }

    /// [`Bvh::build`] over `n` boxes computed on demand: `box_of(i)` is called once for each
    /// `i < n` (in parallel), and the tree is the one [`Bvh::build`] gives for the array of those
    /// boxes. A caller that derives its boxes (the scene's link bounds) then needs no box array
    /// during the build, 24 B per primitive less at the peak.
    ///
    /// # Panics
    /// When `n > MAX_PRIMITIVES` (2^28).
    pub fn build_fn(n: usize, box_of: impl Fn(usize) -> Aabb + Sync, opts: &BuildOptions) -> Bvh {
        let bvh = Self::build_raw(n, &box_of, opts);
        #[cfg(debug_assertions)]
        {
            let bounds: Vec<Aabb> = (0..n).map(&box_of).collect();
            debug_assert_eq!(bvh.validate(&bounds), Ok(()));
        }
        bvh
    }

    fn build_raw(n: usize, box_of: impl Fn(usize) -> Aabb + Sync, opts: &BuildOptions) -> Bvh {
        let (nodes, order, total) = build::build(n, box_of, opts, opts.wide8 && has_avx2());
        Bvh {
            nodes,
            order,
            n_slots: n,
            bounds: total,
        }
    }

    /// [`Bvh::build`] that reports too many primitives instead of panicking.
    pub fn try_build(bounds: &[Aabb], opts: &BuildOptions) -> Result<Bvh, String> {
        if bounds.len() > MAX_PRIMITIVES {
            return Err(format!(
                "{} primitives exceed the limit of {MAX_PRIMITIVES}",
                bounds.len()
            ));
        }
        Ok(Self::build(bounds, opts))
    }

    /// Slot order: slot `k` holds original primitive `order()[k]`. Empty after [`Bvh::drop_order`].
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Frees the order once the owner has reordered its primitives (4 B per primitive).
    pub fn drop_order(&mut self) {
        self.order = Vec::new();
    }

    /// Box of all non-empty primitive boxes ([`Aabb::EMPTY`] when there are none).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Bytes held: nodes plus the order while it is kept. For bytes-per-link reports.
    pub fn memory_bytes(&self) -> usize {
        let nodes = match &self.nodes {
            Nodes::N4(n) => std::mem::size_of_val(&n[..]),
            Nodes::N8(n) => std::mem::size_of_val(&n[..]),
        };
        nodes + self.order.len() * 4
    }

    /// Number of wide nodes, 4- or 8-wide (at least 1: the root).
    pub fn node_count(&self) -> usize {
        match &self.nodes {
            Nodes::N4(n) => n.len(),
            Nodes::N8(n) => n.len(),
        }
    }

    /// Slots per node: 8 when the tree was built 8-wide (AVX2), else 4.
    pub fn width(&self) -> usize {
        match &self.nodes {
            Nodes::N4(_) => 4,
            Nodes::N8(_) => 8,
        }
    }

    /// Number of slots (primitives the tree was built over).
    pub fn len(&self) -> usize {
        self.n_slots
    }

    /// True when built over no primitives.
    pub fn is_empty(&self) -> bool {
        self.n_slots == 0
    }

    /// The 4-wide nodes, root first (for statistics and external traversals); empty when the
    /// tree is 8-wide (see [`Bvh::nodes8`]).
    pub fn nodes(&self) -> &[Node4] {
        match &self.nodes {
            Nodes::N4(n) => n,
            Nodes::N8(_) => &[],
        }
    }

    /// The 8-wide nodes, root first; empty when the tree is 4-wide (see [`Bvh::nodes`]).
    pub fn nodes8(&self) -> &[Node8] {
        match &self.nodes {
            Nodes::N4(_) => &[],
            Nodes::N8(n) => n,
        }
    }

    /// Closest-hit traversal, front to back. `leaf(first_slot, count, &mut t_max)` tests slots
    /// `first..first + count` and lowers `t_max` when it finds a closer hit; traversal then culls
    /// boxes beyond the lowered `t_max`. `ray.dir` may have zero components.
    #[inline]
    pub fn closest<F: FnMut(u32, u32, &mut f32)>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        leaf: F,
    ) {
        match &self.nodes {
            Nodes::N4(n) => traverse::closest4(n, ray, t_min, t_max, leaf),
            // SAFETY: `N8` is built only when the CPU has AVX2 (`Bvh::build`).
            #[cfg(target_arch = "x86_64")]
            Nodes::N8(n) => unsafe { traverse::closest8(n, ray, t_min, t_max, leaf) },
            #[cfg(not(target_arch = "x86_64"))]
            Nodes::N8(_) => unreachable!("8-wide nodes need x86-64 AVX2"),
        }
    }

    /// [`Bvh::closest_packet`] for `K` packets traced as one packet of `8 K` rays (bit
    /// `8 r + l` of `lanes` for `rays[r][l]`, with its own `t_max[r][l]`): `leaf(lanes, first,
    /// count, t_max)` tests slots `first..first + count` for every ray of its `lanes` and lowers
    /// their `t_max`, leaving the other lanes alone. The same guarantee as
    /// [`Bvh::closest_packet`]; rays that share their origin (a block's sub-pixel samples) pay
    /// each node's frustum test once for all of them (`packet.rs`). `K` is 1 to 8.
    #[inline]
    pub fn closest_packets<const K: usize, F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K])>(
        &self,
        rays: &[[Ray; PACKET]; K],
        lanes: u64,
        t_min: f32,
        t_max: &mut [[f32; PACKET]; K],
        mut leaf: F,
    ) {
        match &self.nodes {
            // SAFETY: `N8` is built only when the CPU has AVX2 (`Bvh::build`).
            #[cfg(target_arch = "x86_64")]
            Nodes::N8(n) => unsafe { packet::closest_packets8(n, rays, lanes, t_min, t_max, leaf) },
            _ => {
                for i in 0..K * PACKET {
                    let (r, l) = (i / PACKET, i % PACKET);
                    if lanes >> i & 1 == 1 {
                        let t0 = t_max[r][l];
                        self.closest(&rays[r][l], t_min, t0, |first, count, t| {
                            t_max[r][l] = *t;
                            leaf(1 << i, first, count, t_max);
                            *t = t_max[r][l];
                        });
                    }
                }
            }
        }
    }

    /// [`Bvh::closest`] for the rays `lanes` of `rays` (bit `i` for `rays[i]`) at once, each with
    /// its own `t_max[i]`: `leaf(lanes, first, count, t_max)` tests slots `first..first + count`
    /// for every ray in its `lanes` and lowers their `t_max`, and must leave the other lanes
    /// alone. Each ray sees every leaf the single-ray traversal would show it that can hold a
    /// hit nearer than its current `t_max`, so the nearest hits are the single-ray ones; the order
    /// of the leaves differs (`packet.rs`). 8-wide trees trace the rays together, SIMD over the
    /// rays (coherent rays, such as a block of primary rays, share their node visits); 4-wide
    /// trees trace them one by one.
    #[inline]
    pub fn closest_packet<F: FnMut(u32, u32, u32, &mut [f32; PACKET])>(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_min: f32,
        t_max: &mut [f32; PACKET],
        mut leaf: F,
    ) {
        match &self.nodes {
            // SAFETY: `N8` is built only when the CPU has AVX2 (`Bvh::build`).
            #[cfg(target_arch = "x86_64")]
            Nodes::N8(n) => unsafe { packet::closest_packet8(n, rays, lanes, t_min, t_max, leaf) },
            _ => {
                for (i, ray) in rays.iter().enumerate() {
                    if lanes >> i & 1 == 1 {
                        let t0 = t_max[i];
                        self.closest(ray, t_min, t0, |first, count, t| {
                            t_max[i] = *t;
                            leaf(1 << i, first, count, t_max);
                            *t = t_max[i];
                        });
                    }
                }
            }
        }
    }

    /// Any-hit (shadow) traversal: stops as soon as `leaf(first, count, t_max)` returns true and
    /// returns whether it did. A closure that always returns false visits every leaf the ray's
    /// `[t_min, t_max]` segment overlaps (useful for collecting all hits).
    #[inline]
    pub fn any<F: FnMut(u32, u32, f32) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        leaf: F,
    ) -> bool {
        match &self.nodes {
            Nodes::N4(n) => traverse::any4(n, ray, t_min, t_max, leaf),
            // SAFETY: `N8` is built only when the CPU has AVX2 (`Bvh::build`).
            #[cfg(target_arch = "x86_64")]
            Nodes::N8(n) => unsafe { traverse::any8(n, ray, t_min, t_max, leaf) },
            #[cfg(not(target_arch = "x86_64"))]
            Nodes::N8(_) => unreachable!("8-wide nodes need x86-64 AVX2"),
        }
    }

    /// A tree from stored 4-wide nodes (a prebuilt scene) over `n_slots` slots with `bounds`,
    /// after the structural checks that make traversing it safe (every child index in range,
    /// a tree no deeper than the stack bound, leaves within `n_slots`; O(nodes), the boxes
    /// unread). The slot order is not kept.
    pub fn from_stored4(nodes: Store<Node4>, n_slots: usize, bounds: Aabb) -> Result<Bvh, String> {
        validate::structure(&nodes, n_slots)?;
        Ok(Self::stored(Nodes::N4(nodes), n_slots, bounds))
    }

    /// [`Bvh::from_stored4`] for 8-wide nodes; fails on a CPU without AVX2 (the only traversal
    /// of 8-wide nodes).
    pub fn from_stored8(nodes: Store<Node8>, n_slots: usize, bounds: Aabb) -> Result<Bvh, String> {
        if !has_avx2() {
            return Err(
                "8-wide nodes need a CPU with AVX2 and POPCNT, and this one lacks them".into(),
            );
        }
        validate::structure(&nodes, n_slots)?;
        Ok(Self::stored(Nodes::N8(nodes), n_slots, bounds))
    }

    fn stored(nodes: Nodes, n_slots: usize, bounds: Aabb) -> Bvh {
        Bvh {
            nodes,
            order: Vec::new(),
            n_slots,
            bounds,
        }
    }

    /// The node array as bytes, root first, as [`Bvh::from_stored4`] or
    /// [`Bvh::from_stored8`] (by [`Bvh::width`]) takes it back.
    pub fn node_bytes(&self) -> &[u8] {
        match &self.nodes {
            Nodes::N4(n) => n.as_bytes(),
            Nodes::N8(n) => n.as_bytes(),
        }
    }

    /// Checks every invariant: children inside parents, every slot in exactly one leaf, every
    /// primitive box inside its leaf box, order a permutation, depth within the stack bound.
    /// `bounds` is in original order while the order is kept, in slot order after `drop_order`.
    pub fn validate(&self, bounds: &[Aabb]) -> Result<(), String> {
        let order = (self.order.len() == self.n_slots).then_some(&self.order[..]);
        match &self.nodes {
            Nodes::N4(n) => validate::validate(n, order, self.n_slots, bounds),
            Nodes::N8(n) => validate::validate(n, order, self.n_slots, bounds),
        }
    }
}

/// Runs the README's Usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
