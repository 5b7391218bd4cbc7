//! Parallel binned-SAH build of a binary tree down to single primitives, collapsed into
//! 4- or 8-wide nodes by `collapse.rs`.
//!
//! Each range of primitive references is split in two: binned SAH over 16 bins per axis on the
//! centroid bounds, a median split for degenerate centroids or past [`MAX_SAH_DEPTH`], and for
//! ranges of at most [`SMALL`] references an exact SAH sweep along the widest centroid axis.
//! The binary SAH has no leaf decision: the collapse chooses leaves and wide nodes together, by
//! the cost `C_t A` per wide node and `A N` per leaf (see `collapse.rs`). Its cost table is
//! computed as the recursion returns, so the build needs one pass over the tree.
//!
//! Only inner binary nodes are stored (`n - 1` for `n` references), laid out by range: a
//! subtree over `m` references owns exactly `m - 1` consecutive entries, root first, so parallel
//! subtrees write disjoint slices and the layout needs no offsets.
//!
//! Determinism: binning reduces with `min`/`max` and integer adds, which are exact and
//! associative, so any chunking gives the same bins; partitions are sequential; the tree layout
//! is fixed by the ranges. The tree is identical for every thread count (tested).
//!
//! Depth: after [`MAX_SAH_DEPTH`] binary splits a range switches to median splits, which halve it,
//! so the binary depth is at most `MAX_SAH_DEPTH + 28` (2^28 primitives at most), and so is the
//! 4- or 8-wide depth (each wide node spans at least one binary split). Recursion and the traversal
//! stack are bounded by this.
//!
//! Measured (build-only CPU-s on the 1M-link streamvar scene, `examples/build_bench.rs`, 2 busy
//! cores): greedy top-down BVH4 fill (before) 0.45-0.50; binary tree + collapse, all ranges binned
//! 0.57; partition predicate on one axis 0.42; exact sort-and-sweep for ranges <= 16 (instead of
//! binning) 0.38 (8: 0.42, 32: 0.39); sorting (key, index) pairs and recursing on the sorted
//! order without recomputing bounds 0.35; partition without gathering bounds (the sides' boxes
//! come from the bins, their doubled boxes stand in for centroid bounds), one partition closure
//! per axis, one set of bins for ranges of at most 128: 0.29-0.31, 0.160 s wall on 2 threads
//! (was 0.193; neuron 0.203 -> 0.167), same Mrays_cpu in the product bench within noise.
//! Tried, no measurable change: 8 or 12 bins instead of 16 (per-reference work dominates, not
//! the sweeps); two interleaved bin sets against store-forwarding stalls; a branch-free block
//! partition (BlockQuicksort) instead of the Hoare loop (streamline input is ordered, so the
//! Hoare branches predict well). The block partition and the interleaved bins are kept: they are
//! no slower here and protect shuffled input.

use crate::collapse::{combine, combine_pair, flatten, leaf_costs, BNode, Costs};
use crate::node::{Node4, WideNode, MAX_LEAF};
use crate::BuildOptions;
use crate::Nodes;
use glam::Vec4;
use gtubes_math::Aabb;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Binary depth after which splits are median splits (bounds the tree depth on adversarial input).
pub(crate) const MAX_SAH_DEPTH: u32 = 48;
/// Bound on the wide (4 or 8) tree depth that follows from [`MAX_SAH_DEPTH`].
pub(crate) const MAX_DEPTH: u32 = MAX_SAH_DEPTH + 28 + 1;
/// An 8-wide node visit costs this many 4-wide ones in the collapse's SAH
/// ([`crate::BuildOptions::traversal_cost`] is per 4-wide visit). Measured on the 1M-link scenes
/// with the 8-wide AVX2 traversal (C_t of the 8-wide node, Mrays_cpu neuron / streamvar, B/link;
/// single runs, ~2% noise): 4: 9.3 / 5.7, 43 B (over budget); 5: 9.8 / 5.7, 39 / 38 B;
/// 6: 9.4-9.6 / 5.7, 36 / 35 B; 7: 9.7 / 5.7, 34 / 32 B; 8: 9.8 / 5.5-5.6, 32 / 30 B;
/// 10: 9.7 / 5.4; 12: 9.5 / 5.3, 31 / 29 B. 7 (= 1.75 x 4) keeps the speed at 6 B/link under
/// the 40 B budget.
pub(crate) const WIDE8_COST_SCALE: f32 = 1.75;
/// Most bins per axis.
pub(crate) const MAX_BINS: usize = 32;
/// Ranges above this many references bin in parallel chunks of this size.
const PAR_BIN_CHUNK: usize = 32 * 1024;
/// Nodes above this many references build their children in parallel.
const PAR_NODE: usize = 8 * 1024;

