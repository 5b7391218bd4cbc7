//! The compact exact layout (issue #16): a tube scene in under 14 bytes per link, geometry and
//! BVH together, traced by the unchanged `f32` tube kernels.
//!
//! # Design
//!
//! * **The grid.** Every sphere is snapped once to a global grid whose step is a power of two,
//!   `ulp · 2^k`, where `ulp` is the ulp of the largest `|coordinate| + radius` of the set: every
//!   multiple of the step up to that magnitude is an `f32`, so a coordinate stored as an integer
//!   number of steps from an origin on the grid decodes exactly. `k` is the smallest that lets
//!   all but one block in 256 use 16-bit offsets ([`points::choose_step`]). On the peers' scenes
//!   `k = 0` (half an ulp, the wish) is impossible with 16-bit offsets: their links are
//!   0.01 long in `[-1, 1]³` (stream-var) or `[-8, 8]³` (neuron), where 65535 ulps are 0.0078
//!   or 0.031, so one link alone spans more than 16 bits; their 1M scenes get `k = 6` (64 ulps:
//!   a largest move of 3.8e-6 and 1.5e-5, 0.2% and 0.25% of their thinnest radii; `k = 7`
//!   before the depth-first layout made blocks of consecutive slots tighter), stream-var 50M
//!   `k = 5` (denser points: tighter blocks). The snap moves each
//!   coordinate and radius by at most half a step; [`CompactScene::snap`] reports the step,
//!   `k` and the largest move, `gtubes info --bvh --layout compact` and `bench --json` print
//!   them, and the `f32` layout ([`crate::Scene`]) stays for the exact input.
//! * **Points** ([`points`]): blocks of 32 consecutive slots share an origin on the grid; each
//!   slot holds three 16-bit offsets and a 16-bit radius in steps (8 B), the block header 24 B
//!   (0.75 B per point). A block whose points lie more than 65535 steps apart keeps its snapped
//!   spheres in `f32` instead (43 of 31566 blocks on stream-var 1M, 101 of 31257 on neuron 1M).
//! * **Predecessors**: 2 bits per slot in the block header: the previous slot (a run of one
//!   polyline: each node's leaves are ordered by their first input point and each leaf's slots
//!   by input index, so a polyline cut into consecutive leaves stays one run; the leaf chains
//!   below carry more runs across leaves), near (a signed slot difference of 1 byte within
//!   ±127 or 2 bytes within ±32767: the tree is spatial, so a run that starts in another leaf
//!   nearly always finds its predecessor nearby), or far (the slot in 4 bytes; a root is
//!   far with no slot). The entries lie in one byte stream, block by block. Stream-var's
//!   leaves mix many parallel lines: 0.40 predecessors per link are not the previous slot at
//!   1M, 0.98 at 50M, where a 4-byte table alone was 3.9 B per link (docs/benchmarks.md has
//!   the split between the sizes).
//! * **Nodes** ([`qnode`]): 8-wide, 76 B (Ylitie et al. 2017's 80 B without the used-child
//!   mask, which the internal mask and the leaf counts give): 8-bit child planes on a
//!   per-axis power-of-two grid relative to the node's origin, chosen by evaluating the decode
//!   expression and stepping outward, so every decoded box contains the exact box of the
//!   snapped links below it: conservative by construction at any scale and offset. Children are
//!   addressed from two bases (each node's internal children consecutive, the groups depth first
//!   ([`Topology`]); each node's leaves take consecutive
//!   slots), so slots and nodes are plain `u32`. The top of the tree is quantized like the
//!   rest (an `f32` top was not tried: the plane decode of all levels together is ~6% of a
//!   frame, perf in docs/benchmarks.md).
//! * **Packets** (`packet.rs`): primary rays come as packets of 8 ([`CompactScene::closest_packet`])
//!   and walk the tree together as in the `f32` scene (frustum test per node, per-ray tests at
//!   leaves): a node's planes and a leaf's spheres are decoded once per packet instead of once
//!   per ray, which is what closed most of the gap to the `f32` layout (docs/benchmarks.md).
//!   Several packets go as one ([`CompactScene::closest_packets`], the ray caster's 4 × 4
//!   centre rays or a block's samples, up to 64 rays): one frustum test and one plane decode
//!   per node for all of them, as the `f32` scene's `closest_packets`.
//! * **Leaf chains** ([`chain`]): a node's leaves are ordered so that a run of one polyline
//!   that leaves one leaf continues at the first slot of the next, whose predecessor is then
//!   the previous slot (`PREV`) instead of a near or explicit entry.
//! * **The kernel**: a leaf's spheres and their predecessors are decoded into `f32` [`Sphere`]s
//!   on the stack (four SSE2 operations per sphere; the predecessors picked without a branch
//!   on their codes, `points.rs`) and handed to the same `gtubes-geom`
//!   kernels as the `f32` scene: hits are bit-identical to those of `Scene::build` of the
//!   snapped set ([`CompactScene::snap_set`]). Surfaces for transparency use the paper's
//!   collect-sort-sweep on the same pieces (no ordered traversal of quantized nodes yet): the
//!   same surfaces, without the sweep's early stop.
//! * **The build** converts a built `f32` [`Scene`] ([`CompactScene::from_scene`]): its tree's
//!   topology is kept, the spheres are snapped and the boxes refitted around the snapped links
//!   bottom-up, so the conversion applies equally to a tree built bucket by bucket.
//!
//! Measured on the peers' scenes (docs/benchmarks.md): 13.69 B per link on neuron 1M,
//! 13.42 on stream-var 1M, 13.86 on stream-var 50M (f32: 33.9, 31.9 and 30.7).
//!
//! Not kept in this layout: the input-index map (`keep_input_index`: picking answers no input
//! point). [`CompactScene::save`] / [`CompactScene::open`] write and map it as a `.gtscene` of
//! version 4 (`file.rs`); [`CompactScene::build_bucketed`] builds that file bucket by bucket
//! without the `f32` scene or the compact one in memory (`bucketed.rs`), for up to 2^32 − 2
//! points. The in-memory [`CompactScene::build`] converts a whole `f32` scene (2^28 points at
//! most) and peaks at it plus the compact one.

