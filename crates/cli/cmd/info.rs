use anyhow::Result;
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
    let bounds = if b.is_empty() {
        json!(null)
    } else {
        json!({"min": [b.min.x, b.min.y, b.min.z], "max": [b.max.x, b.max.y, b.max.z]})
    };
    // Per-point opacity (a scene file's `opacity`, --opacity-by): its range, or none (opaque).
    let opacity = input
        .tubes
        .opacity()
        .iter()
        .fold(None, |r: Option<(f32, f32)>, &v| {
            Some(r.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))))
        });
    if a.json {
        let v = json!({
            "input": a.input,
            "points": s.points, "links": s.links, "roots": s.roots, "bifurcations": s.bifurcations,
            "cylinders": s.cylinders, "cones": s.cones, "degenerate": s.degenerate,
            "bounds": bounds, "radius_min": s.radius_min, "radius_max": s.radius_max,
            "geometry_bytes": mem.geometry, "bvh_bytes": mem.bvh, "attribute_bytes": mem.attributes,
            "bytes_per_link": mem.bytes_per_link(),
            "opacity_min": opacity.map(|o| o.0), "opacity_max": opacity.map(|o| o.1),
        });
        let mut v = v;
        if let Some(f) = &file {
            v["lines"] = json!(f.lines);
            v["attributes"] = json!(f.attributes.iter().map(Attr::json).collect::<Vec<_>>());
            v["swc_types"] = json!(f
                .types
                .iter()
                .map(|&(t, n)| json!({"type": t, "name": type_name(t), "points": n}))
                .collect::<Vec<_>>());
            v["header"] = f.header.clone();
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

/// What a data file holds besides the geometry.
struct FileInfo {
    /// Streamlines or trees.
    lines: usize,
    attributes: Vec<Attr>,
    /// (SWC type, points), by type.
    types: Vec<(i32, usize)>,
    /// The streamline header as JSON (`null` for formats without one).
    header: serde_json::Value,
}

struct Attr {
    name: String,
    per: &'static str,
    components: usize,
    /// The type the file stored (TRX member types; `float32` for .trk and as held otherwise).
    dtype: String,
    range: Option<(f32, f32)>,
}

impl Attr {
    fn json(&self) -> serde_json::Value {
        json!({
            "name": self.name, "per": self.per, "components": self.components,
            "type": self.dtype,
            "min": self.range.map(|r| shortest(r.0)), "max": self.range.map(|r| shortest(r.1)),
        })
    }

    fn text(&self) -> String {
        let range = self
            .range
            .map_or("no finite value".to_string(), |(lo, hi)| {
                format!("{lo} .. {hi}")
            });
        let ty = if self.components == 1 {
            self.dtype.clone()
        } else {
            format!("{} x{}", self.dtype, self.components)
        };
        format!("{}  ({ty}, per {})  {range}", self.name, self.per)
    }
}

fn describe(l: &gtubes_formats::Loaded) -> FileInfo {
    use gtubes_formats::{Header, Per};
    let stored = |i: usize| match &l.header {
        Some(Header::Trx(h)) => h.arrays.get(i).map(|a| a.1.clone()),
        _ => None,
    };
    let attributes = l
        .attributes
        .iter()
        .enumerate()
        .map(|(i, at)| Attr {
            name: at.name.clone(),
            per: if at.per == Per::Point {
                "point"
            } else {
                "line"
            },
            components: at.components,
            dtype: stored(i).unwrap_or_else(|| "float32".into()),
            range: at.range(),
        })
        .collect();
    let mut types = std::collections::BTreeMap::new();
    for &t in &l.point_type {
        *types.entry(t).or_insert(0usize) += 1;
    }
    let header = match &l.header {
        Some(Header::Trk(h)) => json!({
            "format": "trk", "version": h.version, "n_count": h.n_count,
            "byte_order": if h.big_endian { "big" } else { "little" },
            "dims": h.dims, "voxel_size": h.voxel_size, "voxel_order": h.voxel_order,
            "vox_to_ras": h.vox_to_ras, "vox_to_ras_recorded": h.vox_to_ras_recorded,
        }),
        Some(Header::Tck(h)) => json!({
            "format": "tck", "datatype": h.datatype, "count": h.count,
            "fields": h.fields.iter().map(|(k, v)| json!([k, v])).collect::<Vec<_>>(),
        }),
        Some(Header::Trx(h)) => json!({
            "format": "trx", "dimensions": h.dimensions, "voxel_to_rasmm": h.voxel_to_rasmm,
            "positions": h.positions, "offsets": h.offsets,
        }),
        _ => json!(null),
    };
    FileInfo {
        lines: l.lines.len(),
        attributes,
        types: types.into_iter().collect(),
        header,
    }
}

/// `v` as the f64 with the same shortest decimal (0.8, not 0.800000011920929), for JSON.
fn shortest(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// The SWC convention's name of a type (NeuroMorpho / NEURON).
fn type_name(t: i32) -> &'static str {
    match t {
        0 => "undefined",
        1 => "soma",
        2 => "axon",
        3 => "basal dendrite",
        4 => "apical dendrite",
        _ => "custom",
    }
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
