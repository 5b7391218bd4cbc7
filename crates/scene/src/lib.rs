//! A renderable scene: a [`TubeSet`] with its BVH, and the queries renderers use.
//!
//! This crate is the single join between the AABB-only BVH (`gtubes-bvh`) and the tube
//! intersectors (`gtubes-geom`); renderers see only the [`Traceable`] queries (closest hit,
//! occlusion, surfaces along a ray, bounds), which the tube scene, the triangle mesh of
//! `gtubes-mesh` and the Table 1 variants implement, so they never depend on the BVH.
//!
//! Primitives are the paper's option (d), "combined links": primitive `i` is the sphere of point
//! `i` plus the lateral surface of the tangent cone stump to its predecessor. After the build the
//! points are stored in BVH leaf order, so a leaf is a contiguous run of points (no index array:
//! 4 bytes per link saved, and the spheres a ray tests sit next to each other in memory).
//!
//! ```
//! use gtubes_math::{Ray, Vec3};
//! let scene = gtubes_scene::Scene::build(&gtubes_gen::y_branch());
//! let hit = scene.closest(&Ray::new(Vec3::new(0.0, 2.0, 10.0), -Vec3::Z), 0.0, f32::INFINITY);
//! // The trunk is the cone tangent to spheres r = 1 at y = 0 and r = 0.9 at y = 4; at y = 2
//! // its radius is (r0 L + s dr) / sqrt(L² - dr²) = 3.8 / sqrt(15.99).
//! let r = 3.8 / 15.99f32.sqrt();
//! assert!((hit.unwrap().t - (10.0 - r)).abs() < 1e-5);
//! ```
#![deny(missing_docs)]

mod bucketed;
mod compact;
mod file;
mod leaf;
mod memory;
mod part;
mod surfaces;
mod traceable;
mod with_volume;

pub use bucketed::{BucketedBuild, BuildStage, LinkColors, LinkInput};
pub use compact::{CompactError, CompactFile, CompactScene, CompactStats, SnapReport, POINT_BLOCK};
pub use file::{
    is_scene_file, scene_file_version, verify_scene_file, SceneExtras, SceneFileError,
    COMPACT_VERSION, SCENE_MAGIC, SCENE_VERSION,
};
pub use gtubes_bvh::PACKET;
/// The piece of a link a [`Hit`] names (with its slot): re-exported for [`Traceable`]'s users.
pub use gtubes_geom::Surface;
pub use gtubes_volume::{MarchQuery, Span};
pub use memory::MemoryReport;
pub use part::{PartFile, SceneFile, ScenePart, TopNode};
pub use surfaces::{SurfaceHit, SurfaceMode, SurfaceScratch};
pub use traceable::{occluded_leaving_by_closest, Traceable};
pub use with_volume::{WithVolume, SLICE_SLOTS};

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_math::{srgb, Aabb, Ray, Sphere, Store, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// A closest hit, with everything shading needs.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f32,
    /// World-space hit point.
    pub position: Vec3,
    /// Unit outward surface normal.
    pub normal: Vec3,
    /// Colour interpolated along the link (linear RGB).
    pub color: [f32; 3],
    /// Primitive slot (internal, BVH order): pass it back to [`Scene::point_of`]. With
    /// `surface` it names the convex piece that was hit, which secondary rays use to skip self
    /// hits; other [`Traceable`] scenes put their own primitive index here (a triangle slot).
    pub slot: u32,
    /// 0 at the hit primitive's own point, 1 at its predecessor.
    pub u: f32,
    /// Which surface was hit (scenes with one piece per slot, such as triangles, report
    /// [`Surface::Sphere`]).
    pub surface: Surface,
    /// Opacity interpolated along the link like the colour (1 when the set has none); in
    /// `[0, 1]`, since the tube set keeps its opacities there.
    pub alpha: f32,
    /// Material id of the hit point (the tube set's `material`, 0 when it has none); a link
    /// takes its own point's id, never its predecessor's, so a file's tubes never borrow a
    /// neighbouring file's material.
    pub material: u16,
}

