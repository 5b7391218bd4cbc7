//! `gtubes build` and prebuilt `.gtscene` scenes: rendering one gives the image rendering its
//! input gives, bit for bit; `info` answers from it without a build; damage is refused with the
//! file named.

use crate::util::*;

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).unwrap()
}

/// Renders of the input and of its prebuilt scene, with the same flags: the same PNG bytes
/// and the same depth buffer, for the ray caster and scivis, with the default (far) camera and
/// the near one (which reads the points' centroid), with style flags shaping the geometry and
/// colours.
#[test]
fn prebuilt_scene_renders_bit_for_bit_as_its_input() {
    let d = scratch("prebuilt_render");
    let trk = data("trk/nibabel_complex.trk");
    let cases: [(&str, &[&str]); 2] = [
        ("demo", &["--color-by", "type"]),
        (&trk, &["--radius", "0.3", "--color-by", "direction"]),
    ];
    for (k, (input, style)) in cases.iter().enumerate() {
        let scene = d.join(format!("s{k}.gtscene"));
        let scene = scene.to_str().unwrap();
        let mut build = vec!["build", input, "-o", scene];
        build.extend_from_slice(style);
        ok(&build);
        for (renderer, preset) in [("raycast", "far"), ("scivis", "far"), ("raycast", "near")] {
            let mut outs = Vec::new();
            for (tag, src, flags) in [("in", *input, *style), ("pre", scene, &[][..])] {
                let png = d.join(format!("{k}{renderer}{preset}{tag}.png"));
                let npy = d.join(format!("{k}{renderer}{preset}{tag}.npy"));
                let mut args = vec![
                    "render",
                    src,
                    "-o",
                    png.to_str().unwrap(),
                    "--depth",
                    npy.to_str().unwrap(),
                    "--size",
                    "96x72",
                    "--renderer",
                    renderer,
                    "--camera-preset",
                    preset,
                    "--spp",
                    "2",
                ];
                args.extend_from_slice(flags);
                ok(&args);
                outs.push((std::fs::read(&png).unwrap(), std::fs::read(&npy).unwrap()));
            }
            assert!(
                outs[0] == outs[1],
                "{input} {renderer} {preset}: images differ"
            );
        }
    }
}

/// `info` of the prebuilt scene is `info --bvh` of its input (with the scene file, the source
/// and the build options added); `info` of the input without `--bvh` builds nothing and has
/// the same figures but the BVH's.
#[test]
fn info_answers_without_a_build() {
    let d = scratch("prebuilt_info");
    let input = data("swc/bluepyopt_apic.swc");
    let scene = d.join("a.gtscene");
    let scene = scene.to_str().unwrap();
    ok(&["build", &input, "-o", scene, "--radius-scale", "2"]);
    let built = json(&["info", &input, "--json", "--bvh", "--radius-scale", "2"]);
    let unbuilt = json(&["info", &input, "--json", "--radius-scale", "2"]);
    let mut pre = json(&["info", scene, "--json"]);
    assert!(built["bvh_bytes"].as_u64().unwrap() > 0);
    assert_eq!(pre["source"], serde_json::json!(input));
    assert_eq!(pre["input"], serde_json::json!(scene));
    assert!(pre["build"]["nodes"].as_u64().unwrap() > 0);
    for k in ["source", "build"] {
        pre.as_object_mut().unwrap().remove(k);
    }
    pre["input"] = serde_json::json!(input);
    assert_eq!(pre, built);
    let (b, u) = (built.as_object().unwrap(), unbuilt.as_object().unwrap());
    assert_eq!(b.keys().collect::<Vec<_>>(), u.keys().collect::<Vec<_>>());
    for (k, v) in b {
        match k.as_str() {
            "bvh_bytes" | "bytes_per_link" | "layout" => assert!(u[k].is_null(), "{k}"),
            _ => assert_eq!(&u[k], v, "{k}"),
        }
    }
    // Text: the same lines, the BVH's from the scene file.
    let text = ok(&["info", scene]);
    assert!(
        text.contains("prebuilt scene") && text.contains("bytes/link"),
        "{text}"
    );
    let text = ok(&["info", &input]);
    assert!(text.contains("not built (--bvh"), "{text}");
    ok(&["info", scene, "--verify"]);
}

