//! A `.gtscene` opened for reading a part of it: what a rank of a data-parallel render needs
//! (its brick's links and their ghosts), never the whole file.
//!
//! Design. A `.gtscene` stores the points in BVH leaf order and the BVH itself, so the BVH
//! is the file's brick index: a node's box holds every link below it.
//! * [`SceneFile::open`] maps the file and reads the header, the section table and the two
//!   small sections (metadata, outline) only. [`SceneFile::into_scene`] is the whole-scene
//!   open ([`Scene::open`]: the predecessor pass and the BVH's structure pass over the whole
//!   file, then the arrays used in place).
//! * [`SceneFile::top`]: the top of the tree as a list of disjoint subtrees ([`TopNode`]: box
//!   and primitive count) that together hold every primitive, each holding at most a given
//!   number of them. A subtree of the in-memory build is a contiguous slot range and its
//!   children are in slot order, so its range is found by two descents (first child, last
//!   child) instead of a walk of it; the ranges are accepted only where they tile the slots
//!   exactly, a subtree whose range overlaps another's (the top tree of a bucketed build
//!   joins buckets that are not neighbours in the slots) is opened into its children, so the
//!   counts are exact for every file `gtubes build` writes. Every rank gets the same list
//!   from the same bytes, so it can choose the same bricks from it.
//! * [`SceneFile::part`]: walks the tree from the root into the children whose box passes a
//!   node test (a brick widened by the ghosts' reach), reads the leaves reached (their
//!   spheres and predecessors, 20 B per slot), keeps the links whose own box passes the link
//!   test, and builds a [`Scene`] of them in memory ([`ScenePart`]): spheres, predecessors'
//!   spheres, colours, opacities and material ids copied as the file stores them (so every
//!   hit record is the whole scene's, bit for bit), its own BVH over them. The map is dropped
//!   with the [`SceneFile`], so a rank keeps its part alone: its memory falls as 1/P plus the
//!   ghosts, and the pages it touched are those of its part (plus the few the walk crossed).
//!
//! Safety of what a part touches, the guarantees of [`Scene::open`] for the nodes and slots
//! it reads: every child index read names a node, no node is reached twice (so no cycle),
//! the depth stays within the traversal's bound, every leaf lies within the slots, every
//! predecessor read is in range, no slot is in two leaves; each failure is an error naming
//! the file. The local scene is built in memory, so its traversal needs no trust in the file.
//! A damaged box or sphere loses or adds links, as in the mapped scene.
//!
//! Chosen over clipping the mapped whole scene: that needs [`Scene::open`]'s passes over the
//! whole predecessor array and every node's child codes (or checks in the traversal's hot
//! loop), and its rays walk the whole tree's top; the part is built once per rank (a BVH
//! build over its links, 0.3-2 s per million links on this machine) and then traced as any
//! scene.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use gtubes_bvh::{decode_child, Bvh, Child, Node4, Node8};
use gtubes_math::{Aabb, Sphere, Store, Vec3};
use gtubes_tubes::NO_PARENT;

use crate::file::{err, map, Kind, SceneExtras, SceneFileError, Table};
use crate::{Scene, SceneOptions};

/// A `.gtscene` mapped with its header checked: the whole scene ([`SceneFile::into_scene`])
/// or a part of it ([`SceneFile::part`]).
pub struct SceneFile {
    path: PathBuf,
    map: Arc<memmap2::Mmap>,
    t: Table,
    extras: SceneExtras,
}

/// A subtree of the top of a scene file's BVH ([`SceneFile::top`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TopNode {
    /// Its box (as its parent node stores it).
    pub bounds: Aabb,
    /// Primitives (points) below it.
    pub count: u64,
}

