//! Joining separately built trees into one node array: the bucketed build's top tree and the
//! rebasing of each bucket's nodes (`gtubes-scene`'s `bucketed.rs` has the whole design).
//!
//! A joined array is `[top nodes][bucket 0's nodes][bucket 1's nodes]...`. The top is an SAH
//! tree over the buckets' boxes built with one bucket per leaf; each of its leaf codes is then
//! replaced by the index of that bucket's root, an ordinary internal-node code, so traversal
//! sees one tree and pays nothing for the join. A bucket's nodes move by their base in the
//! array (internal codes plus the base) and its slots by the bucket's first slot (leaf codes'
//! first slot plus that), which keeps the 2^28-slot limit of the leaf code for the whole scene.

use gtubes_math::Aabb;

use crate::node::{is_leaf, leaf_code, leaf_range, WideNode, EMPTY, LEAF_BIT};
use crate::{BuildOptions, Bvh, Nodes, MAX_PRIMITIVES};

/// An SAH tree over bucket boxes whose leaves become links to the buckets' root nodes once
/// their positions in the joined array are known ([`TopTree::node_bytes`]).
#[derive(Clone, Debug)]
pub struct TopTree {
    bvh: Bvh,
}

impl TopTree {
    /// The top tree over `boxes` (one per bucket, the box of everything in it), with the
    /// width and costs of `opts`; leaves hold one bucket each.
    pub fn build(boxes: &[Aabb], opts: &BuildOptions) -> TopTree {
        let opts = BuildOptions {
            max_leaf: 1,
            ..opts.clone()
        };
        TopTree {
            bvh: Bvh::build(boxes, &opts),
        }
    }

    /// The tree itself (one bucket per leaf; `order` maps its slots to buckets).
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// Nodes of the top tree, the first entries of the joined array.
    pub fn node_count(&self) -> usize {
        self.bvh.node_count()
    }

    /// Slots per node (that of every bucket built with the same options).
    pub fn width(&self) -> usize {
        self.bvh.width()
    }

    /// Depth in wide nodes (1 for a root alone).
    pub fn depth(&self) -> u32 {
        self.bvh.depth()
    }

    /// The top nodes as bytes with every leaf replaced by the root of its bucket:
    /// `bucket_root[b]` is the index of bucket `b`'s root in the joined array.
    ///
    /// # Panics
    /// When `bucket_root` does not hold one entry per bucket the tree was built over.
    pub fn node_bytes(&self, bucket_root: &[u32]) -> Vec<u8> {
        assert_eq!(bucket_root.len(), self.bvh.len(), "one root per bucket");
        let order = self.bvh.order();
        let link = |code: u32| {
            let (first, _) = leaf_range(code);
            bucket_root[order[first as usize] as usize]
        };
        match &self.bvh.nodes {
            Nodes::N4(n) => relink(n, |c| Some(link(c)), |c| c),
            Nodes::N8(n) => relink(n, |c| Some(link(c)), |c| c),
        }
        .expect("bucket roots are internal-node indices")
    }
}

/// The nodes as bytes with every code mapped: `leaf(code)` gives a leaf's new code, `inner`
/// an internal node's; `None` (out of range) fails.
fn relink<N: WideNode + gtubes_math::Plain>(
    nodes: &[N],
    leaf: impl Fn(u32) -> Option<u32>,
    inner: impl Fn(u32) -> u32,
) -> Option<Vec<u8>> {
    let mut out = nodes.to_vec();
    for n in &mut out {
        for c in n.codes_mut() {
            if *c == EMPTY {
                continue;
            }
            *c = if is_leaf(*c) { leaf(*c)? } else { inner(*c) };
        }
    }
    let s = gtubes_math::Store::from(out);
    Some(s.as_bytes().to_vec())
}

impl Bvh {
    /// The node array as bytes ([`Bvh::node_bytes`]) moved into a joined array: internal
    /// codes plus `node_base`, leaf codes' first slot plus `slot_base`. Fails when a slot would
    /// pass [`MAX_PRIMITIVES`] or a node index bit 31.
    pub fn rebased_node_bytes(&self, node_base: u32, slot_base: u32) -> Result<Vec<u8>, String> {
        let end_slot = slot_base as usize + self.n_slots;
        if end_slot > MAX_PRIMITIVES {
            return Err(format!(
                "{end_slot} slots exceed the limit of {MAX_PRIMITIVES} of one tree"
            ));
        }
        if node_base as u64 + self.node_count() as u64 >= u64::from(LEAF_BIT) {
            return Err(format!(
                "{} nodes exceed the limit of 2^31",
                node_base as u64 + self.node_count() as u64
            ));
        }
        let leaf = |c: u32| {
            let (first, count) = leaf_range(c);
            Some(leaf_code(first + slot_base, count))
        };
        let inner = |c: u32| c + node_base;
        Ok(match &self.nodes {
            Nodes::N4(n) => relink(n, leaf, inner),
            Nodes::N8(n) => relink(n, leaf, inner),
        }
        .expect("checked above"))
    }

