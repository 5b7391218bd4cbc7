//! STL, binary and ASCII.
//!
//! Binary: an 80-byte header, a little-endian `u32` triangle count, then 50 bytes per triangle
//! (normal, three corners as `f32` triples, a 2-byte attribute); the file must be exactly
//! `84 + 50 n` bytes. ASCII: `solid NAME`, then `facet normal … / outer loop / vertex x y z` ×3
//! `/ endloop / endfacet`, `endsolid`. A binary file whose header starts with `solid` (many
//! exporters write that) is told apart by its size, or by bytes no text holds. The stored normals are ignored (the winding
//! gives the face normal), and corners with bit-identical coordinates are welded into one
//! vertex, so the renderer's vertex normals are smooth across shared edges.

use std::collections::HashMap;

use gtubes_math::Vec3;

use crate::mesh::{truncated, Builder, MeshData};
use crate::number::parse_f32;
use crate::FormatError;

/// Parses an STL mesh held in memory.
pub fn parse_stl(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let binary_size = (bytes.len() >= 84).then(|| {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
        84 + 50 * u64::from(n)
    });
    // Text all through its first 512 bytes: a binary header is followed by a count and floats,
    // which hold NUL and non-ASCII bytes.
    let head = &bytes[..bytes.len().min(512)];
    let looks_ascii = bytes.trim_ascii_start().starts_with(b"solid")
        && head
            .iter()
            .all(|&c| c.is_ascii_graphic() || c.is_ascii_whitespace());
    if binary_size == Some(bytes.len() as u64) || !looks_ascii {
        binary(name, bytes)
    } else {
        ascii(name, bytes)
    }
}

struct Weld {
    b: Builder,
    index: HashMap<[u32; 3], u32>,
}

impl Weld {
    fn vertex(&mut self, p: [f32; 3]) -> u32 {
        let key = p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
        let n = self.b.mesh.positions.len() as u32;
        *self.index.entry(key).or_insert_with(|| {
            self.b.mesh.positions.push(Vec3::from(p));
            n
        })
    }
}

fn binary(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    if bytes.len() < 84 {
        return Err(truncated(name, 0, 84, bytes.len()));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    let need = 50 * n as u64;
    let left = bytes.len() as u64 - 84;
    if need > left {
        return Err(truncated(name, 84, need, bytes.len()));
    }
    let mut w = Weld {
        b: Builder::default(),
        index: HashMap::with_capacity(n / 2 + 1),
    };
    w.b.mesh.triangles.reserve(n);
    for k in 0..n {
        let at = 84 + 50 * k + 12;
        let c = |j: usize| {
            let o = at + 4 * j;
            f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]])
        };
        let t = [0, 1, 2].map(|v| w.vertex([c(3 * v), c(3 * v + 1), c(3 * v + 2)]));
        w.b.polygon(&t);
    }
    if left > need {
        w.b.mesh.warnings.push(format!(
            "{name}: {} bytes after the {n} triangles are ignored",
            left - need
        ));
    }
    w.b.finish(name)
}

fn ascii(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let mut w = Weld {
        b: Builder::default(),
        index: HashMap::new(),
    };
    let mut corners: Vec<u32> = Vec::new();
    let mut in_facet = 0usize;
    let mut closed = false;
    for (k, raw) in bytes.split(|&c| c == b'\n').enumerate() {
        let line = k + 1;
        let mut t = raw
            .split(|c| c.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        let err = |msg: String| FormatError::syntax(name, line, msg);
        match t.next() {
            None | Some(b"solid" | b"outer" | b"endloop") => {}
            Some(b"facet") => {
                corners.clear();
                in_facet = line;
            }
            Some(b"vertex") => {
                if in_facet == 0 {
                    return Err(err("a vertex outside a facet".into()));
                }
                let mut p = [0f32; 3];
                for c in &mut p {
                    let tok = t
                        .next()
                        .ok_or_else(|| err("vertex: expected x y z".into()))?;
                    *c = parse_f32(tok).ok_or_else(|| {
                        let s = crate::error::show_token(tok);
                        err(format!("vertex: expected a number, found `{s}`"))
                    })?;
                }
                corners.push(w.vertex(p));
            }
            Some(b"endfacet") => {
                if corners.len() != 3 {
                    return Err(err(format!(
                        "the facet from line {in_facet} has {} vertices, not 3",
                        corners.len()
                    )));
                }
                w.b.polygon(&corners);
                in_facet = 0;
            }
            Some(b"endsolid") => closed = true,
            Some(other) => {
                let o = crate::error::show_token(other);
                return Err(err(format!("unknown keyword `{o}`")));
            }
        }
    }
    if in_facet != 0 {
        return Err(FormatError::syntax(
            name,
            in_facet,
            "this facet has no endfacet".into(),
        ));
    }
    if !closed {
        w.b.mesh.warnings.push(format!(
            "{name}: no `endsolid` line (the file may be cut short)"
        ));
    }
    w.b.finish(name)
}
