//! The spheres on the global grid and the predecessors, 8 bytes per point plus 0.75 byte of
//! block header (module docs of `compact`).
//!
//! Slots are grouped in blocks of [`BLOCK`] consecutive slots. A block holds an origin on the
//! grid, and each slot three 16-bit offsets and a 16-bit radius in grid steps: centre
//! `origin + q · step`, radius `r · step`. `q · step` is exact (a 16-bit integer times a power
//! of two), and the sum is a multiple of `step` no larger than the largest coordinate, so it is
//! an `f32` and the addition is exact too: the decoded sphere is the snapped sphere, bit for bit.
//! A block whose offsets or radii do not fit in 16 bits (points farther apart than 65535 steps)
//! keeps its snapped spheres in `f32` in a side table instead ("wide" blocks; counted in the
//! bytes, and rare: [`PointStore::wide_blocks`]); its header says so with a NaN origin, the
//! block's index in the wide table in the bits of the origin's second coordinate.
//!
//! Predecessors: 2 bits per slot in the block header, `PREV` (slot − 1, the common case inside
//! a run of one polyline), `NEAR1` and `NEAR2` (a slot within ±127 or ±32767 of this one: the
//! signed difference in 1 or 2 bytes of the predecessor stream) or `FAR` (4 bytes: the slot, or
//! [`NO_PARENT`] for a root). The block's entries lie consecutively in the stream from the
//! header's byte offset, so a slot's entry is at that offset plus the bytes of the codes below
//! it, `1 · NEAR1 + 2 · NEAR2 + 4 · FAR`, three popcounts ([`entry_at`]). Every slot reads
//! the 4 bytes at its entry (the stream ends with [`PAD`] bytes so that it can) and keeps the
//! 1, 2 or 4 of them its code says: one load, no branch. `NEAR` is what dense scenes need:
//! where parallel lines share leaves, a leaf rarely holds two consecutive links of one line,
//! but the predecessor lies in a leaf nearby in slot order (the tree is spatial): on
//! stream-var 50M, 43.4M of the 49.2M such predecessors are near, 23M of them within ±127
//! (docs/benchmarks.md).

use gtubes_math::{Plain, Sphere, Store, Vec3};
use gtubes_tubes::NO_PARENT;

/// Slots per block.
pub const BLOCK: usize = 32;

const PREV: u64 = 0;
const NEAR1: u64 = 1;
const NEAR2: u64 = 2;
const FAR: u64 = 3;

/// The low bit of every 2-bit code.
const LO: u64 = 0x5555_5555_5555_5555;

/// Bytes after the stream's last entry: a slot at the end reads 4 bytes in range.
pub(crate) const PAD: usize = 4;

/// The entry bytes of the codes in `codes` (the lanes' codes masked to those counted):
/// `NEAR1 + 2 NEAR2 + 4 FAR`, from the low bits (`NEAR1` and `FAR`), the high bits (`NEAR2`
/// and `FAR`) and both (`FAR`).
#[inline(always)]
fn entry_bytes(codes: u64) -> u32 {
    let lo = codes & LO;
    let hi = codes >> 1 & LO;
    lo.count_ones() + 2 * hi.count_ones() + (lo & hi).count_ones()
}

/// The byte offset of lane `i`'s entry among its block's entries.
#[inline(always)]
fn entry_at(codes: u64, i: usize) -> u32 {
    entry_bytes(codes & ((1u64 << (2 * i)) - 1))
}

/// The predecessor named by a slot's code and the 4 stream bytes at its entry (little
/// endian): [`NO_PARENT`] for a root.
#[inline(always)]
fn decode_pred(code: u64, slot: u32, w: u32) -> u32 {
    let near1 = slot.wrapping_add(w as u8 as i8 as i32 as u32);
    let near2 = slot.wrapping_add(w as u16 as i16 as i32 as u32);
    [slot.wrapping_sub(1), near1, near2, w][code as usize]
}

/// The code and entry bytes for predecessor `p` of `slot` (`None`: a root).
pub(crate) fn pred_code(slot: usize, p: Option<u32>) -> (u64, [u8; 4], usize) {
    let Some(p) = p else {
        return (FAR, NO_PARENT.to_le_bytes(), 4);
    };
    let d = i64::from(p) - slot as i64;
    if d == -1 {
        (PREV, [0; 4], 0)
    } else if let Ok(d) = i8::try_from(d) {
        (NEAR1, [d as u8, 0, 0, 0], 1)
    } else if let Ok(d) = i16::try_from(d) {
        let b = d.to_le_bytes();
        (NEAR2, [b[0], b[1], 0, 0], 2)
    } else {
        (FAR, p.to_le_bytes(), 4)
    }
}

/// The header of [`BLOCK`] slots: 24 bytes.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(crate) struct Block {
    /// Grid origin of the block's offsets (a multiple of the step); for a wide block,
    /// `[NaN, index in the wide table as bits, 0]`.
    origin: [f32; 3],
    /// Byte offset in the predecessor stream of the block's first entry.
    base: u32,
    /// 2 bits per slot: `PREV`, `NEAR1`, `NEAR2` or `FAR`.
    codes: u64,
}

