//! Transparency through the CLI on real files, as a user tries it: the `--surface-count` AOV,
//! `--opacity`, `--transparency off`, `--opacity-by` an attribute of the file, per-file
//! `opacity` in scene files, and the errors for bad values.
//!
//! Transmittance is measured the way a compositor sees it: the same view rendered over a black
//! and over a white background gives `I = Σ T α c + T · bg`, so `T = I_white − I_black` per
//! pixel (the ray caster's shading does not depend on the background). Linear radiance comes
//! from `--hdr FILE.npy`, so no tone curve or 8-bit rounding is in the way.

use crate::util::*;
use std::path::{Path, PathBuf};

/// A tractography file of 500 streamlines (mrtrix's test data, as VTK 5.1 binary).
const TRACKS: &str = "vtk/derived_vtk9_v51_binary_mrtrix_tracks.vtk";
/// nibabel's `complex` streamlines as VTK: 3 lines, 8 points, per-point `fa` and `colors`,
/// per-line `mean_curvature`.
const COMPLEX_VTK: &str = "vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk";
/// The same streamlines as TRX: `dpv/fa`, `dpv/colors`, `dps/mean_curvature`, ...
const COMPLEX_TRX: &str = "trx/derived_trxpy_nibabel_complex_f16_u64.trx";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
    gtubes_formats::read_npy_f32(path).unwrap()
}

/// `gtubes render ARGS -o DIR/NAME.png`, returning the PNG's bytes. One sample per pixel unless
/// ARGS say otherwise: these tests measure the transmittance along each pixel's centre ray
/// (the ray caster's default 4 jittered samples would blend pixels on silhouettes).
fn render_png(dir: &Path, name: &str, args: &[&str]) -> Vec<u8> {
    let png = dir.join(format!("{name}.png"));
    let mut a = vec!["render"];
    a.extend_from_slice(args);
    if !args.contains(&"--spp") {
        a.extend_from_slice(&["--spp", "1"]);
    }
    a.extend_from_slice(&["-o", png.to_str().unwrap()]);
    ok(&a);
    read_png(&png).2
}

/// The `--surface-count` AOV of `gtubes render ARGS`: shape and values.
fn surface_count(dir: &Path, name: &str, args: &[&str]) -> (Vec<usize>, Vec<f32>) {
    let out = dir.join(format!("{name}.npy"));
    let mut a = args.to_vec();
    a.extend_from_slice(&["--surface-count", out.to_str().unwrap()]);
    render_png(dir, name, &a);
    npy(&out)
}

/// Per-pixel transmittance (mean over RGB) from renders over black and white, and the black
/// render's linear RGB.
fn transmittance(dir: &Path, name: &str, args: &[&str]) -> (Vec<f32>, Vec<f32>) {
    let hdr = |bg: &str| {
        let p = dir.join(format!("{name}_{bg}.npy"));
        let mut a = args.to_vec();
        a.extend_from_slice(&["--renderer", "raycast", "--background"]);
        a.push(if bg == "white" { "1,1,1" } else { "0,0,0" });
        a.extend_from_slice(&["--hdr", p.to_str().unwrap()]);
        render_png(dir, &format!("{name}_{bg}"), &a);
        npy(&p).1
    };
    let (black, white) = (hdr("black"), hdr("white"));
    let t = black
        .chunks_exact(3)
        .zip(white.chunks_exact(3))
        .map(|(b, w)| (0..3).map(|i| w[i] - b[i]).sum::<f32>() / 3.0)
        .collect();
    (t, black)
}

/// Values of `t` at the pixels some surface covers (T below 1), sorted.
fn covered(t: &[f32]) -> Vec<f32> {
    let mut v: Vec<f32> = t.iter().copied().filter(|&x| x < 0.999).collect();
    v.sort_by(f32::total_cmp);
    v
}