/// Tube set + BVH, in BVH order.
pub struct Scene {
    spheres: Store<Sphere>,
    parent: Store<u32>,
    /// sRGB-encoded colour per point (4 B instead of 12 B; decoded per hit), empty if none.
    colors: Store<[u8; 4]>,
    /// Opacity per point as unorm16 (precise enough for the 1% opacities of dense tractography,
    /// half the bytes of f32), empty when the set is opaque.
    alpha: Store<u16>,
    /// Material id per slot, kept only when the points use more than one id (2 B per point
    /// then, none otherwise).
    material: Store<u16>,
    /// The id of every point when `material` is empty.
    uniform_material: u16,
    /// One more than the largest material id used (what the material list must cover).
    material_count: u32,
    /// Input index of each slot, kept only on request (4 B per point).
    input_index: Store<u32>,
    bvh: Bvh,
    links: usize,
    default_color: [f32; 3],
}

/// Options for [`Scene::build_with`].
#[derive(Clone, Debug)]
pub struct SceneOptions {
    /// BVH build parameters.
    pub bvh: BuildOptions,
    /// Keep the map from BVH slot back to the input point index (picking, attributes).
    pub keep_input_index: bool,
    /// Colour of points without a colour of their own (linear RGB).
    pub default_color: [f32; 3],
}

impl Default for SceneOptions {
    fn default() -> Self {
        SceneOptions {
            bvh: BuildOptions::default(),
            keep_input_index: false,
            // The peer harnesses' eye-light colour, so images compare directly.
            default_color: [0.9, 0.8, 0.6],
        }
    }
}

impl Scene {
    /// Builds with default options.
    pub fn build(set: &TubeSet) -> Scene {
        Self::build_with(set, &SceneOptions::default())
    }

    /// Computes tight primitive bounds, builds the BVH and stores the points in leaf order.
    pub fn build_with(set: &TubeSet, opts: &SceneOptions) -> Scene {
        Self::build_from(set, None, opts)
    }

    /// The scene of the primitives `prims` of `set` only (point indices, each the sphere of the
    /// point plus its link to the predecessor, as in the whole scene): a brick of a
    /// data-parallel render. The predecessors of `prims` that are not in it themselves are
    /// stored for their spheres (a link's cone needs its predecessor's sphere) but are no
    /// primitives: a ray meets exactly the surfaces of `prims`, with the same hit records (t,
    /// normal, colour, material) as in the scene of the whole set.
    ///
    /// # Panics
    /// When an index of `prims` is out of range or repeated.
    pub fn build_subset(set: &TubeSet, prims: &[u32], opts: &SceneOptions) -> Scene {
        Self::build_from(set, Some(prims), opts)
    }