const _: () = assert!(std::mem::size_of::<Block>() == 24);

// SAFETY: `repr(C)`, 24 bytes of `f32`, `u32` and `u64` fields in that order without padding
// (asserted above), no invalid bit patterns.
unsafe impl Plain for Block {}

impl Block {
    /// The block's index in the wide table, when its spheres are kept in `f32`.
    #[inline(always)]
    fn wide(&self) -> Option<usize> {
        self.origin[0]
            .is_nan()
            .then(|| self.origin[1].to_bits() as usize)
    }
}

/// How the predecessors are stored: counts by code ([`PointStore::counts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Counts {
    /// Previous slot (no bytes).
    pub(crate) prev: usize,
    /// Within ±127 slots (1 byte).
    pub(crate) near1: usize,
    /// Within ±32767 slots (2 bytes).
    pub(crate) near2: usize,
    /// Farther (4 bytes).
    pub(crate) explicit: usize,
    /// Roots (4 bytes: [`NO_PARENT`]).
    pub(crate) roots: usize,
}

impl Counts {
    /// Slots with a predecessor.
    pub(crate) fn links(&self) -> usize {
        self.prev + self.near1 + self.near2 + self.explicit
    }

    fn add(&mut self, code: u64, p: u32) {
        match code {
            PREV => self.prev += 1,
            NEAR1 => self.near1 += 1,
            NEAR2 => self.near2 += 1,
            _ if p == NO_PARENT => self.roots += 1,
            _ => self.explicit += 1,
        }
    }

    fn merge(mut self, o: Counts) -> Counts {
        self.prev += o.prev;
        self.near1 += o.near1;
        self.near2 += o.near2;
        self.explicit += o.explicit;
        self.roots += o.roots;
        self
    }
}

/// The points of a compact scene, in slot order.
pub(crate) struct PointStore {
    step: f32,
    blocks: Store<Block>,
    q: Store<[u16; 4]>,
    wide: Store<Sphere>,
    /// The predecessor entries, block by block, then [`PAD`] zero bytes.
    preds: Store<u8>,
    counts: Counts,
}

/// The largest `|coordinate| + radius` of a set of spheres.
pub(crate) fn largest(points: &[Sphere]) -> f32 {
    points
        .iter()
        .map(|s| s.center.abs().max_element() + s.radius)
        .fold(0.0f32, f32::max)
}

/// Blocks in which more than one in [`WIDE_SHARE`] may be wide.
const WIDE_SHARE: usize = 256;

/// The grid step of `points` (in slot order) and the ulp it starts from: `ulp · 2^k` for the
/// smallest `k` (at most 16) with which at most one block in [`WIDE_SHARE`] needs `f32`
/// spheres, where `ulp` is the ulp of the largest `|coordinate| + radius`. With `k = 0` every
/// snapped value is the input rounded to the nearest `f32` of the largest binade; a larger
/// `k` is what 16-bit offsets cost where neighbouring points lie more than 65535 ulps apart
/// (the peers' scenes: links of 0.01 in `[-1, 1]³`, where 65535 ulps are 0.0078).
pub(crate) fn choose_step(points: &[Sphere]) -> (f32, f32) {
    let ulp = step_for(largest(points));
    let mut needs = [0usize; 17];
    for c in points.chunks(BLOCK) {
        needs[needed_k(block_span(c, ulp))] += 1;
    }
    (step_from_needs(&needs, ulp), ulp)
}

/// The largest extent of a block's centres and its largest radius, in ulps.
pub(crate) fn block_span(c: &[Sphere], ulp: f32) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut r = 0f64;
    for s in c {
        for a in 0..3 {
            lo[a] = lo[a].min(f64::from(s.center[a]));
            hi[a] = hi[a].max(f64::from(s.center[a]));
        }
        r = r.max(f64::from(s.radius));
    }
    (0..3).map(|a| hi[a] - lo[a]).fold(r, f64::max) / f64::from(ulp)
}

/// The smallest `k < 16` whose step `ulp · 2^k` gives a block of `span` ulps 16-bit offsets
/// (snapping widens a span by at most one step), or 16 when none does.
pub(crate) fn needed_k(span: f64) -> usize {
    (0..16)
        .find(|&k| span / f64::from(1u32 << k) + 1.0 <= 65535.0)
        .unwrap_or(16)
}

/// The step of [`choose_step`] from the histogram of the blocks' [`needed_k`]: `ulp · 2^k` for
/// the smallest `k` with at most one block in [`WIDE_SHARE`] needing more.
pub(crate) fn step_from_needs(needs: &[usize; 17], ulp: f32) -> f32 {
    let blocks: usize = needs.iter().sum();
    let allowed = blocks / WIDE_SHARE;
    for k in 0..16 {
        let wide: usize = needs[k + 1..].iter().sum();
        if wide <= allowed {
            return ulp * (1u32 << k) as f32;
        }
    }
    ulp * 65536.0
}

