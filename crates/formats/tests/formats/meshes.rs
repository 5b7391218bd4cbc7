//! The mesh readers against the real files of `shared/data/mesh` (counts and boxes from its
//! README, made by an independent parser and nibabel), round trips through writers of other
//! code (gtubes-mesh's binary PLY), and hostile inputs.
//!
//! The in-repo copies (`tests/data/mesh`) always run; the navis OBJ files are read from
//! `../shared/data/mesh` when it exists.

use std::path::{Path, PathBuf};

use gtubes_formats::{load_mesh, parse_mesh, ErrorKind, Location, MeshData};

fn repo_root() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("../..")
}

fn bbox(m: &MeshData) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in &m.positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// (file, vertices, faces, bbox min, bbox max) from shared/data/README.md.
type Row = (&'static str, usize, usize, [f32; 3], [f32; 3]);

const TABLE: &[Row] = &[
    (
        "mrtrix_test_data_meshconvert_first.vtk",
        642,
        1280,
        [5.17, 5.332, 4.726],
        [27.802, 39.482, 31.741],
    ),
    (
        "mrtrix_test_data_meshconvert_in_be.vtk",
        642,
        1280,
        [-24.658, -4.186, -9.275],
        [-1.054, 29.77, 17.277],
    ),
    (
        "nibabel_ascii.gii",
        3,
        1,
        [-17.614, -66.188, 21.071],
        [-16.072, -65.402, 21.267],
    ),
    (
        "navis_hemibrain_DA1_lPN_1734350788.obj",
        6309,
        13054,
        [3616.05, 12823.9, 10863.9],
        [22064.1, 37248.1, 28623.9],
    ),
    (
        "navis_lh.obj",
        380,
        756,
        [608.007, 13136.2, 7583.0],
        [11734.5, 25045.2, 19317.2],
    ),
    (
        "navis_neuropil.obj",
        8997,
        18000,
        [-14825.6, 4836.98, 2306.53],
        [67823.3, 37345.9, 51470.2],
    ),
];

fn check(path: &Path, row: &Row) {
    let m = load_mesh(path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.positions.len(), row.1, "{}", row.0);
    assert_eq!(m.triangles.len(), row.2, "{}", row.0);
    let (lo, hi) = bbox(&m);
    for k in 0..3 {
        // The table rounds to 3 decimals or 6 significant digits.
        let tol = |v: f32| 1.5e-3f32.max(v.abs() * 1e-5);
        assert!(
            (lo[k] - row.3[k]).abs() <= tol(row.3[k]),
            "{} min {lo:?}",
            row.0
        );
        assert!(
            (hi[k] - row.4[k]).abs() <= tol(row.4[k]),
            "{} max {hi:?}",
            row.0
        );
    }
}

#[test]
fn repo_copies_match_the_reference_table() {
    let dir = repo_root().join("tests/data/mesh");
    let mut n = 0;
    for row in TABLE {
        let p = dir.join(row.0);
        if p.exists() {
            check(&p, row);
            n += 1;
        }
    }
    assert_eq!(n, 3);
}

#[test]
fn shared_meshes_match_the_reference_table() {
    let dir = repo_root().join("../shared/data/mesh");
    if !dir.exists() {
        eprintln!("skipped: {} is not there", dir.display());
        return;
    }
    for row in TABLE {
        check(&dir.join(row.0), row);
    }
}

/// `first.vtk` (ASCII) and `in_be.vtk` (BINARY big-endian) share their connectivity.
#[test]
fn ascii_and_binary_vtk_share_connectivity() {
    let dir = repo_root().join("tests/data/mesh");
    let a = load_mesh(&dir.join("mrtrix_test_data_meshconvert_first.vtk")).unwrap();
    let b = load_mesh(&dir.join("mrtrix_test_data_meshconvert_in_be.vtk")).unwrap();
    assert_eq!(a.triangles, b.triangles);
    assert_ne!(a.positions, b.positions);
}

#[test]
fn gifti_ascii_values_and_the_cut_out_base64_file() {
    let dir = repo_root().join("tests/data/mesh");
    let m = load_mesh(&dir.join("nibabel_ascii.gii")).unwrap();
    assert_eq!(m.triangles, [[0, 1, 2]]);
    let p = m.positions[1].to_array();
    let want = [-16.705893f64, -66.054337, 21.232786];
    assert!(
        (0..3).all(|k| (f64::from(p[k]) - want[k]).abs() < 1e-5),
        "{p:?}"
    );
    // base64bin.gii: 10 vertices, triangles indexing vertices 1123..25604 (nibabel agrees).
    let e = load_mesh(&dir.join("nibabel_base64bin.gii")).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains(
            "nibabel_base64bin.gii: triangle 0 uses vertex 6402, but the file has 10 vertices"
        ),
        "{s}"
    );
}