/// The part of a scene file that [`SceneFile::part`] read.
pub struct ScenePart {
    /// The kept links as a scene in memory (their predecessors' spheres stored beside them).
    pub scene: Scene,
    /// The file's slots of the kept primitives, ascending.
    pub slots: Vec<u32>,
    /// True when a kept point has an opacity below 1.
    pub transparent: bool,
    /// Bytes of the distinct 4 KiB pages of the map that were read (nodes visited, spheres
    /// and predecessors of the leaves reached, attributes of what was kept; the header,
    /// metadata and outline not counted).
    pub touched_bytes: u64,
    /// Nodes visited.
    pub nodes: u64,
}

/// The stored nodes, either width.
enum Nodes {
    N4(Store<Node4>),
    N8(Store<Node8>),
}

impl Nodes {
    fn len(&self) -> usize {
        match self {
            Nodes::N4(n) => n.len(),
            Nodes::N8(n) => n.len(),
        }
    }

    fn width(&self) -> usize {
        match self {
            Nodes::N4(_) => 4,
            Nodes::N8(_) => 8,
        }
    }

    fn node_bytes(&self) -> u64 {
        match self {
            Nodes::N4(_) => std::mem::size_of::<Node4>() as u64,
            Nodes::N8(_) => std::mem::size_of::<Node8>() as u64,
        }
    }

    /// Child `i`'s box and code of node `ni` (< len).
    fn child(&self, ni: usize, i: usize) -> (Aabb, u32) {
        fn get<const W: usize>(p: &[[f32; W]; 6], c: &[u32; W], i: usize) -> (Aabb, u32) {
            let b = Aabb::new(
                Vec3::new(p[0][i], p[2][i], p[4][i]),
                Vec3::new(p[1][i], p[3][i], p[5][i]),
            );
            (b, c[i])
        }
        match self {
            Nodes::N4(n) => get(&n[ni].planes, &n[ni].child, i),
            Nodes::N8(n) => get(&n[ni].planes, &n[ni].child, i),
        }
    }
}

/// The 4 KiB pages of a map that a part read.
pub(crate) struct Pages(Vec<u64>);

impl Pages {
    const PAGE: usize = 4096;

    pub(crate) fn new(len: usize) -> Pages {
        Pages(vec![0; len.div_ceil(Self::PAGE).div_ceil(64)])
    }

    /// Marks bytes `at..at + len` of the map.
    pub(crate) fn touch(&mut self, at: usize, len: usize) {
        for p in at / Self::PAGE..=(at + len.max(1) - 1) / Self::PAGE {
            if let Some(w) = self.0.get_mut(p / 64) {
                *w |= 1 << (p % 64);
            }
        }
    }

    pub(crate) fn bytes(&self) -> u64 {
        self.0
            .iter()
            .map(|w| u64::from(w.count_ones()))
            .sum::<u64>()
            * Self::PAGE as u64
    }
}

/// An item of the top list being refined: a child code, its box, its slot range estimate.
#[derive(Clone, Copy)]
struct Item {
    bounds: Aabb,
    code: u32,
    lo: u64,
    hi: u64,
}

impl SceneFile {
    /// Maps `path` and checks its header and section table (the checks of [`Scene::open`]
    /// that read no section); reads the metadata and the outline.
    pub fn open(path: &Path) -> Result<SceneFile, SceneFileError> {
        let map = map(path)?;
        let t = Table::read(path, &map)?;
        let mut f = SceneFile {
            path: path.to_path_buf(),
            map,
            t,
            extras: SceneExtras::default(),
        };
        let outline: Store<Sphere> = f.store(Kind::Outline)?;
        f.extras = SceneExtras {
            meta: f.bytes(Kind::Meta).to_vec(),
            outline: outline.to_vec(),
        };
        Ok(f)
    }

    /// The extras saved with the scene.
    pub fn extras(&self) -> &SceneExtras {
        &self.extras
    }

    /// The bounds of the whole scene (the header's).
    pub fn bounds(&self) -> Aabb {
        self.t.bounds
    }

    /// Points of the whole scene.
    pub fn points(&self) -> usize {
        self.t.points
    }

    /// Links of the whole scene (the header's count).
    pub fn links(&self) -> usize {
        self.t.links
    }

