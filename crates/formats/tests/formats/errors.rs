//! Every error path of the parsers and of `load`, each on a hand-written tiny input.

use gtubes_formats::{
    load, parse_swc, parse_tubes_bin, parse_tubes_txt, ErrorKind, FormatError, Location,
};
use gtubes_tubes::TubeError;

fn swc_err(text: &str) -> FormatError {
    parse_swc("t.swc", text.as_bytes()).expect_err(text)
}

#[test]
fn swc_nan_names_the_line() {
    let e = swc_err("1 1 0 0 0 1 -1\n# comment\n2 3 0 nan 0 1 1\n");
    assert_eq!(e.location, Location::Line(3));
    assert!(matches!(
        e.kind,
        ErrorKind::Tube(TubeError::NonFinite {
            point: 1,
            what: "position"
        })
    ));
    assert_eq!(e.to_string(), "t.swc:3: position is NaN or infinite");
    let e = swc_err("1 1 0 0 0 inf -1\n");
    assert_eq!(e.to_string(), "t.swc:1: radius is NaN or infinite");
}

#[test]
fn swc_negative_radius_names_the_line() {
    let e = swc_err("\n\n1 1 0 0 0 1 -1\n2 3 0 1 0 -0.5 1\n");
    assert_eq!(e.location, Location::Line(4));
    assert_eq!(e.to_string(), "t.swc:4: negative radius -0.5");
}

#[test]
fn swc_bad_token_names_line_and_column() {
    let e = swc_err("1 1 0 0 0 1 -1\n2 3 0 1 0 1 one\n");
    assert_eq!(
        e.to_string(),
        "t.swc:2: column 7 (parent): expected an integer, found `one`"
    );
    let e = swc_err("1 1 0 0 0 1 -1\n2 soma 0 1 0 1 1\n");
    assert_eq!(
        e.to_string(),
        "t.swc:2: column 2 (type): expected an integer, found `soma`"
    );
    let e = swc_err("1 1 0 0 0 1.5.2 -1\n");
    assert_eq!(
        e.to_string(),
        "t.swc:1: column 6 (radius): expected a number, found `1.5.2`"
    );
    let e = swc_err("1 1 0 0 0 1 -1\n2 3 0 1\n");
    assert_eq!(
        e.to_string(),
        "t.swc:2: expected 7 columns (id type x y z radius parent), found 4"
    );
    let e = swc_err("1.5 1 0 0 0 1 -1\n");
    assert_eq!(
        e.to_string(),
        "t.swc:1: column 1 (id): expected an integer, found `1.5`"
    );
    let e = swc_err("1 99999999999 0 0 0 1 -1\n");
    assert!(
        e.to_string()
            .contains("column 2 (type): expected a 32-bit integer"),
        "{e}"
    );
    // Binary garbage is shown escaped, not dumped.
    let e = parse_swc("t.swc", b"1 1 \xff\x00 0 0 1 -1\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.swc:1: column 3 (x): expected a number, found `\u{fffd}\\0`"
    );
}

#[test]
fn swc_cycle_names_a_line_on_it() {
    // 2 -> 3 -> 2; sample 1 is a fine root.
    let e = swc_err("1 1 0 0 0 1 -1\n2 3 0 1 0 1 3\n3 3 0 2 0 1 2\n");
    assert!(
        matches!(e.kind, ErrorKind::Tube(TubeError::Cycle { .. })),
        "{e}"
    );
    assert!(matches!(e.location, Location::Line(2 | 3)), "{e}");
    assert!(e
        .to_string()
        .ends_with("the parent chain of this point forms a cycle"));
    // A sample that is its own parent.
    let e = swc_err("1 1 0 0 0 1 -1\n2 3 0 1 0 1 2\n");
    assert_eq!(e.location, Location::Line(2));
}

#[test]
fn swc_duplicate_ids_name_both_lines_dense_and_sparse() {
    let e = swc_err("1 1 0 0 0 1 -1\n2 3 0 1 0 1 1\n2 3 0 2 0 1 1\n");
    assert!(matches!(
        e.kind,
        ErrorKind::DuplicateId {
            id: 2,
            first_line: 2
        }
    ));
    assert_eq!(e.location, Location::Line(3));
    // Sparse ids take the sorted-index path.
    let e =
        swc_err("10 1 0 0 0 1 -1\n5000000 3 0 1 0 1 10\n7 3 0 1 0 1 10\n5000000 3 0 2 0 1 10\n");
    assert!(
        matches!(
            e.kind,
            ErrorKind::DuplicateId {
                id: 5000000,
                first_line: 2
            }
        ),
        "{e}"
    );
    assert_eq!(e.location, Location::Line(4));
}

#[test]
fn swc_cr_only_line_ends_are_refused() {
    let e = swc_err("1 1 0 0 0 1 -1\r2 3 0 1 0 1 1\r");
    assert!(e.to_string().contains("lone CR"), "{e}");
}

