//! Parallel binned-SAH build, straight into 4-wide nodes.
//!
//! Each range of primitive references gets one SAH decision (leaf, binned split or median split),
//! computed once when the range is created. A node starts with its own range as the only child
//! and repeatedly splits the child with the largest surface area until it has four children or
//! only leaves are left (Embree's `BVHBuilderBinnedSAH` fills wide nodes the same way). This builds
//! a BVH4 directly, with no binary tree to collapse.
//!
//! The SAH, with intersection cost 1 and [`BuildOptions::traversal_cost`] `C_t`:
//! `C_split = C_t A + A_L N_L + A_R N_R`, `C_leaf = A N`. A range becomes a leaf when
//! `N <= max_leaf` and `C_leaf <= C_split`. Bins span the centroid bounds on each axis.
//!
//! Determinism: binning reduces with `min`/`max` and integer adds, which are exact and
//! associative, so any chunking gives the same bins; partitions are sequential; subtrees built in
//! parallel are appended in child order. The tree is identical for every thread count.
//!
//! Depth: after [`MAX_SAH_DEPTH`] binary splits a range switches to median splits, which halve it,
//! so the binary depth is at most `MAX_SAH_DEPTH + 28` (2^28 primitives at most) and so is the
//! 4-wide depth (each node holds at least one binary split). Recursion and the traversal stack
//! are bounded by this.
//!
//! Measured (1M streamline segment boxes, 2 noisy cores, see the crate README): 0.45 CPU-s.
//! Tried: 8/16/32 bins: build 0.43/0.46/0.50 CPU-s, trace speed equal within noise, 16 kept.
//! Binning every range down to single primitives cost 0.62 CPU-s; skipping ranges with
//! `N <= C_t` (always leaves, see `decide`), fewer bins for small ranges and a clamp-then-truncate
//! bin index brought it to 0.45 CPU-s.

use crate::node::{leaf_code, Node4, MAX_LEAF};
use crate::BuildOptions;
use glam::Vec4;
use gtubes_math::Aabb;
use rayon::prelude::*;

/// Binary depth after which splits are median splits (bounds the tree depth on adversarial input).
pub(crate) const MAX_SAH_DEPTH: u32 = 48;
/// Bound on the 4-wide tree depth that follows from [`MAX_SAH_DEPTH`].
pub(crate) const MAX_DEPTH: u32 = MAX_SAH_DEPTH + 28 + 1;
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
    lo: Vec4,
    hi: Vec4,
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
    pub(crate) fn index(&self) -> u32 {
        self.lo.w.to_bits() & !IDX_TAG
    }
    /// Twice the centroid (the factor cancels in binning).
    #[inline(always)]
    fn c2(&self) -> Vec4 {
        self.lo + self.hi
    }
}

/// A box (and centroid box) as `Vec4`s; lane w is ignored.
#[derive(Clone, Copy, Debug)]
struct Box4 {
    lo: Vec4,
    hi: Vec4,
}