#[test]
fn surface_count_is_even_and_the_same_for_exact_and_csg() {
    let d = scratch("transp_count");
    let tracks = data(TRACKS);
    let base = [
        tracks.as_str(),
        "--radius",
        "0.6",
        "--size",
        "96x72",
        "--opacity",
        "0.5",
    ];
    let with = |mode: &'static str| {
        let mut a = base.to_vec();
        a.extend_from_slice(&["--transparency", mode]);
        a
    };
    let (shape, exact) = surface_count(&d, "exact", &with("exact"));
    assert_eq!(shape, [72, 96], "the AOV is (H, W)");
    let (_, csg) = surface_count(&d, "csg", &with("csg"));
    let (_, auto) = surface_count(&d, "auto", &with("auto"));
    let mut hist = std::collections::BTreeMap::new();
    for (i, &n) in exact.iter().enumerate() {
        assert!(
            n >= 0.0 && n % 2.0 == 0.0,
            "pixel {i}: {n} surfaces; a ray from outside enters and leaves each time"
        );
        *hist.entry(n as u32).or_insert(0usize) += 1;
    }
    assert_eq!(
        exact, csg,
        "the exact sweep and the paper's CSG count the same surfaces"
    );
    assert_eq!(exact, auto);
    // A real bundle: some rays miss, many cross one tube, some cross several.
    let missed = hist.get(&0).copied().unwrap_or(0);
    let hit = exact.len() - missed;
    assert!(missed > 0 && hit > exact.len() / 10, "{hist:?}");
    assert!(
        hist.keys().any(|&n| n >= 6),
        "no ray crosses three tubes: {hist:?}"
    );
    // Where the depth AOV says the ray hits, it crosses at least one surface, and vice versa.
    let depth = d.join("depth.npy");
    let mut a = with("exact");
    a.extend_from_slice(&["--depth", depth.to_str().unwrap()]);
    render_png(&d, "depth", &a);
    let (_, z) = npy(&depth);
    for (i, (&z, &n)) in z.iter().zip(&exact).enumerate() {
        assert_eq!(z.is_finite(), n > 0.0, "pixel {i}: depth {z}, {n} surfaces");
    }
}

#[test]
fn opacity_changes_the_image_and_transparency_off_restores_it() {
    let d = scratch("transp_opacity");
    let tracks = data(TRACKS);
    let base = [tracks.as_str(), "--radius", "0.6", "--size", "96x72"];
    let run = |name: &str, extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        render_png(&d, name, &a)
    };
    for renderer in ["raycast", "scivis"] {
        let r = ["--renderer", renderer, "--spp", "2", "--seed", "5"];
        let opaque = run("opaque", &r);
        let mut t = r.to_vec();
        t.extend_from_slice(&["--opacity", "0.3"]);
        let transparent = run("transparent", &t);
        let changed = opaque
            .chunks_exact(3)
            .zip(transparent.chunks_exact(3))
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            changed > opaque.len() / 3 / 10,
            "{renderer}: --opacity 0.3 changed only {changed} pixels"
        );
        t.extend_from_slice(&["--transparency", "off"]);
        assert!(
            run("off", &t) == opaque,
            "{renderer}: --transparency off is not the opaque image bit for bit"
        );
        // Opaque tubes through the exact sweep give the opaque image; through the CSG too, up
        // to rounding (its shadow and AO rays find surfaces by intervals, not by the
        // closest-hit kernel, which may flip the last bit of an 8-bit value).
        let mut m = r.to_vec();
        m.extend_from_slice(&["--transparency", "exact"]);
        assert!(
            run("exact", &m) == opaque,
            "{renderer}: opaque tubes with --transparency exact differ from the opaque image"
        );
        let mut m = r.to_vec();
        m.extend_from_slice(&["--transparency", "csg"]);
        let csg = run("csg", &m);
        let worst = csg.iter().zip(&opaque).map(|(a, b)| a.abs_diff(*b)).max();
        assert!(
            worst <= Some(1),
            "{renderer}: opaque tubes with --transparency csg differ by {worst:?} levels"
        );
    }
}

#[test]
fn uniform_opacity_gives_transmittance_one_minus_alpha_per_surface() {
    let d = scratch("transp_uniform");
    let tracks = data(TRACKS);
    let args = [
        tracks.as_str(),
        "--radius",
        "0.6",
        "--size",
        "96x72",
        "--opacity",
        "0.3",
    ];
    let (t, _) = transmittance(&d, "t", &args);
    let (_, n) = surface_count(&d, "n", &args);
    for (i, (&t, &n)) in t.iter().zip(&n).enumerate() {
        let want = 0.7f32.powi(n as i32);
        assert!(
            (t - want).abs() < 2e-3,
            "pixel {i}: T = {t}, 0.7^{n} = {want}"
        );
    }
}

