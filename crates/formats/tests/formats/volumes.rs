//! The volume readers against the facts nibabel (and the data README's own `.mif` parser)
//! recorded for every volume file of `shared/data` (`tests/data/nifti/volumes_reference.jsonl`
//! is a copy of its `stats/volumes.jsonl`): shape, type, voxel size, the affine to 1e-4 mm, a
//! probe voxel's scaled value, the value range and the sum over every volume; the CIFTI file
//! is refused. Files copied into `tests/data` always run; the others run when `../shared/data`
//! exists beside the repository.
//!
//! Then the frames: each tractogram of a matched volume + tract pair lands where the README
//! says inside its image, and the MRtrix `tcksample` oracle (FA sampled at every vertex of
//! `tracks.tck`) is matched at every point.

use std::path::{Path, PathBuf};

use gtubes_formats::{load, load_volume, AffineSource, ErrorKind, VolumeFormat};
use serde_json::Value;

fn repo_root() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("../..")
}

/// The shared data: `$GTUBES_SHARED_DATA`, or `shared/data` beside the repository or beside
/// the folder of its worktrees.
fn shared() -> PathBuf {
    if let Some(d) = std::env::var_os("GTUBES_SHARED_DATA") {
        return PathBuf::from(d);
    }
    // Beside the repository, or beside the folder of its worktrees.
    let beside = repo_root().join("../shared/data");
    if beside.is_dir() {
        beside
    } else {
        repo_root().join("../../shared/data")
    }
}

/// The file in the repo's test data, else in shared/data, else `None` (skipped).
fn find(folder: &str, file: &str) -> Option<PathBuf> {
    [repo_root().join("tests/data"), shared()]
        .into_iter()
        .map(|d| d.join(folder).join(file))
        .find(|p| p.is_file())
}

fn reference() -> Vec<Value> {
    let p = repo_root().join("tests/data/nifti/volumes_reference.jsonl");
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Every volume file of the table: header facts, affine, probe, range and sum.
#[test]
fn every_volume_file_matches_the_reference_table() {
    let mut checked = 0;
    let mut in_repo = 0;
    for r in reference() {
        let file = r["file"].as_str().unwrap();
        let folder = r["folder"].as_str().unwrap();
        let Some(path) = find(folder, file) else {
            continue;
        };
        if path.starts_with(repo_root().join("tests/data")) {
            in_repo += 1;
        }
        checked += 1;
        if r["affine"].is_null() {
            // The CIFTI-2 dense connectome: not a voxel grid.
            let e = load_volume(&path, None).unwrap_err();
            assert!(matches!(e.kind, ErrorKind::NotSpatial(_)), "{file}: {e}");
            assert!(e.to_string().contains("CIFTI"), "{e}");
            continue;
        }
        let first = load_volume(&path, None).unwrap_or_else(|e| panic!("{e}"));
        let v = &first.volume;
        // Shape: the reference's nibabel shape, or the .mif `dim`.
        let shape: Vec<u64> = r
            .get("shape")
            .or_else(|| r.get("dim"))
            .unwrap()
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect();
        assert_eq!(v.dims().map(|d| d as u64), shape[..3], "{file}");
        let count = shape.get(3).copied().unwrap_or(1) as usize;
        assert_eq!(first.count, count, "{file}");
        // Type (nibabel writes `>i2` for a big-endian int16).
        if let Some(dt) = r.get("dtype").and_then(|d| d.as_str()) {
            let want = match dt.trim_start_matches(['<', '>']) {
                "i2" => "int16",
                other => other,
            };
            assert_eq!(v.voxels().type_name(), want, "{file}");
            assert_eq!(
                first.stored_type.contains("big-endian"),
                dt.starts_with('>'),
                "{file}"
            );
        } else {
            assert_eq!(first.format, VolumeFormat::Mif);
            assert_eq!(first.stored_type, r["datatype"].as_str().unwrap());
        }
        // Voxel size and the affine to 1e-4 mm.
        if let Some(z) = r.get("zooms") {
            for a in 0..3 {
                assert!(
                    (v.voxel_size()[a] - f(&z[a])).abs() < 1e-4,
                    "{file}: voxel size"
                );
            }
        }
        let want = &r["affine"];
        for row in 0..3 {
            for col in 0..4 {
                let got = v.to_world().0[row][col];
                let w = f(&want[row][col]);
                assert!(
                    (got - w).abs() < 1e-4,
                    "{file}: affine[{row}][{col}] = {got}, nibabel {w}"
                );
            }
        }
        if r.get("sform_code").is_some_and(|c| c.as_i64() > Some(0)) {
            assert_eq!(first.affine_source, AffineSource::Sform, "{file}");
        }
        // The probe voxel (a scaled value for functional.nii).
        let p = &r["probe_index"];
        let k = p.get(3).map_or(0, |x| x.as_u64().unwrap() as usize);
        let probe = load_volume(&path, Some(k)).unwrap();
        let (i, j, kk) = (
            p[0].as_u64().unwrap(),
            p[1].as_u64().unwrap(),
            p[2].as_u64().unwrap(),
        );
        let got = probe.volume.value(i as u32, j as u32, kk as u32);
        let want = f(&r["probe_value"]);
        assert!(
            (got - want).abs() < 1e-4 * want.abs().max(1.0),
            "{file}: probe {got} vs {want}"
        );
        // Range and sum over every volume.
        let (mut lo, mut hi, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for k in 0..count {
            let vk = load_volume(&path, Some(k)).unwrap().volume;
            let (a, b) = vk.range().unwrap();
            lo = lo.min(a);
            hi = hi.max(b);
            let [nx, ny, nz] = vk.dims();
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        sum += vk.value(x, y, z);
                    }
                }
            }
        }
        let tol = |w: f64| 1e-5 * w.abs().max(1.0);
        assert!(
            (lo - f(&r["min"])).abs() < tol(f(&r["min"])),
            "{file}: min {lo}"
        );
        assert!(
            (hi - f(&r["max"])).abs() < tol(f(&r["max"])),
            "{file}: max {hi}"
        );
        assert!(
            (sum - f(&r["sum"])).abs() < 1e-6 * f(&r["sum"]).abs().max(1.0),
            "{file}: sum {sum} vs {}",
            r["sum"]
        );
        // Past the last volume: a named error.
        let e = load_volume(&path, Some(count)).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::VolumeIndex { .. }), "{e}");
    }
    eprintln!("{checked} volume files checked, {in_repo} of them from tests/data");
    assert!(
        in_repo >= 6,
        "only {in_repo} volume files found in tests/data"
    );
    if shared().is_dir() {
        assert_eq!(
            checked,
            reference().len(),
            "every volume of shared/data was checked"
        );
    }
}