/// Tag ORed into the index bits stored in `lo.w`: it makes them a normal float, so the
/// arithmetic that centroids do on the unused lane never meets a denormal (microcode assists
/// cost ~100 cycles on Intel). Indices are below 2^28, so the exponent never becomes all-ones.
const IDX_TAG: u32 = 0x4000_0000;

/// A primitive reference: its box as two SSE vectors, the original index hidden in `lo.w`.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct PrimRef {
    pub(crate) lo: Vec4,
    pub(crate) hi: Vec4,
}

const _: () = assert!(std::mem::size_of::<PrimRef>() == 32);

impl PrimRef {
    fn new(b: &Aabb, idx: u32) -> Self {
        // Every kind of empty box (inverted, NaN) becomes the canonical one: its centroid is NaN,
        // which bins to 0 on every axis and never grows centroid bounds (see `vmin`).
        let b = if b.is_empty() { Aabb::EMPTY } else { *b };
        PrimRef {
            lo: Vec4::new(b.min.x, b.min.y, b.min.z, f32::from_bits(idx | IDX_TAG)),
            hi: Vec4::new(b.max.x, b.max.y, b.max.z, 0.0),
        }
    }
    /// Box corners `(min, max)`.
    pub(crate) fn corners(&self) -> ([f32; 3], [f32; 3]) {
        (self.lo.truncate().to_array(), self.hi.truncate().to_array())
    }
    pub(crate) fn index(&self) -> u32 {
        self.lo.w.to_bits() & !IDX_TAG
    }
    /// Twice the centroid (the factor cancels in binning).
    #[inline(always)]
    pub(crate) fn c2(&self) -> Vec4 {
        self.lo + self.hi
    }
}

/// A box (and centroid box) as `Vec4`s; lane w is ignored.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Box4 {
    pub(crate) lo: Vec4,
    pub(crate) hi: Vec4,
}

