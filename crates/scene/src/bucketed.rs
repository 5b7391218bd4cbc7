//! The bounded-memory build: a `.gtscene` written bucket by bucket, never holding the whole
//! scene's BVH build in memory (issue #16).
//!
//! # Design
//!
//! The in-memory build ([`Scene::build_with`]) peaks at ~90 B per link (the builder's
//! references, its binary tree, the wide nodes and the reordered arrays all alive at once).
//! This one keeps, beside the input, 4 B per point (the map from input point to slot) and one
//! bucket's build (~100 B per link of the bucket), and writes everything else straight into
//! the output file at offsets known in advance:
//!
//! 1. **Scan** (one pass over the input): each link's box (point `i`'s sphere and the cone to
//!    its predecessor, [`gtubes_geom::link_bounds`]), the predecessors checked in range, the
//!    box of the link centroids, the link count, the material ids' range.
//! 2. **Histogram** (a pass): each link's centroid on a 128³ grid over the centroid box, its
//!    Morton code (21 bits) a bin; per bin the link count and the box of its links. Buckets
//!    are runs of consecutive bins of at most `bucket_links` links (a bin holding more is a
//!    bucket of its own), so a bucket is a compact piece of space and its box, the union of
//!    its bins' boxes, is exactly the box its own tree will have.
//! 3. **Top tree**: an SAH tree over the buckets' boxes (today's builder, one bucket per leaf,
//!    [`gtubes_bvh::TopTree`]). Its node count fixes where the buckets' nodes start.
//! 4. **Sort** (a pass): every link's input index is written to its bucket's stretch of a
//!    spill file beside the output (4 B per point on disk; the buffers are bounded).
//! 5. **Build**, one bucket at a time: its indices read back, today's SAH [`Bvh`] built over
//!    their links (8-wide where the CPU has AVX2), and its spheres, colours, opacities,
//!    material ids and (when asked for) input indices written in leaf order into the output's
//!    sections at the bucket's first slot, its nodes rebased into the node section. The spill
//!    stretch is overwritten with the leaf order, so the spill file ends as the map from slot
//!    to input point. A link whose predecessor lies in another bucket needs nothing special:
//!    the predecessor is a primitive of its own bucket and the link reads its sphere through
//!    the scene-wide predecessor array of step 6.
//! 6. **Link**: the predecessor section, slot by slot in order: the slot's input point (from
//!    the spill), its predecessor, that point's slot (the 4 B-per-point map of step 5).
//! 7. The top tree's leaves are relinked to the buckets' roots and written first in the node
//!    section, then the metadata, the outline and the header; the file is synced and renamed
//!    over the target. Any failure removes the temporary file and the spill.
//!
//! The result has the layout [`Scene::save`] writes and opens with [`Scene::open`]: one tree
//! whose top nodes lead to the buckets' roots, every slot addressed by the 28-bit leaf code
//! (so at most 2^28 points, as for the in-memory build; wider addressing needs another node
//! format). The exact surfaces are those of the in-memory build, so every ray's closest `t`
//! and hit or miss are the same; which of two hits at equal `t` wins may differ.
//!
//! Every section but the nodes and the predecessors is written in slot order, each with a
//! running CRC-32; the node section's CRC joins the top's (written last) with the buckets'
//! by `crc32fast`'s combine.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use gtubes_bvh::{Bvh, TopTree, MAX_PRIMITIVES};
use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;

use crate::file::{
    align_up, bytes_of, elem_size, encode_header, err, header_len, temp_path, HeaderFields, Kind,
    SceneExtras, SceneFileError, Section, KINDS, T_NODE4, T_NODE8, T_RGBA8, T_SPHERE, T_U16, T_U32,
    T_U8,
};
use crate::{encode_srgb, MemoryReport, Scene, SceneOptions};

/// The per-point colours of a [`LinkInput`], as its source holds them.
#[derive(Clone, Copy, Debug)]
pub enum LinkColors<'a> {
    /// Linear RGB per point, or empty.
    Linear(&'a [[f32; 3]]),
    /// `u8` RGBA per point (a `.gtubes` file's `|u1 x 4` colours, mapped): each channel over
    /// 255, alpha ignored, as the loader converts them.
    Bytes(&'a [[u8; 4]]),
}

impl LinkColors<'_> {
    /// Colours given: 0 or one per point.
    pub fn len(&self) -> usize {
        match self {
            LinkColors::Linear(c) => c.len(),
            LinkColors::Bytes(c) => c.len(),
        }
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The sRGB8 encoding of colour `i`.
    fn srgb(&self, i: usize) -> [u8; 4] {
        match self {
            LinkColors::Linear(c) => encode_srgb(c[i]),
            LinkColors::Bytes(c) => {
                let f = |v: u8| v as f32 / 255.0;
                encode_srgb([f(c[i][0]), f(c[i][1]), f(c[i][2])])
            }
        }
    }
}

/// The arrays of a tube set, borrowed: a [`TubeSet`]'s or those of a mapped file.
/// `colors`, `opacity` and `material` are empty or one entry per point.
#[derive(Clone, Copy)]
pub struct LinkInput<'a> {
    /// Sphere of each point.
    pub points: &'a [Sphere],
    /// Predecessor of each point or [`NO_PARENT`].
    pub parent: &'a [u32],
    /// Colour per point, or empty.
    pub colors: LinkColors<'a>,
    /// Opacity in `[0, 1]` per point, or empty.
    pub opacity: &'a [f32],
    /// Material id per point, or empty.
    pub material: &'a [u16],
    /// Called whenever the build has consumed a stretch of the input (after each piece of a
    /// pass over it and after each bucket): a memory-mapped input drops the pages read so far
    /// from the process there (`gtubes_formats::MappedNative::release`), so the resident set
    /// holds only what the build reads now. `None` for arrays in memory.
    pub release: Option<&'a (dyn Fn() + Sync)>,
}

