//! Cost-optimal collapse of the binary SAH tree into 4- or 8-wide nodes.
//!
//! The binary build (`build.rs`) splits down to single primitives. Every binary node `n` then
//! gets a small table, computed bottom-up as the build's recursion returns (so in parallel and
//! without a second pass): `d_k(n)`, the least SAH cost of covering `n`'s primitives with at
//! most `k` child slots of one wide node, `k = 1..=W` for width `W` = 4 or 8 (the dynamic
//! program of Ylitie et al. 2017, "Efficient Incoherent Ray Traversal on GPUs Through Compressed
//! Wide BVHs"):
//!
//! * `leaf(n) = A_n N_n` when `N_n <= max_leaf`, else infinite (intersection cost 1 per primitive);
//! * `dist_k(n) = min_{1 <= i < k} d_i(L) + d_{k-i}(R)`: the slots shared between the two children;
//! * `d_1(n) = min(leaf(n), C_t A_n + dist_W(n))`: one slot is a leaf or a wide node of its own;
//! * `d_k(n) = min(d_{k-1}(n), dist_k(n))`; a binary leaf has `d_k = leaf`.
//!
//! Opening a child into its two halves never raises the SAH cost, so a wide node uses all four
//! slots whenever its subtree has four binary nodes to give; the greedy top-down fill that this
//! replaced stopped at leaves the binary SAH had already chosen and left ~1 slot in 4 empty
//! (measured 2.9-3.1 used slots per node at max_leaf 4, C_t 2).
//!
//! The argmins are packed into one `u32` per binary node ([`Choice`], 25 bits; `BNode` stays
//! 32 B); [`flatten`] then walks the choices from the root and writes `Node4`s or `Node8`s in
//! depth-first order. The 8-wide table costs 28 candidate sums per binary node instead of 6:
//! ~0.03 CPU-s more per 1M-link build (0.38 -> 0.41 build_cpu_s in the product).

use crate::node::{leaf_code, WideNode};
use glam::Vec4;
use rayon::prelude::*;

/// One binary node as the collapse needs it: its box, and how its range splits.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BNode {
    /// Box of the primitives below (`min`), inverted when they are all empty.
    pub lo: [f32; 3],
    /// Box of the primitives below (`max`).
    pub hi: [f32; 3],
    /// Primitives in the left child (its range starts where this node's does), `>= 1`. The left
    /// child's inner node (if it has one) follows this one; the right child's is stored
    /// `left_len` entries after this node (see `build.rs`).
    pub left_len: u32,
    /// The packed argmins of the table, see [`Choice`].
    pub choice: Choice,
}

/// Most slots of a wide node the collapse can fill (the 8-wide AVX2 tree).
pub(crate) const MAX_W: usize = 8;

/// Argmins of one node's cost table, packed: bit 0 set when `d_1` is a leaf; bits
/// `1 + 3 (k - 2)` to `3 + 3 (k - 2)`: the left child's share `i` of `d_k`, `k = 2..=8`
/// (0 = take `d_{k-1}`); bits 22-24: the left share of `dist_W`, the slots of this node's own
/// wide node (`W` = the width the tree is built for).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Choice(u32);

impl Choice {
    fn is_leaf(self) -> bool {
        self.0 & 1 != 0
    }
    /// Left share of `d_k` for `k` in 2..=8 (0 = same as `d_{k-1}`).
    fn share(self, k: u32) -> u32 {
        (self.0 >> (1 + 3 * (k - 2))) & 7
    }
    /// Left share of `dist_W`.
    fn node_share(self) -> u32 {
        (self.0 >> 22) & 7
    }
}

/// The cost table `d_1..=d_W` of one subtree (entries past `W` are unused).
pub(crate) type Costs = [f32; MAX_W];

/// Table of a binary leaf of `n` primitives with half-area `area` (`n <= max_leaf`).
#[inline]
pub(crate) fn leaf_costs(area: f32, n: usize) -> Costs {
    [area * n as f32; MAX_W]
}

