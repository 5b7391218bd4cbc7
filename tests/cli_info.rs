use crate::util::*;

fn info(path: &str) -> serde_json::Value {
    serde_json::from_str(&ok(&["info", path, "--json"])).unwrap()
}

#[test]
fn info_json_keys_and_demo_counts() {
    let v = info("demo");
    for k in [
        "points",
        "links",
        "roots",
        "bifurcations",
        "cylinders",
        "cones",
        "degenerate",
        "bounds",
        "radius_min",
        "radius_max",
        "bytes_per_link",
    ] {
        assert!(v.get(k).is_some(), "missing key {k}");
    }
    let n = v["points"].as_u64().unwrap();
    assert_eq!(
        v["links"].as_u64().unwrap(),
        n - v["roots"].as_u64().unwrap()
    );
    assert_eq!(
        v["cylinders"].as_u64().unwrap()
            + v["cones"].as_u64().unwrap()
            + v["degenerate"].as_u64().unwrap(),
        v["links"].as_u64().unwrap()
    );
    let bpl = v["bytes_per_link"].as_f64().unwrap();
    assert!(bpl > 20.0 && bpl <= 40.0, "bytes per link {bpl}");
}

/// Counts of real files against the reference counts in shared/data/README.md
/// (nodes, links, roots, bifurcations), as MorphIO and the data's checker scripts report them.
#[test]
fn info_counts_real_swc() {
    for (file, points, links, roots, bif) in [
        ("neurom_Neuron.swc", 847, 846, 1, 41),
        ("morphio_simple.swc", 9, 8, 1, 3),
        ("morphio_simple-windows-eol.swc", 9, 8, 1, 3),
        ("neurom_Neuron_disconnected_components.swc", 843, 838, 5, 41),
        ("morphio_nrn_ordering.swc", 3783, 3782, 1, 57),
    ] {
        let v = info(&data(&format!("swc/{file}")));
        let got = [&v["points"], &v["links"], &v["roots"], &v["bifurcations"]]
            .map(|x| x.as_u64().unwrap());
        assert_eq!(got, [points, links, roots, bif], "{file}");
    }
}

#[test]
fn text_info_is_readable() {
    let out = ok(&["info", "demo"]);
    assert!(out.contains("bifurcations") && out.contains("bytes/link"));
}

/// The largest real morphology (110,810 samples, in ../shared/data only: GPL-packaged data is
/// not copied into the repo). Skipped where the shared folder is absent.
#[test]
fn info_counts_largest_shared_swc() {
    let Some(dir) = shared_data() else { return };
    let p = dir.join("swc/snudda_fs_DR-rat-Mar-13-08-1-536-R-cor-rep.swc");
    let v = info(p.to_str().unwrap());
    let got =
        [&v["points"], &v["links"], &v["roots"], &v["bifurcations"]].map(|x| x.as_u64().unwrap());
    assert_eq!(got, [110810, 110809, 1, 320]);
    assert!((v["radius_min"].as_f64().unwrap() - 0.025).abs() < 1e-6);
}
