//! A compact `.gtscene` (version 4) read in parts: what a rank of a data-parallel render
//! needs of it (its brick's links and their ghosts), as [`crate::SceneFile`] does for the
//! `f32` layout.
//!
//! Design. [`CompactFile::open`] is [`CompactScene::open`]: the file is mapped, and the checks
//! that make every query safe run (the tree's structure and the point blocks: 80 B per node
//! and 1 B per point, the file's index, about 6 of its 15 bytes per link; not the offsets,
//! wide spheres or attributes). The tree is the brick index, as in the `f32`
//! file: a node's decoded box holds the exact boxes of the snapped links below it.
//! * [`CompactFile::top`]: the top of the tree as disjoint subtrees with their exact point
//!   counts (one bottom-up pass over the nodes, which the checks have read already).
//! * [`CompactFile::part`]: walks the tree into the children whose decoded box passes a node
//!   test, decodes the spheres and predecessors of the leaves reached, keeps the links whose
//!   own box passes the link test, and builds an `f32` [`Scene`] of them: the decoded spheres
//!   (every bit as the compact kernels see them), their predecessors', colours, opacities and
//!   material ids, its own BVH. The compact kernels hand the same decoded spheres to the same
//!   `gtubes-geom` kernels, so every hit record equals the whole compact scene's. Slots in two
//!   leaves are refused (the open's checks allow them; a part could keep a link twice).
//! * The map is dropped with the [`CompactFile`], so a rank keeps its part alone.

use std::path::{Path, PathBuf};

use gtubes_bvh::Bvh;
use gtubes_math::{Aabb, Sphere};
use gtubes_tubes::NO_PARENT;

use super::file::{self, ALPHA, BLOCKS, COLORS, MATERIAL, NODES, OFFSETS, PREDECESSORS, WIDE};
use super::CompactScene;
use crate::file::{err, SceneExtras, SceneFileError, Section};
use crate::part::{LocalSlots, Pages};
use crate::{Scene, SceneOptions, ScenePart, TopNode};

/// A compact `.gtscene` mapped and checked as [`CompactScene::open`] checks it: the whole
/// scene ([`CompactFile::into_scene`]) or a part of it ([`CompactFile::part`]).
pub struct CompactFile {
    path: PathBuf,
    scene: CompactScene,
    extras: SceneExtras,
    sections: Vec<Section>,
    file_len: u64,
}

impl CompactFile {
    /// Maps `path` with the checks of [`CompactScene::open`].
    pub fn open(path: &Path) -> Result<CompactFile, SceneFileError> {
        let (scene, extras) = CompactScene::open(path)?;
        let map = crate::file::map_file(path)?;
        let t = file::read_table(path, &map)?;
        Ok(CompactFile {
            path: path.to_path_buf(),
            scene,
            extras,
            sections: t.sections,
            file_len: map.len() as u64,
        })
    }

    /// The extras saved with the scene.
    pub fn extras(&self) -> &SceneExtras {
        &self.extras
    }

    /// The whole scene, mapped (what one process renders).
    pub fn scene(&self) -> &CompactScene {
        &self.scene
    }

    /// The whole scene, mapped.
    pub fn into_scene(self) -> (CompactScene, SceneExtras) {
        (self.scene, self.extras)
    }

