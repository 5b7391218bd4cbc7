//! Real third-party SWC files against the reference counts of an independent parser
//! (`shared/data/README.md`, made by `tools/swc_stats.py` there), and the peer benchmark files.
//!
//! The in-repo copies (`tests/data/swc`, counts in `tests/data/swc_reference.tsv`) always run.
//! The full collection in `../shared/data` (beside the repo root) runs when that folder exists;
//! a clean clone without it skips only that part.

use std::path::{Path, PathBuf};

use gtubes_formats::{load, ErrorKind, Location};

/// Repo root, resolved through symlinks so the relative paths below hold however the crate
/// was reached.
fn repo_root() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("../..")
}

/// One row of the reference table.
#[derive(Debug)]
struct Reference {
    file: String,
    nodes: usize,
    links: usize,
    /// Samples whose parent is negative. The reference does not count samples with a missing
    /// parent as roots (nor as links); gtubes makes each of them a root, with a warning.
    roots: usize,
    bifurcations: usize,
    rmin: f32,
    rmax: f32,
    missing: usize,
    duplicates: usize,
}

fn num<T: std::str::FromStr>(s: &str, what: &str) -> T {
    s.trim()
        .parse()
        .unwrap_or_else(|_| panic!("bad {what} {s:?} in the reference table"))
}

/// Reads `tests/data/swc_reference.tsv`.
fn repo_reference() -> Vec<Reference> {
    let text = std::fs::read_to_string(repo_root().join("tests/data/swc_reference.tsv")).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            assert_eq!(c.len(), 9, "{l}");
            Reference {
                file: c[0].to_string(),
                nodes: num(c[1], "nodes"),
                links: num(c[2], "links"),
                roots: num(c[3], "roots"),
                bifurcations: num(c[4], "BP"),
                rmin: num(c[5], "rmin"),
                rmax: num(c[6], "rmax"),
                missing: num(c[7], "missing"),
                duplicates: num(c[8], "duplicates"),
            }
        })
        .collect()
}

/// "2 missing parents" -> 2 in the README's notes column.
fn note_count(notes: &str, what: &str) -> usize {
    notes
        .split(';')
        .find_map(|n| n.trim().strip_suffix(what)?.trim().parse().ok())
        .unwrap_or(0)
}

/// Reads the SWC table of `shared/data/README.md`: `| file | size | what | nodes | links | roots
/// | BP | sections | r min | r max | notes | source |`.
fn readme_reference(readme: &str) -> Vec<Reference> {
    readme
        .lines()
        .filter_map(|l| {
            let c: Vec<&str> = l.split('|').map(str::trim).collect();
            let file = c.get(1)?.strip_prefix('`')?.strip_suffix(".swc`")?;
            assert!(c.len() >= 13, "{l}");
            Some(Reference {
                file: format!("{file}.swc"),
                nodes: num(c[4], "nodes"),
                links: num(c[5], "links"),
                roots: num(c[6], "roots"),
                bifurcations: num(c[7], "BP"),
                rmin: num(c[9], "rmin"),
                rmax: num(c[10], "rmax"),
                missing: note_count(c[11], "missing parents"),
                duplicates: note_count(c[11], "duplicate ids"),
            })
        })
        .collect()
}

/// Loads one file and compares it with its reference row.
fn check(dir: &Path, r: &Reference) {
    let path = dir.join(&r.file);
    let got = load(&path);
    if r.duplicates > 0 {
        let e = got.expect_err(&r.file);
        assert!(
            matches!(e.kind, ErrorKind::DuplicateId { .. }),
            "{}: {e}",
            r.file
        );
        return;
    }
    let loaded = got.unwrap_or_else(|e| panic!("{e}"));
    let s = loaded.tubes.stats();
    let want = (r.nodes, r.links, r.roots + r.missing, r.bifurcations);
    assert_eq!(
        (s.points, s.links, s.roots, s.bifurcations),
        want,
        "{} (points links roots BP)",
        r.file
    );
    // The reference leaves samples with a missing parent out of both links and roots.
    assert_eq!(r.nodes, r.links + r.roots + r.missing, "{}", r.file);
    assert_eq!(
        loaded.warnings.len(),
        r.missing,
        "{}: {:?}",
        r.file,
        loaded.warnings
    );
    assert_eq!(loaded.point_type.len(), r.nodes);
    // The README prints radii to 6 significant digits.
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs().max(1.0);
    assert!(
        close(s.radius_min, r.rmin) && close(s.radius_max, r.rmax),
        "{}: radii {s:?}",
        r.file
    );
}

