//! Outputs (issue 12): every output is checked before any work, a failed run leaves no file,
//! `-o` picks PNG, OpenEXR or NumPy by extension, a size that cannot fit in memory is refused,
//! and options the chosen renderer would ignore are refused (typed) or noted (scene file).

use crate::util::{fails, gtubes, ok, scratch};
use std::path::Path;
use std::time::Instant;

fn listing(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Header dict and f32 values of a v1.0 `.npy` file.
fn read_npy(p: &Path) -> (String, Vec<f32>) {
    let b = std::fs::read(p).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00", "{}", p.display());
    let len = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = String::from_utf8(b[10..10 + len].to_vec()).unwrap();
    let values = b[10 + len..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    (header, values)
}

#[test]
fn a_missing_output_directory_fails_before_loading_and_writes_nothing() {
    let d = scratch("out_missing_dir");
    let good = d.join("good.png");
    let missing = d.join("no_such_dir/depth.npy");
    // The input does not exist either: the output is checked first, so its error comes out.
    let t0 = Instant::now();
    let err = fails(&[
        "render",
        d.join("absent.swc").to_str().unwrap(),
        "-o",
        good.to_str().unwrap(),
        "--depth",
        missing.to_str().unwrap(),
        "--size",
        "64x48",
    ]);
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    assert!(err.contains(missing.to_str().unwrap()), "{err}");
    assert!(err.contains("does not exist"), "{err}");
    assert!(!err.contains("absent.swc"), "{err}");
    assert!(listing(&d).is_empty(), "{:?}", listing(&d));
    // The image itself into a missing directory: the same, for the demo too.
    let err = fails(&[
        "render",
        "demo",
        "-o",
        d.join("nope/x.png").to_str().unwrap(),
    ]);
    assert!(
        err.contains("nope") && err.contains("does not exist"),
        "{err}"
    );
    // Two outputs naming one file.
    let same = d.join("x.npy");
    let err = fails(&[
        "render",
        "demo",
        "-o",
        good.to_str().unwrap(),
        "--depth",
        same.to_str().unwrap(),
        "--normal",
        same.to_str().unwrap(),
    ]);
    assert!(err.contains("named twice"), "{err}");
    assert!(listing(&d).is_empty(), "{:?}", listing(&d));
}

/// A write that fails after the image was written (a file-size limit stops the 72 KiB normal
/// buffer, not the small PNG): the run fails and leaves neither file, nor any temporary one,
/// and an older image of the same name is untouched.
#[test]
fn a_failed_run_leaves_no_file_not_even_the_first() {
    let d = scratch("out_failed_run");
    let (png, normal) = (d.join("img.png"), d.join("normal.npy"));
    std::fs::write(&png, b"an older image").unwrap();
    let script = format!(
        "trap '' XFSZ; ulimit -f 40; exec '{}' render demo -o '{}' --normal '{}' --size 96x64",
        env!("CARGO_BIN_EXE_gtubes"),
        png.display(),
        normal.display()
    );
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg(&script)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {err}");
    assert!(err.contains("normal.npy"), "{err}");
    assert_eq!(listing(&d), ["img.png"]);
    assert_eq!(std::fs::read(&png).unwrap(), b"an older image");
    // Without the limit the same command succeeds and publishes both.
    ok(&[
        "render",
        "demo",
        "-o",
        png.to_str().unwrap(),
        "--normal",
        normal.to_str().unwrap(),
        "--size",
        "96x64",
    ]);
    assert_eq!(listing(&d), ["img.png", "normal.npy"]);
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
}

#[test]
fn o_picks_exr_or_npy_by_extension_with_the_hdr_values() {
    let d = scratch("out_formats");
    let (npy, hdr_npy, exr, hdr_exr) = (
        d.join("img.npy"),
        d.join("hdr.npy"),
        d.join("img.EXR"),
        d.join("hdr.exr"),
    );
    let p = |p: &Path| p.to_str().unwrap().to_string();
    let flags = ["--size", "40x30", "--renderer", "scivis", "--spp", "2"];
    let run = |o: &Path, hdr: &Path| {
        let mut args = vec!["render".to_string(), "demo".into(), "-o".into(), p(o)];
        args.extend(["--hdr".into(), p(hdr)]);
        args.extend(flags.iter().map(|s| s.to_string()));
        ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    };
    run(&npy, &hdr_npy);
    let (header, values) = read_npy(&npy);
    assert!(header.contains("'descr': '<f4'"), "{header}");
    assert!(header.contains("'shape': (30, 40, 3)"), "{header}");
    assert_eq!(values.len(), 30 * 40 * 3);
    assert_eq!(
        values,
        read_npy(&hdr_npy).1,
        "-o x.npy holds what --hdr x.npy holds"
    );
    assert!(values.iter().any(|&v| v > 0.05), "not a black image");
    run(&exr, &hdr_exr);
    let bytes = std::fs::read(&exr).unwrap();
    assert_eq!(&bytes[..4], &[0x76, 0x2f, 0x31, 0x01], "OpenEXR magic");
    assert_eq!(bytes, std::fs::read(&hdr_exr).unwrap());
    // Exposure and tone curve shape a PNG only: typed with a linear image they are refused.
    let err = fails(&["render", "demo", "-o", &p(&npy), "--exposure", "1"]);
    assert!(err.contains("--exposure shapes the PNG only"), "{err}");
}

#[test]
fn o_with_another_extension_is_refused_listing_the_choices() {
    let d = scratch("out_jpg");
    let jpg = d.join("x.jpg");
    let err = fails(&["render", "demo", "-o", jpg.to_str().unwrap()]);
    for want in [
        "x.jpg", "\"jpg\"", ".png", ".exr", ".npy", "--depth", "--hdr",
    ] {
        assert!(err.contains(want), "{want} missing in {err}");
    }
    assert!(listing(&d).is_empty());
}

#[test]
fn a_size_beyond_memory_is_refused_with_the_bytes() {
    let d = scratch("out_huge");
    let t0 = Instant::now();
    let err = fails(&[
        "render",
        "demo",
        "-o",
        d.join("x.png").to_str().unwrap(),
        "--size",
        "65536x65536",
    ]);
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    assert!(err.contains("--size 65536x65536 needs"), "{err}");
    assert!(err.contains("bytes") && err.contains("available"), "{err}");
    assert!(listing(&d).is_empty());
}

#[test]
fn options_the_renderer_ignores_are_refused_when_typed() {
    let d = scratch("out_unused");
    let o = d.join("x.png");
    let o = o.to_str().unwrap();
    // The demo's default renderer is scivis, so name the ray caster.
    let err = fails(&[
        "render",
        "demo",
        "-o",
        o,
        "--renderer",
        "raycast",
        "--ao-samples",
        "4",
    ]);
    assert!(
        err.contains("--ao-samples is used by --renderer scivis only"),
        "{err}"
    );
    let err = fails(&[
        "render",
        "demo",
        "-o",
        o,
        "--renderer",
        "scivis",
        "--max-depth",
        "3",
    ]);
    assert!(err.contains("--max-depth"), "{err}");
    let err = fails(&["bench", "demo", "--ao-distance", "2"]);
    assert!(err.contains("--ao-distance"), "{err}");
    let err = fails(&["bench", "demo", "--spp", "4"]);
    assert!(err.contains("bench times frames of one sample"), "{err}");
    assert!(listing(&d).is_empty());
    ok(&[
        "render",
        "demo",
        "-o",
        o,
        "--size",
        "32x24",
        "--renderer",
        "scivis",
        "--ao-samples",
        "2",
        "--spp",
        "2",
    ]);
}

/// A scene file written for the path tracer, rendered with a typed `--renderer raycast`: its
/// renderer-only values are dropped with notes, not errors.
#[test]
fn a_scene_files_values_for_another_renderer_are_notes() {
    let d = scratch("out_scene_notes");
    let scene = d.join("s.toml");
    std::fs::write(
        &scene,
        "data = \"demo\"\n\n[render]\nrenderer = \"pathtracer\"\nmax_depth = 5\nao_samples = 3\n",
    )
    .unwrap();
    let out = gtubes(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        d.join("x.png").to_str().unwrap(),
        "--renderer",
        "raycast",
        "--size",
        "32x24",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("note:") && err.contains("`max_depth` is unused by the raycast renderer"),
        "{err}"
    );
    assert!(err.contains("`ao_samples` is unused"), "{err}");
}