impl Box4 {
    pub(crate) const EMPTY: Box4 = Box4 {
        lo: Vec4::splat(f32::INFINITY),
        hi: Vec4::splat(f32::NEG_INFINITY),
    };
    #[inline(always)]
    pub(crate) fn grow_box(&mut self, r: &PrimRef) {
        self.lo = self.lo.min(r.lo);
        self.hi = self.hi.max(r.hi);
    }
    /// The box of one reference.
    #[inline(always)]
    pub(crate) fn of(r: &PrimRef) -> Box4 {
        Box4 { lo: r.lo, hi: r.hi }
    }
    /// Grows by point `p`, skipping NaN lanes: `_mm_min_ps(p, acc)` returns `acc` when `p` is NaN.
    #[inline(always)]
    pub(crate) fn grow_point(&mut self, p: Vec4) {
        self.lo = vmin(p, self.lo);
        self.hi = vmax(p, self.hi);
    }
    pub(crate) fn union(&self, o: &Box4) -> Box4 {
        Box4 {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }
    /// The box scaled by 2: it holds the doubled centroids of everything inside. The children
    /// of a binned split bin over this instead of their exact centroid bounds (see `partition`).
    fn doubled(&self) -> Box4 {
        Box4 {
            lo: self.lo * 2.0,
            hi: self.hi * 2.0,
        }
    }
    pub(crate) fn half_area(&self) -> f32 {
        let e = self.hi - self.lo;
        if !(e.x >= 0.0 && e.y >= 0.0 && e.z >= 0.0) {
            return 0.0;
        }
        e.x * e.y + e.y * e.z + e.z * e.x
    }
    fn aabb(&self) -> Aabb {
        Aabb::new(self.lo.truncate(), self.hi.truncate())
    }
}

/// `min` that returns `b` when `a` is NaN, on every target (SSE `minps` semantics).
#[inline(always)]
fn vmin(a: Vec4, b: Vec4) -> Vec4 {
    Vec4::select(a.cmplt(b), a, b)
}
#[inline(always)]
fn vmax(a: Vec4, b: Vec4) -> Vec4 {
    Vec4::select(a.cmpgt(b), a, b)
}

/// How a range will be split.
#[derive(Clone, Copy, Debug)]
enum Split {
    /// References whose bin on `axis` is below `bin` go left; the sides' boxes, from the bins.
    Sah {
        axis: usize,
        bin: usize,
        left: Box4,
        right: Box4,
    },
    /// Object median along `axis` (degenerate centroids or past [`MAX_SAH_DEPTH`]).
    Median { axis: usize },
}

#[derive(Clone, Copy)]
pub(crate) struct Binner {
    origin: Vec4,
    scale: Vec4,
    n: usize,
}

impl Binner {
    pub(crate) fn new(cent: &Box4, n: usize) -> Self {
        let ext = cent.hi - cent.lo;
        let s = |e: f32| {
            if e > 0.0 && e.is_finite() {
                n as f32 * (1.0 - 1e-6) / e
            } else {
                0.0
            }
        };
        Binner {
            origin: cent.lo,
            scale: Vec4::new(s(ext.x), s(ext.y), s(ext.z), 0.0),
            n,
        }
    }
    /// The scale of axis `a` (0 when the centroids do not spread along it).
    pub(crate) fn scale_of(&self, a: usize) -> f32 {
        self.scale[a]
    }
    /// Bins of `r` on the three axes. NaN (empty box) and out-of-range values clamp into range.
    #[inline(always)]
    pub(crate) fn bins(&self, r: &PrimRef) -> [usize; 3] {
        self.cells(r.c2())
    }
    /// Bins of the (doubled-centroid) point `p` on the three axes.
    #[inline(always)]
    pub(crate) fn cells(&self, p: Vec4) -> [usize; 3] {
        let f = (p - self.origin) * self.scale;
        // Clamp in float first (NaN becomes 0 through `vmax`), then truncate: the float-to-int
        // conversion then needs no saturation checks.
        let f = vmin(vmax(f, Vec4::ZERO), Vec4::splat((self.n - 1) as f32));
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            let mut k = [0i32; 4];
            // SAFETY: SSE2 is baseline on x86-64; the store is to a local 16-byte array.
            unsafe { _mm_storeu_si128(k.as_mut_ptr() as *mut __m128i, _mm_cvttps_epi32(f.into())) };
            [k[0] as usize, k[1] as usize, k[2] as usize]
        }
        #[cfg(not(target_arch = "x86_64"))]
        [f.x as usize, f.y as usize, f.z as usize]
    }
}

/// The binned SAH sweep over `nb` bins per axis (boxes `b`, reference counts `n`; axes of
/// zero extent in `binner` skipped): right-to-left areas and counts, then left-to-right costs
/// `area(left) · n(left) + area(right) · n(right)`; returns the least `(cost, axis, bin)`,
/// cutting before `bin`, or an infinite cost when no cut has references on both sides. For
/// the reference bins of [`Builder`] (`u32` counts) and the cluster bins of the clustered top
/// (`u64` counts: one cluster may hold many references).
#[inline]
pub(crate) fn sah_sweep<const N: usize, C: Copy + Into<u64>>(
    b: &[[Box4; N]; 3],
    n: &[[C; N]; 3],
    nb: usize,
    binner: &Binner,
) -> (f32, usize, usize) {
    let mut best = (f32::INFINITY, 0, 0);
    for a in 0..3 {
        if binner.scale_of(a) == 0.0 {
            continue;
        }
        let mut r_area = [0f32; N];
        let mut r_n = [0u64; N];
        let (mut acc, mut cnt) = (Box4::EMPTY, 0u64);
        for k in (1..nb).rev() {
            acc = acc.union(&b[a][k]);
            cnt += n[a][k].into();
            r_area[k] = acc.half_area();
            r_n[k] = cnt;
        }
        let (mut acc, mut cnt) = (Box4::EMPTY, 0u64);
        for k in 1..nb {
            acc = acc.union(&b[a][k - 1]);
            cnt += n[a][k - 1].into();
            if cnt == 0 || r_n[k] == 0 {
                continue;
            }
            let cost = acc.half_area() * cnt as f32 + r_area[k] * r_n[k] as f32;
            if cost < best.0 {
                best = (cost, a, k);
            }
        }
    }
    best
}