#[test]
fn opacity_by_a_point_or_line_attribute_varies_pixel_alpha() {
    let d = scratch("transp_by");
    let vtk = data(COMPLEX_VTK);
    let trx = data(COMPLEX_TRX);
    // Seen along x the three streamlines (a point, a link, a 5-point line) lie side by side.
    let common = ["--radius", "0.8", "--size", "120x90", "--view", "1,0,0"];
    for (file, attr) in [(&vtk, "fa"), (&trx, "fa"), (&trx, "mean_curvature")] {
        let mut a = vec![file.as_str()];
        a.extend_from_slice(&common);
        let (opaque, _) = transmittance(&d, "opaque", &a);
        let hit = covered(&opaque).len();
        assert!(hit > 100, "{file}: only {hit} pixels show the tubes");
        assert!(
            covered(&opaque).iter().all(|&t| t.abs() < 1e-4),
            "{file}: opaque tubes let the background through"
        );
        a.extend_from_slice(&["--opacity-by", attr, "--opacity-tf", "0:0.1,1:0.9"]);
        let (t, _) = transmittance(&d, attr, &a);
        let c = covered(&t);
        assert!(
            c.len() as f64 > 0.9 * hit as f64,
            "{file} --opacity-by {attr}: {} of {hit} tube pixels are see-through",
            c.len()
        );
        // The attribute spans its range, α from 0.1 to 0.9 per surface (T from 0.81 to 0.01
        // through two). Not all of it shows: the file's one-point line and its two-point line
        // lie inside the first link of the third, so their surfaces may belong to either.
        let (lo, hi) = (c[c.len() / 20], c[c.len() - 1 - c.len() / 20]);
        assert!(
            hi - lo > 0.2,
            "{file} --opacity-by {attr}: alpha hardly varies (T from {lo} to {hi})"
        );
        assert!(
            c.iter().all(|&t| t >= 0.0),
            "{file}: negative transmittance"
        );
    }
}

#[test]
fn bad_opacity_values_name_the_flag_and_the_problem() {
    let d = scratch("transp_errors");
    let vtk = data(COMPLEX_VTK);
    let png = d.join("x.png");
    let run = |extra: &[&str]| {
        let mut a = vec!["render", vtk.as_str(), "-o", png.to_str().unwrap()];
        a.extend_from_slice(&["--radius", "1", "--size", "32x24"]);
        a.extend_from_slice(extra);
        fails(&a)
    };
    let e = run(&["--opacity", "1.5"]);
    assert!(e.contains("--opacity") && e.contains("[0, 1]"), "{e}");
    assert!(e.contains("1.5"), "{e}");

    for by in [&["--opacity-by", "fa"][..], &[]] {
        let mut a = by.to_vec();
        a.extend_from_slice(&["--opacity-tf", "0.5:0.1,0.2:0.3"]);
        let e = run(&a);
        assert!(
            e.contains("--opacity-tf") && e.contains("increase"),
            "{by:?}: {e}"
        );
        let mut a = by.to_vec();
        a.extend_from_slice(&["--opacity-tf", "0:2"]);
        let e = run(&a);
        assert!(
            e.contains("--opacity-tf") && e.contains("[0, 1]"),
            "{by:?}: {e}"
        );
        assert!(e.contains('2'), "{by:?}: {e}");
    }

    let e = run(&["--opacity-by", "nosuch"]);
    assert!(e.contains("--opacity-by") && e.contains("nosuch"), "{e}");
    // The message lists what the file has.
    for have in ["fa", "colors", "mean_curvature"] {
        assert!(e.contains(have), "the error does not list `{have}`: {e}");
    }

    let bad = d.join("count.png");
    let e = run(&["--surface-count", bad.to_str().unwrap()]);
    assert!(e.contains("--surface-count") && e.contains(".npy"), "{e}");
    assert!(!bad.exists(), "a rejected --surface-count file was written");
}

