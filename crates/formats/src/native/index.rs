//! The brick index of a `.gtubes` file (format 1.1): the per-point array `index/chunks`
//! (`|u1` x 1, N bytes) whose first bytes hold a table of the chunks of K consecutive points,
//! each with the box of its links and one CRC-32 per covered per-point array over the chunk's
//! bytes, so a data-parallel rank can read only the chunks near its brick
//! ([`super::partial::NativeIndex`]). The byte layout is `docs/native-format.md`, section
//! "The brick index (1.1)"; all integers and floats little-endian:
//!
//! ```text
//! 0   u8[8]  magic "GTIDX\0\0\x01"
//! 8   u32    version (1)
//! 12  u32    K, points per chunk: a power of two, at least 256
//! 16  u64    C, chunks: ceil(N / K)
//! 24  u32    A, covered arrays: every per-point array of the TOC but this one
//! 28  u32    stats flags: bit 0 centroid, bit 1 outline
//! 32  u32    R, outline runs (0 without bit 1)
//! 36  u32    points per outline run (0 without bit 1)
//! 40  f64[3] centroid of the points' centres (0 without bit 0)
//! 64  u32[A] TOC positions of the covered arrays, in TOC order; zero padding to 8 bytes
//! ..  C records of 24 + 4A bytes: f32[6] box (min xyz, max xyz), u32[A] chunk CRCs
//! ..  R records of 24 bytes: f32[6] box of an outline run's spheres (min xyz, max xyz)
//! T   u32    CRC-32 of bytes 0..T
//! ..  zero to N
//! ```

use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_tubes::NO_PARENT;

/// The index array's name.
pub(crate) const INDEX: &str = "index/chunks";
/// The table's first 8 bytes.
pub(crate) const INDEX_MAGIC: &[u8; 8] = b"GTIDX\0\0\x01";
/// The smallest chunk.
pub(crate) const MIN_CHUNK: u64 = 256;
/// No index for fewer points.
pub(crate) const MIN_POINTS: u64 = 1024;
/// Stats flag: the centroid is stored.
pub(crate) const STAT_CENTROID: u32 = 1;
/// Stats flag: the outline runs are stored.
pub(crate) const STAT_OUTLINE: u32 = 2;
/// The camera's outline keeps each sphere up to this many points, runs beyond
/// (`gtubes_render::OUTLINE_SPHERES`, checked equal in the request crate's tests).
pub const OUTLINE_SPHERES: u64 = 1 << 16;

/// The fixed part of the table.
pub(crate) const FIXED: u64 = 64;

/// The points of each outline run and the number of runs for `n` points (0, 0 when the
/// outline is the spheres themselves), as `Fit::outline` splits them.
pub fn outline_runs(n: u64) -> (u64, u64) {
    if n <= OUTLINE_SPHERES {
        return (0, 0);
    }
    let run = n.div_ceil(OUTLINE_SPHERES / 8);
    (run, n.div_ceil(run))
}

/// The shape of an index: chunk size, chunk count, covered arrays, outline runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shape {
    pub(crate) k: u64,
    pub(crate) chunks: u64,
    pub(crate) covered: u64,
    pub(crate) run: u64,
    pub(crate) runs: u64,
}

impl Shape {
    /// The bytes before the chunk records.
    pub(crate) fn records_at(&self) -> u64 {
        (FIXED + 4 * self.covered).next_multiple_of(8)
    }

    pub(crate) fn record_len(&self) -> u64 {
        24 + 4 * self.covered
    }

    /// Where the outline records start.
    pub(crate) fn outline_at(&self) -> u64 {
        self.records_at() + self.chunks * self.record_len()
    }

    /// T: where the table's CRC lies.
    pub(crate) fn crc_at(&self) -> u64 {
        self.outline_at() + 24 * self.runs
    }

    /// The shape for `n` points and `covered` arrays (the K rule: the smallest power of two
    /// from 256 whose table fits the N bytes), or `None`: no index below [`MIN_POINTS`]
    /// points or when none fits.
    /// With the outline runs when they fit (beyond ~200k points they always do), else
    /// without (a reader then takes the outline from the spheres, a few MB at most).
    pub(crate) fn for_points(n: u64, covered: u64) -> Option<Shape> {
        if n < MIN_POINTS {
            return None;
        }
        let (run, runs) = outline_runs(n);
        Shape::fitting(n, covered, run, runs).or_else(|| Shape::fitting(n, covered, 0, 0))
    }

    fn fitting(n: u64, covered: u64, run: u64, runs: u64) -> Option<Shape> {
        let mut k = MIN_CHUNK;
        while k <= n {
            let s = Shape {
                k,
                chunks: n.div_ceil(k),
                covered,
                run,
                runs,
            };
            if s.crc_at() + 4 <= n {
                return Some(s);
            }
            k *= 2;
        }
        None
    }
}

/// A covered array: its TOC position and bytes per point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Covered {
    pub(crate) toc: u32,
    pub(crate) bytes_per_point: u64,
}

/// Makes an index as the arrays go by: the spheres and predecessors for the boxes and the
/// statistics ([`IndexBuilder::points`]), each covered array's bytes in file order for the
/// chunk CRCs ([`IndexBuilder::bytes`]).
pub(crate) struct IndexBuilder {
    pub(crate) shape: Shape,
    covered: Vec<Covered>,
    boxes: Vec<Aabb>,
    crcs: Vec<Vec<crc32fast::Hasher>>,
    /// Bytes of each covered array fed so far.
    fed: Vec<u64>,
    sum: [f64; 3],
    points_seen: u64,
    runs: Vec<(Vec3, Vec3)>,
}