/// Bins of all three axes, `N` per axis (16 or [`MAX_BINS`]: clearing 32 bins where 16 are
/// used was ~4% of the build).
#[derive(Clone, Copy)]
struct Bins<const N: usize> {
    b: [[Box4; N]; 3],
    n: [[u32; N]; 3],
}

impl<const N: usize> Bins<N> {
    fn empty() -> Self {
        Bins {
            b: [[Box4::EMPTY; N]; 3],
            n: [[0; N]; 3],
        }
    }
    /// Adds `refs`. Even and odd references go to two sets of bins, merged at the end:
    /// consecutive references of a streamline fall into the same bins, and one set makes each
    /// update wait for the previous one's store. Measured: within noise on the 1M scenes (kept
    /// for inputs less coherent than those).
    fn fill(&mut self, refs: &[PrimRef], bin: &Binner) {
        if refs.len() <= 128 {
            // Clearing a second set costs more than the stalls it saves on a short range.
            for r in refs {
                let k = bin.bins(r);
                for (a, &ka) in k.iter().enumerate() {
                    self.b[a][ka].grow_box(r);
                    self.n[a][ka] += 1;
                }
            }
            return;
        }
        let mut odd = Self::empty();
        let mut pairs = refs.chunks_exact(2);
        for p in &mut pairs {
            let (k0, k1) = (bin.bins(&p[0]), bin.bins(&p[1]));
            for a in 0..3 {
                self.b[a][k0[a]].grow_box(&p[0]);
                self.n[a][k0[a]] += 1;
                odd.b[a][k1[a]].grow_box(&p[1]);
                odd.n[a][k1[a]] += 1;
            }
        }
        for r in pairs.remainder() {
            let k = bin.bins(r);
            for (a, &ka) in k.iter().enumerate() {
                self.b[a][ka].grow_box(r);
                self.n[a][ka] += 1;
            }
        }
        self.add(&odd, bin.n);
    }
    /// Merges the first `nb` bins of `o` into `self`.
    fn add(&mut self, o: &Self, nb: usize) {
        for a in 0..3 {
            for k in 0..nb {
                self.b[a][k] = self.b[a][k].union(&o.b[a][k]);
                self.n[a][k] += o.n[a][k];
            }
        }
    }
    fn merge(mut self, o: Self) -> Self {
        for a in 0..3 {
            for k in 0..N {
                self.b[a][k] = self.b[a][k].union(&o.b[a][k]);
                self.n[a][k] += o.n[a][k];
            }
        }
        self
    }
}

pub(crate) struct Builder {
    pub(crate) bins: usize,
    pub(crate) max_leaf: usize,
    pub(crate) ct: f32,
    /// Slots per wide node the collapse fills (4 or 8).
    pub(crate) width: usize,
}

impl Builder {
    /// Bins for a range of `n` references: more bins than references only add sweep work.
    fn nbins(&self, n: usize) -> usize {
        self.bins.min(n.max(4))
    }

    /// The binary split of `refs` (`n >= 2`), whose bounds and doubled-centroid bounds are given.
    fn decide(&self, refs: &[PrimRef], cent: &Box4, depth: u32) -> Split {
        let n = refs.len();
        let ext = cent.hi - cent.lo;
        let widest = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        if depth >= MAX_SAH_DEPTH {
            return Split::Median { axis: widest };
        }
        let binner = Binner::new(cent, self.nbins(n));
        let best = if binner.n <= 16 {
            Self::binned::<16>(refs, &binner)
        } else {
            Self::binned::<MAX_BINS>(refs, &binner)
        };
        match best {
            Some((axis, bin, left, right)) => Split::Sah {
                axis,
                bin,
                left,
                right,
            },
            None => Split::Median { axis: widest },
        }
    }

