//! Volumes through the CLI: `gtubes info VOLUME[:INDEX]` against nibabel's reading, and
//! `--sample FILE[:INDEX][:NAME]` (scene-file `sample`): values equal to MRtrix `tcksample`'s,
//! written by `convert` (VTK point data, TRX dpv), listed by `info`, used by the style rules.

use crate::util::*;
use std::path::Path;

const FA: &str = "mif/derived_mrtrix_test_data_tcksample_fa.mif";
const TRACKS: &str = "tck/mrtrix_test_data_tracks.tck";

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).unwrap()
}

/// `tcksample`'s values, one row per track.
fn tcksample() -> Vec<f32> {
    std::fs::read_to_string(data("mif/mrtrix_test_data_tcksample_out.txt"))
        .unwrap()
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect()
}

#[test]
fn info_on_a_volume_matches_nibabel() {
    let text = std::fs::read_to_string(data("nifti/volumes_reference.jsonl")).unwrap();
    let mut seen = 0;
    for line in text.lines() {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        let file = r["file"].as_str().unwrap();
        let path = data(&format!("nifti/{file}"));
        if !Path::new(&path).is_file() || r["affine"].is_null() {
            continue;
        }
        let v = json(&["info", &path, "--json"]);
        assert_eq!(v["kind"], "volume", "{file}");
        let shape = r["shape"].as_array().unwrap();
        assert_eq!(v["dims"], serde_json::json!(shape[..3]), "{file}");
        assert_eq!(
            v["volumes"],
            shape.get(3).cloned().unwrap_or(1.into()),
            "{file}"
        );
        for a in 0..3 {
            let d = v["voxel_size"][a].as_f64().unwrap() - r["zooms"][a].as_f64().unwrap();
            assert!(d.abs() < 1e-4, "{file}: voxel size");
        }
        for row in 0..4 {
            for col in 0..4 {
                let d = v["affine"][row][col].as_f64().unwrap()
                    - r["affine"][row][col].as_f64().unwrap();
                assert!(d.abs() < 1e-4, "{file}: affine[{row}][{col}]");
            }
        }
        seen += 1;
    }
    assert!(seen >= 5);
    // A volume index, the text form, and the CIFTI refusal.
    let f = data("nifti/nibabel_functional.nii");
    let v = json(&["info", &format!("{f}:19"), "--json"]);
    assert_eq!(
        (v["index"].as_u64(), v["volumes"].as_u64()),
        (Some(19), Some(20))
    );
    let t = ok(&["info", &f]);
    assert!(t.contains("dims           17 x 21 x 3"), "{t}");
    assert!(t.contains("volumes        20"), "{t}");
    assert!(t.contains("value = raw * 0.0754"), "{t}");
    let e = fails(&["info", &format!("{f}:20")]);
    assert!(
        e.contains("volume 20 was asked for, but the file holds 20"),
        "{e}"
    );
    let e = fails(&["info", &data("nifti/nibabel_row_major.dconn.nii")]);
    assert!(e.contains("CIFTI"), "{e}");
}

#[test]
fn sampled_values_are_tcksamples_and_survive_convert() {
    let d = scratch("sample_convert");
    let want = tcksample();
    let spec = format!("{}:fa", data(FA));
    for ext in ["vtk", "trx", "gtubes"] {
        let out = d.join(format!("fa.{ext}"));
        ok(&[
            "convert",
            &data(TRACKS),
            out.to_str().unwrap(),
            "--sample",
            &spec,
        ]);
        let l = gtubes_formats::load(&out).unwrap();
        let fa = l.attribute("fa").unwrap_or_else(|| panic!("{ext}: no fa"));
        assert_eq!(fa.values.len(), want.len(), "{ext}");
        let worst = fa
            .values
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{ext}: off by {worst} from tcksample");
    }
    // `info` lists the attribute with its range.
    let v = json(&["info", &data(TRACKS), "--json", "--sample", &spec]);
    let a = &v["attributes"][0];
    assert_eq!(
        (a["name"].as_str(), a["per"].as_str()),
        (Some("fa"), Some("point"))
    );
    let lo = want.iter().cloned().fold(f32::INFINITY, f32::min);
    assert!((a["min"].as_f64().unwrap() - lo as f64).abs() < 1e-5);
}

