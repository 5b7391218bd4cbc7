//! The bounded-memory build of a compact `.gtscene`: the bucketed build of `crate::bucketed`
//! (Morton buckets, one SAH tree per bucket, an SAH top tree over the buckets) with each
//! bucket's `f32` tree converted to the compact layout as soon as it is built and dropped, and
//! the compact sections streamed to the output. The whole scene never exists in `f32`, nor
//! the compact scene in memory.
//!
//! 1. Steps 1 to 4 of `crate::bucketed` (scan, histogram, buckets, top tree, the spill sorted
//!    by bucket), for up to 2^32 − 2 points (slots and predecessors are `u32`), and the
//!    grid's ulp from the largest `|coordinate| + radius` of the input.
//! 2. **Trees**, one bucket at a time: today's SAH [`Bvh`] over the bucket's links, its
//!    topology converted ([`Topology`]: depth first by sibling groups, leaves in input
//!    order), the bucket's slot order written to the spill, each point's slot noted (4 B per
//!    point), the topology kept (about 4 B per link) and the `f32` tree dropped. The blocks of 32 slots are formed
//!    in slot order across buckets, and each block's span (in ulps) counted in the histogram
//!    [`points::choose_step`] chooses the step from: the in-memory build's rule on this slot
//!    order.
//! 3. **Encode**, one bucket at a time, in slot order: the spheres snapped, the predecessor
//!    codes from the slots of step 2 (so a predecessor in a later bucket is no special case),
//!    the point blocks, offsets and attributes written as they come, the bucket's nodes
//!    refitted around its snapped links, quantized and written (its root kept for the top).
//!    The wide blocks and the exception table are collected (a few bytes per link) and written
//!    after the attributes.
//! 4. **Top**: the top tree's nodes and the buckets' roots, breadth-first (each node's
//!    children consecutive, as the quantized addressing needs), quantized around the buckets'
//!    exact boxes and written first in the node section; then the metadata, the outline and
//!    the header; the file is synced and renamed over the target.
//!
//! Memory: the input, 4 B per point (slot of each point), the topologies (~4 B per link), one
//! bucket's build and the exception table. The file is the one [`CompactScene::open`] reads.

use std::path::Path;

use gtubes_bvh::{Bvh, MAX_PRIMITIVES};
use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_tubes::NO_PARENT;
use rayon::prelude::*;

use super::file::{self as cfile, Header};
use super::points::{
    self, block_span, encode_block, needed_k, snap_sphere, Block, Predecessors, BLOCK,
};
use super::qnode::QNode;
use super::traverse::MAX_DEPTH;
use super::{
    displacement, quantize, CompactScene, CompactStats, F32Nodes, Kid, SnapReport, Topology,
};
use crate::bucketed::{in_order, plan, BucketedBuild, BuildStage, LinkInput, Plan, Running};
use crate::file::{bytes_of, err, SceneExtras, SceneFileError};
use crate::{MemoryReport, SceneOptions};

impl CompactScene {
    /// Builds the compact scene of `input` bucket by bucket (at most `bucket_links` links a
    /// bucket, raised to `n / 16384` when smaller) and writes it to `path` as a compact
    /// `.gtscene` that [`CompactScene::open`] reads like one [`CompactScene::save`] wrote (the
    /// module docs have the design). `extras` is asked for the metadata once the build is done,
    /// `progress` is told of each step (`done` of `total` links).
    ///
    /// Memory: the input, about 8 B per point, one bucket's `f32` build. The output goes to a
    /// temporary file renamed over `path` once complete; on any error it is removed.
    pub fn build_bucketed(
        input: &LinkInput<'_>,
        opts: &SceneOptions,
        bucket_links: usize,
        path: &Path,
        extras: impl FnOnce(&BucketedBuild) -> SceneExtras,
        progress: &(dyn Fn(BuildStage, u64, u64) + Sync),
    ) -> Result<BucketedBuild, SceneFileError> {
        build(input, opts, bucket_links, path, extras, progress, None)
    }
}

/// Points of the pass for the grid's ulp between two [`LinkInput::consumed`] calls.
const RELEASE_POINTS: usize = 1 << 24;

