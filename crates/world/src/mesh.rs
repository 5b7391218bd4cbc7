//! A context mesh: a file's triangles with their own colour, opacity and material, as a
//! traceable [`MeshScene`].

use gtubes_formats::MeshData;
use gtubes_math::{srgb, Vec3};
use gtubes_mesh::{Mesh, MeshScene};

/// How one context mesh is drawn. Its material is the world's: mesh `k` has id
/// `tube materials + k` (crate docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshLook {
    /// Linear RGB; `None`: the file's vertex colours, or [`DEFAULT_MESH_COLOR`] without them.
    pub color: Option<[f32; 3]>,
    /// Opacity in `[0, 1]` (1: opaque; below 1 the mesh is composited with every crossing).
    pub opacity: f32,
}

impl Default for MeshLook {
    fn default() -> Self {
        MeshLook {
            color: None,
            opacity: 1.0,
        }
    }
}

/// Light grey, the usual colour of a context surface.
pub const DEFAULT_MESH_COLOR: [f32; 3] = [0.6, 0.6, 0.6];

/// One mesh of a [`World`](crate::World): the scene and its look.
pub struct ContextMesh {
    pub(crate) scene: MeshScene,
    pub(crate) look: MeshLook,
}

impl ContextMesh {
    /// Builds the BVH over `data`'s triangles; vertex normals are the area-weighted face
    /// normals of the file's winding (a mesh with inconsistent winding shades, but its
    /// crossings' entering/leaving sense, which only capped cuts of meshes use, is then
    /// meaningless). Errors when the triangle count exceeds what the BVH addresses.
    pub fn new(data: &MeshData, look: MeshLook) -> Result<ContextMesh, String> {
        if !(0.0..=1.0).contains(&look.opacity) {
            return Err(format!("mesh opacity {} is not in [0, 1]", look.opacity));
        }
        let n = data.positions.len();
        let mut normals = vec![Vec3::ZERO; n];
        for t in &data.triangles {
            let [a, b, c] = t.map(|i| data.positions[i as usize]);
            let fnorm = (b - a).cross(c - a);
            for &i in t {
                normals[i as usize] += fnorm;
            }
        }
        for v in &mut normals {
            *v = v.normalize_or(Vec3::Z);
        }
        let enc = |c: [f32; 3]| {
            let [r, g, b] = c.map(srgb::linear_to_srgb8);
            [r, g, b, 255]
        };
        let colors = match look.color {
            Some(c) => vec![enc(c); n],
            None if data.colors.len() == n => data
                .colors
                .iter()
                .map(|c| [c[0], c[1], c[2], 255])
                .collect(),
            None => vec![enc(DEFAULT_MESH_COLOR); n],
        };
        let mesh = Mesh {
            positions: data.positions.clone(),
            normals,
            colors,
            triangles: data.triangles.clone(),
            stumps: 0,
            spheres: 0,
        };
        Ok(ContextMesh {
            scene: MeshScene::build(mesh, 0)?,
            look,
        })
    }

    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.scene.triangles()
    }

    /// Box of its triangles.
    pub fn bounds(&self) -> gtubes_math::Aabb {
        self.scene.bounds()
    }

    /// How it is drawn.
    pub fn look(&self) -> MeshLook {
        self.look
    }
}
