//! Writers and the native format: every real test file is loaded, saved as `.gtubes`, `.swc`,
//! `.tubes` and `.vtk`, and loaded again. Native and `.tubes` must give back identical bits;
//! SWC too (shortest round-trip decimals); VTK the same links as geometry (the tree cut into
//! polylines) with the radius and attributes as point and cell data. Then hostile `.gtubes`
//! files: every header and TOC field broken, each a clear error naming the byte.

use std::path::{Path, PathBuf};

use gtubes_formats::{
    load, parse_native, reseal_native, save, save_warnings, ErrorKind, Loaded, Location, Per,
};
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

/// Every file of `tests/data/{swc,trk,tck,trx,vtk,peers}` that loads.
fn real_files() -> Vec<(String, Loaded)> {
    let mut out = Vec::new();
    for sub in ["swc", "trk", "tck", "trx", "vtk", "peers"] {
        let dir = repo_root().join("tests/data").join(sub);
        let mut paths: Vec<_> = std::fs::read_dir(&dir)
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

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn sphere_bits(l: &Loaded) -> Vec<[u32; 4]> {
    let p = l.tubes.points();
    p.iter()
        .map(|s| {
            let c = s.center;
            [c.x, c.y, c.z, s.radius].map(f32::to_bits)
        })
        .collect()
}

fn same_geometry(a: &Loaded, b: &Loaded, what: &str) {
    assert_eq!(sphere_bits(a), sphere_bits(b), "{what}: spheres");
    assert_eq!(a.tubes.parent(), b.tubes.parent(), "{what}: parents");
    assert_eq!(a.lines, b.lines, "{what}: lines");
}

fn save_load(dir: &Path, file: &str, ext: &str, l: &Loaded) -> Loaded {
    let path = dir.join(format!("{}.{ext}", file.replace('/', "_")));
    save(&path, l).unwrap_or_else(|e| panic!("{file} -> .{ext}: {e}"));
    load(&path).unwrap_or_else(|e| panic!("{file} -> .{ext} -> load: {e}"))
}

#[test]
fn native_round_trip_is_exact() {
    let dir = out_dir("native_round_trip");
    let mut with_attrs = 0;
    for (file, l) in real_files() {
        let back = save_load(&dir, &file, "gtubes", &l);
        same_geometry(&l, &back, &file);
        assert_eq!(l.point_type, back.point_type, "{file}");
        assert_eq!(l.radius_is_default, back.radius_is_default, "{file}");
        assert_eq!(l.attributes.len(), back.attributes.len(), "{file}");
        for (a, b) in l.attributes.iter().zip(&back.attributes) {
            assert_eq!(
                (&a.name, a.per, a.components),
                (&b.name, b.per, b.components)
            );
            assert_eq!(bits(&a.values), bits(&b.values), "{file}: {}", a.name);
        }
        with_attrs += !l.attributes.is_empty() as usize;
        assert!(back.warnings.is_empty(), "{file}: {:?}", back.warnings);
        assert!(save_warnings(Path::new("x.gtubes"), &l).is_empty());
    }
    assert!(with_attrs >= 3, "only {with_attrs} files with attributes");
}

#[test]
fn native_keeps_colors() {
    let dir = out_dir("native_colors");
    let mut l = load(&repo_root().join("tests/data/swc/neurom_Neuron.swc")).unwrap();
    let n = l.tubes.len();
    let colors = (0..n).map(|i| [i as f32 / n as f32, 0.5, 1.0]).collect();
    l.tubes = l.tubes.with_colors(colors).unwrap();
    let back = save_load(&dir, "colors", "gtubes", &l);
    assert_eq!(back.tubes.colors(), l.tubes.colors());
    let lost = save_warnings(Path::new("x.swc"), &l);
    assert!(lost.iter().any(|w| w.contains("colours")), "{lost:?}");
}

#[test]
fn swc_and_tubes_round_trips_are_exact() {
    let dir = out_dir("swc_tubes_round_trip");
    for (file, l) in real_files() {
        let back = save_load(&dir, &file, "swc", &l);
        same_geometry(&l, &back, &format!("{file} via .swc"));
        let types = if l.point_type.is_empty() {
            vec![0; l.tubes.len()]
        } else {
            l.point_type.clone()
        };
        assert_eq!(back.point_type, types, "{file} via .swc");
        assert!(
            back.warnings.is_empty() || l.tubes.is_empty(),
            "{file}: {:?}",
            back.warnings
        );

        let back = save_load(&dir, &file, "tubes", &l);
        same_geometry(&l, &back, &format!("{file} via .tubes"));
    }
}

#[test]
fn swc_output_has_a_header_and_shortest_exact_numbers() {
    let dir = out_dir("swc_text");
    let swc = b"1 1 0.1 -2 3e-7 1e20 -1\n2 3 0 5 0 0.5 1\n3 3 1 9 0 0.25 2\n4 2 -1 9 0 0.25 2\n";
    let l = gtubes_formats::parse_swc("c.swc", swc).unwrap();
    let path = dir.join("c.swc");
    save(&path, &l).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("# written by gtubes-formats "), "{text}");
    let body: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(
        body,
        [
            "1 1 0.1 -2 3e-7 1e20 -1",
            "2 3 0 5 0 0.5 1",
            "3 3 1 9 0 0.25 2",
            "4 2 -1 9 0 0.25 2"
        ]
    );
}

/// Links as geometry: (parent centre and radius, child centre and radius), sorted.
fn links(l: &Loaded, radius: &[f32]) -> Vec<[u32; 8]> {
    let p = l.tubes.points();
    let mut v: Vec<[u32; 8]> = (0..p.len())
        .filter(|&i| l.tubes.parent()[i] != NO_PARENT)
        .map(|i| {
            let j = l.tubes.parent()[i] as usize;
            let (a, b) = (p[j].center, p[i].center);
            [a.x, a.y, a.z, radius[j], b.x, b.y, b.z, radius[i]].map(f32::to_bits)
        })
        .collect();
    v.sort_unstable();
    v
}

#[test]
fn vtk_round_trip_keeps_links_radius_and_attributes() {
    let dir = out_dir("vtk_round_trip");
    let (mut branched, mut one_to_one) = (0, 0);
    for (file, l) in real_files() {
        let back = save_load(&dir, &file, "vtk", &l);
        let what = format!("{file} via .vtk");
        let radius = back
            .attribute("radius")
            .unwrap_or_else(|| panic!("{what}: no radius"));
        assert_eq!((radius.per, radius.components), (Per::Point, 1), "{what}");
        let orig_r: Vec<f32> = l.tubes.points().iter().map(|s| s.radius).collect();
        let got = links(&back, &radius.values);
        assert_eq!(got.len(), l.tubes.stats().links, "{what}: link count");
        assert_eq!(got, links(&l, &orig_r), "{what}: links");
        let chains = (l.tubes.parent().iter().enumerate())
            .all(|(i, &p)| p == NO_PARENT || p as usize + 1 == i);
        if chains {
            // Chains stored in order: the same points in the same order, every attribute back.
            one_to_one += 1;
            let c = |x: &Loaded| -> Vec<[u32; 3]> {
                let p = x.tubes.points();
                p.iter()
                    .map(|s| s.center.to_array().map(f32::to_bits))
                    .collect()
            };
            assert_eq!(c(&back), c(&l), "{what}");
            assert_eq!(back.lines, l.lines, "{what}");
            for a in &l.attributes {
                let b = back
                    .attributes
                    .iter()
                    .find(|b| b.name == a.name && b.per == a.per)
                    .unwrap_or_else(|| panic!("{what}: attribute {} lost", a.name));
                assert_eq!(b.components, a.components, "{what}: {}", a.name);
                assert_eq!(bits(&b.values), bits(&a.values), "{what}: {}", a.name);
            }
        } else if back.lines.len() > l.lines.len() {
            branched += 1;
        }
        if !l.point_type.is_empty() {
            let t = back.attribute("point_type").expect("point_type array");
            assert_eq!(t.values.len(), back.tubes.len());
        }
    }
    assert!(
        branched >= 10 && one_to_one >= 10,
        "{branched} branched, {one_to_one} chains"
    );
}

#[test]
fn vtk_sections_repeat_the_branch_point() {
    let dir = out_dir("vtk_sections");
    // 0 - 1 - {2, 3}; 3 - 4; root 5 forks into 6, 7.
    let txt = b"0 0 0 1 -1\n1 0 0 1 0\n2 0 0 1 1\n1 1 0 1 1\n1 2 0 1 3\n9 9 9 1 -1\n9 9 8 1 5\n9 8 9 1 5\n";
    let l = gtubes_formats::parse_tubes_txt("t.txt", txt).unwrap();
    let path = dir.join("t.vtk");
    save(&path, &l).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let at = bytes.windows(6).position(|w| w == b"LINES ").unwrap();
    let line_end = at + bytes[at..].iter().position(|&b| b == b'\n').unwrap();
    assert_eq!(&bytes[at..line_end], b"LINES 5 16");
    let ints: Vec<i32> = bytes[line_end + 1..line_end + 1 + 16 * 4]
        .chunks_exact(4)
        .map(|c| i32::from_be_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(ints, [2, 0, 1, 2, 1, 2, 3, 1, 3, 4, 2, 5, 6, 2, 5, 7]);
}

#[test]
fn vtk_per_line_attributes_become_cell_data() {
    let dir = out_dir("vtk_cells");
    let l = load(&repo_root().join("tests/data/trk/nibabel_complex.trk")).unwrap();
    assert!(l.attributes.iter().any(|a| a.per == Per::Line));
    let back = save_load(&dir, "complex", "vtk", &l);
    for a in l.attributes.iter().filter(|a| a.per == Per::Line) {
        let b = back.attributes.iter().find(|b| b.name == a.name).unwrap();
        assert_eq!(b.per, Per::Line);
        assert_eq!(b.values, a.values);
    }
}

#[test]
fn save_refuses_unknown_extensions_and_bad_data() {
    let dir = out_dir("save_errors");
    let l = gtubes_formats::parse_swc("c.swc", b"1 1 0 0 0 1 -1\n2 3 0 5 0 0.5 1\n").unwrap();
    let e = save(&dir.join("c.png"), &l).unwrap_err();
    assert!(
        matches!(e.kind, ErrorKind::UnknownOutputFormat { .. }),
        "{e}"
    );
    assert!(
        e.to_string()
            .ends_with("expected .gtubes, .swc, .vtk, .tubes, .trk, .tck or .trx"),
        "{e}"
    );
    let mut bad = l.clone();
    bad.lines.clear();
    let e = save(&dir.join("c.gtubes"), &bad).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::CannotWrite(_)), "{e}");
    let mut bad = l.clone();
    bad.attributes.push(gtubes_formats::Attribute {
        name: "fa".into(),
        per: Per::Point,
        components: 1,
        values: vec![1.0],
    });
    let e = save(&dir.join("c.gtubes"), &bad).unwrap_err();
    assert!(e.to_string().contains("attribute `fa` has 1 values"), "{e}");
    assert!(!dir.join("c.gtubes").exists());
    // A failed write leaves no temporary file behind.
    let e = save(&dir.join("missing/c.gtubes"), &l).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Io(_)), "{e}");
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

