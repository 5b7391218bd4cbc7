//! The scivis renderer and the path tracer through the CLI: stored reference images, seeds and
//! threads, HDR and AOV outputs, and clear errors for bad shading flags.

use crate::util::*;

const SCIVIS: &[&str] = &[
    "--renderer",
    "scivis",
    "--spp",
    "4",
    "--ao-samples",
    "2",
    "--seed",
    "1",
];
const PATH: &[&str] = &[
    "--renderer",
    "pathtracer",
    "--material",
    "plastic",
    "--spp",
    "8",
    "--seed",
    "1",
];

fn render_to(out: &std::path::Path, extra: &[&str]) {
    let mut args = vec![
        "render",
        "demo",
        "-o",
        out.to_str().unwrap(),
        "--size",
        "96x72",
    ];
    args.extend_from_slice(extra);
    ok(&args);
}

/// The demo against stored references (regenerate deliberately, when shading changes, with
/// `gtubes render demo -o tests/data/ref/demo_scivis_96x72.png --size 96x72` plus the flags in
/// SCIVIS, and likewise PATH for `demo_pathtracer_96x72.png`). Same seed, so the noise is the
/// same; the tolerance absorbs pixels whose paths flip on a grazing hit.
#[test]
fn scivis_and_path_tracer_match_reference_images() {
    let d = scratch("shading_ref");
    for (name, flags) in [("scivis", SCIVIS), ("pathtracer", PATH)] {
        let out = d.join(format!("{name}.png"));
        render_to(&out, flags);
        let (_, _, got) = read_png(&out);
        let want = read_png(std::path::Path::new(&data(&format!(
            "ref/demo_{name}_96x72.png"
        ))));
        assert_eq!((want.0, want.1), (96, 72));
        let differing = got
            .iter()
            .zip(&want.2)
            .filter(|(a, b)| a.abs_diff(**b) > 8)
            .count();
        assert!(
            differing <= got.len() / 200,
            "{name}: {differing} values differ by more than 8"
        );
    }
}

#[test]
fn same_seed_same_image_on_1_and_3_threads() {
    let d = scratch("shading_threads");
    let (a, b, c) = (d.join("a.png"), d.join("b.png"), d.join("c.png"));
    render_to(&a, &[PATH, &["--threads", "1"]].concat());
    render_to(&b, &[PATH, &["--threads", "3"]].concat());
    assert_eq!(read_png(&a).2, read_png(&b).2);
    let mut other = PATH.to_vec();
    *other.last_mut().unwrap() = "2";
    render_to(&c, &other);
    assert_ne!(read_png(&a).2, read_png(&c).2);
}

#[test]
fn hdr_and_aov_outputs() {
    let d = scratch("shading_aov");
    let p = |n: &str| d.join(n).to_str().unwrap().to_owned();
    let (png, exr, hdr, nrm, alb, dep) = (
        p("i.png"),
        p("i.exr"),
        p("i.npy"),
        p("n.npy"),
        p("a.npy"),
        p("d.npy"),
    );
    render_to(
        std::path::Path::new(&png),
        &[
            PATH,
            &[
                "--hdr", &hdr, "--normal", &nrm, "--albedo", &alb, "--depth", &dep,
            ],
        ]
        .concat(),
    );
    let (shape, rgb) = gtubes_formats::read_npy_f32(std::path::Path::new(&hdr)).unwrap();
    assert_eq!(shape, vec![72, 96, 3]);
    assert!(rgb.iter().all(|v| v.is_finite() && *v >= 0.0));
    let (shape, n) = gtubes_formats::read_npy_f32(std::path::Path::new(&nrm)).unwrap();
    assert_eq!(shape, vec![72, 96, 3]);
    let (_, depth) = gtubes_formats::read_npy_f32(std::path::Path::new(&dep)).unwrap();
    for (i, dp) in depth.iter().enumerate() {
        let len = (n[3 * i].powi(2) + n[3 * i + 1].powi(2) + n[3 * i + 2].powi(2)).sqrt();
        // averaged over 8 jittered samples: unit on the tubes' interiors, 0 on misses
        assert!(len <= 1.0001 && (dp.is_finite() || len < 1.0), "pixel {i}");
    }
    let (shape, _) = gtubes_formats::read_npy_f32(std::path::Path::new(&alb)).unwrap();
    assert_eq!(shape, vec![72, 96, 3]);
    render_to(
        std::path::Path::new(&png),
        &[SCIVIS, &["--hdr", &exr]].concat(),
    );
    let head = std::fs::read(&exr).unwrap();
    assert_eq!(&head[..4], &[0x76, 0x2f, 0x31, 0x01], "OpenEXR magic");
}

#[test]
fn time_limit_stops_after_whole_frames() {
    let d = scratch("shading_time");
    let out = d.join("t.png");
    let o = gtubes(&[
        "render",
        "demo",
        "-o",
        out.to_str().unwrap(),
        "--size",
        "64x48",
        "--renderer",
        "pathtracer",
        "--spp",
        "1000000",
        "--time-limit",
        "0.2",
    ]);
    assert!(o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("of 1000000 frames"), "{msg}");
}

#[test]
fn bad_shading_flags_get_clear_errors() {
    let d = scratch("shading_errors");
    let out = d.join("x.png");
    let o = out.to_str().unwrap();
    let base = ["render", "demo", "-o", o, "--size", "16x16"];
    for (extra, expect) in [
        (
            &["--renderer", "pathtracer", "--light", "dir:0,0,0"][..],
            "direction must not be zero",
        ),
        (
            &["--renderer", "pathtracer", "--light", "lamp:1"][..],
            "is not a light",
        ),
        (
            &["--renderer", "pathtracer", "--roughness", "2"][..],
            "[0, 1]",
        ),
        (&["--renderer", "pathtracer", "--spp", "0"][..], "spp"),
        (
            &["--renderer", "scivis", "--material", "glass"][..],
            "--material needs --renderer pathtracer",
        ),
        // The ray caster (the demo's default is scivis) takes no lights.
        (
            &["--renderer", "raycast", "--light", "ambient:1"][..],
            "--light is used by --renderer scivis or pathtracer only",
        ),
        (
            &["--renderer", "pathtracer", "--hdr", "x.hdr"][..],
            "--hdr must be a .exr or .npy",
        ),
        (
            &["--renderer", "pathtracer", "--time-limit", "0"][..],
            "time-limit",
        ),
        (
            &["--renderer", "scivis", "--ao-distance", "0"][..],
            "positive",
        ),
    ] {
        let err = fails(&[&base[..], extra].concat());
        assert!(err.contains(expect), "{extra:?}: {err}");
    }
}

#[test]
fn bench_runs_every_renderer() {
    for r in ["raycast", "scivis", "pathtracer"] {
        let out = ok(&[
            "bench",
            "demo",
            "--size",
            "32x32",
            "--frames",
            "2",
            "--renderer",
            r,
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(v["renderer"], r);
        assert!(v["fps"].as_f64().unwrap() > 0.0);
    }
}