/// Table and argmins of an inner binary node from its children's tables, for wide nodes of `w`
/// slots (4 or 8).
#[inline]
pub(crate) fn combine(
    area: f32,
    n: usize,
    max_leaf: usize,
    ct: f32,
    w: usize,
    l: &Costs,
    r: &Costs,
) -> (Costs, Choice) {
    debug_assert!(w == 4 || w == 8);
    if w == 8 {
        combine_w::<8>(area, n, max_leaf, ct, l, r)
    } else {
        combine_w::<4>(area, n, max_leaf, ct, l, r)
    }
}

/// [`combine`] for width `W`: the width is a constant, so the loops unroll, and the running
/// minimum over `k` is selects rather than branches (the same comparisons as a branching loop).
#[inline(always)]
fn combine_w<const W: usize>(
    area: f32,
    n: usize,
    max_leaf: usize,
    ct: f32,
    l: &Costs,
    r: &Costs,
) -> (Costs, Choice) {
    let (dist, arg) = min_plus(l, r, W);
    let leaf = if n <= max_leaf {
        area * n as f32
    } else {
        f32::INFINITY
    };
    let node = ct * area + dist[W - 2];
    // Ties go to the leaf (one node fewer) and to fewer slots.
    let is_leaf = leaf <= node;
    let mut bits = is_leaf as u32;
    let mut cur = if is_leaf { leaf } else { node };
    let mut d = [0f32; MAX_W];
    d[0] = cur;
    for k in 2..=W {
        let take = dist[k - 2] < cur;
        cur = if take { dist[k - 2] } else { cur };
        d[k - 1] = cur;
        bits |= (arg[k - 2] & (take as u32).wrapping_neg()) << (1 + 3 * (k - 2));
    }
    for e in d.iter_mut().skip(W) {
        *e = cur;
    }
    bits |= arg[W - 2] << 22;
    (d, Choice(bits))
}

/// [`combine`] for a node over two single primitives whose boxes have half-areas `la` and
/// `ra` (their tables are constant): every `dist_k` is `la + ra` with left share 1, so the
/// table is `d_1` and then `min(d_1, la + ra)` for every `k >= 2`. The same operations and
/// comparisons as [`combine`] on the two leaf tables, so the same bits (tested).
#[inline(always)]
pub(crate) fn combine_pair(
    area: f32,
    max_leaf: usize,
    ct: f32,
    la: f32,
    ra: f32,
) -> (Costs, Choice) {
    let s = la + ra;
    // `min_plus` keeps an infinite distance and share 0 when no sum is below its infinite
    // start (an infinite or NaN sum).
    let share = (s < f32::INFINITY) as u32;
    let s = if share == 1 { s } else { f32::INFINITY };
    let leaf = if 2 <= max_leaf {
        area * 2.0
    } else {
        f32::INFINITY
    };
    let node = ct * area + s;
    let is_leaf = leaf <= node;
    let d1 = if is_leaf { leaf } else { node };
    let take = s < d1;
    let mut d = [if take { s } else { d1 }; MAX_W];
    d[0] = d1;
    let bits = is_leaf as u32 | (share & take as u32) << 1 | share << 22;
    (d, Choice(bits))
}