/// The midpoint of every streamline, as a continuous voxel index of `vol`.
fn midpoints(tract: &Path, vol: &gtubes_volume::Volume) -> Vec<[f64; 3]> {
    let l = load(tract).unwrap();
    let pts = l.tubes.points();
    let mut ends: Vec<usize> = l.lines.iter().skip(1).map(|&s| s as usize).collect();
    ends.push(pts.len());
    l.lines
        .iter()
        .zip(ends)
        .map(|(&s, e)| vol.index_of(pts[(s as usize + e - 1) / 2].center))
        .collect()
}

/// nibabel's standard pair: each streamline's midpoint lies in a voxel of 255, in all three
/// tract files (RAS .trk, LPS .trk, .tck).
#[test]
fn standard_tracts_land_in_their_255_voxels() {
    let vol = load_volume(&find("nifti", "nibabel_standard.nii.gz").unwrap(), None)
        .unwrap()
        .volume;
    for t in [
        "trk/nibabel_standard.trk",
        "trk/nibabel_standard.LPS.trk",
        "tck/nibabel_standard.tck",
    ] {
        let (folder, file) = t.split_once('/').unwrap();
        let mids = midpoints(&find(folder, file).unwrap(), &vol);
        assert_eq!(mids.len(), 120, "{t}");
        for m in &mids {
            assert_eq!(
                vol.sample_nearest(*m),
                Some(255.0),
                "{t}: midpoint at index {m:?}"
            );
        }
    }
}

/// dipy's small_25 pair: every point of the EuDX tracts lies inside the voxel-centre box of
/// the image, and (a DWI) where the signal is.
#[test]
fn dipy_eudx_tracts_lie_inside_their_image() {
    let vol = load_volume(&find("nifti", "dipy_small_25.nii.gz").unwrap(), None)
        .unwrap()
        .volume;
    let l = load(&find("trk", "dipy_EuDX_small_25.trk").unwrap()).unwrap();
    let d = vol.dims();
    for p in l.tubes.points() {
        let i = vol.index_of(p.center);
        for a in 0..3 {
            assert!(
                i[a] >= -1e-4 && i[a] <= d[a] as f64 - 1.0 + 1e-4,
                "point {:?} at index {i:?}",
                p.center
            );
        }
        assert!(vol.sample_trilinear(i).unwrap() > 0.0);
    }
}

