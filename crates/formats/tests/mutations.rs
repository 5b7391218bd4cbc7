//! Deterministic mutation testing of every parser: bit flips, byte overwrites with boundary
//! values, truncations, insertions and deletions of the real test files. Each parse must return
//! (Ok or a `FormatError`), never panic, and never make an allocation far larger than its input.
//!
//! A stand-in for `fuzz/` (cargo-fuzz needs nightly and is not run in CI): same targets, fixed
//! seed, a few thousand inputs per parser. One `#[test]`, so the allocation counter below sees
//! one parse at a time.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use gtubes_formats::{
    parse_native, parse_swc, parse_tck, parse_trk, parse_trx, parse_tubes_bin, parse_tubes_txt,
    parse_volume, parse_vtk, reseal_native, FormatError, Loaded,
};

/// Records the largest single allocation since the last reset.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LARGEST.fetch_max(new, Ordering::Relaxed);
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

type Parser = fn(&str, &[u8]) -> Result<(), FormatError>;

/// A parser with its output dropped, so tube and mesh readers share the loop.
macro_rules! drop_ok {
    ($f:path) => {{
        fn f(n: &str, b: &[u8]) -> Result<(), FormatError> {
            $f(n, b).map(|_| ())
        }
        f as Parser
    }};
}

fn repo_root() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("../..")
}

/// Fixed seed (below), so every run tries the same inputs.
use gtubes_testkit::Rng;

fn mutate(rng: &mut Rng, src: &[u8]) -> Vec<u8> {
    let mut b = src.to_vec();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let at = rng.below(b.len() + 1);
        match rng.below(7) {
            0 if !b.is_empty() => {
                let i = at.min(b.len() - 1);
                b[i] ^= 1 << rng.below(8);
            }
            1 if !b.is_empty() => {
                // Boundary values, where headers keep their counts and sizes.
                let v: [u8; 4] = match rng.below(4) {
                    0 => [0xff; 4],
                    1 => [0; 4],
                    2 => [0x7f, 0xff, 0xff, 0xff],
                    _ => [0xff, 0xff, 0xff, 0x7f],
                };
                for (k, x) in v.iter().enumerate() {
                    if let Some(y) = b.get_mut(at + k) {
                        *y = *x;
                    }
                }
            }
            2 => b.truncate(at),
            3 => {
                let n = 1 + rng.below(16);
                let ins: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
                b.splice(at..at, ins);
            }
            4 => {
                let end = (at + 1 + rng.below(32)).min(b.len());
                b.drain(at.min(end)..end);
            }
            5 => {
                // Text-format tokens that exercise other branches.
                let toks: [&[u8]; 8] = [
                    b"nan",
                    b"-1",
                    b"1e40",
                    b"\n",
                    b" ",
                    b"99999999999",
                    b"END\n",
                    b"#",
                ];
                let t = toks[rng.below(toks.len())];
                b.splice(at..at, t.iter().copied());
            }
            _ if !b.is_empty() => {
                let i = at.min(b.len() - 1);
                b[i] = rng.next_u64() as u8;
            }
            _ => {}
        }
    }
    b
}

fn files(sub: &str) -> Vec<(String, Vec<u8>)> {
    let dir = repo_root().join("tests/data").join(sub);
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| std::fs::metadata(p).unwrap().len() <= 200_000)
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    out.sort();
    out
}

/// `.gtubes` versions of a few real files (with attributes, branches, several lines), written
/// by `save`: the native format has no third-party files.
fn native_files() -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("mutations");
    std::fs::create_dir_all(&dir).unwrap();
    let sources = [
        "trk/nibabel_complex.trk",
        "swc/neurom_Neuron.swc",
        "tck/nibabel_standard.tck",
        "vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk",
    ];
    let mut out = Vec::new();
    for src in sources {
        let l = gtubes_formats::load(&repo_root().join("tests/data").join(src)).unwrap();
        let path = dir.join(src.replace('/', "_") + ".gtubes");
        gtubes_formats::save(&path, &l).unwrap();
        out.push((path.display().to_string(), std::fs::read(&path).unwrap()));
    }
    out
}

/// The native parser after the mutation's checksums are recomputed, so mutations reach the
/// checks behind the CRCs instead of all failing them.
fn parse_native_resealed(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let mut b = bytes.to_vec();
    reseal_native(&mut b);
    parse_native(name, &b)
}

