//! Grid-clustered top of the binary build, after HLBVH (Pantaleoni and Luebke 2010; Garanzha et
//! al. 2011): the references are grouped into the cells of a `2^b`-per-axis grid over the
//! centroid bounds (the clusters of equal `3b`-bit Morton prefix), the binned SAH splits the
//! clusters (a few ten thousand items) instead of all references at the top levels, and once a
//! range holds at most [`GROUP_REFS`] references its clusters' references are gathered into
//! their final stretch and `Builder::subtree` (the binned SAH over references) builds the rest.
//!
//! Passes over the 32-byte references: one to compute the cell keys, one to gather each
//! cluster's bounds, one to gather them into final order, against one binning and one
//! partition pass per binned level for the ~9 levels that the clusters replace at 1M links.
//! The tree's SAH cost (the collapse's model, `examples/build_bench`) is within 1.1% of the
//! plain build's on the 1M-link scenes (neuron 163.5 against 161.8, stream-var 627.6 against
//! 627.9).
//!
//! Determinism: the counting sort is stable, over a fixed number of chunks; the top splits are
//! sequential per range; so the tree is the same for every thread count, as below.
//!
//! Memory: the references in input order and the gathered ones are alive together (64 B per
//! primitive, plus 4 B of keys and 4 B of indices), then the input-order array is reused for
//! the binary nodes (same size, so no fresh pages are touched for them).

use crate::build::{sah_sweep, Binner, Box4, Builder, PrimRef, MAX_BINS, MAX_SAH_DEPTH};
use crate::collapse::{combine, BNode, Costs};
use glam::Vec4;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Ranges of at most this many references stop the clustered top: their clusters are gathered
/// and built by the reference-level SAH (64 KiB of references, in L2). Measured on the 1M-link
/// scenes (`examples/build_bench`, 2 threads, CPU-s per BVH build, 9 builds, busy machine):
/// 2048: 0.27 / 0.28 (neuron / stream-var), 4096: 0.27-0.29 / 0.28-0.31, 8192: 0.32 / 0.33,
/// 32768: 0.31-0.32 / 0.31; plain binned SAH 0.34-0.35 / 0.33.
pub(crate) const GROUP_REFS: usize = 2 * 1024;
/// The clustered top runs for at least this many references (below, the plain build).
pub(crate) const MIN_REFS: usize = 32 * 1024;
/// Most grid bits per axis (`2^18` cells: 1 MiB of counters per chunk of the counting sort).
const MAX_BITS: u32 = 6;
/// The grid aims at about this many references per cell: 32^3 cells at 1M (4 bits per axis
/// measured the same, 6 bits ~10% slower).
const CELL_REFS: usize = 16;
/// Chunks of the counting sort: fixed, so the order does not depend on the thread count.
const SORT_CHUNKS: usize = 8;
/// Cluster ranges above this split their halves in parallel.
const PAR_CLUSTERS: usize = 1024;

/// Grid bits per axis for `n` references: about [`CELL_REFS`] per cell if they filled the grid.
pub(crate) fn grid_bits(n: usize) -> u32 {
    let cells = (n / CELL_REFS).max(1);
    ((cells.ilog2() + 1) / 3).clamp(1, MAX_BITS)
}

/// A raw pointer that parallel tasks write through at disjoint positions.
struct SharedMut<T>(*mut T);
// SAFETY: only used for writes at positions that no two tasks share (see `counting_sort`).
unsafe impl<T> Sync for SharedMut<T> {}
impl<T> SharedMut<T> {
    fn get(&self) -> *mut T {
        self.0
    }
}