/// The SIFT phantom: every tract point lies inside the DWI's box (shared/data only).
#[test]
fn sift_phantom_tracts_lie_inside_their_dwi() {
    let (Some(mif), Some(tck)) = (
        find("mif", "mrtrix_test_data_SIFT_phantom_dwi.mif"),
        find("tck", "mrtrix_test_data_SIFT_phantom_tracks.tck"),
    ) else {
        return;
    };
    let vol = load_volume(&mif, Some(0)).unwrap().volume;
    let l = load(&tck).unwrap();
    let mut inside_signal = 0;
    for p in l.tubes.points() {
        let i = vol.index_of(p.center);
        assert!(vol.contains_index(i), "{:?} at {i:?}", p.center);
        inside_signal += (vol.sample_trilinear(i).unwrap() > 0.0) as usize;
    }
    assert!(
        inside_signal * 10 > l.tubes.len() * 9,
        "{inside_signal} of {}",
        l.tubes.len()
    );
}

/// MRtrix `tcksample fa.mif tracks.tck out.txt` (MRtrix3/test_data): trilinear, clamped to the
/// edge voxels, through a `-0,-1,+2` layout and an oblique transform, at all 3,408 vertices.
#[test]
fn tcksample_oracle_matches_at_every_vertex() {
    let root = repo_root().join("tests/data");
    let vol = load_volume(
        &root.join("mif/derived_mrtrix_test_data_tcksample_fa.mif"),
        None,
    )
    .unwrap()
    .volume;
    let l = load(&root.join("tck/mrtrix_test_data_tracks.tck")).unwrap();
    let want: Vec<Vec<f64>> =
        std::fs::read_to_string(root.join("mif/mrtrix_test_data_tcksample_out.txt"))
            .unwrap()
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
            .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
            .collect();
    assert_eq!(want.len(), l.lines.len());
    let pts = l.tubes.points();
    let mut n = 0;
    let mut worst = 0.0f64;
    for (k, &s) in l.lines.iter().enumerate() {
        assert_eq!(
            l.lines.get(k + 1).map_or(pts.len(), |&e| e as usize) - s as usize,
            want[k].len(),
            "track {k}"
        );
        for (m, w) in want[k].iter().enumerate() {
            let got = vol.sample_world(pts[s as usize + m].center).unwrap();
            worst = worst.max((got - w).abs());
            n += 1;
        }
    }
    assert_eq!(n, 3408);
    assert!(worst < 1e-5, "largest difference from tcksample: {worst}");
}

/// The qform path on the real files: with `sform_code` set to 0 the reader must fall back to
/// the quaternion, and nifti1_io's rule (a = 0 and (b, c, d) renormalised when
/// 1 − (b² + c² + d²) < 1e-7) must land within the reference's nifti1_io distance from the
/// sform (9.4e-8 mm for the example4d family, where a plain square root is 1.4e-4 mm off).
#[test]
fn qform_fallback_follows_nifti1_io() {
    use std::io::Read;
    let mut checked = 0;
    for r in reference() {
        let file = r["file"].as_str().unwrap();
        let Some(rule) = r.get("qform_rules_max_abs_diff_vs_sform") else {
            continue;
        };
        let Some(path) = find("nifti", file) else {
            continue;
        };
        let raw = std::fs::read(&path).unwrap();
        let mut b = Vec::new();
        if file.ends_with(".gz") {
            flate2::read::GzDecoder::new(&raw[..])
                .read_to_end(&mut b)
                .unwrap();
        } else {
            b = raw;
        }
        // sform_code: i16 at 254 (NIfTI-1) or i32 at 348 (NIfTI-2); zero is zero in either order.
        let at = if r["nifti"].as_u64() == Some(1) {
            254..256
        } else {
            348..352
        };
        b[at].fill(0);
        let l = gtubes_formats::parse_volume(file, &b, None).unwrap();
        assert_eq!(l.affine_source, AffineSource::Qform, "{file}");
        let bound = f(&rule["nifti1_io"]) + 1e-6;
        for row in 0..3 {
            for col in 0..4 {
                let d = (l.volume.to_world().0[row][col] - f(&r["srow"][row][col])).abs();
                assert!(
                    d <= bound,
                    "{file}: qform[{row}][{col}] is {d} mm from the sform (bound {bound})"
                );
            }
        }
        checked += 1;
    }
    assert!(checked >= 3, "{checked} files with a qform");
}

