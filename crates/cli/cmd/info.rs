use anyhow::Result;
use serde_json::json;

use crate::flags::InfoArgs;
use crate::job;

pub fn run(a: &InfoArgs) -> Result<()> {
    let o = gtubes_request::Overrides {
        style: crate::request::style(&a.style, &crate::request::given(&a.input, &a.explicit)),
        ..Default::default()
    };
    let input = crate::request::open(&a.input, &o)?.load(&job::Stderr)?;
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
    println!("attributes     {} bytes", mem.attributes);
    println!(
        "bytes/link     {:.2}  (geometry + BVH)",
        mem.bytes_per_link()
    );
    Ok(())
}
