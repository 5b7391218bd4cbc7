//! Tubes in context through the command line: `--mesh`, `--clip`, the scene file's `[[mesh]]`
//! and `[[clip]]`, against a stored reference image and analytic depths.

use crate::util::{against_reference, data, fails, ok, read_png, scratch, shared_data};

/// A cylinder of radius 1 along x from 0 to 10.
fn cylinder(d: &std::path::Path) -> String {
    let swc = d.join("two.swc");
    std::fs::write(&swc, "1 1 0 0 0 1 -1\n2 3 10 0 0 1 1\n").unwrap();
    swc.to_string_lossy().into_owned()
}

fn depth_at_centre(args: &[&str], d: &std::path::Path, name: &str) -> f32 {
    let npy = d.join(format!("{name}.npy"));
    let png = d.join(format!("{name}.png"));
    let mut all = args.to_vec();
    all.extend([
        "-o",
        png.to_str().unwrap(),
        "--depth",
        npy.to_str().unwrap(),
        "--size",
        "33x33",
        "--camera-pos",
        "6,0,100",
        "--camera-target",
        "6,0,0",
        "--camera-up",
        "0,1,0",
        "--fovy",
        "2",
    ]);
    ok(&all);
    let (shape, depth) = gtubes_formats::read_npy_f32(&npy).unwrap();
    assert_eq!(shape, [33, 33]);
    depth[16 * 33 + 16]
}

/// Through the CLI: a capped cut of the cylinder by z = 0 is at depth 100 at the centre; open,
/// the far inner wall at z = -1 shows (depth 101); a clip on the meshes only leaves the tubes.
#[test]
fn clip_flags_cut_capped_and_open() {
    let d = scratch("context_clip");
    let swc = cylinder(&d);
    let plain = depth_at_centre(&["render", &swc], &d, "plain");
    assert!((plain - 99.0).abs() < 1e-3, "{plain}");
    let capped = depth_at_centre(
        &["render", &swc, "--clip", "plane:0,0,0:0,0,1:cap"],
        &d,
        "cap",
    );
    assert!((capped - 100.0).abs() < 1e-3, "{capped}");
    let open = depth_at_centre(&["render", &swc, "--clip", "plane:0,0,0:0,0,1"], &d, "open");
    assert!((open - 101.0).abs() < 1e-3, "{open}");
    let other = depth_at_centre(
        &["render", &swc, "--clip", "plane:0,0,0:0,0,1:cap:on=meshes"],
        &d,
        "other",
    );
    assert_eq!(other, plain);
    // A box that keeps only |z| <= 3 around x in [5, 7]: the ray enters it at z = 3, outside
    // the tube, so no cap: the tube's top at z = 1 shows (depth 99).
    let boxed = depth_at_centre(
        &["render", &swc, "--clip", "box:5,-3,-3:7,3,3:invert:cap"],
        &d,
        "box",
    );
    assert!((boxed - 99.0).abs() < 1e-3, "{boxed}");
}

/// An opaque mesh quad in front (an OBJ written here) hides the tube at the centre: depth is
/// the quad's; a fully transparent one leaves the image as it was.
#[test]
fn mesh_flag_in_front_and_transparent() {
    let d = scratch("context_mesh");
    let swc = cylinder(&d);
    let obj = d.join("quad.obj");
    std::fs::write(
        &obj,
        "v 4 -2 50\nv 8 -2 50\nv 8 2 50\nv 4 2 50\nf 1 2 3 4\n",
    )
    .unwrap();
    let o = obj.to_str().unwrap();
    let front = depth_at_centre(&["render", &swc, "--mesh", o], &d, "front");
    assert!((front - 50.0).abs() < 1e-3, "{front}");
    let clear = format!("{o}:opacity=0,color=#ff0000");
    let a = d.join("clear.png");
    let b = d.join("none.png");
    // The default AO distance is a tenth of the scene's diagonal, meshes included: fix it.
    let common = [
        "--size",
        "40x30",
        "--renderer",
        "scivis",
        "--spp",
        "2",
        "--opacity",
        "0.6",
        "--ao-distance",
        "3",
    ];
    // The camera fit includes the quad: fix the view so both runs see the same.
    let cam = [
        "--camera-pos",
        "6,0,100",
        "--camera-target",
        "6,0,0",
        "--fovy",
        "10",
    ];
    let mut args = vec!["render", &swc, "-o", a.to_str().unwrap(), "--mesh", &clear];
    args.extend(common);
    args.extend(cam);
    ok(&args);
    let mut args = vec!["render", &swc, "-o", b.to_str().unwrap()];
    args.extend(common);
    args.extend(cam);
    ok(&args);
    let (pa, pb) = (read_png(&a).2, read_png(&b).2);
    assert!(pa.iter().any(|&v| v > 50), "the tube shows");
    assert!(pa == pb, "a fully transparent mesh changed the image");
}

#[test]
fn bad_mesh_files_and_specs_give_named_errors() {
    let d = scratch("context_errors");
    let bad = d.join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap();
    let out = d.join("x.png");
    let o = out.to_str().unwrap();
    let e = fails(&["render", "demo", "-o", o, "--mesh", bad.to_str().unwrap()]);
    assert!(
        e.contains("bad.obj:3: face: vertex index 3 does not name one of the 2 vertices"),
        "{e}"
    );
    let gii = data("mesh/nibabel_base64bin.gii");
    let e = fails(&["render", "demo", "-o", o, "--mesh", &gii]);
    assert!(
        e.contains(
            "nibabel_base64bin.gii: triangle 0 uses vertex 6402, but the file has 10 vertices"
        ),
        "{e}"
    );
    let e = fails(&["render", "demo", "-o", o, "--mesh", "nothere.stl"]);
    assert!(e.contains("nothere.stl"), "{e}");
    let e = fails(&["render", "demo", "-o", o, "--clip", "plane:0,0,0:0,0,0"]);
    assert!(e.contains("non-zero normal"), "{e}");
    let e = fails(&[
        "render",
        "demo",
        "-o",
        o,
        "--clip",
        "plane:0,0,0:0,0,1:on=mesh3",
    ]);
    assert!(e.contains("names mesh 3, but there are 0"), "{e}");
    assert!(!out.exists(), "no half-written output");
}