impl std::fmt::Debug for LinkInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkInput")
            .field("points", &self.points.len())
            .field("colors", &self.colors.len())
            .field("release", &self.release.is_some())
            .finish()
    }
}

impl<'a> From<&'a TubeSet> for LinkInput<'a> {
    fn from(t: &'a TubeSet) -> Self {
        LinkInput {
            points: t.points(),
            parent: t.parent(),
            colors: LinkColors::Linear(t.colors()),
            opacity: t.opacity(),
            material: t.material(),
            release: None,
        }
    }
}

/// The steps of [`Scene::build_bucketed`], for a progress display.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildStage {
    /// Steps 1, 2 and 4: passes over the input.
    Scan,
    /// Step 5: the buckets' trees (counted in links).
    Build,
    /// Step 6 and the rest.
    Link,
}

/// What [`Scene::build_bucketed`] wrote.
#[derive(Clone, Debug)]
pub struct BucketedBuild {
    /// Buckets built.
    pub buckets: usize,
    /// Links of the largest bucket.
    pub largest_bucket: usize,
    /// Slots per node, 8 or 4.
    pub width: usize,
    /// Nodes in all (top and buckets).
    pub nodes: usize,
    /// Nodes of the top tree.
    pub top_nodes: usize,
    /// What the scene holds once opened (its [`Scene::memory`]).
    pub memory: MemoryReport,
    /// Points of the scene.
    pub points: usize,
    /// Box of everything.
    pub bounds: Aabb,
    /// The snap and the encoding's counts of a compact build (`CompactScene::build_bucketed`);
    /// `None` for the `f32` one.
    pub compact: Option<(crate::SnapReport, crate::CompactStats)>,
}

/// Bits of the Morton code per axis, and the bins of the histogram.
const GRID_BITS: u32 = 7;
const BINS: usize = 1 << (3 * GRID_BITS);
/// Links per parallel chunk of the passes over the input.
const CHUNK: usize = 1 << 20;
/// Chunks of the scan between two [`LinkInput::consumed`] calls.
const RELEASE_CHUNKS: usize = 16;
/// Ids read between two releases by [`LinkInput::gather`].
const GATHER_RUN: usize = 1 << 18;
/// Most buckets: the bucket size is raised above `n / MAX_BUCKETS` links.
const MAX_BUCKETS: usize = 1 << 14;
/// Bytes of all the sort pass's buffers together.
const SORT_BUFFERS: usize = 64 << 20;

/// `v[order[j]]` for each `j`: values read in id order put in a tree's leaf order.
pub(crate) fn in_order<T: Copy + Send + Sync>(order: &[u32], v: &[T]) -> Vec<T> {
    order.par_iter().map(|&j| v[j as usize]).collect()
}

/// Spreads the low 7 bits of `v` to every third bit.
fn spread(v: u32) -> u32 {
    let mut r = 0;
    for b in 0..GRID_BITS {
        r |= ((v >> b) & 1) << (3 * b);
    }
    r
}

/// A bucket's links lie anywhere in the input, so reading them in tree order would page all
/// of a mapped input in: with a [`LinkInput::release`] hook, [`Sweep::gather`] reads the input
/// in increasing index order instead, [`GATHER_RUN`] ids at a time, released after each, so
/// the resident set holds what one run reads. Without one (arrays in memory), a plain map.
pub(crate) struct Sweep<'a> {
    ids: &'a [u32],
    /// `(id << 32) | position`, sorted; `None` when `ids` is sorted or there is no hook.
    keys: Option<Vec<u64>>,
}

impl Sweep<'_> {
    /// `f(i)` for each `i` of the ids, in their order (`fill` is a placeholder, overwritten).
    pub(crate) fn gather<T: Copy + Send + Sync>(
        &self,
        input: &LinkInput<'_>,
        fill: T,
        f: impl Fn(usize) -> T + Sync,
    ) -> Vec<T> {
        let ids = self.ids;
        if input.release.is_none() {
            return ids.par_iter().map(|&i| f(i as usize)).collect();
        }
        let mut out = vec![fill; ids.len()];
        match &self.keys {
            None => {
                for (o, run) in out.chunks_mut(GATHER_RUN).zip(ids.chunks(GATHER_RUN)) {
                    o.par_iter_mut()
                        .zip(run)
                        .for_each(|(o, &i)| *o = f(i as usize));
                    input.consumed();
                }
            }
            Some(keys) => {
                for run in keys.chunks(GATHER_RUN) {
                    let v: Vec<T> = run.par_iter().map(|&k| f((k >> 32) as usize)).collect();
                    for (&k, v) in run.iter().zip(v) {
                        out[k as u32 as usize] = v;
                    }
                    input.consumed();
                }
            }
        }
        out
    }
}

/// The input, checked and with the scan's figures.
pub(crate) struct Scanned {
    centroids: Aabb,
    pub(crate) links: usize,
    /// The first point's material id, the id of all points when `uniform`.
    pub(crate) first_material: u16,
    pub(crate) uniform: bool,
    pub(crate) material_count: u32,
}

