//! Real tractography and VTK streamline files against the reference counts of their own tools
//! (`shared/data/README.md`: nibabel 5.5.0 for .trk/.tck, trx-python 0.6 for .trx, VTK 9.7.2
//! `vtkPolyDataReader` for .vtk), plus coordinates and attributes checked against nibabel.
//!
//! The in-repo copies (`tests/data/{trk,tck,trx,vtk}`) always run; every file of the full
//! collection in `../shared/data` (beside the repo root) runs when that folder exists.

use std::path::{Path, PathBuf};

use gtubes_formats::{
    load, load_any, parse_tck, parse_trk, parse_trx, parse_vtk, ErrorKind, Loaded, Per,
};

fn repo_root() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("../..")
}

/// `(file, lines, points, segments)` from the README's tables; segments = links.
const REFERENCE: &[(&str, usize, usize, usize)] = &[
    ("trk/dipy_EuDX_small_25.trk", 60, 228, 168),
    ("trk/dipy_minimal_bundles_sub_1_AF_L.trk", 50, 1000, 950),
    (
        "trk/dipy_minimal_bundles_sub_1_CC_ForcepsMajor.trk",
        50,
        1000,
        950,
    ),
    ("trk/dipy_tracks300.trk", 300, 14576, 14276),
    ("trk/nibabel_complex.trk", 3, 8, 5),
    ("trk/nibabel_complex_big_endian.trk", 3, 8, 5),
    ("trk/nibabel_empty.trk", 0, 0, 0),
    ("trk/nibabel_simple.trk", 3, 8, 5),
    ("trk/nibabel_standard.LPS.trk", 120, 360, 240),
    ("trk/nibabel_standard.trk", 120, 360, 240),
    (
        "tck/mrtrix_test_data_SIFT_phantom_tracks.tck",
        5000,
        105802,
        100802,
    ),
    ("tck/mrtrix_test_data_tckconvert_out3.tck", 8, 67, 59),
    ("tck/mrtrix_test_data_tckedit_in.tck", 50, 1077, 1027),
    (
        "tck/mrtrix_test_data_tckresample_upsample.tck",
        500,
        6316,
        5816,
    ),
    ("tck/mrtrix_test_data_tracks.tck", 500, 3408, 2908),
    (
        "tck/mrtrix_test_data_tckgen_tensor_det.tck",
        257,
        15355,
        15098,
    ),
    ("tck/nibabel_empty.tck", 0, 0, 0),
    ("tck/nibabel_matlab_nan.tck", 1, 108, 107),
    ("tck/nibabel_multiline_header_field.tck", 1, 253, 252),
    ("tck/nibabel_simple.tck", 3, 8, 5),
    ("tck/nibabel_simple_big_endian.tck", 3, 8, 5),
    ("tck/nibabel_standard.tck", 120, 360, 240),
    // The TRX table gives no segments; every streamline is a chain, so segments = points - lines.
    ("trx/derived_trxpy_dipy_tracks300.trx", 300, 14576, 14276),
    ("trx/derived_trxpy_nibabel_complex_f16_u64.trx", 3, 8, 5),
    (
        "vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk",
        3,
        8,
        5,
    ),
    (
        "vtk/derived_vtk9_v51_ascii_mrtrix_tracks.vtk",
        500,
        3408,
        2908,
    ),
    (
        "vtk/derived_vtk9_v51_binary_mrtrix_tracks.vtk",
        500,
        3408,
        2908,
    ),
    ("vtk/mrtrix_test_data_tckconvert_empty.vtk", 0, 0, 0),
    ("vtk/mrtrix_test_data_tckconvert_out0.vtk", 500, 3408, 2908),
    ("vtk/mrtrix_test_data_tckconvert_out1.vtk", 500, 3408, 2908),
    (
        "vtk/mrtrix_test_data_tckconvert_tracks-binary.vtk",
        500,
        3408,
        2908,
    ),
    ("vtk/wma_brain_0001.vtk", 500, 176699, 176199),
    ("vtk/wma_brain_0002.vtk", 500, 180514, 180014),
];