/// The base64 file's vertices decode to nibabel's values; its triangles are re-indexed so the
/// file is valid, re-encoded (also zlib-compressed) and read back.
#[test]
fn gifti_base64_and_gzip_encodings() {
    let text =
        std::fs::read_to_string(repo_root().join("tests/data/mesh/nibabel_base64bin.gii")).unwrap();
    // Replace the triangle array with 0 1 2 as ASCII: the vertex array stays base64.
    let start = text.rfind("<DataArray").unwrap();
    let fixed = format!(
        "{}<DataArray Intent=\"NIFTI_INTENT_TRIANGLE\" DataType=\"NIFTI_TYPE_INT32\" Dim0=\"1\" Dim1=\"3\" Encoding=\"ASCII\"><Data>0 1 2</Data></DataArray></GIFTI>",
        &text[..start]
    );
    let m = parse_mesh("fixed.gii", fixed.as_bytes()).unwrap();
    assert_eq!(m.positions.len(), 10);
    // nibabel: darrays[0].data[0] = [155.17539, 135.58105, 98.30715]
    let p = m.positions[0].to_array();
    assert!(
        (p[0] - 155.17539).abs() < 1e-4 && (p[2] - 98.30715).abs() < 1e-4,
        "{p:?}"
    );
    // GZipBase64Binary of the same vertices: zlib of the raw little-endian floats.
    let raw: Vec<u8> = m
        .positions
        .iter()
        .flat_map(|p| p.to_array())
        .flat_map(f32::to_le_bytes)
        .collect();
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    std::io::Write::write_all(&mut z, &raw).unwrap();
    let b64 = encode64(&z.finish().unwrap());
    let gz = format!(
        "<GIFTI><DataArray Intent=\"NIFTI_INTENT_POINTSET\" DataType=\"NIFTI_TYPE_FLOAT32\" Dim0=\"10\" Dim1=\"3\" Encoding=\"GZipBase64Binary\" Endian=\"LittleEndian\"><Data>{b64}</Data></DataArray><DataArray Intent=\"NIFTI_INTENT_TRIANGLE\" DataType=\"NIFTI_TYPE_INT32\" Dim0=\"1\" Dim1=\"3\" Encoding=\"Base64Binary\"><Data>{}</Data></DataArray></GIFTI>",
        encode64(&[0i32, 1, 2].iter().flat_map(|i| i.to_le_bytes()).collect::<Vec<u8>>())
    );
    let g = parse_mesh("gz.gii", gz.as_bytes()).unwrap();
    assert_eq!(g.positions, m.positions);
    assert_eq!(g.triangles, [[0, 1, 2]]);
    // A bomb: Dim0 far beyond what 1032-fold zlib expansion of the text could give.
    let bomb = gz.replace("Dim0=\"10\"", "Dim0=\"100000000\"");
    let e = parse_mesh("bomb.gii", bomb.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("cannot come from"), "{e}");
}