/// A node of the top region: a node of the top tree, or a bucket's root.
#[derive(Clone, Copy)]
enum Top {
    Node(u32),
    Root(u32),
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn build(
    input: &LinkInput<'_>,
    opts: &SceneOptions,
    bucket_links: usize,
    path: &Path,
    extras: impl FnOnce(&BucketedBuild) -> SceneExtras,
    progress: &(dyn Fn(BuildStage, u64, u64) + Sync),
    fail_after: Option<u64>,
) -> Result<BucketedBuild, SceneFileError> {
    #[cfg(target_endian = "big")]
    return Err(err(
        path,
        "writing .gtscene files needs a little-endian CPU",
    ));
    let n = input.points.len();
    let total = n as u64;
    let bad = |m: String| err(path, m);
    let Plan {
        scan,
        k,
        sizes,
        first,
        top,
        mut out,
        ..
    } = plan(
        input,
        opts,
        bucket_links,
        path,
        fail_after,
        progress,
        u32::MAX as usize - 1,
    )?;
    let largest = input
        .points
        .chunks(RELEASE_POINTS)
        .map(|c| {
            let m = c
                .par_iter()
                .map(|s| s.center.abs().max_element() + s.radius)
                .reduce(|| 0.0, f32::max);
            input.consumed();
            m
        })
        .fold(0.0, f32::max);
    let ulp = points::step_for(largest);

    // 2. The buckets' trees, their topology kept, their slot order in the spill.
    let mut slot_of = vec![u32::MAX; n];
    let mut kids: Vec<Vec<[Kid; 8]>> = Vec::with_capacity(k);
    let mut deepest = 0;
    let mut needs = [0usize; 17];
    let mut carry: Vec<Sphere> = Vec::with_capacity(BLOCK);
    progress(BuildStage::Build, 0, total);
    for b in 0..k {
        let (s0, m) = (first[b], sizes[b]);
        if m > MAX_PRIMITIVES {
            return Err(bad(format!(
                "a bucket of {m} links exceeds the tree's limit of {MAX_PRIMITIVES}"
            )));
        }
        // The bucket's ids are in increasing order: what the build needs of them is read in
        // one sweep, then taken in tree order from memory.
        let ids = out.spill_read(s0, m)?;
        let zero = Sphere::new(Vec3::ZERO, 0.0);
        let got = input.gather(&ids, (Aabb::EMPTY, NO_PARENT, zero), |i| {
            (input.link_box(i), input.parent[i], input.points[i])
        });
        let bvh = Bvh::build_fn(m, |j| got[j].0, &opts.bvh);
        let order = bvh.order();
        let topo = Topology::of(
            &F32Nodes::of_bvh(&bvh),
            true,
            |s| ids[order[s as usize] as usize],
            |s| got[order[s as usize] as usize].1,
        )
        .map_err(|e| bad(e.to_string()))?;
        if topo.old_of_new.len() != m {
            return Err(bad(format!(
                "bucket {b}: its tree's leaves hold {} of its {m} links",
                topo.old_of_new.len()
            )));
        }
        let at: Vec<u32> = topo
            .old_of_new
            .par_iter()
            .map(|&o| order[o as usize])
            .collect();
        let leaf = in_order(&at, &ids);
        drop((bvh, ids));
        out.spill_write(&leaf, s0)?;
        for (j, (&i, &a)) in leaf.iter().zip(&at).enumerate() {
            slot_of[i as usize] = (s0 + j) as u32;
            carry.push(got[a as usize].2);
            if carry.len() == BLOCK {
                needs[needed_k(block_span(&carry, ulp))] += 1;
                carry.clear();
            }
        }
        deepest = deepest.max(topo.depth);
        kids.push(topo.kids);
        input.consumed();
        progress(BuildStage::Build, first[b + 1] as u64, total);
    }
    if !carry.is_empty() {
        needs[needed_k(block_span(&carry, ulp))] += 1;
    }
    let step = points::step_from_needs(&needs, ulp);

    // The top region: the top tree's nodes and the buckets' roots, breadth-first.
    let tb = top.bvh();
    let torder = tb.order();
    let tnodes = F32Nodes::of_bvh(tb);
    let mut items = vec![Top::Node(0)];
    let mut depth = vec![1usize];
    let mut rows: Vec<[Kid; 8]> = Vec::new();
    let mut root_at = vec![u32::MAX; k];
    let mut head = 0;
    while head < items.len() {
        let mut row = [Kid::Empty; 8];
        if let Top::Node(t) = items[head] {
            let mut kk = 0;
            for &code in tnodes.codes(t as usize) {
                if code == u32::MAX {
                    continue;
                }
                let mut add = |item: Top| {
                    if kk == 8 {
                        return Err(bad("a top node with more than 8 children".into()));
                    }
                    if let Top::Root(b) = item {
                        root_at[b as usize] = items.len() as u32;
                    }
                    row[kk] = Kid::Node(items.len() as u32);
                    kk += 1;
                    items.push(item);
                    depth.push(depth[head] + 1);
                    Ok(())
                };
                if code & (1 << 31) == 0 {
                    add(Top::Node(code))?;
                } else {
                    let (f, c) = (code & ((1 << 28) - 1), ((code >> 28) & 7) + 1);
                    for s in f..f + c {
                        add(Top::Root(torder[s as usize]))?;
                    }
                }
            }
        }
        rows.push(row);
        head += 1;
    }
    let top_count = items.len();
    let root_depth = (0..top_count)
        .filter(|&i| matches!(items[i], Top::Root(_)))
        .map(|i| depth[i])
        .max()
        .unwrap_or(1);
    if root_depth + deepest - 1 > MAX_DEPTH || root_at.contains(&u32::MAX) {
        return Err(bad(format!(
            "the joined tree is {} nodes deep (top {root_depth}, bucket {deepest}), past the \
             traversal's bound of {MAX_DEPTH}: use larger buckets",
            root_depth + deepest - 1
        )));
    }
    let mut region = Vec::with_capacity(k);
    let mut node_count = top_count;
    for kb in &kids {
        region.push(node_count);
        node_count += kb.len() - 1;
    }
    if node_count >= u32::MAX as usize {
        return Err(bad(format!("{node_count} nodes exceed the limit of 2^32")));
    }

    // The layout: everything but the wide blocks, the exceptions and the extras is known.
    let has = |len: usize| if len > 0 { n } else { 0 };
    let counts = [
        node_count,
        n.div_ceil(BLOCK),
        n,
        has(input.colors.len()),
        has(input.opacity.len()),
        if scan.uniform { 0 } else { n },
    ];
    let mut section_sizes = [(0usize, 0usize); cfile::SECTIONS.len()];
    for (i, &c) in counts.iter().enumerate() {
        section_sizes[i] = (c * crate::file::elem_size(cfile::SECTIONS[i].2), c);
    }
    let (layout, _) = cfile::lay_out(&section_sizes);
    let off = |i: usize| layout[i].offset as usize;

    // 3. Encode and write, bucket by bucket in slot order.
    let mut nodes_run = Running::new(off(cfile::NODES) + top_count * std::mem::size_of::<QNode>());
    let [mut blocks_run, mut q_run, mut colors, mut alpha, mut material] = [
        cfile::BLOCKS,
        cfile::OFFSETS,
        cfile::COLORS,
        cfile::ALPHA,
        cfile::MATERIAL,
    ]
    .map(|i| Running::new(off(i)));
    let mut wide = Vec::<Sphere>::new();
    let mut roots: Vec<(QNode, Aabb)> = Vec::with_capacity(k);
    let mut max_displacement = 0f32;
    let mut pend: Vec<(Sphere, Option<Option<u32>>)> = Vec::with_capacity(BLOCK);
    let mut blocks_out: Vec<Block> = Vec::new();
    let mut q_out: Vec<[u16; 4]> = Vec::new();
    let flush = |pend: &mut Vec<(Sphere, Option<Option<u32>>)>,
                 blocks_out: &mut Vec<Block>,
                 q_out: &mut Vec<[u16; 4]>,
                 wide: &mut Vec<Sphere>,
                 pred: &mut Predecessors|
     -> Result<(), SceneFileError> {
        let sp: Vec<Sphere> = pend.iter().map(|p| p.0).collect();
        let at = q_out.len();
        q_out.resize(at + sp.len(), [0; 4]);
        blocks_out.push(
            encode_block(
                &sp,
                pend.iter().map(|p| p.1),
                step,
                &mut q_out[at..],
                wide,
                pred,
            )
            .map_err(bad)?,
        );
        pend.clear();
        Ok(())
    };
    let mut pred = Predecessors::default();
    for b in 0..k {
        let (s0, m) = (first[b], sizes[b]);
        let leaf = out.spill_read(s0, m)?;
        // Leaf order is no order of the input: one sorted sweep reads each link's point,
        // predecessor and predecessor's sphere (most often the point before it).
        let sweep = input.sweep(&leaf);
        let zero = Sphere::new(Vec3::ZERO, 0.0);
        let got = sweep.gather(input, (zero, NO_PARENT, zero), |i| {
            let p = input.parent[i];
            let ps = match p {
                NO_PARENT => zero,
                p => snap_sphere(input.points[p as usize], step),
            };
            (input.points[i], p, ps)
        });
        let snapped: Vec<(Sphere, f32)> = got
            .par_iter()
            .map(|&(raw, _, _)| {
                let s = snap_sphere(raw, step);
                (s, displacement(raw, s))
            })
            .collect();
        max_displacement = snapped.iter().map(|p| p.1).fold(max_displacement, f32::max);
        let link_box = |l: usize| {
            let (_, p, ps) = got[l];
            let pb = (p != NO_PARENT).then_some(ps);
            gtubes_geom::link_bounds(snapped[l].0, pb)
        };
        let bucket_kids = std::mem::take(&mut kids[b]);
        let (mut q, bx) = quantize(&bucket_kids, link_box).map_err(|e| bad(e.to_string()))?;
        drop(bucket_kids);
        let base = region[b] as u32;
        for node in &mut q {
            if node.internal != 0 {
                node.child_base = node.child_base + base - 1;
            }
            if node.counts != 0 {
                node.leaf_base += s0 as u32;
            }
        }
        roots.push((q[0], bx));
        nodes_run.put(&mut out, bytes_of(&q[1..]))?;
        drop(q);
        for (l, &(_, p, _)) in got.iter().enumerate() {
            let s = s0 + l;
            let code = match p {
                NO_PARENT => None,
                p => match slot_of[p as usize] {
                    ps if ps as usize + 1 == s => Some(None),
                    ps => Some(Some(ps)),
                },
            };
            pend.push((snapped[l].0, code));
            if pend.len() == BLOCK {
                flush(&mut pend, &mut blocks_out, &mut q_out, &mut wide, &mut pred)?;
            }
        }
        drop(snapped);
        blocks_run.put(&mut out, bytes_of(&blocks_out))?;
        q_run.put(&mut out, bytes_of(&q_out))?;
        blocks_out.clear();
        q_out.clear();
        drop(got);
        if counts[cfile::COLORS] > 0 {
            let v = sweep.gather(input, [0u8; 4], |i| input.srgb(i));
            colors.put(&mut out, bytes_of(&v))?;
        }
        if counts[cfile::ALPHA] > 0 {
            let v = sweep.gather(input, 0u16, |i| (input.opacity[i] * 65535.0).round() as u16);
            alpha.put(&mut out, bytes_of(&v))?;
        }
        if counts[cfile::MATERIAL] > 0 {
            let v = sweep.gather(input, 0u16, |i| input.material[i]);
            material.put(&mut out, bytes_of(&v))?;
        }
        input.consumed();
        progress(BuildStage::Link, first[b + 1] as u64, total);
    }
    if !pend.is_empty() {
        flush(&mut pend, &mut blocks_out, &mut q_out, &mut wide, &mut pred)?;
        blocks_run.put(&mut out, bytes_of(&blocks_out))?;
        q_run.put(&mut out, bytes_of(&q_out))?;
    }
    drop(slot_of);
    let (preds, pred_counts) = pred.finish();

    // 4. The top region, bottom-up: bucket roots as encoded, top nodes around their children.
    let mut top_q = vec![QNode::default(); top_count];
    let mut top_box = vec![Aabb::EMPTY; top_count];
    for i in (0..top_count).rev() {
        match items[i] {
            Top::Root(b) => (top_q[i], top_box[i]) = roots[b as usize],
            Top::Node(_) => {
                let mut q = QNode::default();
                let mut boxes: [Option<Aabb>; 8] = [None; 8];
                for (kk, kid) in rows[i].iter().enumerate() {
                    if let Kid::Node(c) = *kid {
                        if q.internal == 0 {
                            q.child_base = c;
                        }
                        q.internal |= 1 << kk;
                        let b = top_box[c as usize];
                        top_box[i] = top_box[i].union(&b);
                        boxes[kk] = b.min.cmple(b.max).all().then_some(b);
                    }
                }
                if !q.set_boxes(&boxes) {
                    return Err(bad(format!(
                        "top node {i}: its boxes are not finite or too large for 8-bit planes"
                    )));
                }
                top_q[i] = q;
            }
        }
    }
    let bounds = top_box[0];
    let top_bytes = bytes_of(&top_q);
    let mut nodes_crc = crc32fast::Hasher::new();
    nodes_crc.update(top_bytes);
    out.write_at(top_bytes, off(cfile::NODES) as u64)?;
    nodes_crc.combine(&nodes_run.crc);

    let blocks = n.div_ceil(BLOCK);
    let stats = CompactStats {
        nodes: node_count,
        blocks,
        wide_blocks: wide.len() / BLOCK,
        explicit_predecessors: pred_counts.explicit,
        near_predecessors: pred_counts.near1 + pred_counts.near2,
        short_predecessors: pred_counts.near1,
    };
    let snap = SnapReport {
        step,
        ulp,
        max_displacement,
    };
    let memory = MemoryReport {
        geometry: blocks * std::mem::size_of::<Block>() + n * 8 + wide.len() * 16 + preds.len(),
        bvh: node_count * std::mem::size_of::<QNode>(),
        attributes: counts[3] * 4 + counts[4] * 2 + counts[5] * 2,
        links: scan.links,
    };
    let built = BucketedBuild {
        buckets: k,
        largest_bucket: sizes.iter().copied().max().unwrap_or(0),
        width: 8,
        nodes: node_count,
        top_nodes: top_count,
        memory,
        points: n,
        bounds,
        compact: Some((snap, stats)),
    };
    let extras = extras(&built);
    let outline = bytes_of(&extras.outline);
    section_sizes[cfile::WIDE] = (wide.len() * 16, wide.len());
    section_sizes[cfile::PREDECESSORS] = (preds.len(), preds.len());
    section_sizes[cfile::META] = (extras.meta.len(), extras.meta.len());
    section_sizes[cfile::OUTLINE] = (outline.len(), extras.outline.len());
    let (mut sections, file_len) = cfile::lay_out(&section_sizes);
    let tail: [(usize, &[u8]); 4] = [
        (cfile::WIDE, bytes_of(&wide)),
        (cfile::PREDECESSORS, &preds),
        (cfile::META, &extras.meta),
        (cfile::OUTLINE, outline),
    ];
    for (i, bytes) in tail {
        out.write_at(bytes, sections[i].offset)?;
        sections[i].crc = gtubes_math::crc32(bytes);
    }
    let running = [
        (cfile::BLOCKS, &blocks_run),
        (cfile::OFFSETS, &q_run),
        (cfile::COLORS, &colors),
        (cfile::ALPHA, &alpha),
        (cfile::MATERIAL, &material),
    ];
    for (i, r) in running {
        debug_assert_eq!(r.offset, sections[i].offset);
        debug_assert_eq!(r.at - r.offset, sections[i].length);
        sections[i].crc = r.crc.clone().finalize();
    }
    debug_assert_eq!(nodes_run.at - off(cfile::NODES) as u64, sections[0].length);
    sections[cfile::NODES].crc = nodes_crc.finalize();
    let h = cfile::encode_header(
        &Header {
            file_len: file_len as u64,
            points: n as u64,
            links: scan.links as u64,
            uniform_material: scan.first_material,
            material_count: scan.material_count,
            bounds,
            default_color: opts.default_color,
            snap,
        },
        &sections,
    );
    out.write_at(&h, 0)?;
    out.file.set_len(file_len as u64).map_err(|e| out.io(e))?;
    out.finish()?;
    Ok(built)
}