/// Stable counting sort (one radix digit) of the indices `0..keys.len()` by `keys` (each below
/// `cells`): returns `(idx, start)`, where key `c`'s indices, ascending, are
/// `idx[start[c]..start[c + 1]]`. Parallel over [`SORT_CHUNKS`] fixed chunks: a histogram
/// per chunk, then each chunk scatters from its own offsets.
pub(crate) fn counting_sort(keys: &[u32], cells: usize) -> (Vec<u32>, Vec<u32>) {
    let n = keys.len();
    assert!(n < u32::MAX as usize);
    let chunk = n.div_ceil(SORT_CHUNKS).max(1);
    let mut offs: Vec<Vec<u32>> = keys
        .par_chunks(chunk)
        .map(|c| {
            let mut h = vec![0u32; cells];
            for &k in c {
                h[k as usize] += 1;
            }
            h
        })
        .collect();
    let mut start = vec![0u32; cells + 1];
    let mut run = 0u32;
    for (c, s) in start.iter_mut().enumerate().take(cells) {
        *s = run;
        for h in offs.iter_mut() {
            let v = h[c];
            h[c] = run;
            run += v;
        }
    }
    start[cells] = run;
    let mut idx: Vec<u32> = Vec::with_capacity(n);
    let out = SharedMut(idx.as_mut_ptr());
    keys.par_chunks(chunk)
        .zip(offs.par_iter_mut())
        .enumerate()
        .for_each(|(p, (c, off))| {
            let out = out.get();
            for (j, &k) in c.iter().enumerate() {
                let pos = off[k as usize] as usize;
                off[k as usize] += 1;
                // SAFETY: the offsets of different chunks and keys are disjoint stretches of
                // `0..n` (prefix sums of the histograms), each position written once.
                unsafe { out.add(pos).write((p * chunk + j) as u32) };
            }
        });
    // SAFETY: all `n` positions were written above (the histograms count every key).
    unsafe { idx.set_len(n) };
    (idx, start)
}

/// The references of one grid cell: their box, their doubled-centroid box, and where their
/// indices are in the sorted index array.
#[derive(Clone, Copy)]
pub(crate) struct Cluster {
    bounds: Box4,
    cent: Box4,
    start: u32,
    count: u32,
}

impl Cluster {
    /// The point a cluster bins at: the middle of its doubled centroids.
    #[inline]
    fn rep(&self) -> Vec4 {
        (self.cent.lo + self.cent.hi) * 0.5
    }
}

/// The top of the tree over the clusters: a split, or a group of clusters built by the
/// reference-level SAH.
enum Top {
    Split {
        refs: usize,
        left: Box<Top>,
        right: Box<Top>,
    },
    Group {
        first: usize,
        len: usize,
        refs: usize,
        depth: u32,
    },
}

impl Top {
    fn refs(&self) -> usize {
        match self {
            Top::Split { refs, .. } | Top::Group { refs, .. } => *refs,
        }
    }
    /// The groups in order, as `(first cluster, clusters, references)`.
    fn groups(&self, out: &mut Vec<(usize, usize, usize)>) {
        match self {
            Top::Split { left, right, .. } => {
                left.groups(out);
                right.groups(out);
            }
            Top::Group {
                first, len, refs, ..
            } => out.push((*first, *len, *refs)),
        }
    }
}

impl Builder {
    /// Splits the clusters `cl` (the range starting at cluster `first`) by binned SAH until a
    /// range has at most [`GROUP_REFS`] references or one cluster; `cl` ends in the order of
    /// the groups.
    fn split_clusters(&self, cl: &mut [Cluster], first: usize, refs: usize, depth: u32) -> Top {
        if cl.len() == 1 || refs <= GROUP_REFS || depth >= MAX_SAH_DEPTH {
            return Top::Group {
                first,
                len: cl.len(),
                refs,
                depth,
            };
        }
        let mid = self.cluster_split(cl);
        let (l, r) = cl.split_at_mut(mid);
        let nl: usize = l.iter().map(|c| c.count as usize).sum();
        let (a, b) = if l.len() + r.len() > PAR_CLUSTERS {
            rayon::join(
                || self.split_clusters(l, first, nl, depth + 1),
                || self.split_clusters(r, first + mid, refs - nl, depth + 1),
            )
        } else {
            (
                self.split_clusters(l, first, nl, depth + 1),
                self.split_clusters(r, first + mid, refs - nl, depth + 1),
            )
        };
        Top::Split {
            refs,
            left: Box::new(a),
            right: Box::new(b),
        }
    }