/// What a prebuilt scene cannot take (style flags, the viewer) and damaged files are refused,
/// naming the file.
#[test]
fn prebuilt_scene_refusals_name_the_file() {
    let d = scratch("prebuilt_bad");
    let scene = d.join("a.gtscene");
    let s = scene.to_str().unwrap();
    ok(&["build", "demo", "-o", s]);
    let png = d.join("x.png");
    let png = png.to_str().unwrap();
    let e = fails(&["render", s, "-o", png, "--radius", "2"]);
    assert!(e.contains(s) && e.contains("gtubes build"), "{e}");
    let e = fails(&["build", "demo", "-o", d.join("x.gtubes").to_str().unwrap()]);
    assert!(e.contains("must be a .gtscene"), "{e}");
    let bytes = std::fs::read(&scene).unwrap();
    let cut = d.join("cut.gtscene");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let cut = cut.to_str().unwrap();
    for args in [
        &["render", cut, "-o", png][..],
        &["info", cut],
        &["bench", cut, "--frames", "1"],
    ] {
        let e = fails(args);
        assert!(e.contains(cut) && e.contains("truncated"), "{args:?}: {e}");
    }
    let mut flipped = bytes.clone();
    flipped[2000] ^= 1;
    let f = d.join("flip.gtscene");
    std::fs::write(&f, &flipped).unwrap();
    let f = f.to_str().unwrap();
    let e = fails(&["info", f, "--verify"]);
    assert!(e.contains(f) && e.contains("checksum mismatch"), "{e}");
    assert!(!png_exists(png));
}

