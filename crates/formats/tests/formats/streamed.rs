//! Streamed conversion (`StreamedInput`): every `.tck`, `.trk`, `.trx` and `.tubes` test file converted in
//! pieces gives the arrays, warnings and header that loading it gives (then the constant
//! rules applied as the request's style applies them), bit for bit; every broken file gives
//! the loader's error, and leaves no output behind.

use std::path::{Path, PathBuf};

use gtubes_formats::{
    load, AttributeSummary, Header, Loaded, MappedColors, MappedNative, PointRule, StreamedInput,
};
use gtubes_math::Sphere;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn out_dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(test);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What loading `path` and applying `rule` as `style::apply` does gives.
fn expected(l: &Loaded, rule: &PointRule) -> (Vec<Sphere>, Vec<[f32; 3]>) {
    let mut pts = l.tubes.points().to_vec();
    if let Some(r) = rule.radius {
        pts.iter_mut().for_each(|p| p.radius = r);
    } else if let Some(a) = radius_attribute(l) {
        for (p, v) in pts.iter_mut().zip(&a.values) {
            if v.is_finite() && *v >= 0.0 {
                p.radius = *v;
            }
        }
    }
    if rule.radius_scale != 1.0 {
        pts.iter_mut().for_each(|p| p.radius *= rule.radius_scale);
    }
    let colors = match rule.color {
        Some(c) => vec![c; pts.len()],
        None => l.tubes.colors().to_vec(),
    };
    (pts, colors)
}

/// `gtubes_style::radius_attribute`: a per-point scalar named like a radius, when the file
/// gave no radii.
fn radius_attribute(l: &Loaded) -> Option<&gtubes_formats::Attribute> {
    l.attributes.iter().find(|a| {
        l.radius_is_default
            && a.per == gtubes_formats::Per::Point
            && a.components == 1
            && a.name.to_ascii_lowercase().contains("radius")
    })
}

fn bits(s: &[Sphere]) -> Vec<[u32; 4]> {
    s.iter()
        .map(|s| {
            [
                s.center.x.to_bits(),
                s.center.y.to_bits(),
                s.center.z.to_bits(),
                s.radius.to_bits(),
            ]
        })
        .collect()
}

fn convert(path: &Path, out: &Path, rule: &PointRule) -> (gtubes_formats::Streamed, MappedNative) {
    let s = StreamedInput::open(path).unwrap().expect("streamable");
    s.convert(out, rule, &|_, _| {}).unwrap()
}

