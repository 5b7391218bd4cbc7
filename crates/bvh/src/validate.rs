//! Structural checks, run by tests and (in debug builds) after every build.

use crate::build::MAX_DEPTH;
use crate::node::{is_leaf, leaf_range, WideNode, EMPTY, MAX_LEAF};
use gtubes_math::Aabb;

/// Checks the tree reached from node 0. `order` maps slots to `bounds` indices; `None` means the
/// caller already reordered `bounds` into slot order.
pub(crate) fn validate<N: WideNode>(
    nodes: &[N],
    order: Option<&[u32]>,
    n_slots: usize,
    bounds: &[Aabb],
) -> Result<(), String> {
    if bounds.len() != n_slots {
        return Err(format!("{} boxes for {} slots", bounds.len(), n_slots));
    }
    if let Some(o) = order {
        if o.len() != n_slots {
            return Err(format!(
                "order has {} entries for {} slots",
                o.len(),
                n_slots
            ));
        }
        let mut seen = vec![false; n_slots];
        for &p in o {
            match seen.get_mut(p as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(format!("order is not a permutation (entry {p})")),
            }
        }
    }
    if nodes.is_empty() {
        return Err("no root node".into());
    }
    let mut slot_seen = vec![false; n_slots];
    let mut node_seen = vec![false; nodes.len()];
    // (node, the box its parent holds for it, depth)
    let mut stack = vec![(0u32, None::<Aabb>, 1u32)];
    while let Some((ni, parent_box, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err(format!("depth {depth} exceeds the bound {MAX_DEPTH}"));
        }
        let Some(node) = nodes.get(ni as usize) else {
            return Err(format!("child index {ni} out of range"));
        };
        if std::mem::replace(&mut node_seen[ni as usize], true) {
            return Err(format!("node {ni} reached twice"));
        }
        for i in 0..N::W {
            let code = node.codes()[i];
            let b = node.child_aabb(i);
            if code == EMPTY {
                if !(b.min.cmpgt(b.max).all()) {
                    return Err(format!(
                        "node {ni} slot {i}: unused slot without an inverted box"
                    ));
                }
                continue;
            }
            if let Some(pb) = parent_box {
                if !b.is_empty() && !pb.contains(&b) {
                    return Err(format!(
                        "node {ni} child {i} box {b:?} outside its parent's {pb:?}"
                    ));
                }
            }
            if !is_leaf(code) {
                stack.push((code, Some(b), depth + 1));
                continue;
            }
            let (first, count) = leaf_range(code);
            if count > MAX_LEAF || first as usize + count as usize > n_slots {
                return Err(format!("node {ni} leaf [{first}, +{count}) out of range"));
            }
            for s in first..first + count {
                if std::mem::replace(&mut slot_seen[s as usize], true) {
                    return Err(format!("slot {s} in two leaves"));
                }
                let p = order.map_or(s, |o| o[s as usize]);
                let pb = bounds[p as usize];
                if !pb.is_empty() && !b.contains(&pb) {
                    return Err(format!(
                        "primitive {p} box {pb:?} outside its leaf box {b:?}"
                    ));
                }
            }
        }
    }
    if let Some(s) = slot_seen.iter().position(|s| !s) {
        return Err(format!("slot {s} in no leaf"));
    }
    if let Some(u) = node_seen.iter().position(|s| !s) {
        return Err(format!("node {u} unreachable"));
    }
    Ok(())
}

/// The checks that make traversal of a stored tree (a prebuilt scene read from disk) safe,
/// without the primitives' boxes: a root exists, every child index names a node, the nodes
/// reached from the root form a tree (none reached twice, so no cycle) no deeper than
/// [`MAX_DEPTH`] (the traversal stacks' bound), and every leaf lies within `n_slots`. A box
/// that does not contain its children is not checked here: it loses hits, it cannot read out
/// of bounds. O(nodes); reads only the child codes.
pub(crate) fn structure<N: WideNode + Sync>(nodes: &[N], n_slots: usize) -> Result<(), String> {
    structure_from(nodes, n_slots, PARALLEL_NODES)
}

/// Trees of at least this many nodes are checked in parallel (a 10M-link scene has ~0.4M
/// 8-wide nodes; below this the serial walk takes well under a millisecond).
const PARALLEL_NODES: usize = 1 << 15;