#[test]
fn in_repo_swc_match_reference_counts() {
    let refs = repo_reference();
    let dir = repo_root().join("tests/data/swc");
    let on_disk = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "swc"))
        })
        .count();
    assert_eq!(
        refs.len(),
        on_disk,
        "every in-repo SWC needs a reference row"
    );
    for r in &refs {
        check(&dir, r);
    }
}

#[test]
fn shared_swc_match_readme_counts() {
    let shared = repo_root().join("../shared/data");
    let Ok(readme) = std::fs::read_to_string(shared.join("README.md")) else {
        eprintln!("skipped: {} not found", shared.display());
        return;
    };
    let refs = readme_reference(&readme);
    assert!(
        refs.len() >= 50,
        "README table has only {} SWC rows",
        refs.len()
    );
    for r in &refs {
        check(&shared.join("swc"), r);
    }
}

#[test]
fn missing_parents_become_roots_with_warnings() {
    let path = repo_root().join("tests/data/swc/neurom_Neuron_missing_parents.swc");
    let loaded = load(&path).unwrap();
    assert_eq!(loaded.warnings.len(), 4);
    for w in &loaded.warnings {
        assert!(w.contains("neurom_Neuron_missing_parents.swc:"), "{w}");
        assert!(
            w.ends_with("does not exist; the sample starts a new tree"),
            "{w}"
        );
    }
}

#[test]
fn repeated_id_names_both_lines() {
    let path = repo_root().join("tests/data/swc/neurom_repeated_id.swc");
    let e = load(&path).unwrap_err();
    assert!(
        matches!(
            e.kind,
            ErrorKind::DuplicateId {
                id: 4,
                first_line: 5
            }
        ),
        "{e}"
    );
    assert_eq!(e.location, Location::Line(6));
    let msg = e.to_string();
    assert!(msg.ends_with("neurom_repeated_id.swc:6: sample id 4 is used twice: first on line 5, again on this line"), "{msg}");
}

#[test]
fn crlf_and_trailing_space_files_equal_their_plain_twin() {
    let dir = repo_root().join("tests/data/swc");
    let plain = load(&dir.join("morphio_simple.swc")).unwrap();
    let crlf = load(&dir.join("morphio_simple-windows-eol.swc")).unwrap();
    assert_eq!(plain.tubes.points(), crlf.tubes.points());
    assert_eq!(plain.tubes.parent(), crlf.tubes.parent());
    assert_eq!(plain.point_type, crlf.point_type);
}

#[test]
fn peer_files_match_their_generator() {
    // (file, points, links, roots, bifurcations), counted from the files by a separate script.
    let dir = repo_root().join("tests/data/peers");
    for (f, want) in [
        ("neuron_500.txt", (501, 500, 1, 14)),
        ("streamvar_500.txt", (506, 500, 6, 0)),
        ("y_branch.txt", (8, 7, 1, 1)),
        ("stream_2k.tubes", (2021, 2000, 21, 0)),
    ] {
        let loaded = load(&dir.join(f)).unwrap_or_else(|e| panic!("{e}"));
        let s = loaded.tubes.stats();
        assert_eq!((s.points, s.links, s.roots, s.bifurcations), want, "{f}");
        assert!(loaded.warnings.is_empty() && loaded.point_type.is_empty());
    }
}