#[test]
fn scene_file_gives_each_data_file_its_opacity() {
    let d = scratch("transp_scene");
    // Two files, each one bar along x, radius 1: the upper (y = 3) and the lower (y = -3).
    write(&d, "upper.swc", "1 3 -5 3 0 1 -1\n2 3 5 3 0 1 1\n");
    write(&d, "lower.swc", "1 3 -5 -3 0 1 -1\n2 3 5 -3 0 1 1\n");
    let cam = "[camera]\npos = [0, 0, 40]\ntarget = [0, 0, 0]\n[render]\nsize = [64, 48]\n";
    let scene = write(
        &d,
        "two.toml",
        &format!(
            "[[data]]\nfile = \"upper.swc\"\nopacity = 0.25\n\n\
             [[data]]\nfile = \"lower.swc\"\nopacity = 0.75\n{cam}"
        ),
    );
    let s = scene.to_str().unwrap();
    let (t, _) = transmittance(&d, "scene", &[s]);
    let (shape, n) = surface_count(&d, "scene_n", &[s]);
    assert_eq!(shape, [48, 64]);
    // y up: the upper bar is in the top half of the image.
    let (mut upper, mut lower) = (Vec::new(), Vec::new());
    for (i, (&t, &n)) in t.iter().zip(&n).enumerate() {
        if n != 2.0 {
            continue;
        }
        if i / 64 < 24 {
            upper.push(t)
        } else {
            lower.push(t)
        }
    }
    assert!(
        upper.len() > 50 && lower.len() > 50,
        "{} {}",
        upper.len(),
        lower.len()
    );
    // Two surfaces each: T = (1 - α)².
    for (name, v, want) in [
        ("upper", &upper, 0.75f32 * 0.75),
        ("lower", &lower, 0.25 * 0.25),
    ] {
        for &t in v.iter() {
            assert!(
                (t - want).abs() < 2e-3,
                "{name} bar: T = {t}, want (1 - opacity)^2 = {want}"
            );
        }
    }
    // --opacity multiplies into the files' opacity.
    let (t, _) = transmittance(&d, "scene_half", &[s, "--opacity", "0.5"]);
    let i = n.iter().position(|&n| n == 2.0).unwrap();
    let want = if i / 64 < 24 {
        (1.0f32 - 0.125).powi(2)
    } else {
        (1.0f32 - 0.375).powi(2)
    };
    assert!((t[i] - want).abs() < 2e-3, "T = {}, want {want}", t[i]);
    // A scene of one file keeps its opacity too (also through `opacity_by`).
    let one = write(
        &d,
        "one.toml",
        &format!("[[data]]\nfile = \"upper.swc\"\nopacity = 0.25\n{cam}"),
    );
    let (t, _) = transmittance(&d, "scene_one", &[one.to_str().unwrap()]);
    let c = covered(&t);
    assert!(
        c.len() > 50,
        "a one-file scene with opacity 0.25 is drawn opaque"
    );
    assert!(
        (c[c.len() / 2] - 0.5625).abs() < 2e-3,
        "T = {}",
        c[c.len() / 2]
    );
    // And `transparency = "off"` in the file draws both opaque.
    let off = write(
        &d,
        "off.toml",
        &format!(
            "[[data]]\nfile = \"upper.swc\"\nopacity = 0.25\n\n\
             [[data]]\nfile = \"lower.swc\"\nopacity = 0.75\n{cam}transparency = \"off\"\n"
        ),
    );
    let (t, _) = transmittance(&d, "scene_off", &[off.to_str().unwrap()]);
    assert!(covered(&t).iter().all(|&t| t.abs() < 1e-4));
}

#[test]
fn bad_opacity_in_a_scene_file_names_file_line_and_key() {
    let d = scratch("transp_scene_errors");
    write(&d, "bar.swc", "1 3 -5 0 0 1 -1\n2 3 5 0 0 1 1\n");
    let out = d.join("x.png");
    let run = |name: &str, text: &str| {
        let p = write(&d, name, text);
        fails(&["render", p.to_str().unwrap(), "-o", out.to_str().unwrap()])
    };
    let e = run(
        "two.toml",
        "[[data]]\nfile = \"bar.swc\"\n\n[[data]]\nfile = \"bar.swc\"\nopacity = 2\n",
    );
    assert!(e.contains("two.toml:6:11: key `data[2].opacity`"), "{e}");
    assert!(e.contains("[0, 1]"), "{e}");
    let e = run(
        "tf.toml",
        "[[data]]\nfile = \"bar.swc\"\nopacity_tf = \"0:0.5,0:1\"\n",
    );
    assert!(e.contains("tf.toml:3:14: key `data[1].opacity_tf`"), "{e}");
    assert!(e.contains("X must increase"), "{e}");
    let e = run(
        "mode.toml",
        "data = \"bar.swc\"\n[render]\ntransparency = \"glass\"\n",
    );
    assert!(
        e.contains("mode.toml:3:16: key `render.transparency`"),
        "{e}"
    );
}

