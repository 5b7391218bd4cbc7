//! `gtubes generate` and `gtubes assemble`, as a user runs them.

use crate::util::*;

fn info(path: &str) -> serde_json::Value {
    serde_json::from_str(&ok(&["info", path, "--json"])).unwrap()
}

#[test]
fn flows_and_bundles() {
    let d = scratch("generate");
    let abc = d.join("abc.gtubes");
    let abc2 = d.join("abc2.gtubes");
    ok(&[
        "generate",
        "abc",
        "--lines",
        "10",
        "--steps",
        "20",
        "--seed",
        "4",
        "-o",
        abc.to_str().unwrap(),
    ]);
    ok(&[
        "generate",
        "abc",
        "--lines",
        "10",
        "--steps",
        "20",
        "--seed",
        "4",
        "-o",
        abc2.to_str().unwrap(),
    ]);
    let v = info(abc.to_str().unwrap());
    // ABC is periodic and never stops a line early: exactly lines x steps links
    assert_eq!(
        (v["links"].as_u64(), v["roots"].as_u64()),
        (Some(200), Some(10))
    );
    assert_eq!(
        std::fs::read(&abc).unwrap(),
        std::fs::read(&abc2).unwrap(),
        "deterministic"
    );
    let t = d.join("t.gtubes");
    ok(&[
        "generate",
        "tornado",
        "--lines",
        "50",
        "--steps",
        "40",
        "--radius-by",
        "speed",
        "--radius-range",
        "0.001,0.004",
        "-o",
        t.to_str().unwrap(),
    ]);
    let v = info(t.to_str().unwrap());
    let (lo, hi) = (
        v["radius_min"].as_f64().unwrap(),
        v["radius_max"].as_f64().unwrap(),
    );
    assert!(
        (lo - 0.001).abs() < 1e-6 && (hi - 0.004).abs() < 1e-6,
        "{lo} {hi}"
    );
    // the speed attribute travels with the file
    ok(&[
        "render",
        t.to_str().unwrap(),
        "-o",
        d.join("t.png").to_str().unwrap(),
        "--size",
        "32x32",
        "--color-by",
        "speed",
    ]);
    let b = d.join("b.gtubes");
    ok(&[
        "generate",
        "bundle",
        "--lines",
        "30",
        "--steps",
        "11",
        "-o",
        b.to_str().unwrap(),
    ]);
    assert_eq!(info(b.to_str().unwrap())["links"].as_u64(), Some(300));
    assert!(fails(&["generate", "vortex", "-o", b.to_str().unwrap()]).contains("tornado"));
}

#[test]
fn assemblies() {
    let d = scratch("assemble");
    let out = d.join("a.gtubes");
    let base = data("swc/neurom_Neuron.swc");
    ok(&[
        "assemble",
        &base,
        "--count",
        "5",
        "--seed",
        "2",
        "-o",
        out.to_str().unwrap(),
    ]);
    let v = info(out.to_str().unwrap());
    let one = info(&base);
    assert_eq!(v["roots"].as_u64(), Some(5));
    assert_eq!(
        v["points"].as_u64().unwrap(),
        5 * one["points"].as_u64().unwrap()
    );
    assert_eq!(
        v["bifurcations"].as_u64().unwrap(),
        5 * one["bifurcations"].as_u64().unwrap()
    );
    assert!(fails(&[
        "assemble",
        &base,
        "--count",
        "0",
        "-o",
        out.to_str().unwrap()
    ])
    .contains("count"));
}