#[test]
fn mutated_real_files_never_panic_or_balloon() {
    use gtubes_formats::mesh::{parse_gifti, parse_vtk_mesh};
    let targets: [(&str, &str, Parser, usize); 11] = [
        ("swc", "swc", drop_ok!(parse_swc), 3000),
        ("peers", ".tubes", drop_ok!(parse_tubes_bin), 2000),
        ("peers", ".txt", drop_ok!(parse_tubes_txt), 2000),
        ("trk", "", drop_ok!(parse_trk), 3000),
        ("tck", "", drop_ok!(parse_tck), 3000),
        ("trx", "", drop_ok!(parse_trx), 3000),
        ("vtk", "", drop_ok!(parse_vtk), 3000),
        ("native", "", drop_ok!(parse_native), 2000),
        ("native", "", drop_ok!(parse_native_resealed), 4000),
        ("mesh", ".vtk", drop_ok!(parse_vtk_mesh), 2000),
        ("mesh", ".gii", drop_ok!(parse_gifti), 2000),
    ];
    let mut rng = Rng::new(0x9E37_79B9_7F4A_7C15);
    for (sub, suffix, parse, total) in targets {
        let all = if sub == "native" {
            native_files()
        } else {
            files(sub)
        };
        let inputs: Vec<_> = all
            .into_iter()
            .filter(|(n, _)| n.ends_with(suffix))
            .collect();
        assert!(!inputs.is_empty(), "no {sub}/*{suffix} files");
        let per_file = total / inputs.len() + 1;
        let (mut ok, mut err) = (0, 0);
        for (name, src) in &inputs {
            for _ in 0..per_file {
                let input = mutate(&mut rng, src);
                LARGEST.store(0, Ordering::Relaxed);
                let result = parse(name, &input);
                let largest = LARGEST.load(Ordering::Relaxed);
                // Points become 16-byte spheres (plus parents), so output may be a small
                // multiple of the input; anything past this bound comes from a header number.
                let bound = 64 * input.len() + (1 << 20);
                assert!(
                    largest <= bound,
                    "{name}: a {largest}-byte allocation for {} input bytes",
                    input.len()
                );
                match result {
                    Ok(_) => ok += 1,
                    Err(e) => {
                        assert!(e.to_string().starts_with(name.as_str()), "{e}");
                        err += 1;
                    }
                }
            }
        }
        eprintln!("{sub}/*{suffix}: {ok} parsed, {err} rejected");
        assert!(ok + err >= total);
    }
}

/// The volume files (NIfTI plain and gunzipped, .mif, a VTK STRUCTURED_POINTS file written
/// here), mutated as plain bytes; one mutant in four is gzipped again, so the bounded
/// decompression sees damaged contents too (a damaged gzip stream itself is the unit tests').
#[test]
fn mutated_volume_files_never_panic_or_balloon() {
    use std::io::{Read, Write};
    let mut inputs: Vec<(String, Vec<u8>)> = files("nifti")
        .into_iter()
        .chain(files("mif"))
        .chain(files("vtk_volume"))
        .filter(|(n, _)| {
            [".nii", ".nii.gz", ".mif", ".vtk"]
                .iter()
                .any(|e| n.ends_with(e))
        })
        .map(|(n, b)| {
            if n.ends_with(".gz") {
                let mut out = Vec::new();
                flate2::read::GzDecoder::new(&b[..])
                    .read_to_end(&mut out)
                    .unwrap();
                (n, out)
            } else {
                (n, b)
            }
        })
        .collect();
    let mut vtk = b"# vtk DataFile Version 3.0\nv\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 4 3 2\nORIGIN 0 0 0\nSPACING 1 2 3\nPOINT_DATA 24\nSCALARS s short 1\nLOOKUP_TABLE default\n".to_vec();
    (0..24i16).for_each(|v| vtk.extend_from_slice(&(v * 77).to_be_bytes()));
    inputs.push(("points.vtk".into(), vtk));
    let ascii = "# vtk DataFile Version 3.0\nv\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 2 2\nORIGIN 0 0 0\nSPACING 1 1 1\nPOINT_DATA 12\nSCALARS s float 1\nLOOKUP_TABLE default\n0 1 2 3 4 5 6 7 8 9 10 11\n";
    inputs.push(("points_ascii.vtk".into(), ascii.as_bytes().to_vec()));
    assert!(inputs.len() >= 8, "{} volume inputs", inputs.len());
    let mut rng = Rng::new(0x005E_ED0F_F00D);
    let total = 6000;
    let per_file = total / inputs.len() + 1;
    let (mut ok, mut err) = (0, 0);
    for (name, src) in &inputs {
        for m in 0..per_file {
            let mut input = mutate(&mut rng, src);
            let plain_len = input.len();
            if m % 4 == 3 {
                let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
                e.write_all(&input).unwrap();
                input = e.finish().unwrap();
            }
            let index = [None, Some(0), Some(1), Some(3)][rng.below(4)];
            LARGEST.store(0, Ordering::Relaxed);
            let result = parse_volume(name, &input, index);
            let largest = LARGEST.load(Ordering::Relaxed);
            // Voxels are kept in their own type, so memory is a small multiple of the bytes.
            let bound = 16 * plain_len + (1 << 20);
            assert!(
                largest <= bound,
                "{name}: a {largest}-byte allocation for {plain_len} input bytes"
            );
            match result {
                Ok(_) => ok += 1,
                Err(e) => {
                    assert!(e.to_string().starts_with(name.as_str()), "{e}");
                    err += 1;
                }
            }
        }
    }
    eprintln!("volumes: {ok} parsed, {err} rejected");
    assert!(ok > 0 && err > 0);
}