mod bucketed;
mod file;
#[cfg(target_arch = "x86_64")]
mod packet;
mod part;
mod points;
mod qnode;
mod traverse;

use std::mem::MaybeUninit;

use gtubes_geom::{intersect_links4, occludes_links4, Surface};
use gtubes_math::{Aabb, Ray, Sphere, Store};
use gtubes_tubes::{TubeSet, NO_PARENT};

use crate::surfaces::{
    lane_pieces, sweep_collected, transmittance_collected, Pending, PieceSource,
};
use crate::{
    decode_srgb, Hit, MemoryReport, Scene, SceneOptions, SurfaceHit, SurfaceMode, SurfaceScratch,
    Traceable, PACKET,
};
use points::PointStore;
use qnode::QNode;

pub use part::CompactFile;
pub use points::BLOCK as POINT_BLOCK;

/// Four lanes as the wide kernels take them: own spheres, predecessors, `has_b`, `valid`.
type Group = ([Sphere; 4], [Sphere; 4], u32, u32);

/// What the grid snap changed (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SnapReport {
    /// The grid step: a power of two, `ulp · 2^k` for the smallest `k` that lets nearly every
    /// block of points use 16-bit offsets ([`CompactScene::from_scene`]).
    pub step: f32,
    /// The ulp of the largest `|coordinate| + radius` (the finest grid exact in `f32`).
    pub ulp: f32,
    /// Largest change of any coordinate or radius (at most `step / 2`).
    pub max_displacement: f32,
}

/// Counts of the encoding, for reports and tuning.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CompactStats {
    /// Quantized nodes.
    pub nodes: usize,
    /// Blocks of [`POINT_BLOCK`] slots.
    pub blocks: usize,
    /// Blocks stored in `f32` (points too far apart for 16-bit offsets).
    pub wide_blocks: usize,
    /// Predecessors stored explicitly, 4 bytes each (runs that start in another leaf, more
    /// than 32767 slots away).
    pub explicit_predecessors: usize,
    /// Predecessors stored as slot differences of 1 or 2 bytes (runs that start in another
    /// leaf nearby in slot order).
    pub near_predecessors: usize,
    /// Of those, the differences within ±127 (1 byte).
    pub short_predecessors: usize,
}

/// Why a compact scene could not be made.
#[derive(Debug, thiserror::Error)]
#[error("compact layout: {0}")]
pub struct CompactError(String);

/// A tube scene in the compact exact layout (module docs).
pub struct CompactScene {
    nodes: Store<QNode>,
    points: PointStore,
    colors: Store<[u8; 4]>,
    alpha: Store<u16>,
    material: Store<u16>,
    uniform_material: u16,
    material_count: u32,
    links: usize,
    default_color: [f32; 3],
    bounds: Aabb,
    snap: SnapReport,
    avx2: bool,
}

impl CompactScene {
    /// Builds with default options.
    pub fn build(set: &TubeSet) -> Result<CompactScene, CompactError> {
        Self::build_with(set, &SceneOptions::default())
    }

    /// Builds the `f32` scene of `set` (keeping the input index for the leaf sort) and
    /// converts it. `opts.keep_input_index` is ignored (the layout keeps no input index).
    pub fn build_with(set: &TubeSet, opts: &SceneOptions) -> Result<CompactScene, CompactError> {
        let opts = SceneOptions {
            keep_input_index: true,
            ..opts.clone()
        };
        let scene = Scene::build_with(set, &opts);
        Self::from_scene(&scene)
    }

    /// `set` with every sphere on the grid of `step` ([`SnapReport::step`]): the set whose
    /// `Scene::build` gives the same hits as the compact scene.
    pub fn snap_set(set: &TubeSet, step: f32) -> TubeSet {
        let mut out = set.clone();
        out.map_points(|s| points::snap_sphere(s, step))
            .expect("a snapped sphere stays finite with a radius >= 0");
        out
    }