    /// One more than the largest material id of the whole scene.
    pub fn material_count(&self) -> u32 {
        self.t.material_count
    }

    /// The file's length in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.map.len() as u64
    }

    /// The input index of file slot `slot`, when the file has them.
    pub fn input_index(&self, slot: u32) -> Option<u32> {
        let idx: Store<u32> = self.store(Kind::InputIndex).ok()?;
        idx.get(slot as usize).copied()
    }

    fn bytes(&self, k: Kind) -> &[u8] {
        &self.map[self.t.sections[k as usize - 1].range()]
    }

    fn store<T: gtubes_math::Plain>(&self, k: Kind) -> Result<Store<T>, SceneFileError> {
        let s = &self.t.sections[k as usize - 1];
        let owner: Arc<dyn Send + Sync> = self.map.clone();
        // SAFETY: the bytes lie in `map`, a read-only mapping that `owner` keeps alive;
        // gtubes never rewrites a file in place (`save` renames a new file over it).
        unsafe { Store::view(owner, self.bytes(k), s.count as usize) }
            .map_err(|e| err(&self.path, format!("{} section: {e}", k.name())))
    }

    fn nodes(&self) -> Result<Nodes, SceneFileError> {
        Ok(if self.t.width == 8 {
            Nodes::N8(self.store(Kind::Nodes)?)
        } else {
            Nodes::N4(self.store(Kind::Nodes)?)
        })
    }

    fn corrupt(&self, what: String) -> SceneFileError {
        err(&self.path, format!("{what}: the file is corrupt"))
    }

    /// The whole scene: the checks of [`Scene::open`] (predecessors, BVH structure), then
    /// the arrays used in place. Returns the scene and its extras.
    pub fn into_scene(self) -> Result<(Scene, SceneExtras), SceneFileError> {
        let scene = self.whole()?;
        Ok((scene, self.extras))
    }

    /// Bytes of the sections that [`SceneFile::whole`]'s checks read through (predecessors
    /// and BVH nodes); the rest of a mapped scene is paged in as rays touch it.
    pub fn whole_checked_bytes(&self) -> u64 {
        [Kind::Parent, Kind::Nodes]
            .iter()
            .map(|&k| self.t.sections[k as usize - 1].length)
            .sum()
    }

    /// [`SceneFile::into_scene`]'s scene, the map shared (the file stays mapped while the
    /// scene lives): what a data-parallel job of one rank renders, as one process does.
    pub fn whole(&self) -> Result<Scene, SceneFileError> {
        use rayon::prelude::*;
        let path = self.path.as_path();
        let spheres: Store<Sphere> = self.store(Kind::Spheres)?;
        let parent: Store<u32> = self.store(Kind::Parent)?;
        let colors: Store<[u8; 4]> = self.store(Kind::Colors)?;
        let alpha: Store<u16> = self.store(Kind::Alpha)?;
        let material: Store<u16> = self.store(Kind::Material)?;
        let input_index: Store<u32> = self.store(Kind::InputIndex)?;
        let t = &self.t;
        let n = spheres.len();
        let links = parent
            .par_chunks(1 << 16)
            .map(|c| {
                let mut links = 0usize;
                for &p in c {
                    if p != NO_PARENT {
                        if p as usize >= n {
                            return Err(p);
                        }
                        links += 1;
                    }
                }
                Ok(links)
            })
            .try_reduce(|| 0, |a, b| Ok(a + b))
            .map_err(|p| {
                err(
                    path,
                    format!("predecessor index {p} out of range ({n} points): the file is corrupt"),
                )
            })?;
        if links != t.links {
            return Err(err(
                path,
                format!(
                    "the header records {} links, the predecessors give {links}: the file is corrupt",
                    t.links
                ),
            ));
        }
        let bvh = if t.width == 8 {
            Bvh::from_stored8(self.store(Kind::Nodes)?, n, t.bounds)
        } else {
            Bvh::from_stored4(self.store(Kind::Nodes)?, n, t.bounds)
        }
        .map_err(|e| err(path, format!("BVH: {e}")))?;
        let scene = Scene {
            spheres,
            parent,
            colors,
            alpha,
            material,
            uniform_material: t.uniform_material,
            material_count: t.material_count,
            input_index,
            bvh,
            links,
            default_color: t.default_color,
        };
        Ok(scene)
    }

    /// The `[lo, hi)` slot range of the subtree of inner node `ni`, by descending its first
    /// and its last used child (exact for a subtree whose children are in slot order).
    fn range_of(&self, nodes: &Nodes, ni: u32) -> Result<(u64, u64), SceneFileError> {
        let descend = |last: bool| -> Result<u64, SceneFileError> {
            let mut at = ni;
            for _ in 0..=Bvh::max_depth() {
                if at as usize >= nodes.len() {
                    return Err(self.corrupt(format!("BVH child index {at} out of range")));
                }
                let w = nodes.width();
                let pick = (0..w)
                    .map(|i| if last { w - 1 - i } else { i })
                    .map(|i| decode_child(nodes.child(at as usize, i).1))
                    .find(|c| *c != Child::Empty);
                match pick {
                    Some(Child::Inner(c)) => at = c,
                    Some(Child::Leaf { first, count }) => {
                        return Ok(if last {
                            u64::from(first) + u64::from(count)
                        } else {
                            u64::from(first)
                        })
                    }
                    _ => return Ok(0),
                }
            }
            Err(self.corrupt(format!(
                "BVH deeper than the traversal's bound of {}",
                Bvh::max_depth()
            )))
        };
        let (lo, hi) = (descend(false)?, descend(true)?);
        Ok((lo, hi.max(lo)))
    }

    /// The top of the BVH as disjoint subtrees holding every primitive between them, none
    /// holding more than `max_count` unless it is a leaf (module docs). Reads the nodes
    /// opened and two paths down from each subtree kept, not the whole tree. Empty for an
    /// empty scene.
    pub fn top(&self, max_count: u64) -> Result<Vec<TopNode>, SceneFileError> {
        let nodes = self.nodes()?;
        let n = self.t.points as u64;
        let max_count = max_count.max(1);
        let mut opened = vec![false; nodes.len()];
        let mut items: Vec<Item> = Vec::new();
        let mut open = |ni: u32, depth: u32, items: &mut Vec<Item>| -> Result<(), SceneFileError> {
            if ni as usize >= nodes.len() {
                return Err(self.corrupt(format!("BVH child index {ni} out of range")));
            }
            if std::mem::replace(&mut opened[ni as usize], true) {
                return Err(self.corrupt(format!("BVH node {ni} reached twice")));
            }
            if depth > Bvh::max_depth() {
                return Err(self.corrupt("BVH deeper than the traversal's bound".into()));
            }
            for i in 0..nodes.width() {
                let (bounds, code) = nodes.child(ni as usize, i);
                let (lo, hi) = match decode_child(code) {
                    Child::Empty => continue,
                    Child::Leaf { first, count } => {
                        let (lo, hi) = (u64::from(first), u64::from(first) + u64::from(count));
                        if hi > n {
                            return Err(self.corrupt(format!(
                                "BVH leaf [{first}, +{count}) out of range ({n} slots)"
                            )));
                        }
                        (lo, hi)
                    }
                    Child::Inner(c) => self.range_of(&nodes, c)?,
                };
                items.push(Item {
                    bounds,
                    code,
                    lo,
                    hi,
                });
            }
            Ok(())
        };
        let mut depth = 1;
        open(0, depth, &mut items)?;
        loop {
            items.sort_by_key(|it| (it.lo, it.hi));
            let mut expand = vec![false; items.len()];
            let mut end = 0;
            for (k, it) in items.iter().enumerate() {
                // A range that does not start where the previous one ended: a subtree that
                // is not one contiguous run of slots (or a gap after one).
                if it.lo != end && k > 0 {
                    expand[k - 1] = true;
                    expand[k] = true;
                }
                if it.hi - it.lo > max_count {
                    expand[k] = true;
                }
                end = it.hi;
            }
            depth += 1;
            let mut next = Vec::with_capacity(items.len());
            let mut any = false;
            for (it, e) in items.iter().zip(expand) {
                match decode_child(it.code) {
                    Child::Inner(c) if e => {
                        open(c, depth, &mut next)?;
                        any = true;
                    }
                    _ => next.push(*it),
                }
            }
            items = next;
            if !any {
                break;
            }
        }
        Ok(items
            .iter()
            .map(|it| TopNode {
                bounds: it.bounds,
                count: it.hi - it.lo,
            })
            .collect())
    }

    /// Reads the links that pass `link` (tested on each link's own box, as the scene's BVH
    /// bounds it) from the leaves under the nodes whose box passes `node`, and builds their
    /// scene (module docs). `node` must pass every box that holds a box `link` passes.
    /// `opts`: the BVH build of the part (the input index is kept when the file has it).
    pub fn part(
        &self,
        node: impl Fn(&Aabb) -> bool,
        link: impl Fn(&Aabb) -> bool,
        opts: &SceneOptions,
    ) -> Result<ScenePart, SceneFileError> {
        let nodes = self.nodes()?;
        let spheres: Store<Sphere> = self.store(Kind::Spheres)?;
        let parent: Store<u32> = self.store(Kind::Parent)?;
        let n = spheres.len();
        let parent_of = |s: usize| -> Result<Option<u32>, SceneFileError> {
            match parent[s] {
                NO_PARENT => Ok(None),
                p if (p as usize) < n => Ok(Some(p)),
                p => Err(self.corrupt(format!(
                    "predecessor index {p} of slot {s} out of range ({n} points)"
                ))),
            }
        };
        let mut pages = Pages::new(self.map.len());
        let at = |k: Kind| self.t.sections[k as usize - 1].offset as usize;
        let (sp_at, pa_at, no_at) = (at(Kind::Spheres), at(Kind::Parent), at(Kind::Nodes));
        let node_size = nodes.node_bytes() as usize;
        let mut visited = 0u64;
        let mut kept: Vec<u32> = Vec::new();
        let mut seen = vec![0u64; nodes.len().div_ceil(64)];
        let mut stack = vec![(0u32, 1u32)];
        while let Some((ni, depth)) = stack.pop() {
            let at = ni as usize;
            if at >= nodes.len() {
                return Err(self.corrupt(format!(
                    "BVH child index {ni} out of range ({} nodes)",
                    nodes.len()
                )));
            }
            if seen[at / 64] & (1 << (at % 64)) != 0 {
                return Err(self.corrupt(format!("BVH node {ni} reached twice")));
            }
            seen[at / 64] |= 1 << (at % 64);
            if depth > Bvh::max_depth() {
                return Err(self.corrupt(format!(
                    "BVH deeper than the traversal's bound of {}",
                    Bvh::max_depth()
                )));
            }
            visited += 1;
            pages.touch(no_at + at * node_size, node_size);
            for i in 0..nodes.width() {
                let (b, code) = nodes.child(at, i);
                match decode_child(code) {
                    Child::Empty => {}
                    Child::Inner(c) => {
                        if node(&b) {
                            stack.push((c, depth + 1));
                        }
                    }
                    Child::Leaf { first, count } => {
                        if u64::from(first) + u64::from(count) > n as u64 {
                            return Err(self.corrupt(format!(
                                "BVH leaf [{first}, +{count}) out of range ({n} slots)"
                            )));
                        }
                        if !node(&b) {
                            continue;
                        }
                        for s in first as usize..(first + count) as usize {
                            pages.touch(sp_at + 16 * s, 16);
                            pages.touch(pa_at + 4 * s, 4);
                            let ps = parent_of(s)?.map(|p| {
                                pages.touch(sp_at + 16 * p as usize, 16);
                                spheres[p as usize]
                            });
                            if link(&gtubes_geom::link_bounds(spheres[s], ps)) {
                                kept.push(s as u32);
                            }
                        }
                    }
                }
            }
        }
        drop(seen);
        kept.sort_unstable();
        if let Some(w) = kept.windows(2).find(|w| w[0] == w[1]) {
            return Err(self.corrupt(format!("slot {} in two BVH leaves", w[0])));
        }
        let m = kept.len();
        // The predecessors of kept links that are not kept themselves: stored for their
        // spheres (and colours), no primitives.
        let mut preds: Vec<u32> = Vec::new();
        for &s in &kept {
            if let Some(p) = parent_of(s as usize)? {
                if kept.binary_search(&p).is_err() {
                    preds.push(p);
                }
            }
        }
        preds.sort_unstable();
        preds.dedup();
        let sphere_of = |j: usize| spheres[kept[j] as usize];
        let pred_sphere = |j: usize| parent_of(kept[j] as usize).ok().flatten();
        let mut bvh = Bvh::build_fn(
            m,
            |j| gtubes_geom::link_bounds(sphere_of(j), pred_sphere(j).map(|p| spheres[p as usize])),
            &opts.bvh,
        );
        let slots = LocalSlots::new(&mut bvh, &kept, &preds);
        let file_slot = &slots.file_slot;
        let local = |fs: u32| slots.local(fs);
        let total = file_slot.len();
        for &p in &preds {
            pages.touch(sp_at + 16 * p as usize, 16);
            pages.touch(pa_at + 4 * p as usize, 4);
        }
        let local_spheres: Vec<Sphere> = file_slot.iter().map(|&s| spheres[s as usize]).collect();
        let mut links = 0;
        let mut local_parent = Vec::with_capacity(total);
        for (slot, &s) in file_slot.iter().enumerate() {
            local_parent.push(match parent_of(s as usize)? {
                Some(p) if slot < m => {
                    links += 1;
                    local(p)
                }
                _ => NO_PARENT,
            });
        }
        let mut copy = |k: Kind| -> Vec<u8> {
            let s = &self.t.sections[k as usize - 1];
            if s.count == 0 {
                return Vec::new();
            }
            let size = (s.length / s.count) as usize;
            let b = self.bytes(k);
            let mut out = Vec::with_capacity(total * size);
            for &fs in file_slot {
                let at = fs as usize * size;
                pages.touch(s.offset as usize + at, size);
                out.extend_from_slice(&b[at..at + size]);
            }
            out
        };
        let colors: Vec<[u8; 4]> = copy(Kind::Colors)
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let u16s = |b: Vec<u8>| -> Vec<u16> {
            b.chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect()
        };
        let alpha = u16s(copy(Kind::Alpha));
        let material = u16s(copy(Kind::Material));
        let input_index: Vec<u32> = copy(Kind::InputIndex)
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let transparent = alpha.iter().take(m).any(|&a| a < u16::MAX);
        let scene = Scene {
            spheres: local_spheres.into(),
            parent: local_parent.into(),
            colors: colors.into(),
            alpha: alpha.into(),
            material: material.into(),
            uniform_material: self.t.uniform_material,
            material_count: self.t.material_count,
            input_index: input_index.into(),
            bvh,
            links,
            default_color: self.t.default_color,
        };
        Ok(ScenePart {
            scene,
            slots: kept,
            transparent,
            touched_bytes: pages.bytes(),
            nodes: visited,
        })
    }
}