// ---- Hostile .gtubes files ----

fn sample(test: &str) -> Vec<u8> {
    let dir = out_dir(test);
    let l = load(&repo_root().join("tests/data/trk/nibabel_complex.trk")).unwrap();
    let path = dir.join("complex.gtubes");
    save(&path, &l).unwrap();
    std::fs::read(path).unwrap()
}

fn put(b: &mut [u8], at: usize, v: &[u8]) {
    b[at..at + v.len()].copy_from_slice(v);
}

/// Parses `b` after resealing its checksums; returns (offset, message).
fn fail(mut b: Vec<u8>) -> (u64, String) {
    reseal_native(&mut b);
    let e = parse_native("h.gtubes", &b).expect_err("hostile file accepted");
    let Location::Offset(o) = e.location else {
        panic!("no byte offset: {e}")
    };
    let s = e.to_string();
    assert!(s.starts_with(&format!("h.gtubes: byte {o}: ")), "{s}");
    (o, s)
}

#[test]
fn hostile_native_files_give_clear_errors() {
    let good = sample("hostile_native_files_give_clear_errors");
    assert!(parse_native("h.gtubes", &good).is_ok());
    const E: usize = 64; // first TOC entry (spheres)
    let mut cases: Vec<(Vec<u8>, u64, &str)> = Vec::new();
    let mut case = |f: &dyn Fn(&mut Vec<u8>), at: usize, msg: &'static str| {
        let mut b = good.clone();
        f(&mut b);
        cases.push((b, at as u64, msg));
    };
    case(&|b| put(b, 8, &2u16.to_le_bytes()), 8, "format version 2.0");
    case(&|b| b.truncate(40), 8, "truncated");
    case(&|b| b.truncate(b.len() - 1), 16, "truncated");
    case(&|b| b.push(0), 16, "1 bytes too many");
    case(&|b| put(b, 48, &u32::MAX.to_le_bytes()), 48, "does not fit");
    case(
        &|b| put(b, 40, &(u64::MAX - 7).to_le_bytes()),
        48,
        "does not fit",
    );
    case(&|b| put(b, 52, &7u32.to_le_bytes()), 52, "TOC entry size");
    case(&|b| put(b, E, b"sph\xffres"), E, "UTF-8");
    case(&|b| put(b, E + 80, b"<f8\0"), E + 80, "unknown dtype");
    case(
        &|b| put(b, E + 84, &0u32.to_le_bytes()),
        E + 84,
        "0 components",
    );
    case(
        &|b| put(b, E + 88, &(1u64 << 62).to_le_bytes()),
        E + 88,
        "header gives",
    );
    case(
        &|b| {
            put(b, 24, &(1u64 << 62).to_le_bytes());
            for e in 0..8 {
                put(b, 64 + 128 * e + 88, &(1u64 << 62).to_le_bytes());
            }
        },
        E + 104,
        "overflows 64 bits",
    );
    case(
        &|b| put(b, E + 104, &16u64.to_le_bytes()),
        E + 104,
        "byte length 16",
    );
    case(
        &|b| put(b, E + 96, &1u64.to_le_bytes()),
        E + 96,
        "not a multiple of 64",
    );
    case(
        &|b| put(b, E + 96, &0u64.to_le_bytes()),
        E + 96,
        "outside the data area",
    );
    case(
        &|b| put(b, E + 96, &(u64::MAX - 63).to_le_bytes()),
        E + 96,
        "outside",
    );
    case(
        &|b| put(b, E + 112, &2u32.to_le_bytes()),
        E + 112,
        "`per` is 2",
    );
    case(&|b| put(b, E, b"parent\0"), E + 128, "used twice");
    case(&|b| put(b, E, b"sp\0eres"), E, "NUL-padded");
    let parent_offset = u64::from_le_bytes(good[E + 128 + 96..][..8].try_into().unwrap());
    case(
        &|b| put(b, E + 96, &parent_offset.to_le_bytes()),
        E + 128 + 96,
        "overlaps",
    );
    case(&|b| put(b, E, b"sphered"), 48, "no `spheres` array");
    for (b, at, msg) in cases {
        let (o, s) = fail(b);
        assert!(s.contains(msg), "want {msg:?}: {s}");
        assert_eq!(o, at, "{s}");
    }
}