    /// Converts a built `f32` scene: its tree's topology is kept, its leaves are sorted by
    /// input index when the scene kept it (so polylines stay runs of slots), the spheres are
    /// snapped to the grid ([`points::choose_step`]) and the boxes refitted exactly around
    /// the snapped links before they are quantized.
    pub fn from_scene(scene: &Scene) -> Result<CompactScene, CompactError> {
        let n = scene.spheres.len();
        let f32_nodes = F32Nodes::of(scene);
        let input = |s: u32| scene.input_index.get(s as usize).copied().unwrap_or(s);
        let Topology {
            kids,
            mut old_of_new,
            ..
        } = Topology::of(&f32_nodes, n > 0, input, |s| {
            match scene.parent[s as usize] {
                NO_PARENT => NO_PARENT,
                p => input(p),
            }
        })?;
        let leaf_slots = old_of_new.len();
        // Stored predecessors of a subset scene are in no leaf: they go last.
        let mut new_of_old = vec![u32::MAX; n];
        for (new, &old) in old_of_new.iter().enumerate() {
            new_of_old[old as usize] = new as u32;
        }
        for (old, new) in new_of_old.iter_mut().enumerate() {
            if *new == u32::MAX {
                *new = old_of_new.len() as u32;
                old_of_new.push(old as u32);
            }
        }
        let raw: Vec<Sphere> = old_of_new
            .iter()
            .map(|&o| scene.spheres[o as usize])
            .collect();
        let parent: Vec<u32> = old_of_new
            .iter()
            .map(|&o| match scene.parent[o as usize] {
                NO_PARENT => NO_PARENT,
                p => new_of_old[p as usize],
            })
            .collect();
        drop(new_of_old);
        let (step, ulp) = points::choose_step(&raw);
        let spheres: Vec<Sphere> = raw.iter().map(|&s| points::snap_sphere(s, step)).collect();
        let mut max_displacement = 0.0f32;
        for (a, b) in raw.iter().zip(&spheres) {
            max_displacement = max_displacement.max(displacement(*a, *b));
        }
        drop(raw);
        // Exact boxes of the snapped links, refitted bottom-up, then quantized outward.
        let link_box = |slot: usize| {
            let p = parent[slot];
            let b = (p != NO_PARENT).then(|| spheres[p as usize]);
            gtubes_geom::link_bounds(spheres[slot], b)
        };
        debug_assert!(leaf_slots <= spheres.len());
        let (nodes, bounds) = quantize(&kids, link_box)?;
        let points = PointStore::encode(&spheres, &parent, step).map_err(CompactError)?;
        drop((spheres, parent));
        let permute = |v: &[u16]| -> Vec<u16> {
            if v.is_empty() {
                Vec::new()
            } else {
                old_of_new.iter().map(|&o| v[o as usize]).collect()
            }
        };
        let colors: Vec<[u8; 4]> = if scene.colors.is_empty() {
            Vec::new()
        } else {
            old_of_new
                .iter()
                .map(|&o| scene.colors[o as usize])
                .collect()
        };
        Ok(CompactScene {
            nodes: nodes.into(),
            points,
            colors: colors.into(),
            alpha: permute(&scene.alpha).into(),
            material: permute(&scene.material).into(),
            uniform_material: scene.uniform_material,
            material_count: scene.material_count,
            links: scene.links,
            default_color: scene.default_color,
            bounds,
            snap: SnapReport {
                step,
                ulp,
                max_displacement,
            },
            avx2: qnode::has_avx2(),
        })
    }

    /// What the grid snap changed.
    pub fn snap(&self) -> SnapReport {
        self.snap
    }

    /// Counts of the encoding.
    pub fn stats(&self) -> CompactStats {
        let c = self.points.counts();
        CompactStats {
            nodes: self.nodes.len(),
            blocks: self.points.blocks(),
            wide_blocks: self.points.wide_blocks(),
            explicit_predecessors: c.explicit,
            near_predecessors: c.near1 + c.near2,
            short_predecessors: c.near1,
        }
    }

    /// Box of everything (the `f32` tree's bounds of the snapped set).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Number of control points.
    pub fn points(&self) -> usize {
        self.points.len()
    }

    /// Number of links.
    pub fn links(&self) -> usize {
        self.links
    }

    /// Bytes held, by kind (the same kinds as [`Scene::memory`]: points and predecessors are
    /// geometry, nodes the BVH, colours and materials attributes).
    pub fn memory(&self) -> MemoryReport {
        MemoryReport {
            geometry: self.points.bytes(),
            bvh: self.nodes.len() * std::mem::size_of::<QNode>(),
            attributes: self.colors.len() * 4 + self.alpha.len() * 2 + self.material.len() * 2,
            links: self.links,
        }
    }

    /// True when some point has an opacity below 1 of its own.
    pub fn has_transparency(&self) -> bool {
        self.alpha.iter().any(|&a| a < u16::MAX)
    }

    /// One more than the largest material id of any point.
    pub fn material_count(&self) -> u32 {
        self.material_count
    }

    /// Lanes `first..first + count` (`count <= 4`) decoded as the wide kernels take them.
    #[inline(always)]
    fn gather(&self, first: u32, count: u32) -> Group {
        let mut a = [Sphere::default(); 4];
        let mut b = [Sphere::default(); 4];
        let has_b = self.points.lanes(first, count, &mut a, &mut b);
        (a, b, has_b, (1u32 << count) - 1)
    }

