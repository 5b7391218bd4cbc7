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
pub(crate) fn structure<N: WideNode>(nodes: &[N], n_slots: usize) -> Result<(), String> {
    if nodes.is_empty() {
        return Err("no root node".into());
    }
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