/// The values of a little-endian `f32` `.npy` (version 1 or 2 header).
fn npy_f32(b: &[u8]) -> Vec<f32> {
    let (len, at) = if b[6] == 1 {
        (u16::from_le_bytes([b[8], b[9]]) as usize, 10)
    } else {
        (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12)
    };
    assert!(String::from_utf8_lossy(&b[at..at + len]).contains("<f4"));
    b[at + len..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn png_exists(p: &str) -> bool {
    std::path::Path::new(p).exists()
}

/// `build --bucket-links 64` (dozens of buckets, the bounded-memory build) and the in-memory
/// build render the same depth buffers bit for bit and the same images (within ties of equal
/// depth, where two links meet), from a streamed `assemble -o .gtubes`; a truncated input and
/// an unwritable output directory give errors naming the file and leave no output.
#[test]
fn bucketed_build_renders_as_the_in_memory_build() {
    let d = scratch("prebuilt_bucketed");
    let swc = data("swc/morphio_nrn_ordering.swc");
    let tubes = d.join("a.gtubes");
    let t = tubes.to_str().unwrap();
    ok(&["assemble", &swc, "--count", "3", "--seed", "4", "-o", t]);
    let info = json(&["info", t, "--json"]);
    let base = json(&["info", &swc, "--json"]);
    assert_eq!(info["links"], base["links"].as_u64().unwrap() * 3);
    let mem = d.join("mem.gtscene");
    let bk = d.join("bk.gtscene");
    ok(&["build", t, "-o", mem.to_str().unwrap(), "--in-memory"]);
    ok(&[
        "build",
        t,
        "-o",
        bk.to_str().unwrap(),
        "--bucket-links",
        "64",
    ]);
    let bi = json(&["info", bk.to_str().unwrap(), "--json"]);
    assert!(bi["build"]["buckets"].as_u64().unwrap() > 10, "{bi}");
    ok(&["info", bk.to_str().unwrap(), "--verify"]);
    for renderer in ["raycast", "scivis"] {
        let mut outs = Vec::new();
        for s in [&mem, &bk] {
            let png = d.join(format!("{renderer}.png"));
            let npy = d.join(format!("{renderer}.npy"));
            ok(&[
                "render",
                s.to_str().unwrap(),
                "-o",
                png.to_str().unwrap(),
                "--depth",
                npy.to_str().unwrap(),
                "--size",
                "120x90",
                "--renderer",
                renderer,
                "--spp",
                "1",
            ]);
            outs.push((read_png(&png).2, std::fs::read(&npy).unwrap()));
        }
        assert!(outs[0].1 == outs[1].1, "{renderer}: depth differs");
        let off = outs[0]
            .0
            .iter()
            .zip(&outs[1].0)
            .filter(|(a, b)| a.abs_diff(**b) > 2)
            .count();
        assert!(off <= 30, "{renderer}: {off} channels differ");
    }
    // Damage: a cut input, an output in a missing directory.
    let bytes = std::fs::read(&tubes).unwrap();
    let cut = d.join("cut.gtubes");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let out = d.join("cut.gtscene");
    let e = fails(&[
        "build",
        cut.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--bucket-links",
        "64",
    ]);
    assert!(e.contains(cut.to_str().unwrap()), "{e}");
    assert!(!out.exists());
    let nowhere = d.join("missing").join("x.gtscene");
    let e = fails(&[
        "build",
        t,
        "-o",
        nowhere.to_str().unwrap(),
        "--bucket-links",
        "64",
    ]);
    assert!(
        e.contains(nowhere.to_str().unwrap()) && e.contains("cannot write"),
        "{e}"
    );
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(names.is_empty(), "left behind: {names:?}");
}

/// A `.tck` and a `.tubes` built in buckets are converted in pieces to a temporary `.gtubes`
/// and built in place: the scene renders the depth buffer and image the in-memory build of the
/// same input and style renders, `info` describes the input (its `.tck` header, its lines),
/// and nothing is left beside the output. A cut `.tubes` and an output in a missing directory
/// are errors naming the file, with no output and no temporary file.
#[test]
fn converted_build_renders_as_the_in_memory_build() {
    let d = scratch("prebuilt_converted");
    let tck = data("tck/mrtrix_test_data_tracks.tck");
    let tubes = data("peers/stream_2k.tubes");
    let vtk = data("vtk/derived_vtk9_v51_ascii_mrtrix_tracks.vtk");
    let swc = data("swc/neurom_Neuron.swc");
    for (input, style) in [
        (&tck, vec!["--radius", "0.4"]),
        (&tubes, vec![]),
        (&vtk, vec!["--radius-scale", "3"]),
        (&swc, vec!["--color", "0.2,0.5,0.9"]),
    ] {
        let mem = d.join("mem.gtscene");
        let cv = d.join("cv.gtscene");
        let mut a = vec![
            "build",
            input.as_str(),
            "-o",
            mem.to_str().unwrap(),
            "--in-memory",
        ];
        a.extend(&style);
        ok(&a);
        let mut a = vec![
            "build",
            input,
            "-o",
            cv.to_str().unwrap(),
            "--bucket-links",
            "64",
        ];
        a.extend(&style);
        let out = gtubes(&a);
        assert!(out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("converted"), "{err}");
        let (mi, ci) = (
            json(&["info", mem.to_str().unwrap(), "--json"]),
            json(&["info", cv.to_str().unwrap(), "--json"]),
        );
        for k in [
            "points", "links", "roots", "bounds", "header", "lines", "radius",
        ] {
            assert_eq!(mi[k], ci[k], "{input}: {k}");
        }
        assert!(ci["build"]["buckets"].as_u64().unwrap() > 5, "{ci}");
        if input == &tck {
            assert_eq!(ci["header"]["format"], "tck", "{ci}");
        }
        let mut outs = Vec::new();
        for s in [&mem, &cv] {
            let png = d.join("c.png");
            let npy = d.join("c.npy");
            ok(&[
                "render",
                s.to_str().unwrap(),
                "-o",
                png.to_str().unwrap(),
                "--depth",
                npy.to_str().unwrap(),
                "--size",
                "120x90",
                "--spp",
                "1",
            ]);
            outs.push((read_png(&png).2, std::fs::read(&npy).unwrap()));
        }
        assert!(outs[0].1 == outs[1].1, "{input}: depth differs");
        let off = outs[0]
            .0
            .iter()
            .zip(&outs[1].0)
            .filter(|(a, b)| a.abs_diff(**b) > 2)
            .count();
        assert!(off <= 30, "{input}: {off} channels differ");
    }
    let bytes = std::fs::read(&tubes).unwrap();
    let cut = d.join("cut.tubes");
    std::fs::write(&cut, &bytes[..bytes.len() - 7]).unwrap();
    let out = d.join("cut.gtscene");
    let cut_s = cut.to_str().unwrap();
    let e = fails(&[
        "build",
        cut_s,
        "-o",
        out.to_str().unwrap(),
        "--bucket-links",
        "64",
    ]);
    assert!(
        e.contains(cut_s) && e.contains("byte 8") && e.contains("truncated"),
        "{e}"
    );
    assert!(!out.exists());
    let nowhere = d.join("missing").join("x.gtscene");
    let e = fails(&[
        "build",
        &tck,
        "-o",
        nowhere.to_str().unwrap(),
        "--bucket-links",
        "64",
    ]);
    assert!(
        e.contains(nowhere.to_str().unwrap()) && e.contains("cannot write"),
        "{e}"
    );
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with('.') || n.contains("tmp"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// `build --layout compact` writes a compact scene that renders bit for bit as `render INPUT
/// --layout compact` (the same PNG and depth buffer); built in buckets (`--bucket-links 64`)
/// it renders the same depth buffer where it chose the same grid, else one within the grids'
/// snap (the grid step is chosen from the blocks of 32 slots, and the buckets order the slots
/// otherwise: here, a scene of fewer than 256 blocks, the bucketed one is finer); `info --json`
/// reports the layout, the snap and the bytes
/// per link from the file; a compact scene refuses `--layout f32` and damage, naming the file.
#[test]
fn compact_prebuilt_scene_renders_as_the_compact_input() {
    let d = scratch("prebuilt_compact");
    let swc = data("swc/morphio_nrn_ordering.swc");
    let tubes = d.join("a.gtubes");
    let t = tubes.to_str().unwrap();
    ok(&["assemble", &swc, "--count", "3", "--seed", "4", "-o", t]);
    let mem = d.join("mem.gtscene");
    let bk = d.join("bk.gtscene");
    let (m, b) = (mem.to_str().unwrap(), bk.to_str().unwrap());
    ok(&["build", t, "-o", m, "--layout", "compact", "--in-memory"]);
    ok(&[
        "build",
        t,
        "-o",
        b,
        "--layout",
        "compact",
        "--bucket-links",
        "64",
    ]);
    let built = json(&["info", t, "--json", "--bvh", "--layout", "compact"]);
    let mut steps = Vec::new();
    for s in [m, b] {
        let pre = json(&["info", s, "--json"]);
        assert_eq!(pre["layout"], serde_json::json!("compact"), "{pre}");
        let step = pre["snap_step"].as_f64().unwrap();
        assert!(pre["snap_max_displacement"].as_f64().unwrap() <= 0.5 * step);
        steps.push(step);
        let bpl = pre["bytes_per_link"].as_f64().unwrap();
        assert!(bpl > 8.0 && bpl < 20.0, "{bpl}");
        ok(&["info", s, "--verify"]);
        let text = ok(&["info", s]);
        assert!(text.contains("layout         compact"), "{text}");
    }
    let mi = json(&["info", m, "--json"]);
    for k in ["bytes_per_link", "snap_step", "snap_max_displacement"] {
        assert_eq!(mi[k], built[k], "{k}");
    }
    let mut depths = Vec::new();
    for renderer in ["raycast", "scivis"] {
        let mut outs = Vec::new();
        for (tag, src, flags) in [
            ("in", t, &["--layout", "compact"][..]),
            ("mem", m, &[][..]),
            ("bk", b, &[][..]),
        ] {
            let png = d.join(format!("{renderer}{tag}.png"));
            let npy = d.join(format!("{renderer}{tag}.npy"));
            let mut args = vec![
                "render",
                src,
                "-o",
                png.to_str().unwrap(),
                "--depth",
                npy.to_str().unwrap(),
                "--size",
                "120x90",
                "--renderer",
                renderer,
                "--spp",
                "1",
            ];
            args.extend_from_slice(flags);
            ok(&args);
            outs.push((std::fs::read(&png).unwrap(), std::fs::read(&npy).unwrap()));
        }
        assert!(outs[0] == outs[1], "{renderer}: the compact file differs");
        if steps[0] == steps[1] {
            assert!(outs[0].1 == outs[2].1, "{renderer}: bucketed depth differs");
        } else {
            let (x, y) = (npy_f32(&outs[0].1), npy_f32(&outs[2].1));
            let tol = 8.0 * steps[0].max(steps[1]) as f32;
            let (mut both, mut one) = (0, 0);
            for (a, b) in x.iter().zip(&y) {
                match (a.is_finite(), b.is_finite()) {
                    (true, true) => {
                        both += 1;
                        assert!((a - b).abs() <= tol, "{renderer}: {a} vs {b}");
                    }
                    (false, false) => {}
                    _ => one += 1,
                }
            }
            assert!(both > 20 && one * 10 <= both, "{renderer}: {both} {one}");
        }
        depths.push(outs.remove(0).1);
    }
    let bench = ok(&["bench", m, "--frames", "1", "--json", "--size", "64x48"]);
    let bench: serde_json::Value = serde_json::from_str(&bench).unwrap();
    assert_eq!(bench["layout"], serde_json::json!("compact"), "{bench}");
    let png = d.join("x.png");
    let png = png.to_str().unwrap();
    let e = fails(&["render", m, "-o", png, "--layout", "f32"]);
    assert!(e.contains(m) && e.contains("compact layout"), "{e}");
    let bytes = std::fs::read(&mem).unwrap();
    let cut = d.join("cut.gtscene");
    std::fs::write(&cut, &bytes[..bytes.len() - 7]).unwrap();
    let cut = cut.to_str().unwrap();
    for args in [
        &["render", cut, "-o", png][..],
        &["info", cut],
        &["bench", cut],
    ] {
        let e = fails(args);
        assert!(e.contains(cut) && e.contains("truncated"), "{args:?}: {e}");
    }
    assert!(!png_exists(png));
}