/// The grid step for a largest magnitude `m`: the ulp of `m` as a power of two (1 for `m = 0`).
pub(crate) fn step_for(m: f32) -> f32 {
    if m == 0.0 || !m.is_finite() {
        return 1.0;
    }
    // The exponent of m, minus the 23 fraction bits; at least the smallest normal.
    let e = ((m.to_bits() >> 23) & 0xff) as i32 - 127;
    f32::from_bits(((e - 23).max(-126) + 127) as u32 * (1 << 23))
}

/// `v` rounded to the nearest multiple of `step` (exact in `f32` for `|v|` up to the largest
/// magnitude the step was chosen for).
#[inline]
pub(crate) fn snap(v: f32, step: f32) -> f32 {
    ((f64::from(v) / f64::from(step)).round() * f64::from(step)) as f32
}

/// A sphere snapped to the grid (centre and radius).
pub(crate) fn snap_sphere(s: Sphere, step: f32) -> Sphere {
    Sphere::new(
        Vec3::new(
            snap(s.center.x, step),
            snap(s.center.y, step),
            snap(s.center.z, step),
        ),
        snap(s.radius, step),
    )
}

impl PointStore {
    /// Encodes snapped `spheres` (multiples of `step`) with predecessor slots `parent`
    /// ([`NO_PARENT`] for none), both in slot order.
    pub(crate) fn encode(
        spheres: &[Sphere],
        parent: &[u32],
        step: f32,
    ) -> Result<PointStore, String> {
        assert_eq!(spheres.len(), parent.len());
        let n = spheres.len();
        let mut blocks = Vec::with_capacity(n.div_ceil(BLOCK));
        let mut q = vec![[0u16; 4]; n];
        let mut wide = Vec::new();
        let mut pred = Predecessors::default();
        for (b, chunk) in spheres.chunks(BLOCK).enumerate() {
            let first = b * BLOCK;
            let codes =
                parent[first..first + chunk.len()]
                    .iter()
                    .enumerate()
                    .map(|(i, &p)| match p {
                        NO_PARENT => None,
                        p if p as usize + 1 == first + i => Some(None),
                        p => Some(Some(p)),
                    });
            blocks.push(encode_block(
                chunk,
                codes,
                step,
                &mut q[first..first + chunk.len()],
                &mut wide,
                &mut pred,
            )?);
        }
        let (preds, counts) = pred.finish();
        let store = PointStore {
            step,
            blocks: blocks.into(),
            q: q.into(),
            wide: wide.into(),
            preds: preds.into(),
            counts,
        };
        debug_assert!((0..n).all(|i| store.sphere(i as u32) == spheres[i]));
        debug_assert!((0..n).all(|i| store.parent(i as u32) == parent[i]));
        Ok(store)
    }

    /// The store of arrays read back (from a file), checked: one block per [`BLOCK`] slots,
    /// every wide block inside the wide table, every block's predecessor entries inside the
    /// stream (before its [`PAD`]), each predecessor a slot or a root, no `PREV` at slot 0.
    /// Reads the block headers and the predecessor stream; the counts by code come from them.
    pub(crate) fn from_parts(
        step: f32,
        blocks: Store<Block>,
        q: Store<[u16; 4]>,
        wide: Store<Sphere>,
        preds: Store<u8>,
    ) -> Result<PointStore, String> {
        let n = q.len();
        if blocks.len() != n.div_ceil(BLOCK) {
            return Err(format!(
                "{} point blocks for {n} points (expected {})",
                blocks.len(),
                n.div_ceil(BLOCK)
            ));
        }
        if !wide.len().is_multiple_of(BLOCK) {
            return Err(format!(
                "{} wide spheres, not whole blocks of {BLOCK}",
                wide.len()
            ));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(format!("grid step {step} is not a positive number"));
        }
        if preds.len() < PAD {
            return Err(format!(
                "a predecessor stream of {} bytes (at least the {PAD} bytes of padding)",
                preds.len()
            ));
        }
        let mut store = PointStore {
            step,
            blocks,
            q,
            wide,
            preds,
            counts: Counts::default(),
        };
        store.counts = store.check()?;
        Ok(store)
    }