    fn build_from(set: &TubeSet, prims: Option<&[u32]>, opts: &SceneOptions) -> Scene {
        let n = set.points().len();
        let m = prims.map_or(n, <[u32]>::len);
        let input = |j: usize| prims.map_or(j, |p| p[j] as usize);
        // The link bounds go straight into the builder's references: an array of them would be
        // alive through the whole build (24 B per point at the peak).
        let mut bvh = Bvh::build_fn(
            m,
            |j| {
                let i = input(j);
                gtubes_geom::link_bounds(set.points()[i], parent_sphere(set, i))
            },
            &opts.bvh,
        );
        // Slot -> input point: the primitives in leaf order, then (a subset only) the
        // predecessors stored for their spheres.
        let order: std::borrow::Cow<[u32]> = match prims {
            None => std::borrow::Cow::Borrowed(bvh.order()),
            Some(p) => {
                std::borrow::Cow::Owned(bvh.order().iter().map(|&j| p[j as usize]).collect())
            }
        };
        // Input point -> slot, scattered in parallel: the serial scatter (one random write per
        // point) was the scene build's one single-core pass. Relaxed loads and stores are plain
        // ones; the swap (an `xchg`) also catches a point given twice.
        let slot_of: Vec<AtomicU32> = (0..n)
            .into_par_iter()
            .map(|_| AtomicU32::new(u32::MAX))
            .collect();
        order.par_iter().enumerate().for_each(|(slot, &i)| {
            let old = slot_of[i as usize].swap(slot as u32, Relaxed);
            assert_eq!(old, u32::MAX, "point {i} given twice");
        });
        let order = match order {
            std::borrow::Cow::Owned(mut o) => {
                for j in 0..m {
                    let p = set.parent()[o[j] as usize];
                    if p != NO_PARENT && slot_of[p as usize].load(Relaxed) == u32::MAX {
                        slot_of[p as usize].store(o.len() as u32, Relaxed);
                        o.push(p);
                    }
                }
                std::borrow::Cow::Owned(o)
            }
            borrowed => borrowed,
        };
        let spheres: Vec<Sphere> = order
            .par_iter()
            .map(|&i| set.points()[i as usize])
            .collect();
        let parent: Vec<u32> = order
            .par_iter()
            .enumerate()
            .map(|(slot, &i)| match set.parent()[i as usize] {
                // Stored predecessors are no primitives: no link of their own.
                _ if slot >= m => NO_PARENT,
                NO_PARENT => NO_PARENT,
                p => slot_of[p as usize].load(Relaxed),
            })
            .collect();
        let colors = if set.colors().is_empty() {
            Vec::new()
        } else {
            order
                .par_iter()
                .map(|&i| encode_srgb(set.colors()[i as usize]))
                .collect()
        };
        let alpha = if set.opacity().is_empty() {
            Vec::new()
        } else {
            order
                .par_iter()
                .map(|&i| (set.opacity()[i as usize] * 65535.0).round() as u16)
                .collect()
        };
        let uniform_material = set.material().first().copied().unwrap_or(0);
        let material = if set.material().iter().all(|&m| m == uniform_material) {
            Vec::new()
        } else {
            order
                .par_iter()
                .map(|&i| set.material()[i as usize])
                .collect()
        };
        let material_count = set.material().iter().max().map_or(1, |&m| u32::from(m) + 1);
        let input_index = if opts.keep_input_index {
            order.to_vec()
        } else {
            Vec::new()
        };
        let links = match prims {
            None => set.parent().iter().filter(|&&p| p != NO_PARENT).count(),
            Some(p) => p
                .iter()
                .filter(|&&i| set.parent()[i as usize] != NO_PARENT)
                .count(),
        };
        drop(order);
        bvh.drop_order();
        Scene {
            spheres: spheres.into(),
            parent: parent.into(),
            colors: colors.into(),
            alpha: alpha.into(),
            material: material.into(),
            uniform_material,
            material_count,
            input_index: input_index.into(),
            bvh,
            links,
            default_color: opts.default_color,
        }
    }

    /// Bounds of everything.
    pub fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    /// Number of control points.
    pub fn points(&self) -> usize {
        self.spheres.len()
    }

    /// Slots per BVH node: 8 (AVX2) or 4.
    pub fn bvh_width(&self) -> usize {
        self.bvh.width()
    }

    /// Number of BVH nodes.
    pub fn bvh_nodes(&self) -> usize {
        self.bvh.node_count()
    }

    /// True when the big arrays are views into a mapped `.gtscene` ([`Scene::open`]).
    pub fn is_mapped(&self) -> bool {
        self.spheres.is_shared()
    }

    /// Number of links.
    pub fn links(&self) -> usize {
        self.links
    }

    /// Bytes held, by kind.
    pub fn memory(&self) -> MemoryReport {
        MemoryReport {
            geometry: self.spheres.len() * std::mem::size_of::<Sphere>()
                + self.parent.len() * std::mem::size_of::<u32>(),
            bvh: self.bvh.memory_bytes(),
            attributes: self.colors.len() * 4
                + self.alpha.len() * 2
                + self.material.len() * std::mem::size_of::<u16>()
                + self.input_index.len() * 4,
            links: self.links,
        }
    }

    /// What [`Scene::memory`] reports for the scene `build_with(set, opts)` would build,
    /// without building it: geometry and attributes exactly (the same rules), `bvh` 0 (only a
    /// build knows its node count).
    pub fn memory_unbuilt(set: &TubeSet, opts: &SceneOptions) -> MemoryReport {
        let n = set.points().len();
        let first = set.material().first().copied().unwrap_or(0);
        let per_point = |keep: bool, bytes: usize| if keep { n * bytes } else { 0 };
        MemoryReport {
            geometry: n * (std::mem::size_of::<Sphere>() + std::mem::size_of::<u32>()),
            bvh: 0,
            attributes: per_point(!set.colors().is_empty(), 4)
                + per_point(!set.opacity().is_empty(), 2)
                + per_point(set.material().iter().any(|&m| m != first), 2)
                + per_point(opts.keep_input_index, 4),
            links: set.parent().iter().filter(|&&p| p != NO_PARENT).count(),
        }
    }

    /// True when some point has an opacity below 1 of its own.
    pub fn has_transparency(&self) -> bool {
        self.alpha.iter().any(|&a| a < u16::MAX)
    }

