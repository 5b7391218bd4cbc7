//! Scene files (docs/scene-files.md) and camera presets through the CLI: merging, transforms,
//! flags over the file, errors that name file, line and key, and the shipped examples.

use crate::util::*;
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Depth AOV of `gtubes render ARGS` at `size`.
fn depth(dir: &Path, args: &[&str]) -> (Vec<usize>, Vec<f32>) {
    let npy = dir.join("depth.npy");
    let png = dir.join("out.png");
    let mut a = vec!["render"];
    a.extend_from_slice(args);
    a.extend_from_slice(&[
        "-o",
        png.to_str().unwrap(),
        "--depth",
        npy.to_str().unwrap(),
    ]);
    ok(&a);
    gtubes_formats::read_npy_f32(&npy).unwrap()
}

fn hits(d: &[f32]) -> usize {
    d.iter().filter(|v| v.is_finite()).count()
}

fn info_points(scene: &Path) -> u64 {
    let out = ok(&["info", scene.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["points"].as_u64().unwrap()
}

/// One straight tube along x, from -5 to 5, radius 1.
const BAR: &str = "1 3 -5 0 0 1 -1\n2 3 5 0 0 1 1\n";

#[test]
fn two_files_merge_into_one_set() {
    let d = scratch("scene_merge");
    std::fs::copy(data("swc/neurom_Neuron.swc"), d.join("n.swc")).unwrap();
    let one = info_points(&write(&d, "one.toml", "data = \"n.swc\"\n"));
    // Relative paths resolve against the scene file's folder, not the working directory.
    let two = write(
        &d,
        "two.toml",
        "[[data]]\nfile = \"n.swc\"\n\n[[data]]\nfile = \"n.swc\"\ntranslate = [500, 0, 0]\n",
    );
    assert_eq!(info_points(&two), 2 * one);
    let out = ok(&["info", two.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let single: serde_json::Value =
        serde_json::from_str(&ok(&["info", &data("swc/neurom_Neuron.swc"), "--json"])).unwrap();
    assert_eq!(v["links"], 2 * single["links"].as_u64().unwrap());
    assert_eq!(v["roots"], 2 * single["roots"].as_u64().unwrap());
    // The second copy is 500 along x: the merged bounds grow by that.
    let w = |v: &serde_json::Value| {
        v["bounds"]["max"][0].as_f64().unwrap() - v["bounds"]["min"][0].as_f64().unwrap()
    };
    assert!((w(&v) - w(&single) - 500.0).abs() < 1e-3, "{v}");
}

#[test]
fn transform_moves_geometry_where_depth_says() {
    let d = scratch("scene_transform");
    write(&d, "bar.swc", BAR);
    let cam = "[camera]\npos = [0, 0, 50]\ntarget = [0, 0, 0]\n[render]\nsize = [64, 48]\n";
    let plain = write(&d, "plain.toml", &format!("data = \"bar.swc\"\n{cam}"));
    let (shape, z0) = depth(&d, &[plain.to_str().unwrap()]);
    assert_eq!(shape, [48, 64]);
    let centre = |z: &[f32]| z[24 * 64 + 32];
    assert!((centre(&z0) - 49.0).abs() < 0.3, "{}", centre(&z0));
    // Scale 2 (radius 2), then translate 10 towards the eye: the front surface at z = 12.
    let moved = write(
        &d,
        "moved.toml",
        &format!("[[data]]\nfile = \"bar.swc\"\nscale = 2\ntranslate = [0, 0, 10]\n{cam}"),
    );
    let (_, z1) = depth(&d, &[moved.to_str().unwrap()]);
    assert!((centre(&z1) - 38.0).abs() < 0.2, "{}", centre(&z1));
    // A quarter turn about z stands the bar upright: the centre is still hit, a point left of
    // it on the middle row no longer is.
    let turned = write(
        &d,
        "turned.toml",
        &format!("[[data]]\nfile = \"bar.swc\"\nrotate = {{ euler = [0, 0, 90] }}\n{cam}"),
    );
    let (_, z2) = depth(&d, &[turned.to_str().unwrap()]);
    let left = |z: &[f32]| z[24 * 64 + 27];
    assert!(left(&z0).is_finite() && left(&z2).is_infinite());
    assert!(centre(&z2).is_finite() && z2[19 * 64 + 32].is_finite());
}

#[test]
fn flags_override_the_file() {
    let d = scratch("scene_override");
    write(&d, "bar.swc", BAR);
    let s = write(
        &d,
        "s.toml",
        "[[data]]\nfile = \"bar.swc\"\nradius = 1\n[camera]\npos = [0, 0, 50]\n\
         target = [0, 0, 0]\n[render]\nsize = \"40x30\"\nrenderer = \"scivis\"\nspp = 2\n",
    );
    let (shape, z) = depth(&d, &[s.to_str().unwrap()]);
    assert_eq!(shape, [30, 40]);
    assert!((z[15 * 40 + 20] - 49.0).abs() < 0.3);
    let (shape, z) = depth(
        &d,
        &[
            s.to_str().unwrap(),
            "--size",
            "64x48",
            "--radius",
            "2",
            "--camera-pos",
            "0,0,30",
            "--renderer",
            "raycast",
        ],
    );
    assert_eq!(shape, [48, 64]);
    assert!((z[24 * 64 + 32] - 28.0).abs() < 0.2, "{}", z[24 * 64 + 32]);
}

#[test]
fn errors_name_file_line_and_key() {
    let d = scratch("scene_errors");
    write(&d, "bar.swc", BAR);
    let out = d.join("x.png");
    let run = |name: &str, text: &str| {
        let p = write(&d, name, text);
        fails(&["render", p.to_str().unwrap(), "-o", out.to_str().unwrap()])
    };
    let e = run("unknown.toml", "data = \"bar.swc\"\n\n[camera]\nfov = 30\n");
    assert!(e.contains("unknown.toml:4:1: key `camera.fov`"), "{e}");
    assert!(e.contains("unknown field `fov`"), "{e}");
    let e = run("bad.toml", "[[data]]\nfile = \"bar.swc\"\nopacity = 1.5\n");
    assert!(e.contains("bad.toml:3:11: key `data[1].opacity`"), "{e}");
    assert!(e.contains("[0, 1]"), "{e}");
    let e = run(
        "badenum.toml",
        "data = \"bar.swc\"\n[render]\nrenderer = \"raytrace\"\n",
    );
    assert!(
        e.contains("badenum.toml:3:12: key `render.renderer`"),
        "{e}"
    );
    let e = run(
        "missing.toml",
        "[[data]]\nfile = \"bar.swc\"\n[[data]]\nfile = \"nowhere.swc\"\n",
    );
    assert!(e.contains("missing.toml:4:8: key `data[2].file`"), "{e}");
    assert!(e.contains("nowhere.swc"), "{e}");
    let e = run("syntax.toml", "data = \"bar.swc\"\n[render\n");
    assert!(e.contains("syntax.toml:2:"), "{e}");
}

#[test]
fn orbit_360_is_orbit_0_and_near_sees_more() {
    let d = scratch("scene_presets");
    let png = |name: &str, extra: &[&str]| {
        let p = d.join(name);
        let mut a = vec![
            "render",
            "demo",
            "--size",
            "64x48",
            "-o",
            p.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        ok(&a);
        std::fs::read(p).unwrap()
    };
    let a = png("o0.png", &["--orbit", "0"]);
    assert_eq!(a, png("o360.png", &["--orbit", "360"]));
    assert_eq!(a, png("plain.png", &[]));
    assert_ne!(a, png("o90.png", &["--orbit", "90"]));
    assert_ne!(a, png("e20.png", &["--elevation", "20"]));
    let neuron = data("swc/neurom_Neuron.swc");
    let (_, far) = depth(&d, &[&neuron, "--size", "64x48"]);
    let (_, near) = depth(&d, &[&neuron, "--size", "64x48", "--camera-preset", "near"]);
    assert!(
        hits(&near) > hits(&far),
        "{} vs {}",
        hits(&near),
        hits(&far)
    );
    // Presets are scene-file keys too, and --print-camera prints flags that reproduce the view.
    let s = write(
        &d,
        "near.toml",
        &format!("data = {neuron:?}\n[camera]\npreset = \"near\"\norbit = 40\n"),
    );
    let printed = ok(&[
        "render",
        s.to_str().unwrap(),
        "--size",
        "64x48",
        "--print-camera",
        "-o",
        d.join("p.png").to_str().unwrap(),
    ]);
    assert!(printed.starts_with("--camera-pos "), "{printed}");
    let (_, via_file) = depth(&d, &[s.to_str().unwrap(), "--size", "64x48"]);
    let mut args: Vec<&str> = vec![&neuron, "--size", "64x48"];
    args.extend(printed.split_whitespace());
    let (_, via_flags) = depth(&d, &args);
    assert_eq!(hits(&via_file), hits(&via_flags));
}

#[test]
fn example_scenes_render() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let d = scratch("scene_examples");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let (shape, z) = depth(&d, &[p.to_str().unwrap(), "--size", "64x48", "--spp", "1"]);
        assert_eq!(shape, [48, 64]);
        assert!(hits(&z) > 20, "{}: {} pixels hit", p.display(), hits(&z));
        n += 1;
    }
    assert!(n >= 4, "{n} example scenes");
    // bench takes a scene file too.
    let out = ok(&[
        "bench",
        root.join("demo.toml").to_str().unwrap(),
        "--frames",
        "1",
        "--size",
        "32x24",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["renderer"], "scivis");
    assert_eq!(v["width"], 32);
}

/// Each `[[data]]` entry's material shades that file's points (issue 4): an emissive bar above a
/// diffuse one. Per pixel, the albedo AOV is the file's colour, the emissive pixels are exactly
/// emission × colour and the diffuse ones only what the key light gives; no warning is drawn.
/// A typed `--material` replaces every file's.
#[test]
fn each_file_has_its_own_material() {
    let d = scratch("scene_materials");
    write(&d, "bar.swc", BAR);
    let s = write(
        &d,
        "two.toml",
        "[[data]]\nfile = \"bar.swc\"\ntranslate = [0, 3, 0]\n\
         material = { type = \"emissive\", emission = 3, color = [1, 0.3, 0.1] }\n\
         [[data]]\nfile = \"bar.swc\"\ntranslate = [0, -3, 0]\ncolor = [0.5, 0.5, 0.5]\n\
         material = \"diffuse\"\n\
         [camera]\npos = [0, 0, 40]\ntarget = [0, 0, 0]\n\
         [render]\nsize = [64, 48]\nrenderer = \"pathtracer\"\nspp = 1\nlights = [\"dir:0,0,-1:3\"]\n",
    );
    let npy = |n: &str| d.join(n).to_str().unwrap().to_owned();
    let run = |extra: &[&str]| {
        let mut a = vec!["render", s.to_str().unwrap(), "-o"];
        let (png, hdr, alb, dep) = (npy("o.png"), npy("h.npy"), npy("a.npy"), npy("d.npy"));
        a.extend_from_slice(&[&png, "--hdr", &hdr, "--albedo", &alb, "--depth", &dep]);
        a.extend_from_slice(extra);
        let out = gtubes(&a);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{err}");
        assert!(!err.contains("warning"), "{err}");
        let read = |p: &str| gtubes_formats::read_npy_f32(Path::new(p)).unwrap().1;
        (read(&hdr), read(&alb), read(&dep))
    };
    let (rgb, alb, dep) = run(&[]);
    let (mut glow, mut lit, mut lit_sum) = (0, 0, 0.0f64);
    for i in (0..dep.len()).filter(|&i| dep[i].is_finite()) {
        let (c, a) = (&rgb[3 * i..3 * i + 3], &alb[3 * i..3 * i + 3]);
        if i / 64 < 24 {
            assert!(
                (a[0] - 1.0).abs() < 0.01 && (a[1] - 0.3).abs() < 0.01,
                "{a:?}"
            );
            assert_eq!(
                c,
                a.iter().map(|v| v * 3.0).collect::<Vec<_>>(),
                "pixel {i}"
            );
            glow += 1;
        } else {
            assert!(a.iter().all(|v| (v - 0.5).abs() < 0.01), "{a:?}");
            lit_sum += c[1] as f64;
            lit += 1;
        }
    }
    assert!(glow > 40 && lit > 40, "{glow} glowing, {lit} lit pixels");
    // 0.5 / π × 3 cos θ from the key light (≤ 0.48), plus a little glow from above; as
    // emissive (the first file's material) it would be 3 × 0.5.
    let lit_mean = lit_sum / lit as f64;
    assert!(lit_mean > 0.1 && lit_mean < 0.6, "{lit_mean}");
    let (rgb, _, dep) = run(&["--material", "diffuse"]);
    let top = (0..24 * 64).filter(|&i| dep[i].is_finite());
    assert!(top.into_iter().all(|i| rgb[3 * i] < 1.5));
}

/// Emission strength from an attribute: over the attribute's range an emissive tube radiates
/// nothing below MIN and its full colour x strength above MAX; other materials refuse it.
#[test]
fn emission_strength_from_an_attribute() {
    let dir = scratch("emission_by");
    let input = data("vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk");
    let hdr = |name: &str, extra: &[&str]| {
        let out = dir
            .join(format!("{name}.npy"))
            .to_string_lossy()
            .into_owned();
        let png = dir
            .join(format!("{name}.png"))
            .to_string_lossy()
            .into_owned();
        let mut args = vec![
            "render",
            &input,
            "-o",
            &png,
            "--hdr",
            &out,
            "--size",
            "64x48",
            "--radius",
            "0.3",
            "--renderer",
            "pathtracer",
            "--material",
            "emissive",
            "--emission",
            "2",
            "--spp",
            "1",
            "--light",
            "ambient:0",
        ];
        args.extend_from_slice(extra);
        ok(&args);
        gtubes_formats::read_npy_f32(Path::new(&out)).unwrap().1
    };
    let plain = hdr("plain", &[]);
    let full = hdr(
        "full",
        &["--emission-by", "fa", "--emission-range", "-1e9,-1e8"],
    );
    let none = hdr(
        "none",
        &["--emission-by", "fa", "--emission-range", "1e8,1e9"],
    );
    let some = hdr("some", &["--emission-by", "fa"]);
    assert!(plain.iter().any(|&v| v > 0.5), "emissive tubes are seen");
    // Full strength (the per-point colour goes through the 8-bit sRGB store: within 1%).
    let worst = plain
        .iter()
        .zip(&full)
        .map(|(a, b)| (a - b).abs() / a.max(0.01))
        .fold(0.0f32, f32::max);
    assert!(
        worst < 0.01,
        "every value above MAX is full strength: off by {worst}"
    );
    assert!(
        none.iter().all(|&v| v == 0.0),
        "every value below MIN: dark"
    );
    // Over the data range: in between, and not uniform.
    let (s, p): (f32, f32) = (some.iter().sum(), plain.iter().sum());
    assert!(s > 0.01 * p && s < 0.99 * p, "{s} vs {p}");
    let err = fails(&[
        "render",
        &input,
        "-o",
        "/tmp/x.png",
        "--radius",
        "0.3",
        "--emission-by",
        "fa",
    ]);
    assert!(
        err.contains("--emission-by needs --material emissive"),
        "{err}"
    );
    let err = fails(&[
        "render",
        &input,
        "-o",
        "/tmp/x.png",
        "--radius",
        "0.3",
        "--renderer",
        "pathtracer",
        "--material",
        "emissive",
        "--emission-by",
        "nosuch",
    ]);
    assert!(
        err.contains("no attribute `nosuch`") && err.contains("fa"),
        "{err}"
    );
}