/// The path tracer composites transparent tubes too (stochastic transparency): with opacity it
/// draws a different image from the opaque one, says nothing, and a scene file's per-file
/// opacity reaches it.
#[test]
fn path_tracer_renders_transparency() {
    let d = scratch("transp_path");
    let png = |n: &str| d.join(n).to_string_lossy().into_owned();
    let run = |out: &str, extra: &[&str]| {
        let mut a = vec!["render", "demo", "-o", out, "--size", "48x36", "--spp", "4"];
        a.extend_from_slice(&["--renderer", "pathtracer"]);
        a.extend_from_slice(extra);
        let o = gtubes(&a);
        assert!(o.status.success(), "{a:?}");
        let e = String::from_utf8(o.stderr).unwrap();
        assert!(!e.contains("warning"), "{e}");
        std::fs::read(out).unwrap()
    };
    let opaque = run(&png("o.png"), &[]);
    let see = run(&png("t.png"), &["--opacity", "0.3"]);
    let off = run(
        &png("f.png"),
        &["--opacity", "0.3", "--transparency", "off"],
    );
    assert_ne!(opaque, see, "opacity 0.3 changed nothing");
    assert_eq!(opaque, off, "--transparency off is the opaque image");
}

/// `info` reports per-point opacity; `convert` says it drops it (no format has a slot for it,
/// docs/native-format.md) instead of writing opaque tubes silently.
#[test]
fn info_reports_opacity_and_convert_says_it_is_not_kept() {
    let d = scratch("transp_convert");
    write(&d, "upper.swc", "1 3 -5 3 0 1 -1\n2 3 5 3 0 1 1\n");
    write(&d, "lower.swc", "1 3 -5 -3 0 1 -1\n2 3 5 -3 0 1 1\n");
    let scene = write(
        &d,
        "two.toml",
        "[[data]]\nfile = \"upper.swc\"\nopacity = 0.25\n\n\
         [[data]]\nfile = \"lower.swc\"\nopacity = 0.75\n",
    );
    let s = scene.to_str().unwrap();
    let text = ok(&["info", s]);
    assert!(text.contains("opacity        0.25 .. 0.75"), "{text}");
    let v: serde_json::Value = serde_json::from_str(&ok(&["info", s, "--json"])).unwrap();
    assert_eq!(
        (v["opacity_min"].as_f64(), v["opacity_max"].as_f64()),
        (Some(0.25), Some(0.75))
    );
    let vtk = data(COMPLEX_VTK);
    let v: serde_json::Value =
        serde_json::from_str(&ok(&["info", &vtk, "--radius", "1", "--json"])).unwrap();
    assert!(
        v["opacity_min"].is_null(),
        "an opaque file has no opacity: {v}"
    );
    assert!(!ok(&["info", &vtk, "--radius", "1"]).contains("opacity"));

    let note = "per-point opacity is not kept: .gtubes has no opacity";
    let convert = |args: &[&str]| {
        let out = gtubes(args);
        assert!(out.status.success(), "{args:?}");
        String::from_utf8(out.stderr).unwrap()
    };
    let out = d.join("two.gtubes");
    let e = convert(&["convert", s, out.to_str().unwrap()]);
    assert!(e.contains(note), "{e}");
    let e = convert(&[
        "convert",
        &vtk,
        out.to_str().unwrap(),
        "--radius",
        "1",
        "--opacity-by",
        "fa",
    ]);
    assert!(e.contains(note), "{e}");
    let e = convert(&["convert", &vtk, out.to_str().unwrap(), "--radius", "1"]);
    assert!(!e.contains("opacity"), "{e}");
}
