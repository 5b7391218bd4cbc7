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
    if gtubes_request::prebuilt::is_prebuilt(&a.input) {
        return prebuilt(a, &req);
    }
    if a.verify {
        anyhow::bail!(
            "--verify checks a prebuilt .gtscene; {} is not one",
            a.input
        );
    }
    let input = req.load(&job::Stderr)?;
    let file = file_info(&a.input, &req)?;
    let s = input.tubes.stats();
    // The BVH is built only on request (`--bvh`): at 200M links it takes minutes.
    let layout = a.layout.unwrap_or_default();
    if a.layout.is_some() && !a.bvh {
        anyhow::bail!("--layout needs --bvh: info reports a layout's size by building it");
    }
    let mut snap = None;
    let mem = if a.bvh {
        Some(job::with_threads(a.threads, || -> Result<_> {
            let _stage = crate::progress::Stage::new(format!(
                "building the {} scene over {} links",
                layout.name(),
                input.tubes.len()
            ));
            Ok(
                match gtubes_request::layout::TubeScene::build(&input.tubes, layout)? {
                    gtubes_request::layout::TubeScene::F32(s) => s.memory(),
                    gtubes_request::layout::TubeScene::Compact(s) => {
                        snap = Some((s.snap(), s.stats()));
                        s.memory()
                    }
                },
            )
        })??)
    } else {
        None
    };
    let b = s.bounds;
    // Per-point opacity (a scene file's `opacity`, --opacity-by): its range, or none (opaque).
    let opacity = info::opacity_range(&input.tubes);
    if a.json {
        let mut v = match &mem {
            Some(mem) => info::summary(&a.input, &input.tubes, mem),
            None => info::summary_unbuilt(&a.input, &input.tubes),
        };
        if let Some(f) = &file {
            f.add_to(&mut v);
        }
        // `layout` names the scene the BVH figures describe: f32 from the summary, null
        // without a build.
        if let Some((s, c)) = snap {
            v["layout"] = json!("compact");
            for (k, x) in info::compact_json(&s, &c) {
                v[k] = x;
            }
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
    let unbuilt = || {
        gtubes_scene::Scene::memory_unbuilt(&input.tubes, &gtubes_scene::SceneOptions::default())
    };
    let m = mem.unwrap_or_else(unbuilt);
    println!("geometry       {} bytes", m.geometry);
    if mem.is_some() {
        println!("bvh            {} bytes", m.bvh);
    } else {
        println!("bvh            not built (--bvh builds it to report its size)");
    }
    println!(
        "render data    {} bytes  (colours, materials, index maps)",
        m.attributes
    );
    if mem.is_some() {
        println!("bytes/link     {:.2}  (geometry + BVH)", m.bytes_per_link());
    }
    if let Some((s, c)) = snap {
        println!("layout         compact: {}", info::compact_line(&s, &c));
    }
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

/// What a data file (not a scene file) holds besides the geometry (attributes, SWC types,
/// header), from the file as loaded before styling (read a second time, quietly).
pub(crate) fn file_info(
    input: &str,
    req: &gtubes_request::Request,
) -> Result<Option<info::FileInfo>> {
    if gtubes_request::is_scene(input) {
        return Ok(None);
    }
    Ok(Some(describe(&gtubes_request::sample::load_sampled(
        input,
        &req.data[0].style,
        &gtubes_request::Quiet,
    )?)))
}

/// `info` of a prebuilt scene: the description saved with it (no load, no build), the BVH's
/// figures included; `--verify` checks every section's checksum first.
fn prebuilt(a: &InfoArgs, req: &gtubes_request::Request) -> Result<()> {
    if a.verify {
        gtubes_scene::verify_scene_file(std::path::Path::new(&a.input))?;
    }
    let p = job::open_prebuilt(req, &a.input, a.layout)?.expect("a prebuilt scene");
    let v = &p.info;
    if a.json {
        // `prebuilt::open` set the layout and its figures from the scene.
        println!("{}", serde_json::to_string_pretty(v)?);
        return Ok(());
    }
    // JSON numbers from f32 print as the f32 they were.
    let f = |k: &str| v[k].as_f64().map_or("?".into(), |x| (x as f32).to_string());
    let u = |k: &str| v[k].as_u64().map_or("?".into(), |x| x.to_string());
    println!("input          {}  (prebuilt scene)", a.input);
    println!("source         {}", v["source"].as_str().unwrap_or("?"));
    println!("points         {}", u("points"));
    println!(
        "links          {}  ({} cylinders, {} cones, {} degenerate)",
        u("links"),
        u("cylinders"),
        u("cones"),
        u("degenerate")
    );
    println!("roots          {}  (lines or trees)", u("roots"));
    let types: Vec<String> = v["swc_types"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|t| format!("{} {}", t["points"], t["name"].as_str().unwrap_or("")))
        .collect();
    if !types.is_empty() {
        println!("swc types      {}", types.join(", "));
    }
    println!("bifurcations   {}", u("bifurcations"));
    let b = p.bounds();
    if b.is_empty() {
        println!("bounds         empty");
    } else {
        println!(
            "bounds         [{}, {}, {}] .. [{}, {}, {}]",
            b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
        );
    }
    println!("radius         {} .. {}", f("radius_min"), f("radius_max"));
    if v["opacity_min"].is_number() {
        println!(
            "opacity        {} .. {}  (per point)",
            f("opacity_min"),
            f("opacity_max")
        );
    }
    let m = p.scene.memory();
    println!("geometry       {} bytes", m.geometry);
    match &p.scene {
        gtubes_request::layout::TubeScene::F32(s) => println!(
            "bvh            {} bytes  ({} nodes, {}-wide)",
            m.bvh,
            s.bvh_nodes(),
            s.bvh_width()
        ),
        gtubes_request::layout::TubeScene::Compact(c) => {
            let (s, st) = (c.snap(), c.stats());
            println!(
                "bvh            {} bytes  ({} quantized 8-wide nodes)",
                m.bvh, st.nodes
            );
            println!("layout         compact: {}", info::compact_line(&s, &st));
        }
    }
    println!(
        "render data    {} bytes  (colours, materials, index maps)",
        m.attributes
    );
    println!("bytes/link     {:.2}  (geometry + BVH)", m.bytes_per_link());
    let attrs = v["attributes"].as_array().cloned().unwrap_or_default();
    if v["attributes"].is_array() && attrs.is_empty() {
        println!("attributes     none");
    }
    for (k, at) in attrs.iter().enumerate() {
        let label = if k == 0 { "attributes" } else { "" };
        let range = match (at["min"].as_f64(), at["max"].as_f64()) {
            (Some(lo), Some(hi)) => format!("{} .. {}", lo as f32, hi as f32),
            _ => "no finite value".into(),
        };
        let ty = at["type"].as_str().unwrap_or("?");
        let ty = match at["components"].as_u64() {
            Some(1) => ty.to_string(),
            c => format!("{ty} x{}", c.unwrap_or(0)),
        };
        println!(
            "{label:<14} {}  ({ty}, per {})  {range}",
            at["name"].as_str().unwrap_or("?"),
            at["per"].as_str().unwrap_or("?")
        );
    }
    print_header(&v["header"]);
    let bo = &v["build"];
    println!(
        "built with     max_leaf {}, traversal_cost {}, bins {}",
        bo["max_leaf"], bo["traversal_cost"], bo["bins"]
    );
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
