//! A traceable triangle mesh: the same AABB-only BVH (`gtubes-bvh`, same build options) as the
//! tube scene, so the two compare on primitives alone.
//!
//! Triangles are stored in BVH leaf order, as `gtubes-scene` stores points, so a leaf is a
//! contiguous run of index triples and no primitive index array is kept. Vertices stay shared
//! (12 B per vertex + 12 B per triangle): an indexed mesh is what VTK, ParaView and Blender hold,
//! so the memory figure is theirs, not a ray-tracing layout padded for speed.

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_math::{srgb, Aabb, Ray, Vec3};
use rayon::prelude::*;

use crate::triangle::ShearedRay;
use crate::Mesh;

/// A closest hit on the mesh, with what eye-light shading needs.
#[derive(Clone, Copy, Debug)]
pub struct MeshHit {
    /// Distance along the ray (in units of `ray.dir`).
    pub t: f32,
    /// Interpolated unit vertex normal (outward).
    pub normal: Vec3,
    /// Interpolated vertex colour, linear RGB.
    pub color: [f32; 3],
    /// Triangle slot (BVH order).
    pub slot: u32,
}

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

    /// Nearest hit with `t_min < t < t_max`.
    pub fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<MeshHit> {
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
        let tri = self.triangles[slot as usize];
        let n = tri
            .iter()
            .zip(w)
            .fold(Vec3::ZERO, |s, (&i, wi)| s + self.normals[i as usize] * wi);
        let normal = n.try_normalize().unwrap_or_else(|| {
            let [a, b, c] = self.corners(slot);
            (b - a).cross(c - a).normalize_or_zero()
        });
        let mut color = [0.0f32; 3];
        for (&i, wi) in tri.iter().zip(w) {
            let c = self.colors[i as usize];
            for k in 0..3 {
                color[k] += srgb::srgb8_to_linear(c[k]) * wi;
            }
        }
        Some(MeshHit {
            t,
            normal,
            color,
            slot,
        })
    }
}