/// `dist_k = min_{1 <= i < k} l[i - 1] + r[k - i - 1]` and its least argmin `i`, for
/// `k = 2..=w` at index `k - 2` (entries past `w - 2` are meaningless).
///
/// Eight lanes at once, one per `k` (two `Vec4`s): for each `i` in ascending order, lane `k - 2`
/// takes `l[i - 1] + r[k - i - 1]` from a copy of `r` padded with infinities in front (a lane
/// with `i >= k` adds an infinity, which is never below the running minimum), and keeps it when
/// strictly below. These are the scalar loop's additions and comparisons in its order, so the
/// results are bit for bit the scalar loop's (tested), without its 28 unpredictable branches
/// per binary node (`combine` was ~10% of the 1M-link scene build).
#[inline(always)]
fn min_plus(l: &Costs, r: &Costs, w: usize) -> ([f32; MAX_W], [u32; MAX_W]) {
    let mut rp = [f32::INFINITY; 2 * MAX_W];
    rp[MAX_W..].copy_from_slice(r);
    let (mut d0, mut d1) = (Vec4::INFINITY, Vec4::INFINITY);
    let (mut a0, mut a1) = (Vec4::ZERO, Vec4::ZERO);
    for i in 1..w {
        // Lane j (k = j + 2) needs r[j + 1 - i] = rp[MAX_W + 1 - i + j].
        let s = MAX_W + 1 - i;
        let li = Vec4::splat(l[i - 1]);
        let c0 = li + Vec4::from_slice(&rp[s..s + 4]);
        let c1 = li + Vec4::from_slice(&rp[s + 4..s + 8]);
        let (m0, m1) = (c0.cmplt(d0), c1.cmplt(d1));
        let fi = Vec4::splat(i as f32);
        d0 = Vec4::select(m0, c0, d0);
        d1 = Vec4::select(m1, c1, d1);
        a0 = Vec4::select(m0, fi, a0);
        a1 = Vec4::select(m1, fi, a1);
    }
    let mut dist = [0f32; MAX_W];
    dist[..4].copy_from_slice(&d0.to_array());
    dist[4..].copy_from_slice(&d1.to_array());
    let (a0, a1) = (a0.to_array(), a1.to_array());
    let mut arg = [0u32; MAX_W];
    for j in 0..4 {
        arg[j] = a0[j] as u32;
        arg[j + 4] = a1[j] as u32;
    }
    (dist, arg)
}

/// A binary subtree: where its inner node lives (meaningless when `len == 1`) and which
/// primitives it covers.
#[derive(Clone, Copy)]
struct At {
    idx: usize,
    begin: u32,
    len: u32,
}

impl At {
    fn children(self, b: &BNode) -> (At, At) {
        let l = b.left_len;
        (
            At {
                idx: self.idx + 1,
                begin: self.begin,
                len: l,
            },
            At {
                idx: self.idx + l as usize,
                begin: self.begin + l,
                len: self.len - l,
            },
        )
    }
}

/// Box corners `(min, max)` of the primitive in a slot (the canonical empty box for an empty
/// one, as the references stored it).
pub(crate) type LeafBox<'a> = dyn Fn(u32) -> ([f32; 3], [f32; 3]) + Sync + 'a;

/// The inner binary nodes and the boxes of single-primitive slots.
struct Tree<'a> {
    bn: &'a [BNode],
    leaf_box: &'a LeafBox<'a>,
}

impl Tree<'_> {
    /// Appends the slots that cover `at` with at most `k` slots, following the `d_k` argmins.
    fn slots(&self, at: At, k: u32, out: &mut [At; MAX_W], len: &mut usize) {
        if k == 1 || at.len == 1 {
            out[*len] = at;
            *len += 1;
            return;
        }
        let b = &self.bn[at.idx];
        match b.choice.share(k) {
            0 => self.slots(at, k - 1, out, len),
            i => {
                let (l, r) = at.children(b);
                self.slots(l, i, out, len);
                self.slots(r, k - i, out, len);
            }
        }
    }

    /// The slots of the wide node rooted at inner binary node `at`, for `w`-wide nodes.
    fn kids(&self, at: At, w: u32, kids: &mut [At; MAX_W]) -> usize {
        let b = &self.bn[at.idx];
        let mut n = 0;
        let (l, r) = at.children(b);
        let i = b.choice.node_share();
        self.slots(l, i, kids, &mut n);
        self.slots(r, w - i, kids, &mut n);
        n
    }

    /// How many `w`-wide nodes [`Tree::emit`] writes for the wide node rooted at `at` and
    /// everything below it (with no cut).
    fn count(&self, at: At, w: u32) -> usize {
        let mut kids = [at; MAX_W];
        let n = self.kids(at, w, &mut kids);
        1 + kids[..n]
            .iter()
            .filter(|k| k.len > 1 && !self.bn[k.idx].choice.is_leaf())
            .map(|k| self.count(*k, w))
            .sum::<usize>()
    }

    /// Writes the wide node rooted at inner binary node `at` and everything below it into
    /// `out` (depth-first, each node before its subtrees); returns its index. A wide child over
    /// at most `cut` references is not written but left to a [`Task`] (code 0 until then).
    fn emit<N: WideNode>(
        &self,
        at: At,
        out: &mut impl Sink<N>,
        cut: u32,
        tasks: &mut Vec<Task>,
    ) -> u32 {
        let mut kids = [at; MAX_W];
        let n = self.kids(at, N::W as u32, &mut kids);
        let me = out.push(N::UNUSED);
        let mut node = N::UNUSED;
        for (s, k) in kids[..n].iter().enumerate() {
            if k.len == 1 {
                let (lo, hi) = (self.leaf_box)(k.begin);
                node.set_planes(s, &lo, &hi, leaf_code(k.begin, 1));
                continue;
            }
            let kb = &self.bn[k.idx];
            let code = if kb.choice.is_leaf() {
                leaf_code(k.begin, k.len)
            } else if k.len <= cut {
                tasks.push(Task {
                    parent: me,
                    slot: s,
                    at: *k,
                });
                0
            } else {
                self.emit(*k, out, cut, tasks)
            };
            node.set_planes(s, &kb.lo, &kb.hi, code);
        }
        out.set(me, node);
        me as u32
    }
}