    /// Calls `f` with the groups of four of the leaf at slots `first..first + count` (a leaf
    /// holds at most 15), decoded once, in place: an array of `Option<Group>` built by
    /// `array::from_fn` was copied whole (560 bytes) on every leaf visit, 6% of the frame
    /// (perf).
    #[inline(always)]
    fn with_groups<R>(&self, first: u32, count: u32, f: impl FnOnce(&[Group]) -> R) -> R {
        let ng = count.div_ceil(4) as usize;
        let mut slots = [MaybeUninit::<Group>::uninit(); 4];
        for (k, g) in slots.iter_mut().enumerate().take(ng) {
            let k = 4 * k as u32;
            g.write(self.gather(first + k, (count - k).min(4)));
        }
        // SAFETY: the first `ng` entries (`ng <= 4`: `count <= 15`) were written above;
        // `MaybeUninit<Group>` has `Group`'s layout.
        f(unsafe { std::slice::from_raw_parts(slots.as_ptr().cast::<Group>(), ng) })
    }

    /// Nearest surface hit with `t_min < t < t_max`.
    pub fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let mut best: Option<(u32, f32, Surface)> = None;
        let (o, d) = (ray.origin, ray.dir);
        traverse::closest(
            &self.nodes,
            self.avx2,
            ray,
            t_min,
            t_max,
            |first, count, t_far| {
                for k in (0..count).step_by(4) {
                    let g = first + k;
                    let (a, b, has_b, valid) = self.gather(g, (count - k).min(4));
                    if let Some((lane, h)) =
                        intersect_links4(o, d, &a, &b, has_b, valid, t_min, *t_far)
                    {
                        *t_far = h.t;
                        best = Some((g + lane as u32, h.t, h.surface));
                    }
                }
            },
        );
        let (slot, t, surface) = best?;
        Some(self.hit_record(ray, slot, t, surface))
    }

    /// [`CompactScene::closest`] of the rays `lanes` of `rays` (bit `i` for `rays[i]`; the
    /// other entries of `out` become `None`), traced together through the packet walk
    /// (`packet.rs`) where the CPU has AVX2: each node's planes and each leaf's spheres are
    /// decoded once for all the active rays, and every ray gets its single-ray hit (the same
    /// `t`; two pieces hit at exactly the same `t` may come in the other order).
    pub fn closest_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_min: f32,
        t_max: f32,
        out: &mut [Option<Hit>; PACKET],
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            let mut best: [Option<(u32, f32, Surface)>; PACKET] = [None; PACKET];
            let mut tm = [t_max; PACKET];
            let leaf = |lanes: u32, first: u32, count: u32, t_far: &mut [f32; PACKET]| {
                self.with_groups(first, count, |groups| {
                    let mut m = lanes;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let ray = &rays[i];
                        ray_groups(ray, groups, first, t_min, &mut t_far[i], &mut best[i]);
                    }
                })
            };
            // SAFETY: `avx2` is set only where the CPU has AVX2 and POPCNT.
            unsafe { packet::closest_packet(&self.nodes, rays, lanes, t_min, &mut tm, leaf) };
            // SAFETY: as above.
            unsafe { self.records(out.iter_mut().zip(best.iter().zip(rays))) };
            return;
        }
        for (i, (o, ray)) in out.iter_mut().zip(rays).enumerate() {
            *o = if lanes >> i & 1 == 1 {
                self.closest(ray, t_min, t_max)
            } else {
                None
            };
        }
    }

    /// [`CompactScene::closest_packet`] of `K` packets traced as one (bit `8 r + l` of `lanes`
    /// for `rays[r][l]`; the other entries of `out` become `None`), as
    /// [`Scene::closest_packets`]: where the rays share their origin (the ray caster's 4 × 4
    /// centre rays, a block's samples) each visited node is decoded and tested once for all of
    /// them and each leaf's spheres decoded once for all its rays (`packet.rs`). The same hits
    /// as the single-ray walk (two pieces hit at exactly the same `t` may come in another
    /// order). `K` is 1 to 8.
    pub fn closest_packets<const K: usize>(
        &self,
        rays: &[[Ray; PACKET]; K],
        lanes: u64,
        t_min: f32,
        t_max: f32,
        out: &mut [[Option<Hit>; PACKET]; K],
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            let mut best: [[Option<(u32, f32, Surface)>; PACKET]; K] = [[None; PACKET]; K];
            let mut tm = [[t_max; PACKET]; K];
            let leaf = |lanes: u64, first: u32, count: u32, t_far: &mut [[f32; PACKET]; K]| {
                self.with_groups(first, count, |groups| {
                    let mut m = lanes;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let (r, l) = (i / PACKET, i % PACKET);
                        let (tf, bst) = (&mut t_far[r][l], &mut best[r][l]);
                        ray_groups(&rays[r][l], groups, first, t_min, tf, bst);
                    }
                })
            };
            // SAFETY: `avx2` is set only where the CPU has AVX2 and POPCNT.
            unsafe { packet::closest_packets(&self.nodes, rays, lanes, t_min, &mut tm, leaf) };
            let records = out
                .iter_mut()
                .flatten()
                .zip(best.iter().flatten().zip(rays.iter().flatten()));
            // SAFETY: as above.
            unsafe { self.records(records) };
            return;
        }
        for ((o, r), k) in out.iter_mut().zip(rays).zip(0..) {
            let m = (lanes >> (PACKET * k)) as u32 & 0xff;
            self.closest_packet(r, m, t_min, t_max, o);
        }
    }

    /// [`Traceable::occluded_leaving`]: one any-hit traversal, the link `slot`'s lane masked
    /// out of its group and its other surfaces tested alone (as [`Scene::occluded_leaving`]).
    pub fn occluded_leaving(&self, ray: &Ray, t_max: f32, slot: u32, surface: Surface) -> bool {
        let (o, d) = (ray.origin, ray.dir);
        traverse::any(
            &self.nodes,
            self.avx2,
            ray,
            0.0,
            t_max,
            |first, count, t_far| {
                (0..count).step_by(4).any(|k| {
                    let g = first + k;
                    let n = (count - k).min(4);
                    let (a, b, has_b, mut valid) = self.gather(g, n);
                    let own = slot.wrapping_sub(g);
                    if own < n {
                        valid &= !(1 << own);
                        if crate::leaf::other_piece_hit(o, d, &a, &b, has_b, own, surface, t_far) {
                            return true;
                        }
                    }
                    valid != 0 && occludes_links4(o, d, &a, &b, has_b, valid, 0.0, t_far)
                })
            },
        )
    }

    /// True when anything lies on the ray with `t_min < t < t_max`.
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        let (o, d) = (ray.origin, ray.dir);
        traverse::any(
            &self.nodes,
            self.avx2,
            ray,
            t_min,
            t_max,
            |first, count, t_far| {
                (0..count).step_by(4).any(|k| {
                    let (a, b, has_b, valid) = self.gather(first + k, (count - k).min(4));
                    occludes_links4(o, d, &a, &b, has_b, valid, t_min, t_far)
                })
            },
        )
    }

    /// The exterior surfaces of the union on the ray, nearest first (as [`Scene::surfaces`];
    /// both modes give the collect-sort-sweep here).
    pub fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        scratch: &mut SurfaceScratch,
        visit: F,
    ) {
        sweep_collected(
            ray,
            t_min,
            t_max,
            scratch,
            |all| {
                traverse::any(
                    &self.nodes,
                    self.avx2,
                    ray,
                    t_min,
                    t_max,
                    |first, count, _| {
                        for k in (0..count).step_by(4) {
                            let g = first + k;
                            let (a, b, has_b, valid) = self.gather(g, (count - k).min(4));
                            lane_pieces(ray, t_min, t_max, g, &a, &b, has_b, valid, &mut |p| {
                                all.push(p)
                            });
                        }
                        false
                    },
                );
            },
            visit,
        )
    }

    fn parent_sphere(&self, slot: u32) -> Option<Sphere> {
        match self.points.parent(slot) {
            NO_PARENT => None,
            p => Some(self.points.sphere(p)),
        }
    }

    /// The shading records of a packet's hits ([`CompactScene::hit_record`] of each), compiled
    /// with the packet walk's features: the predecessor's ranks are one `popcnt` each instead
    /// of the baseline's bit-twiddled count.
    ///
    /// # Safety
    /// The CPU must have AVX2 and POPCNT (`self.avx2`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt")]
    unsafe fn records<'a>(
        &self,
        hits: impl Iterator<
            Item = (
                &'a mut Option<Hit>,
                (&'a Option<(u32, f32, Surface)>, &'a Ray),
            ),
        >,
    ) {
        for (o, (b, ray)) in hits {
            *o = b.map(|(slot, t, surface)| self.hit_record(ray, slot, t, surface));
        }
    }

    /// The shading record, as `Scene`'s (same normal, `u`, colour, opacity and material).
    #[inline(always)]
    fn hit_record(&self, ray: &Ray, slot: u32, t: f32, surface: Surface) -> Hit {
        // The predecessor without a branch on its code, as the leaf decodes it (stream-var's
        // mixed codes made the branchy `parent` mispredict).
        let (p, has) = self.points.pred_fast(slot);
        let a = self.points.sphere_fast(slot);
        let pb = self.points.sphere_fast(p);
        let b = has.then_some(pb);
        let parent = if has { p } else { NO_PARENT };
        let position = ray.at(t);
        let normal = gtubes_geom::link_normal_on_ray(a, b, surface, ray.origin, ray.dir, t);
        let u = gtubes_geom::link_u(a, b, position);
        let color = if self.colors.is_empty() {
            self.default_color
        } else {
            let ca = decode_srgb(self.colors[slot as usize]);
            match parent {
                NO_PARENT => ca,
                p => {
                    let cb = decode_srgb(self.colors[p as usize]);
                    [0, 1, 2].map(|k| ca[k] + (cb[k] - ca[k]) * u)
                }
            }
        };
        Hit {
            t,
            position,
            normal,
            color,
            slot,
            u,
            surface,
            alpha: self.alpha_at(slot, parent, u),
            material: match self.material.get(slot as usize) {
                Some(&m) => m,
                None => self.uniform_material,
            },
        }
    }

    #[inline]
    fn alpha_at(&self, slot: u32, parent: u32, u: f32) -> f32 {
        if self.alpha.is_empty() {
            return 1.0;
        }
        let unorm = |v: u16| f32::from(v) * (1.0 / 65535.0);
        let a = unorm(self.alpha[slot as usize]);
        match parent {
            NO_PARENT => a,
            p => a + (unorm(self.alpha[p as usize]) - a) * u,
        }
    }

    /// Bytes allocated by the arrays [`CompactScene::memory`] counts (tests compare them).
    #[cfg(test)]
    fn allocated(&self) -> (usize, usize) {
        (self.points.capacity_bytes(), self.nodes.as_bytes().len())
    }
}