/// Files the README marks INVALID, with a phrase the error must contain.
const INVALID: &[(&str, &str)] = &[
    ("tck/nibabel_no_header_end.tck", "no `END` line"),
    ("tck/nibabel_no_header_end_eof.tck", "no `END` line"),
    (
        "tck/nibabel_no_magic_number.tck",
        "first line `mrtrix tracks`",
    ),
];

fn check_counts(dir: &Path, need_all: bool) -> usize {
    let mut seen = 0;
    for &(file, lines, points, segments) in REFERENCE {
        let path = dir.join(file);
        if !path.exists() {
            assert!(!need_all, "{} is missing", path.display());
            continue;
        }
        if points == 0 {
            // `load` refuses a file with nothing to draw; `load_any` gives the empty data.
            let e = load(&path).unwrap_err();
            assert!(matches!(e.kind, ErrorKind::Empty(_)), "{file}: {e}");
            assert!(e.to_string().contains("0 streamlines"), "{file}: {e}");
        }
        let l = load_any(&path).unwrap_or_else(|e| panic!("{e}"));
        let s = l.tubes.stats();
        assert_eq!(
            (s.roots, s.points, s.links),
            (lines, points, segments),
            "{file}"
        );
        assert_eq!(l.lines.len(), lines, "{file}");
        assert!(
            l.radius_is_default && s.radius_min > 0.0 || points == 0,
            "{file}"
        );
        for a in &l.attributes {
            let rows = if a.per == Per::Point { points } else { lines };
            assert_eq!(a.values.len(), rows * a.components, "{file}: {}", a.name);
        }
        seen += 1;
    }
    for &(file, phrase) in INVALID {
        let path = dir.join(file);
        if !path.exists() {
            continue;
        }
        let e = load(&path).unwrap_err().to_string();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        assert!(e.contains(phrase), "{file}: {e}");
        seen += 1;
    }
    seen
}

#[test]
fn in_repo_files_match_reference_counts() {
    let n = check_counts(&repo_root().join("tests/data"), false);
    assert!(n >= 25, "only {n} in-repo files checked");
}

#[test]
fn shared_collection_matches_reference_counts() {
    let dir = repo_root().join("../shared/data");
    if !dir.join("README.md").exists() {
        eprintln!("skipped: {} not found", dir.display());
        return;
    }
    assert_eq!(check_counts(&dir, true), REFERENCE.len() + INVALID.len());
    // Every streamline file there is in the tables above.
    for sub in ["trk", "tck", "trx", "vtk"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let f = format!("{sub}/{}", e.unwrap().file_name().to_string_lossy());
            let listed = REFERENCE.iter().any(|r| r.0 == f) || INVALID.iter().any(|r| r.0 == f);
            assert!(listed, "{f} is not in the reference table");
        }
    }
}

fn data(file: &str) -> (String, Vec<u8>) {
    let path = repo_root().join("tests/data").join(file);
    (file.to_string(), std::fs::read(&path).unwrap())
}

fn loaded(file: &str) -> Loaded {
    load(&repo_root().join("tests/data").join(file)).unwrap_or_else(|e| panic!("{e}"))
}

fn close(got: [f32; 3], want: [f64; 3], what: &str) {
    for k in 0..3 {
        assert!(
            (got[k] as f64 - want[k]).abs() <= 1e-4,
            "{what}: {got:?} vs {want:?}"
        );
    }
}

