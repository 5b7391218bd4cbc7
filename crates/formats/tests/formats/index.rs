//! The brick index of `.gtubes` 1.1 (`index/chunks`): written by `save` and the streaming
//! writer, still read by a 1.0 reader (every TOC entry checked, unknown names skipped), and
//! read in parts: a part's links are exactly the brute-force set of links meeting a box, and
//! damage to a chunk or to the index is an error naming the file, the array and the byte.

use std::path::Path;

use gtubes_formats::{load, save, Attribute, ErrorKind, Loaded, Location, NativeIndex, Per};
use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};

fn out_dir(test: &str) -> std::path::PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(test);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `lines` random walks of `per` points, each starting near the last one's end (coherent in
/// file order, as neurons and assembled files are), some branching back to an earlier point of
/// their line, one predecessor after its point; with colours, types and a point attribute.
fn walks(lines: usize, per: usize, seed: u64) -> Loaded {
    let mut rng = gtubes_testkit::Rng::new(seed);
    let mut pts = Vec::new();
    let mut parent: Vec<i64> = Vec::new();
    let mut at = rng.in_box(1.0);
    for _ in 0..lines {
        at += rng.vec3();
        let first = pts.len() as i64;
        for j in 0..per {
            at += rng.vec3() * 0.3;
            pts.push(Sphere::new(at, rng.range(0.01, 0.1)));
            parent.push(if j == 0 {
                -1
            } else if j > 4 && rng.chance(0.05) {
                first + rng.below(j) as i64
            } else {
                first + j as i64 - 1
            });
        }
    }
    // A predecessor after its point: reverse the first line's second and third links.
    parent.swap(1, 2);
    parent[1] = 2;
    parent[2] = 0;
    let n = pts.len();
    let colors = (0..n).map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.25]).collect();
    let tubes = TubeSet::new(pts, &parent)
        .unwrap()
        .with_colors(colors)
        .unwrap();
    let mut l = Loaded::from_tubes(tubes);
    l.point_type = (0..n as i32).map(|i| i % 5).collect();
    l.attributes.push(Attribute {
        name: "fa".into(),
        per: Per::Point,
        components: 1,
        values: (0..n).map(|i| i as f32 * 0.001).collect(),
    });
    l
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// A reader of format 1.0 as `docs/native-format.md` specifies it (and as its NumPy reader
/// does): every header field and TOC entry checked, every array's CRC checked, unknown names
/// skipped. Returns the names and the spheres' and parents' bytes.
fn read_as_1_0(b: &[u8]) -> (Vec<String>, Vec<u8>, Vec<u8>) {
    assert_eq!(&b[..8], b"\x89GTUBES\n");
    assert_eq!(u16::from_le_bytes([b[8], b[9]]), 1, "major");
    assert_eq!(u64_at(b, 16), b.len() as u64, "file size");
    let (n, l) = (u64_at(b, 24), u64_at(b, 32));
    let (t0, count, es) = (
        u64_at(b, 40) as usize,
        u32_at(b, 48) as usize,
        u32_at(b, 52) as usize,
    );
    let mut h = crc32fast::Hasher::new();
    h.update(&b[..56]);
    h.update(&b[t0..t0 + count * es]);
    assert_eq!(h.finalize(), u32_at(b, 56), "header CRC");
    let (mut names, mut spheres, mut parent) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..count {
        let e = &b[t0 + i * es..t0 + i * es + 128];
        let len = e[..80].iter().position(|&c| c == 0).unwrap_or(80);
        let name = std::str::from_utf8(&e[..len]).unwrap().to_string();
        let dtype = &e[80..84];
        let size = match dtype {
            b"<f4\0" | b"<u4\0" | b"<i4\0" => 4,
            b"|u1\0" => 1,
            _ => panic!("{name}: dtype"),
        };
        let (comp, cnt) = (u32_at(e, 84) as u64, u64_at(e, 88));
        let (off, bl, per) = (u64_at(e, 96) as usize, u64_at(e, 104), u32_at(e, 112));
        match per {
            0 => assert_eq!(cnt, n, "{name}: count"),
            1 => assert_eq!(cnt, l, "{name}: count"),
            _ => panic!("{name}: per {per}"),
        }
        assert_eq!(bl, cnt * comp * size, "{name}: byte length");
        assert!(
            off % 64 == 0 && off + bl as usize <= b.len(),
            "{name}: offset"
        );
        let data = &b[off..off + bl as usize];
        assert_eq!(crc32fast::hash(data), u32_at(e, 116), "{name}: CRC");
        match name.as_str() {
            "spheres" => spheres = data.to_vec(),
            "parent" => parent = data.to_vec(),
            _ => {} // lines, colours, ...: known or skipped alike here
        }
        names.push(name);
    }
    (names, spheres, parent)
}