impl Traceable for CompactScene {
    #[inline]
    fn bounds(&self) -> Aabb {
        self.bounds
    }

    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        CompactScene::closest(self, ray, t_min, t_max)
    }

    #[inline]
    fn closest_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_min: f32,
        t_max: f32,
        out: &mut [Option<Hit>; PACKET],
    ) {
        CompactScene::closest_packet(self, rays, lanes, t_min, t_max, out)
    }

    #[inline]
    fn closest_packets<const K: usize>(
        &self,
        rays: &[[Ray; PACKET]; K],
        lanes: u64,
        t_min: f32,
        t_max: f32,
        out: &mut [[Option<Hit>; PACKET]; K],
    ) {
        CompactScene::closest_packets(self, rays, lanes, t_min, t_max, out)
    }

    #[inline]
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        CompactScene::occluded(self, ray, t_min, t_max)
    }

    #[inline]
    fn occluded_leaving(&self, ray: &Ray, t_max: f32, slot: u32, surface: Surface) -> bool {
        CompactScene::occluded_leaving(self, ray, t_max, slot, surface)
    }

    fn has_transparency(&self) -> bool {
        CompactScene::has_transparency(self)
    }

    fn material_count(&self) -> u32 {
        self.material_count
    }

    fn surfaces_supported(&self) -> bool {
        true
    }

    #[inline]
    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        _mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        visit: F,
    ) {
        CompactScene::surfaces(self, ray, t_min, t_max, scratch, visit)
    }

    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        self.hit_record(ray, s.slot, s.t, s.surface)
    }

    #[inline]
    fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        if self.alpha.is_empty() {
            return 1.0;
        }
        let a = self.points.sphere(s.slot);
        let b = self.parent_sphere(s.slot);
        let u = gtubes_geom::link_u(a, b, ray.at(s.t));
        self.alpha_at(s.slot, self.points.parent(s.slot), u)
    }

    #[inline]
    fn transmittance(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        opacity: f32,
        floor: f32,
        scratch: &mut SurfaceScratch,
    ) -> f32 {
        transmittance_collected(self, ray, t_min, t_max, floor, scratch, |s| {
            self.surface_alpha(ray, s) * opacity
        })
    }
}

