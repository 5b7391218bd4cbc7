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
    let mut files: Vec<PathBuf> = ["tck", "trk", "trx"]
        .iter()
        .flat_map(|d| std::fs::read_dir(repo_root().join("tests/data").join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files.push(repo_root().join("tests/data/peers/stream_2k.tubes"));
    let rules = [
        PointRule::default(),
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
    let mut compared = 0;
    for path in &files {
        let Ok(l) = load(path) else { continue };
        for (k, rule) in rules.iter().enumerate() {
            let out = d.join(format!("k{k}.gtubes"));
            let (s, m) = convert(path, &out, rule);
            let (pts, colors) = expected(&l, rule);
            let what = format!("{} rule {k}", path.display());
            assert_eq!(bits(m.spheres()), bits(&pts), "{what}");
            assert_eq!(m.parent(), l.tubes.parent(), "{what}");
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
            let from = radius_attribute(&l).filter(|_| rule.radius.is_none());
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
            compared += 1;
        }
    }
    // The 8 loadable .tck test files, the .trk and .trx ones and the .tubes, three rules each.
    assert!(compared >= 51, "{compared} conversions compared");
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
    ];
    for (name, bytes) in cases {
        let path = d.join(name);
        std::fs::write(&path, &bytes).unwrap();
        let out = d.join(format!("{name}.gtubes"));
        let loaded = load(&path);
        let streamed = StreamedInput::open(&path).and_then(|s| {
            s.expect("streamable")
                .convert(&out, &PointRule::default(), &|_, _| {})
        });
        match (loaded, streamed) {
            (Err(a), Err(b)) => {
                assert_eq!(a.to_string(), b.to_string(), "{name}");
                assert!(!out.exists(), "{name}: output left behind");
            }
            (Ok(l), Ok((s, m))) => {
                assert_eq!(s.warnings, l.warnings, "{name}");
                assert!(!s.warnings.is_empty(), "{name}: a warning expected");
                assert_eq!(m.parent(), l.tubes.parent(), "{name}");
            }
            (a, b) => panic!(
                "{name}: loaded {:?}, streamed {:?}",
                a.map(|_| ()),
                b.map(|_| ())
            ),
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
    // Other formats are not streamed.
    let swc = repo_root().join("tests/data/peers/neuron_500.txt");
    assert!(StreamedInput::open(&swc).unwrap().is_none());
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
            let Ok(Some(s)) = StreamedInput::open(&path) else {
                continue;
            };
            let what = format!("{rel} mutation {k}");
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

/// A TRX whose members are deflated and compress far better than 4:1 (the loader reserves
/// no more than 4× the packed size): the conversion reads its positions in whole vertices
/// all the same, and gives the loaded arrays and attribute ranges.
#[test]
fn a_deflated_trx_converts_as_it_loads() {
    use std::io::Write;
    let d = out_dir("streamed-trx-deflated");
    let (lines, per) = (1000usize, 1000usize);
    let nv = lines * per;
    let path = d.join("deflated.trx");
    let mut z = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let header = format!(
        "{{\"DIMENSIONS\": [10, 10, 10], \"VOXEL_TO_RASMM\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],\
         [0,0,0,1]], \"NB_VERTICES\": {nv}, \"NB_STREAMLINES\": {lines}}}"
    );
    z.start_file("header.json", opts).unwrap();
    z.write_all(header.as_bytes()).unwrap();
    z.start_file("positions.3.float32", opts).unwrap();
    for i in 0..nv {
        let t = (i % per) as f32 * 0.5;
        for v in [t, (i / per % 4) as f32, 1.0] {
            z.write_all(&v.to_le_bytes()).unwrap();
        }
    }
    z.start_file("offsets.uint64", opts).unwrap();
    for k in 0..=lines {
        z.write_all(&((k * per) as u64).to_le_bytes()).unwrap();
    }
    z.start_file("dpv/fa.float32", opts).unwrap();
    for i in 0..nv {
        z.write_all(&((i % 7) as f32 * 0.1).to_le_bytes()).unwrap();
    }
    z.finish().unwrap();
    let l = load(&path).unwrap();
    let (s, m) = convert(&path, &d.join("deflated.gtubes"), &PointRule::default());
    assert_eq!(bits(m.spheres()), bits(l.tubes.points()));
    assert_eq!(m.parent(), l.tubes.parent());
    assert_eq!(s.lines, lines);
    assert_eq!(s.attributes.len(), 1);
    assert_eq!(s.attributes[0].range, l.attributes[0].range());
    assert_eq!(s.header, l.header);
}