#[test]
fn tubes_bin_errors() {
    let e = parse_tubes_bin("t.tubes", b"TUBEPTS2\0\0\0\0\0\0\0\0").unwrap_err();
    assert!(matches!(e.kind, ErrorKind::BadMagic { .. }));
    assert_eq!(
        e.to_string(),
        "t.tubes: byte 0: bad magic bytes: this is not a .tubes file"
    );
    assert!(matches!(
        parse_tubes_bin("t", b"TUB").unwrap_err().kind,
        ErrorKind::BadMagic { .. }
    ));
    let e = parse_tubes_bin("t.tubes", b"TUBEPTS1\x01\0\0").unwrap_err();
    assert!(
        matches!(
            e.kind,
            ErrorKind::Truncated {
                expected: 16,
                found: 11
            }
        ),
        "{e}"
    );

    // Two points promised, one and a half present.
    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&2u64.to_le_bytes());
    b.extend_from_slice(&[0; 30]);
    let e = parse_tubes_bin("t.tubes", &b).unwrap_err();
    assert!(
        matches!(
            e.kind,
            ErrorKind::Truncated {
                expected: 56,
                found: 46
            }
        ),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "t.tubes: byte 8: file is truncated: it needs 56 bytes but has 46"
    );
}

#[test]
fn tubes_bin_hostile_counts_do_not_allocate() {
    for n in [1_000_000_000_000u64, u64::MAX, u64::MAX / 20] {
        let mut b = b"TUBEPTS1".to_vec();
        b.extend_from_slice(&n.to_le_bytes());
        b.extend_from_slice(&[0; 20]);
        let e = parse_tubes_bin("huge.tubes", &b).unwrap_err();
        assert!(
            matches!(e.kind, ErrorKind::Truncated { found: 36, .. }),
            "{e}"
        );
    }
}

fn record(x: f32, r: f32, parent: i32) -> Vec<u8> {
    [x, 0.0, 0.0, r]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .chain(parent.to_le_bytes())
        .collect()
}

#[test]
fn tubes_bin_validation_names_the_point() {
    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&3u64.to_le_bytes());
    b.extend(record(0.0, 1.0, -1));
    b.extend(record(1.0, 1.0, 0));
    b.extend(record(2.0, -1.0, 1));
    let e = parse_tubes_bin("t.tubes", &b).unwrap_err();
    assert_eq!(e.location, Location::Point(2));
    assert_eq!(e.to_string(), "t.tubes: point 2: negative radius -1");

    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&1u64.to_le_bytes());
    b.extend(record(0.0, 1.0, 5));
    let e = parse_tubes_bin("t.tubes", &b).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.tubes: point 0: parent 5 is out of range (there are 1 points)"
    );

    // Trailing bytes load, with a warning.
    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&1u64.to_le_bytes());
    b.extend(record(0.0, 1.0, -1));
    b.push(0);
    let l = parse_tubes_bin("t.tubes", &b).unwrap();
    assert_eq!(
        l.warnings,
        ["t.tubes: byte 36: 1 bytes after the 1 points are ignored"]
    );
}

#[test]
fn tubes_txt_errors() {
    let err = |t: &str| {
        parse_tubes_txt("t.txt", t.as_bytes())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        err("0 0 0 1 -1\n1 0 0 1\n"),
        "t.txt:2: expected 5 columns (x y z radius parent), found 4"
    );
    assert_eq!(
        err("0 0 0 1 -1 7\n"),
        "t.txt:1: expected 5 columns (x y z radius parent), found more"
    );
    assert_eq!(
        err("0 0 0 1 -1\n1 0 x 1 0\n"),
        "t.txt:2: column 3 (z): expected a number, found `x`"
    );
    assert_eq!(
        err("# c\n0 0 0 1 -1\n1 0 0 1 4\n"),
        "t.txt:3: parent 4 is out of range (there are 2 points)"
    );
    assert_eq!(err("0 0 0 NaN -1\n"), "t.txt:1: radius is NaN or infinite");
    assert_eq!(
        err("0 0 0 1 1\n1 0 0 1 0\n"),
        "t.txt:1: the parent chain of this point forms a cycle"
    );
}

#[test]
fn load_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("gtubes-formats-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let missing = dir.join("nope.swc");
    let e = load(&missing).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Io(_)));
    assert!(
        e.to_string()
            .starts_with(&format!("{}: ", missing.display())),
        "{e}"
    );

    let sub = dir.join("cells.swc");
    std::fs::create_dir_all(&sub).unwrap();
    let e = load(&sub).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::NotAFile));
    assert_eq!(
        e.to_string(),
        format!("{}: not a regular file", sub.display())
    );

    let odd = dir.join("scene.obj");
    std::fs::write(&odd, "v 0 0 0\n").unwrap();
    let e = load(&odd).unwrap_err();
    assert!(matches!(&e.kind, ErrorKind::UnknownFormat { extension } if extension == "obj"));
    assert!(
        e.to_string().ends_with(
            "unknown file format \"obj\": expected .gtubes, .swc, .trk, .tck, .trx, .vtk, .tubes \
             or .txt"
        ),
        "{e}"
    );

    // The magic wins over a misleading name.
    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&1u64.to_le_bytes());
    b.extend(record(0.0, 1.0, -1));
    let bin = dir.join("scene.bin");
    std::fs::write(&bin, &b).unwrap();
    assert_eq!(load(&bin).unwrap().tubes.len(), 1);
    let upper = dir.join("CELL.SWC");
    std::fs::write(&upper, "1 1 0 0 0 1 -1\n").unwrap();
    assert_eq!(load(&upper).unwrap().tubes.len(), 1);

    std::fs::remove_dir_all(&dir).unwrap();
}