impl PieceSource for CompactScene {
    #[inline]
    fn front_to_back<F: FnMut(u32, u32, &mut f32)>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        leaf: F,
    ) {
        traverse::closest(&self.nodes, self.avx2, ray, t_min, t_max, leaf)
    }

    #[inline]
    fn leaf_pieces(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        first: u32,
        count: u32,
        out: &mut Vec<Pending>,
    ) {
        for k in (0..count).step_by(4) {
            let g = first + k;
            let (a, b, has_b, valid) = self.gather(g, (count - k).min(4));
            lane_pieces(ray, t_min, t_max, g, &a, &b, has_b, valid, &mut |p| {
                out.push(p)
            });
        }
    }

    #[inline]
    fn radius_bound(&self) -> f32 {
        (self.bounds.max - self.bounds.min).max_element().max(0.0)
    }
}

/// The largest change of a coordinate or the radius between `a` and its snapped `b`.
pub(crate) fn displacement(a: Sphere, b: Sphere) -> f32 {
    (a.center - b.center)
        .abs()
        .max_element()
        .max((a.radius - b.radius).abs())
}

/// An `f32` tree's topology in the compact order: each node's internal children consecutive
/// (a sibling group, as the quantized addressing needs) and its leaves taking consecutive
/// slots, in order of their first input point and each sorted by input index (so a polyline
/// cut into consecutive leaves of one node stays one run of slots). The nodes are visited
/// depth first, and a node's sibling group and leaf slots are handed out at its visit, so a
/// subtree's nodes and slots lie together in memory, as the `f32` tree's depth-first order
/// keeps them: the breadth-first order used before put the nodes of one level, and the slots
/// of leaves at one depth, together across the whole scene, so a ray's path and a link's
/// predecessor in a neighbouring leaf of another depth lay far apart (measured in
/// docs/benchmarks.md).
pub(crate) struct Topology {
    /// Children of each new node.
    pub(crate) kids: Vec<[Kid; 8]>,
    /// The old slot of each new leaf slot.
    pub(crate) old_of_new: Vec<u32>,
    /// Depth in nodes (1 for a root alone; 0 for no tree).
    pub(crate) depth: usize,
}