/// First, middle (index n/2) and last point, as printed by a one-off nibabel 5.5.0 run:
/// `s = nibabel.streamlines.load(f).streamlines.get_data(); s[0], s[len(s)//2], s[-1]`.
/// `(file, first, middle, last)`.
type Expected = (&'static str, [f64; 3], [f64; 3], [f64; 3]);

const NIBABEL_POINTS: &[Expected] = &[
    (
        "trk/nibabel_standard.trk",
        [-0.5, -1.5, 1.0],
        [1.5, -1.5, 5.0],
        [3.5, 13.5, 11.0],
    ),
    (
        "trk/nibabel_standard.LPS.trk",
        [-0.5, -1.5, 1.0],
        [1.5, -1.5, 5.0],
        [3.5, 13.5, 11.0],
    ),
    (
        "trk/nibabel_complex.trk",
        [0.0, 1.0, 2.0],
        [3.0, 4.0, 5.0],
        [12.0, 13.0, 14.0],
    ),
    (
        "trk/dipy_EuDX_small_25.trk",
        [-80.0, -120.0, -60.0],
        [-69.3495101928711, -117.24522399902344, -58.941898345947266],
        [-64.0, -108.0, -60.0],
    ),
    (
        "trk/dipy_minimal_bundles_sub_1_AF_L.trk",
        [-41.43897247314453, -14.87103271484375, -40.81600570678711],
        [-59.71527862548828, -6.337379455566406, -36.356201171875],
        [-50.72118377685547, 6.100791931152344, 15.900947570800781],
    ),
    (
        "trk/dipy_tracks300.trk",
        [92.29692840576172, 115.46074676513672, 66.92552185058594],
        [88.09168243408203, 107.22209930419922, 88.52950286865234],
        [105.8002700805664, 85.18083953857422, 85.05650329589844],
    ),
    (
        "tck/nibabel_standard.tck",
        [-0.5, -1.5, 1.0],
        [1.5, -1.5, 5.0],
        [3.5, 13.5, 11.0],
    ),
    (
        "tck/nibabel_matlab_nan.tck",
        [-0.1301320344209671, -0.45225098729133606, 7.438110828399658],
        [-0.13065305352210999, -8.719736099243164, 14.11036491394043],
        [-0.9685187339782715, -19.076133728027344, 14.556561470031738],
    ),
    (
        "tck/mrtrix_test_data_tckedit_in.tck",
        [-12.165976524353027, 1.7908928394317627, 5.196390151977539],
        [11.284309387207031, -0.8704617023468018, 3.255690574645996],
        [-4.298456192016602, -1.1974886655807495, -5.170037746429443],
    ),
    (
        "tck/mrtrix_test_data_tracks.tck",
        [35.9192008972168, 54.722999572753906, 39.16330337524414],
        [37.79315948486328, 52.848934173583984, 32.82815170288086],
        [37.762367248535156, 44.79034423828125, 37.79866027832031],
    ),
];

#[test]
fn coordinates_match_nibabel() {
    for &(file, first, mid, last) in NIBABEL_POINTS {
        let l = loaded(file);
        let p = l.tubes.points();
        close(p[0].center.to_array(), first, file);
        close(p[p.len() / 2].center.to_array(), mid, file);
        close(p[p.len() - 1].center.to_array(), last, file);
    }
}

#[test]
fn streamline_formats_agree_on_the_same_tracks() {
    // standard.trk / standard.LPS.trk / standard.tck are the same 120 streamlines, and
    // MRtrix's tracks.tck was exported to every VTK layout; TRX was written from the .trk.
    let same = |a: &str, b: &str, tol: f32| {
        let (x, y) = (loaded(a), loaded(b));
        assert_eq!(x.lines, y.lines, "{a} vs {b}");
        for (p, q) in x.tubes.points().iter().zip(y.tubes.points()) {
            assert!(
                p.center.distance(q.center) <= tol,
                "{a} vs {b}: {p:?} {q:?}"
            );
        }
    };
    same(
        "trk/nibabel_standard.trk",
        "trk/nibabel_standard.LPS.trk",
        1e-5,
    );
    same("trk/nibabel_standard.trk", "tck/nibabel_standard.tck", 1e-5);
    same(
        "trk/dipy_tracks300.trk",
        "trx/derived_trxpy_dipy_tracks300.trx",
        1e-4,
    );
    for v in [
        "vtk/mrtrix_test_data_tckconvert_out0.vtk",
        "vtk/mrtrix_test_data_tckconvert_tracks-binary.vtk",
        "vtk/derived_vtk9_v51_ascii_mrtrix_tracks.vtk",
        "vtk/derived_vtk9_v51_binary_mrtrix_tracks.vtk",
    ] {
        // The ASCII exports print 6 significant digits.
        same("tck/mrtrix_test_data_tracks.tck", v, 1e-4);
    }
}

#[test]
fn big_endian_files_equal_their_little_endian_twins() {
    for (le, be) in [
        (
            "trk/nibabel_complex.trk",
            "trk/nibabel_complex_big_endian.trk",
        ),
        (
            "tck/nibabel_simple.tck",
            "tck/nibabel_simple_big_endian.tck",
        ),
    ] {
        let (a, b) = (loaded(le), loaded(be));
        assert_eq!(a.tubes.points(), b.tubes.points(), "{be}");
        assert_eq!(a.lines, b.lines, "{be}");
        assert_eq!(a.attributes, b.attributes, "{be}");
    }
}

/// nibabel 5.5.0 on complex.trk: data_per_point colors (8, 3) starting [1,0,0], [0,1,0] and
/// ending [0,0,1]; fa (8, 1) starting 0.2, 0.3 and ending 0.8; data_per_streamline
/// mean_colors [[1,0,0],[0,1,0],[0,0,1]], mean_curvature [1.11, 2.11, 3.11],
/// mean_torsion [1.22, 2.22, 3.22].
fn check_complex(l: &Loaded, what: &str) {
    let a = |n: &str| l.attribute(n).unwrap_or_else(|| panic!("{what}: no {n}"));
    let colors = a("colors");
    assert_eq!(
        (colors.per, colors.components, colors.values.len()),
        (Per::Point, 3, 24),
        "{what}"
    );
    assert_eq!(colors.values[..6], [1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "{what}");
    assert_eq!(colors.values[21..], [0.0, 0.0, 1.0], "{what}");
    let fa = a("fa");
    assert_eq!((fa.per, fa.components), (Per::Point, 1), "{what}");
    assert_eq!(
        (fa.values[0], fa.values[1], fa.values[7]),
        (0.2, 0.3, 0.8),
        "{what}"
    );
    let mc = a("mean_curvature");
    assert_eq!((mc.per, mc.components), (Per::Line, 1), "{what}");
    assert_eq!(mc.values, [1.11, 2.11, 3.11], "{what}");
}

#[test]
fn attributes_of_complex_files() {
    let trk = loaded("trk/nibabel_complex.trk");
    let names: Vec<_> = trk.attributes.iter().map(|a| a.name.as_str()).collect();
    // File order: complex.trk names its properties mean_colors, mean_curvature, mean_torsion.
    assert_eq!(
        names,
        [
            "colors",
            "fa",
            "mean_colors",
            "mean_curvature",
            "mean_torsion"
        ]
    );
    check_complex(&trk, "trk");
    assert_eq!(
        trk.attribute("mean_torsion").unwrap().values,
        [1.22, 2.22, 3.22]
    );
    assert_eq!(
        trk.attribute("mean_colors").unwrap().values,
        [1., 0., 0., 0., 1., 0., 0., 0., 1.]
    );

    let trx = loaded("trx/derived_trxpy_nibabel_complex_f16_u64.trx");
    let mut names: Vec<_> = trx.attributes.iter().map(|a| a.name.as_str()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "colors",
            "fa",
            "mean_colors",
            "mean_curvature",
            "mean_torsion"
        ]
    );
    check_complex(&trx, "trx");
    // float16 positions: 0..14 are exact in half precision.
    assert_eq!(trx.tubes.points()[7].center.to_array(), [12.0, 13.0, 14.0]);

    let vtk = loaded("vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk");
    let names: Vec<_> = vtk.attributes.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["mean_curvature", "fa", "colors"]);
    check_complex(&vtk, "vtk");
}