    /// The best binned SAH cut `(axis, bin, left box, right box)`, if any cut has references on
    /// both sides.
    fn binned<const N: usize>(
        refs: &[PrimRef],
        binner: &Binner,
    ) -> Option<(usize, usize, Box4, Box4)> {
        let n = refs.len();
        let bins = if n > 2 * PAR_BIN_CHUNK {
            refs.par_chunks(PAR_BIN_CHUNK)
                .map(|c| {
                    let mut b = Bins::<N>::empty();
                    b.fill(c, binner);
                    b
                })
                .reduce(Bins::empty, Bins::merge)
        } else {
            let mut b = Bins::<N>::empty();
            b.fill(refs, binner);
            b
        };
        let nb = binner.n;
        let best = sah_sweep(&bins.b, &bins.n, nb, binner);
        if best.0.is_finite() {
            let (axis, bin) = (best.1, best.2);
            let side = |r: std::ops::Range<usize>| {
                r.fold(Box4::EMPTY, |acc, k| acc.union(&bins.b[axis][k]))
            };
            Some((axis, bin, side(0..bin), side(bin..nb)))
        } else {
            None
        }
    }

    /// Partitions `refs` by `split`; returns the left count and both halves' bounds.
    fn partition(&self, refs: &mut [PrimRef], split: Split, cent: &Box4) -> (usize, Halves) {
        match split {
            Split::Sah {
                axis,
                bin,
                left,
                right,
            } => {
                // `bins(p)[axis] < bin`, on one axis only: the bin index is the clamped and
                // truncated `f`, so for an integer `bin >= 1` it is below `bin` exactly when
                // `f < bin`, or `f` is NaN (an empty box, bin 0).
                let binner = Binner::new(cent, self.nbins(refs.len()));
                let (o, sc, b) = (binner.origin[axis], binner.scale[axis], bin as f32);
                let goes_left = |c: f32| {
                    let f = (c - o) * sc;
                    f < b || f.is_nan()
                };
                // One closure per axis: a variable lane index costs a branch per reference.
                let mid = match axis {
                    0 => split_by(refs, |p| goes_left(p.lo.x + p.hi.x)),
                    1 => split_by(refs, |p| goes_left(p.lo.y + p.hi.y)),
                    _ => split_by(refs, |p| goes_left(p.lo.z + p.hi.z)),
                };
                (mid, [(left, left.doubled()), (right, right.doubled())])
            }
            Split::Median { axis } => {
                let mid = refs.len() / 2;
                refs.select_nth_unstable_by(mid, |a, b| a.c2()[axis].total_cmp(&b.c2()[axis]));
                let (l, h) = refs.split_at(mid);
                (mid, [bounds_of(l), bounds_of(h)])
            }
        }
    }

    /// [`Builder::subtree`] for a small range already sorted along one axis: the exact SAH cut
    /// among its `n - 1` positions, recursively, in that same order. The cut's prefix and suffix
    /// boxes are the children's bounds, so no pass recomputes them.
    fn small_subtree(
        &self,
        refs: &[PrimRef],
        out: &mut [MaybeUninit<BNode>],
        bounds: Box4,
    ) -> Costs {
        let n = refs.len();
        let area = bounds.half_area();
        if n == 1 {
            return leaf_costs(area, 1);
        }
        if n == 2 {
            // Two single references (~40% of the binary nodes): no sweep, no recursion, and
            // the cost table in closed form.
            let (la, ra) = (
                Box4::of(&refs[0]).half_area(),
                Box4::of(&refs[1]).half_area(),
            );
            let (d, choice) = combine_pair(area, self.max_leaf, self.ct, la, ra);
            out[0].write(BNode {
                lo: bounds.lo.truncate().to_array(),
                hi: bounds.hi.truncate().to_array(),
                left_len: 1,
                choice,
            });
            return d;
        }
        let mut suffix = [Box4::EMPTY; SMALL];
        let mut acc = Box4::EMPTY;
        for k in (1..n).rev() {
            acc.grow_box(&refs[k]);
            suffix[k] = acc;
        }
        let (mut best, mut mid, mut left) = (f32::INFINITY, 1, Box4::EMPTY);
        let mut acc = Box4::EMPTY;
        for k in 1..n {
            acc.grow_box(&refs[k - 1]);
            let c = acc.half_area() * k as f32 + suffix[k].half_area() * (n - k) as f32;
            if c < best {
                (best, mid, left) = (c, k, acc);
            }
        }
        let (me, rest) = out.split_first_mut().expect("n >= 2");
        let (lout, rout) = rest.split_at_mut(mid - 1);
        let dl = self.small_subtree(&refs[..mid], lout, left);
        let dr = self.small_subtree(&refs[mid..], rout, suffix[mid]);
        let (d, choice) = combine(area, n, self.max_leaf, self.ct, self.width, &dl, &dr);
        me.write(BNode {
            lo: bounds.lo.truncate().to_array(),
            hi: bounds.hi.truncate().to_array(),
            left_len: mid as u32,
            choice,
        });
        d
    }