/// The scene file's `[[mesh]]` and `[[clip]]` tables draw what the flags draw.
#[test]
fn scene_file_tables_match_the_flags() {
    let d = scratch("context_scene");
    let swc = cylinder(&d);
    let obj = d.join("quad.obj");
    std::fs::write(
        &obj,
        "v 4 -2 -5\nv 8 -2 -5\nv 8 2 -5\nv 4 2 -5\nf 1 2 3 4\n",
    )
    .unwrap();
    let toml = d.join("s.toml");
    std::fs::write(
        &toml,
        "data = \"two.swc\"\n[[mesh]]\nfile = \"quad.obj\"\ncolor = [0.2, 0.8, 0.2]\nopacity = 0.5\n\n[[clip]]\nshape = \"plane:0,0,0:0,0,1\"\ncap = true\non = \"tubes\"\n",
    )
    .unwrap();
    let (a, b) = (d.join("a.png"), d.join("b.png"));
    ok(&[
        "render",
        toml.to_str().unwrap(),
        "-o",
        a.to_str().unwrap(),
        "--size",
        "40x30",
    ]);
    ok(&[
        "render",
        &swc,
        "-o",
        b.to_str().unwrap(),
        "--size",
        "40x30",
        "--mesh",
        &format!("{}:color=#7ce77c,opacity=0.5", obj.display()),
        "--clip",
        "plane:0,0,0:0,0,1:cap:on=tubes",
    ]);
    let (pa, pb) = (read_png(&a).2, read_png(&b).2);
    // #7ce77c is 0.2, 0.8, 0.2 in linear light to within 8-bit rounding.
    let off = pa
        .iter()
        .zip(&pb)
        .filter(|(x, y)| x.abs_diff(**y) > 2)
        .count();
    assert_eq!(off, 0);
    assert!(pa.iter().any(|&v| v > 50), "something shows");
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        "data = \"two.swc\"\n[[clip]]\nshape = \"plane:0,0,0:0,0,1\"\non = \"mesh0\"\n",
    )
    .unwrap();
    let e = fails(&["render", bad.to_str().unwrap(), "-o", a.to_str().unwrap()]);
    assert!(
        e.contains("names mesh0, but the file has 0 [[mesh]] tables"),
        "{e}"
    );
}

/// The hemibrain DA1 neuron inside the translucent lateral-horn neuropil (same 8 nm space),
/// against a stored reference (regenerate deliberately with the command below when the
/// renderer changes). Skipped without the shared data.
#[test]
fn neuron_in_neuropil_matches_reference_image() {
    let Some(shared) = shared_data() else {
        eprintln!("skipped: no shared data");
        return;
    };
    let swc = shared.join("swc/navis_hemibrain_DA1_lPN_1734350788.swc");
    let lh = shared.join("mesh/navis_lh.obj");
    let d = scratch("context_ref");
    let out = d.join("lh.png");
    let mesh = format!("{}:color=#8da0b8,opacity=0.3", lh.display());
    ok(&[
        "render",
        swc.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--mesh",
        &mesh,
        "--size",
        "96x72",
        "--color",
        "0.9,0.4,0.1",
    ]);
    let (got, differing) = against_reference(&out, "context_lh_96x72", (96, 72));
    assert!(
        differing <= got.len() / 500,
        "{differing} channel values differ by more than 2"
    );
    // Not a blank or mesh-only image: the orange neuron and the blue-grey mesh both show.
    let px: Vec<&[u8]> = got.chunks(3).collect();
    assert!(px.iter().filter(|p| p[0] > p[2] + 40).count() > 30);
    assert!(px.iter().filter(|p| p[2] > p[0] + 10).count() > 300);
}

/// The fitted camera frames the meshes too: a quad far beside the tube shows in the albedo AOV
/// with its colour, and so does the tube.
#[test]
fn the_camera_fit_includes_meshes() {
    let d = scratch("context_fit");
    let swc = cylinder(&d);
    let obj = d.join("far.obj");
    std::fs::write(
        &obj,
        "v 40 -2 0\nv 44 -2 0\nv 44 2 0\nv 40 2 0\nf 1 2 3 4\n",
    )
    .unwrap();
    let (png, alb) = (d.join("fit.png"), d.join("albedo.npy"));
    ok(&[
        "render",
        &swc,
        "-o",
        png.to_str().unwrap(),
        "--albedo",
        alb.to_str().unwrap(),
        "--size",
        "64x32",
        "--mesh",
        &format!("{}:color=#ff0000", obj.display()),
    ]);
    let (_, a) = gtubes_formats::read_npy_f32(&alb).unwrap();
    let px: Vec<&[f32]> = a.chunks(3).collect();
    let red = px.iter().filter(|p| p[0] > 0.99 && p[1] < 0.01).count();
    let tube = px.iter().filter(|p| (p[1] - 0.8).abs() < 0.01).count();
    assert!(red > 10 && tube > 10, "{red} {tube}");
}