#[test]
fn hostile_inputs_fail_without_large_allocations() {
    // Truncated .trk: every cut inside the data is an error naming a byte offset.
    let (n, trk) = data("trk/nibabel_complex.trk");
    for cut in [999, 1001, 1100, trk.len() - 1] {
        let e = parse_trk(&n, &trk[..cut]).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Truncated { .. }), "{cut}: {e}");
        assert!(e.to_string().contains(": byte "), "{e}");
    }
    // .tck whose count promises 10^12 streamlines: the count is ignored.
    let (n, tck) = data("tck/nibabel_simple.tck");
    let text = String::from_utf8_lossy(&tck);
    let off: usize = text
        .split("file: . ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let head = "mrtrix tracks\ncount: 1000000000000\ndatatype: Float32LE\nfile: . 70\nEND\n";
    assert_eq!(head.len(), 70);
    let huge = [head.as_bytes(), &tck[off..]].concat();
    let l = parse_tck(&n, &huge).unwrap();
    assert_eq!(l.lines.len(), 3);
    assert!(l
        .warnings
        .iter()
        .any(|w| w.contains("count: 1000000000000")));
    // .trx whose offsets point past the positions.
    let (n, trx) = data("trx/derived_trxpy_nibabel_complex_f16_u64.trx");
    // Offsets are [0, 1, 3, 8]; raise the third past the 8 vertices.
    let bad = patch_trx_offsets(&trx, 2, 99);
    let e = parse_trx(&n, &bad).unwrap_err().to_string();
    // The stale CRC is caught first; with the CRC fixed, the range check.
    assert!(e.contains("checksum") || e.contains("CRC"), "{e}");
    let bad = fix_crc(&bad, b"offsets.uint64");
    let e = parse_trx(&n, &bad).unwrap_err().to_string();
    assert!(
        e.contains("past the 8 vertices") || e.contains("below the one before"),
        "{e}"
    );
    // .vtk promising more points than the file has bytes.
    let (n, vtk) = data("vtk/mrtrix_test_data_tckconvert_tracks-binary.vtk");
    let s = String::from_utf8_lossy(&vtk[..100]).into_owned();
    let at = s.find("POINTS 3408").unwrap();
    let mut bad = vtk.clone();
    bad[at..at + 11].copy_from_slice(b"POINTS 9999");
    let mut big = bad[..at].to_vec();
    big.extend_from_slice(b"POINTS 99999999999");
    big.extend_from_slice(&bad[at + 11..]);
    for f in [bad, big] {
        let e = parse_vtk(&n, &f).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Truncated { .. }), "{e}");
    }
}