/// [`structure`], in parallel from `parallel` nodes up: level by level from the root, each
/// level's nodes in parallel chunks, a node marked reached with an atomic swap (so a node
/// reached twice, from any two parents, is found whichever thread gets there second). The
/// same checks as the serial depth-first walk; where a file has several faults, another may
/// be named.
fn structure_from<N: WideNode + Sync>(
    nodes: &[N],
    n_slots: usize,
    parallel: usize,
) -> Result<(), String> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicBool, Ordering};
    if nodes.is_empty() {
        return Err("no root node".into());
    }
    if nodes.len() < parallel {
        return structure_serial(nodes, n_slots);
    }
    let seen: Vec<AtomicBool> = (0..nodes.len())
        .into_par_iter()
        .map(|i| AtomicBool::new(i == 0))
        .collect();
    let mut level = vec![0u32];
    let mut depth = 1u32;
    while !level.is_empty() {
        if depth > MAX_DEPTH {
            return Err(format!("depth {depth} exceeds the bound {MAX_DEPTH}"));
        }
        let next: Vec<Vec<u32>> = level
            .par_chunks(256)
            .map(|chunk| {
                let mut out = Vec::new();
                for &ni in chunk {
                    for (i, &code) in nodes[ni as usize].codes().iter().enumerate() {
                        if code == EMPTY {
                            continue;
                        }
                        if !is_leaf(code) {
                            if code as usize >= nodes.len() {
                                return Err(format!(
                                    "node {ni} child {i}: index {code} out of range ({} nodes)",
                                    nodes.len()
                                ));
                            }
                            if seen[code as usize].swap(true, Ordering::Relaxed) {
                                return Err(format!("node {code} reached twice"));
                            }
                            out.push(code);
                            continue;
                        }
                        let (first, count) = leaf_range(code);
                        if first as usize + count as usize > n_slots {
                            return Err(format!(
                                "node {ni} child {i}: leaf [{first}, +{count}) out of range \
                                 ({n_slots} slots)"
                            ));
                        }
                    }
                }
                Ok(out)
            })
            .collect::<Result<_, String>>()?;
        level = next.concat();
        depth += 1;
    }
    Ok(())
}

/// [`structure`] as one depth-first walk.
fn structure_serial<N: WideNode>(nodes: &[N], n_slots: usize) -> Result<(), String> {
    let mut seen = vec![false; nodes.len()];
    let mut stack = vec![(0u32, 1u32)];
    while let Some((ni, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err(format!("depth {depth} exceeds the bound {MAX_DEPTH}"));
        }
        if std::mem::replace(&mut seen[ni as usize], true) {
            return Err(format!("node {ni} reached twice"));
        }
        for (i, &code) in nodes[ni as usize].codes().iter().enumerate() {
            if code == EMPTY {
                continue;
            }
            if !is_leaf(code) {
                if code as usize >= nodes.len() {
                    return Err(format!(
                        "node {ni} child {i}: index {code} out of range ({} nodes)",
                        nodes.len()
                    ));
                }
                stack.push((code, depth + 1));
                continue;
            }
            let (first, count) = leaf_range(code);
            if first as usize + count as usize > n_slots {
                return Err(format!(
                    "node {ni} child {i}: leaf [{first}, +{count}) out of range ({n_slots} slots)"
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BuildOptions, Bvh, Nodes};
    use gtubes_math::Vec3;

    /// The parallel check (forced on a small tree) agrees with the serial walk on a built tree
    /// and on the same tree damaged each way the walk catches: a child out of range, a node
    /// reached twice, a cycle back to the root, a leaf past the slots, a chain deeper than the
    /// bound.
    #[test]
    fn parallel_structure_check_agrees_with_the_serial_walk() {
        let boxes: Vec<Aabb> = (0..5000)
            .map(|i| {
                let c = Vec3::new((i % 17) as f32, (i % 13) as f32 * 1.5, (i / 221) as f32);
                Aabb::new(c, c + Vec3::splat(0.5))
            })
            .collect();
        let bvh = Bvh::build(&boxes, &BuildOptions::default());
        let Nodes::N4(stored) = &bvh.nodes else {
            return; // 8-wide on this CPU: the same code, generic over the node
        };
        let nodes: Vec<_> = stored.to_vec();
        let n = boxes.len();
        let check = |v: &[crate::Node4], slots: usize| {
            let (a, b) = (structure_serial(v, slots), structure_from(v, slots, 0));
            assert_eq!(a.is_ok(), b.is_ok(), "{a:?} vs {b:?}");
            b
        };
        assert_eq!(check(&nodes, n), Ok(()));
        assert!(nodes.len() > 100);
        // The first internal child of the root, and a deep internal node's first child slot.
        let inner = |v: &[crate::Node4], ni: usize| {
            v[ni]
                .codes()
                .iter()
                .position(|&c| c != EMPTY && !is_leaf(c))
        };
        let k = inner(&nodes, 0).expect("the root has an internal child");
        let child = nodes[0].codes()[k] as usize;
        let mut bad = nodes.clone();
        bad[0].codes_mut()[k] = nodes.len() as u32 + 7;
        assert!(check(&bad, n).unwrap_err().contains("out of range"));
        let mut bad = nodes.clone();
        let j = inner(&nodes, child).expect("a grandchild");
        bad[child].codes_mut()[j] = child as u32; // the child reaches itself
        assert!(check(&bad, n).unwrap_err().contains("reached twice"));
        let mut bad = nodes.clone();
        bad[child].codes_mut()[j] = 0; // back to the root
        assert!(check(&bad, n).unwrap_err().contains("node 0 reached twice"));
        let e = check(&nodes, n - 1).unwrap_err();
        assert!(e.contains("out of range") && e.contains("slots"), "{e}");
        // A chain of MAX_DEPTH + 1 nodes, each with one internal child.
        let mut chain = vec![nodes[0]; MAX_DEPTH as usize + 1];
        for (i, c) in chain.iter_mut().enumerate() {
            c.codes_mut().iter_mut().for_each(|x| *x = EMPTY);
            if i + 1 < MAX_DEPTH as usize + 1 {
                c.codes_mut()[0] = i as u32 + 1;
            }
        }
        assert!(check(&chain, n).unwrap_err().contains("exceeds the bound"));
        chain.pop();
        chain.last_mut().unwrap().codes_mut()[0] = EMPTY;
        assert_eq!(check(&chain, n), Ok(()));
    }
}
