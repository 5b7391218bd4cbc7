//! A traceable triangle mesh: the same AABB-only BVH (`gtubes-bvh`, same build options) as the
//! tube scene, so the two compare on primitives alone.
//!
//! Triangles are stored in BVH leaf order, as `gtubes-scene` stores points, so a leaf is a
//! contiguous run of index triples and no primitive index array is kept. Vertices stay shared
//! (12 B per vertex + 12 B per triangle): an indexed mesh is what VTK, ParaView and Blender hold,
//! so the memory figure is theirs, not a ray-tracing layout padded for speed.

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_geom::Surface;
use gtubes_math::{srgb, Aabb, Ray, Vec3};
use gtubes_scene::{Hit, SurfaceHit};
use rayon::prelude::*;

use crate::triangle::ShearedRay;
use crate::Mesh;
#[cfg(doc)]
use gtubes_scene::Traceable;

/// Bytes a mesh scene holds, by kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshMemory {
    /// Vertex positions, 12 B each.
    pub vertices: usize,
    /// Triangle indices, 12 B each.
    pub indices: usize,
    /// BVH nodes.
    pub bvh: usize,
    /// Normals (12 B) and colours (4 B) per vertex: shading attributes.
    pub attributes: usize,
    /// Links of the tube set the mesh was made from: the denominator of bytes per link.
    pub links: usize,
}

impl MeshMemory {
    /// Vertices + indices + BVH: the figure beside the tube scene's geometry + BVH.
    pub fn total(&self) -> usize {
        self.vertices + self.indices + self.bvh
    }

    /// [`MeshMemory::total`] per link.
    pub fn bytes_per_link(&self) -> f64 {
        if self.links == 0 {
            0.0
        } else {
            self.total() as f64 / self.links as f64
        }
    }
}

/// Mesh + BVH, triangles in BVH order.
pub struct MeshScene {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    colors: Vec<[u8; 4]>,
    triangles: Vec<[u32; 3]>,
    bvh: Bvh,
    links: usize,
}

impl MeshScene {
    /// Builds the BVH over the triangles' boxes and reorders the triangles into leaf order.
    /// `links` is only recorded for bytes per link. Errors when the triangle count exceeds what
    /// the BVH addresses.
    pub fn build(mesh: Mesh, links: usize) -> Result<MeshScene, String> {
        Self::build_with(mesh, links, &BuildOptions::default())
    }