    /// The checks of [`PointStore::from_parts`], per block in parallel; the counts by code.
    fn check(&self) -> Result<Counts, String> {
        let n = self.q.len();
        let wide_blocks = self.wide.len() / BLOCK;
        let end = (self.preds.len() - PAD) as u64;
        let check = |b: usize, blk: &Block| -> Result<Counts, String> {
            let lanes = (n - b * BLOCK).min(BLOCK);
            let mask = if lanes == BLOCK {
                u64::MAX
            } else {
                (1u64 << (2 * lanes)) - 1
            };
            let codes = blk.codes & mask;
            if let Some(w) = blk.wide() {
                if w >= wide_blocks {
                    return Err(format!(
                        "point block {b}: wide block {w} out of range ({wide_blocks} wide blocks)"
                    ));
                }
            }
            let bytes = u64::from(entry_bytes(codes));
            if u64::from(blk.base) + bytes > end {
                return Err(format!(
                    "point block {b}: predecessor entries {}..{} out of range ({end} bytes)",
                    blk.base,
                    u64::from(blk.base) + bytes,
                ));
            }
            if b == 0 && codes & 3 == PREV {
                return Err("slot 0 has the previous slot as predecessor".into());
            }
            // The lanes with entries (a code other than `PREV`).
            let mut m = (codes | codes >> 1) & LO;
            let mut counts = Counts {
                prev: lanes - m.count_ones() as usize,
                ..Counts::default()
            };
            while m != 0 {
                let i = m.trailing_zeros() as usize / 2;
                m &= m - 1;
                let slot = b * BLOCK + i;
                let code = codes >> (2 * i) & 3;
                let w = self.word(blk.base as usize + entry_at(codes, i) as usize);
                let target = match code {
                    NEAR1 => slot as i64 + i64::from(w as u8 as i8),
                    NEAR2 => slot as i64 + i64::from(w as u16 as i16),
                    _ if w == NO_PARENT => -1,
                    _ => i64::from(w),
                };
                let root = code == FAR && w == NO_PARENT;
                if !root && !(0..n as i64).contains(&target) {
                    let kind = if code == FAR { "explicit" } else { "near" };
                    return Err(format!(
                        "point block {b}, slot {i}: {kind} predecessor {target} out of range \
                         ({n} points)"
                    ));
                }
                counts.add(code, if root { NO_PARENT } else { target as u32 });
            }
            Ok(counts)
        };
        use rayon::prelude::*;
        self.blocks
            .par_chunks(4096)
            .enumerate()
            .map(|(c, chunk)| {
                chunk
                    .iter()
                    .enumerate()
                    .try_fold(Counts::default(), |acc, (j, blk)| {
                        Ok::<Counts, String>(acc.merge(check(c * 4096 + j, blk)?))
                    })
            })
            .try_reduce(Counts::default, |a, b| Ok(a.merge(b)))
    }

    /// The arrays as bytes, in the file's order: blocks, offsets, wide spheres, predecessor
    /// stream.
    pub(crate) fn parts(&self) -> [(&[u8], usize); 4] {
        [
            (self.blocks.as_bytes(), self.blocks.len()),
            (self.q.as_bytes(), self.q.len()),
            (self.wide.as_bytes(), self.wide.len()),
            (self.preds.as_bytes(), self.preds.len()),
        ]
    }

    /// The 4 stream bytes at `at` (little endian); [`NO_PARENT`] past the end, which a
    /// checked store never reads.
    #[inline(always)]
    fn word(&self, at: usize) -> u32 {
        match self.preds.get(at..at + 4) {
            Some(b) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            None => NO_PARENT,
        }
    }

    /// The sphere of `slot`, exactly as it was encoded.
    #[inline(always)]
    pub(crate) fn sphere(&self, slot: u32) -> Sphere {
        let slot = slot as usize;
        let b = &self.blocks[slot / BLOCK];
        if let Some(w) = b.wide() {
            return self.wide[w * BLOCK + slot % BLOCK];
        }
        let q = self.q[slot];
        let s = self.step;
        Sphere {
            center: Vec3::new(
                b.origin[0] + f32::from(q[0]) * s,
                b.origin[1] + f32::from(q[1]) * s,
                b.origin[2] + f32::from(q[2]) * s,
            ),
            radius: f32::from(q[3]) * s,
        }
    }

    /// Slots `first..first + count` (`count <= 4`) decoded into `a` and their predecessors
    /// into `b` (a root's own sphere, its bit clear), as the wide kernels take them; returns
    /// the `has_b` mask. The common case, lanes inside one block of 16-bit offsets, reads
    /// the block header once and decodes each sphere with four SSE2 operations (the same
    /// `origin + q · step` as [`PointStore::sphere`], so the same bits).
    #[inline(always)]
    pub(crate) fn lanes(
        &self,
        first: u32,
        count: u32,
        a: &mut [Sphere; 4],
        b: &mut [Sphere; 4],
    ) -> u32 {
        let f = first as usize;
        let n = count as usize;
        let lane0 = f % BLOCK;
        let blk = &self.blocks[f / BLOCK];
        let mut has_b = 0;
        if blk.wide().is_some() || lane0 + n > BLOCK {
            for i in 0..n {
                let slot = first + i as u32;
                a[i] = self.sphere(slot);
                match self.parent(slot) {
                    NO_PARENT => b[i] = a[i],
                    p => {
                        b[i] = if i > 0 && p + 1 == slot {
                            a[i - 1]
                        } else {
                            self.sphere(p)
                        };
                        has_b |= 1 << i;
                    }
                }
            }
            return has_b;
        }
        let q = &self.q[f..f + n];
        decode4(q, blk.origin, self.step, a);
        // The predecessors without a branch on the codes ([`PointStore::pick`]); a root
        // decodes its own sphere, its bit clear.
        for (i, bi) in b.iter_mut().enumerate().take(n) {
            let (p, has) = self.pick(blk, first + i as u32, lane0 + i);
            *bi = self.sphere_fast(p);
            has_b |= u32::from(has) << i;
        }
        has_b
    }