    /// Builds the binary subtree over `refs` (`n >= 1` references, first slot `base`) into `out`
    /// and returns its collapse cost table. Only inner binary nodes are stored, `n - 1` of them:
    /// the root first, the left subtree's `left_len - 1` next, then the right subtree's. A single
    /// reference is a binary leaf whose box is its own.
    pub(crate) fn subtree(
        &self,
        refs: &mut [PrimRef],
        out: &mut [MaybeUninit<BNode>],
        bounds: Box4,
        cent: Box4,
        depth: u32,
    ) -> Costs {
        let n = refs.len();
        debug_assert_eq!(out.len(), n - 1);
        let area = bounds.half_area();
        if n == 1 {
            return leaf_costs(area, 1);
        }
        if n <= SMALL {
            sort_small(refs, &cent);
            return self.small_subtree(refs, out, bounds);
        }
        let split = self.decide(refs, &cent, depth);
        let (mid, [(lb, lc), (rb, rc)]) = self.partition(refs, split, &cent);
        let (lrefs, rrefs) = refs.split_at_mut(mid);
        let (me, rest) = out.split_first_mut().expect("n >= 2");
        let (lout, rout) = rest.split_at_mut(mid - 1);
        let (dl, dr) = if n > PAR_NODE {
            rayon::join(
                || self.subtree(lrefs, lout, lb, lc, depth + 1),
                || self.subtree(rrefs, rout, rb, rc, depth + 1),
            )
        } else {
            (
                self.subtree(lrefs, lout, lb, lc, depth + 1),
                self.subtree(rrefs, rout, rb, rc, depth + 1),
            )
        };
        let (lo, hi) = (
            bounds.lo.truncate().to_array(),
            bounds.hi.truncate().to_array(),
        );
        let (d, choice) = combine(area, n, self.max_leaf, self.ct, self.width, &dl, &dr);
        me.write(BNode {
            lo,
            hi,
            left_len: mid as u32,
            choice,
        });
        d
    }
}

/// Ranges of at most this many references split exactly along their widest centroid axis
/// (sort, then sweep all `n - 1` cuts) instead of binning three axes: below ~8 references the
/// fixed cost of clearing and sweeping bins outweighs the references' own work.
const SMALL: usize = 16;

/// Sorts a small range (`n <= SMALL`) by doubled centroid on its widest centroid axis. Empty
/// boxes (NaN centroids) go last.
fn sort_small(refs: &mut [PrimRef], cent: &Box4) {
    let n = refs.len();
    let ext = cent.hi - cent.lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    // Insertion sort of (key, index) pairs, then one gather: cheaper than sorting the 32-byte
    // references themselves (measured: `sort_unstable_by` on the references was 8% of the build).
    let mut keys = [(0f32, 0u8); SMALL];
    for (k, r) in refs.iter().enumerate() {
        let c = r.lo[axis] + r.hi[axis];
        let c = if c.is_nan() { f32::INFINITY } else { c };
        let mut j = k;
        while j > 0 && keys[j - 1].0 > c {
            keys[j] = keys[j - 1];
            j -= 1;
        }
        keys[j] = (c, k as u8);
    }
    let mut tmp = [refs[0]; SMALL];
    tmp[..n].copy_from_slice(refs);
    for (r, &(_, k)) in refs.iter_mut().zip(&keys[..n]) {
        *r = tmp[k as usize];
    }
}

/// Bounds and doubled-centroid bounds of `refs`.
pub(crate) fn bounds_of(refs: &[PrimRef]) -> (Box4, Box4) {
    let (mut b, mut c) = (Box4::EMPTY, Box4::EMPTY);
    for r in refs {
        b.grow_box(r);
        c.grow_point(r.c2());
    }
    (b, c)
}

