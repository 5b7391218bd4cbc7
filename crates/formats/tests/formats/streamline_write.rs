//! The `.trk`, `.tck` and TRX writers against the readers: every real test file (streamlines
//! and SWC trees) is saved in each format and loaded back: the same polylines (points to
//! float tolerance for `.trk`, whose voxmm affine is inverted, bit for bit for `.tck` and TRX),
//! the attributes (TRX all, `.trk` those its header can name), the headers of `.trk`, `.tck`
//! and TRX inputs kept, and empty inputs refused by `load`. The nibabel cross-check is at the
//! end; it skips with a message where nibabel is not importable.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use gtubes_formats::{load, save, save_warnings, ErrorKind, Header, Loaded, Per};
use gtubes_tubes::NO_PARENT;

fn repo_root() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("../..")
}

fn out_dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(test);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn data(file: &str) -> PathBuf {
    repo_root().join("tests/data").join(file)
}

/// Every non-empty file of `tests/data/{swc,trk,tck,trx,vtk}` that loads.
fn real_files() -> Vec<(String, Loaded)> {
    let mut out = Vec::new();
    for sub in ["swc", "trk", "tck", "trx", "vtk"] {
        let mut paths: Vec<_> = std::fs::read_dir(data(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        paths.sort();
        for p in paths {
            if let Ok(l) = load(&p) {
                out.push((
                    format!("{sub}/{}", p.file_name().unwrap().to_string_lossy()),
                    l,
                ));
            }
        }
    }
    assert!(out.len() > 50, "only {} test files load", out.len());
    out
}

fn save_load(dir: &Path, file: &str, ext: &str, l: &Loaded) -> Loaded {
    let path = dir.join(format!("{}.{ext}", file.replace('/', "_")));
    save(&path, l).unwrap_or_else(|e| panic!("{file} -> .{ext}: {e}"));
    load(&path).unwrap_or_else(|e| panic!("{file} -> .{ext} -> load: {e}"))
}

fn is_chains(l: &Loaded) -> bool {
    l.tubes
        .parent()
        .iter()
        .enumerate()
        .all(|(i, &p)| p == NO_PARENT || p as usize + 1 == i)
}

fn close(a: [f32; 3], b: [f32; 3]) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() <= 2e-5 * a[k].abs().max(1.0))
}

/// The links of `l` as pairs of point coordinates (bits), unordered.
fn link_set(l: &Loaded) -> HashSet<([u32; 3], [u32; 3])> {
    let key = |i: usize| l.tubes.points()[i].center.to_array().map(f32::to_bits);
    l.tubes
        .parent()
        .iter()
        .enumerate()
        .filter(|(_, &p)| p != NO_PARENT)
        .map(|(i, &p)| {
            let (a, b) = (key(i), key(p as usize));
            if a < b {
                (a, b)
            } else {
                (b, a)
            }
        })
        .collect()
}

#[test]
fn every_file_round_trips_through_trk_tck_and_trx() {
    let dir = out_dir("streamline_round_trip");
    let mut checked = [0usize; 3];
    for (file, l) in real_files() {
        for (k, ext) in ["trk", "tck", "trx"].into_iter().enumerate() {
            let what = format!("{file} via .{ext}");
            let back = save_load(&dir, &file, ext, &l);
            assert!(back.radius_is_default && is_chains(&back), "{what}");
            if is_chains(&l) {
                // Streamlines map line for line.
                assert_eq!(back.lines, l.lines, "{what}: lines");
                assert_eq!(back.tubes.parent(), l.tubes.parent(), "{what}: parents");
                for (i, (a, b)) in l.tubes.points().iter().zip(back.tubes.points()).enumerate() {
                    let (a, b) = (a.center.to_array(), b.center.to_array());
                    if ext == "trk" {
                        assert!(close(a, b), "{what}: point {i}: {a:?} vs {b:?}");
                    } else {
                        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{what}: {i}");
                    }
                }
            } else if ext != "trk" {
                // Trees: unbranched sections whose links are exactly the tree's links.
                assert_eq!(link_set(&back), link_set(&l), "{what}: links");
                let lost = save_warnings(Path::new("x.tck"), &l);
                assert!(
                    l.lines.len() == back.lines.len()
                        || lost.iter().any(|w| w.contains("unbranched")),
                    "{what}: {lost:?}"
                );
            } else {
                assert_eq!(
                    back.tubes.stats().links,
                    l.tubes.stats().links,
                    "{what}: links"
                );
            }
            let mut kept: Vec<_> = match ext {
                "tck" => Vec::new(),
                _ => l.attributes.iter().collect(),
            };
            if ext == "trk" {
                // Scalars (per point) come before properties (per line) in a .trk.
                kept.sort_by_key(|a| a.per == Per::Line);
            }
            assert_eq!(back.attributes.len(), kept.len(), "{what}: attributes");
            for (a, b) in kept.iter().zip(&back.attributes) {
                assert_eq!(
                    (&a.name, a.per, a.components),
                    (&b.name, b.per, b.components),
                    "{what}"
                );
                if is_chains(&l) {
                    let (x, y): (Vec<u32>, Vec<u32>) = (
                        a.values.iter().map(|v| v.to_bits()).collect(),
                        b.values.iter().map(|v| v.to_bits()).collect(),
                    );
                    assert_eq!(x, y, "{what}: {}", a.name);
                }
            }
            checked[k] += 1;
        }
    }
    assert!(checked.iter().all(|&c| c > 50), "{checked:?}");
}

