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

/// `../shared/data` beside the repository, or `$GTUBES_SHARED_DATA` (for a worktree elsewhere).
fn shared() -> PathBuf {
    std::env::var_os("GTUBES_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared/data"))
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