/// `save` writes the index for a set of thousands of points (format 1.1), none for a small
/// one (1.0); both load back exactly, without warnings; a 1.0 reader reads the 1.1 file.
#[test]
fn indexed_files_round_trip_and_read_as_1_0() {
    let dir = out_dir("indexed_round_trip");
    for (lines, per, indexed) in [(40, 100, true), (3, 50, false)] {
        let l = walks(lines, per, 3);
        let p = dir.join(format!("w{lines}.gtubes"));
        save(&p, &l).unwrap();
        let b = std::fs::read(&p).unwrap();
        let minor = u16::from_le_bytes([b[10], b[11]]);
        assert_eq!(minor, u16::from(indexed));
        let back = load(&p).unwrap();
        assert!(back.warnings.is_empty(), "{:?}", back.warnings);
        assert_eq!(back.tubes.points(), l.tubes.points());
        assert_eq!(back.tubes.parent(), l.tubes.parent());
        assert_eq!(back.tubes.colors(), l.tubes.colors());
        assert_eq!(back.point_type, l.point_type);
        assert_eq!(back.attributes, l.attributes);
        let (names, spheres, parent) = read_as_1_0(&b);
        assert_eq!(
            names.iter().any(|n| n == "index/chunks"),
            indexed,
            "{names:?}"
        );
        assert_eq!(spheres.len(), 16 * l.tubes.len());
        assert_eq!(parent.len(), 4 * l.tubes.len());
        // Our reader with the index unknown (as a 1.0 build of it): rename the entry, reseal;
        // it loads the same set with one warning about the unknown array.
        if indexed {
            let mut old = b.clone();
            let t0 = u64_at(&b, 40) as usize;
            let k = names.iter().position(|n| n == "index/chunks").unwrap();
            old[t0 + 128 * k..t0 + 128 * k + 12].copy_from_slice(b"unknown/thin");
            gtubes_formats::reseal_native(&mut old);
            let again = gtubes_formats::parse_native("old.gtubes", &old).unwrap();
            assert_eq!(again.tubes.points(), l.tubes.points());
            assert_eq!(again.warnings.len(), 1, "{:?}", again.warnings);
            assert!(again.warnings[0].contains("unknown/thin"));
            assert!(NativeIndex::open(&p).unwrap().is_some());
        } else {
            assert!(NativeIndex::open(&p).unwrap().is_none());
        }
    }
}