fn encode64(b: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in b.chunks(3) {
        let v = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn obj_polygons_negative_indices_and_colours() {
    let obj = b"# quad and a triangle\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 1 1 1\nf 1/1/1 2//2 3 4\nf -4 -2 -1\n";
    let m = parse_mesh("q.obj", obj).unwrap();
    assert_eq!(m.triangles, [[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    assert_eq!(m.colors[0], [255, 0, 0]);
    let e = parse_mesh("q.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err();
    assert_eq!(e.location, Location::Line(3));
    assert!(
        e.to_string()
            .contains("vertex index 3 does not name one of the 2 vertices"),
        "{e}"
    );
    let e = parse_mesh("q.obj", b"v 0 zero 0\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "q.obj:1: vertex: expected a number, found `zero`"
    );
}

/// PLY: the binary little-endian writer of gtubes-mesh's tessellation (other code) read back
/// exactly; the same data in ASCII and big-endian.
#[test]
fn ply_in_three_encodings() {
    let pos = [
        [0.0f32, 0.0, 0.0],
        [1.5, 0.0, 0.0],
        [0.0, 2.5, -1.0],
        [1.0, 1.0, 1.0],
    ];
    let faces: [&[u32]; 2] = [&[0, 1, 2], &[0, 2, 3, 1]];
    let header = |f: &str| {
        format!("ply\nformat {f} 1.0\ncomment made by a test\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n")
    };
    let mut ascii = header("ascii");
    for (k, p) in pos.iter().enumerate() {
        ascii += &format!("{} {} {} {} 0 0\n", p[0], p[1], p[2], 10 * k);
    }
    for f in faces {
        ascii += &format!(
            "{} {}\n",
            f.len(),
            f.iter().map(u32::to_string).collect::<Vec<_>>().join(" ")
        );
    }
    let bin = |big: bool| {
        let mut b = header(if big {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        })
        .into_bytes();
        for (k, p) in pos.iter().enumerate() {
            for c in p {
                b.extend(if big {
                    c.to_be_bytes()
                } else {
                    c.to_le_bytes()
                });
            }
            b.extend([10 * k as u8, 0, 0]);
        }
        for f in faces {
            b.push(f.len() as u8);
            for i in f {
                b.extend(if big {
                    (*i as i32).to_be_bytes()
                } else {
                    (*i as i32).to_le_bytes()
                });
            }
        }
        b
    };
    for bytes in [ascii.into_bytes(), bin(false), bin(true)] {
        let m = parse_mesh("t.ply", &bytes).unwrap();
        assert_eq!(
            m.positions.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
            pos
        );
        assert_eq!(m.triangles, [[0, 1, 2], [0, 2, 3], [0, 3, 1]]);
        assert_eq!(m.colors[3], [30, 0, 0]);
    }
    // A count that the bytes cannot hold is refused before allocating.
    let huge = bin(false);
    let huge = String::from_utf8_lossy(&huge).replace("element face 2", "element face 4000000000");
    let e = parse_mesh("t.ply", huge.as_bytes()).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::TooLarge(_)), "{e}");
    assert_eq!(e.location, Location::Line(11));
}

fn stl_binary(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = b"solid but binary".to_vec();
    b.resize(80, b' ');
    b.extend((tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend([0u8; 12]);
        for v in t {
            for c in v {
                b.extend(c.to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    b
}

#[test]
fn stl_binary_and_ascii_weld_shared_corners() {
    let tris = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
    ];
    let bin = parse_mesh("b.stl", &stl_binary(&tris)).unwrap();
    assert_eq!(bin.positions.len(), 4);
    assert_eq!(bin.triangles, [[0, 1, 2], [1, 3, 2]]);
    let mut ascii = String::from("solid two\n");
    for t in &tris {
        ascii += "  facet normal 0 0 1\n    outer loop\n";
        for v in t {
            ascii += &format!("      vertex {} {} {}\n", v[0], v[1], v[2]);
        }
        ascii += "    endloop\n  endfacet\n";
    }
    ascii += "endsolid two\n";
    let a = parse_mesh("a.stl", ascii.as_bytes()).unwrap();
    assert_eq!((a.positions, a.triangles), (bin.positions, bin.triangles));
    let mut cut = stl_binary(&tris);
    cut.truncate(120);
    let e = parse_mesh("cut.stl", &cut).unwrap_err();
    assert_eq!(
        e.to_string(),
        "cut.stl: byte 84: file is truncated: it needs 184 bytes but has 120"
    );
    let e = parse_mesh(
        "a.stl",
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nendloop\nendfacet\n",
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "a.stl:6: the facet from line 2 has 1 vertices, not 3"
    );
}

#[test]
fn vtk_mesh_errors() {
    let base = "# vtk DataFile Version 1.0\n\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n";
    let ok = format!("{base}POLYGONS 1 4\n3 0 1 2\n");
    assert_eq!(
        parse_mesh("m.vtk", ok.as_bytes()).unwrap().triangles,
        [[0, 1, 2]]
    );
    let bad = format!("{base}POLYGONS 1 4\n3 0 1 7\n");
    let e = parse_mesh("m.vtk", bad.as_bytes()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "m.vtk: POLYGONS: cell 0 uses point 7, but there are 3 points"
    );
    let lines = format!("{base}LINES 1 3\n2 0 1\n");
    let e = parse_mesh("m.vtk", lines.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("no POLYGONS section"), "{e}");
    let e = parse_mesh(
        "m.vtk",
        format!("{base}POLYGONS 1000000 4000000\n3 0 1 2\n").as_bytes(),
    )
    .unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated { .. }), "{e}");
    let e = parse_mesh("m.off", b"OFF").unwrap_err();
    assert!(e.to_string().contains("unknown mesh format \"off\""), "{e}");
}
