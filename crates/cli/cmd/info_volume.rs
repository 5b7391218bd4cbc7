//! `gtubes info VOLUME[:INDEX]`: what a volume file holds (dims, voxel size, affine, type,
//! value range, volumes of a 4-D file, format), as text or `--json`.

use anyhow::Result;
use serde_json::json;

use crate::flags::InfoArgs;

/// The volume file and index `input` names, when it names a volume (`FILE` or `FILE:INDEX`).
pub fn volume_input(input: &str) -> Option<(&str, Option<usize>)> {
    if gtubes_request::is_scene(input) || input == gtubes_request::DEMO {
        return None;
    }
    let p = std::path::Path::new(input);
    if p.is_file() {
        return gtubes_formats::is_volume_file(p).then_some((input, None));
    }
    let (file, index) = gtubes_formats::split_volume_spec(input);
    let p = std::path::Path::new(file);
    (index.is_some() && p.is_file() && gtubes_formats::is_volume_file(p)).then_some((file, index))
}

pub fn run(a: &InfoArgs, file: &str, index: Option<usize>) -> Result<()> {
    let l = gtubes_formats::load_volume(std::path::Path::new(file), index)?;
    for w in &l.warnings {
        eprintln!("gtubes: warning: {w}");
    }
    let v = &l.volume;
    let d = v.dims();
    let m = v.to_world().0;
    let affine: Vec<Vec<f64>> = m
        .iter()
        .map(|r| r.to_vec())
        .chain(std::iter::once(vec![0.0, 0.0, 0.0, 1.0]))
        .collect();
    let range = v.range();
    let (slope, inter) = v.scaling();
    // World box of the voxel centres (corner to corner).
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in 0..8 {
        let idx = [0, 1, 2].map(|a| {
            if c >> a & 1 == 1 {
                d[a] as f64 - 1.0
            } else {
                0.0
            }
        });
        let w = v.to_world().apply(idx);
        for a in 0..3 {
            lo[a] = lo[a].min(w[a]);
            hi[a] = hi[a].max(w[a]);
        }
    }
    if a.json {
        let j = json!({
            "input": file,
            "kind": "volume",
            "format": l.format.name(),
            "gzip": l.gzip,
            "dims": d,
            "volumes": l.count,
            "index": l.index,
            "voxel_size": v.voxel_size(),
            "affine": affine,
            "affine_source": l.affine_source.name(),
            "type": v.voxels().type_name(),
            "stored_type": l.stored_type,
            "scl_slope": slope,
            "scl_inter": inter,
            "min": range.map(|r| r.0),
            "max": range.map(|r| r.1),
            "voxel_bytes": v.voxel_bytes(),
            "acceleration_bytes": gtubes_volume::Macrocells::acceleration_bytes(v.dims()),
            "centres_bbox": {"min": lo, "max": hi},
            "description": l.description,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(());
    }
    let gz = if l.gzip { ", gzip" } else { "" };
    println!("input          {file}");
    println!("format         {}{gz}", l.format.name());
    println!("dims           {} x {} x {}", d[0], d[1], d[2]);
    if l.count > 1 || index.is_some() {
        println!("volumes        {} (showing {})", l.count, l.index);
    }
    let s = v.voxel_size();
    println!("voxel size     {} x {} x {} mm", g(s[0]), g(s[1]), g(s[2]));
    println!(
        "data type      {}  (stored as {})",
        v.voxels().type_name(),
        l.stored_type
    );
    if (slope, inter) != (1.0, 0.0) {
        println!("scaling        value = raw * {slope} + {inter}");
    }
    match range {
        Some((lo, hi)) => println!("value range    {} .. {}", g(lo), g(hi)),
        None => println!("value range    no finite value"),
    }
    println!(
        "affine         index -> RAS+ mm, from the {}",
        l.affine_source.name()
    );
    for r in &affine {
        let row: Vec<String> = r.iter().map(|x| format!("{:>11}", g(*x))).collect();
        println!("  {}", row.join(" "));
    }
    println!(
        "centres box    [{}, {}, {}] .. [{}, {}, {}] mm",
        g(lo[0]),
        g(lo[1]),
        g(lo[2]),
        g(hi[0]),
        g(hi[1]),
        g(hi[2])
    );
    println!("voxel memory   {} bytes", v.voxel_bytes());
    let accel = gtubes_volume::Macrocells::acceleration_bytes(v.dims());
    println!(
        "acceleration   {accel} bytes  (min/max grid of {c}^3 voxels: {:.2}% of the voxels)",
        100.0 * accel as f64 / v.voxel_bytes() as f64,
        c = gtubes_volume::CELL
    );
    if !l.description.is_empty() {
        println!("description    {}", l.description);
    }
    Ok(())
}

/// Up to 6 significant digits, no trailing zeros.
fn g(x: f64) -> String {
    if x.abs() < 5e-10 {
        return "0".into();
    }
    let s = format!(
        "{:.*}",
        (5 - x.abs().log10().floor() as i32).clamp(0, 9) as usize,
        x
    );
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}
