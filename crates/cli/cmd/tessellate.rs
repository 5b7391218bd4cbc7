//! `gtubes tessellate IN -o OUT`: the triangle mesh of the tubes, for Blender and ParaView.

use anyhow::{Context, Result};
use std::time::Instant;

use crate::flags::TessellateArgs;
use crate::job;

pub fn run(a: &TessellateArgs) -> Result<()> {
    let quality = a.mesh.quality().map_err(anyhow::Error::msg)?;
    // Fail on the output name before minutes of loading and tessellating.
    gtubes_mesh::MeshFormat::from_path(&a.output)?;
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            anyhow::bail!(
                "{}: cannot write: folder {} does not exist",
                a.output.display(),
                dir.display()
            );
        }
    }
    let o = gtubes_request::Overrides {
        style: crate::request::style(&a.style, &crate::request::given(&a.input, &a.explicit)),
        ..Default::default()
    };
    let input = crate::request::open(&a.input, &o)?.load(&job::Stderr)?;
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