#[test]
fn streamed_files_are_the_loaded_files_bit_for_bit() {
    let d = out_dir("streamed-equal");
    let mut files: Vec<PathBuf> = ["tck", "trk", "trx", "vtk", "swc"]
        .iter()
        .flat_map(|d| std::fs::read_dir(repo_root().join("tests/data").join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    for f in [
        "stream_2k.tubes",
        "neuron_500.txt",
        "streamvar_500.txt",
        "y_branch.txt",
    ] {
        files.push(repo_root().join("tests/data/peers").join(f));
    }
    let mut compared = 0;
    for path in &files {
        let Ok(l) = load(path) else { continue };
        for (k, rule) in RULES.iter().enumerate() {
            let what = format!("{} rule {k}", path.display());
            assert_converts_as_loaded(path, &l, &d.join(format!("k{k}.gtubes")), rule, &what);
            compared += 1;
        }
    }
    // The 8 loadable .tck test files, the .trk, .trx and .vtk ones and the .tubes, three
    // rules each.
    assert!(compared >= 66, "{compared} conversions compared");
}

/// The rules used on every file.
const RULES: [PointRule; 3] = [
    PointRule {
        radius: None,
        radius_scale: 1.0,
        color: None,
    },
    PointRule {
        radius: Some(0.3),
        radius_scale: 1.0,
        color: Some([0.9, 0.2, 0.1]),
    },
    PointRule {
        radius: None,
        radius_scale: 2.5,
        color: None,
    },
];

/// Converts `path` (loaded as `l`) to `out` with `rule` and checks that the conversion is the
/// loaded file with the rule applied: arrays bit for bit, counts, warnings, header, attribute
/// summaries and the radius's origin.
fn assert_converts_as_loaded(path: &Path, l: &Loaded, out: &Path, rule: &PointRule, what: &str) {
    let (s, m) = convert(path, out, rule);
    let (pts, colors) = expected(l, rule);
    assert_eq!(bits(m.spheres()), bits(&pts), "{what}");
    assert_eq!(m.parent(), l.tubes.parent(), "{what}");
    assert_eq!(m.point_type(), &l.point_type[..], "{what}");
    let mut types = std::collections::BTreeMap::new();
    l.point_type
        .iter()
        .for_each(|&t| *types.entry(t).or_insert(0usize) += 1);
    assert_eq!(s.types, types.into_iter().collect::<Vec<_>>(), "{what}");
    match m.colors() {
        MappedColors::None => assert!(colors.is_empty(), "{what}"),
        MappedColors::Linear(c) => assert_eq!(c, &colors[..], "{what}"),
        MappedColors::Bytes(_) => panic!("{what}: byte colours"),
    }
    assert_eq!(
        (s.points, s.lines),
        (l.tubes.len(), l.lines.len()),
        "{what}"
    );
    assert_eq!(m.lines(), l.lines.len(), "{what}");
    assert_eq!(s.warnings, l.warnings, "{what}");
    assert_eq!(s.header, l.header, "{what}");
    let from = radius_attribute(l).filter(|_| rule.radius.is_none());
    assert_eq!(s.radius_from, from.map(|a| a.name.clone()), "{what}");
    let default = l.radius_is_default && rule.radius.is_none() && from.is_none();
    let attrs: Vec<_> = l
        .attributes
        .iter()
        .map(|a| AttributeSummary {
            name: a.name.clone(),
            per: a.per,
            components: a.components,
            range: a.range(),
        })
        .collect();
    assert_eq!(s.attributes, attrs, "{what}");
    assert_eq!(
        s.default_radius,
        default.then(|| l.tubes.points()[0].radius),
        "{what}"
    );
    if let Some(Header::Tck(_)) = &s.header {
        assert!(l.radius_is_default);
    }
}

/// Loads `path` and converts it to `out`: where both fail, the same error and no output left;
/// where both succeed, the loaded file and the conversion, for the caller's checks.
fn load_and_convert(
    path: &Path,
    out: &Path,
    name: &str,
) -> Option<(Loaded, gtubes_formats::Streamed, MappedNative)> {
    let _ = std::fs::remove_file(out);
    let loaded = load(path);
    let streamed = StreamedInput::open(path).and_then(|s| {
        s.expect("streamable")
            .convert(out, &PointRule::default(), &|_, _| {})
    });
    match (loaded, streamed) {
        (Err(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string(), "{name}");
            assert!(!out.exists(), "{name}: output left behind: {a}");
            None
        }
        (Ok(l), Ok((s, m))) => Some((l, s, m)),
        (a, b) => panic!(
            "{name}: loaded {:?}, streamed {:?}",
            a.map(|_| ()),
            b.map(|_| ())
        ),
    }
}

/// A `.tubes` file of `(x, y, z, r, parent)` records (the peers' layout: magic, u64 count).
fn tubes_file(recs: &[(f32, f32, f32, f32, i32)], extra: &[u8]) -> Vec<u8> {
    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&(recs.len() as u64).to_le_bytes());
    for &(x, y, z, r, p) in recs {
        for v in [x, y, z, r] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&p.to_le_bytes());
    }
    b.extend_from_slice(extra);
    b
}