impl LinkInput<'_> {
    /// Tells the source that the build has consumed what it read so far ([`LinkInput::release`]).
    pub(crate) fn consumed(&self) {
        if let Some(r) = self.release {
            r();
        }
    }

    /// [`Sweep::gather`] of one array of values.
    pub(crate) fn gather<T: Copy + Send + Sync>(
        &self,
        ids: &[u32],
        fill: T,
        f: impl Fn(usize) -> T + Sync,
    ) -> Vec<T> {
        self.sweep(ids).gather(self, fill, f)
    }

    /// How [`Sweep::gather`] reads `ids` from this input.
    pub(crate) fn sweep<'a>(&self, ids: &'a [u32]) -> Sweep<'a> {
        let keys = (self.release.is_some() && !ids.windows(2).all(|w| w[0] <= w[1])).then(|| {
            let mut k: Vec<u64> = ids
                .par_iter()
                .enumerate()
                .map(|(p, &i)| (u64::from(i) << 32) | p as u64)
                .collect();
            k.par_sort_unstable();
            k
        });
        Sweep { ids, keys }
    }

    /// The sRGB8 colour of point `i` (colours given).
    pub(crate) fn srgb(&self, i: usize) -> [u8; 4] {
        self.colors.srgb(i)
    }

    fn parent_sphere(&self, i: usize) -> Option<Sphere> {
        match self.parent[i] {
            NO_PARENT => None,
            p => Some(self.points[p as usize]),
        }
    }

    pub(crate) fn link_box(&self, i: usize) -> Aabb {
        gtubes_geom::link_bounds(self.points[i], self.parent_sphere(i))
    }

    /// Step 1.
    fn scan(&self, max_points: usize) -> Result<Scanned, String> {
        let n = self.points.len();
        for (name, len) in [
            ("predecessors", self.parent.len()),
            ("colours", self.colors.len()),
            ("opacities", self.opacity.len()),
            ("material ids", self.material.len()),
        ] {
            if len != n && (len != 0 || name == "predecessors") {
                return Err(format!("{len} {name} for {n} points"));
            }
        }
        if n == 0 {
            return Err("no points to build".into());
        }
        if n > max_points {
            return Err(format!("{n} points exceed the limit of {max_points}"));
        }
        let (mut centroids, mut links) = (Aabb::EMPTY, 0);
        let chunks = n.div_ceil(CHUNK);
        for group in (0..chunks).step_by(RELEASE_CHUNKS) {
            let (b, l) = (group..(group + RELEASE_CHUNKS).min(chunks))
                .into_par_iter()
                .map(|c| {
                    let (mut b, mut links) = (Aabb::EMPTY, 0usize);
                    for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                        let p = self.parent[i];
                        if p != NO_PARENT {
                            if p as usize >= n {
                                return Err(format!(
                                    "point {i}: predecessor {p} out of range ({n} points)"
                                ));
                            }
                            links += 1;
                        }
                        let c = self.link_box(i).center();
                        b = b.union(&Aabb::new(c, c));
                    }
                    Ok((b, links))
                })
                .try_reduce(|| (Aabb::EMPTY, 0), |a, b| Ok((a.0.union(&b.0), a.1 + b.1)))?;
            self.consumed();
            (centroids, links) = (centroids.union(&b), links + l);
        }
        let uniform_material = self.material.first().copied().unwrap_or(0);
        let uniform = self.material.par_iter().all(|&m| m == uniform_material);
        let material_count = self
            .material
            .par_iter()
            .max()
            .map_or(1, |&m| u32::from(m) + 1);
        Ok(Scanned {
            centroids,
            links,
            first_material: uniform_material,
            uniform,
            material_count,
        })
    }

    /// The histogram bin of link `i` (its centroid's Morton code on the grid over `c`).
    fn bin(&self, i: usize, c: &Aabb) -> usize {
        let p = self.link_box(i).center();
        let e = c.max - c.min;
        let cells = (1u32 << GRID_BITS) as f32;
        let q = |v: f32, lo: f32, ext: f32| {
            if ext > 0.0 && v.is_finite() {
                (((v - lo) / ext * cells) as u32).min((1 << GRID_BITS) - 1)
            } else {
                0
            }
        };
        let (x, y, z) = (
            q(p.x, c.min.x, e.x),
            q(p.y, c.min.y, e.y),
            q(p.z, c.min.z, e.z),
        );
        (spread(x) | (spread(y) << 1) | (spread(z) << 2)) as usize
    }
}

/// The output file under construction: a temporary file beside the target and the spill,
/// both removed unless [`Out::finish`] renames the first over the target.
pub(crate) struct Out {
    path: PathBuf,
    tmp: PathBuf,
    pub(crate) file: File,
    spill_path: PathBuf,
    spill: File,
    done: bool,
    /// Tests: the write that would pass this many bytes of the output fails as a full disk.
    fail_after: Option<u64>,
    written: u64,
}