impl Box4 {
    const EMPTY: Box4 = Box4 {
        lo: Vec4::splat(f32::INFINITY),
        hi: Vec4::splat(f32::NEG_INFINITY),
    };
    #[inline(always)]
    fn grow_box(&mut self, r: &PrimRef) {
        self.lo = self.lo.min(r.lo);
        self.hi = self.hi.max(r.hi);
    }
    /// Grows by point `p`, skipping NaN lanes: `_mm_min_ps(p, acc)` returns `acc` when `p` is NaN.
    #[inline(always)]
    fn grow_point(&mut self, p: Vec4) {
        self.lo = vmin(p, self.lo);
        self.hi = vmax(p, self.hi);
    }
    fn union(&self, o: &Box4) -> Box4 {
        Box4 {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }
    fn half_area(&self) -> f32 {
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
    Leaf,
    /// References whose bin on `axis` is below `bin` go left.
    Sah {
        axis: usize,
        bin: usize,
    },
    /// Object median along `axis` (degenerate centroids or past [`MAX_SAH_DEPTH`]).
    Median {
        axis: usize,
    },
}

/// A contiguous range of references with its bounds and its decision.
#[derive(Clone, Copy, Debug)]
struct Range {
    begin: usize,
    end: usize,
    bounds: Box4,
    /// Bounds of the doubled centroids.
    cent: Box4,
    depth: u32,
    split: Split,
}

impl Range {
    fn len(&self) -> usize {
        self.end - self.begin
    }
}

/// Mapping from doubled centroid to bin on each axis; scale 0 disables an axis.
#[derive(Clone, Copy)]
struct Binner {
    origin: Vec4,
    scale: Vec4,
    n: usize,
}

impl Binner {
    fn new(cent: &Box4, n: usize) -> Self {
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
    /// Bins of `r` on the three axes. NaN (empty box) and out-of-range values clamp into range.
    #[inline(always)]
    fn bins(&self, r: &PrimRef) -> [usize; 3] {
        let f = (r.c2() - self.origin) * self.scale;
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

#[derive(Clone, Copy)]
struct Bins {
    b: [[Box4; MAX_BINS]; 3],
    n: [[u32; MAX_BINS]; 3],
}

impl Bins {
    fn empty() -> Self {
        Bins {
            b: [[Box4::EMPTY; MAX_BINS]; 3],
            n: [[0; MAX_BINS]; 3],
        }
    }
    fn fill(mut self, refs: &[PrimRef], bin: &Binner) -> Self {
        for r in refs {
            let k = bin.bins(r);
            for (a, &ka) in k.iter().enumerate() {
                self.b[a][ka].grow_box(r);
                self.n[a][ka] += 1;
            }
        }
        self
    }
    fn merge(mut self, o: Self) -> Self {
        for a in 0..3 {
            for k in 0..MAX_BINS {
                self.b[a][k] = self.b[a][k].union(&o.b[a][k]);
                self.n[a][k] += o.n[a][k];
            }
        }
        self
    }
}

struct Builder<'a> {
    opts: &'a BuildOptions,
    bins: usize,
    max_leaf: usize,
}

impl Builder<'_> {
    /// Bins for a range of `n` references: more bins than references only add sweep work.
    fn nbins(&self, n: usize) -> usize {
        self.bins.min(n.max(4))
    }

    /// Creates the range `[begin, end)` of `refs` (bounds already known) and decides its split.
    fn range(
        &self,
        refs: &[PrimRef],
        begin: usize,
        end: usize,
        bounds: Box4,
        cent: Box4,
        depth: u32,
    ) -> Range {
        let mut r = Range {
            begin,
            end,
            bounds,
            cent,
            depth,
            split: Split::Leaf,
        };
        r.split = self.decide(&refs[begin..end], &r);
        r
    }

    fn decide(&self, refs: &[PrimRef], r: &Range) -> Split {
        let n = refs.len();
        // A split costs at least `C_t A`, so a range with `N <= C_t` is a leaf without binning:
        // this skips the fixed cost of a sweep for most ranges near the leaves.
        if n <= 1 || (n <= self.max_leaf && n as f32 <= self.opts.traversal_cost) {
            return Split::Leaf;
        }
        let ext = r.cent.hi - r.cent.lo;
        let widest = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        if r.depth >= MAX_SAH_DEPTH {
            return if n <= self.max_leaf {
                Split::Leaf
            } else {
                Split::Median { axis: widest }
            };
        }
        let binner = Binner::new(&r.cent, self.nbins(r.len()));
        let bins = if n > 2 * PAR_BIN_CHUNK {
            refs.par_chunks(PAR_BIN_CHUNK)
                .map(|c| Bins::empty().fill(c, &binner))
                .reduce(Bins::empty, Bins::merge)
        } else {
            Bins::empty().fill(refs, &binner)
        };
        // Sweep: right-to-left areas and counts, then left-to-right costs.
        let mut best = (f32::INFINITY, 0, 0);
        let nb = self.bins;
        for a in 0..3 {
            if binner.scale[a] == 0.0 {
                continue;
            }
            let mut r_area = [0f32; MAX_BINS];
            let mut r_n = [0u32; MAX_BINS];
            let (mut acc, mut cnt) = (Box4::EMPTY, 0);
            for k in (1..nb).rev() {
                acc = acc.union(&bins.b[a][k]);
                cnt += bins.n[a][k];
                r_area[k] = acc.half_area();
                r_n[k] = cnt;
            }
            let (mut acc, mut cnt) = (Box4::EMPTY, 0);
            for k in 1..nb {
                acc = acc.union(&bins.b[a][k - 1]);
                cnt += bins.n[a][k - 1];
                if cnt == 0 || r_n[k] == 0 {
                    continue;
                }
                let cost = acc.half_area() * cnt as f32 + r_area[k] * r_n[k] as f32;
                if cost < best.0 {
                    best = (cost, a, k);
                }
            }
        }
        let area = r.bounds.half_area();
        if n <= self.max_leaf {
            let split_cost = self.opts.traversal_cost * area + best.0;
            if area * n as f32 <= split_cost {
                return Split::Leaf;
            }
        }
        if best.0.is_finite() {
            Split::Sah {
                axis: best.1,
                bin: best.2,
            }
        } else {
            Split::Median { axis: widest }
        }
    }

    /// Partitions `r`'s references (in `refs`, which spans the node) and returns both halves.
    fn split(&self, refs: &mut [PrimRef], r: &Range) -> (Range, Range) {
        let s = &mut refs[r.begin..r.end];
        let (mid, lb, lc, rb, rc) = match r.split {
            Split::Sah { axis, bin } => {
                let binner = Binner::new(&r.cent, self.nbins(r.len()));
                partition(s, |p| binner.bins(p)[axis] < bin)
            }
            Split::Median { axis } => {
                let mid = s.len() / 2;
                s.select_nth_unstable_by(mid, |a, b| a.c2()[axis].total_cmp(&b.c2()[axis]));
                let (l, h) = s.split_at(mid);
                let (lb, lc) = bounds_of(l);
                let (rb, rc) = bounds_of(h);
                (mid, lb, lc, rb, rc)
            }
            Split::Leaf => unreachable!("leaves are never split"),
        };
        let m = r.begin + mid;
        let d = r.depth + 1;
        (
            self.range(refs, r.begin, m, lb, lc, d),
            self.range(refs, m, r.end, rb, rc, d),
        )
    }

    /// Builds the node for range `root` (which spans all of `refs`, whose first slot is `base`)
    /// and its subtree into `out`; returns the node's index in `out`.
    fn node(&self, refs: &mut [PrimRef], root: Range, base: u32, out: &mut Vec<Node4>) -> u32 {
        let mut kids = [root; 4];
        let mut len = 1;
        while len < 4 {
            let mut pick = None;
            let mut best_area = f32::NEG_INFINITY;
            for (i, k) in kids[..len].iter().enumerate() {
                if !matches!(k.split, Split::Leaf) && k.bounds.half_area() > best_area {
                    best_area = k.bounds.half_area();
                    pick = Some(i);
                }
            }
            let Some(i) = pick else { break };
            let (a, b) = self.split(refs, &kids[i]);
            kids[i] = a;
            kids[len] = b;
            len += 1;
        }
        let kids = &mut kids[..len];
        kids.sort_unstable_by_key(|k| k.begin);

        let me = out.len();
        out.push(Node4::UNUSED);
        let mut node = Node4::UNUSED;
        // Hand each child its own slice, rebased to start at 0.
        let mut jobs: Vec<(usize, &mut [PrimRef], Range, u32)> = Vec::new();
        let mut rest = refs;
        for (i, k) in kids.iter().enumerate() {
            let (s, r) = std::mem::take(&mut rest).split_at_mut(k.len());
            rest = r;
            let first = base + k.begin as u32;
            if matches!(k.split, Split::Leaf) {
                node.set(i, &k.bounds.aabb(), leaf_code(first, k.len() as u32));
            } else {
                let k2 = Range {
                    begin: 0,
                    end: k.len(),
                    ..*k
                };
                jobs.push((i, s, k2, first));
            }
        }
        if root.len() > PAR_NODE && jobs.len() > 1 {
            let subtrees: Vec<(usize, Range, Vec<Node4>)> = jobs
                .into_par_iter()
                .map(|(i, s, k, first)| {
                    let mut v = Vec::with_capacity(k.len() / 8);
                    self.node(s, k, first, &mut v);
                    (i, k, v)
                })
                .collect();
            for (i, k, v) in subtrees {
                let off = out.len() as u32;
                out.extend(v.into_iter().map(|mut n| {
                    for c in &mut n.child {
                        if !crate::node::is_leaf(*c) {
                            *c += off;
                        }
                    }
                    n
                }));
                node.set(i, &k.bounds.aabb(), off);
            }
        } else {
            for (i, s, k, first) in jobs {
                let idx = self.node(s, k, first, out);
                node.set(i, &k.bounds.aabb(), idx);
            }
        }
        out[me] = node;
        me as u32
    }
}

/// Bounds and doubled-centroid bounds of `refs`.
fn bounds_of(refs: &[PrimRef]) -> (Box4, Box4) {
    let (mut b, mut c) = (Box4::EMPTY, Box4::EMPTY);
    for r in refs {
        b.grow_box(r);
        c.grow_point(r.c2());
    }
    (b, c)
}

/// Hoare partition by `left`, gathering both sides' bounds as each reference settles.
/// Returns `(mid, left box, left centroids, right box, right centroids)`.
fn partition(
    s: &mut [PrimRef],
    left: impl Fn(&PrimRef) -> bool,
) -> (usize, Box4, Box4, Box4, Box4) {
    let (mut lb, mut lc, mut rb, mut rc) = (Box4::EMPTY, Box4::EMPTY, Box4::EMPTY, Box4::EMPTY);
    let (mut i, mut j) = (0, s.len());
    loop {
        while i < j && left(&s[i]) {
            lb.grow_box(&s[i]);
            lc.grow_point(s[i].c2());
            i += 1;
        }
        while i < j && !left(&s[j - 1]) {
            rb.grow_box(&s[j - 1]);
            rc.grow_point(s[j - 1].c2());
            j -= 1;
        }
        if i >= j {
            break;
        }
        s.swap(i, j - 1);
    }
    (i, lb, lc, rb, rc)
}

/// Builds nodes and the slot order; the entry point behind [`crate::Bvh::build`].
pub(crate) fn build(bounds: &[Aabb], opts: &BuildOptions) -> (Vec<Node4>, Vec<u32>, Aabb) {
    let n = bounds.len();
    assert!(
        n <= crate::MAX_PRIMITIVES,
        "gtubes-bvh addresses at most 2^28 primitives, got {n}"
    );
    let b = Builder {
        opts,
        bins: (opts.bins as usize).clamp(2, MAX_BINS),
        max_leaf: opts.max_leaf.clamp(1, MAX_LEAF) as usize,
    };
    let mut refs: Vec<PrimRef> = bounds
        .par_iter()
        .enumerate()
        .map(|(i, a)| PrimRef::new(a, i as u32))
        .collect();
    let (bx, cent) = refs.par_chunks(PAR_BIN_CHUNK).map(bounds_of).reduce(
        || (Box4::EMPTY, Box4::EMPTY),
        |a, b| (a.0.union(&b.0), a.1.union(&b.1)),
    );
    let mut nodes = Vec::with_capacity(n / 8 + 1);
    if n == 0 {
        nodes.push(Node4::UNUSED);
        return (nodes, Vec::new(), Aabb::EMPTY);
    }
    let root = b.range(&refs, 0, n, bx, cent, 0);
    if matches!(root.split, Split::Leaf) {
        // A node needs at least one child: the whole input becomes one leaf under the root.
        let mut node = Node4::UNUSED;
        node.set(0, &bx.aabb(), leaf_code(0, n as u32));
        nodes.push(node);
    } else {
        b.node(&mut refs, root, 0, &mut nodes);
    }
    nodes.shrink_to_fit();
    let order = refs.par_iter().map(PrimRef::index).collect();
    let total = if bx.aabb().is_empty() {
        Aabb::EMPTY
    } else {
        bx.aabb()
    };
    (nodes, order, total)
}