    /// Partitions `cl` (at least two clusters) by the binned SAH over the clusters' points,
    /// each weighted by its reference count (or at the median point along the widest axis when
    /// no cut separates them); returns the left count, in `1..cl.len()`.
    fn cluster_split(&self, cl: &mut [Cluster]) -> usize {
        let mut rb = Box4::EMPTY;
        for c in cl.iter() {
            rb.grow_point(c.rep());
        }
        let nb = self.bins.min(cl.len().max(4)).min(MAX_BINS);
        let binner = Binner::new(&rb, nb);
        let mut bb = [[Box4::EMPTY; MAX_BINS]; 3];
        let mut bn = [[0u64; MAX_BINS]; 3];
        for c in cl.iter() {
            let k = binner.cells(c.rep());
            for a in 0..3 {
                bb[a][k[a]] = bb[a][k[a]].union(&c.bounds);
                bn[a][k[a]] += c.count as u64;
            }
        }
        let best = sah_sweep(&bb, &bn, nb, &binner);
        if best.0.is_finite() {
            let (axis, bin) = (best.1, best.2);
            let mut i = 0;
            for j in 0..cl.len() {
                if binner.cells(cl[j].rep())[axis] < bin {
                    cl.swap(i, j);
                    i += 1;
                }
            }
            debug_assert!(i > 0 && i < cl.len());
            return i;
        }
        let ext = rb.hi - rb.lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = cl.len() / 2;
        cl.select_nth_unstable_by(mid, |a, b| a.rep()[axis].total_cmp(&b.rep()[axis]));
        mid
    }

    /// Builds the binary nodes of the top `t` over the references `refs` (already gathered in
    /// group order) into `out` (`refs.len() - 1` entries, the layout of `Builder::subtree`) and
    /// returns the cost table and the box.
    fn build_top(
        &self,
        t: &Top,
        cl: &[Cluster],
        refs: &mut [PrimRef],
        out: &mut [MaybeUninit<BNode>],
    ) -> (Costs, Box4) {
        match t {
            Top::Group {
                first, len, depth, ..
            } => {
                let (mut b, mut c) = (Box4::EMPTY, Box4::EMPTY);
                for k in &cl[*first..first + len] {
                    b = b.union(&k.bounds);
                    c = c.union(&k.cent);
                }
                (self.subtree(refs, out, b, c, *depth), b)
            }
            Top::Split {
                refs: n,
                left,
                right,
            } => {
                let nl = left.refs();
                let (lrefs, rrefs) = refs.split_at_mut(nl);
                let (me, rest) = out.split_first_mut().expect("n >= 2");
                let (lout, rout) = rest.split_at_mut(nl - 1);
                let ((dl, bl), (dr, br)) = rayon::join(
                    || self.build_top(left, cl, lrefs, lout),
                    || self.build_top(right, cl, rrefs, rout),
                );
                let b = bl.union(&br);
                let (d, choice) = combine(
                    b.half_area(),
                    *n,
                    self.max_leaf,
                    self.ct,
                    self.width,
                    &dl,
                    &dr,
                );
                me.write(BNode {
                    lo: b.lo.truncate().to_array(),
                    hi: b.hi.truncate().to_array(),
                    left_len: nl as u32,
                    choice,
                });
                (d, b)
            }
        }
    }
}