/// Ranges above this many references partition in parallel ([`par_partition`]).
const PAR_PARTITION: usize = 256 * 1024;
/// Chunk size of [`par_partition`] (fixed, so the result does not depend on the thread count).
const PAR_PARTITION_CHUNK: usize = 64 * 1024;

/// Partition by `left`, in parallel for large ranges; returns the left count.
fn split_by(s: &mut [PrimRef], left: impl Fn(&PrimRef) -> bool + Sync) -> usize {
    if s.len() > PAR_PARTITION {
        par_partition(s, left)
    } else {
        partition(s, left)
    }
}

/// Parallel in-place partition: every chunk of [`PAR_PARTITION_CHUNK`] references is
/// partitioned on its own, then the right-going references that lie before the global split
/// point are swapped, in order, with the left-going ones after it. At the top of a streamline
/// scene whole chunks tend to go one way, so few references move in the second step.
fn par_partition(s: &mut [PrimRef], left: impl Fn(&PrimRef) -> bool + Sync) -> usize {
    let mids: Vec<usize> = s
        .par_chunks_mut(PAR_PARTITION_CHUNK)
        .map(|c| partition(c, &left))
        .collect();
    let nl: usize = mids.iter().sum();
    // Misplaced runs: each chunk's right part before `nl`, its left part from `nl` on.
    let (mut wrong_l, mut wrong_r) = (Vec::new(), Vec::new());
    for (i, &m) in mids.iter().enumerate() {
        let a = i * PAR_PARTITION_CHUNK;
        let b = (a + PAR_PARTITION_CHUNK).min(s.len());
        if a + m < b.min(nl) {
            wrong_l.push(a + m..b.min(nl));
        }
        if a.max(nl) < a + m {
            wrong_r.push(a.max(nl)..a + m);
        }
    }
    // The two counts agree: both are the number of right-going references before `nl`.
    let ls = wrong_l.into_iter().flatten();
    let rs = wrong_r.into_iter().flatten();
    for (x, y) in ls.zip(rs) {
        s.swap(x, y);
    }
    debug_assert!(s[..nl].iter().all(&left) && !s[nl..].iter().any(&left));
    nl
}

/// Block size of [`partition`]'s branch-free scan.
const BLOCK: usize = 64;

/// Partition by `left`; returns the left count.
///
/// Block partition (Edelkamp and Weiss 2016, "BlockQuicksort"): scan a block of `BLOCK`
/// references at each end without branches, recording the offsets of the misplaced ones, then
/// swap misplaced pairs. A Hoare loop branches on every reference, a coin toss for shuffled
/// input; on the (ordered) 1M streamline scenes the two measured the same.
///
/// No bounds are gathered here: a binned split knows both sides' boxes from its bins, and the
/// doubled box stands in for the centroid bounds the children bin over (a coarser grid by at
/// most the boxes' own extent, which for the short segments of tube scenes is a small part of
/// a range's). Gathering box and centroid bounds per reference was a third of the partition's
/// time (measured in `build_bench`, see the module docs).
fn partition(s: &mut [PrimRef], left: impl Fn(&PrimRef) -> bool) -> usize {
    let (mut i, mut j) = (0, s.len());
    let (mut off_l, mut off_r) = ([0u8; BLOCK], [0u8; BLOCK]);
    let (mut start_l, mut num_l, mut start_r, mut num_r) = (0, 0, 0, 0);
    while j - i >= 2 * BLOCK {
        if num_l == 0 {
            start_l = 0;
            for (k, r) in s[i..i + BLOCK].iter().enumerate() {
                off_l[num_l] = k as u8;
                num_l += !left(r) as usize;
            }
        }
        if num_r == 0 {
            start_r = 0;
            for (k, r) in s[j - BLOCK..j].iter().rev().enumerate() {
                off_r[num_r] = k as u8;
                num_r += left(r) as usize;
            }
        }
        let m = num_l.min(num_r);
        for k in 0..m {
            s.swap(
                i + off_l[start_l + k] as usize,
                j - 1 - off_r[start_r + k] as usize,
            );
        }
        (num_l, num_r, start_l, start_r) = (num_l - m, num_r - m, start_l + m, start_r + m);
        if num_l == 0 {
            i += BLOCK;
        }
        if num_r == 0 {
            j -= BLOCK;
        }
    }
    loop {
        while i < j && left(&s[i]) {
            i += 1;
        }
        while i < j && !left(&s[j - 1]) {
            j -= 1;
        }
        if i >= j {
            break;
        }
        s.swap(i, j - 1);
    }
    i
}

