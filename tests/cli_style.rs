//! Radius, colour and type rules from the command line, on real files.

use crate::util::*;

fn info(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["info"];
    a.extend_from_slice(args);
    a.push("--json");
    serde_json::from_str(&ok(&a)).unwrap()
}

fn render_rgb(name: &str, args: &[&str]) -> Vec<u8> {
    let d = scratch(name);
    let png = d.join("x.png");
    let mut a = vec!["render"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["-o", png.to_str().unwrap(), "--size", "96x96"]);
    ok(&a);
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    r.next_frame(&mut buf).unwrap();
    buf
}

#[test]
fn radius_rules() {
    let trk = data("trk/dipy_tracks300.trk");
    let v = info(&[&trk, "--radius", "0.25"]);
    assert_eq!(
        (v["radius_min"].as_f64(), v["radius_max"].as_f64()),
        (Some(0.25), Some(0.25))
    );
    let v = info(&[&trk, "--radius", "0.25", "--radius-scale", "2"]);
    assert_eq!(v["radius_max"].as_f64(), Some(0.5));
    let cx = data("trk/nibabel_complex.trk");
    let v = info(&[&cx, "--radius-by", "fa", "--radius-range", "0.1,0.4"]);
    let (lo, hi) = (
        v["radius_min"].as_f64().unwrap(),
        v["radius_max"].as_f64().unwrap(),
    );
    assert!(
        (lo - 0.1).abs() < 1e-6 && (hi - 0.4).abs() < 1e-6,
        "{lo} {hi}"
    );
    // per-line attributes drive the radius too
    let v = info(&[
        &cx,
        "--radius-by",
        "mean_curvature",
        "--radius-range",
        "1,2",
    ]);
    assert!(v["radius_max"].as_f64().unwrap() <= 2.0 + 1e-6);
    assert!(fails(&["info", &cx, "--radius-by", "fa"]).contains("--radius-range"));
    assert!(fails(&["info", &cx, "--radius-by", "nope", "--radius-range", "1,2"]).contains("fa"));
    assert!(fails(&["info", &trk, "--radius", "0"]).contains("positive"));
}

#[test]
fn direction_colours_follow_the_axes() {
    let px = render_rgb(
        "dir",
        &[
            &data("trk/dipy_tracks300.trk"),
            "--radius",
            "0.4",
            "--color-by",
            "direction",
        ],
    );
    let lit: Vec<&[u8]> = px.chunks(3).filter(|p| p.iter().any(|&c| c > 0)).collect();
    assert!(lit.len() > 200);
    // a bundle running in several directions shows several dominant channels
    let dominant = |k: usize| {
        lit.iter()
            .filter(|p| (0..3).all(|j| j == k || p[k] > p[j]))
            .count()
    };
    assert!((0..3).filter(|&k| dominant(k) > 5).count() >= 2);
}

#[test]
fn colormap_and_types() {
    let a = render_rgb(
        "cm1",
        &[
            &data("trk/nibabel_complex.trk"),
            "--color-by",
            "fa",
            "--colormap",
            "viridis",
        ],
    );
    let b = render_rgb(
        "cm2",
        &[
            &data("trk/nibabel_complex.trk"),
            "--color-by",
            "fa",
            "--colormap",
            "magma",
        ],
    );
    assert_ne!(a, b);
    assert!(fails(&[
        "info",
        &data("trk/nibabel_complex.trk"),
        "--color-by",
        "fa",
        "--colormap",
        "nope"
    ])
    .contains("viridis"));
    let all = info(&["demo"])["points"].as_u64().unwrap();
    let axon = info(&["demo", "--types", "axon"])["points"]
        .as_u64()
        .unwrap();
    let dend = info(&["demo", "--types", "dendrite"])["points"]
        .as_u64()
        .unwrap();
    let soma = info(&["demo", "--types", "soma"])["points"]
        .as_u64()
        .unwrap();
    assert_eq!(soma, 1);
    assert_eq!(axon + dend + soma, all);
    // removing the soma makes each neurite its own tree
    assert!(
        info(&["demo", "--types", "dendrite"])["roots"]
            .as_u64()
            .unwrap()
            >= 2
    );
    assert!(
        fails(&["info", &data("trk/nibabel_complex.trk"), "--types", "axon"])
            .contains("type column")
    );
    assert!(fails(&["info", "demo", "--types", "axxon"]).contains("unknown type"));
}

/// A VTK point array named like a radius drives the radius, as vtkTubeFilter users expect.
#[test]
fn vtk_radius_array_is_the_radius() {
    let d = scratch("vtk_radius");
    let p = d.join("r.vtk");
    std::fs::write(
        &p,
        "# vtk DataFile Version 4.2\nflow\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 2 0 0\n\
         LINES 1 4\n3 0 1 2\nPOINT_DATA 3\nSCALARS TubeRadius float 1\nLOOKUP_TABLE default\n0.1 0.2 0.3\n",
    )
    .unwrap();
    let v = info(&[p.to_str().unwrap()]);
    assert_eq!(v["links"].as_u64(), Some(2));
    let (lo, hi) = (
        v["radius_min"].as_f64().unwrap(),
        v["radius_max"].as_f64().unwrap(),
    );
    assert!(
        (lo - 0.1).abs() < 1e-6 && (hi - 0.3).abs() < 1e-6,
        "{lo} {hi}"
    );
    // --radius still wins
    assert_eq!(
        info(&[p.to_str().unwrap(), "--radius", "0.5"])["radius_max"].as_f64(),
        Some(0.5)
    );
}
