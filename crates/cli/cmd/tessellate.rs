//! `gtubes tessellate IN -o OUT`: the triangle mesh of the tubes, for Blender and ParaView.

use anyhow::{Context, Result};
use std::time::Instant;

use crate::flags::TessellateArgs;
use crate::job;

pub fn run(a: &TessellateArgs) -> Result<()> {
    let quality = a.mesh.quality().map_err(anyhow::Error::msg)?;
    // Fail on the output name before minutes of loading and tessellating.
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            anyhow::bail!(
                "{}: cannot write: folder {} does not exist",
                a.output.display(),
                dir.display()
            );
        }
    }
    let format = gtubes_mesh::MeshFormat::from_path(&a.output)?;
    let o = gtubes_request::Overrides {
        style: crate::request::style(&a.style, &crate::request::given(&a.input, &a.explicit)),
        ..Default::default()
    };
    let input = crate::request::open(&a.input, &o)?.load(&job::Stderr)?;
    let estimate = estimated_bytes(&input.tubes, quality, format);
    if estimate.bytes > warn_bytes() {
        eprintln!(
            "gtubes: warning: {} will be about {} ({} triangles, {} vertices at {}); \
             fewer --sides or --sphere-stacks make it smaller",
            a.output.display(),
            if estimate.bytes >= 1_000_000_000 {
                format!("{:.2} GB", estimate.bytes as f64 / 1e9)
            } else {
                format!("{:.1} MB", estimate.bytes as f64 / 1e6)
            },
            estimate.triangles,
            estimate.vertices,
            quality.name()
        );
    }
    let mesh = job::with_threads(a.threads, || {
        let _stage = crate::progress::Stage::new(format!(
            "tessellating {} points ({})",
            input.tubes.len(),
            quality.name()
        ));
        gtubes_mesh::tessellate(&input.tubes, quality)
    })??;
    let t0 = Instant::now();
    let comment = format!(
        "gtubes tessellate {} ({}: {} sides, {} sphere stacks, caps {})",
        a.input,
        quality.name(),
        quality.sides(),
        quality.sphere_stacks(),
        quality.caps()
    );
    gtubes_mesh::save(&a.output, &mesh, &comment)?;
    let bytes = std::fs::metadata(&a.output)
        .map(|m| m.len())
        .with_context(|| format!("{}: cannot read back", a.output.display()))?;
    eprintln!(
        "gtubes: wrote {} triangles, {} vertices ({} spheres, {} stumps) to {} ({:.1} MB, {:.2} s)",
        mesh.triangles.len(),
        mesh.positions.len(),
        mesh.spheres,
        mesh.stumps,
        a.output.display(),
        bytes as f64 / 1e6,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The size of the mesh file and its counts.
struct Estimate {
    bytes: u64,
    vertices: u64,
    triangles: u64,
}

/// The size of the mesh file, from the counts `gtubes_mesh::tessellate` will produce: one
/// sphere per point with a positive radius (when the quality has spheres), one stump per
/// non-degenerate link. PLY: 27 bytes a vertex, 13 a triangle, plus about 400 of header; OBJ:
/// an average of its decimal text (about 90 bytes a vertex, 55 a triangle).
fn estimated_bytes(
    tubes: &gtubes_tubes::TubeSet,
    q: gtubes_mesh::Quality,
    format: gtubes_mesh::MeshFormat,
) -> Estimate {
    let s = tubes.stats();
    let stumps = (s.cylinders + s.cones) as u64;
    let spheres = if q.sphere_stacks() > 0 {
        tubes.points().iter().filter(|p| p.radius > 0.0).count() as u64
    } else {
        0
    };
    let vertices = stumps * q.vertices_per_link() as u64 + spheres * q.vertices_per_sphere() as u64;
    let triangles =
        stumps * q.triangles_per_link() as u64 + spheres * q.triangles_per_sphere() as u64;
    let bytes = match format {
        gtubes_mesh::MeshFormat::Ply => 400 + 27 * vertices + 13 * triangles,
        gtubes_mesh::MeshFormat::Obj => 90 * vertices + 55 * triangles,
    };
    Estimate {
        bytes,
        vertices,
        triangles,
    }
}

/// Files above this size get a warning before they are written: 1 GB, or the bytes in
/// `GTUBES_WARN_BYTES` (so tests can see the warning without writing a gigabyte).
fn warn_bytes() -> u64 {
    std::env::var("GTUBES_WARN_BYTES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000_000)
}
