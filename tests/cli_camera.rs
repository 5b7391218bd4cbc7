//! The front door's camera: the tight fit, the peers' preset, named RAS+ views, the printed
//! camera's target, and `--min-pixel-width` on a real thin axon.

use crate::util::*;

/// Which pixels show a tube (any channel above the black background).
fn covered(path: &std::path::Path) -> (usize, usize, Vec<bool>) {
    let (w, h, rgb) = read_png(path);
    let c = rgb.chunks(3).map(|p| p.iter().any(|&v| v > 0)).collect();
    (w as usize, h as usize, c)
}

/// Columns and rows the covered pixels span.
fn extent(w: usize, h: usize, c: &[bool]) -> (usize, usize) {
    let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
    for (i, _) in c.iter().enumerate().filter(|(_, &v)| v) {
        let (x, y) = (i % w, i / w);
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    (x1 + 1 - x0, y1 + 1 - y0)
}

/// 8-connected components of the covered pixels.
fn components(w: usize, h: usize, c: &[bool]) -> usize {
    let mut seen = vec![false; c.len()];
    let mut n = 0;
    for start in 0..c.len() {
        if !c[start] || seen[start] {
            continue;
        }
        n += 1;
        seen[start] = true;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (dx, dy) in (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))) {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if c[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    n
}

/// The default fit fills the frame (data within the 5% margin, touching it on one axis); the
/// `peers` preset keeps the bounding-sphere fit, with the data in the middle of the image.
#[test]
fn default_fit_fills_the_frame_and_peers_is_the_old_fit() {
    let d = scratch("camera_fit");
    let (tight, peers) = (d.join("tight.png"), d.join("peers.png"));
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut a = vec![
            "render",
            "demo",
            "-o",
            out.to_str().unwrap(),
            "--size",
            "160x120",
        ];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--renderer", "raycast"]);
        ok(&a);
    };
    run(&tight, &[]);
    run(&peers, &["--camera-preset", "peers"]);
    let (w, h, c) = covered(&tight);
    let (ew, eh) = extent(w, h, &c);
    let (fw, fh) = (ew as f64 / w as f64, eh as f64 / h as f64);
    assert!(fw <= 0.91 && fh <= 0.91, "inside the margin: {fw} {fh}");
    assert!(fw.max(fh) > 0.85, "touching it: {fw} {fh}");
    let (w, h, c) = covered(&peers);
    let (pw, ph) = extent(w, h, &c);
    assert!(pw < ew && ph < eh, "peers {pw}x{ph} vs tight {ew}x{eh}");
    // bench keeps the peers' camera by default (the peer programs compare with it).
    let printed = |args: &[&str]| {
        let o = gtubes(args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s =
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        s.lines()
            .find(|l| l.starts_with("--camera-pos"))
            .unwrap()
            .to_string()
    };
    let bench = printed(&[
        "bench",
        "demo",
        "--size",
        "32x24",
        "--frames",
        "1",
        "--print-camera",
    ]);
    let render_peers = printed(&[
        "render",
        "demo",
        "-o",
        d.join("p.png").to_str().unwrap(),
        "--size",
        "32x24",
        "--camera-preset",
        "peers",
        "--print-camera",
    ]);
    assert_eq!(bench, render_peers);
}

/// `--print-camera` names the orbit centre as target: rendering the printed camera with an
/// orbit turns about the data (the image stays centred), instead of spinning in place.
#[test]
fn printed_target_is_the_orbit_centre() {
    let d = scratch("camera_print");
    let out = d.join("a.png");
    let line = ok(&[
        "render",
        "demo",
        "-o",
        out.to_str().unwrap(),
        "--size",
        "64x48",
        "--print-camera",
    ]);
    let v: Vec<&str> = line.split_whitespace().collect();
    let get = |flag: &str| -> [f64; 3] {
        let i = v.iter().position(|&s| s == flag).unwrap();
        let p: Vec<f64> = v[i + 1].split(',').map(|x| x.parse().unwrap()).collect();
        [p[0], p[1], p[2]]
    };
    let (eye, target) = (get("--camera-pos"), get("--camera-target"));
    let dist = (0..3)
        .map(|k| (eye[k] - target[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        dist > 100.0,
        "the target is the data's centre, not eye + 1: {dist}"
    );
    // Reproduces the image exactly, and orbits about the data.
    let again = d.join("b.png");
    let mut args = vec![
        "render",
        "demo",
        "-o",
        again.to_str().unwrap(),
        "--size",
        "64x48",
    ];
    args.extend(v.iter().copied());
    ok(&args);
    assert_eq!(read_png(&out).2, read_png(&again).2);
    let turned = d.join("c.png");
    args[3] = turned.to_str().unwrap();
    args.extend(["--orbit", "90"]);
    ok(&args);
    let (w, h, c) = covered(&turned);
    assert!(
        c.iter().filter(|&&v| v).count() > 50,
        "the data is still in view"
    );
    let (cx, _) = c
        .iter()
        .enumerate()
        .filter(|(_, &v)| v)
        .fold((0.0, 0.0), |(sx, n), (i, _)| (sx + (i % w) as f64, n + 1.0));
    let n = c.iter().filter(|&&v| v).count() as f64;
    assert!(
        (cx / n - w as f64 / 2.0).abs() < w as f64 / 4.0,
        "centred: {} of {w}x{h}",
        cx / n
    );
}

/// Named views of the RAS+ frame bring their up vector: a sagittal view of a tall structure
/// stands upright without `--camera-up 0,0,1`.
#[test]
fn sagittal_view_stands_upright() {
    let d = scratch("camera_views");
    let swc = d.join("tall.swc");
    // A vertical tube (along z, superior) with a short branch towards anterior (+y).
    std::fs::write(&swc, "1 1 0 0 0 2 -1\n2 3 0 0 100 2 1\n3 3 0 30 0 2 1\n").unwrap();
    let out = d.join("sag.png");
    let line = ok(&[
        "render",
        swc.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--size",
        "60x80",
        "--view",
        "sagittal",
        "--print-camera",
    ]);
    assert!(
        line.contains("--camera-up 0,0,1") || line.contains("--camera-up -0,0,1"),
        "{line}"
    );
    let (w, h, c) = covered(&out);
    let (ew, eh) = extent(w, h, &c);
    assert!(eh > 2 * ew, "upright: {ew}x{eh}");
    // From the left, anterior (the branch) is on the image's left, so the trunk is right of
    // the centre high up where only the trunk is; from the right, left of it.
    let trunk_x = |c: &[bool]| {
        let row = h / 4 * w;
        let xs: Vec<usize> = (0..w).filter(|&x| c[row + x]).collect();
        assert!(!xs.is_empty());
        xs.iter().sum::<usize>() as f64 / xs.len() as f64
    };
    let right = d.join("right.png");
    ok(&[
        "render",
        swc.to_str().unwrap(),
        "-o",
        right.to_str().unwrap(),
        "--size",
        "60x80",
        "--view",
        "right",
    ]);
    let (xl, xr) = (trunk_x(&c), trunk_x(&covered(&right).2));
    assert!(
        xl > w as f64 / 2.0 && xr < w as f64 / 2.0,
        "trunk at {xl} (left) {xr} (right)"
    );
    let e = fails(&[
        "render",
        "demo",
        "-o",
        out.to_str().unwrap(),
        "--view",
        "sideways",
    ]);
    assert!(e.contains("--view") && e.contains("sagittal"), "{e}");
}

/// A MouseLight axon (radius 0.5-1 µm over about 7 mm) aliases into scattered dots with the
/// default ray caster; `--min-pixel-width 1` makes its covered pixels one connected component.
/// The file ships in a GPL-packaged collection under MouseLight's terms of use, so it is read
/// from the shared data folder (not copied here) and the test is skipped without it.
#[test]
fn min_pixel_width_joins_a_thin_axon() {
    let Some(dir) = shared_data() else {
        eprintln!("SKIPPED: no shared data folder");
        return;
    };
    let axon = dir.join("swc/snudda_InputAxons_Cortex_AA0059.swc");
    let d = scratch("camera_thin");
    let (thin, wide) = (d.join("thin.png"), d.join("wide.png"));
    let a = axon.to_str().unwrap();
    ok(&[
        "render",
        a,
        "-o",
        thin.to_str().unwrap(),
        "--size",
        "256x192",
    ]);
    ok(&[
        "render",
        a,
        "-o",
        wide.to_str().unwrap(),
        "--size",
        "256x192",
        "--min-pixel-width",
        "1",
    ]);
    let (w, h, c) = covered(&thin);
    let dots = components(w, h, &c);
    assert!(
        dots > 50,
        "without it the axon falls apart: {dots} components"
    );
    let (w, h, c) = covered(&wide);
    assert_eq!(components(w, h, &c), 1);
    let e = fails(&[
        "render",
        a,
        "-o",
        wide.to_str().unwrap(),
        "--min-pixel-width",
        "-1",
    ]);
    assert!(e.contains("--min-pixel-width"), "{e}");
}
