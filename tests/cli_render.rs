use crate::util::*;

#[test]
fn renders_the_demo_with_depth() {
    let d = scratch("render_demo");
    let png = d.join("demo.png");
    let npy = d.join("depth.npy");
    ok(&[
        "render",
        "demo",
        "-o",
        png.to_str().unwrap(),
        "--renderer",
        "raycast", // eye light: every hit is lit (the demo's default is scivis)
        "--size",
        "160x120",
        "--depth",
        npy.to_str().unwrap(),
        // The centre ray only: with anti-aliasing a pixel beside a silhouette is lit while
        // its centre ray (the depth) misses.
        "--spp",
        "1",
    ]);
    let (w, h, px) = read_png(&png);
    assert_eq!((w, h), (160, 120));
    assert!(px.iter().any(|&v| v > 50), "the demo shows something");
    let (shape, depth) = gtubes_formats::read_npy_f32(&npy).unwrap();
    assert_eq!(shape, vec![120, 160]);
    let hits = depth.iter().filter(|d| d.is_finite()).count();
    assert!(hits > 100 && hits < 160 * 120, "{hits} hit pixels");
    // background pixels are exactly black and have infinite depth, hit pixels are lit
    for (i, d) in depth.iter().enumerate() {
        let lit = px[3 * i..3 * i + 3].iter().any(|&v| v > 0);
        assert_eq!(lit, d.is_finite(), "pixel {i}");
    }
}

#[test]
fn image_is_identical_for_any_thread_count() {
    let d = scratch("render_threads");
    let (a, b) = (d.join("a.png"), d.join("b.png"));
    ok(&[
        "render",
        "demo",
        "-o",
        a.to_str().unwrap(),
        "--size",
        "96x64",
        "--threads",
        "1",
    ]);
    ok(&[
        "render",
        "demo",
        "-o",
        b.to_str().unwrap(),
        "--size",
        "96x64",
        "--threads",
        "3",
    ]);
    assert_eq!(read_png(&a).2, read_png(&b).2);
}

/// The demo against a stored reference image, within a tolerance (it guards the camera
/// convention, shading and geometry together; regenerate deliberately with
/// `gtubes render demo -o tests/data/ref/demo_128x96.png --size 128x96` when they change).
/// Renewed for issue 12: `render demo` now defaults to scivis (ambient occlusion, key light,
/// 16 samples) and the fitted view fills the frame.
#[test]
fn demo_matches_reference_image() {
    let d = scratch("render_ref");
    let out = d.join("demo.png");
    ok(&[
        "render",
        "demo",
        "-o",
        out.to_str().unwrap(),
        "--size",
        "128x96",
    ]);
    let (got, differing) = against_reference(&out, "demo_128x96", (128, 96));
    assert!(
        differing <= got.len() / 500,
        "{differing} channel values differ by more than 2"
    );
}

#[test]
fn explicit_camera_looks_where_told() {
    let d = scratch("render_camera");
    let (npy, png, swc) = (d.join("depth.npy"), d.join("y.png"), d.join("two.swc"));
    // A sphere of radius 2 at the origin and a cylinder of radius 1 along +x to (10, 0, 0).
    std::fs::write(&swc, "1 1 0 0 0 2 -1\n2 3 10 0 0 1 1\n").unwrap();
    ok(&[
        "render",
        swc.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--size",
        "33x33",
        "--camera-pos",
        "0,0,100",
        "--camera-target",
        "0,0,0",
        "--camera-up",
        "0,1,0",
        "--fovy",
        "10",
        "--depth",
        npy.to_str().unwrap(),
    ]);
    let (_, depth) = gtubes_formats::read_npy_f32(&npy).unwrap();
    let centre = depth[16 * 33 + 16];
    assert!((centre - 98.0).abs() < 1e-4, "centre depth {centre}");
    // x grows to the right in the image (r = f x up = +x): the cylinder is on the right only
    assert!(depth[16 * 33 + 31].is_finite() && !depth[16 * 33 + 1].is_finite());
    // and y = 0 is the top row: nothing above or below the cylinder's row far from the sphere
    assert!(!depth[31].is_finite() && !depth[32 * 33 + 31].is_finite());
}

#[test]
fn renders_real_swc() {
    let d = scratch("render_swc");
    let png = d.join("n.png");
    ok(&[
        "render",
        &data("swc/neurom_Neuron.swc"),
        "-o",
        png.to_str().unwrap(),
        "--size",
        "64x64",
    ]);
    assert!(read_png(&png).2.iter().any(|&v| v > 0));
}

/// `--layout compact` renders the demo in the compact layout: the depth of every pixel within
/// the snap of the f32 render's (hit pixels the same but for silhouettes), and a prebuilt
/// (f32) scene is refused with it.
#[test]
fn compact_layout_renders_within_the_snap() {
    let d = scratch("render_compact");
    let mut depths = Vec::new();
    for layout in ["f32", "compact"] {
        let png = d.join(format!("{layout}.png"));
        let npy = d.join(format!("{layout}.npy"));
        ok(&[
            "render",
            "demo",
            "-o",
            png.to_str().unwrap(),
            "--renderer",
            "raycast",
            "--size",
            "120x90",
            "--spp",
            "1",
            "--layout",
            layout,
            "--depth",
            npy.to_str().unwrap(),
        ]);
        depths.push(gtubes_formats::read_npy_f32(&npy).unwrap().1);
    }
    let (a, b) = (&depths[0], &depths[1]);
    let hits = a.iter().filter(|v| v.is_finite()).count();
    let differ = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() != y.is_finite())
        .count();
    assert!(
        hits > 200 && differ * 100 <= hits,
        "{differ} of {hits} hit pixels differ"
    );
    for (x, y) in a.iter().zip(b) {
        if x.is_finite() && y.is_finite() {
            assert!((x - y).abs() <= 1e-3 * x.abs(), "depth {x} vs {y}");
        }
    }
    let info = ok(&["info", "demo", "--bvh", "--layout", "compact"]);
    assert!(
        info.contains("layout         compact: points snapped"),
        "{info}"
    );
    let err = fails(&["info", "demo", "--layout", "compact"]);
    assert!(err.contains("--layout needs --bvh"), "{err}");
}