    /// One more than the largest material id of any point: a material list of at least this
    /// length gives every hit a material.
    pub fn material_count(&self) -> u32 {
        self.material_count
    }

    /// Input point index of a slot, when the scene was built with `keep_input_index`.
    pub fn point_of(&self, slot: u32) -> Option<u32> {
        self.input_index.get(slot as usize).copied()
    }

    /// Nearest surface hit with `t_min < t < t_max`.
    pub fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let (slot, t, surface) = leaf::closest(self, ray, t_min, t_max)?;
        Some(self.hit_record(ray, slot, t, surface))
    }

    /// [`Scene::closest`] of the rays `lanes` of `rays` (bit `i` for `rays[i]`; the other
    /// entries of `out` are set to `None`), traced together through the BVH's packet traversal:
    /// the same hits (the same `t`; two pieces hit at exactly the same `t` may come in the other
    /// order), for about the cost of fewer rays when they are coherent (a block of primary rays).
    pub fn closest_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_min: f32,
        t_max: f32,
        out: &mut [Option<Hit>; PACKET],
    ) {
        let best = leaf::closest_packet(self, rays, lanes, t_min, t_max);
        for ((o, b), ray) in out.iter_mut().zip(best).zip(rays) {
            *o = b.map(|(slot, t, surface)| self.hit_record(ray, slot, t, surface));
        }
    }

    /// [`Scene::closest_packet`] of `K` packets traced as one (bit `8 r + l` of `lanes` for
    /// `rays[r][l]`; the other entries of `out` are set to `None`): the same hits, with one
    /// frustum test per node for all the rays when they share their origin (a block's several
    /// sub-pixel samples). `K` is 1 to 8.
    pub fn closest_packets<const K: usize>(
        &self,
        rays: &[[Ray; PACKET]; K],
        lanes: u64,
        t_min: f32,
        t_max: f32,
        out: &mut [[Option<Hit>; PACKET]; K],
    ) {
        let best = leaf::closest_packets(self, rays, lanes, t_min, t_max);
        for ((o, b), ray) in out
            .iter_mut()
            .flatten()
            .zip(best.iter().flatten())
            .zip(rays.iter().flatten())
        {
            *o = b.map(|(slot, t, surface)| self.hit_record(ray, slot, t, surface));
        }
    }

    /// Work a closest-hit query does: (leaves visited, link tests, hit or not). For benchmarks
    /// and tuning; not a hot path.
    pub fn count_work(&self, ray: &Ray) -> (u32, u32, bool) {
        leaf::count_work(self, ray)
    }

    /// True when anything lies on the ray with `t_min < t < t_max` (shadow rays).
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        leaf::occluded(self, ray, t_min, t_max)
    }

    /// True when a piece other than `(slot, surface)`, which the ray leaves outward, lies on
    /// it with `0 < t < t_max`: [`Traceable::occluded_leaving`], one any-hit traversal.
    pub fn occluded_leaving(&self, ray: &Ray, t_max: f32, slot: u32, surface: Surface) -> bool {
        leaf::occluded_leaving(self, ray, t_max, slot, surface)
    }

    /// [`Scene::occluded_leaving`] of the rays `lanes` of `rays` (bit `i` for `rays[i]`, with
    /// `t_max[i]` and the piece `from[i]` it leaves), traced together through the BVH's packet
    /// traversal: the same answers; returns the occluded lanes.
    pub fn occluded_leaving_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_max: &[f32; PACKET],
        from: &[(u32, Surface); PACKET],
    ) -> u32 {
        leaf::occluded_leaving_packet(self, rays, lanes, t_max, from)
    }

    /// Surface attributes are gathered once, for the winning hit only.
    fn hit_record(&self, ray: &Ray, slot: u32, t: f32, surface: Surface) -> Hit {
        let a = self.spheres[slot as usize];
        let b = self.parent_of(slot);
        let position = ray.at(t);
        // From the ray, not from `position`: the world point is rounded to the grid of its
        // coordinates (0.008 at 1e5), the ray offset is not.
        let normal = gtubes_geom::link_normal_on_ray(a, b, surface, ray.origin, ray.dir, t);
        let u = gtubes_geom::link_u(a, b, position);
        let color = if self.colors.is_empty() {
            self.default_color
        } else {
            let ca = decode_srgb(self.colors[slot as usize]);
            match self.parent[slot as usize] {
                NO_PARENT => ca,
                p => {
                    let cb = decode_srgb(self.colors[p as usize]);
                    [0, 1, 2].map(|k| ca[k] + (cb[k] - ca[k]) * u)
                }
            }
        };
        let alpha = self.alpha_at(slot, u);
        let material = match self.material.get(slot as usize) {
            Some(&m) => m,
            None => self.uniform_material,
        };
        Hit {
            t,
            position,
            normal,
            color,
            slot,
            u,
            surface,
            alpha,
            material,
        }
    }

    /// Opacity of a slot's link at parameter `u`, interpolated like the colour.
    #[inline]
    fn alpha_at(&self, slot: u32, u: f32) -> f32 {
        if self.alpha.is_empty() {
            return 1.0;
        }
        let unorm = |v: u16| f32::from(v) * (1.0 / 65535.0);
        let a = unorm(self.alpha[slot as usize]);
        match self.parent[slot as usize] {
            NO_PARENT => a,
            p => a + (unorm(self.alpha[p as usize]) - a) * u,
        }
    }

    #[inline(always)]
    fn parent_of(&self, slot: u32) -> Option<Sphere> {
        match self.parent[slot as usize] {
            NO_PARENT => None,
            p => Some(self.spheres[p as usize]),
        }
    }
}