/// The binary tree over `src` (`n >= MIN_REFS` references in input order, doubled-centroid
/// bounds `cent`) with a clustered top; returns the references in slot order and, in a buffer
/// of `src`'s size that holds them, the `n - 1` binary nodes (`Builder::subtree`'s layout).
pub(crate) fn build_clustered(
    b: &Builder,
    src: Vec<PrimRef>,
    cent: &Box4,
) -> (Vec<PrimRef>, Vec<PrimRef>) {
    let n = src.len();
    let bits = grid_bits(n);
    let g = 1usize << bits;
    let grid = Binner::new(cent, g);
    let keys: Vec<u32> = src
        .par_iter()
        .map(|r| {
            let k = grid.bins(r);
            (k[0] | (k[1] << bits) | (k[2] << (2 * bits))) as u32
        })
        .collect();
    let (idx, start) = counting_sort(&keys, g * g * g);
    drop(keys);
    let mut cl: Vec<Cluster> = start
        .windows(2)
        .filter(|w| w[1] > w[0])
        .map(|w| Cluster {
            bounds: Box4::EMPTY,
            cent: Box4::EMPTY,
            start: w[0],
            count: w[1] - w[0],
        })
        .collect();
    drop(start);
    cl.par_iter_mut().for_each(|c| {
        for &i in &idx[c.start as usize..(c.start + c.count) as usize] {
            let r = &src[i as usize];
            c.bounds.grow_box(r);
            c.cent.grow_point(r.c2());
        }
    });
    let top = b.split_clusters(&mut cl, 0, n, 0);
    // Gather every group's references into its stretch of the final array.
    let mut groups = Vec::new();
    top.groups(&mut groups);
    let mut refs: Vec<MaybeUninit<PrimRef>> = Vec::with_capacity(n);
    // SAFETY: `MaybeUninit` needs no initialisation; every entry is written below.
    unsafe { refs.set_len(n) };
    let mut parts = Vec::with_capacity(groups.len());
    let mut rest = &mut refs[..];
    for &(first, len, m) in &groups {
        let (d, r) = rest.split_at_mut(m);
        parts.push((first, len, d));
        rest = r;
    }
    debug_assert!(rest.is_empty());
    parts.into_par_iter().for_each(|(first, len, d)| {
        let mut k = 0;
        for c in &cl[first..first + len] {
            for &i in &idx[c.start as usize..(c.start + c.count) as usize] {
                d[k].write(src[i as usize]);
                k += 1;
            }
        }
        debug_assert_eq!(k, d.len());
    });
    drop(idx);
    // SAFETY: every entry was written by the gather (the groups' reference counts sum to `n`
    // and each group writes exactly its own count); `MaybeUninit<T>` has `T`'s layout.
    let mut refs: Vec<PrimRef> = unsafe {
        let mut refs = std::mem::ManuallyDrop::new(refs);
        Vec::from_raw_parts(refs.as_mut_ptr() as *mut PrimRef, n, refs.capacity())
    };
    // The input-order references are dead: their buffer holds the binary nodes.
    let mut buf = src;
    const _: () = assert!(std::mem::size_of::<BNode>() <= std::mem::size_of::<PrimRef>());
    const _: () = assert!(std::mem::align_of::<BNode>() <= std::mem::align_of::<PrimRef>());
    // SAFETY: `buf` holds `n` references of at least a `BNode`'s size and alignment, so its
    // first `n - 1` slots of `BNode` size lie inside it; `MaybeUninit` asks for no valid
    // contents; `buf` outlives the slice (the caller keeps it until the flatten is done).
    let out: &mut [MaybeUninit<BNode>] = unsafe {
        std::slice::from_raw_parts_mut(buf.as_mut_ptr() as *mut MaybeUninit<BNode>, n - 1)
    };
    b.build_top(&top, &cl, &mut refs, out);
    (refs, buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counting_sort_equals_sort_unstable() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for (n, cells) in [
            (0, 1),
            (1, 1),
            (7, 3),
            (1000, 1),
            (1000, 64),
            (100_003, 4096),
            (50_000, 262_144),
        ] {
            let keys: Vec<u32> = (0..n).map(|_| (next() % cells as u64) as u32).collect();
            let (idx, start) = counting_sort(&keys, cells);
            let mut want: Vec<(u32, u32)> = (0..n as u32).map(|i| (keys[i as usize], i)).collect();
            want.sort_unstable();
            let got: Vec<u32> = want.iter().map(|p| p.1).collect();
            assert_eq!(idx, got, "n {n} cells {cells}");
            assert_eq!(start.len(), cells + 1);
            for c in 0..cells {
                let s = &idx[start[c] as usize..start[c + 1] as usize];
                assert!(s.iter().all(|&i| keys[i as usize] as usize == c));
            }
            assert_eq!(start[cells] as usize, n);
        }
    }

    #[test]
    fn grid_bits_grow_with_n() {
        assert_eq!(grid_bits(1), 1);
        assert_eq!(grid_bits(1 << 20), 5);
        assert_eq!(grid_bits(50_000_000), MAX_BITS);
    }
}