/// The same image as `.mif`, `.mif.gz` and `.mih` + data file: the same voxels and affine.
#[test]
fn mif_gz_and_mih_read_the_same_image() {
    use std::io::Write;
    let root = repo_root().join("tests/data/mif");
    let mif = std::fs::read(root.join("derived_mrtrix_test_data_tcksample_fa.mif")).unwrap();
    let a = gtubes_formats::parse_volume("fa.mif", &mif, None).unwrap();
    // gzip of the whole file.
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(&mif).unwrap();
    let gz = e.finish().unwrap();
    let b = gtubes_formats::parse_volume("fa.mif.gz", &gz, None).unwrap();
    assert!(b.gzip);
    assert_eq!(b.volume.voxels(), a.volume.voxels());
    assert_eq!(b.volume.to_world(), a.volume.to_world());
    // Header and data apart: `file: NAME OFFSET`.
    let text = std::str::from_utf8(&mif[..256]).unwrap();
    let end = text.find("file:").unwrap();
    let dir = std::env::temp_dir().join(format!("gtubes_mih_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let header = format!("{}file: fa.dat 8\nEND\n", &text[..end]);
    std::fs::write(dir.join("fa.mih"), header).unwrap();
    let mut dat = vec![0u8; 8];
    dat.extend_from_slice(&mif[256..]);
    std::fs::write(dir.join("fa.dat"), &dat).unwrap();
    let c = load_volume(&dir.join("fa.mih"), None).unwrap();
    assert_eq!(c.volume.voxels(), a.volume.voxels());
    assert_eq!(c.volume.to_world(), a.volume.to_world());
    // A data file too short for the header: an error naming the data file.
    std::fs::write(dir.join("fa.dat"), &dat[..100]).unwrap();
    let e = load_volume(&dir.join("fa.mih"), None).unwrap_err();
    assert!(
        e.to_string().contains("fa.dat") && e.to_string().contains("truncated"),
        "{e}"
    );
    // From memory the data file cannot be opened: said so.
    let e =
        gtubes_formats::parse_volume("fa.mih", &std::fs::read(dir.join("fa.mih")).unwrap(), None)
            .unwrap_err();
    assert!(e.to_string().contains("separate file `fa.dat`"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// NIfTI-2 in big-endian order (no real file has one): nibabel's NIfTI-2 example with every
/// header field and voxel byte-swapped reads as the original does.
#[test]
fn nifti2_big_endian_reads_as_little_endian() {
    use std::io::Read;
    let raw =
        std::fs::read(repo_root().join("tests/data/nifti/nibabel_example_nifti2.nii.gz")).unwrap();
    let mut le = Vec::new();
    flate2::read::GzDecoder::new(&raw[..])
        .read_to_end(&mut le)
        .unwrap();
    let mut be = le.clone();
    let mut swap = |at: usize, size: usize, count: usize| {
        for k in 0..count {
            be[at + k * size..at + (k + 1) * size].reverse();
        }
    };
    // (offset, field size, count) of every numeric field of nifti2.h.
    for (at, size, count) in [
        (0, 4, 1),    // sizeof_hdr
        (12, 2, 2),   // datatype, bitpix
        (16, 8, 8),   // dim
        (80, 8, 3),   // intent_p1..3
        (104, 8, 8),  // pixdim
        (168, 8, 1),  // vox_offset
        (176, 8, 6),  // scl_slope .. toffset
        (224, 8, 2),  // slice_start, slice_end
        (344, 4, 2),  // qform_code, sform_code
        (352, 8, 18), // quatern_b .. srow_z
        (496, 4, 3),  // slice_code, xyzt_units, intent_code
    ] {
        swap(at, size, count);
    }
    let vo = i64::from_le_bytes(le[168..176].try_into().unwrap()) as usize;
    let n = (le.len() - vo) / 2;
    swap(vo, 2, n);
    let a = gtubes_formats::parse_volume("le.nii", &le, Some(1)).unwrap();
    let b = gtubes_formats::parse_volume("be.nii", &be, Some(1)).unwrap();
    assert_eq!(b.format, VolumeFormat::Nifti2);
    assert!(b.stored_type.contains("big-endian") && !a.stored_type.contains("big-endian"));
    assert_eq!(a.volume.voxels(), b.volume.voxels());
    assert_eq!(a.volume.to_world(), b.volume.to_world());
    assert_eq!(a.volume.dims(), [32, 20, 12]);
}

/// Hostile versions of real files: each a named error with the file and where.
#[test]
fn hostile_real_files_are_named_errors() {
    use std::io::Read;
    let gz = std::fs::read(repo_root().join("tests/data/nifti/dipy_small_25.nii.gz")).unwrap();
    // A gzip stream cut short, before and inside the volume asked for.
    let e = gtubes_formats::parse_volume("cut.nii.gz", &gz[..gz.len() / 2], Some(25)).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Decompress(_)), "{e}");
    assert!(e.to_string().starts_with("cut.nii.gz: byte "), "{e}");
    // The first volume lies in the first half: it still loads.
    assert!(gtubes_formats::parse_volume("cut.nii.gz", &gz[..gz.len() / 2], Some(0)).is_ok());
    let mut nii = Vec::new();
    flate2::read::GzDecoder::new(&gz[..])
        .read_to_end(&mut nii)
        .unwrap();
    // Plain, cut: every volume the header claims must be there.
    let e = gtubes_formats::parse_volume("cut.nii", &nii[..nii.len() - 1], Some(0)).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated { .. }), "{e}");
    // A bomb: dims that claim 32767³ voxels of float64 in a 4 KiB stream.
    let mut big = nii[..352].to_vec();
    for (i, d) in [4i16, 32767, 32767, 32767, 1].iter().enumerate() {
        big[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    big[70..72].copy_from_slice(&64i16.to_le_bytes());
    big[72..74].copy_from_slice(&64i16.to_le_bytes());
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    std::io::Write::write_all(&mut e, &big).unwrap();
    std::io::Write::write_all(&mut e, &vec![0u8; 1 << 20]).unwrap();
    let bomb = e.finish().unwrap();
    let err = gtubes_formats::parse_volume("bomb.nii.gz", &bomb, None).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::TooLarge(_)), "{err}");
    assert!(err.to_string().contains("gzip bomb"), "{err}");
    // datatype/bitpix mismatch, vox_offset past the end, at their byte offsets.
    let mut bad = nii.clone();
    bad[72..74].copy_from_slice(&16i16.to_le_bytes());
    let e = gtubes_formats::parse_volume("bits.nii", &bad, None).unwrap_err();
    assert_eq!(e.location, gtubes_formats::Location::Offset(72), "{e}");
    let mut bad = nii.clone();
    bad[108..112].copy_from_slice(&1e9f32.to_le_bytes());
    let e = gtubes_formats::parse_volume("far.nii", &bad, None).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated { .. }), "{e}");
}