#[test]
fn trk_keeps_its_header_and_nibabel_coordinates() {
    let dir = out_dir("trk_header");
    for file in [
        "trk/nibabel_standard.LPS.trk",
        "trk/nibabel_complex_big_endian.trk",
        "trk/dipy_tracks300.trk",
    ] {
        let l = load(&data(file)).unwrap();
        let back = save_load(&dir, file, "trk", &l);
        let (Some(Header::Trk(a)), Some(Header::Trk(b))) = (&l.header, &back.header) else {
            panic!("{file}: no .trk header")
        };
        assert_eq!(
            (a.dims, a.voxel_size, &a.voxel_order, a.vox_to_ras),
            (b.dims, b.voxel_size, &b.voxel_order, b.vox_to_ras),
            "{file}"
        );
        assert_eq!((b.version, b.big_endian), (2, false));
        assert_eq!(b.n_count as usize, l.lines.len());
    }
    // The LPS file's first point as nibabel 5.5.0 reads it (streamlines.rs has the table).
    let l = load(&data("trk/nibabel_standard.LPS.trk")).unwrap();
    let back = save_load(&dir, "lps_again", "trk", &l);
    assert!(close(
        back.tubes.points()[0].center.to_array(),
        [-0.5, -1.5, 1.0]
    ));
}

#[test]
fn trk_from_other_formats_gets_a_volume_covering_the_points() {
    let dir = out_dir("trk_default_header");
    let l = load(&data("tck/mrtrix_test_data_tracks.tck")).unwrap();
    let lost = save_warnings(Path::new("x.trk"), &l);
    assert!(lost.iter().any(|w| w.contains("1 mm RAS")), "{lost:?}");
    let back = save_load(&dir, "tracks", "trk", &l);
    let Some(Header::Trk(h)) = &back.header else {
        panic!()
    };
    assert_eq!((h.voxel_size, h.voxel_order.as_str()), ([1.0; 3], "RAS"));
    for (i, p) in back.tubes.points().iter().enumerate() {
        let c = p.center.to_array();
        for k in 0..3 {
            // Every point inside the volume: voxel index (RAS - translation) in [0, dims).
            let v = c[k] - h.vox_to_ras[k][3];
            assert!(
                v >= -0.5 && v < h.dims[k] as f32 - 0.5,
                "point {i}: {c:?} {h:?}"
            );
            assert_eq!(h.vox_to_ras[k][k], 1.0);
        }
    }
}

