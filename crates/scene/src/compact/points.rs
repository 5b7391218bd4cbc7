//! The spheres on the global grid and the predecessors, 8 bytes per point plus 1 byte of block
//! header (module docs of `compact`).
//!
//! Slots are grouped in blocks of [`BLOCK`] consecutive slots. A block holds an origin on the
//! grid, and each slot three 16-bit offsets and a 16-bit radius in grid steps: centre
//! `origin + q · step`, radius `r · step`. `q · step` is exact (a 16-bit integer times a power
//! of two), and the sum is a multiple of `step` no larger than the largest coordinate, so it is
//! an `f32` and the addition is exact too: the decoded sphere is the snapped sphere, bit for bit.
//! A block whose offsets or radii do not fit in 16 bits (points farther apart than 65535 steps)
//! keeps its snapped spheres in `f32` in a side table instead ("wide" blocks; counted in the
//! bytes, and rare: [`PointStore::wide_blocks`]).
//!
//! Predecessors: 2 bits per slot in the block header, `ROOT` (none), `PREV` (slot − 1, the common
//! case inside a run of one polyline), `NEAR` (a slot within ±32767 of this one: the signed
//! 16-bit difference is stored in the near table) or `EXPLICIT` (the slot is stored in the
//! exception table, 4 bytes). The header gives the index of the block's first near and first
//! explicit entry; the rank within the block is a popcount of the codes below. `NEAR` is what
//! dense scenes need: where parallel lines share leaves, a leaf rarely holds two consecutive
//! links of one line, but the predecessor lies in a leaf nearby in slot order (the tree is
//! spatial): on stream-var 50M, 43.4M of the 49.2M such predecessors are near (docs/benchmarks.md).

use gtubes_math::{Plain, Sphere, Store, Vec3};
use gtubes_tubes::NO_PARENT;

/// Slots per block.
pub const BLOCK: usize = 32;

const ROOT: u64 = 0;
const PREV: u64 = 1;
const EXPLICIT: u64 = 2;
const NEAR: u64 = 3;

/// The low bit of every 2-bit code.
const LO: u64 = 0x5555_5555_5555_5555;

/// Ranks of lane `i` among the `EXPLICIT` and among the `NEAR` codes below it, from two
/// popcounts: the codes with the high bit set (`EXPLICIT` or `NEAR`) and those with both bits
/// set (`NEAR`).
#[inline(always)]
fn ranks(codes: u64, i: usize) -> (u32, u32) {
    let below = codes & ((1u64 << (2 * i)) - 1);
    let high = below >> 1 & LO;
    let near = (below & high).count_ones();
    (high.count_ones() - near, near)
}

/// The predecessor slot of a `NEAR` code: `slot + delta`.
#[inline(always)]
fn near_slot(slot: u32, delta: i16) -> u32 {
    slot.wrapping_add(delta as i32 as u32)
}

/// The near table's difference for predecessor `p` of `slot`, when it fits in 16 bits.
pub(crate) fn near_delta(slot: usize, p: u32) -> Option<i16> {
    i16::try_from(i64::from(p) - slot as i64).ok()
}

/// The header of [`BLOCK`] slots: 32 bytes.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(crate) struct Block {
    /// Grid origin of the block's offsets (a multiple of the step).
    origin: [f32; 3],
    /// Index in the exception table of the block's first `EXPLICIT` slot.
    exc_base: u32,
    /// 2 bits per slot: `ROOT`, `PREV`, `EXPLICIT` or `NEAR`.
    codes: u64,
    /// Index of the block in the wide table, or `u32::MAX` when its offsets fit in 16 bits.
    wide: u32,
    /// Index in the near table of the block's first `NEAR` slot.
    near_base: u32,
}

const _: () = assert!(std::mem::size_of::<Block>() == 32);

// SAFETY: `repr(C)`, 32 bytes of `f32`, `u32` and `u64` fields in that order without padding
// (asserted above), no invalid bit patterns.
unsafe impl Plain for Block {}