impl Out {
    fn create(path: &Path, fail_after: Option<u64>) -> Result<Out, SceneFileError> {
        let tmp = temp_path(path);
        let mut spill_path = tmp.clone().into_os_string();
        spill_path.push(".order");
        let spill_path = PathBuf::from(spill_path);
        let file = File::create(&tmp).map_err(|e| err(path, format!("cannot write: {e}")))?;
        let spill = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&spill_path);
        let spill = match spill {
            Ok(s) => s,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(err(
                    path,
                    format!("cannot write the spill file {}: {e}", spill_path.display()),
                ));
            }
        };
        Ok(Out {
            path: path.to_path_buf(),
            tmp,
            file,
            spill_path,
            spill,
            done: false,
            fail_after,
            written: 0,
        })
    }

    pub(crate) fn io(&self, e: std::io::Error) -> SceneFileError {
        err(&self.path, format!("cannot write: {e}"))
    }

    pub(crate) fn write_at(&mut self, bytes: &[u8], at: u64) -> Result<(), SceneFileError> {
        self.written += bytes.len() as u64;
        if self.fail_after.is_some_and(|f| self.written > f) {
            return Err(self.io(std::io::Error::from_raw_os_error(28)));
        }
        self.file.write_all_at(bytes, at).map_err(|e| self.io(e))
    }

    pub(crate) fn spill_write(&self, v: &[u32], at: usize) -> Result<(), SceneFileError> {
        self.spill
            .write_all_at(bytes_of(v), at as u64 * 4)
            .map_err(|e| self.io(e))
    }

    pub(crate) fn spill_read(&self, at: usize, len: usize) -> Result<Vec<u32>, SceneFileError> {
        let mut v = vec![0u32; len];
        // SAFETY: `u32` has no invalid bit patterns; the slice covers `v` exactly.
        let b = unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut u8, len * 4) };
        self.spill.read_exact_at(b, at as u64 * 4).map_err(|e| {
            err(
                &self.path,
                format!(
                    "cannot read the spill file {}: {e}",
                    self.spill_path.display()
                ),
            )
        })?;
        Ok(v)
    }

    pub(crate) fn finish(mut self) -> Result<(), SceneFileError> {
        self.file.sync_all().map_err(|e| self.io(e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| self.io(e))?;
        self.done = true;
        Ok(())
    }
}

impl Drop for Out {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.spill_path);
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// A section being written in slot order, with its running CRC.
pub(crate) struct Running {
    pub(crate) offset: u64,
    pub(crate) at: u64,
    pub(crate) crc: crc32fast::Hasher,
}

impl Running {
    pub(crate) fn new(offset: usize) -> Running {
        Running {
            offset: offset as u64,
            at: offset as u64,
            crc: crc32fast::Hasher::new(),
        }
    }

    pub(crate) fn put(&mut self, out: &mut Out, bytes: &[u8]) -> Result<(), SceneFileError> {
        self.crc.update(bytes);
        out.write_at(bytes, self.at)?;
        self.at += bytes.len() as u64;
        Ok(())
    }
}

impl Scene {
    /// Builds the scene of `input` bucket by bucket, at most `bucket_links` links a bucket
    /// (raised to `n / 16384` when smaller), and writes it to `path` as a `.gtscene` that
    /// [`Scene::open`] reads like one [`Scene::save`] wrote (the module docs have the design).
    /// `extras` is asked for the metadata once the build is done, `progress` is told of each
    /// step (`done` of `total` links).
    ///
    /// Memory: the input, 4 B per point and one bucket's build. The output goes to a temporary
    /// file renamed over `path` once complete; on any error it is removed and `path` is
    /// untouched.
    pub fn build_bucketed(
        input: &LinkInput<'_>,
        opts: &SceneOptions,
        bucket_links: usize,
        path: &Path,
        extras: impl FnOnce(&BucketedBuild) -> SceneExtras,
        progress: &(dyn Fn(BuildStage, u64, u64) + Sync),
    ) -> Result<BucketedBuild, SceneFileError> {
        build(input, opts, bucket_links, path, extras, progress, None)
    }
}

