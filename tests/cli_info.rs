use crate::util::*;

fn info(path: &str) -> serde_json::Value {
    serde_json::from_str(&ok(&["info", path, "--json"])).unwrap()
}

#[test]
fn info_json_keys_and_demo_counts() {
    let v: serde_json::Value =
        serde_json::from_str(&ok(&["info", "demo", "--json", "--bvh"])).unwrap();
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
    assert_eq!(v["layout"], "f32");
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
    let out = ok(&["info", "demo", "--bvh"]);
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

/// `info --json` lists each attribute with where it lives, its type and its range (real
/// files; ranges as nibabel reads nibabel's own test file), the SWC type counts, and the header
/// of .trk, .tck and TRX files.
#[test]
fn info_lists_attributes_types_and_headers() {
    let v = info(&data("trk/nibabel_complex.trk"));
    let attrs = v["attributes"].as_array().unwrap();
    let fa = attrs.iter().find(|a| a["name"] == "fa").unwrap();
    assert_eq!(
        (fa["per"].as_str(), fa["components"].as_u64()),
        (Some("point"), Some(1))
    );
    assert!((fa["min"].as_f64().unwrap() - 0.2).abs() < 1e-6, "{fa}");
    assert!((fa["max"].as_f64().unwrap() - 0.8).abs() < 1e-6, "{fa}");
    let mc = attrs.iter().find(|a| a["name"] == "mean_colors").unwrap();
    assert_eq!(
        (mc["per"].as_str(), mc["components"].as_u64()),
        (Some("line"), Some(3))
    );
    assert_eq!(v["lines"], 3);
    let h = &v["header"];
    assert_eq!(h["format"], "trk");
    assert_eq!(h["dims"], serde_json::json!([1, 1, 1]));
    assert!(h["voxel_order"].is_string() && h["vox_to_ras"].is_array());

    let v = info(&data("trk/nibabel_standard.LPS.trk"));
    assert_eq!(v["header"]["voxel_order"], "LPS");
    assert_eq!(v["header"]["dims"], serde_json::json!([4, 5, 7]));
    assert_eq!(
        v["header"]["voxel_size"],
        serde_json::json!([1.0, 3.0, 2.0])
    );

    let v = info(&data("trx/derived_trxpy_nibabel_complex_f16_u64.trx"));
    assert_eq!(v["header"]["positions"], "float16");
    assert_eq!(v["header"]["offsets"], "uint64");
    let names: Vec<_> = v["attributes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].clone())
        .collect();
    assert_eq!(names.len(), 5, "{names:?}");

    let v = info(&data("tck/mrtrix_test_data_tckedit_in.tck"));
    assert_eq!(v["header"]["datatype"], "Float32LE");
    assert!(!v["header"]["fields"].as_array().unwrap().is_empty());

    let v = info(&data("swc/neurom_Neuron.swc"));
    let types = v["swc_types"].as_array().unwrap();
    let soma = types.iter().find(|t| t["type"] == 1).unwrap();
    assert_eq!(
        (soma["name"].as_str(), soma["points"].as_u64()),
        (Some("soma"), Some(3))
    );
    let total: u64 = types.iter().map(|t| t["points"].as_u64().unwrap()).sum();
    assert_eq!(total, v["points"].as_u64().unwrap());
    assert_eq!(v["attributes"], serde_json::json!([]));

    let text = ok(&["info", &data("trk/nibabel_complex.trk")]);
    assert!(
        text.contains("fa  (float32, per point)  0.2 .. 0.8"),
        "{text}"
    );
    assert!(
        text.contains("trk header") && text.contains("voxel order"),
        "{text}"
    );
}

/// An input with nothing to draw fails with rc 1 naming the file, for every command.
#[test]
fn empty_inputs_fail_naming_the_file() {
    let d = scratch("empty_inputs");
    let swc = d.join("empty.swc");
    std::fs::write(&swc, "# a morphology without samples\n").unwrap();
    let swc = swc.to_str().unwrap().to_string();
    for (file, phrase) in [
        (data("trk/nibabel_empty.trk"), "0 streamlines"),
        (data("tck/nibabel_empty.tck"), "0 streamlines"),
        (
            data("vtk/mrtrix_test_data_tckconvert_empty.vtk"),
            "0 streamlines",
        ),
        (swc.clone(), "no control points"),
    ] {
        let png = d.join("x.png");
        let out = d.join("x.gtubes");
        for args in [
            vec!["info", &file],
            vec![
                "render",
                &file,
                "-o",
                png.to_str().unwrap(),
                "--size",
                "16x16",
            ],
            vec!["bench", &file, "--size", "16x16", "--frames", "1"],
            vec!["convert", &file, out.to_str().unwrap()],
        ] {
            let o = gtubes(&args);
            assert_eq!(o.status.code(), Some(1), "{args:?}");
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                err.contains(&format!("{file}: {phrase}")),
                "{args:?}: {err}"
            );
        }
        assert!(!png.exists() && !out.exists());
    }
}