    /// The predecessor slot of `slot` and whether it has one (a root gives itself and
    /// `false`), without a branch on its code ([`PointStore::pick`]).
    #[inline(always)]
    pub(crate) fn pred_fast(&self, slot: u32) -> (u32, bool) {
        self.pick(
            &self.blocks[slot as usize / BLOCK],
            slot,
            slot as usize % BLOCK,
        )
    }

    /// The predecessor of `slot`, lane `lane` of block `blk`, without a branch on its code
    /// (stream-var's leaves mix `PREV`, `NEAR` and `FAR` slots, whose branches the CPU
    /// mispredicted): every lane reads the 4 bytes at its entry and keeps what its code
    /// says ([`decode_pred`]). Returns the slot (a root's own) and whether there is one.
    #[inline(always)]
    fn pick(&self, blk: &Block, slot: u32, lane: usize) -> (u32, bool) {
        let p = self.pred_in(blk, slot, lane);
        let root = p == NO_PARENT;
        (if root { slot } else { p }, !root)
    }

    /// The predecessor of `slot`, lane `lane` of block `blk`, or [`NO_PARENT`]: the 4 bytes
    /// at its entry, kept as its code says ([`decode_pred`]).
    #[inline(always)]
    fn pred_in(&self, blk: &Block, slot: u32, lane: usize) -> u32 {
        let code = (blk.codes >> (2 * lane)) & 3;
        let w = self.word(blk.base as usize + entry_at(blk.codes, lane) as usize);
        decode_pred(code, slot, w)
    }

    /// [`PointStore::sphere`] with the decode of a block of 16-bit offsets in SSE2 ([`decode1`]:
    /// the same bits).
    #[inline(always)]
    pub(crate) fn sphere_fast(&self, slot: u32) -> Sphere {
        let s = slot as usize;
        let b = &self.blocks[s / BLOCK];
        if let Some(w) = b.wide() {
            return self.wide[w * BLOCK + s % BLOCK];
        }
        decode1(self.q[s], b.origin, self.step)
    }

    /// The bytes that [`PointStore::sphere`] and [`PointStore::parent`] read for `slot`, as
    /// `(array, byte offset in it, length)` with array 0 the blocks, 1 the offsets, 2 the
    /// wide spheres and 3 the predecessor stream: what a part read touches
    /// ([`super::part`]).
    pub(crate) fn footprint(&self, slot: u32, mut f: impl FnMut(usize, usize, usize)) {
        let slot = slot as usize;
        let b = &self.blocks[slot / BLOCK];
        let size = std::mem::size_of::<Block>();
        f(0, (slot / BLOCK) * size, size);
        match b.wide() {
            Some(w) => f(2, (w * BLOCK + slot % BLOCK) * 16, 16),
            None => f(1, slot * 8, 8),
        }
        let i = slot % BLOCK;
        f(3, (b.base + entry_at(b.codes, i)) as usize, 4);
    }

    /// The predecessor slot of `slot`, or [`NO_PARENT`].
    #[inline(always)]
    pub(crate) fn parent(&self, slot: u32) -> u32 {
        self.pred_in(
            &self.blocks[slot as usize / BLOCK],
            slot,
            slot as usize % BLOCK,
        )
    }

    /// Number of slots.
    pub(crate) fn len(&self) -> usize {
        self.q.len()
    }

    /// Blocks whose spheres are kept in `f32`.
    pub(crate) fn wide_blocks(&self) -> usize {
        self.wide.len() / BLOCK
    }

    /// Number of blocks.
    pub(crate) fn blocks(&self) -> usize {
        self.blocks.len()
    }

    /// The predecessors by code.
    pub(crate) fn counts(&self) -> Counts {
        self.counts
    }

    /// Bytes held (every array at its length).
    pub(crate) fn bytes(&self) -> usize {
        self.blocks.len() * std::mem::size_of::<Block>()
            + self.q.len() * 8
            + self.wide.len() * std::mem::size_of::<Sphere>()
            + self.preds.len()
    }

    /// Bytes of the arrays as allocated (a `Store` holds exactly its values).
    #[cfg(test)]
    pub(crate) fn capacity_bytes(&self) -> usize {
        self.parts().iter().map(|p| p.0.len()).sum()
    }
}

/// Where [`encode_block`] puts the predecessors that are not the previous slot: the stream
/// being written and the counts so far.
#[derive(Default)]
pub(crate) struct Predecessors {
    /// The next block's first slot.
    pub(crate) first: usize,
    /// The entries so far.
    pub(crate) stream: Vec<u8>,
    /// The codes so far.
    pub(crate) counts: Counts,
}

impl Predecessors {
    /// The stream with its [`PAD`], and the counts.
    pub(crate) fn finish(mut self) -> (Vec<u8>, Counts) {
        self.stream.extend_from_slice(&[0; PAD]);
        (self.stream, self.counts)
    }
}