#[allow(clippy::too_many_arguments)]
fn build(
    input: &LinkInput<'_>,
    opts: &SceneOptions,
    bucket_links: usize,
    path: &Path,
    extras: impl FnOnce(&BucketedBuild) -> SceneExtras,
    progress: &(dyn Fn(BuildStage, u64, u64) + Sync),
    fail_after: Option<u64>,
) -> Result<BucketedBuild, SceneFileError> {
    #[cfg(target_endian = "big")]
    return Err(err(
        path,
        "writing .gtscene files needs a little-endian CPU",
    ));
    let n = input.points.len();
    let total = n as u64;
    let bad = |m: String| err(path, m);
    let layout = |top: &TopTree, scan: &Scanned| {
        let width = top.width();
        let (node_elem, node_size) = if width == 8 {
            (T_NODE8, elem_size(T_NODE8))
        } else {
            (T_NODE4, elem_size(T_NODE4))
        };
        // The layout: sections of known length first, the nodes (whose count the builds
        // give) after them, the metadata and outline after the nodes.
        let has = |len: usize| if len > 0 { n } else { 0 };
        let counts = [
            n,
            n,
            has(input.colors.len()),
            has(input.opacity.len()),
            if scan.uniform { 0 } else { n },
            if opts.keep_input_index { n } else { 0 },
        ];
        (width, node_elem, node_size, counts)
    };
    let Plan {
        scan,
        k,
        sizes,
        first,
        boxes,
        top,
        mut out,
    } = plan(
        input,
        opts,
        bucket_links,
        path,
        fail_after,
        progress,
        MAX_PRIMITIVES,
    )?;
    let (width, node_elem, node_size, counts) = layout(&top, &scan);
    let elems = [T_SPHERE, T_U32, T_RGBA8, T_U16, T_U16, T_U32];
    let mut offsets = Vec::new();
    let mut at = align_up(header_len());
    for (c, e) in counts.iter().zip(elems) {
        offsets.push(at);
        at = align_up(at + c * elem_size(e));
    }
    let nodes_off = at;

    // 5. Build the buckets.
    let mut slot_of = vec![u32::MAX; n];
    let [mut spheres, _, mut colors, mut alpha, mut material, mut index] =
        std::array::from_fn(|s| Running::new(offsets[s]));
    let mut nodes = Running::new(nodes_off + top.node_count() * node_size);
    let mut node_base = top.node_count();
    let mut bucket_root = Vec::with_capacity(k);
    let mut deepest = 0;
    progress(BuildStage::Build, 0, total);
    for b in 0..k {
        let (s0, m) = (first[b], sizes[b]);
        // The bucket's ids are in increasing order: what the build and the arrays need of
        // them is read in one sweep, then put in leaf order in memory.
        let ids = out.spill_read(s0, m)?;
        let zero = Sphere::new(Vec3::ZERO, 0.0);
        let got = input.gather(&ids, (Aabb::EMPTY, zero), |i| {
            (input.link_box(i), input.points[i])
        });
        let mut bvh = Bvh::build_fn(m, |j| got[j].0, &opts.bvh);
        let order = bvh.order();
        let leaf = in_order(order, &ids);
        out.spill_write(&leaf, s0)?;
        for (j, &i) in leaf.iter().enumerate() {
            slot_of[i as usize] = (s0 + j) as u32;
        }
        let sp: Vec<Sphere> = order.par_iter().map(|&j| got[j as usize].1).collect();
        drop(got);
        spheres.put(&mut out, bytes_of(&sp))?;
        drop(sp);
        if counts[2] > 0 {
            let v = input.gather(&ids, [0u8; 4], |i| input.srgb(i));
            colors.put(&mut out, bytes_of(&in_order(order, &v)))?;
        }
        if counts[3] > 0 {
            let v = input.gather(&ids, 0u16, |i| (input.opacity[i] * 65535.0).round() as u16);
            alpha.put(&mut out, bytes_of(&in_order(order, &v)))?;
        }
        if counts[4] > 0 {
            let v = input.gather(&ids, 0u16, |i| input.material[i]);
            material.put(&mut out, bytes_of(&in_order(order, &v)))?;
        }
        drop(ids);
        bvh.drop_order();
        if counts[5] > 0 {
            index.put(&mut out, bytes_of(&leaf))?;
        }
        let bytes = bvh
            .rebased_node_bytes(node_base as u32, s0 as u32)
            .map_err(bad)?;
        nodes.put(&mut out, &bytes)?;
        bucket_root.push(node_base as u32);
        node_base += bvh.node_count();
        deepest = deepest.max(bvh.depth());
        input.consumed();
        progress(BuildStage::Build, first[b + 1] as u64, total);
    }
    if top.depth() + deepest > Bvh::max_depth() {
        return Err(bad(format!(
            "the joined tree is {} nodes deep (top {}, bucket {deepest}), past the traversal's \
             bound of {}: use larger buckets",
            top.depth() + deepest,
            top.depth(),
            Bvh::max_depth()
        )));
    }

    // 6. The predecessors, in slot order.
    let mut parent = Running::new(offsets[1]);
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let leaf = out.spill_read(start, end - start)?;
        let p: Vec<u32> = input
            .gather(&leaf, NO_PARENT, |i| input.parent[i])
            .par_iter()
            .map(|&p| match p {
                NO_PARENT => NO_PARENT,
                p => slot_of[p as usize],
            })
            .collect();
        parent.put(&mut out, bytes_of(&p))?;
        input.consumed();
        progress(BuildStage::Link, end as u64, total);
    }
    drop(slot_of);

    // 7. The top, the extras and the header.
    let top_bytes = top.node_bytes(&bucket_root);
    let mut top_crc = crc32fast::Hasher::new();
    top_crc.update(&top_bytes);
    out.write_at(&top_bytes, nodes_off as u64)?;
    top_crc.combine(&nodes.crc);
    let node_count = node_base;
    let bounds = boxes.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
    let memory = MemoryReport {
        geometry: n * (std::mem::size_of::<Sphere>() + 4),
        bvh: node_count * node_size,
        attributes: counts[2] * 4 + counts[3] * 2 + counts[4] * 2 + counts[5] * 4,
        links: scan.links,
    };
    let built = BucketedBuild {
        buckets: k,
        largest_bucket: sizes.iter().copied().max().unwrap_or(0),
        width,
        nodes: node_count,
        top_nodes: top.node_count(),
        memory,
        points: n,
        bounds,
        compact: None,
    };
    let extras = extras(&built);
    let meta_off = align_up(nodes_off + node_count * node_size);
    let outline_off = align_up(meta_off + extras.meta.len());
    let outline = bytes_of(&extras.outline);
    out.write_at(&extras.meta, meta_off as u64)?;
    out.write_at(outline, outline_off as u64)?;
    let running = [&spheres, &parent, &colors, &alpha, &material, &index];
    let mut sections: Vec<Section> = running
        .iter()
        .zip(counts.iter().zip(elems))
        .zip(&KINDS)
        .map(|((r, (&c, e)), &kind)| {
            debug_assert_eq!(r.at - r.offset, (c * elem_size(e)) as u64);
            Section {
                kind: kind as u32,
                elem: e,
                offset: r.offset,
                length: r.at - r.offset,
                count: c as u64,
                crc: r.crc.clone().finalize(),
            }
        })
        .collect();
    sections.push(Section {
        kind: Kind::Nodes as u32,
        elem: node_elem,
        offset: nodes_off as u64,
        length: (node_count * node_size) as u64,
        count: node_count as u64,
        crc: top_crc.finalize(),
    });
    sections.push(Section {
        kind: Kind::Meta as u32,
        elem: T_U8,
        offset: meta_off as u64,
        length: extras.meta.len() as u64,
        count: extras.meta.len() as u64,
        crc: gtubes_math::crc32(&extras.meta),
    });
    sections.push(Section {
        kind: Kind::Outline as u32,
        elem: T_SPHERE,
        offset: outline_off as u64,
        length: outline.len() as u64,
        count: extras.outline.len() as u64,
        crc: gtubes_math::crc32(outline),
    });
    let file_len = outline_off + outline.len();
    let h = encode_header(
        &HeaderFields {
            file_len: file_len as u64,
            points: n as u64,
            links: scan.links as u64,
            slots: n as u64,
            width: width as u32,
            uniform_material: scan.first_material,
            material_count: scan.material_count,
            bounds,
            default_color: opts.default_color,
        },
        &sections,
    );
    out.write_at(&h, 0)?;
    // The outline may be empty and the file then ends before the last section's padding.
    out.file.set_len(file_len as u64).map_err(|e| out.io(e))?;
    out.finish()?;
    Ok(built)
}