/// Where [`Tree::emit`] writes nodes: indices are those of the final node array.
trait Sink<N> {
    /// Appends `n`; returns its index.
    fn push(&mut self, n: N) -> usize;
    /// Overwrites node `i`.
    fn set(&mut self, i: usize, n: N);
}

impl<N> Sink<N> for Vec<N> {
    fn push(&mut self, n: N) -> usize {
        self.push(n);
        self.len() - 1
    }
    fn set(&mut self, i: usize, n: N) {
        self[i] = n;
    }
}

/// A slice of the final array that starts at node `base`, filled front to back.
struct Part<'a, N> {
    buf: &'a mut [N],
    len: usize,
    base: usize,
}

impl<N> Sink<N> for Part<'_, N> {
    fn push(&mut self, n: N) -> usize {
        self.buf[self.len] = n;
        self.len += 1;
        self.base + self.len - 1
    }
    fn set(&mut self, i: usize, n: N) {
        self.buf[i - self.base] = n;
    }
}

/// A wide subtree left for the parallel pass: it hangs from slot `slot` of node `parent`.
struct Task {
    parent: usize,
    slot: usize,
    at: At,
}

/// Wide subtrees over at most this many references are written in parallel, each into its own
/// array (a fixed size, so the layout does not depend on the thread count).
const PAR_EMIT: u32 = 32 * 1024;