    /// [`MeshScene::build`] with explicit BVH options.
    pub fn build_with(mesh: Mesh, links: usize, opts: &BuildOptions) -> Result<MeshScene, String> {
        let Mesh {
            positions,
            normals,
            colors,
            triangles,
            ..
        } = mesh;
        let boxes: Vec<Aabb> = triangles
            .par_iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                Aabb::new(a.min(b).min(c), a.max(b).max(c))
            })
            .collect();
        let mut bvh = Bvh::try_build(&boxes, opts)?;
        drop(boxes);
        let triangles: Vec<[u32; 3]> = bvh
            .order()
            .par_iter()
            .map(|&i| triangles[i as usize])
            .collect();
        bvh.drop_order();
        Ok(MeshScene {
            positions,
            normals,
            colors,
            triangles,
            bvh,
            links,
        })
    }

    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Number of vertices.
    pub fn vertices(&self) -> usize {
        self.positions.len()
    }

    /// Bounds of every triangle.
    pub fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    /// Bytes held, by kind.
    pub fn memory(&self) -> MeshMemory {
        MeshMemory {
            vertices: self.positions.len() * 12,
            indices: self.triangles.len() * 12,
            bvh: self.bvh.memory_bytes(),
            attributes: self.normals.len() * 12 + self.colors.len() * 4,
            links: self.links,
        }
    }

    /// The three corners of triangle `slot` (BVH order).
    #[inline(always)]
    pub fn corners(&self, slot: u32) -> [Vec3; 3] {
        self.triangles[slot as usize].map(|i| self.positions[i as usize])
    }

    /// Nearest hit with `t_min < t < t_max` (also [`Traceable::closest`]).
    pub fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let sr = ShearedRay::new(ray);
        let mut best: Option<(u32, f32, [f32; 3])> = None;
        self.bvh.closest(ray, t_min, t_max, |first, count, t_far| {
            for slot in first..first + count {
                let [a, b, c] = self.corners(slot);
                if let Some((t, w)) = sr.intersect(a, b, c, t_min, *t_far) {
                    *t_far = t;
                    best = Some((slot, t, w));
                }
            }
        });
        let (slot, t, w) = best?;
        Some(self.hit_record(ray, slot, t, w))
    }

    /// True when some triangle lies on the ray with `t_min < t < t_max`.
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        let sr = ShearedRay::new(ray);
        self.bvh.any(ray, t_min, t_max, |first, count, t_far| {
            (first..first + count).any(|slot| {
                let [a, b, c] = self.corners(slot);
                sr.intersect(a, b, c, t_min, t_far).is_some()
            })
        })
    }

    /// Every triangle crossing on the ray with `t_min < t < t_max`, nearest first, into
    /// `out` (cleared first): the mesh's "surfaces" (crate docs, `trace.rs`). A crossing enters
    /// where the interpolated outward normal faces the ray. Two crossings at the same `t` in the
    /// same sense (to rounding) are one: a ray through an edge or a vertex meets every triangle there.
    pub fn crossings(&self, ray: &Ray, t_min: f32, t_max: f32, out: &mut Vec<SurfaceHit>) {
        out.clear();
        let sr = ShearedRay::new(ray);
        self.bvh.any(ray, t_min, t_max, |first, count, _| {
            for slot in first..first + count {
                let [a, b, c] = self.corners(slot);
                if let Some((t, w)) = sr.intersect(a, b, c, t_min, t_max) {
                    out.push(SurfaceHit {
                        t,
                        slot,
                        surface: Surface::Sphere,
                        entering: self.normal_at(slot, w).dot(ray.dir) < 0.0,
                    });
                }
            }
            false
        });
        out.sort_unstable_by(|a, b| a.t.total_cmp(&b.t).then(a.slot.cmp(&b.slot)));
        // A ray through an edge or a vertex meets every triangle there, at `t` equal to
        // rounding: one crossing (the scale is the tube scene's merge tolerance, 2⁻¹⁹).
        let scale = ray.origin.abs().max_element();
        out.dedup_by(|b, a| {
            a.entering == b.entering && b.t - a.t <= (scale + b.t.abs()) * (1.0 / 524_288.0)
        });
    }

    /// The shading record of a crossing: the same hit as [`MeshScene::closest`] at that point.
    pub fn crossing_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        let [a, b, c] = self.corners(s.slot);
        // The triangle was crossed at `s.t`: the same test over a range that holds it gives the
        // same weights.
        let w = ShearedRay::new(ray)
            .intersect(a, b, c, f32::NEG_INFINITY, f32::INFINITY)
            .map_or([1.0 / 3.0; 3], |(_, w)| w);
        self.hit_record(ray, s.slot, s.t, w)
    }

    /// Interpolated unit vertex normal at weights `w`, the face normal where they cancel.
    #[inline]
    fn normal_at(&self, slot: u32, w: [f32; 3]) -> Vec3 {
        let tri = self.triangles[slot as usize];
        let n = tri
            .iter()
            .zip(w)
            .fold(Vec3::ZERO, |s, (&i, wi)| s + self.normals[i as usize] * wi);
        n.try_normalize().unwrap_or_else(|| {
            let [a, b, c] = self.corners(slot);
            (b - a).cross(c - a).normalize_or_zero()
        })
    }

    /// The hit record of triangle `slot` at `t` with barycentric weights `w`: colour
    /// interpolated from the vertices, opacity 1, material 0.
    fn hit_record(&self, ray: &Ray, slot: u32, t: f32, w: [f32; 3]) -> Hit {
        let tri = self.triangles[slot as usize];
        let normal = self.normal_at(slot, w);
        let mut color = [0.0f32; 3];
        for (&i, wi) in tri.iter().zip(w) {
            let c = self.colors[i as usize];
            for k in 0..3 {
                color[k] += srgb::srgb8_to_linear(c[k]) * wi;
            }
        }
        Hit {
            t,
            position: ray.at(t),
            normal,
            color,
            slot,
            u: 0.0,
            surface: Surface::Sphere,
            alpha: 1.0,
            material: 0,
        }
    }
}