/// What steps 1 to 4 leave for the builds: the scan, the buckets (sizes, first slots, boxes),
/// the top tree over them and the output with the spill sorted by bucket.
pub(crate) struct Plan {
    pub(crate) scan: Scanned,
    pub(crate) k: usize,
    pub(crate) sizes: Vec<usize>,
    pub(crate) first: Vec<usize>,
    pub(crate) boxes: Vec<Aabb>,
    pub(crate) top: TopTree,
    pub(crate) out: Out,
}

/// Steps 1 to 4 (module docs), for inputs of at most `max_points` points.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan(
    input: &LinkInput<'_>,
    opts: &SceneOptions,
    bucket_links: usize,
    path: &Path,
    fail_after: Option<u64>,
    progress: &(dyn Fn(BuildStage, u64, u64) + Sync),
    max_points: usize,
) -> Result<Plan, SceneFileError> {
    let n = input.points.len();
    let total = n as u64;
    let bad = |m: String| err(path, m);
    progress(BuildStage::Scan, 0, 3 * total);
    let scan = input.scan(max_points).map_err(bad)?;
    // 2. Histogram of Morton bins, with the box of each bin's links.
    let c = scan.centroids;
    let mut count = vec![0u32; BINS];
    let mut bin_box = vec![Aabb::EMPTY; BINS];
    let mut bins = Vec::new();
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        (start..end)
            .into_par_iter()
            .map(|i| (input.bin(i, &c) as u32, input.link_box(i)))
            .collect_into_vec(&mut bins);
        for &(b, bx) in &bins {
            count[b as usize] += 1;
            bin_box[b as usize] = bin_box[b as usize].union(&bx);
        }
        input.consumed();
        progress(BuildStage::Scan, total + end as u64, 3 * total);
    }
    drop(bins);
    let limit = bucket_links.max(n.div_ceil(MAX_BUCKETS)).max(1);
    let mut bucket_of_bin = vec![0u32; BINS];
    let (mut sizes, mut boxes) = (vec![0usize], vec![Aabb::EMPTY]);
    for b in 0..BINS {
        let k = count[b] as usize;
        if k == 0 {
            continue;
        }
        let last = sizes.len() - 1;
        if sizes[last] > 0 && sizes[last] + k > limit {
            sizes.push(0);
            boxes.push(Aabb::EMPTY);
        }
        let last = sizes.len() - 1;
        sizes[last] += k;
        boxes[last] = boxes[last].union(&bin_box[b]);
        bucket_of_bin[b] = last as u32;
    }
    drop((count, bin_box));
    let k = sizes.len();
    let mut first = Vec::with_capacity(k + 1);
    first.push(0usize);
    for s in &sizes {
        first.push(first.last().unwrap() + s);
    }

    // 3. The top tree over the buckets.
    let top = TopTree::build(&boxes, &opts.bvh);
    let out = Out::create(path, fail_after)?;

    // 4. Sort the input indices into their buckets' stretches of the spill.
    {
        let cap = (SORT_BUFFERS / 4 / k).clamp(16, 1 << 14);
        let mut buf: Vec<Vec<u32>> = (0..k).map(|_| Vec::new()).collect();
        let mut next = first.clone();
        let mut ids = Vec::new();
        for start in (0..n).step_by(CHUNK) {
            let end = (start + CHUNK).min(n);
            (start..end)
                .into_par_iter()
                .map(|i| bucket_of_bin[input.bin(i, &c)])
                .collect_into_vec(&mut ids);
            input.consumed();
            for (i, &b) in (start..end).zip(&ids) {
                let b = b as usize;
                buf[b].push(i as u32);
                if buf[b].len() >= cap {
                    out.spill_write(&buf[b], next[b])?;
                    next[b] += buf[b].len();
                    buf[b].clear();
                }
            }
            progress(BuildStage::Scan, 2 * total + end as u64, 3 * total);
        }
        for (b, v) in buf.iter().enumerate() {
            out.spill_write(v, next[b])?;
            debug_assert_eq!(next[b] + v.len(), first[b + 1]);
        }
    }
    drop(bucket_of_bin);

    Ok(Plan {
        scan,
        k,
        sizes,
        first,
        boxes,
        top,
        out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `gather` gives the values in the ids' order, sorted or not, reading the input in
    /// increasing index order a run at a time and releasing after each run when there is a
    /// hook; without one it is a plain map.
    #[test]
    fn gather_reads_in_index_order_and_releases_per_run() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let n = 3 * GATHER_RUN + 17;
        let points: Vec<Sphere> = (0..n)
            .map(|i| Sphere::new(Vec3::new(i as f32, 0.0, 0.0), 1.0))
            .collect();
        let parent: Vec<u32> = (0..n as u32).map(|i| i.wrapping_sub(1)).collect();
        let released = AtomicUsize::new(0);
        let hook = || {
            released.fetch_add(1, Ordering::Relaxed);
        };
        let mut input = LinkInput {
            points: &points,
            parent: &parent,
            colors: LinkColors::Linear(&[]),
            opacity: &[],
            material: &[],
            release: Some(&hook),
        };
        let sorted: Vec<u32> = (0..n as u32).collect();
        // A fixed shuffle: multiply by an odd constant modulo a power of two above n.
        let m = (n as u32).next_power_of_two();
        let shuffled: Vec<u32> = (0..m)
            .map(|k| k.wrapping_mul(2_654_435_761) & (m - 1))
            .filter(|&i| (i as usize) < n)
            .collect();
        assert_eq!(shuffled.len(), n);
        let want = |ids: &[u32]| -> Vec<f32> {
            ids.iter().map(|&i| points[i as usize].center.x).collect()
        };
        for ids in [&sorted, &shuffled] {
            let before = released.load(Ordering::Relaxed);
            let seen = std::sync::Mutex::new(Vec::new());
            let got = input.gather(ids, -1.0f32, |i| {
                seen.lock().unwrap().push(i);
                points[i].center.x
            });
            assert_eq!(got, want(ids));
            assert_eq!(released.load(Ordering::Relaxed) - before, 4);
            // Each run is read in parallel; the runs come in increasing order of index.
            let seen = seen.into_inner().unwrap();
            for (r, run) in seen.chunks(GATHER_RUN).enumerate() {
                let lo = r * GATHER_RUN;
                assert!(
                    run.iter().all(|&i| i >= lo && i < lo + GATHER_RUN),
                    "run {r}"
                );
            }
        }
        input.release = None;
        assert_eq!(
            input.gather(&shuffled, 0.0, |i| points[i].center.x),
            want(&shuffled)
        );
        assert_eq!(released.load(Ordering::Relaxed), 8);
    }

    #[test]
    fn spread_interleaves() {
        assert_eq!(spread(0b111), 0b1001001);
        assert_eq!(spread(127).count_ones(), 7);
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gtscene-bk-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A failed write (a full disk), an unwritable directory and bad input each give an error
    /// naming the file and leave no output, no temporary file and no spill behind.
    #[test]
    fn failures_leave_no_file() {
        let d = dir("fail");
        let set = gtubes_gen::demo_neuron(2);
        let input = LinkInput::from(&set);
        let opts = SceneOptions::default();
        let p = d.join("x.gtscene");
        let none = |_: BuildStage, _: u64, _: u64| {};
        for fail in [0, 1000, 40_000] {
            let e = build(
                &input,
                &opts,
                64,
                &p,
                |_| SceneExtras::default(),
                &none,
                Some(fail),
            )
            .unwrap_err()
            .to_string();
            assert!(e.starts_with(&p.display().to_string()), "{e}");
            assert!(
                e.contains("cannot write") && e.contains("No space left"),
                "{e}"
            );
            assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "files left");
        }
        let q = d.join("missing").join("x.gtscene");
        let e = Scene::build_bucketed(&input, &opts, 64, &q, |_| SceneExtras::default(), &none)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot write"), "{e}");
        let mut parent = set.parent().to_vec();
        parent[5] = set.len() as u32 + 3;
        let broken = LinkInput {
            parent: &parent,
            ..input
        };
        let e = Scene::build_bucketed(&broken, &opts, 64, &p, |_| SceneExtras::default(), &none)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("point 5: predecessor") && e.contains("out of range"),
            "{e}"
        );
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "files left");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A bucketed scene is a valid scene file of the same points and links, with many buckets
    /// and more than one bucket level, and its checksums hold.
    #[test]
    fn bucketed_file_verifies() {
        let d = dir("verify");
        let set = gtubes_gen::demo_neuron(3);
        let p = d.join("b.gtscene");
        let extras = SceneExtras {
            meta: b"{}".to_vec(),
            outline: set.points()[..3].to_vec(),
        };
        let seen = std::sync::Mutex::new(Vec::new());
        let built = Scene::build_bucketed(
            &LinkInput::from(&set),
            &SceneOptions::default(),
            64,
            &p,
            |_| extras.clone(),
            &|s, done, total| seen.lock().unwrap().push((s, done, total)),
        )
        .unwrap();
        assert!(built.buckets > 20, "{} buckets", built.buckets);
        assert!(built.largest_bucket <= 64 * 2);
        crate::verify_scene_file(&p).unwrap();
        let (s, back) = Scene::open(&p).unwrap();
        assert_eq!(back, extras);
        let links = set.parent().iter().filter(|&&p| p != NO_PARENT).count();
        assert_eq!((s.points(), s.links()), (set.len(), links));
        assert_eq!(s.memory(), built.memory);
        let seen = seen.into_inner().unwrap();
        assert_eq!(
            seen.last().map(|l| (l.0, l.1)),
            Some((BuildStage::Link, set.len() as u64))
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    /// Rays over a grid from several sides of the scene, as a camera casts them.
    fn rays(b: &Aabb) -> Vec<gtubes_math::Ray> {
        let (c, e) = ((b.min + b.max) * 0.5, (b.max - b.min).length());
        let mut out = Vec::new();
        for side in 0..6 {
            let a = side as f32 * 1.05 + 0.2;
            let fwd = Vec3::new(a.cos(), 0.3 * (side as f32 - 2.5) / 2.5, a.sin()).normalize();
            let right = fwd.cross(Vec3::Y).normalize();
            let up = right.cross(fwd);
            for y in 0..48 {
                for x in 0..48 {
                    let (u, v) = ((x as f32 + 0.5) / 48.0 - 0.5, (y as f32 + 0.5) / 48.0 - 0.5);
                    let o = c - fwd * e + (right * u + up * v) * (e * 0.9);
                    out.push(gtubes_math::Ray::new(o, fwd));
                }
            }
        }
        out
    }

    /// The bucketed build (buckets of 64 links: dozens of buckets) and the in-memory build
    /// give the same depth buffer bit for bit, the same hits and occlusion, and the same
    /// transparency surface lists, at both node widths and with the test scenes' attributes.
    #[test]
    fn bucketed_and_in_memory_builds_see_the_same_surfaces() {
        let d = dir("same");
        let n3 = gtubes_gen::demo_neuron(3);
        let n = n3.len();
        let colored = n3
            .clone()
            .with_colors((0..n).map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.2]).collect())
            .unwrap()
            .with_opacity((0..n).map(|i| 0.5 + (i % 3) as f32 / 6.0).collect())
            .unwrap()
            .with_materials((0..n).map(|i| (i % 3) as u16).collect())
            .unwrap();
        let sets = [
            colored,
            gtubes_gen::branching_polyline(3000, 7),
            gtubes_gen::y_branch(),
        ];
        for (k, set) in sets.iter().enumerate() {
            for wide8 in [true, false] {
                let mut opts = SceneOptions::default();
                opts.bvh.wide8 = wide8;
                let mem = Scene::build_with(set, &opts);
                let p = d.join(format!("s{k}{wide8}.gtscene"));
                let built = Scene::build_bucketed(
                    &LinkInput::from(set),
                    &opts,
                    64,
                    &p,
                    |_| SceneExtras::default(),
                    &|_, _, _| {},
                )
                .unwrap();
                let (bk, _) = Scene::open(&p).unwrap();
                assert!(k == 2 || built.buckets > 20, "{} buckets", built.buckets);
                assert_eq!(bk.bvh_width(), mem.bvh_width());
                assert_eq!(bk.bounds().min, mem.bounds().min);
                assert_eq!(bk.bounds().max, mem.bounds().max);
                assert_eq!((bk.points(), bk.links()), (mem.points(), mem.links()));
                assert_eq!(bk.material_count(), mem.material_count());
                assert_eq!(bk.has_transparency(), mem.has_transparency());
                let (mut hits, mut scratch) = (0, crate::SurfaceScratch::default());
                for (r, ray) in rays(&mem.bounds()).iter().enumerate() {
                    let a = mem.closest(ray, 0.0, f32::INFINITY);
                    let b = bk.closest(ray, 0.0, f32::INFINITY);
                    assert_eq!(
                        a.map(|h| h.t.to_bits()),
                        b.map(|h| h.t.to_bits()),
                        "ray {r}"
                    );
                    if let (Some(a), Some(b)) = (a, b) {
                        // Shading too, unless two surfaces meet at exactly this t.
                        if a.surface == b.surface && a.u == b.u {
                            assert_eq!((a.color, a.alpha), (b.color, b.alpha), "ray {r}");
                        }
                        hits += 1;
                    }
                    assert_eq!(
                        mem.occluded(ray, 0.0, f32::INFINITY),
                        bk.occluded(ray, 0.0, f32::INFINITY)
                    );
                    if r % 3 == 0 {
                        for mode in [crate::SurfaceMode::Csg, crate::SurfaceMode::Sweep] {
                            let list = |s: &Scene, scratch: &mut crate::SurfaceScratch| {
                                let mut v = Vec::new();
                                s.surfaces(ray, 0.0, f32::INFINITY, mode, scratch, |h| {
                                    v.push((h.t.to_bits(), h.entering));
                                    true
                                });
                                v
                            };
                            let (la, lb) = (list(&mem, &mut scratch), list(&bk, &mut scratch));
                            assert_eq!(la, lb, "ray {r} {mode:?}");
                        }
                    }
                }
                assert!(hits > 150, "set {k}: {hits} hits");
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn centre_of_a_flat_scene_bins() {
        // Every centroid in a plane: the flat axis maps to cell 0.
        let pts: Vec<Sphere> = (0..100)
            .map(|i| Sphere::new(Vec3::new(i as f32, (i * 3 % 7) as f32, 0.0), 0.3))
            .collect();
        let set = TubeSet::new(pts, &vec![-1; 100]).unwrap();
        let input = LinkInput::from(&set);
        let s = input.scan(MAX_PRIMITIVES).unwrap();
        assert_eq!(
            (s.links, s.centroids.min.z, s.centroids.max.z),
            (0, 0.0, 0.0)
        );
        assert!((0..100).all(|i| input.bin(i, &s.centroids) < BINS));
    }
}
