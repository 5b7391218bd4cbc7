//! `gtubes bench --variant`: every Table 1 variant renders the same hits as the shipped bench.

use crate::util::{fails, ok};

fn bench(extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "bench", "demo", "--size", "96x96", "--frames", "1", "--json",
    ];
    args.extend_from_slice(extra);
    serde_json::from_str(&ok(&args)).unwrap()
}

#[test]
fn every_variant_benches_with_the_shipped_hits() {
    let shipped = bench(&[]);
    assert_eq!(shipped["variant"], "combined-onthefly");
    assert_eq!(shipped["frame_loop"], "render");
    let hits = shipped["hits"].as_u64().unwrap();
    assert!(hits > 50, "{hits}");
    for v in [
        "combined-onthefly",
        "combined-onthefly-scalar",
        "combined-precomputed",
        "separate-onthefly",
        "separate-precomputed",
    ] {
        let r = bench(&["--variant", v]);
        assert_eq!(r["variant"], v);
        // Every variant goes through the shipped renderers' loop (`Traceable`).
        assert_eq!(r["frame_loop"], "render");
        // At most a grazing pixel may differ for precomputed cones (crates/variants tests).
        let h = r["hits"].as_u64().unwrap();
        assert!(h.abs_diff(hits) <= 1, "{v}: {h} vs {hits}");
        let geometry = r["geometry_bytes"].as_f64().unwrap();
        let bvh = r["bvh_bytes"].as_f64().unwrap();
        let links = r["links"].as_f64().unwrap();
        assert_eq!(
            r["bytes_per_link"].as_f64().unwrap(),
            (geometry + bvh) / links
        );
        let prims = r["bvh_primitives"].as_u64().unwrap();
        let points = r["points"].as_u64().unwrap();
        if v.starts_with("separate") {
            assert!(prims > points, "{v}: {prims}");
        } else {
            assert_eq!(prims, points, "{v}");
        }
        for k in ["build_s", "frame_s", "cpu_s", "mrays_per_s", "fps"] {
            assert!(r[k].as_f64().unwrap() > 0.0, "{v} {k}");
        }
    }
    // The shipped scene's memory does not depend on the frame loop.
    let same = bench(&["--variant", "combined-onthefly"]);
    assert_eq!(same["bytes_per_link"], shipped["bytes_per_link"]);
}

#[test]
fn bad_variants_are_clear_errors() {
    let e = fails(&["bench", "demo", "--variant", "separate"]);
    assert!(
        e.contains("unknown variant `separate`") && e.contains("combined-precomputed"),
        "{e}"
    );
    // Opaque measurement layouts: transparency is refused at setup, not drawn wrong.
    let e = fails(&[
        "bench",
        "demo",
        "--variant",
        "separate-onthefly",
        "--opacity",
        "0.5",
    ]);
    assert!(e.contains("opaque only"), "{e}");
}

/// Every renderer runs on the variants and on the mesh (issue 11): same hits as the shipped
/// scene for the variants, a lit image for both.
#[test]
fn variants_and_mesh_bench_every_renderer() {
    for renderer in ["scivis", "pathtracer"] {
        let shipped = bench(&["--renderer", renderer]);
        let hits = shipped["hits"].as_u64().unwrap();
        assert!(hits > 50, "{renderer}: {hits}");
        let r = bench(&["--variant", "separate-precomputed", "--renderer", renderer]);
        assert_eq!(r["renderer"], renderer);
        let h = r["hits"].as_u64().unwrap();
        assert!(h.abs_diff(hits) <= 1, "{renderer}: {h} vs {hits}");
        let m = bench(&["--tessellate", "--quality", "paper", "--renderer", renderer]);
        assert_eq!(m["renderer"], renderer);
        let h = m["hits"].as_u64().unwrap();
        // The inscribed mesh covers a little less than the exact tubes.
        assert!(
            h > hits * 9 / 10 && h <= hits,
            "{renderer} mesh: {h} vs {hits}"
        );
    }
}