fn tck_file(data: &[[f32; 3]], tail: &[u8]) -> Vec<u8> {
    let h = "mrtrix tracks\ncount: 2\ndatatype: Float32LE\nfile: . 60\nEND\n";
    let mut b = h.as_bytes().to_vec();
    b.resize(60, b' ');
    for t in data {
        for v in t {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b.extend_from_slice(tail);
    b
}

/// A little-endian `.trk` (version 2, identity `vox_to_ras`, RAS, voxels of 1 mm) with one
/// scalar called `scalar` and one property, of `lines` streamlines of `(x, y, z, scalar)`
/// records, then `tail`.
fn trk_file(scalar: &str, lines: &[Vec<[f32; 4]>], tail: &[u8]) -> Vec<u8> {
    let mut h = vec![0u8; 1000];
    h[..6].copy_from_slice(b"TRACK\0");
    let put = |h: &mut Vec<u8>, at: usize, b: [u8; 4]| h[at..at + 4].copy_from_slice(&b);
    for k in 0..3 {
        put(&mut h, 12 + 4 * k, 1f32.to_le_bytes());
        put(&mut h, 440 + 20 * k, 1f32.to_le_bytes());
    }
    put(&mut h, 500, 1f32.to_le_bytes());
    h[36..38].copy_from_slice(&1i16.to_le_bytes());
    h[38..38 + scalar.len()].copy_from_slice(scalar.as_bytes());
    h[238..240].copy_from_slice(&1i16.to_le_bytes());
    h[240..244].copy_from_slice(b"len\0");
    h[948..951].copy_from_slice(b"RAS");
    put(&mut h, 988, (lines.len() as i32).to_le_bytes());
    put(&mut h, 992, 2i32.to_le_bytes());
    put(&mut h, 996, 1000i32.to_le_bytes());
    for l in lines {
        h.extend_from_slice(&(l.len() as i32).to_le_bytes());
        for r in l {
            for v in r {
                h.extend_from_slice(&v.to_le_bytes());
            }
        }
        h.extend_from_slice(&(l.len() as f32).to_le_bytes());
    }
    h.extend_from_slice(tail);
    h
}

/// A `.trk` scalar named like a radius gives the radii (its negative and NaN values the
/// default), as the request's style takes it from a loaded file; the scalar and the property
/// are described with their ranges.
#[test]
fn a_trk_radius_scalar_gives_the_radii() {
    let d = out_dir("streamed-trk-radius");
    let line = |k: f32| {
        (0..5)
            .map(|i| {
                [
                    i as f32,
                    k,
                    0.5 * i as f32,
                    [0.2, -1.0, 0.4, f32::NAN, 0.3][i],
                ]
            })
            .collect::<Vec<_>>()
    };
    let path = d.join("r.trk");
    std::fs::write(
        &path,
        trk_file("TubeRadius", &[line(0.0), vec![], line(2.0)], &[]),
    )
    .unwrap();
    let l = load(&path).unwrap();
    let (s, m) = convert(&path, &d.join("r.gtubes"), &PointRule::default());
    assert_eq!(s.radius_from.as_deref(), Some("TubeRadius"));
    assert_eq!(s.default_radius, None);
    let r: Vec<f32> = m.spheres().iter().map(|p| p.radius).collect();
    let dflt = l.tubes.points()[1].radius;
    assert_eq!(&r[..5], &[0.2, dflt, 0.4, dflt, 0.3]);
    let (pts, _) = expected(&l, &PointRule::default());
    assert_eq!(bits(m.spheres()), bits(&pts));
    assert_eq!(s.attributes[0].range, Some((-1.0, 0.4)));
    assert_eq!(s.attributes[1].range, Some((5.0, 5.0)));
    assert_eq!(s.lines, 2);
    assert_eq!(s.warnings, l.warnings);
    assert!(
        s.warnings.iter().any(|w| w.contains("without points")),
        "{:?}",
        s.warnings
    );
    // With `--radius` the scalar is not used.
    let rule = PointRule {
        radius: Some(0.7),
        ..PointRule::default()
    };
    let (s, m) = convert(&path, &d.join("r2.gtubes"), &rule);
    assert_eq!(s.radius_from, None);
    assert!(m.spheres().iter().all(|p| p.radius == 0.7));
}

/// A legacy VTK polydata file: `points`, then `cells` as LINES (legacy layout, or 5.x with
/// OFFSETS and CONNECTIVITY as 64-bit integers), then `tail` (ASCII text, or binary data
/// sections built by the caller). `head` goes between DATASET and POINTS (a VERTICES
/// section, say).
fn vtk_file(
    binary: bool,
    legacy: bool,
    head: &[u8],
    points: &[[f32; 3]],
    cells: &[Vec<i64>],
    tail: &[u8],
) -> Vec<u8> {
    let fmt = if binary { "BINARY" } else { "ASCII" };
    let mut b = format!("# vtk DataFile Version 4.2\nt\n{fmt}\nDATASET POLYDATA\n").into_bytes();
    b.extend_from_slice(head);
    b.extend_from_slice(format!("POINTS {} float\n", points.len()).as_bytes());
    let ints = |b: &mut Vec<u8>, vs: &[i64], wide: bool| {
        for v in vs {
            match (binary, wide) {
                (true, true) => b.extend_from_slice(&v.to_be_bytes()),
                (true, false) => b.extend_from_slice(&(*v as i32).to_be_bytes()),
                (false, _) => b.extend_from_slice(format!("{v} ").as_bytes()),
            }
        }
        b.push(b'\n');
    };
    for p in points {
        for v in p {
            if binary {
                b.extend_from_slice(&v.to_be_bytes());
            } else {
                b.extend_from_slice(format!("{v} ").as_bytes());
            }
        }
    }
    b.push(b'\n');
    let size: usize = cells.iter().map(Vec::len).sum();
    if legacy {
        b.extend_from_slice(format!("LINES {} {}\n", cells.len(), size + cells.len()).as_bytes());
        let raw: Vec<i64> = cells
            .iter()
            .flat_map(|c| std::iter::once(c.len() as i64).chain(c.iter().copied()))
            .collect();
        ints(&mut b, &raw, false);
    } else {
        b.extend_from_slice(
            format!("LINES {} {size}\nOFFSETS vtktypeint64\n", cells.len() + 1).as_bytes(),
        );
        let mut off = vec![0i64];
        for c in cells {
            off.push(off.last().unwrap() + c.len() as i64);
        }
        ints(&mut b, &off, true);
        b.extend_from_slice(b"CONNECTIVITY vtktypeint64\n");
        ints(&mut b, &cells.concat(), true);
    }
    b.extend_from_slice(tail);
    b
}

/// Big-endian `f32`s (a binary VTK array's data) and a newline.
fn be(vs: &[f32]) -> Vec<u8> {
    let mut b: Vec<u8> = vs.iter().flat_map(|v| v.to_be_bytes()).collect();
    b.push(b'\n');
    b
}

/// VTK files whose lines do not take the points in order (gathered, a point used twice and
/// one dropped, an empty line), with vertex cells before the lines, per-point and per-line
/// arrays (a radius among them, FIELD arrays, binary colour bytes), in both encodings and
/// both cell layouts: converted, they are the loaded files, bit for bit.
#[test]
fn vtk_files_gathered_or_in_place_convert_as_they_load() {
    let d = out_dir("streamed-vtk");
    let points: Vec<[f32; 3]> = (0..7)
        .map(|i| [i as f32, (i * i) as f32 * 0.5, 1.0 - i as f32])
        .collect();
    let gathered = vec![vec![3, 0], vec![], vec![2, 4, 4, 6], vec![5]];
    let in_place = vec![vec![0, 1, 2], vec![], vec![3, 4, 5, 6]];
    let radius = [0.25, -1.0, 0.5, 0.875, 0.125, 0.75, f32::NAN];
    let fa = [0.1, 0.9, 0.4, 0.3, 0.8, 0.2, 0.6];
    let mut compared = 0;
    for binary in [false, true] {
        for legacy in [true, false] {
            for cells in [&gathered, &in_place] {
                let n = cells.len();
                // One vertex cell before the lines: CELL_DATA lists it first.
                let head: Vec<u8> = if binary {
                    let mut h = b"VERTICES 1 2\n".to_vec();
                    h.extend(1i32.to_be_bytes());
                    h.extend(0i32.to_be_bytes());
                    h.push(b'\n');
                    h
                } else {
                    b"VERTICES 1 2\n1 0\n".to_vec()
                };
                let line_vals: Vec<f32> = (0..=n).map(|k| 10.0 + k as f32).collect();
                let mut tail = Vec::new();
                let arr = |t: &mut Vec<u8>, vs: &[f32]| {
                    if binary {
                        t.extend(be(vs));
                    } else {
                        let s: Vec<String> = vs.iter().map(|v| v.to_string()).collect();
                        t.extend(format!("{}\n", s.join(" ")).into_bytes());
                    }
                };
                tail.extend(
                    format!(
                        "POINT_DATA {}\nSCALARS fa float\nLOOKUP_TABLE default\n",
                        points.len()
                    )
                    .into_bytes(),
                );
                arr(&mut tail, &fa);
                tail.extend(b"SCALARS TubeRadius float 1\nLOOKUP_TABLE default\n");
                arr(&mut tail, &radius);
                tail.extend(b"FIELD f 1\ndir 3 7 float\n");
                let dirs: Vec<f32> = (0..21).map(|k| (k as f32 * 0.37).sin()).collect();
                arr(&mut tail, &dirs);
                tail.extend(
                    format!(
                        "CELL_DATA {}\nSCALARS len float\nLOOKUP_TABLE default\n",
                        n + 1
                    )
                    .into_bytes(),
                );
                arr(&mut tail, &line_vals);
                if binary {
                    tail.extend(b"COLOR_SCALARS rgb 3\n");
                    let rgb: Vec<u8> = (0..3 * (n + 1)).map(|k| (k * 37 % 256) as u8).collect();
                    tail.extend(rgb);
                    tail.push(b'\n');
                }
                let path = d.join(format!("v{binary}{legacy}{}.vtk", cells.len()));
                std::fs::write(
                    &path,
                    vtk_file(binary, legacy, &head, &points, cells, &tail),
                )
                .unwrap();
                let l = load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(
                    l.attributes.len() >= 4,
                    "{:?}",
                    l.attributes.iter().map(|a| &a.name).collect::<Vec<_>>()
                );
                for (k, rule) in RULES.iter().enumerate() {
                    let what = format!("{} rule {k}", path.display());
                    assert_converts_as_loaded(&path, &l, &d.join("v.gtubes"), rule, &what);
                    compared += 1;
                }
                let (s, m) = convert(&path, &d.join("v.gtubes"), &PointRule::default());
                assert_eq!(s.radius_from.as_deref(), Some("TubeRadius"));
                // Where the radius array is negative or NaN the default radius stays.
                let first = if std::ptr::eq(cells, &gathered) { 3 } else { 0 };
                assert_eq!(m.spheres()[0].radius, radius[first]);
                if std::ptr::eq(cells, &gathered) {
                    assert!(
                        s.warnings
                            .iter()
                            .any(|w| w.contains("1 points belong to no line")),
                        "{:?}",
                        s.warnings
                    );
                }
                assert!(
                    s.warnings
                        .iter()
                        .any(|w| w.contains("1 lines without points")),
                    "{:?}",
                    s.warnings
                );
                assert!(
                    s.warnings
                        .iter()
                        .any(|w| w.contains("VERTICES cells are not lines")),
                    "{:?}",
                    s.warnings
                );
            }
        }
    }
    assert_eq!(compared, 24);
}

/// Broken VTK files give the loader's errors, from the header walk or from the lines' and
/// arrays' checks, and leave nothing behind.
#[test]
fn broken_vtk_files_give_the_loaders_errors() {
    let d = out_dir("streamed-vtk-errors");
    let pts: Vec<[f32; 3]> = (0..4).map(|i| [i as f32, 0.0, 0.0]).collect();
    let ok = vec![vec![0, 1], vec![2, 3]];
    let h = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\n";
    let cases: Vec<(&str, Vec<u8>)> = vec![
        (
            "range.vtk",
            vtk_file(false, true, b"", &pts, &[vec![0, 7]], b""),
        ),
        (
            "neg.vtk",
            vtk_file(true, false, b"", &pts, &[vec![0, -1]], b""),
        ),
        (
            "nan.vtk",
            vtk_file(
                true,
                false,
                b"",
                &[[0.0; 3], [f32::NAN, 0.0, 0.0]],
                &[vec![1, 0]],
                b"",
            ),
        ),
        (
            "inf.vtk",
            format!("{h}POINTS 2 float\n0 0 0 1e39 0 0\nLINES 1 3\n2 0 1\n").into_bytes(),
        ),
        (
            "rows.vtk",
            vtk_file(
                false,
                true,
                b"",
                &pts,
                &ok,
                b"POINT_DATA 3\nSCALARS a float\n1 2 3\n",
            ),
        ),
        (
            "cellrows.vtk",
            vtk_file(
                false,
                false,
                b"",
                &pts,
                &ok,
                b"CELL_DATA 3\nSCALARS a float\n1 2 3\n",
            ),
        ),
        (
            "token.vtk",
            vtk_file(
                false,
                true,
                b"",
                &pts,
                &ok,
                b"POINT_DATA 4\nSCALARS a float\n1 2 x 4\n",
            ),
        ),
        (
            "short.vtk",
            vtk_file(
                true,
                false,
                b"",
                &pts,
                &ok,
                b"POINT_DATA 4\nSCALARS a float\n\0\0",
            ),
        ),
        (
            "count.vtk",
            format!("{h}POINTS 2 float\n0 0 0 1 0 0\nLINES 1 3\n5 0 1\n").into_bytes(),
        ),
        (
            "nopoints.vtk",
            format!("{h}LINES 1 3\n2 0 1\n").into_bytes(),
        ),
        (
            "nolines.vtk",
            format!("{h}POINTS 2 float\n0 0 0 1 0 0\n").into_bytes(),
        ),
        (
            "grid.vtk",
            "# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\n".into(),
        ),
        (
            "offsets.vtk",
            format!(
                "{h}POINTS 2 float\n0 0 0 1 0 0\nLINES 2 2\nOFFSETS vtktypeint64\n0 3\n{}",
                "CONNECTIVITY vtktypeint64\n0 1\n"
            )
            .into_bytes(),
        ),
        (
            "unused.vtk",
            vtk_file(false, false, b"", &pts, &[vec![2, 3]], b""),
        ),
    ];
    for (name, bytes) in cases {
        let path = d.join(name);
        std::fs::write(&path, &bytes).unwrap();
        let out = d.join(format!("{name}.gtubes"));
        if let Some((l, s, m)) = load_and_convert(&path, &out, name) {
            assert_eq!(s.warnings, l.warnings, "{name}");
            assert_eq!(bits(m.spheres()), bits(l.tubes.points()), "{name}");
            assert!(name == "unused.vtk", "{name}: loads");
        }
        let _ = std::fs::remove_file(&out);
    }
}

#[test]
fn broken_inputs_give_the_loaders_errors_and_no_output() {
    let d = out_dir("streamed-errors");
    let ok = |i: i32| (i as f32, 0.0, 0.0, 0.5, i - 1);
    let nan = f32::NAN;
    let inf = [f32::INFINITY; 3];
    let brk = [nan; 3];
    let line2 = || vec![[0.0, 0.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.2]];
    let cases: Vec<(&str, Vec<u8>)> = vec![
        (
            "nan.tubes",
            tubes_file(&[ok(0), (1.0, nan, 0.0, 0.5, 0)], &[]),
        ),
        (
            "negr.tubes",
            tubes_file(&[ok(0), (1.0, 0.0, 0.0, -1.0, 0)], &[]),
        ),
        (
            "range.tubes",
            tubes_file(&[ok(0), (1.0, 0.0, 0.0, 0.5, 7)], &[]),
        ),
        (
            "cycle.tubes",
            tubes_file(
                &[ok(0), (1.0, 0.0, 0.0, 0.5, 2), (2.0, 0.0, 0.0, 0.5, 1)],
                &[],
            ),
        ),
        (
            "self.tubes",
            tubes_file(&[ok(0), (1.0, 0.0, 0.0, 0.5, 1)], &[]),
        ),
        (
            "short.tubes",
            tubes_file(&[ok(0), ok(1)], &[]).split_at(40).0.to_vec(),
        ),
        ("empty.tubes", tubes_file(&[], &[])),
        ("trailing.tubes", tubes_file(&[ok(0), ok(1)], &[1, 2, 3])),
        (
            "nan.tck",
            tck_file(&[[0.0; 3], [1.0, inf[0], 0.0], brk, inf], &[]),
        ),
        (
            "partial.tck",
            tck_file(&[[0.0; 3], [1.0, 0.0, 0.0]], &[0, 0, 0, 0]),
        ),
        ("empty.tck", tck_file(&[brk, inf], &[])),
        ("open.tck", tck_file(&[[0.0; 3], [1.0, 0.0, 0.0]], &[])),
        (
            "cut.trk",
            trk_file("fa", &[line2()], &[]).split_at(1030).0.to_vec(),
        ),
        (
            "neg.trk",
            trk_file("fa", &[line2()], &(-3i32).to_le_bytes()),
        ),
        (
            "nan.trk",
            trk_file("fa", &[vec![[0.0; 4], [1.0, nan, 0.0, 0.0]]], &[]),
        ),
        ("empty.trk", trk_file("fa", &[vec![], vec![]], &[])),
        ("extra.trk", trk_file("fa", &[line2()], &[9, 9])),
        (
            "dup.swc",
            b"1 1 0 0 0 1 -1\n2 3 1 0 0 1 1\n1 3 2 0 0 1 2\n".to_vec(),
        ),
        (
            "sparsedup.swc",
            b"1000000000 1 0 0 0 1 -1\n5 3 1 0 0 1 1000000000\n5 3 2 0 0 1 5\n".to_vec(),
        ),
        (
            "cycle.swc",
            b"1 1 0 0 0 1 3\n2 3 1 0 0 1 1\n3 3 2 0 0 1 2\n".to_vec(),
        ),
        ("nan.swc", b"1 1 0 0 0 1 -1\n2 3 nan 0 0 1 1\n".to_vec()),
        ("negr.swc", b"1 1 0 0 0 1 -1\n2 3 1 0 0 -1 1\n".to_vec()),
        ("missing.swc", b"1 1 0 0 0 1 -1\n2 3 1 0 0 1 9\n".to_vec()),
        ("cols.swc", b"1 1 0 0 0 1 -1\n2 3 1 0 0\n".to_vec()),
        ("cr.swc", b"1 1 0 0 0 1 -1\r2 3 1 0 0 1 1\r".to_vec()),
        ("empty.swc", b"# a header and nothing else\n".to_vec()),
        ("many.swc", many_missing()),
        ("late.swc", late_nan(true)),
        ("range.txt", b"0 0 0 1 -1\n1 0 0 1 5\n".to_vec()),
        ("cycle.txt", b"0 0 0 1 -1\n1 0 0 1 2\n2 0 0 1 1\n".to_vec()),
        ("nan.txt", b"0 0 0 1 -1\n1 inf 0 1 0\n".to_vec()),
        ("cols.txt", b"0 0 0 1 -1 7\n".to_vec()),
        ("empty.txt", b"\n# nothing\n".to_vec()),
        ("late.txt", late_nan(false)),
    ];
    for (name, bytes) in cases {
        let path = d.join(name);
        std::fs::write(&path, &bytes).unwrap();
        let out = d.join(format!("{name}.gtubes"));
        if let Some((l, s, m)) = load_and_convert(&path, &out, name) {
            assert_eq!(s.warnings, l.warnings, "{name}");
            assert!(!s.warnings.is_empty(), "{name}: a warning expected");
            assert_eq!(m.parent(), l.tubes.parent(), "{name}");
        }
        // No temporary file beside the output either.
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|f| f.starts_with(&format!("{name}.gtubes")) || f.starts_with('.'))
            .collect();
        assert!(left.len() <= 1, "{name}: {left:?}");
        let _ = std::fs::remove_file(&out);
    }
    // A `.gtubes` is mapped in place, not converted.
    let native = d.join("n.gtubes");
    let l = load(&repo_root().join("tests/data/peers/neuron_500.txt")).unwrap();
    gtubes_formats::save(&native, &l).unwrap();
    assert!(StreamedInput::open(&native).unwrap().is_none());
}

/// An SWC of 150 samples whose parents no sample has: 100 warnings and a count of the rest.
fn many_missing() -> Vec<u8> {
    let mut b = b"1 1 0 0 0 1 -1\n".to_vec();
    for i in 2..152 {
        b.extend(format!("{i} 3 {i} 0 0 0.5 {}\n", 1000 + i).into_bytes());
    }
    b
}

/// A text file of 300,000 points (more than a piece) with a NaN near the end.
fn late_nan(swc: bool) -> Vec<u8> {
    let mut b = Vec::new();
    for i in 0..300_000usize {
        let x = if i == 290_001 {
            "nan".to_string()
        } else {
            i.to_string()
        };
        let line = if swc {
            format!(
                "{} 3 {x} 0 0 0.5 {}\n",
                i + 1,
                if i == 0 { -1 } else { i as i64 }
            )
        } else {
            format!("{x} 0 0 0.5 {}\n", i as i64 - 1)
        };
        b.extend(line.into_bytes());
    }
    b
}

/// Mutated test files (bytes flipped or overwritten, files cut short; fixed seed): the
/// conversion gives the loader's error, or, where the file still loads, its arrays and
/// warnings, and leaves no output when it fails.
#[test]
fn mutated_files_convert_as_they_load() {
    let d = out_dir("streamed-mutated");
    let files = [
        "tck/mrtrix_test_data_tracks.tck",
        "tck/nibabel_standard.tck",
        "trk/nibabel_complex.trk",
        "trk/dipy_tracks300.trk",
        "trx/derived_trxpy_dipy_tracks300.trx",
        "trx/derived_trxpy_nibabel_complex_f16_u64.trx",
        "peers/stream_2k.tubes",
        "vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk",
        "vtk/derived_vtk9_v51_ascii_mrtrix_tracks.vtk",
        "vtk/derived_vtk9_v51_binary_mrtrix_tracks.vtk",
        "vtk/mrtrix_test_data_tckconvert_tracks-binary.vtk",
        "swc/neurom_Neuron.swc",
        "swc/morphio_simple.swc",
        "peers/neuron_500.txt",
        "peers/y_branch.txt",
    ];
    let mut rng = gtubes_testkit::Rng::new(0x005e_ed15);
    let (mut errors, mut loads) = (0, 0);
    for rel in files {
        let src = std::fs::read(repo_root().join("tests/data").join(rel)).unwrap();
        let ext = rel.rsplit('.').next().unwrap();
        for k in 0..60 {
            let mut b = src.clone();
            match rng.below(3) {
                0 => b.truncate(rng.below(b.len())),
                1 => {
                    for _ in 0..1 + rng.below(3) {
                        let i = rng.below(b.len());
                        b[i] ^= 1 << rng.below(8);
                    }
                }
                _ => {
                    let i = rng.below(b.len().saturating_sub(4));
                    let v: [u8; 4] = [[0xff; 4], [0; 4], [0, 0, 0xc0, 0x7f]][rng.below(3)];
                    b[i..i + 4].copy_from_slice(&v);
                }
            }
            let path = d.join(format!("m{k}.{ext}"));
            std::fs::write(&path, &b).unwrap();
            let out = d.join("m.gtubes");
            let what = format!("{rel} mutation {k}");
            let s = match StreamedInput::open(&path) {
                Ok(Some(s)) => s,
                Ok(None) => continue,
                // A header (a VTK file's sections) the loader refuses the same way.
                Err(e) => {
                    let a = load(&path).map(|_| ()).unwrap_err();
                    assert_eq!(a.to_string(), e.to_string(), "{what}");
                    errors += 1;
                    continue;
                }
            };
            match (
                load(&path),
                s.convert(&out, &PointRule::default(), &|_, _| {}),
            ) {
                (Err(a), Err(b)) => {
                    assert_eq!(a.to_string(), b.to_string(), "{what}");
                    assert!(!out.exists(), "{what}: output left behind");
                    errors += 1;
                }
                (Ok(l), Ok((st, m))) => {
                    assert_eq!(bits(m.spheres()), bits(l.tubes.points()), "{what}");
                    assert_eq!(m.parent(), l.tubes.parent(), "{what}");
                    assert_eq!(st.warnings, l.warnings, "{what}");
                    loads += 1;
                }
                (a, b) => panic!(
                    "{what}: loaded {:?}, converted {:?}",
                    a.map(|_| ()),
                    b.map(|_| ())
                ),
            }
            let _ = std::fs::remove_file(&out);
        }
    }
    assert!(
        errors > 50 && loads > 50,
        "{errors} errors, {loads} loads compared"
    );
}

/// Writes a TRX of `lines` streamlines of `per` vertices (a 10³ grid, identity
/// `VOXEL_TO_RASMM`), its members stored by `method`: vertex `i` at `position(i)`, then the
/// `dpv` members `(file name, bytes)` in order.
fn write_trx(
    path: &Path,
    method: zip::CompressionMethod,
    (lines, per): (usize, usize),
    position: impl Fn(usize) -> [f32; 3],
    dpv: &[(&str, Vec<u8>)],
) {
    use std::io::Write;
    let nv = lines * per;
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let opts = zip::write::SimpleFileOptions::default().compression_method(method);
    let header = format!(
        "{{\"DIMENSIONS\": [10, 10, 10], \"VOXEL_TO_RASMM\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],\
         [0,0,0,1]], \"NB_VERTICES\": {nv}, \"NB_STREAMLINES\": {lines}}}"
    );
    z.start_file("header.json", opts).unwrap();
    z.write_all(header.as_bytes()).unwrap();
    z.start_file("positions.3.float32", opts).unwrap();
    for i in 0..nv {
        for v in position(i) {
            z.write_all(&v.to_le_bytes()).unwrap();
        }
    }
    z.start_file("offsets.uint64", opts).unwrap();
    for k in 0..=lines {
        z.write_all(&((k * per) as u64).to_le_bytes()).unwrap();
    }
    for (name, bytes) in dpv {
        z.start_file(format!("dpv/{name}"), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap();
}

/// A TRX whose members are deflated and compress far better than 4:1 (the loader reserves
/// no more than 4× the packed size): the conversion reads its positions in whole vertices
/// all the same, and gives the loaded arrays and attribute ranges.
#[test]
fn a_deflated_trx_converts_as_it_loads() {
    let d = out_dir("streamed-trx-deflated");
    let (lines, per) = (1000usize, 1000usize);
    let path = d.join("deflated.trx");
    let fa: Vec<u8> = (0..lines * per)
        .flat_map(|i| ((i % 7) as f32 * 0.1).to_le_bytes())
        .collect();
    write_trx(
        &path,
        zip::CompressionMethod::Deflated,
        (lines, per),
        |i| [(i % per) as f32 * 0.5, (i / per % 4) as f32, 1.0],
        &[("fa.float32", fa)],
    );
    let l = load(&path).unwrap();
    let (s, m) = convert(&path, &d.join("deflated.gtubes"), &PointRule::default());
    assert_eq!(bits(m.spheres()), bits(l.tubes.points()));
    assert_eq!(m.parent(), l.tubes.parent());
    assert_eq!(s.lines, lines);
    assert_eq!(s.attributes.len(), 1);
    assert_eq!(s.attributes[0].range, l.attributes[0].range());
    assert_eq!(s.header, l.header);
}

/// A TRX with a per-vertex array named like a radius (stored as float16, with a negative and
/// a NaN value), and a second such array after it: the first gives the radii, as the request's
/// style takes them from the loaded file (where a value is negative or NaN the default
/// radius stays), with every rule.
#[test]
fn a_trx_radius_array_gives_the_radii() {
    let d = out_dir("streamed-trx-radius");
    let (lines, per) = (5usize, 7usize);
    let nv = lines * per;
    let path = d.join("radius.trx");
    let fa: Vec<u8> = (0..nv)
        .flat_map(|i| (i as f32 * 0.01).to_le_bytes())
        .collect();
    let radius: Vec<u8> = (0..nv)
        .flat_map(|i| {
            let r = match i {
                3 => -0.5,
                4 => f32::NAN,
                _ => 0.05 + (i % 5) as f32 * 0.01,
            };
            half::f16::from_f32(r).to_le_bytes()
        })
        .collect();
    let tube: Vec<u8> = (0..nv).flat_map(|_| 9.0f32.to_le_bytes()).collect();
    write_trx(
        &path,
        zip::CompressionMethod::Stored,
        (lines, per),
        |i| [(i % per) as f32, (i / per) as f32, 0.5],
        &[
            ("fa.float32", fa),
            ("radius.float16", radius),
            ("TubeRadius.float32", tube),
        ],
    );
    let l = load(&path).unwrap();
    for (k, rule) in RULES.iter().enumerate() {
        let what = format!("radius.trx rule {k}");
        assert_converts_as_loaded(&path, &l, &d.join("r.gtubes"), rule, &what);
    }
    let (s, m) = convert(&path, &d.join("r.gtubes"), &PointRule::default());
    assert_eq!(s.radius_from.as_deref(), Some("radius"));
    let r: Vec<f32> = m.spheres().iter().map(|p| p.radius).collect();
    assert_eq!(r[0], half::f16::from_f32(0.05).to_f32());
    assert_eq!(
        r[3], r[4],
        "the default radius where the array is negative or NaN"
    );
    assert!(r[3] != r[2] && r.iter().all(|&x| x != 9.0));
}

/// The file a conversion writes has no name (Unix): at every moment of the conversion, and
/// while the result is mapped, the output's directory holds the input alone, so a build
/// killed at any point leaves nothing behind.
#[cfg(unix)]
#[test]
fn a_conversion_leaves_no_file_at_any_moment() {
    let d = out_dir("streamed-unnamed");
    let names = || -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    for rel in [
        "peers/stream_2k.tubes",
        "tck/mrtrix_test_data_tracks.tck",
        "swc/neurom_Neuron.swc",
        "vtk/derived_vtk9_v51_binary_mrtrix_tracks.vtk",
    ] {
        let src = repo_root().join("tests/data").join(rel);
        let name = src.file_name().unwrap().to_string_lossy().into_owned();
        let input = d.join(&name);
        std::fs::copy(&src, &input).unwrap();
        let seen = std::cell::Cell::new(0usize);
        let look = |_: u64, _: u64| {
            assert_eq!(
                names(),
                std::slice::from_ref(&name),
                "{rel}: during the conversion"
            );
            seen.set(seen.get() + 1);
        };
        let s = StreamedInput::open(&input).unwrap().expect("streamable");
        let (_, m) = s
            .convert(&d.join("out.gtubes"), &PointRule::default(), &look)
            .unwrap();
        assert!(
            seen.get() >= 3,
            "{rel}: progress heard {} times",
            seen.get()
        );
        assert_eq!(names(), std::slice::from_ref(&name), "{rel}: while mapped");
        assert_eq!(
            m.spheres().len(),
            load(&input).unwrap().tubes.len(),
            "{rel}"
        );
        drop(m);
        std::fs::remove_file(&input).unwrap();
    }
}