/// Rewrites offsets entry `k` of the uncompressed `offsets.uint64` member in a stored zip,
/// leaving its CRC stale.
fn patch_trx_offsets(zip: &[u8], k: usize, value: u64) -> Vec<u8> {
    let name = b"offsets.uint64";
    let at = zip.windows(name.len()).position(|w| w == name).unwrap();
    // Local header: 30 bytes + name + extra; the name starts at +30.
    let start = at - 30;
    let extra = u16::from_le_bytes([zip[start + 28], zip[start + 29]]) as usize;
    let data = at + name.len() + extra;
    let mut out = zip.to_vec();
    out[data + 8 * k..data + 8 * k + 8].copy_from_slice(&value.to_le_bytes());
    out
}

/// CRC-32 (IEEE, as zip uses), bitwise: test-only, a few bytes.
fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Recomputes a stored member's CRC in its local header and central directory entry.
fn fix_crc(zip: &[u8], name: &[u8]) -> Vec<u8> {
    let mut out = zip.to_vec();
    let hits: Vec<usize> = zip
        .windows(name.len())
        .enumerate()
        .filter(|(_, w)| *w == name)
        .map(|(i, _)| i)
        .collect();
    let local = hits[0] - 30;
    let size = u32::from_le_bytes(zip[local + 18..local + 22].try_into().unwrap()) as usize;
    let extra = u16::from_le_bytes([zip[local + 28], zip[local + 29]]) as usize;
    let data = hits[0] + name.len() + extra;
    let crc = crc32(&zip[data..data + size]).to_le_bytes();
    out[local + 14..local + 18].copy_from_slice(&crc);
    let central = hits[1] - 46;
    out[central + 16..central + 20].copy_from_slice(&crc);
    out
}
