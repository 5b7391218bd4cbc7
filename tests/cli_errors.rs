use crate::util::*;

#[test]
fn missing_file_names_it() {
    let e = fails(&["info", "/no/such/file.swc"]);
    assert!(e.contains("/no/such/file.swc"), "{e}");
}

#[test]
fn bad_swc_names_file_and_line() {
    let d = scratch("bad_swc");
    let p = d.join("bad.swc");
    std::fs::write(&p, "# header\n1 1 0 0 0 1 -1\n2 3 1 0 0 nan 1\n").unwrap();
    let e = fails(&[
        "render",
        p.to_str().unwrap(),
        "-o",
        d.join("x.png").to_str().unwrap(),
    ]);
    assert!(e.contains("bad.swc") && e.contains(":3"), "{e}");
    std::fs::write(&p, "1 1 0 0 0 1 -1\n2 3 1 0 0 -2 1\n").unwrap();
    let e = fails(&["info", p.to_str().unwrap()]);
    assert!(e.contains("bad.swc:2") && e.contains("negative"), "{e}");
    std::fs::write(&p, "1 1 0 0 0 1 2\n2 3 1 0 0 1 1\n").unwrap();
    let e = fails(&["info", p.to_str().unwrap()]);
    assert!(e.contains("bad.swc") && e.contains("cycle"), "{e}");
}

#[test]
fn bad_options_are_refused() {
    let d = scratch("bad_opts");
    let png = d.join("x.png");
    let png = png.to_str().unwrap();
    assert!(fails(&["render", "demo", "-o", png, "--size", "0x10"]).contains("size"));
    assert!(fails(&["render", "demo", "-o", d.join("x.jpg").to_str().unwrap()]).contains(".png"));
    assert!(fails(&[
        "render",
        "demo",
        "-o",
        png,
        "--camera-pos",
        "0,0,0",
        "--camera-target",
        "0,0,0"
    ])
    .contains("camera"));
    assert!(fails(&[
        "render",
        "demo",
        "-o",
        png,
        "--camera-pos",
        "0,5,0",
        "--camera-target",
        "0,0,0"
    ])
    .contains("up"));
    assert!(fails(&["render", "demo", "-o", png, "--fovy", "0"]).contains("fovy"));
    assert!(fails(&["render", "demo", "-o", png, "--threads", "0"]).contains("threads"));
    assert!(fails(&["bench", "demo", "--frames", "0"]).contains("frames"));
}

#[test]
fn bench_prints_json() {
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "bench",
        "demo",
        "--size",
        "64x64",
        "--frames",
        "2",
        "--json",
        "--threads",
        "2",
    ]))
    .unwrap();
    for k in [
        "load_s",
        "build_s",
        "frame_s",
        "mrays_per_s",
        "bytes_per_link",
    ] {
        assert!(v[k].as_f64().unwrap() >= 0.0, "{k}");
    }
}

/// Issue 12: a negative number after a numeric flag is its value, so it gets the value's own
/// message, not clap's "to pass '-1' as a value, use '-- -1'".
#[test]
fn negative_numbers_reach_the_validation_message() {
    let d = scratch("negative");
    let png = d.join("x.png");
    let png = png.to_str().unwrap();
    for (flag, value, msg) in [
        ("--radius", "-1", "`-1` is not a positive number"),
        ("--radius-scale", "-2", "`-2` is not a positive number"),
        ("--opacity", "-0.5", "`-0.5` is not a number in [0, 1]"),
        ("--spp", "-3", "-3 is not in 1..=1000000"),
    ] {
        let e = fails(&["render", "demo", "-o", png, flag, value]);
        assert!(e.contains(msg) && e.contains(flag), "{flag} {value}: {e}");
        assert!(!e.contains("-- "), "{flag} {value}: {e}");
    }
    let e = fails(&["render", "demo", "-o", png, "--fovy", "-5"]);
    assert!(e.contains("--fovy -5 is outside (0, 180) degrees"), "{e}");
}

/// `gtubes view` takes the same flags as `render` through the same parser (the separate
/// `gtubes-view` binary with its own parser is gone): the same bad values, the same messages.
/// Every case fails before a window would open.
#[test]
fn view_rejects_bad_flags_as_render_does() {
    let d = scratch("view_flags");
    let png = d.join("x.png");
    let png = png.to_str().unwrap();
    for bad in [
        &["--radius", "-1"][..],
        &["--size", "0x10"],
        &["--opacity", "2"],
        &["--transparency", "sometimes"],
        &["--view", "1,2"],
        &["--colormap", "nope", "--color-by", "type"],
        &["--types", "wings"],
        &["--fovy", "0", "--camera-preset", "near"],
    ] {
        let mut render = vec!["render", "demo", "-o", png];
        render.extend_from_slice(bad);
        let mut view = vec!["view", "demo"];
        view.extend_from_slice(bad);
        // The message line; clap's usage line below it names the subcommand.
        let first = |e: String| e.lines().next().unwrap_or("").to_string();
        let (r, v) = (first(fails(&render)), first(fails(&view)));
        assert!(r.contains("error"), "{bad:?}: {r}");
        assert_eq!(r, v, "{bad:?}");
    }
}

/// Without a window system `gtubes view` says so in one line, with no panic and no path into
/// winit's sources.
#[test]
fn view_without_display_says_so() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gtubes"))
        .args(["view", "demo"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .expect("run gtubes");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(
        err,
        "gtubes: error: cannot open a window: no display (DISPLAY/WAYLAND_DISPLAY unset)\n"
    );
}