#[test]
fn damaged_native_files_fail_their_checksums() {
    let good = sample("damaged_native_files_fail_their_checksums");
    let mut b = good.clone();
    b[64 + 120] ^= 1; // a reserved field of the first TOC entry
    let e = parse_native("d.gtubes", &b).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Checksum { .. }), "{e}");
    let mut b = good.clone();
    let last = b.len() - 1;
    b[last] ^= 0x40; // inside the last array
    let e = parse_native("d.gtubes", &b).unwrap_err();
    assert!(e.to_string().contains("the file is damaged"), "{e}");
    assert!(matches!(e.location, Location::Offset(o) if o > 64), "{e}");
}

#[test]
fn native_tube_errors_and_unknown_arrays() {
    let good = sample("native_tube_errors_and_unknown_arrays");
    let sph = u64::from_le_bytes(good[64 + 96..][..8].try_into().unwrap()) as usize;
    // A NaN radius in point 2.
    let mut b = good.clone();
    put(&mut b, sph + 2 * 16 + 12, &f32::NAN.to_le_bytes());
    reseal_native(&mut b);
    let e = parse_native("t.gtubes", &b).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.gtubes: point 2: radius is NaN or infinite"
    );
    // A parent cycle: point 0 (a root) becomes its own parent.
    let par = u64::from_le_bytes(good[64 + 128 + 96..][..8].try_into().unwrap()) as usize;
    let mut b = good.clone();
    put(&mut b, par, &0u32.to_le_bytes());
    reseal_native(&mut b);
    let e = parse_native("t.gtubes", &b).unwrap_err();
    assert!(e.to_string().contains("cycle"), "{e}");
    // An array from a later minor version is skipped with a warning.
    let mut b = good.clone();
    let last = 64 + 128 * (u32::from_le_bytes(good[48..52].try_into().unwrap()) as usize - 1);
    put(
        &mut b,
        last,
        b"future\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0",
    );
    reseal_native(&mut b);
    let l = parse_native("t.gtubes", &b).unwrap();
    assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
    assert!(
        l.warnings[0].contains("array `future` is unknown"),
        "{:?}",
        l.warnings
    );
}

