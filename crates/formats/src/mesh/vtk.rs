//! Legacy VTK polydata surfaces: the `POLYGONS` cells (fanned into triangles) over `POINTS`,
//! through the same tokenizer and section walk as the streamline reader (`crate::vtk`): ASCII
//! and big-endian BINARY, versions 1.0 to 5.1, both cell layouts, a missing title line, and the
//! empty title line MRtrix writes. `TRIANGLE_STRIPS`, `LINES` and `VERTICES` are skipped with a
//! warning; attributes are read past and not used.

use gtubes_math::Vec3;

use crate::mesh::{Builder, MeshData};
use crate::vtk::polydata;
use crate::{ErrorKind, FormatError, Location};

/// Parses a legacy VTK polydata surface held in memory.
pub fn parse_vtk_mesh(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let p = polydata(name, bytes)?;
    let mut b = Builder::default();
    b.mesh.warnings = p.warnings;
    for (kind, n) in &p.skipped {
        if kind != "POLYGONS" {
            b.mesh.warnings.push(format!(
                "{name}: {n} {kind} cells are not polygons and are skipped"
            ));
        }
    }
    let Some(cells) = p.polygons else {
        return Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::Empty("no POLYGONS section: not a surface".into()),
        ));
    };
    let npoints = p.xyz.len() / 3;
    b.mesh.positions = p
        .xyz
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    let mut corners = Vec::new();
    for (k, w) in cells.off.windows(2).enumerate() {
        corners.clear();
        for &i in &cells.conn[w[0] as usize..w[1] as usize] {
            if i < 0 || i as u64 >= npoints as u64 {
                let msg =
                    format!("POLYGONS: cell {k} uses point {i}, but there are {npoints} points");
                return Err(FormatError::new(
                    name,
                    Location::None,
                    ErrorKind::BadHeader(msg),
                ));
            }
            corners.push(i as u32);
        }
        b.polygon(&corners);
    }
    b.finish(name)
}
