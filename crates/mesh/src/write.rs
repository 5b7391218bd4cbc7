//! Mesh files for Blender, ParaView and MeshLab: binary little-endian PLY (the default: 27 B per
//! vertex and 13 B per triangle, loads at disk speed) and ASCII Wavefront OBJ (for tools that
//! take nothing else).
//!
//! PLY: `x y z nx ny nz` as float, `red green blue` as uchar (sRGB), faces as `list uchar uint`.
//! OBJ: `v x y z r g b` (the vertex-colour extension Blender, MeshLab and ParaView read; colours
//! in [0, 1], sRGB), `vn`, and 1-based `f a//a b//b c//c`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::Mesh;

/// A mesh file could not be written; the message names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// The extension names no mesh format.
    #[error("{}: unknown mesh format: use .ply (binary) or .obj (ASCII)", .path.display())]
    UnknownExtension {
        /// The file asked for.
        path: PathBuf,
    },
    /// Creating or writing the file failed.
    #[error("{}: cannot write: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// The formats, chosen by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary little-endian PLY.
    Ply,
    /// ASCII Wavefront OBJ.
    Obj,
}

impl MeshFormat {
    /// The format `path`'s extension names (case-insensitive).
    pub fn from_path(path: &Path) -> Result<MeshFormat, WriteError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("ply") => Ok(MeshFormat::Ply),
            Some("obj") => Ok(MeshFormat::Obj),
            _ => Err(WriteError::UnknownExtension {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// Writes `mesh` to `path` in the format its extension names. `comment` goes into the header.
pub fn save(path: &Path, mesh: &Mesh, comment: &str) -> Result<(), WriteError> {
    let format = MeshFormat::from_path(path)?;
    let io = |source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::create(path).map_err(io)?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    match format {
        MeshFormat::Ply => write_ply(&mut w, mesh, comment),
        MeshFormat::Obj => write_obj(&mut w, mesh, comment),
    }
    .and_then(|_| w.flush())
    .map_err(io)
}

/// Binary little-endian PLY.
pub fn write_ply(w: &mut impl Write, mesh: &Mesh, comment: &str) -> std::io::Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment {}\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        comment.replace('\n', " "),
        mesh.positions.len(),
        mesh.triangles.len()
    )?;
    let mut buf = Vec::with_capacity(27 * 4096);
    for ((p, n), c) in mesh.positions.iter().zip(&mesh.normals).zip(&mesh.colors) {
        for v in p.to_array().into_iter().chain(n.to_array()) {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        buf.extend_from_slice(&c[..3]);
        if buf.len() >= 27 * 4096 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    for t in &mesh.triangles {
        buf.push(3);
        for i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
        if buf.len() >= 27 * 4096 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

/// ASCII OBJ with vertex colours and normals.
pub fn write_obj(w: &mut impl Write, mesh: &Mesh, comment: &str) -> std::io::Result<()> {
    writeln!(w, "# {}", comment.replace('\n', " "))?;
    for (p, c) in mesh.positions.iter().zip(&mesh.colors) {
        let [r, g, b] = [c[0], c[1], c[2]].map(|v| v as f32 / 255.0);
        writeln!(w, "v {} {} {} {r:.4} {g:.4} {b:.4}", p.x, p.y, p.z)?;
    }
    for n in &mesh.normals {
        writeln!(w, "vn {:.6} {:.6} {:.6}", n.x, n.y, n.z)?;
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i as u64 + 1);
        writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    Ok(())
}