    /// Depth of the tree in wide nodes: 1 for a root whose children are all leaves. A joined
    /// tree's depth is at most the top's plus the deepest bucket's, which must stay within the
    /// traversal's bound ([`Bvh::max_depth`]).
    pub fn depth(&self) -> u32 {
        fn walk<N: WideNode>(nodes: &[N]) -> u32 {
            let mut deepest = 0;
            let mut stack = vec![(0u32, 1u32)];
            while let Some((i, d)) = stack.pop() {
                deepest = deepest.max(d);
                for &c in nodes[i as usize].codes() {
                    if !is_leaf(c) {
                        stack.push((c, d + 1));
                    }
                }
            }
            deepest
        }
        match &self.nodes {
            Nodes::N4(n) => walk(n),
            Nodes::N8(n) => walk(n),
        }
    }

    /// The deepest tree, in wide nodes, that traversal and [`Bvh::from_stored8`] accept.
    pub fn max_depth() -> u32 {
        crate::build::MAX_DEPTH
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::{Ray, Vec3};

    /// Boxes on a jittered grid, split into buckets by x: the joined tree finds the same
    /// closest box as one tree over all boxes, for both widths.
    #[test]
    fn joined_buckets_trace_like_one_tree() {
        let boxes: Vec<Aabb> = (0..600)
            .map(|i| {
                let (x, y, z) = ((i % 10) as f32, ((i / 10) % 10) as f32, (i / 100) as f32);
                let j = ((i * 7919) % 13) as f32 * 0.02;
                Aabb::sphere(Vec3::new(x * 2.0 + j, y * 2.0, z * 2.0 - j), 0.4 + j)
            })
            .collect();
        for wide8 in [true, false] {
            let opts = BuildOptions {
                wide8,
                ..BuildOptions::default()
            };
            let whole = Bvh::build(&boxes, &opts);
            // Buckets: runs of 100 boxes in input order (x-major would be spatial; any split is
            // valid, only speed depends on it).
            let buckets: Vec<Vec<u32>> =
                (0..6).map(|b| (b * 100..b * 100 + 100).collect()).collect();
            let mut slot_boxes = Vec::new();
            let trees: Vec<Bvh> = buckets
                .iter()
                .map(|ids| {
                    let bb: Vec<Aabb> = ids.iter().map(|&i| boxes[i as usize]).collect();
                    let t = Bvh::build(&bb, &opts);
                    slot_boxes.extend(t.order().iter().map(|&k| bb[k as usize]));
                    t
                })
                .collect();
            let roots: Vec<Aabb> = trees.iter().map(Bvh::bounds).collect();
            let top = TopTree::build(&roots, &opts);
            let mut bytes = Vec::new();
            let (mut node_base, mut slot_base) = (top.node_count() as u32, 0u32);
            let mut bucket_root = Vec::new();
            let mut rest = Vec::new();
            for t in &trees {
                bucket_root.push(node_base);
                rest.extend(t.rebased_node_bytes(node_base, slot_base).unwrap());
                node_base += t.node_count() as u32;
                slot_base += t.len() as u32;
            }
            bytes.extend(top.node_bytes(&bucket_root));
            bytes.extend(rest);
            let n = node_base as usize;
            let all = roots.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
            let joined = if top.width() == 8 {
                let nodes: Vec<crate::Node8> = (0..n)
                    .map(|i| unsafe {
                        std::ptr::read_unaligned(bytes[i * 224..].as_ptr() as *const crate::Node8)
                    })
                    .collect();
                Bvh::from_stored8(nodes.into(), boxes.len(), all).unwrap()
            } else {
                let nodes: Vec<crate::Node4> = (0..n)
                    .map(|i| unsafe {
                        std::ptr::read_unaligned(bytes[i * 112..].as_ptr() as *const crate::Node4)
                    })
                    .collect();
                Bvh::from_stored4(nodes.into(), boxes.len(), all).unwrap()
            };
            joined.validate(&slot_boxes).unwrap();
            assert!(joined.depth() <= top.depth() + trees.iter().map(Bvh::depth).max().unwrap());
            let mut hits = 0;
            for r in 0..300 {
                let a = r as f32 * 0.37;
                let o =
                    Vec3::new(9.0, 9.0, 5.0) - Vec3::new(a.cos(), a.sin(), 0.3).normalize() * 40.0;
                let d =
                    (Vec3::new(9.0 + (r % 7) as f32, 9.0 - (r % 5) as f32, 5.0) - o).normalize();
                let ray = Ray::new(o, d);
                let closest = |bvh: &Bvh, slot_box: &dyn Fn(u32) -> Aabb| {
                    let mut best = None;
                    bvh.closest(&ray, 0.0, f32::INFINITY, |first, count, t_max| {
                        for s in first..first + count {
                            if let Some((t, _)) = slot_box(s).intersect(&ray, *t_max) {
                                *t_max = t;
                                best = Some(t);
                            }
                        }
                    });
                    best
                };
                let a = closest(&whole, &|s| boxes[whole.order()[s as usize] as usize]);
                let b = closest(&joined, &|s| slot_boxes[s as usize]);
                assert_eq!(a, b, "ray {r}");
                hits += a.is_some() as u32;
            }
            assert!(hits > 100, "{hits} hits");
        }
    }

    #[test]
    fn rebasing_past_the_slot_limit_fails() {
        let boxes = vec![Aabb::sphere(Vec3::ZERO, 1.0); 10];
        let t = Bvh::build(&boxes, &BuildOptions::default());
        let e = t
            .rebased_node_bytes(1, (MAX_PRIMITIVES - 5) as u32)
            .unwrap_err();
        assert!(e.contains("exceed the limit"), "{e}");
    }
}