/// A `.gtscene` of either layout opened for reading a part of it: the `f32` layout
/// ([`SceneFile`]) or the compact one ([`crate::CompactFile`]).
pub enum PartFile {
    /// Version 1, the `f32` layout.
    F32(SceneFile),
    /// Version 2, the compact layout.
    Compact(Box<crate::CompactFile>),
}

impl PartFile {
    /// Opens `path` in the layout its header names.
    pub fn open(path: &Path) -> Result<PartFile, SceneFileError> {
        Ok(
            if crate::scene_file_version(path)? == crate::COMPACT_VERSION {
                PartFile::Compact(Box::new(crate::CompactFile::open(path)?))
            } else {
                PartFile::F32(SceneFile::open(path)?)
            },
        )
    }

    /// The extras saved with the scene.
    pub fn extras(&self) -> &SceneExtras {
        match self {
            PartFile::F32(f) => f.extras(),
            PartFile::Compact(f) => f.extras(),
        }
    }

    /// The bounds of the whole scene.
    pub fn bounds(&self) -> Aabb {
        match self {
            PartFile::F32(f) => f.bounds(),
            PartFile::Compact(f) => f.scene().bounds(),
        }
    }

    /// Points of the whole scene.
    pub fn points(&self) -> usize {
        match self {
            PartFile::F32(f) => f.points(),
            PartFile::Compact(f) => f.scene().points(),
        }
    }

