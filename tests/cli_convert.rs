//! `gtubes convert` between formats, as a user runs it.

use crate::util::*;

fn counts(path: &str) -> [u64; 4] {
    let v: serde_json::Value = serde_json::from_str(&ok(&["info", path, "--json"])).unwrap();
    [&v["points"], &v["links"], &v["roots"], &v["bifurcations"]].map(|x| x.as_u64().unwrap())
}

#[test]
fn round_trips_keep_the_geometry() {
    let d = scratch("convert");
    for (input, out) in [
        (data("swc/neurom_Neuron.swc"), "n.gtubes"),
        (data("swc/neurom_Neuron.swc"), "n.swc"),
        (data("trk/dipy_tracks300.trk"), "t.gtubes"),
        (data("tck/mrtrix_test_data_tracks.tck"), "k.vtk"),
        ("demo".to_string(), "demo.tubes"),
    ] {
        let o = d.join(out);
        ok(&["convert", &input, o.to_str().unwrap()]);
        assert_eq!(
            counts(o.to_str().unwrap()),
            counts(&input),
            "{input} -> {out}"
        );
    }
}

#[test]
fn attributes_survive_the_native_format() {
    let d = scratch("convert_attr");
    let o = d.join("c.gtubes");
    ok(&[
        "convert",
        &data("trk/nibabel_complex.trk"),
        o.to_str().unwrap(),
    ]);
    // the attribute is still there to colour by, and the error lists what exists
    ok(&[
        "render",
        o.to_str().unwrap(),
        "-o",
        d.join("c.png").to_str().unwrap(),
        "--size",
        "32x32",
        "--color-by",
        "fa",
    ]);
    assert!(fails(&["info", o.to_str().unwrap(), "--color-by", "nope"]).contains("mean_curvature"));
}

#[test]
fn trees_become_polylines_in_vtk() {
    // VTK lines cannot branch: every section starts at a copy of its branch point, so links
    // are kept and each bifurcation adds roots.
    let d = scratch("convert_vtk");
    let o = d.join("n.vtk");
    ok(&[
        "convert",
        &data("swc/neurom_Neuron.swc"),
        o.to_str().unwrap(),
    ]);
    let [_, links, roots, bif] = counts(o.to_str().unwrap());
    let [_, l0, _, b0] = counts(&data("swc/neurom_Neuron.swc"));
    assert_eq!(links, l0);
    assert_eq!(bif, 0);
    assert!(roots > b0, "{roots} sections for {b0} bifurcations");
}

#[test]
fn convert_errors() {
    let d = scratch("convert_err");
    assert!(fails(&["convert", "demo", d.join("x.png").to_str().unwrap()]).contains(".gtubes"));
    assert!(
        fails(&["convert", "/no/such.swc", d.join("x.swc").to_str().unwrap()])
            .contains("/no/such.swc")
    );
    let broken = d.join("broken.gtubes");
    ok(&["convert", "demo", broken.to_str().unwrap()]);
    let mut bytes = std::fs::read(&broken).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&broken, bytes).unwrap();
    assert!(fails(&["info", broken.to_str().unwrap()]).contains("broken.gtubes"));
}

/// `convert` writes .trk, .tck and TRX: counts, attributes and the .trk header come back.
#[test]
fn converts_to_the_tractography_formats() {
    let d = scratch("convert_tracts");
    let trk = data("trk/nibabel_standard.LPS.trk");
    for out in ["s.trk", "s.tck", "s.trx"] {
        let o = d.join(out);
        ok(&["convert", &trk, o.to_str().unwrap()]);
        assert_eq!(counts(o.to_str().unwrap()), counts(&trk), "{out}");
    }
    let info = |p: &str| -> serde_json::Value {
        serde_json::from_str(&ok(&["info", p, "--json"])).unwrap()
    };
    let (a, b) = (info(&trk), info(d.join("s.trk").to_str().unwrap()));
    for k in ["dims", "voxel_size", "voxel_order", "vox_to_ras"] {
        assert_eq!(a["header"][k], b["header"][k], "{k}");
    }
    // Attributes: the TRX keeps all five, with their ranges.
    let complex = data("trk/nibabel_complex.trk");
    let o = d.join("c.trx");
    ok(&["convert", &complex, o.to_str().unwrap()]);
    let (a, b) = (info(&complex), info(o.to_str().unwrap()));
    let key = |v: &serde_json::Value| {
        let mut x: Vec<String> = v["attributes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                format!(
                    "{} {} {} {} {}",
                    a["name"], a["per"], a["components"], a["min"], a["max"]
                )
            })
            .collect();
        x.sort();
        x
    };
    assert_eq!(key(&a), key(&b));
    // A tree to .tck: a note says it is cut into unbranched streamlines.
    let o = gtubes(&[
        "convert",
        &data("swc/neurom_Neuron.swc"),
        d.join("n.tck").to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unbranched streamlines"), "{err}");
    assert!(err.contains("radii are not kept"), "{err}");
}