#[test]
fn tck_keeps_header_fields_and_trx_keeps_dtypes() {
    let dir = out_dir("tck_trx_headers");
    let l = load(&data("tck/mrtrix_test_data_tckedit_in.tck")).unwrap();
    let back = save_load(&dir, "tckedit", "tck", &l);
    let (Some(Header::Tck(a)), Some(Header::Tck(b))) = (&l.header, &back.header) else {
        panic!("no .tck header")
    };
    assert!(!a.fields.is_empty());
    assert_eq!(a.fields, b.fields);
    assert_eq!(b.count.as_deref(), Some(&*l.lines.len().to_string()));
    assert!(back.warnings.is_empty(), "{:?}", back.warnings);

    let l = load(&data("trx/derived_trxpy_nibabel_complex_f16_u64.trx")).unwrap();
    let back = save_load(&dir, "complex", "trx", &l);
    let (Some(Header::Trx(a)), Some(Header::Trx(b))) = (&l.header, &back.header) else {
        panic!("no TRX header")
    };
    assert_eq!(a, b);
    assert_eq!(
        (b.positions.as_str(), b.offsets.as_str()),
        ("float16", "uint64")
    );
    let l = load(&data("trx/derived_trxpy_dipy_tracks300.trx")).unwrap();
    let back = save_load(&dir, "tracks300", "trx", &l);
    let Some(Header::Trx(b)) = &back.header else {
        panic!()
    };
    assert_eq!(
        (b.positions.as_str(), b.offsets.as_str()),
        ("float32", "uint32")
    );
    assert_eq!(b.dimensions, Some([50, 50, 50]));

    // A .trk becomes a TRX in its volume, and back a .trk with the same header.
    let l = load(&data("trk/nibabel_standard.LPS.trk")).unwrap();
    let trx = save_load(&dir, "lps", "trx", &l);
    let trk = save_load(&dir, "lps_via_trx", "trk", &trx);
    let (Some(Header::Trk(a)), Some(Header::Trk(b))) = (&l.header, &trk.header) else {
        panic!()
    };
    assert_eq!((a.dims, a.vox_to_ras), (b.dims, b.vox_to_ras));
}

#[test]
fn trk_names_attributes_as_nibabel_and_warns_about_what_does_not_fit() {
    let dir = out_dir("trk_names");
    let mut l = load(&data("trk/nibabel_complex.trk")).unwrap();
    let names: Vec<_> = l
        .attributes
        .iter()
        .map(|a| (a.name.clone(), a.per))
        .collect();
    assert!(
        names.contains(&("colors".to_string(), Per::Point)),
        "{names:?}"
    );
    let fa = l.attribute("fa").unwrap().clone();
    for k in 0..10 {
        let mut a = fa.clone();
        a.name = format!("extra{k}");
        l.attributes.push(a);
    }
    let mut long = fa.clone();
    long.name = "a_name_longer_than_twenty_bytes".into();
    l.attributes.push(long);
    let lost = save_warnings(Path::new("x.trk"), &l);
    let msg = lost
        .iter()
        .find(|w| w.contains("left out"))
        .expect("warning");
    assert!(
        msg.contains("a_name_longer") && msg.contains("only 10 names"),
        "{msg}"
    );
    let back = save_load(&dir, "many", "trk", &l);
    let point_names = back
        .attributes
        .iter()
        .filter(|a| a.per == Per::Point)
        .count();
    assert_eq!(point_names, 10);
}

#[test]
fn a_failed_save_leaves_nothing_behind() {
    let dir = out_dir("failed_save");
    let mut l = load(&data("trk/nibabel_simple.trk")).unwrap();
    let Some(Header::Trk(h)) = &mut l.header else {
        panic!()
    };
    h.vox_to_ras = [[0.0; 4]; 4];
    let path = dir.join("bad.trk");
    let e = save(&path, &l).unwrap_err();
    assert!(e.to_string().contains("singular"), "{e}");
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "left files behind"
    );
    // A folder that does not exist: an I/O error naming the path, no file.
    let path = dir.join("missing/out.tck");
    let e = save(&path, &l).unwrap_err();
    assert!(
        e.to_string().starts_with(&path.display().to_string()),
        "{e}"
    );
    assert!(std::fs::read_dir(&dir).unwrap().next().is_none());
}