fn meets(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

/// A part's kept links are exactly the links (by `link_bounds`) meeting the box, found by
/// brute force over the whole set; the local set's links are the same spheres; reading a
/// small box reads a small share of the file; the chunk boxes' union is the set's bounds.
#[test]
fn parts_are_the_links_meeting_a_box() {
    let dir = out_dir("index_parts");
    let l = walks(60, 120, 5);
    let p = dir.join("w.gtubes");
    save(&p, &l).unwrap();
    let ix = NativeIndex::open(&p).unwrap().expect("indexed");
    let set = &l.tubes;
    let link = |i: usize| {
        let q = set.parent()[i];
        gtubes_geom::link_bounds(
            set.points()[i],
            (q != NO_PARENT).then(|| set.points()[q as usize]),
        )
    };
    let all = (0..set.len()).fold(Aabb::EMPTY, |a, i| a.union(&link(i)));
    assert_eq!(ix.bounds(), all);
    assert_eq!(ix.chunks().map(|c| c.1).sum::<u64>(), set.len() as u64);
    let c = all.center();
    let e = all.extent();
    let boxes = [
        all,
        Aabb::new(all.min, c),
        Aabb::new(c - e * 0.1, c + e * 0.1),
        Aabb::new(all.max + Vec3::splat(1.0), all.max + Vec3::splat(2.0)),
    ];
    for (k, q) in boxes.iter().enumerate() {
        let part = ix.part(|b| meets(b, q), |b| meets(b, q)).unwrap();
        let want: Vec<u32> = (0..set.len() as u32)
            .filter(|&i| meets(&link(i as usize), q))
            .collect();
        assert_eq!(&part.global[..part.kept], &want[..], "box {k}");
        for j in 0..part.kept {
            let g = part.global[j] as usize;
            assert_eq!(part.spheres[j], set.points()[g]);
            assert_eq!(part.colors[j], set.colors()[g]);
            let lp = part.parent[j];
            let gp = set.parent()[g];
            if gp == NO_PARENT {
                assert_eq!(lp, NO_PARENT);
            } else {
                assert_eq!(part.global[lp as usize], gp, "box {k}, point {g}");
            }
        }
        // A valid tube set of its own.
        TubeSet::from_indices(part.spheres.clone(), part.parent.clone()).unwrap();
        let file = ix.file_bytes();
        if k == 2 {
            assert!(
                part.touched_bytes * 3 < file,
                "{} of {file}",
                part.touched_bytes
            );
        }
        if k == 3 {
            assert_eq!(part.kept, 0);
        }
        assert!(part.touched_bytes <= file.next_multiple_of(4096));
    }
}

/// A damaged chunk, table, box or chunk count: a clear error naming the file, the array and
/// the byte offset, never a wrong part.
#[test]
fn damaged_indexes_and_chunks_give_clear_errors() {
    let dir = out_dir("index_damage");
    let l = walks(40, 100, 9);
    let p = dir.join("w.gtubes");
    save(&p, &l).unwrap();
    let good = std::fs::read(&p).unwrap();
    let t0 = u64_at(&good, 40) as usize;
    let count = u32_at(&good, 48) as usize;
    let entry = |name: &str| {
        (0..count)
            .map(|k| t0 + 128 * k)
            .find(|&e| good[e..e + name.len()] == *name.as_bytes() && good[e + name.len()] == 0)
            .unwrap()
    };
    let (sph, ixe) = (entry("spheres"), entry("index/chunks"));
    let sph_at = u64_at(&good, sph + 96) as usize;
    let ix_at = u64_at(&good, ixe + 96) as usize;
    let all = Aabb::new(Vec3::splat(-1e9), Vec3::splat(1e9));
    let run = |b: &[u8], name: &str| -> (u64, String) {
        let q = dir.join(name);
        std::fs::write(&q, b).unwrap();
        let e = match NativeIndex::open(&q) {
            Err(e) => e,
            Ok(ix) => match ix.expect("indexed").part(|b| meets(b, &all), |_| true) {
                Err(e) => e,
                Ok(_) => panic!("{name}: damage not found"),
            },
        };
        let Location::Offset(o) = e.location else {
            panic!("{name}: no offset: {e}")
        };
        let s = e.to_string();
        assert!(s.contains(name) && s.contains(&format!("byte {o}")), "{s}");
        (o, s)
    };
    // A sphere of chunk 1 changed (the whole-array CRCs resealed: only the chunk CRC knows).
    let mut b = good.clone();
    b[sph_at + 16 * 300 + 5] ^= 0x40;
    gtubes_formats::reseal_native(&mut b);
    let (o, s) = run(&b, "chunk.gtubes");
    assert!(
        s.contains("array `spheres`, chunk 1") && s.contains("checksum"),
        "{s}"
    );
    assert_eq!(o, (sph_at + 16 * 256) as u64);
    // The table's CRC.
    let mut b = good.clone();
    b[ix_at + 70] ^= 1;
    gtubes_formats::reseal_native(&mut b);
    let (_, s) = run(&b, "table.gtubes");
    assert!(s.contains("the table of array `index/chunks`"), "{s}");
    // A box that does not hold its chunk's links (table CRC resealed).
    let reseal_table = |b: &mut Vec<u8>| {
        let c = u64_at(b, ix_at + 16) as usize;
        let a = u32_at(b, ix_at + 24) as usize;
        let runs = u32_at(b, ix_at + 32) as usize;
        let rec = (64 + 4 * a).next_multiple_of(8);
        let t = rec + c * (24 + 4 * a) + 24 * runs;
        let crc = crc32fast::hash(&b[ix_at..ix_at + t]);
        b[ix_at + t..ix_at + t + 4].copy_from_slice(&crc.to_le_bytes());
        gtubes_formats::reseal_native(b);
        rec
    };
    let mut b = good.clone();
    let rec = reseal_table(&mut b);
    let max_x = ix_at + rec + 12;
    let shrunk = f32::from_le_bytes(b[max_x..max_x + 4].try_into().unwrap()) - 1.0;
    b[max_x..max_x + 4].copy_from_slice(&shrunk.to_le_bytes());
    reseal_table(&mut b);
    let (o, s) = run(&b, "box.gtubes");
    assert!(s.contains("damaged brick index: the box of chunk 0"), "{s}");
    assert_eq!(o, (ix_at + rec) as u64);
    // The chunk count.
    let mut b = good.clone();
    let c = u64_at(&b, ix_at + 16);
    b[ix_at + 16..ix_at + 24].copy_from_slice(&(c + 1).to_le_bytes());
    reseal_table(&mut b);
    let (o, s) = run(&b, "count.gtubes");
    assert!(s.contains("chunks, but"), "{s}");
    assert_eq!(o, (ix_at + 16) as u64);
    // A NaN in a chunk, the whole-array CRCs resealed: the chunk's CRC catches it first.
    let mut b = good.clone();
    b[sph_at + 16 * 10..sph_at + 16 * 10 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    gtubes_formats::reseal_native(&mut b);
    let q = dir.join("nan.gtubes");
    std::fs::write(&q, &b).unwrap();
    let ix = NativeIndex::open(&q).unwrap().unwrap();
    let e = ix
        .part(|b| meets(b, &all), |_| true)
        .err()
        .expect("chunk CRC");
    assert!(matches!(e.kind, ErrorKind::Checksum { .. }), "{e}");
}