impl Topology {
    /// Converts `nodes` (`any`: the tree has a root); `input` maps an old slot to its input
    /// point, `pred` an old slot to its predecessor's input point ([`NO_PARENT`] for none),
    /// which orders each node's leaves into chains ([`chain`]).
    pub(crate) fn of(
        nodes: &F32Nodes<'_>,
        any: bool,
        input: impl Fn(u32) -> u32,
        pred: impl Fn(u32) -> u32,
    ) -> Result<Topology, CompactError> {
        let node_count = nodes.len();
        // `old[i]`: the f32 node of new node `i`, with its depth; new indices are handed out a
        // sibling group at a time, when the parent is visited, and the visits go depth first.
        let mut old: Vec<(u32, u32)> = Vec::with_capacity(node_count);
        let mut kids: Vec<[Kid; 8]> = Vec::with_capacity(node_count);
        let mut old_of_new: Vec<u32> = Vec::new();
        // New nodes still to visit, the next on top.
        let mut stack: Vec<u32> = Vec::new();
        if any {
            old.push((0, 1));
            kids.push([Kid::Empty; 8]);
            stack.push(0);
        }
        let mut deepest = 0;
        while let Some(i) = stack.pop() {
            let (o, depth) = old[i as usize];
            deepest = deepest.max(depth as usize);
            if depth as usize > traverse::MAX_DEPTH {
                return Err(CompactError(format!(
                    "the tree is deeper than {} levels",
                    traverse::MAX_DEPTH
                )));
            }
            let mut row = [Kid::Empty; 8];
            let mut leaves: Vec<(u32, u32)> = Vec::new();
            let mut k = 0;
            let group = old.len() as u32;
            for &code in nodes.codes(o as usize) {
                if code == u32::MAX {
                    continue;
                }
                if code & (1 << 31) == 0 {
                    row[k] = Kid::Node(old.len() as u32);
                    old.push((code, depth + 1));
                    kids.push([Kid::Empty; 8]);
                    k += 1;
                } else {
                    leaves.push((code & ((1 << 28) - 1), ((code >> 28) & 7) + 1));
                }
            }
            // The first child visited next.
            stack.extend((group..old.len() as u32).rev());
            let mut sorted: Vec<Vec<u32>> = leaves
                .iter()
                .map(|&(first, count)| {
                    let mut v: Vec<u32> = (first..first + count).collect();
                    v.sort_by_key(|&s| input(s));
                    v
                })
                .collect();
            sorted.sort_by_key(|v| input(v[0]));
            let tail = old_of_new.last().map(|&s| input(s));
            for v in chain(sorted, tail, &input, &pred) {
                row[k] = Kid::Leaf(old_of_new.len() as u32, v.len() as u32);
                old_of_new.extend(v);
                k += 1;
            }
            kids[i as usize] = row;
        }
        Ok(Topology {
            kids,
            old_of_new,
            depth: deepest,
        })
    }
}

/// One ray of a packet against a leaf's decoded `groups` starting at slot `first`: the nearest
/// hit below `*t_far` lowers it and is recorded in `best` (slot, `t`, surface), as the
/// single-ray leaf of [`CompactScene::closest`] does.
#[inline(always)]
fn ray_groups(
    ray: &Ray,
    groups: &[Group],
    first: u32,
    t_min: f32,
    t_far: &mut f32,
    best: &mut Option<(u32, f32, Surface)>,
) {
    let (o, d) = (ray.origin, ray.dir);
    for (k, (a, b, has_b, valid)) in groups.iter().enumerate() {
        if let Some((lane, h)) = intersect_links4(o, d, a, b, *has_b, *valid, t_min, *t_far) {
            *t_far = h.t;
            *best = Some((first + 4 * k as u32 + lane as u32, h.t, h.surface));
        }
    }
}