#[test]
fn empty_inputs_are_errors_naming_the_file() {
    for (file, phrase) in [
        ("trk/nibabel_empty.trk", "0 streamlines"),
        ("tck/nibabel_empty.tck", "0 streamlines"),
        ("vtk/mrtrix_test_data_tckconvert_empty.vtk", "0 streamlines"),
    ] {
        let path = data(file);
        let e = load(&path).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Empty(_)), "{file}: {e}");
        let msg = e.to_string();
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(msg.contains(phrase), "{msg}");
        // The parser itself gives the empty data (info and the fuzzers use it).
        let l = gtubes_formats::load_any(&path).unwrap();
        assert_eq!(l.tubes.points().len(), 0);
    }
    let dir = out_dir("empty_inputs");
    let l = load(&data("trx/derived_trxpy_dipy_tracks300.trx")).unwrap();
    let mut empty = Loaded::from_tubes(gtubes_tubes::TubeSet::new(Vec::new(), &[]).unwrap());
    empty.header = l.header;
    for ext in ["trx", "tck", "trk", "swc"] {
        let path = dir.join(format!("empty.{ext}"));
        save(&path, &empty).unwrap();
        let e = load(&path).unwrap_err().to_string();
        let phrase = if ext == "swc" {
            "no control points"
        } else {
            "0 streamlines"
        };
        assert!(e.contains(phrase), "{ext}: {e}");
    }
}

/// nibabel reads what gtubes writes: the points of a `.trk` and a `.tck`, and the `.trk`'s
/// scalars and properties, equal those gtubes read from the original file. Runs the Python in
/// `GTUBES_PYTHON`, else `/tmp/pv/bin/python`, else `python3`; skips when none imports nibabel.
#[test]
fn nibabel_reads_what_gtubes_writes() {
    let candidates = [
        std::env::var("GTUBES_PYTHON").unwrap_or_default(),
        "/tmp/pv/bin/python".into(),
        "python3".into(),
    ];
    let python = candidates.iter().filter(|p| !p.is_empty()).find(|p| {
        std::process::Command::new(p)
            .args(["-c", "import nibabel"])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    let Some(python) = python else {
        eprintln!("skipped: nibabel is not importable (pip install nibabel; GTUBES_PYTHON=...)");
        return;
    };
    let dir = out_dir("nibabel");
    let script = r#"
import json, sys
import numpy as np
import nibabel as nib
t = nib.streamlines.load(sys.argv[1])
s = t.streamlines
out = {"lines": len(s), "points": s.get_data().tolist(),
       "dpp": {k: np.concatenate([np.asarray(x).reshape(len(x), -1) for x in v]).tolist()
               for k, v in t.tractogram.data_per_point.items()} if len(s) else {},
       "dps": {k: np.asarray(v).reshape(len(s), -1).tolist()
               for k, v in t.tractogram.data_per_streamline.items()}}
print(json.dumps(out))
"#;
    for (file, ext) in [
        ("trk/nibabel_complex.trk", "trk"),
        ("trk/nibabel_standard.LPS.trk", "trk"),
        ("trk/dipy_tracks300.trk", "tck"),
        ("tck/mrtrix_test_data_tckedit_in.tck", "trk"),
        ("trx/derived_trxpy_nibabel_complex_f16_u64.trx", "trk"),
        ("swc/neurom_Neuron.swc", "tck"),
    ] {
        let l = load(&data(file)).unwrap();
        let path = dir.join(format!("{}.{ext}", file.replace('/', "_")));
        save(&path, &l).unwrap();
        let ours = load(&path).unwrap();
        let o = std::process::Command::new(python)
            .args(["-c", script, path.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(
            v["lines"].as_u64().unwrap() as usize,
            ours.lines.len(),
            "{file}"
        );
        let pts = v["points"].as_array().unwrap();
        assert_eq!(pts.len(), ours.tubes.points().len(), "{file}");
        for (i, (p, q)) in pts.iter().zip(ours.tubes.points()).enumerate() {
            let p: Vec<f32> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect();
            let q = q.center.to_array();
            assert!(
                close([p[0], p[1], p[2]], q),
                "{file}: point {i}: nibabel {p:?}, gtubes {q:?}"
            );
            if is_chains(&l) {
                let r = l.tubes.points()[i].center.to_array();
                assert!(close(r, q), "{file}: point {i}: {r:?} vs {q:?}");
            }
        }
        if ext == "trk" {
            for a in &ours.attributes {
                let key = if a.per == Per::Point { "dpp" } else { "dps" };
                let rows = v[key][&a.name]
                    .as_array()
                    .unwrap_or_else(|| panic!("{file}: {}", a.name));
                let flat: Vec<f32> = rows
                    .iter()
                    .flat_map(|r| {
                        r.as_array()
                            .unwrap()
                            .iter()
                            .map(|x| x.as_f64().unwrap() as f32)
                    })
                    .collect();
                assert_eq!(flat, a.values, "{file}: {}", a.name);
            }
        }
    }
}