fn parent_sphere(set: &TubeSet, i: usize) -> Option<Sphere> {
    match set.parent()[i] {
        NO_PARENT => None,
        p => Some(set.points()[p as usize]),
    }
}

fn encode_srgb(c: [f32; 3]) -> [u8; 4] {
    let [r, g, b] = c.map(srgb::linear_to_srgb8);
    [r, g, b, 255]
}

fn decode_srgb(c: [u8; 4]) -> [f32; 3] {
    [c[0], c[1], c[2]].map(srgb::srgb8_to_linear)
}

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(test)]
mod tests {
    use super::*;

    /// Ids follow their points through the BVH reordering, and one id costs no memory.
    #[test]
    fn material_ids_follow_points() {
        let pts: Vec<Sphere> = (0..40)
            .map(|i| Sphere::new(Vec3::new(3.0 * i as f32, 0.0, 0.0), 1.0))
            .collect();
        let parents = vec![-1i64; 40];
        let set = TubeSet::new(pts, &parents).unwrap();
        let one = Scene::build(&set.clone().with_materials(vec![3; 40]).unwrap());
        assert_eq!(one.memory().attributes, 0);
        assert_eq!(one.material_count(), 4);
        let ids: Vec<u16> = (0..40).map(|i| (i % 3) as u16).collect();
        let many = Scene::build(&set.with_materials(ids).unwrap());
        assert_eq!(many.memory().attributes, 40 * 2);
        for i in 0..40 {
            let ray = Ray::new(Vec3::new(3.0 * i as f32, 0.0, 10.0), -Vec3::Z);
            let a = one.closest(&ray, 0.0, f32::INFINITY).unwrap();
            let b = many.closest(&ray, 0.0, f32::INFINITY).unwrap();
            assert_eq!((a.material, b.material), (3, (i % 3) as u16));
        }
    }

    /// The estimate without a build is the built scene's memory less its BVH.
    #[test]
    fn memory_unbuilt_is_the_built_memory_without_the_bvh() {
        let plain = gtubes_gen::y_branch();
        let n = plain.len();
        let colored = plain.clone().with_colors(vec![[0.5, 0.2, 0.1]; n]).unwrap();
        let ids: Vec<u16> = (0..n).map(|i| (i % 2) as u16).collect();
        let many = plain.clone().with_materials(ids).unwrap();
        for set in [plain, colored, many] {
            let opts = SceneOptions::default();
            let built = Scene::build_with(&set, &opts).memory();
            let est = Scene::memory_unbuilt(&set, &opts);
            assert!(built.bvh > 0);
            assert_eq!(est, MemoryReport { bvh: 0, ..built });
        }
    }

    #[test]
    fn srgb_round_trip() {
        for v in [0.0f32, 0.001, 0.2, 0.5, 0.9, 1.0] {
            let back = decode_srgb(encode_srgb([v; 3]))[0];
            assert!((back - v).abs() < 0.01 * v.max(0.02), "{v} -> {back}");
        }
    }
}