/// Encodes one block of snapped `chunk` (multiples of `step`), its first slot `pred.first`:
/// `codes` yields per slot `None` (a root), `Some(None)` (the previous slot) or
/// `Some(Some(p))` (slot `p`: a near difference in 1 or 2 bytes when it fits, else the slot in
/// 4); the offsets go to `q` (one per slot), a block too wide for them to `wide`. Advances
/// `pred.first` past the block. Fails when the stream passes 4 GiB (the header's `u32`
/// offset).
pub(crate) fn encode_block(
    chunk: &[Sphere],
    codes: impl Iterator<Item = Option<Option<u32>>>,
    step: f32,
    q: &mut [[u16; 4]],
    wide: &mut Vec<Sphere>,
    pred: &mut Predecessors,
) -> Result<Block, String> {
    let inv = 1.0 / f64::from(step);
    let mut lo = [f32::INFINITY; 3];
    for s in chunk {
        for (a, l) in lo.iter_mut().enumerate() {
            *l = l.min(s.center[a]);
        }
    }
    // Offsets in steps, exact integers (every value is a multiple of the step).
    let steps = |v: f32, o: f32| (f64::from(v) - f64::from(o)) * inv;
    let fits = chunk.iter().all(|s| {
        (0..3).all(|a| steps(s.center[a], lo[a]) <= 65535.0) && f64::from(s.radius) * inv <= 65535.0
    });
    let base = u32::try_from(pred.stream.len()).map_err(|_| {
        format!(
            "more than 4 GiB of predecessor entries at slot {} (the block header's offset is 32 \
             bits)",
            pred.first
        )
    })?;
    let mut bits = 0u64;
    for (i, code) in codes.enumerate().take(chunk.len()) {
        let slot = pred.first + i;
        let p = match code {
            None => None,
            Some(None) => Some((slot as u32).wrapping_sub(1)),
            Some(p) => p,
        };
        let (c, bytes, len) = pred_code(slot, p);
        pred.stream.extend_from_slice(&bytes[..len]);
        pred.counts.add(c, p.unwrap_or(NO_PARENT));
        bits |= c << (2 * i);
    }
    pred.first += chunk.len();
    for (s, qs) in chunk.iter().zip(q.iter_mut()) {
        *qs = if fits {
            [
                steps(s.center.x, lo[0]) as u16,
                steps(s.center.y, lo[1]) as u16,
                steps(s.center.z, lo[2]) as u16,
                (f64::from(s.radius) * inv) as u16,
            ]
        } else {
            [0; 4]
        };
    }
    let origin = if fits {
        lo
    } else {
        let index = (wide.len() / BLOCK) as u32;
        wide.extend_from_slice(chunk);
        // A short last block is padded to a whole block.
        wide.resize(wide.len().next_multiple_of(BLOCK), Sphere::default());
        [f32::NAN, f32::from_bits(index), 0.0]
    };
    Ok(Block {
        origin,
        base,
        codes: bits,
    })
}