/// A node's leaves (each sorted by input point, the leaves by their first) reordered so that
/// runs of one polyline continue from leaf to leaf where they can: a leaf whose run starts
/// with the successor of a run's last point in the leaf before it follows that leaf, that run
/// last in the one and the continuing run first in the other, so the predecessor of the
/// continuing run's first slot is the previous slot (a `PREV` code: no table entry, the same
/// cache line) instead of a near or explicit one. Greedy, in the leaves' order: each chain
/// starts at the first unplaced leaf (a leaf continuing `tail`, the input point of the slot
/// placed last before this node, is preferred) and grows while some unplaced leaf continues
/// it. Every leaf keeps its slots, each run its order, so only which slot precedes which
/// changes. Measured in docs/benchmarks.md (the codes' shares before and after).
pub(crate) fn chain(
    leaves: Vec<Vec<u32>>,
    tail: Option<u32>,
    input: impl Fn(u32) -> u32,
    pred: impl Fn(u32) -> u32,
) -> Vec<Vec<u32>> {
    let n = leaves.len();
    if n == 0 {
        return leaves;
    }
    // Each leaf's runs: maximal stretches whose slots continue the slot before them.
    let runs: Vec<Vec<&[u32]>> = leaves
        .iter()
        .map(|v| {
            let mut out = Vec::new();
            let mut start = 0;
            for k in 1..v.len() {
                if pred(v[k]) != input(v[k - 1]) {
                    out.push(&v[start..k]);
                    start = k;
                }
            }
            out.push(&v[start..]);
            out
        })
        .collect();
    // The run of leaf `j` whose first point continues point `p`, if any.
    let continues = |j: usize, p: u32| runs[j].iter().position(|r| pred(r[0]) == p);
    let mut used = vec![false; n];
    let mut out: Vec<Vec<u32>> = Vec::with_capacity(n);
    let mut last = tail;
    while out.len() < n {
        let first_free = (0..n).find(|&i| !used[i]).expect("a leaf is left");
        let head = last.and_then(|p| {
            (0..n)
                .filter(|&j| !used[j])
                .find_map(|j| Some((j, continues(j, p)?)))
        });
        let (mut cur, mut in_run) = match head {
            Some((j, r)) => (j, Some(r)),
            None => (first_free, None),
        };
        loop {
            used[cur] = true;
            let single = runs[cur].len() == 1;
            // A run of `cur` (not its first one, unless it is its only one) that a free leaf
            // continues.
            let next = runs[cur].iter().enumerate().find_map(|(rc, r)| {
                if in_run == Some(rc) && !single {
                    return None;
                }
                let p = input(*r.last().expect("runs are not empty"));
                (0..n)
                    .filter(|&j| !used[j])
                    .find_map(|j| Some((j, continues(j, p)?, rc)))
            });
            let out_run = next.map(|(_, _, rc)| rc);
            let mut v = Vec::with_capacity(leaves[cur].len());
            if let Some(i) = in_run {
                v.extend_from_slice(runs[cur][i]);
            }
            for (k, r) in runs[cur].iter().enumerate() {
                if Some(k) != in_run && Some(k) != out_run {
                    v.extend_from_slice(r);
                }
            }
            if let Some(o) = out_run.filter(|&o| Some(o) != in_run) {
                v.extend_from_slice(runs[cur][o]);
            }
            debug_assert_eq!(v.len(), leaves[cur].len());
            last = v.last().map(|&s| input(s));
            out.push(v);
            match next {
                Some((j, rj, _)) => {
                    cur = j;
                    in_run = Some(rj);
                }
                None => break,
            }
        }
    }
    out
}

/// The quantized nodes of `kids` around the exact boxes of their links (`link_box` of a new
/// slot), refitted bottom-up (children after parents), and the root's
/// exact box.
pub(crate) fn quantize(
    kids: &[[Kid; 8]],
    link_box: impl Fn(usize) -> Aabb,
) -> Result<(Vec<QNode>, Aabb), CompactError> {
    let mut node_box = vec![Aabb::EMPTY; kids.len()];
    let mut nodes = vec![QNode::default(); kids.len()];
    for i in (0..kids.len()).rev() {
        let mut q = QNode::default();
        let mut boxes: [Option<Aabb>; 8] = [None; 8];
        let mut first_node = None;
        let mut first_slot = None;
        for (k, kid) in kids[i].iter().enumerate() {
            let b = match *kid {
                Kid::Empty => continue,
                Kid::Node(c) => {
                    q.internal |= 1 << k;
                    first_node.get_or_insert(c);
                    node_box[c as usize]
                }
                Kid::Leaf(first, count) => {
                    q.counts |= count << (4 * k);
                    first_slot.get_or_insert(first);
                    (first..first + count)
                        .map(|s| link_box(s as usize))
                        .fold(Aabb::EMPTY, |a, b| a.union(&b))
                }
            };
            node_box[i] = node_box[i].union(&b);
            boxes[k] = b.min.cmple(b.max).all().then_some(b);
        }
        q.child_base = first_node.unwrap_or(0);
        q.leaf_base = first_slot.unwrap_or(0);
        if !q.set_boxes(&boxes) {
            return Err(CompactError(format!(
                "node {i}: its boxes are not finite or too large for 8-bit planes"
            )));
        }
        nodes[i] = q;
    }
    let bounds = node_box.first().copied().unwrap_or(Aabb::EMPTY);
    Ok((nodes, bounds))
}

/// A child of a node being converted: new node index, or the leaf's first new slot and count.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Kid {
    Empty,
    Node(u32),
    Leaf(u32, u32),
}

/// The `f32` tree's nodes of either width, read as (child code, child box) lists.
pub(crate) enum F32Nodes<'a> {
    N4(&'a [gtubes_bvh::Node4]),
    N8(&'a [gtubes_bvh::Node8]),
}

impl<'a> F32Nodes<'a> {
    fn of(scene: &'a Scene) -> F32Nodes<'a> {
        F32Nodes::of_bvh(&scene.bvh)
    }

    fn len(&self) -> usize {
        match self {
            F32Nodes::N4(n) => n.len(),
            F32Nodes::N8(n) => n.len(),
        }
    }

    /// The child codes of node `i`.
    fn codes(&self, i: usize) -> &[u32] {
        match self {
            F32Nodes::N4(n) => &n[i].child,
            F32Nodes::N8(n) => &n[i].child,
        }
    }

    /// The nodes of a [`Bvh`](gtubes_bvh::Bvh) of either width.
    pub(crate) fn of_bvh(bvh: &'a gtubes_bvh::Bvh) -> F32Nodes<'a> {
        match bvh.width() {
            8 => F32Nodes::N8(bvh.nodes8()),
            _ => F32Nodes::N4(bvh.nodes()),
        }
    }
}

pub(crate) use file::verify;

#[cfg(test)]
mod tests;