#[test]
fn load_dispatches_gtubes_by_magic_and_extension() {
    let dir = out_dir("dispatch");
    let good = sample("load_dispatches_gtubes_by_magic_and_extension");
    let odd = dir.join("complex.dat");
    std::fs::write(&odd, &good).unwrap();
    assert_eq!(
        load(&odd).unwrap().tubes.len(),
        parse_native("x", &good).unwrap().tubes.len()
    );
    let e = load(&dir.join("nothing.xyz")).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Io(_)), "{e}");
    let plain = dir.join("plain.xyz");
    std::fs::write(&plain, b"hello").unwrap();
    let e = load(&plain).unwrap_err();
    assert!(e.to_string().contains("expected .gtubes, .swc"), "{e}");
    let fake = dir.join("fake.gtubes");
    std::fs::write(&fake, b"1 2 3").unwrap();
    let e = load(&fake).unwrap_err();
    assert!(
        matches!(e.kind, ErrorKind::BadMagic { format: ".gtubes" }),
        "{e}"
    );
}

/// A `.gtubes` file used in place (`MappedNative`, what `gtubes build` reads a billion links
/// with) gives the loader's arrays, borrowed from the map, and every damage the loader refuses
/// (truncation, a bad checksum, a broken header or TOC field, NaN, a negative radius, a
/// predecessor out of range, a cycle, a NaN colour, a wrong `lines` array) is the same error,
/// word for word, with the same byte offset or point.
#[test]
fn mapped_native_files_check_as_the_loader_does() {
    use gtubes_formats::{MappedColors, MappedNative};
    let dir = out_dir("mapped_native");
    let good = sample("mapped_native_files_check_as_the_loader_does");
    let colored = {
        let l = load(&repo_root().join("tests/data/trk/nibabel_complex.trk")).unwrap();
        let n = l.tubes.len();
        let c = (0..n).map(|i| [i as f32 / n as f32, 0.5, 0.25]).collect();
        let l = Loaded {
            tubes: l.tubes.clone().with_colors(c).unwrap(),
            ..l
        };
        let p = dir.join("colored.gtubes");
        save(&p, &l).unwrap();
        std::fs::read(p).unwrap()
    };
    let path = dir.join("m.gtubes");
    for bytes in [&good, &colored] {
        std::fs::write(&path, bytes).unwrap();
        let l = load(&path).unwrap();
        let m = MappedNative::open(&path).unwrap().expect("a .gtubes maps");
        assert_eq!(m.spheres(), l.tubes.points());
        assert_eq!(m.parent(), l.tubes.parent());
        assert_eq!(m.point_type(), &l.point_type[..]);
        assert_eq!(m.lines(), l.lines.len());
        assert_eq!(m.radius_is_default(), l.radius_is_default);
        assert_eq!(m.warnings(), &l.warnings[..]);
        let c = m.colors();
        assert_eq!(c.len(), l.tubes.colors().len());
        assert!((0..c.len()).all(|i| c.get(i) == l.tubes.colors()[i]));
        assert!(bytes == &good || matches!(c, MappedColors::Linear(_)));
        let attrs = m.attributes();
        assert_eq!(attrs.len(), l.attributes.len());
        assert!(!attrs.is_empty());
        for (a, b) in attrs.iter().zip(&l.attributes) {
            assert_eq!(
                (a.name, a.per, a.components),
                (&b.name[..], b.per, b.components)
            );
            assert_eq!(a.values, &b.values[..]);
        }
    }
    let plain = dir.join("plain.swc");
    std::fs::write(&plain, "1 1 0 0 0 1 -1\n").unwrap();
    assert!(MappedNative::open(&plain).unwrap().is_none());

    let off = |b: &[u8], e: usize| {
        u64::from_le_bytes(b[64 + 128 * e + 96..][..8].try_into().unwrap()) as usize
    };
    let (sph, par) = (off(&good, 0), off(&good, 1));
    let n = u64::from_le_bytes(good[24..32].try_into().unwrap()) as u32;
    let mut damaged: Vec<(Vec<u8>, bool, &str)> = Vec::new();
    let mut case = |base: &[u8], f: &dyn Fn(&mut Vec<u8>), reseal: bool, want: &'static str| {
        let mut b = base.to_vec();
        f(&mut b);
        damaged.push((b, reseal, want));
    };
    case(&good, &|b| b.truncate(b.len() - 100), false, "truncated");
    case(&good, &|b| b.truncate(40), false, "truncated");
    case(&good, &|b| b[sph + 5] ^= 0x10, false, "array `spheres`");
    case(&good, &|b| b[par + 4] ^= 0x01, false, "array `parent`");
    case(
        &good,
        &|b| b[64 + 120] ^= 1,
        false,
        "header and table of contents",
    );
    case(
        &good,
        &|b| {
            let l = b.len();
            b[l - 1] ^= 0x40
        },
        false,
        "damaged",
    );
    case(
        &good,
        &|b| put(b, sph + 3 * 16 + 4, &f32::NAN.to_le_bytes()),
        true,
        "position is NaN",
    );
    case(
        &good,
        &|b| put(b, sph + 2 * 16 + 12, &(-1.0f32).to_le_bytes()),
        true,
        "negative radius",
    );
    case(
        &good,
        &|b| put(b, par + 4 * 7, &(n + 5).to_le_bytes()),
        true,
        "out of range",
    );
    case(&good, &|b| put(b, par, &0u32.to_le_bytes()), true, "cycle");
    case(
        &good,
        &|b| {
            put(b, par + 4, &2u32.to_le_bytes());
            put(b, par + 8, &1u32.to_le_bytes())
        },
        true,
        "cycle",
    );
    case(
        &good,
        &|b| put(b, 64 + 96, &1u64.to_le_bytes()),
        true,
        "not a multiple of 64",
    );
    case(
        &good,
        &|b| put(b, 32, &7u64.to_le_bytes()),
        true,
        "header gives 7 lines",
    );
    let find = |b: &[u8], name: &[u8]| {
        (0..u32::from_le_bytes(b[48..52].try_into().unwrap()) as usize)
            .find(|&e| b[64 + 128 * e..].starts_with(name))
            .map(|e| off(b, e))
            .expect("the array")
    };
    let lines = find(&good, b"lines\0");
    case(
        &good,
        &|b| put(b, lines, &1u32.to_le_bytes()),
        true,
        "array `lines` is not the list of roots",
    );
    let col = find(&colored, b"colors\0");
    case(
        &colored,
        &|b| put(b, col + 12 * 5 + 4, &f32::INFINITY.to_le_bytes()),
        true,
        "colour is NaN or infinite",
    );
    for (k, (mut b, reseal, msg)) in damaged.into_iter().enumerate() {
        if reseal {
            reseal_native(&mut b);
        }
        std::fs::write(&path, &b).unwrap();
        let want = load(&path).expect_err("damaged file loaded").to_string();
        let got = match MappedNative::open(&path) {
            Err(e) => e.to_string(),
            Ok(m) => panic!(
                "case {k}: mapped open accepted it ({} points)",
                m.unwrap().points()
            ),
        };
        assert_eq!(got, want, "case {k}");
        assert!(want.contains(msg), "case {k}: want {msg:?}: {want}");
        assert!(want.starts_with(&path.display().to_string()), "{want}");
    }
}