    /// Links of the whole scene.
    pub fn links(&self) -> usize {
        match self {
            PartFile::F32(f) => f.links(),
            PartFile::Compact(f) => f.scene().links(),
        }
    }

    /// One more than the largest material id of the whole scene.
    pub fn material_count(&self) -> u32 {
        match self {
            PartFile::F32(f) => f.material_count(),
            PartFile::Compact(f) => f.scene().material_count(),
        }
    }

    /// The file's length in bytes.
    pub fn file_bytes(&self) -> u64 {
        match self {
            PartFile::F32(f) => f.file_bytes(),
            PartFile::Compact(f) => f.file_bytes(),
        }
    }

    /// [`SceneFile::top`] or [`crate::CompactFile::top`].
    pub fn top(&self, max_count: u64) -> Result<Vec<TopNode>, SceneFileError> {
        match self {
            PartFile::F32(f) => f.top(max_count),
            PartFile::Compact(f) => Ok(f.top(max_count)),
        }
    }

    /// [`SceneFile::part`] or [`crate::CompactFile::part`].
    pub fn part(
        &self,
        node: impl Fn(&Aabb) -> bool,
        link: impl Fn(&Aabb) -> bool,
        opts: &SceneOptions,
    ) -> Result<ScenePart, SceneFileError> {
        match self {
            PartFile::F32(f) => f.part(node, link, opts),
            PartFile::Compact(f) => f.part(node, link, opts),
        }
    }
}

