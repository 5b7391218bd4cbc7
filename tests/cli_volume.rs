//! Volumes and slices from the command line: real tractograms over slices of their own image
//! (the matched pairs of tests/data, see LICENSES.md) against stored reference images, and the
//! errors of the volume flags.
//!
//! Regenerate the references deliberately, when the renderers change, with the commands in
//! [`SLICES`] and [`VOLUME`] (`-o tests/data/ref/NAME.png`).

use crate::util::{against_reference, data, fails, ok, scratch};

/// The standard.trk tracts over the slices k = 3 and i = 2 of their mask image (scivis, the
/// fitted view framing the tracts and both slices' pieces of the box; the
/// volume itself not drawn).
const SLICES: &[&str] = &[
    "trk/nibabel_standard.trk",
    "--radius",
    "0.15",
    "--volume",
    "nifti/nibabel_standard.nii.gz",
    "--volume-tf",
    "off",
    "--slice",
    "k=3",
    "--slice",
    "i=2",
    "--renderer",
    "scivis",
    "--spp",
    "4",
    "--orbit",
    "35",
    "--elevation",
    "25",
    "--background",
    "0.25,0.3,0.45",
    "--size",
    "96x72",
];

/// The EuDX tracts inside their DWI volume (first volume of the 4-D file), volume-rendered
/// with a magma transfer function, over the slice k = 0 (ray caster; the fitted view frames
/// the volume's box).
const VOLUME: &[&str] = &[
    "trk/dipy_EuDX_small_25.trk",
    "--radius",
    "0.3",
    "--color-by",
    "direction",
    "--volume",
    "nifti/dipy_small_25.nii.gz:0",
    "--volume-tf",
    "0:0,0.3:0,1:0.3",
    "--volume-colormap",
    "magma",
    "--slice",
    "k=0",
    "--spp",
    "4",
    "--orbit",
    "20",
    "--elevation",
    "30",
    "--size",
    "96x72",
];

/// Renders `args` (data paths relative to tests/data) and compares with `ref/NAME.png`.
fn matches_reference(args: &[&str], name: &str) {
    let d = scratch(&format!("volume_{name}"));
    let out = d.join("out.png");
    let mut full: Vec<String> = vec!["render".into()];
    for (k, a) in args.iter().enumerate() {
        let is_path = k == 0 || matches!(args[k - 1], "--volume");
        full.push(if is_path { data(a) } else { a.to_string() });
    }
    full.extend(["-o".into(), out.to_str().unwrap().into()]);
    let refs: Vec<&str> = full.iter().map(String::as_str).collect();
    ok(&refs);
    let (got, differing) = against_reference(&out, name, (96, 72));
    assert!(
        differing <= got.len() / 200,
        "{name}: {differing} channel values differ by more than 2"
    );
    // Not a blank or a copy of the background: the tracts and the slices show.
    let distinct: std::collections::HashSet<&[u8]> = got.chunks(3).collect();
    assert!(distinct.len() > 200, "{name}: {} colours", distinct.len());
}

#[test]
fn tracts_over_two_slices_of_their_image_match_the_reference() {
    matches_reference(SLICES, "volume_slices_standard_96x72");
}

#[test]
fn tracts_inside_their_volume_match_the_reference() {
    matches_reference(VOLUME, "volume_dwi_eudx_96x72");
}

#[test]
fn volume_flags_refuse_bad_values() {
    let trk = data("trk/nibabel_standard.trk");
    let nii = data("nifti/nibabel_standard.nii.gz");
    let d = scratch("volume_errors");
    let out = d.join("x.png");
    let o = out.to_str().unwrap();
    let e = fails(&["render", &trk, "-o", o, "--slice", "k=3"]);
    assert!(e.contains("need a volume"), "{e}");
    let e = fails(&["render", &trk, "-o", o, "--volume", &nii, "--slice", "k=7"]);
    assert!(
        e.contains("k = 7") && e.contains("nibabel_standard.nii.gz"),
        "{e}"
    );
    let e = fails(&[
        "render",
        &trk,
        "-o",
        o,
        "--volume",
        &nii,
        "--slice",
        "k=0.5:opacity=2",
    ]);
    assert!(e.contains("opacity"), "{e}");
    let e = fails(&[
        "render",
        &trk,
        "-o",
        o,
        "--volume",
        &nii,
        "--volume-tf",
        "0:3",
    ]);
    assert!(e.contains("--volume-tf"), "{e}");
    let e = fails(&[
        "render",
        &trk,
        "-o",
        o,
        "--volume",
        &nii,
        "--transparency",
        "off",
    ]);
    assert!(e.contains("--transparency off"), "{e}");
    let e = fails(&["render", &trk, "-o", o, "--volume", &format!("{nii}:3")]);
    assert!(e.contains("nibabel_standard.nii.gz"), "{e}");
    assert!(!out.exists(), "no half-written output");
}
