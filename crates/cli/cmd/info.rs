use anyhow::Result;
use gtubes_request::info::{self, describe, type_name};
use serde_json::json;

use crate::flags::InfoArgs;
use crate::job;

pub fn run(a: &InfoArgs) -> Result<()> {
    if let Some((file, index)) = super::info_volume::volume_input(&a.input) {
        return super::info_volume::run(a, file, index);
    }
    let o = gtubes_request::Overrides {
        style: crate::request::style(&a.style, &crate::request::given(&a.input, &a.explicit)),
        ..Default::default()
    };
    let req = crate::request::open(&a.input, &o)?;
    let input = req.load(&job::Stderr)?;
    // A data file (not a scene file): what it holds besides the geometry (attributes, SWC
    // types, header), from the file as loaded before styling (read a second time, quietly).
    let file = if a.input.to_ascii_lowercase().ends_with(".toml") {
        None
    } else {
        Some(describe(&gtubes_request::sample::load_sampled(
            &a.input,
            &req.data[0].style,
            &gtubes_request::Quiet,
        )?))
    };
    let s = input.tubes.stats();
    let mem = job::with_threads(a.threads, || job::build_scene(&input.tubes).memory())?;
    let b = s.bounds;
    // Per-point opacity (a scene file's `opacity`, --opacity-by): its range, or none (opaque).
    let opacity = info::opacity_range(&input.tubes);
    if a.json {
        let mut v = info::summary(&a.input, &input.tubes, &mem);
        if let Some(f) = &file {
            f.add_to(&mut v);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("input          {}", a.input);
    println!("points         {}", s.points);
    println!(
        "links          {}  ({} cylinders, {} cones, {} degenerate)",
        s.links, s.cylinders, s.cones, s.degenerate
    );
    println!("roots          {}  (lines or trees)", s.roots);
    if let Some(f) = &file {
        if !f.types.is_empty() {
            let t: Vec<String> = f
                .types
                .iter()
                .map(|&(t, n)| format!("{n} {}", type_name(t)))
                .collect();
            println!("swc types      {}", t.join(", "));
        }
    }
    println!("bifurcations   {}", s.bifurcations);
    if b.is_empty() {
        println!("bounds         empty");
    } else {
        println!(
            "bounds         [{}, {}, {}] .. [{}, {}, {}]",
            b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
        );
    }
    println!("radius         {} .. {}", s.radius_min, s.radius_max);
    if let Some((lo, hi)) = opacity {
        println!("opacity        {lo} .. {hi}  (per point)");
    }
    println!("geometry       {} bytes", mem.geometry);
    println!("bvh            {} bytes", mem.bvh);
    println!(
        "render data    {} bytes  (colours, materials, index maps)",
        mem.attributes
    );
    println!(
        "bytes/link     {:.2}  (geometry + BVH)",
        mem.bytes_per_link()
    );
    if let Some(f) = &file {
        if f.attributes.is_empty() {
            println!("attributes     none");
        }
        for (k, at) in f.attributes.iter().enumerate() {
            let label = if k == 0 { "attributes" } else { "" };
            println!("{label:<14} {}", at.text());
        }
        print_header(&f.header);
    }
    Ok(())
}

fn print_header(h: &serde_json::Value) {
    let get = |k: &str| h.get(k).map(|v| v.to_string()).unwrap_or_default();
    match h.get("format").and_then(|f| f.as_str()) {
        Some("trk") => {
            println!(
                "trk header     version {}, {} byte order, n_count {}",
                get("version"),
                h["byte_order"].as_str().unwrap_or(""),
                get("n_count")
            );
            println!("  dims         {}", get("dims"));
            println!("  voxel size   {} mm", get("voxel_size"));
            println!("  voxel order  {}", h["voxel_order"].as_str().unwrap_or(""));
            let note = if h["vox_to_ras_recorded"] == json!(true) {
                ""
            } else {
                "  (not recorded: identity assumed)"
            };
            println!("  vox_to_ras   {}{note}", get("vox_to_ras"));
        }
        Some("tck") => {
            println!(
                "tck header     datatype {}, count {}",
                h["datatype"].as_str().unwrap_or(""),
                h["count"].as_str().unwrap_or("absent")
            );
            for f in h["fields"].as_array().into_iter().flatten() {
                println!(
                    "  {:<12} {}",
                    f[0].as_str().unwrap_or(""),
                    f[1].as_str().unwrap_or("").replace('\n', " / ")
                );
            }
        }
        Some("trx") => {
            println!(
                "trx header     positions {}, offsets {}",
                h["positions"].as_str().unwrap_or(""),
                h["offsets"].as_str().unwrap_or("")
            );
            println!("  dimensions   {}", get("dimensions"));
            println!("  voxel_to_rasmm {}", get("voxel_to_rasmm"));
        }
        _ => {}
    }
}