/// `origin + q · step` for one slot (radius `0 + r · step`): [`decode4`]'s operations.
#[inline(always)]
fn decode1(q: [u16; 4], origin: [f32; 3], step: f32) -> Sphere {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of the x86-64 baseline; the load reads `q` (8 bytes) and the
        // store writes one `Sphere` (16 bytes, `repr(C)`: x, y, z, radius).
        unsafe {
            let o = _mm_setr_ps(origin[0], origin[1], origin[2], 0.0);
            let v = _mm_loadl_epi64(q.as_ptr() as *const __m128i);
            let f = _mm_cvtepi32_ps(_mm_unpacklo_epi16(v, _mm_setzero_si128()));
            let d = _mm_add_ps(_mm_mul_ps(f, _mm_set1_ps(step)), o);
            let mut out = Sphere::default();
            _mm_storeu_ps(&mut out as *mut Sphere as *mut f32, d);
            out
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    Sphere {
        center: Vec3::new(
            origin[0] + f32::from(q[0]) * step,
            origin[1] + f32::from(q[1]) * step,
            origin[2] + f32::from(q[2]) * step,
        ),
        radius: f32::from(q[3]) * step,
    }
}

/// `origin + q · step` for up to four slots of one block (radius `0 + r · step`).
#[inline(always)]
fn decode4(q: &[[u16; 4]], origin: [f32; 3], step: f32, out: &mut [Sphere; 4]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of the x86-64 baseline; each load reads one `[u16; 4]` (8
        // bytes) and each store writes one `Sphere` (16 bytes, `repr(C)`: x, y, z, radius).
        unsafe {
            let o = _mm_setr_ps(origin[0], origin[1], origin[2], 0.0);
            let s = _mm_set1_ps(step);
            let zero = _mm_setzero_si128();
            for (qi, dst) in q.iter().zip(out.iter_mut()) {
                let v = _mm_loadl_epi64(qi.as_ptr() as *const __m128i);
                let f = _mm_cvtepi32_ps(_mm_unpacklo_epi16(v, zero));
                let d = _mm_add_ps(_mm_mul_ps(f, s), o);
                _mm_storeu_ps(dst as *mut Sphere as *mut f32, d);
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    for (qi, dst) in q.iter().zip(out.iter_mut()) {
        *dst = Sphere {
            center: Vec3::new(
                origin[0] + f32::from(qi[0]) * step,
                origin[1] + f32::from(qi[1]) * step,
                origin[2] + f32::from(qi[2]) * step,
            ),
            radius: f32::from(qi[3]) * step,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_testkit::Rng;

    #[test]
    fn step_is_the_ulp_of_the_largest_magnitude() {
        assert_eq!(step_for(1.0), f32::EPSILON);
        assert_eq!(step_for(1.5), f32::EPSILON);
        assert_eq!(step_for(2.0), 2.0 * f32::EPSILON);
        assert_eq!(step_for(1e4), 1e4f32.next_up() - 1e4);
        assert_eq!(step_for(0.0), 1.0);
        // Snapping moves a value by at most half a step and lands on the grid exactly.
        let s = step_for(1e4);
        for v in [1e4f32, -9999.123, 0.001, 5000.5] {
            let p = snap(v, s);
            assert!((p - v).abs() <= 0.5 * s);
            assert_eq!(
                f64::from(p) / f64::from(s),
                (f64::from(p) / f64::from(s)).round()
            );
        }
    }

    /// `lanes` against the spheres and predecessors, at every first slot and count.
    fn check_lanes(p: &PointStore, spheres: &[Sphere], parent: &[u32]) {
        let n = spheres.len();
        for first in 0..n {
            for count in 1..=(n - first).min(4) {
                let (mut a, mut b) = ([Sphere::default(); 4], [Sphere::default(); 4]);
                let has_b = p.lanes(first as u32, count as u32, &mut a, &mut b);
                for i in 0..count {
                    let slot = first + i;
                    let root = parent[slot] == NO_PARENT;
                    assert_eq!(a[i], spheres[slot], "slot {slot}");
                    assert_eq!(has_b >> i & 1, u32::from(!root), "slot {slot}");
                    let want = spheres[if root { slot } else { parent[slot] as usize }];
                    assert_eq!(b[i], want, "slot {slot}");
                }
            }
        }
    }

    /// Spheres and predecessors come back exactly: dense blocks, wide blocks (points far
    /// apart), a short last block, roots, runs and near predecessors.
    #[test]
    fn points_and_predecessors_round_trip() {
        let mut rng = Rng::new(3);
        let n = 5 * BLOCK + 7;
        let step = step_for(1000.0);
        let spheres: Vec<Sphere> = (0..n)
            .map(|i| {
                // Blocks 1 and 5 spread over the whole range (wide); the others are local.
                let spread = if i / BLOCK == 1 || i / BLOCK == 5 {
                    900.0
                } else {
                    0.01
                };
                let c = Vec3::splat(10.0 * (i / BLOCK) as f32) + rng.vec3() * spread;
                snap_sphere(Sphere::new(c, 0.001 * (i % 5) as f32), step)
            })
            .collect();
        let parent: Vec<u32> = (0..n)
            .map(|i| match i % 7 {
                0 => NO_PARENT,
                3 => ((i * 13) % n) as u32,
                5 => ((i + 150) % n) as u32,
                _ => i as u32 - 1,
            })
            .collect();
        let p = PointStore::encode(&spheres, &parent, step).unwrap();
        assert_eq!(p.wide_blocks(), 2);
        let c = p.counts();
        assert_eq!(c.explicit, 0, "every predecessor is within 32767 slots");
        assert_eq!(c.roots, parent.iter().filter(|&&q| q == NO_PARENT).count());
        assert_eq!(
            c.near1 + c.near2,
            parent
                .iter()
                .enumerate()
                .filter(|&(i, &q)| q != NO_PARENT && q as usize + 1 != i)
                .count()
        );
        assert!(c.near1 > 0 && c.near2 > 0, "{c:?}");
        for i in 0..n {
            assert_eq!(p.sphere(i as u32), spheres[i], "slot {i}");
            assert_eq!(p.parent(i as u32), parent[i], "slot {i}");
        }
        check_lanes(&p, &spheres, &parent);
        // Read back from its own arrays, the store passes the checks with the same counts.
        let again = PointStore::from_parts(
            step,
            p.blocks.clone(),
            p.q.clone(),
            p.wide.clone(),
            p.preds.clone(),
        )
        .unwrap();
        assert_eq!(again.counts(), c);
    }

    /// Runs only (roots and previous slots: the stream holds only the roots' 4-byte
    /// entries): `lanes` still gives every sphere and predecessor, at every offset and across
    /// block ends (the branch-free predecessor pick of the common case), and the last slot
    /// reads its 4 bytes inside the padding.
    #[test]
    fn lanes_of_runs() {
        let n = 3 * BLOCK + 5;
        let step = step_for(1.0);
        let spheres: Vec<Sphere> = (0..n)
            .map(|i| snap_sphere(Sphere::new(Vec3::splat(i as f32 * 1e-6), 2e-5), step))
            .collect();
        let parent: Vec<u32> = (0..n)
            .map(|i| if i % 9 == 0 { NO_PARENT } else { i as u32 - 1 })
            .collect();
        let p = PointStore::encode(&spheres, &parent, step).unwrap();
        let c = p.counts();
        assert_eq!(
            (c.explicit, c.near1, c.near2, p.wide_blocks()),
            (0, 0, 0, 0)
        );
        assert_eq!(p.preds.len(), 4 * c.roots + PAD);
        check_lanes(&p, &spheres, &parent);
    }

    /// Each code at both ends of its reach: ±127 and ±128 (one byte or two), ±32767 and
    /// ±32768 (two bytes or the slot), on either side; all come back through `parent`,
    /// `lanes` and the checks, and a damaged entry is refused.
    #[test]
    fn near_and_far_predecessors() {
        let n = 3 * 32768 + 5;
        let step = step_for(1.0);
        let spheres: Vec<Sphere> = (0..n)
            .map(|i| {
                snap_sphere(
                    Sphere::new(Vec3::splat((i % 100) as f32 * 1e-4), 1e-4),
                    step,
                )
            })
            .collect();
        let away = |i: usize, d: i64| ((i as i64 + d).rem_euclid(n as i64)) as u32;
        let parent: Vec<u32> = (0..n)
            .map(|i| match i % 11 {
                0 => NO_PARENT,
                1 => i as u32 - 1,
                2 => away(i, 40_000),
                3 => away(i, 127),
                4 => away(i, -127),
                5 => away(i, 128),
                6 => away(i, -128),
                7 => away(i, 32767),
                8 => away(i, -32767),
                9 => away(i, 32768),
                _ => away(i, -32768),
            })
            .collect();
        let p = PointStore::encode(&spheres, &parent, step).unwrap();
        let (mut want, mut prev) = (Counts::default(), 0);
        for (i, &q) in parent.iter().enumerate() {
            let d = i64::from(q) - i as i64;
            match q {
                NO_PARENT => want.roots += 1,
                _ if d == -1 => prev += 1,
                _ if (-128..128).contains(&d) => want.near1 += 1,
                _ if (-32768..32768).contains(&d) => want.near2 += 1,
                _ => want.explicit += 1,
            }
        }
        want.prev = prev;
        assert_eq!(p.counts(), want);
        assert!(want.near1 > n / 11 && want.near2 > n / 11 && want.explicit > n / 11);
        assert_eq!(
            p.preds.len(),
            want.near1 + 2 * want.near2 + 4 * (want.explicit + want.roots) + PAD
        );
        for (i, &q) in parent.iter().enumerate() {
            assert_eq!(p.parent(i as u32), q, "slot {i}");
        }
        for first in (0..n).step_by(3) {
            let count = (n - first).min(4);
            let (mut a, mut b) = ([Sphere::default(); 4], [Sphere::default(); 4]);
            let has_b = p.lanes(first as u32, count as u32, &mut a, &mut b);
            for (i, (bi, &ps)) in b.iter().zip(&parent[first..first + count]).enumerate() {
                let root = ps == NO_PARENT;
                assert_eq!(has_b >> i & 1, u32::from(!root));
                if !root {
                    assert_eq!(*bi, spheres[ps as usize], "slot {}", first + i);
                }
            }
        }
        let damaged = |blocks: Vec<Block>, preds: Vec<u8>| {
            PointStore::from_parts(
                step,
                blocks.into(),
                p.q.clone(),
                p.wide.clone(),
                preds.into(),
            )
            .err()
            .expect("refused")
        };
        let (blocks, stream) = (p.blocks.to_vec(), p.preds.to_vec());
        // Slot 2's entry (the first after slot 0's root) is its slot, 4 bytes: past the end.
        assert_eq!(parent[2], 40_002);
        let mut s = stream.clone();
        s[4..8].copy_from_slice(&(n as u32).to_le_bytes());
        let e = damaged(blocks.clone(), s);
        assert!(e.contains("slot 2: explicit predecessor"), "{e}");
        // Slot 3's one byte (+127) sent below slot 0.
        assert_eq!(stream[8], 127);
        let mut s = stream.clone();
        s[8] = i8::MIN as u8;
        let e = damaged(blocks.clone(), s);
        assert!(e.contains("slot 3: near predecessor -125"), "{e}");
        // The padding cut: the last block's entries reach past the end.
        let e = damaged(blocks.clone(), stream[..stream.len() - 1].to_vec());
        assert!(e.contains("predecessor entries"), "{e}");
        // A wide index past the wide table.
        let mut bl = blocks.clone();
        let k = p.wide_blocks();
        bl[5].origin = [f32::NAN, f32::from_bits(k as u32), 0.0];
        let e = damaged(bl, stream.clone());
        assert!(
            e.contains(&format!("point block 5: wide block {k} out of range")),
            "{e}"
        );
        // The previous slot at slot 0.
        let mut bl = blocks.clone();
        bl[0].codes &= !3;
        let e = damaged(bl, stream.clone());
        assert!(e.contains("slot 0 has the previous slot"), "{e}");
    }
}