/// The slots of a part's local scene (both layouts' `part`): the kept links (sorted file slots)
/// in the leaf order of the BVH built over them, then the predecessors (sorted file slots) the
/// part stores for their spheres alone.
pub(crate) struct LocalSlots<'a> {
    kept: &'a [u32],
    preds: &'a [u32],
    local_of_kept: Vec<u32>,
    /// Local slot → file slot.
    pub file_slot: Vec<u32>,
}

impl<'a> LocalSlots<'a> {
    /// The slots of the leaf order of `bvh`, built over `kept` (the order is dropped after).
    pub(crate) fn new(bvh: &mut Bvh, kept: &'a [u32], preds: &'a [u32]) -> Self {
        let file_slot: Vec<u32> = bvh
            .order()
            .iter()
            .map(|&j| kept[j as usize])
            .chain(preds.iter().copied())
            .collect();
        let mut local_of_kept = vec![0u32; kept.len()];
        for (slot, &j) in bvh.order().iter().enumerate() {
            local_of_kept[j as usize] = slot as u32;
        }
        bvh.drop_order();
        LocalSlots {
            kept,
            preds,
            local_of_kept,
            file_slot,
        }
    }

    /// The local slot of file slot `fs`, a kept link's or a stored predecessor's.
    pub(crate) fn local(&self, fs: u32) -> u32 {
        match self.kept.binary_search(&fs) {
            Ok(j) => self.local_of_kept[j],
            Err(_) => {
                let p = self.preds.binary_search(&fs).expect("a stored predecessor");
                (self.kept.len() + p) as u32
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Ray;

    /// The part that keeps everything is the whole scene (same links, the same hit records
    /// as the mapped scene), the top subtrees count every point once, and damage where a
    /// part reads (a child index out of range, a cycle) is an error naming the file.
    #[test]
    fn whole_part_traces_as_the_mapped_scene_and_damage_is_refused() {
        let set = gtubes_gen::demo_neuron(4);
        let n = set.len();
        let set = set
            .with_colors((0..n).map(|i| [(i % 5) as f32 / 5.0, 0.4, 0.7]).collect())
            .unwrap()
            .with_opacity((0..n).map(|i| 0.4 + (i % 4) as f32 / 8.0).collect())
            .unwrap();
        let d = std::env::temp_dir().join(format!("gtscene-part-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("s.gtscene");
        let mut opts = SceneOptions::default();
        opts.bvh.wide8 = false;
        Scene::build_with(&set, &opts)
            .save(&p, &SceneExtras::default())
            .unwrap();
        let f = SceneFile::open(&p).unwrap();
        let top = f.top(n as u64 / 50).unwrap();
        assert_eq!(top.iter().map(|t| t.count).sum::<u64>(), n as u64);
        assert!(top.len() > 10 && top.iter().all(|t| t.count <= n as u64 / 50 || t.count <= 8));
        let part = f
            .part(|_| true, |_| true, &SceneOptions::default())
            .unwrap();
        assert_eq!(part.slots.len(), n);
        assert!(part.transparent);
        let (whole, _) = Scene::open(&p).unwrap();
        assert_eq!(part.scene.links(), whole.links());
        let b = whole.bounds();
        let (c, e) = (b.center(), b.extent().length());
        let mut hits = 0;
        for i in 0..300 {
            let a = i as f32 * 0.37;
            let dir = Vec3::new(a.cos(), (i as f32 * 0.23).sin(), a.sin()).normalize();
            let ray = Ray::new(
                c - dir * e + Vec3::new(0.0, (i % 15) as f32 - 7.0, 0.0) * (e * 0.01),
                dir,
            );
            let want = whole.closest(&ray, 0.0, f32::INFINITY);
            let got = part.scene.closest(&ray, 0.0, f32::INFINITY);
            assert_eq!(want.is_some(), got.is_some(), "ray {i}");
            if let (Some(w), Some(g)) = (want, got) {
                hits += 1;
                assert_eq!(w.t.to_bits(), g.t.to_bits(), "ray {i}");
                assert_eq!(
                    w.color.map(f32::to_bits),
                    g.color.map(f32::to_bits),
                    "ray {i}"
                );
                assert_eq!(w.alpha.to_bits(), g.alpha.to_bits(), "ray {i}");
            }
        }
        assert!(hits > 20, "{hits} hits");
        // Damage: the root's first inner child pointing out of range, then at the root.
        let bytes = std::fs::read(&p).unwrap();
        let t = Table::read(&p, &bytes).unwrap();
        let nodes_at = t.sections[Kind::Nodes as usize - 1].offset as usize;
        let codes = nodes_at + 24 * 4;
        let inner = (0..4)
            .map(|i| codes + 4 * i)
            .find(|&at| {
                let c = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
                c & (1 << 31) == 0
            })
            .expect("an inner child of the root");
        for (v, want) in [(1u32 << 30, "out of range"), (0, "reached twice")] {
            let mut b = bytes.clone();
            b[inner..inner + 4].copy_from_slice(&v.to_le_bytes());
            let q = d.join("bad.gtscene");
            std::fs::write(&q, &b).unwrap();
            let f = SceneFile::open(&q).unwrap();
            // The walk names the damage; the top's descents may meet a cycle as depth.
            for (e, want) in [
                (
                    f.part(|_| true, |_| true, &SceneOptions::default()).err(),
                    want,
                ),
                (f.top(1).err(), "the file is corrupt"),
            ] {
                let e = e.expect("damage found").to_string();
                assert!(
                    e.starts_with(&q.display().to_string()) && e.contains(want),
                    "{e}"
                );
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
