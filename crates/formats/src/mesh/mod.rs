//! Triangle meshes as context beside the tubes: OBJ, PLY, STL, GIfTI and legacy VTK
//! `POLYGONS`, read into one validated [`MeshData`].
//!
//! Every reader takes `&[u8]` (tests and fuzzers need no files) and fails with a
//! [`FormatError`] naming the file and the line (text) or byte offset (binary) and the problem.
//! Binary counts are checked against the bytes left before anything is allocated for them.
//! Polygons with more than three corners are fanned from their first corner (exact for the
//! convex polygons these formats hold); polygons with fewer are skipped with a warning.
//!
//! What each reader keeps is documented in its module: positions, per-vertex colours where the
//! format has them (OBJ `v x y z r g b`, PLY `red green blue`), and faces. Normals, texture
//! coordinates and materials are not read: the renderer shades with vertex normals made from
//! the faces.

mod gifti;
mod obj;
mod ply;
mod stl;
mod vtk;

use std::path::Path;

use gtubes_math::Vec3;

use crate::{ErrorKind, FormatError, Location};

pub use gifti::parse_gifti;
pub use obj::parse_obj;
pub use ply::parse_ply;
pub use stl::parse_stl;
pub use vtk::parse_vtk_mesh;

/// A validated triangle mesh: finite positions, every index in range, at least one triangle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshData {
    /// Vertex positions, in the file's units.
    pub positions: Vec<Vec3>,
    /// sRGB colour of each vertex, or empty when the file gives none.
    pub colors: Vec<[u8; 3]>,
    /// Vertex indices, three per triangle, each `< positions.len()`, in the file's winding.
    pub triangles: Vec<[u32; 3]>,
    /// Oddities that did not stop the load (skipped sections, degenerate polygons).
    pub warnings: Vec<String>,
}

/// The mesh formats [`parse_mesh`] knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum MeshFormat {
    /// Wavefront `.obj`.
    Obj,
    /// Stanford `.ply` (ASCII, binary little- and big-endian).
    Ply,
    /// `.stl` (binary and ASCII).
    Stl,
    /// GIfTI surface `.gii` (ASCII, Base64Binary, GZipBase64Binary).
    Gifti,
    /// Legacy VTK polydata `.vtk` with `POLYGONS`.
    Vtk,
}

impl MeshFormat {
    /// The format a file name's extension names (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<MeshFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "obj" => MeshFormat::Obj,
            "ply" => MeshFormat::Ply,
            "stl" => MeshFormat::Stl,
            "gii" => MeshFormat::Gifti,
            "vtk" => MeshFormat::Vtk,
            _ => return None,
        })
    }
}

/// Parses a mesh held in memory; the format comes from `name`'s extension.
pub fn parse_mesh(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let Some(format) = MeshFormat::from_path(Path::new(name)) else {
        let extension = Path::new(name)
            .extension()
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default();
        let msg =
            format!("unknown mesh format {extension:?}: expected .obj, .ply, .stl, .gii or .vtk");
        return Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::BadHeader(msg),
        ));
    };
    match format {
        MeshFormat::Obj => parse_obj(name, bytes),
        MeshFormat::Ply => parse_ply(name, bytes),
        MeshFormat::Stl => parse_stl(name, bytes),
        MeshFormat::Gifti => parse_gifti(name, bytes),
        MeshFormat::Vtk => parse_vtk_mesh(name, bytes),
    }
}

/// Reads and parses the mesh file at `path` ([`parse_mesh`]).
pub fn load_mesh(path: &Path) -> Result<MeshData, FormatError> {
    if path.is_dir() {
        return Err(FormatError::new(
            path.display().to_string(),
            Location::None,
            ErrorKind::NotAFile,
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    parse_mesh(&path.display().to_string(), &bytes)
}

/// What the readers build: positions, optional colours and triangles, checked at the end.
#[derive(Default)]
pub(crate) struct Builder {
    pub(crate) mesh: MeshData,
    /// Polygons with fewer than three corners, skipped.
    degenerate: usize,
}

impl Builder {
    /// Adds a polygon, fanned from its first corner.
    pub(crate) fn polygon(&mut self, corners: &[u32]) {
        if corners.len() < 3 {
            self.degenerate += 1;
            return;
        }
        for k in 1..corners.len() - 1 {
            self.mesh
                .triangles
                .push([corners[0], corners[k], corners[k + 1]]);
        }
    }

    /// Checks what was read: finite positions, colours for all or none, every index in range,
    /// at least one triangle.
    pub(crate) fn finish(mut self, name: &str) -> Result<MeshData, FormatError> {
        let m = &mut self.mesh;
        if let Some(i) = m.positions.iter().position(|p| !p.is_finite()) {
            return Err(FormatError::new(
                name,
                Location::Point(i),
                ErrorKind::Syntax("vertex position is NaN or infinite".into()),
            ));
        }
        if !m.colors.is_empty() && m.colors.len() != m.positions.len() {
            let msg = format!(
                "{} of {} vertices have a colour: all or none must",
                m.colors.len(),
                m.positions.len()
            );
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::BadHeader(msg),
            ));
        }
        let n = m.positions.len() as u64;
        if let Some((f, &i)) = m
            .triangles
            .iter()
            .enumerate()
            .find_map(|(f, t)| t.iter().find(|&&i| u64::from(i) >= n).map(|i| (f, i)))
        {
            let msg = format!(
                "triangle {f} uses vertex {i}, but the file has {n} vertices (a cut-out of a \
                 bigger mesh?)"
            );
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::BadHeader(msg),
            ));
        }
        if self.degenerate > 0 {
            m.warnings.push(format!(
                "{name}: {} polygons with fewer than 3 corners are skipped",
                self.degenerate
            ));
        }
        if m.triangles.is_empty() {
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::Empty("the mesh has no triangles".into()),
            ));
        }
        Ok(self.mesh)
    }
}

/// The 1-based line of byte `at` in `b`.
pub(crate) fn line_of(b: &[u8], at: usize) -> usize {
    1 + memchr::memchr_iter(b'\n', &b[..at.min(b.len())]).count()
}

/// A truncation error at byte `at`: `need` more bytes were needed there.
pub(crate) fn truncated(name: &str, at: usize, need: u64, len: usize) -> FormatError {
    FormatError::new(
        name,
        Location::Offset(at as u64),
        ErrorKind::Truncated {
            expected: (at as u64).saturating_add(need),
            found: len as u64,
        },
    )
}

/// sRGB byte of a colour component given as 0..1 (OBJ, PLY floats) or 0..255 (PLY bytes).
pub(crate) fn unit_to_u8(v: f64) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}