/// The points of a compact scene, in slot order.
pub(crate) struct PointStore {
    step: f32,
    blocks: Store<Block>,
    q: Store<[u16; 4]>,
    wide: Store<Sphere>,
    exceptions: Store<u32>,
    near: Store<u16>,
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
    pub(crate) fn encode(spheres: &[Sphere], parent: &[u32], step: f32) -> PointStore {
        assert_eq!(spheres.len(), parent.len());
        let n = spheres.len();
        let mut blocks = Vec::with_capacity(n.div_ceil(BLOCK));
        let mut q = vec![[0u16; 4]; n];
        let mut wide = Vec::new();
        let mut exceptions = Vec::new();
        let mut near = Vec::new();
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
                &mut Predecessors {
                    first,
                    explicit: &mut exceptions,
                    near: &mut near,
                },
            ));
        }
        let store = PointStore {
            step,
            blocks: blocks.into(),
            q: q.into(),
            wide: wide.into(),
            exceptions: exceptions.into(),
            near: near.into(),
        };
        debug_assert!((0..n).all(|i| store.sphere(i as u32) == spheres[i]));
        store
    }

    /// The store of arrays read back (from a file): [`PointStore::validate`] must pass
    /// before any query.
    pub(crate) fn from_parts(
        step: f32,
        blocks: Store<Block>,
        q: Store<[u16; 4]>,
        wide: Store<Sphere>,
        exceptions: Store<u32>,
        near: Store<u16>,
    ) -> PointStore {
        PointStore {
            step,
            blocks,
            q,
            wide,
            exceptions,
            near,
        }
    }

    /// The arrays as bytes, in the file's order: blocks, offsets, wide spheres, exceptions,
    /// near differences.
    pub(crate) fn parts(&self) -> [(&[u8], usize); 5] {
        [
            (self.blocks.as_bytes(), self.blocks.len()),
            (self.q.as_bytes(), self.q.len()),
            (self.wide.as_bytes(), self.wide.len()),
            (self.exceptions.as_bytes(), self.exceptions.len()),
            (self.near.as_bytes(), self.near.len()),
        ]
    }

    /// Checks what the queries index with: one block per [`BLOCK`] slots, every wide block
    /// inside the wide table, every block's exceptions and near differences inside their
    /// tables, each exception a slot and each near difference landing on a slot, no `PREV` at
    /// slot 0. Returns the number of links (slots with a predecessor). Reads the block headers,
    /// the exception table and the near table.
    pub(crate) fn validate(&self) -> Result<usize, String> {
        let n = self.q.len();
        if self.blocks.len() != n.div_ceil(BLOCK) {
            return Err(format!(
                "{} point blocks for {n} points (expected {})",
                self.blocks.len(),
                n.div_ceil(BLOCK)
            ));
        }
        if !self.wide.len().is_multiple_of(BLOCK) {
            return Err(format!(
                "{} wide spheres, not whole blocks of {BLOCK}",
                self.wide.len()
            ));
        }
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(format!("grid step {} is not a positive number", self.step));
        }
        let wide_blocks = self.wide.len() / BLOCK;
        if n > 0 && self.blocks[0].codes & 3 == PREV {
            return Err("slot 0 has the previous slot as predecessor".into());
        }
        // Per block, in parallel: the codes of its lanes by bit tricks (low and high bit of
        // each 2-bit code), the wide index, the exception and near ranges, the near slots.
        let check = |b: usize, blk: &Block| -> Result<usize, String> {
            let lanes = (n - b * BLOCK).min(BLOCK);
            let mask = if lanes == BLOCK {
                u64::MAX
            } else {
                (1u64 << (2 * lanes)) - 1
            };
            let (lo, hi) = (blk.codes & mask & LO, (blk.codes & mask) >> 1 & LO);
            if blk.wide != u32::MAX && blk.wide as usize >= wide_blocks {
                return Err(format!(
                    "point block {b}: wide block {} out of range ({wide_blocks} wide blocks)",
                    blk.wide
                ));
            }
            let explicit = u64::from((!lo & hi).count_ones());
            if u64::from(blk.exc_base) + explicit > self.exceptions.len() as u64 {
                return Err(format!(
                    "point block {b}: exceptions {}..{} out of range ({} stored)",
                    blk.exc_base,
                    u64::from(blk.exc_base) + explicit,
                    self.exceptions.len()
                ));
            }
            let near = u64::from((lo & hi).count_ones());
            if u64::from(blk.near_base) + near > self.near.len() as u64 {
                return Err(format!(
                    "point block {b}: near predecessors {}..{} out of range ({} stored)",
                    blk.near_base,
                    u64::from(blk.near_base) + near,
                    self.near.len()
                ));
            }
            let mut m = lo & hi;
            let mut k = blk.near_base as usize;
            while m != 0 {
                let i = m.trailing_zeros() as usize / 2;
                m &= m - 1;
                let p = (b * BLOCK + i) as i64 + i64::from(self.near[k] as i16);
                k += 1;
                if p < 0 || p >= n as i64 {
                    return Err(format!(
                        "point block {b}, slot {i}: near predecessor {p} out of range ({n} \
                         points)"
                    ));
                }
            }
            Ok((lo | hi).count_ones() as usize)
        };
        use rayon::prelude::*;
        let links = self
            .blocks
            .par_chunks(4096)
            .enumerate()
            .map(|(c, chunk)| {
                chunk.iter().enumerate().try_fold(0usize, |acc, (j, blk)| {
                    Ok::<usize, String>(acc + check(c * 4096 + j, blk)?)
                })
            })
            .try_reduce(|| 0, |a, b| Ok(a + b))?;
        if let Some(i) = self
            .exceptions
            .par_iter()
            .position_first(|&p| p as usize >= n)
        {
            return Err(format!(
                "explicit predecessor {i}: slot {} out of range ({n} points)",
                self.exceptions[i]
            ));
        }
        Ok(links)
    }

    /// The sphere of `slot`, exactly as it was encoded.
    #[inline(always)]
    pub(crate) fn sphere(&self, slot: u32) -> Sphere {
        let slot = slot as usize;
        let b = &self.blocks[slot / BLOCK];
        if b.wide != u32::MAX {
            return self.wide[b.wide as usize * BLOCK + slot % BLOCK];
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
        if blk.wide != u32::MAX || lane0 + n > BLOCK {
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
    /// (stream-var's leaves mix `PREV`, `NEAR` and `EXPLICIT` slots, whose branches the CPU
    /// mispredicted): the lane reads its candidate exception and near difference (the entry
    /// at its rank, or entry 0 for the lanes of other codes, so a read in the table's range)
    /// and picks its predecessor slot out of the four ([`ranks`]). Returns the slot (a root's
    /// own) and whether there is one.
    #[inline(always)]
    fn pick(&self, blk: &Block, slot: u32, lane: usize) -> (u32, bool) {
        let codes = blk.codes;
        let code = (codes >> (2 * lane)) & 3;
        let (explicit_rank, near_rank) = ranks(codes, lane);
        let ei = if code == EXPLICIT {
            (blk.exc_base + explicit_rank) as usize
        } else {
            0
        };
        let ni = if code == NEAR {
            (blk.near_base + near_rank) as usize
        } else {
            0
        };
        let e = self.exceptions.get(ei).copied().unwrap_or(slot);
        let d = self.near.get(ni).copied().unwrap_or(0) as i16;
        let p = [slot, slot.wrapping_sub(1), e, near_slot(slot, d)][code as usize];
        (p, code != ROOT)
    }

    /// [`PointStore::sphere`] with the decode of a block of 16-bit offsets in SSE2 ([`decode1`]:
    /// the same bits).
    #[inline(always)]
    pub(crate) fn sphere_fast(&self, slot: u32) -> Sphere {
        let s = slot as usize;
        let b = &self.blocks[s / BLOCK];
        if b.wide != u32::MAX {
            return self.wide[b.wide as usize * BLOCK + s % BLOCK];
        }
        decode1(self.q[s], b.origin, self.step)
    }

    /// The bytes that [`PointStore::sphere`] and [`PointStore::parent`] read for `slot`, as
    /// `(array, byte offset in it, length)` with array 0 the blocks, 1 the offsets, 2 the
    /// wide spheres, 3 the exceptions and 4 the near differences: what a part read touches
    /// ([`super::part`]).
    pub(crate) fn footprint(&self, slot: u32, mut f: impl FnMut(usize, usize, usize)) {
        let slot = slot as usize;
        let b = &self.blocks[slot / BLOCK];
        f(0, (slot / BLOCK) * std::mem::size_of::<Block>(), 32);
        if b.wide != u32::MAX {
            f(2, (b.wide as usize * BLOCK + slot % BLOCK) * 16, 16);
        } else {
            f(1, slot * 8, 8);
        }
        let i = slot % BLOCK;
        match (b.codes >> (2 * i)) & 3 {
            EXPLICIT => f(3, (b.exc_base + ranks(b.codes, i).0) as usize * 4, 4),
            NEAR => f(4, (b.near_base + ranks(b.codes, i).1) as usize * 2, 2),
            _ => {}
        }
    }

    /// The predecessor slot of `slot`, or [`NO_PARENT`].
    #[inline(always)]
    pub(crate) fn parent(&self, slot: u32) -> u32 {
        let i = slot as usize % BLOCK;
        let b = &self.blocks[slot as usize / BLOCK];
        match (b.codes >> (2 * i)) & 3 {
            ROOT => NO_PARENT,
            PREV => slot - 1,
            EXPLICIT => self.exceptions[(b.exc_base + ranks(b.codes, i).0) as usize],
            _ => near_slot(
                slot,
                self.near[(b.near_base + ranks(b.codes, i).1) as usize] as i16,
            ),
        }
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

    /// Predecessors stored explicitly (4 bytes each).
    pub(crate) fn exceptions(&self) -> usize {
        self.exceptions.len()
    }

    /// Predecessors stored as 16-bit differences.
    pub(crate) fn near(&self) -> usize {
        self.near.len()
    }

    /// Bytes held (every array at its length).
    pub(crate) fn bytes(&self) -> usize {
        self.blocks.len() * std::mem::size_of::<Block>()
            + self.q.len() * 8
            + self.wide.len() * std::mem::size_of::<Sphere>()
            + self.exceptions.len() * 4
            + self.near.len() * 2
    }

    /// Bytes of the arrays as allocated (a `Store` holds exactly its values).
    #[cfg(test)]
    pub(crate) fn capacity_bytes(&self) -> usize {
        self.parts().iter().map(|p| p.0.len()).sum()
    }
}

/// Where [`encode_block`] puts the predecessors that are not the previous slot.
pub(crate) struct Predecessors<'a> {
    /// The block's first slot.
    pub(crate) first: usize,
    /// The exception table (4-byte slots).
    pub(crate) explicit: &'a mut Vec<u32>,
    /// The near table (16-bit differences, two's complement).
    pub(crate) near: &'a mut Vec<u16>,
}

/// Encodes one block of snapped `chunk` (multiples of `step`): `codes` yields per slot `None`
/// (a root), `Some(None)` (the previous slot) or `Some(Some(p))` (slot `p`: a near difference
/// when it fits in 16 bits, else an exception); the offsets go to `q` (one per slot), a block
/// too wide for them to `wide`.
pub(crate) fn encode_block(
    chunk: &[Sphere],
    codes: impl Iterator<Item = Option<Option<u32>>>,
    step: f32,
    q: &mut [[u16; 4]],
    wide: &mut Vec<Sphere>,
    pred: &mut Predecessors<'_>,
) -> Block {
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
    let mut bits = 0u64;
    let exc_base = pred.explicit.len() as u32;
    let near_base = pred.near.len() as u32;
    for (i, code) in codes.enumerate().take(chunk.len()) {
        let c = match code {
            None => ROOT,
            Some(None) => PREV,
            Some(Some(p)) => match near_delta(pred.first + i, p) {
                Some(d) => {
                    pred.near.push(d as u16);
                    NEAR
                }
                None => {
                    pred.explicit.push(p);
                    EXPLICIT
                }
            },
        };
        bits |= c << (2 * i);
    }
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
    let wide_index = if fits {
        u32::MAX
    } else {
        let index = (wide.len() / BLOCK) as u32;
        wide.extend_from_slice(chunk);
        // A short last block is padded to a whole block.
        wide.resize(wide.len().next_multiple_of(BLOCK), Sphere::default());
        index
    };
    Block {
        origin: lo,
        exc_base,
        codes: bits,
        wide: wide_index,
        near_base,
    }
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

    /// Spheres and predecessors come back exactly: dense blocks, wide blocks (points far
    /// apart), a short last block, roots, runs and explicit predecessors.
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
                _ => i as u32 - 1,
            })
            .collect();
        let p = PointStore::encode(&spheres, &parent, step);
        assert_eq!(p.wide_blocks(), 2);
        assert_eq!(p.exceptions(), 0, "every predecessor is within 32767 slots");
        assert_eq!(
            p.near(),
            parent
                .iter()
                .enumerate()
                .filter(|&(i, &q)| q != NO_PARENT && q as usize + 1 != i)
                .count()
        );
        for i in 0..n {
            assert_eq!(p.sphere(i as u32), spheres[i], "slot {i}");
            assert_eq!(p.parent(i as u32), parent[i], "slot {i}");
        }
        // The four-lane decode gives the same spheres and predecessors, at every offset.
        for first in 0..n {
            let count = (n - first).min(1 + first % 4);
            let (mut a, mut b) = ([Sphere::default(); 4], [Sphere::default(); 4]);
            let has_b = p.lanes(first as u32, count as u32, &mut a, &mut b);
            for i in 0..count {
                let slot = first + i;
                assert_eq!(a[i], spheres[slot], "slot {slot}");
                let root = parent[slot] == NO_PARENT;
                assert_eq!(has_b >> i & 1, u32::from(!root));
                let want = if root {
                    spheres[slot]
                } else {
                    spheres[parent[slot] as usize]
                };
                assert_eq!(b[i], want, "slot {slot}");
            }
        }
    }

    /// Runs only (roots and previous slots, both tables empty, so every lane's table reads
    /// fall back): `lanes` still gives every sphere and predecessor, at every offset and
    /// across block ends (the branch-free predecessor pick of the common case).
    #[test]
    fn lanes_without_tables() {
        let n = 3 * BLOCK + 5;
        let step = step_for(1.0);
        let spheres: Vec<Sphere> = (0..n)
            .map(|i| snap_sphere(Sphere::new(Vec3::splat(i as f32 * 1e-6), 2e-5), step))
            .collect();
        let parent: Vec<u32> = (0..n)
            .map(|i| if i % 9 == 0 { NO_PARENT } else { i as u32 - 1 })
            .collect();
        let p = PointStore::encode(&spheres, &parent, step);
        assert_eq!((p.exceptions(), p.near(), p.wide_blocks()), (0, 0, 0));
        for first in 0..n {
            for count in 1..=(n - first).min(4) {
                let (mut a, mut b) = ([Sphere::default(); 4], [Sphere::default(); 4]);
                let has_b = p.lanes(first as u32, count as u32, &mut a, &mut b);
                for i in 0..count {
                    let slot = first + i;
                    let root = parent[slot] == NO_PARENT;
                    assert_eq!(a[i], spheres[slot], "slot {slot}");
                    assert_eq!(has_b >> i & 1, u32::from(!root), "slot {slot}");
                    let want = spheres[if root { slot } else { slot - 1 }];
                    assert_eq!(b[i], want, "slot {slot}");
                }
            }
        }
    }

    /// Predecessors farther than 16 bits reach go to the exception table, the others to the
    /// near table (both limits, ±32767 and ±32768, on either side), and all come back through
    /// `parent`, `lanes` and the checks; a damaged exception or near entry is refused.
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
        let parent: Vec<u32> = (0..n)
            .map(|i| match i % 6 {
                0 => NO_PARENT,
                1 => i as u32 - 1,
                2 => (i + 40_000) as u32 % n as u32,
                3 if i >= 32767 => (i - 32767) as u32,
                3 => i as u32 + 32767,
                4 if i >= 32768 => (i - 32768) as u32,
                _ => ((i + 32768) % n) as u32,
            })
            .collect();
        let p = PointStore::encode(&spheres, &parent, step);
        let far = (0..n)
            .filter(|&i| {
                parent[i] != NO_PARENT
                    && parent[i] as usize + 1 != i
                    && near_delta(i, parent[i]).is_none()
            })
            .count();
        assert!(
            far > n / 4 && p.near() > n / 10,
            "{far} far, {} near",
            p.near()
        );
        assert_eq!(p.exceptions(), far);
        assert_eq!(
            p.validate().unwrap(),
            parent.iter().filter(|&&q| q != NO_PARENT).count()
        );
        for (i, &want) in parent.iter().enumerate() {
            assert_eq!(p.parent(i as u32), want, "slot {i}");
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
        let damaged = |exc: Vec<u32>, near: Vec<u16>| {
            PointStore::from_parts(
                step,
                p.blocks.clone(),
                p.q.clone(),
                p.wide.clone(),
                exc.into(),
                near.into(),
            )
            .validate()
            .unwrap_err()
        };
        let mut exc = p.exceptions.to_vec();
        exc[7] = n as u32;
        assert!(damaged(exc, p.near.to_vec()).contains("explicit predecessor 7"));
        let mut near = p.near.to_vec();
        // The first near entry is slot 3's (+32767): sent below slot 0.
        assert_eq!(near[0], 32767);
        near[0] = i16::MIN as u16;
        assert!(damaged(p.exceptions.to_vec(), near).contains("slot 3: near predecessor -32765"));
        let short = p.near[..p.near.len() - 1].to_vec();
        assert!(damaged(p.exceptions.to_vec(), short).contains("near predecessors"));
    }
}
