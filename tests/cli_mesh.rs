//! `gtubes tessellate` and `gtubes bench --tessellate`, as a user runs them.

use crate::util::*;

/// (vertices, faces) from a PLY header.
fn ply_counts(path: &std::path::Path) -> (u64, u64) {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("a PLY header");
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let count = |name: &str| {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {name} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (v, f) = (count("vertex"), count("face"));
    // 27 B per vertex (6 floats, 3 bytes), 13 B per triangle.
    assert_eq!(bytes.len() as u64, (end + 11) as u64 + 27 * v + 13 * f);
    (v, f)
}

#[test]
fn tessellate_writes_the_papers_counts() {
    let d = scratch("tessellate");
    let y = data("peers/y_branch.txt"); // 8 points, 7 links
    let out = d.join("y.ply");
    ok(&["tessellate", &y, "-o", out.to_str().unwrap()]);
    assert_eq!(ply_counts(&out).1, 8 * 960 + 7 * 124);
    ok(&[
        "tessellate",
        &y,
        "-o",
        out.to_str().unwrap(),
        "--quality",
        "vtk12",
    ]);
    assert_eq!(ply_counts(&out), (7 * 24, 7 * 24));
    ok(&[
        "tessellate",
        &y,
        "-o",
        out.to_str().unwrap(),
        "--sides",
        "6",
        "--sphere-stacks",
        "3",
        "--no-caps",
    ]);
    assert_eq!(ply_counts(&out).1, 8 * (2 * 6 * 2) + 7 * 12);
    let obj = d.join("y.obj");
    ok(&[
        "tessellate",
        &y,
        "-o",
        obj.to_str().unwrap(),
        "--quality",
        "vtk12",
        "--caps",
    ]);
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), 7 * 44);
}

#[test]
fn tessellate_errors_name_the_file() {
    let d = scratch("tessellate_err");
    let stl = d.join("mesh.stl");
    let e = fails(&["tessellate", "demo", "-o", stl.to_str().unwrap()]);
    assert!(e.contains("mesh.stl") && e.contains(".ply"), "{e}");
    let e = fails(&["tessellate", "demo", "-o", "/no/such/folder/m.ply"]);
    assert!(e.contains("/no/such/folder/m.ply"), "{e}");
    let e = fails(&["tessellate", "/no/such/input.swc", "-o", "m.ply"]);
    assert!(e.contains("/no/such/input.swc"), "{e}");
    let e = fails(&["tessellate", "demo", "-o", "m.ply", "--sides", "2"]);
    assert!(e.contains("sides"), "{e}");
    let e = fails(&["bench", "demo", "--sides", "8"]);
    assert!(e.contains("--sides needs --tessellate"), "{e}");
}

#[test]
fn bench_mesh_reports_triangles_and_bytes() {
    let y = data("peers/y_branch.txt");
    let args = ["bench", &y, "--size", "48x32", "--frames", "1", "--json"];
    let tube: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
    let mut margs = args.to_vec();
    margs.extend(["--tessellate", "--quality", "vtk12", "--sphere-stacks", "4"]);
    let mesh: serde_json::Value = serde_json::from_str(&ok(&margs)).unwrap();
    assert_eq!(mesh["harness"], "gtubes-mesh");
    assert_eq!(mesh["triangles"], 8 * 48 + 7 * 24);
    assert_eq!(mesh["links"], tube["links"]);
    let bpl = mesh["bytes_per_link"].as_f64().unwrap();
    assert!(bpl > tube["bytes_per_link"].as_f64().unwrap(), "{bpl}");
    // Same camera: the inscribed mesh covers a few pixels fewer than the tubes, never more.
    let (th, mh) = (
        tube["hits"].as_u64().unwrap(),
        mesh["hits"].as_u64().unwrap(),
    );
    assert!(mh <= th && mh as f64 > 0.8 * th as f64, "{mh} vs {th}");
    for k in ["build_s", "tessellate_s", "frame_s", "cpu_s", "mrays_cpu"] {
        assert!(mesh[k].as_f64().is_some(), "{k}");
    }
}

/// A mesh file over the warning size (1 GB; lowered here with `GTUBES_WARN_BYTES` so the test
/// writes 25 MB, not a gigabyte) is announced before tessellating, with its estimated size and
/// counts, which match what is then written.
#[test]
fn tessellate_warns_about_big_files_before_writing() {
    let d = scratch("tessellate_big");
    let out = d.join("n.ply");
    let args = [
        "tessellate",
        &data("swc/neurom_Neuron.swc"),
        "-o",
        out.to_str().unwrap(),
    ]
    .map(String::from);
    let run = |limit: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_gtubes"))
            .args(&args)
            .env("GTUBES_WARN_BYTES", limit)
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8(o.stderr).unwrap()
    };
    let err = run("1000000");
    let warning = err
        .lines()
        .find(|l| l.starts_with("gtubes: warning:"))
        .unwrap_or_else(|| panic!("no warning: {err}"));
    let (v, f) = ply_counts(&out);
    assert!(
        warning.contains(&format!("{f} triangles, {v} vertices")),
        "{warning}"
    );
    let mb: f64 = warning
        .split("about ")
        .nth(1)
        .and_then(|r| r.split(" MB").next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{warning}"));
    let actual = std::fs::metadata(&out).unwrap().len() as f64 / 1e6;
    assert!(
        (mb - actual).abs() < 0.1,
        "estimate {mb} MB, wrote {actual} MB"
    );
    // Below the limit: no warning.
    assert!(!run("1000000000").contains("warning"));
}