/// Box and doubled-centroid box of each side of a split.
type Halves = [(Box4, Box4); 2];

/// Builds nodes and the slot order; the entry point behind [`crate::Bvh::build`].
/// `wide8`: build [`crate::node::Node8`]s (the caller checked that the CPU has AVX2).
///
/// The boxes come from `box_of(i)`, `i < n`, called once each: a caller that computes them
/// (the scene's link bounds) needs no array of its own, which would be alive through the whole
/// build (24 B per primitive at the peak).
pub(crate) fn build(
    n: usize,
    box_of: impl Fn(usize) -> Aabb + Sync,
    opts: &BuildOptions,
    wide8: bool,
) -> (Nodes, Vec<u32>, Aabb) {
    assert!(
        n <= crate::MAX_PRIMITIVES,
        "gtubes-bvh addresses at most 2^28 primitives, got {n}"
    );
    let b = Builder {
        bins: (opts.bins as usize).clamp(2, MAX_BINS),
        max_leaf: opts.max_leaf.clamp(1, MAX_LEAF) as usize,
        ct: opts.traversal_cost * if wide8 { WIDE8_COST_SCALE } else { 1.0 },
        width: if wide8 { 8 } else { 4 },
    };
    let mut refs: Vec<PrimRef> = (0..n)
        .into_par_iter()
        .map(|i| PrimRef::new(&box_of(i), i as u32))
        .collect();
    let (bx, cent) = refs.par_chunks(PAR_BIN_CHUNK).map(bounds_of).reduce(
        || (Box4::EMPTY, Box4::EMPTY),
        |a, b| (a.0.union(&b.0), a.1.union(&b.1)),
    );
    if n == 0 {
        return (
            Nodes::N4(vec![Node4::UNUSED].into()),
            Vec::new(),
            Aabb::EMPTY,
        );
    }
    // The binary nodes: in a buffer of their own, or (clustered top) in the input-order
    // references' buffer, reused.
    let mut plain: Vec<MaybeUninit<BNode>> = Vec::new();
    let store: Vec<PrimRef>;
    let bin: &[BNode] = if opts.clustered_top && n >= crate::cluster::MIN_REFS {
        let (r, s) = crate::cluster::build_clustered(&b, refs, &cent);
        refs = r;
        store = s;
        // SAFETY: `build_clustered` wrote all `n - 1` nodes at the start of `store`, whose
        // size and alignment cover them.
        unsafe { std::slice::from_raw_parts(store.as_ptr() as *const BNode, n - 1) }
    } else {
        plain.reserve_exact(n - 1);
        // SAFETY: `MaybeUninit` needs no initialisation; `subtree` writes every entry it
        // reaches and `flatten` reads only entries reached from the root.
        unsafe { plain.set_len(n - 1) };
        b.subtree(&mut refs, &mut plain, bx, cent, 0);
        // SAFETY: every entry `flatten` follows from the root was written by `subtree` (a
        // subtree over `m` references fills exactly its `m - 1` entries).
        unsafe { std::slice::from_raw_parts(plain.as_ptr() as *const BNode, n - 1) }
    };
    let order: Vec<u32> = refs.par_iter().map(PrimRef::index).collect();
    drop(refs);
    let leaf_box = |slot: u32| PrimRef::new(&box_of(order[slot as usize] as usize), 0).corners();
    let (lo, hi) = (bx.lo.truncate().to_array(), bx.hi.truncate().to_array());
    let nodes = if wide8 {
        Nodes::N8(flatten(bin, n, &leaf_box, lo, hi).into())
    } else {
        Nodes::N4(flatten(bin, n, &leaf_box, lo, hi).into())
    };
    let total = if bx.aabb().is_empty() {
        Aabb::EMPTY
    } else {
        bx.aabb()
    };
    (nodes, order, total)
}