#[test]
fn style_rules_use_sampled_values_in_flags_and_scene_files() {
    let d = scratch("sample_style");
    let spec = format!("{}:fa", data(FA));
    // --radius-by maps the sampled range onto the radius range.
    let v = json(&[
        "info",
        &data(TRACKS),
        "--json",
        "--sample",
        &spec,
        "--radius-by",
        "fa",
        "--radius-range",
        "0.1,1",
    ]);
    assert!(
        (v["radius_min"].as_f64().unwrap() - 0.1).abs() < 1e-6,
        "{v}"
    );
    assert!(
        (v["radius_max"].as_f64().unwrap() - 1.0).abs() < 1e-6,
        "{v}"
    );
    // The same from a scene file, the volume relative to it, with --opacity-by.
    std::fs::copy(data(FA), d.join("fa.mif")).unwrap();
    let scene = d.join("s.toml");
    std::fs::write(
        &scene,
        format!(
            "[[data]]\nfile = \"{}\"\nsample = \"fa.mif:fa\"\nradius_by = \"fa\"\nradius_range = [0.2, 2]\nopacity_by = \"fa\"\n",
            data(TRACKS)
        ),
    )
    .unwrap();
    let v = json(&["info", scene.to_str().unwrap(), "--json"]);
    assert!(
        (v["radius_max"].as_f64().unwrap() - 2.0).abs() < 1e-6,
        "{v}"
    );
    assert!(v["opacity_max"].as_f64().unwrap() > v["opacity_min"].as_f64().unwrap());
    let png = d.join("fa.png");
    ok(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--size",
        "64x48",
    ]);
    // Scene-file errors name the line and key.
    std::fs::write(
        &scene,
        format!(
            "[[data]]\nfile = \"{}\"\nsample = \"nope.mif\"\n",
            data(TRACKS)
        ),
    )
    .unwrap();
    let e = fails(&["info", scene.to_str().unwrap()]);
    assert!(
        e.contains("s.toml:3:") && e.contains("data[1].sample") && e.contains("not found"),
        "{e}"
    );
    std::fs::write(
        &scene,
        format!(
            "[[data]]\nfile = \"{}\"\nsample = \"fa.mif\"\nsample_outside = \"far\"\n",
            data(TRACKS)
        ),
    )
    .unwrap();
    let e = fails(&["info", scene.to_str().unwrap()]);
    assert!(e.contains("s.toml:4:") && e.contains("nearest"), "{e}");
}

#[test]
fn sampling_outside_and_name_clashes() {
    // nibabel's standard tracts are nowhere near dipy's small_25 image: refused, naming frames.
    let e = fails(&[
        "info",
        &data("trk/nibabel_standard.trk"),
        "--sample",
        &data("nifti/dipy_small_25.nii.gz"),
    ]);
    assert!(e.contains("none of the") && e.contains("same frame"), "{e}");
    // Their own image: every point inside, values 0 or 255 or between (trilinear).
    let v = json(&[
        "info",
        &data("trk/nibabel_standard.trk"),
        "--json",
        "--sample",
        &data("nifti/nibabel_standard.nii.gz"),
    ]);
    let a = &v["attributes"][0];
    assert_eq!(a["name"], "nibabel_standard");
    assert!(a["max"].as_f64().unwrap() == 255.0 && a["min"].as_f64().unwrap() >= 0.0);
    // A point outside the box: NaN by default (with a note), a constant on request.
    let d = scratch("sample_outside");
    let swc = d.join("three.swc");
    std::fs::write(
        &swc,
        "1 3 1 1 1 0.5 -1\n2 3 2 3 4 0.5 1\n3 3 50 50 50 0.5 2\n",
    )
    .unwrap();
    let vol = data("nifti/nibabel_standard.nii.gz");
    let out = gtubes(&["info", swc.to_str().unwrap(), "--json", "--sample", &vol]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("1 of 3 points lie outside the volume and get NaN"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let inside_min = v["attributes"][0]["min"].as_f64().unwrap();
    assert!(inside_min >= 0.0, "{v}");
    let v = json(&[
        "info",
        swc.to_str().unwrap(),
        "--json",
        "--sample",
        &vol,
        "--sample-outside",
        "-7",
    ]);
    assert_eq!(v["attributes"][0]["min"].as_f64(), Some(-7.0));
    // A name the file already has.
    let e = fails(&[
        "info",
        &data("trk/nibabel_complex.trk"),
        "--sample",
        &format!("{}:colors", data("nifti/nibabel_standard.nii.gz")),
    ]);
    assert!(e.contains("already have an attribute `colors`"), "{e}");
}