/// Wide nodes for the binary tree `bn` over `n >= 1` primitives in slot order (`n - 1` inner
/// nodes, root first), whose box is `(lo, hi)`; `leaf_box` gives single-primitive slots' boxes.
///
/// The nodes above subtrees of [`PAR_EMIT`] references are written first, depth-first; then
/// the subtrees, in parallel, each depth-first into its own stretch of the final array, in
/// order (each subtree's node count comes from a dry walk first). Measured on the 1M-link
/// scenes: the sequential walk was ~5% of the build's CPU time, all of it on one core, plus a
/// `shrink_to_fit` copy. The subtrees used to be written into arrays of their own and then
/// copied, which held the nodes twice at the build's memory peak (~14 B per link at 8 / 4).
pub(crate) fn flatten<N: WideNode>(
    bn: &[BNode],
    n: usize,
    leaf_box: &LeafBox<'_>,
    lo: [f32; 3],
    hi: [f32; 3],
) -> Vec<N> {
    if n == 1 || bn[0].choice.is_leaf() {
        // A node needs at least one child: the whole input becomes one leaf under the root.
        let mut node = N::UNUSED;
        node.set_planes(0, &lo, &hi, leaf_code(0, n as u32));
        return vec![node];
    }
    let at = At {
        idx: 0,
        begin: 0,
        len: n as u32,
    };
    let tree = Tree { bn, leaf_box };
    let (mut top, mut tasks) = (Vec::<N>::new(), Vec::new());
    tree.emit(at, &mut top, PAR_EMIT, &mut tasks);
    let counts: Vec<usize> = tasks
        .par_iter()
        .map(|t| tree.count(t.at, N::W as u32))
        .collect();
    let total = top.len() + counts.iter().sum::<usize>();
    let mut out = vec![N::UNUSED; total];
    let (head, mut rest) = out.split_at_mut(top.len());
    head.copy_from_slice(&top);
    let mut parts = Vec::with_capacity(tasks.len());
    let mut offset = top.len();
    for (t, &c) in tasks.iter().zip(&counts) {
        head[t.parent].codes_mut()[t.slot] = offset as u32;
        let (d, r) = rest.split_at_mut(c);
        parts.push(Part {
            buf: d,
            len: 0,
            base: offset,
        });
        offset += c;
        rest = r;
    }
    parts.into_par_iter().zip(&tasks).for_each(|(mut p, t)| {
        tree.emit(t.at, &mut p, 0, &mut Vec::new());
        debug_assert_eq!(p.len, p.buf.len());
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scalar loop `min_plus` replaces.
    fn min_plus_scalar(l: &Costs, r: &Costs, w: usize) -> ([f32; MAX_W], [u32; MAX_W]) {
        let mut dist = [f32::INFINITY; MAX_W];
        let mut arg = [0u32; MAX_W];
        for k in 2..=w {
            for i in 1..k {
                let c = l[i - 1] + r[k - i - 1];
                if c < dist[k - 2] {
                    dist[k - 2] = c;
                    arg[k - 2] = i as u32;
                }
            }
        }
        (dist, arg)
    }

    #[test]
    fn combine_pair_equals_combine() {
        let vals = [
            0.0,
            0.25,
            1.0,
            3.5,
            1e-3,
            7.0,
            f32::INFINITY,
            f32::NAN,
            1e30,
        ];
        for &area in &vals[..6] {
            for &la in &vals {
                for &ra in &vals {
                    for max_leaf in [1, 2, 8] {
                        for (ct, w) in [(4.0, 4), (7.0, 8), (0.5, 8), (1e-3, 4)] {
                            let (l, r) = (leaf_costs(la, 1), leaf_costs(ra, 1));
                            let (d, c) = combine(area, 2, max_leaf, ct, w, &l, &r);
                            let (dp, cp) = combine_pair(area, max_leaf, ct, la, ra);
                            assert_eq!(c.0, cp.0, "{area} {la} {ra} {max_leaf} {ct} {w}");
                            for k in 0..MAX_W {
                                assert_eq!(d[k].to_bits(), dp[k].to_bits(), "{area} {la} {ra}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn min_plus_equals_the_scalar_loop() {
        // Nonincreasing tables as the build makes them, with ties (saturated tails, repeated
        // values), infinities and NaN.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let table = |next: &mut dyn FnMut() -> u64| {
            let mut t = [0f32; MAX_W];
            let mut v = (next() % 64) as f32 * 0.25;
            for e in t.iter_mut() {
                if !next().is_multiple_of(3) {
                    v -= (next() % 4) as f32 * 0.25;
                    v = v.max(0.0);
                }
                *e = v;
            }
            match next() % 16 {
                0 => t[0] = f32::INFINITY,
                1 => t[(next() % 8) as usize] = f32::NAN,
                _ => {}
            }
            t
        };
        for _ in 0..20_000 {
            let (l, r) = (table(&mut next), table(&mut next));
            for w in [4, 8] {
                let (d, a) = min_plus(&l, &r, w);
                let (ds, as_) = min_plus_scalar(&l, &r, w);
                for j in 0..w - 1 {
                    assert_eq!(
                        d[j].to_bits(),
                        ds[j].to_bits(),
                        "{l:?} {r:?} w {w} k {}",
                        j + 2
                    );
                    assert_eq!(a[j], as_[j], "{l:?} {r:?} w {w} k {}", j + 2);
                }
            }
        }
    }
}
