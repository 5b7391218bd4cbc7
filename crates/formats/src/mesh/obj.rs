//! Wavefront OBJ: `v x y z [r g b]` and `f` lines; everything else is ignored.
//!
//! Face corners are `i`, `i/t`, `i//n` or `i/t/n`; only `i` is used. Indices are 1-based, and
//! negative ones count back from the last vertex read (`-1` is the latest), so a face may only
//! use vertices defined above it (an index past them is an error on that line). Vertex colours
//! (the `v x y z r g b` extension of MeshLab and trimesh, components 0..1) are kept when every
//! vertex has them. `l`, `p`, `vn`, `vt`, groups, smoothing and materials are ignored.

use crate::mesh::{unit_to_u8, Builder, MeshData};
use crate::number::{parse_f32, parse_i64};
use crate::{FormatError, Location};

/// Parses a Wavefront OBJ mesh held in memory.
pub fn parse_obj(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let mut b = Builder::default();
    let mut corners: Vec<u32> = Vec::new();
    let mut uncoloured = 0usize;
    for (k, raw) in bytes.split(|&c| c == b'\n').enumerate() {
        let line = k + 1;
        let body = match memchr::memchr(b'#', raw) {
            Some(h) => &raw[..h],
            None => raw,
        };
        let mut toks = body
            .split(|c| c.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        let Some(key) = toks.next() else { continue };
        let err = |msg: String| FormatError::syntax(name, line, msg);
        match key {
            b"v" => {
                let mut v = [0f32; 6];
                let mut n = 0;
                for t in toks {
                    if n == 6 {
                        return Err(err("a vertex has more than 6 numbers".into()));
                    }
                    v[n] = parse_f32(t).ok_or_else(|| {
                        let s = crate::error::show_token(t);
                        err(format!("vertex: expected a number, found `{s}`"))
                    })?;
                    n += 1;
                }
                match n {
                    3 | 4 => uncoloured += 1,
                    6 => {
                        let c = [v[3], v[4], v[5]].map(|c| unit_to_u8(f64::from(c)));
                        b.mesh.colors.push(c);
                    }
                    _ => return Err(err(format!("a vertex needs 3 numbers (x y z), found {n}"))),
                }
                b.mesh
                    .positions
                    .push(gtubes_math::Vec3::new(v[0], v[1], v[2]));
            }
            b"f" => {
                corners.clear();
                let count = b.mesh.positions.len() as i64;
                for t in toks {
                    let idx = t.split(|&c| c == b'/').next().unwrap_or(t);
                    let i = parse_i64(idx).ok_or_else(|| {
                        let s = crate::error::show_token(t);
                        err(format!("face: expected a vertex index, found `{s}`"))
                    })?;
                    let zero_based = if i > 0 { i - 1 } else { count + i };
                    if i == 0 || zero_based < 0 || zero_based >= count {
                        return Err(err(format!(
                            "face: vertex index {i} does not name one of the {count} vertices \
                             above this line"
                        )));
                    }
                    corners.push(zero_based as u32);
                }
                b.polygon(&corners);
            }
            _ => {}
        }
    }
    if uncoloured > 0 && !b.mesh.colors.is_empty() {
        b.mesh.warnings.push(format!(
            "{name}: only {} of {} vertices have a colour; colours are dropped",
            b.mesh.colors.len(),
            b.mesh.positions.len()
        ));
        b.mesh.colors.clear();
    }
    if b.mesh.positions.len() > u32::MAX as usize {
        return Err(FormatError::new(
            name,
            Location::None,
            crate::ErrorKind::TooLarge("more than 2^32 vertices".into()),
        ));
    }
    b.finish(name)
}