/// STRUCTURED_POINTS as VTK 9.7.2's `vtkStructuredPointsWriter` writes them (ASCII and BINARY,
/// `SPACING` before `ORIGIN`, a `FIELD` after the scalars): a 5x4x3 `short` ramp
/// `100 i + 10 j + k − 17` at origin (−10, 2.5, 7), spacing (0.5, 2, 1.25).
#[test]
fn vtk_written_structured_points_read_back() {
    for f in [
        "vtk9_structured_points_ascii.vtk",
        "vtk9_structured_points_binary.vtk",
    ] {
        let p = repo_root().join("tests/data/vtk_volume").join(f);
        assert!(gtubes_formats::is_volume_file(&p), "{f}");
        let l = load_volume(&p, None).unwrap();
        assert_eq!(l.format, VolumeFormat::VtkStructuredPoints);
        assert_eq!(l.description, "ramp value");
        let v = &l.volume;
        assert_eq!(v.dims(), [5, 4, 3]);
        assert_eq!(v.voxels().type_name(), "int16");
        for (i, j, k) in [(0, 0, 0), (4, 0, 0), (0, 3, 0), (2, 1, 2), (4, 3, 2)] {
            assert_eq!(
                v.value(i, j, k),
                (100 * i + 10 * j + k) as f64 - 17.0,
                "{f}"
            );
        }
        assert_eq!(
            v.to_world().apply([4.0, 3.0, 2.0]),
            [-10.0 + 2.0, 2.5 + 6.0, 7.0 + 2.5]
        );
        // The polydata reader points at the volume path.
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("this is a volume"), "{e}");
    }
}