impl IndexBuilder {
    /// `None` when `n` points get no index.
    pub(crate) fn new(n: u64, covered: Vec<Covered>) -> Option<IndexBuilder> {
        let shape = Shape::for_points(n, covered.len() as u64)?;
        let c = shape.chunks as usize;
        Some(IndexBuilder {
            crcs: covered
                .iter()
                .map(|_| vec![crc32fast::Hasher::new(); c])
                .collect(),
            fed: vec![0; covered.len()],
            covered,
            boxes: vec![Aabb::EMPTY; c],
            sum: [0.0; 3],
            points_seen: 0,
            runs: Vec::with_capacity(shape.runs as usize),
            shape,
        })
    }

    /// The next points in file order (the first is point `first`): `sphere(i, p)` gives the
    /// sphere of predecessor `p` of point `i` (any point of the file; `None` when it is not
    /// known yet, then [`IndexBuilder::link`] must be called for point `i` later).
    pub(crate) fn points(
        &mut self,
        first: u64,
        spheres: &[Sphere],
        parent: &[u32],
        mut sphere: impl FnMut(u64, u32) -> Option<Sphere>,
    ) {
        debug_assert_eq!(first, self.points_seen);
        for (j, (&s, &p)) in spheres.iter().zip(parent).enumerate() {
            let i = first + j as u64;
            let pred = if p == NO_PARENT {
                None
            } else {
                match sphere(i, p) {
                    Some(q) => Some(q),
                    None => {
                        // Only the point's own sphere now; the caller adds the link later.
                        self.link(i, s, None);
                        self.account(s);
                        continue;
                    }
                }
            };
            self.link(i, s, pred);
            self.account(s);
        }
    }

    /// Adds the box of the link of point `i` to its chunk's.
    pub(crate) fn link(&mut self, i: u64, s: Sphere, pred: Option<Sphere>) {
        let c = (i / self.shape.k) as usize;
        self.boxes[c] = self.boxes[c].union(&gtubes_geom::link_bounds(s, pred));
    }

    /// The centroid's sum and the outline runs, in file order (the sums `Fit::outline` and
    /// the camera's centroid make, in the same order).
    fn account(&mut self, s: Sphere) {
        let c = s.center;
        self.sum = [
            self.sum[0] + c.x as f64,
            self.sum[1] + c.y as f64,
            self.sum[2] + c.z as f64,
        ];
        if self.shape.run > 0 {
            if self.points_seen.is_multiple_of(self.shape.run) {
                self.runs
                    .push((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)));
            }
            let r = self.runs.last_mut().expect("pushed above");
            r.0 = r.0.min(c - Vec3::splat(s.radius));
            r.1 = r.1.max(c + Vec3::splat(s.radius));
        }
        self.points_seen += 1;
    }

    /// The next bytes of covered array `a` (its position in the list given to `new`).
    pub(crate) fn bytes(&mut self, a: usize, mut b: &[u8]) {
        let per_chunk = self.shape.k * self.covered[a].bytes_per_point;
        while !b.is_empty() {
            let at = self.fed[a];
            let c = (at / per_chunk) as usize;
            let room = (per_chunk - at % per_chunk) as usize;
            let take = room.min(b.len());
            self.crcs[a][c].update(&b[..take]);
            self.fed[a] += take as u64;
            b = &b[take..];
        }
    }

    /// The index array's N bytes.
    pub(crate) fn finish(self, n: u64) -> Vec<u8> {
        let s = self.shape;
        let mut out = vec![0u8; n as usize];
        out[..8].copy_from_slice(INDEX_MAGIC);
        let p32 = |o: &mut [u8], at: u64, v: u32| {
            o[at as usize..at as usize + 4].copy_from_slice(&v.to_le_bytes())
        };
        p32(&mut out, 8, 1);
        p32(&mut out, 12, s.k as u32);
        out[16..24].copy_from_slice(&s.chunks.to_le_bytes());
        p32(&mut out, 24, s.covered as u32);
        let mut stats = 0;
        if n > 0 {
            stats |= STAT_CENTROID;
            let scale = 1.0 / n as f64;
            for (k, v) in self.sum.iter().enumerate() {
                let at = 40 + 8 * k;
                out[at..at + 8].copy_from_slice(&(v * scale).to_le_bytes());
            }
        }
        if s.runs > 0 {
            stats |= STAT_OUTLINE;
            p32(&mut out, 32, s.runs as u32);
            p32(&mut out, 36, s.run as u32);
        }
        p32(&mut out, 28, stats);
        for (k, c) in self.covered.iter().enumerate() {
            p32(&mut out, FIXED + 4 * k as u64, c.toc);
        }
        let f32s = |o: &mut [u8], at: u64, lo: Vec3, hi: Vec3| {
            for (k, v) in [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z].iter().enumerate() {
                let a = at as usize + 4 * k;
                o[a..a + 4].copy_from_slice(&v.to_le_bytes());
            }
        };
        for c in 0..s.chunks as usize {
            let at = s.records_at() + c as u64 * s.record_len();
            f32s(&mut out, at, self.boxes[c].min, self.boxes[c].max);
            for a in 0..self.covered.len() {
                p32(
                    &mut out,
                    at + 24 + 4 * a as u64,
                    self.crcs[a][c].clone().finalize(),
                );
            }
        }
        for (r, (lo, hi)) in self.runs.iter().enumerate() {
            f32s(&mut out, s.outline_at() + 24 * r as u64, *lo, *hi);
        }
        let t = s.crc_at() as usize;
        let crc = crc32fast::hash(&out[..t]);
        out[t..t + 4].copy_from_slice(&crc.to_le_bytes());
        out
    }
}
