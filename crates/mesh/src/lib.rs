//! gtubes-mesh: the triangle baseline of the paper's Table 3, in the same engine as the tubes.
//!
//! A tessellated tube set is what VTK and ParaView users render (`vtkTubeFilter`, sphere
//! glyphs); the paper measures its memory against the exact primitive. This crate makes that
//! mesh with every vertex on the exact tube surface ([`tessellate`]), writes it for Blender and
//! ParaView ([`save`]: binary PLY or ASCII OBJ), and traces it with the same BVH
//! (`gtubes-bvh`) as the tubes. [`MeshScene`] implements `gtubes-scene`'s `Traceable`, so every
//! renderer of `gtubes-render` draws it with the same camera, tile loop and shading as the tube
//! scene (`trace.rs`), and memory and frame rate of tubes and triangles compare directly with
//! nothing else changed.
//!
//! ```
//! use gtubes_mesh::{tessellate, MeshScene, Quality};
//! use gtubes_math::{Ray, Vec3};
//!
//! let set = gtubes_gen::y_branch(); // 5 spheres, 4 links
//! let mesh = tessellate(&set, Quality::PAPER).unwrap();
//! assert_eq!(mesh.triangles.len(), 5 * 960 + 4 * 124);
//! let scene = MeshScene::build(mesh, set.stats().links).unwrap();
//! let hit = scene.closest(&Ray::new(Vec3::new(0.0, 2.0, 10.0), -Vec3::Z), 0.0, f32::INFINITY);
//! // The exact trunk surface is at 10 - 0.950..: the inscribed mesh lies just behind it.
//! let t = hit.unwrap().t;
//! assert!(t > 10.0 - 0.9503 && t < 10.0 - 0.945, "{t}");
//! ```
#![deny(missing_docs)]

mod quality;
mod scene;
mod tessellate;
mod trace;
pub mod triangle;
mod write;

pub use quality::{Quality, MAX_SIDES};
pub use scene::{MeshMemory, MeshScene};
pub use tessellate::{tessellate, Mesh, TooLarge, DEFAULT_COLOR};
pub use write::{save, write_obj, write_ply, MeshFormat, WriteError};

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

/// Bounds of the exact tubes (the union of the tight link boxes the tube scene's BVH is built
/// over), so a mesh bench fits the camera exactly as the tube bench does: the inscribed mesh's
/// own bounds are a little smaller and would move the fitted camera.
pub fn tube_bounds(set: &gtubes_tubes::TubeSet) -> gtubes_math::Aabb {
    use rayon::prelude::*;
    (0..set.len())
        .into_par_iter()
        .map(|i| {
            let b = match set.parent()[i] {
                gtubes_tubes::NO_PARENT => None,
                p => Some(set.points()[p as usize]),
            };
            gtubes_geom::link_bounds(set.points()[i], b)
        })
        .filter(|b| !b.is_empty())
        .reduce(|| gtubes_math::Aabb::EMPTY, |a, b| a.union(&b))
}