    /// The file's length in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.file_len
    }

    /// Bytes the open's checks read through: the nodes and the point blocks.
    pub fn checked_bytes(&self) -> u64 {
        self.sections[NODES].length + self.sections[BLOCKS].length
    }

    /// Subtree point counts, by node (children come after their parent: one reverse pass).
    fn counts(&self) -> Vec<u64> {
        let nodes = &self.scene.nodes;
        let mut count = vec![0u64; nodes.len()];
        for i in (0..nodes.len()).rev() {
            let n = &nodes[i];
            let mut c = 0;
            for k in 0..8 {
                if n.live() >> k & 1 == 0 {
                    continue;
                }
                let ch = n.child(k);
                // Nodes the root does not reach were not checked: their children may name
                // anything (their counts are never used).
                c += if ch.count == 0 {
                    count.get(ch.index as usize).copied().unwrap_or(0)
                } else {
                    u64::from(ch.count)
                };
            }
            count[i] = c;
        }
        count
    }

    /// The top of the tree as disjoint subtrees holding every primitive in a leaf between
    /// them, none holding more than `max_count` unless it is a leaf; exact counts. Empty for
    /// an empty scene.
    pub fn top(&self, max_count: u64) -> Vec<TopNode> {
        let nodes = &self.scene.nodes;
        if nodes.is_empty() {
            return Vec::new();
        }
        let count = self.counts();
        let max_count = max_count.max(1);
        let mut out = Vec::new();
        let mut open = vec![0usize];
        while let Some(i) = open.pop() {
            let n = &nodes[i];
            for k in 0..8 {
                if n.live() >> k & 1 == 0 {
                    continue;
                }
                let ch = n.child(k);
                let c = if ch.count == 0 {
                    count[ch.index as usize]
                } else {
                    u64::from(ch.count)
                };
                if ch.count == 0 && c > max_count {
                    open.push(ch.index as usize);
                } else {
                    out.push(TopNode {
                        bounds: n.child_box(k),
                        count: c,
                    });
                }
            }
        }
        out
    }

    fn corrupt(&self, what: String) -> SceneFileError {
        err(&self.path, format!("{what}: the file is corrupt"))
    }

    /// Reads the links that pass `link` (tested on each link's box, as the tree bounds it)
    /// from the leaves under the nodes whose decoded box passes `node`, and builds their
    /// `f32` scene (module docs). `node` must pass every box that holds a box `link` passes.
    pub fn part(
        &self,
        node: impl Fn(&Aabb) -> bool,
        link: impl Fn(&Aabb) -> bool,
        opts: &SceneOptions,
    ) -> Result<ScenePart, SceneFileError> {
        let sc = &self.scene;
        let pts = &sc.points;
        let mut pages = Pages::new(self.file_len as usize);
        let at = |i: usize| self.sections[i].offset as usize;
        let arrays = [at(BLOCKS), at(OFFSETS), at(WIDE), at(PREDECESSORS)];
        let touch_point = |pages: &mut Pages, s: u32| {
            pts.footprint(s, |a, off, len| pages.touch(arrays[a] + off, len));
        };
        let parent_sphere = |s: u32| match pts.parent(s) {
            NO_PARENT => None,
            p => Some(pts.sphere(p)),
        };
        let mut visited = 0u64;
        let mut kept: Vec<u32> = Vec::new();
        if !sc.nodes.is_empty() {
            let mut stack = vec![0usize];
            while let Some(i) = stack.pop() {
                visited += 1;
                pages.touch(
                    at(NODES) + i * std::mem::size_of::<super::QNode>(),
                    std::mem::size_of::<super::QNode>(),
                );
                let n = &sc.nodes[i];
                for k in 0..8 {
                    if n.live() >> k & 1 == 0 || !node(&n.child_box(k)) {
                        continue;
                    }
                    let ch = n.child(k);
                    if ch.count == 0 {
                        stack.push(ch.index as usize);
                        continue;
                    }
                    for s in ch.index..ch.index + ch.count {
                        touch_point(&mut pages, s);
                        let p = pts.parent(s);
                        if p != NO_PARENT {
                            touch_point(&mut pages, p);
                        }
                        let b = gtubes_geom::link_bounds(pts.sphere(s), parent_sphere(s));
                        if link(&b) {
                            kept.push(s);
                        }
                    }
                }
            }
        }
        kept.sort_unstable();
        if let Some(w) = kept.windows(2).find(|w| w[0] == w[1]) {
            return Err(self.corrupt(format!("slot {} in two leaves", w[0])));
        }
        let m = kept.len();
        // Predecessors of kept links that are not kept: stored for their spheres and colours.
        let mut preds: Vec<u32> = kept
            .iter()
            .map(|&s| pts.parent(s))
            .filter(|&p| p != NO_PARENT && kept.binary_search(&p).is_err())
            .collect();
        preds.sort_unstable();
        preds.dedup();
        let mut bvh = Bvh::build_fn(
            m,
            |j| gtubes_geom::link_bounds(pts.sphere(kept[j]), parent_sphere(kept[j])),
            &opts.bvh,
        );
        let slots = LocalSlots::new(&mut bvh, &kept, &preds);
        let file_slot = &slots.file_slot;
        let local = |fs: u32| slots.local(fs);
        let spheres: Vec<Sphere> = file_slot.iter().map(|&s| pts.sphere(s)).collect();
        let mut links = 0;
        let parent: Vec<u32> = file_slot
            .iter()
            .enumerate()
            .map(|(slot, &s)| match pts.parent(s) {
                p if p != NO_PARENT && slot < m => {
                    links += 1;
                    local(p)
                }
                _ => NO_PARENT,
            })
            .collect();
        // The attributes of the stored slots (empty where the file stores none).
        let mut copy = |i: usize, size: usize| {
            if self.sections[i].count > 0 {
                for &fs in file_slot {
                    pages.touch(at(i) + fs as usize * size, size);
                }
            }
        };
        copy(COLORS, 4);
        copy(ALPHA, 2);
        copy(MATERIAL, 2);
        let pick = |v: &[u16]| -> Vec<u16> {
            if v.is_empty() {
                Vec::new()
            } else {
                file_slot.iter().map(|&s| v[s as usize]).collect()
            }
        };
        let colors: Vec<[u8; 4]> = if sc.colors.is_empty() {
            Vec::new()
        } else {
            file_slot.iter().map(|&s| sc.colors[s as usize]).collect()
        };
        let alpha = pick(&sc.alpha);
        let material = pick(&sc.material);
        let transparent = alpha.iter().take(m).any(|&a| a < u16::MAX);
        let scene = Scene {
            spheres: spheres.into(),
            parent: parent.into(),
            colors: colors.into(),
            alpha: alpha.into(),
            material: material.into(),
            uniform_material: sc.uniform_material,
            material_count: sc.material_count,
            input_index: Vec::new().into(),
            bvh,
            links,
            default_color: sc.default_color,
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
