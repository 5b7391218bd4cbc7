//! PNG and NumPy writers: files that other tools can read back.

use std::path::PathBuf;

use gtubes_formats::{read_npy_f32, write_npy_f32, write_png_rgb8, ErrorKind};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gtubes-formats-images-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn npy_round_trip() {
    let path = scratch("depth.npy");
    let (h, w) = (3, 5);
    let mut data: Vec<f32> = (0..h * w).map(|i| i as f32 * 0.25 - 1.0).collect();
    data[4] = f32::INFINITY; // a miss in a depth buffer
    data[7] = f32::NAN;
    write_npy_f32(&path, &[h, w], &data).unwrap();
    let (shape, back) = read_npy_f32(&path).unwrap();
    assert_eq!(shape, [h, w]);
    assert_eq!(
        back.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        data.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

/// Byte-level checks of what `numpy.load` requires (numpy `lib/format.py`, version 1.0).
#[test]
fn npy_header_is_what_numpy_reads() {
    let path = scratch("aov.npy");
    write_npy_f32(&path, &[2, 4, 3], &[0.5; 24]).unwrap();
    let b = std::fs::read(&path).unwrap();
    assert_eq!(&b[..6], b"\x93NUMPY");
    assert_eq!(&b[6..8], &[1, 0]);
    let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0);
    assert_eq!(b[10 + hlen - 1], b'\n');
    let dict = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
    assert!(
        dict.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 4, 3), }"),
        "{dict}"
    );
    assert!(dict.trim_end_matches('\n').ends_with(['}', ' ']));
    assert_eq!(b.len(), 10 + hlen + 24 * 4);
    assert_eq!(&b[10 + hlen..10 + hlen + 4], &0.5f32.to_le_bytes());
}

#[test]
fn npy_rejects_wrong_length() {
    let e = write_npy_f32(&scratch("bad.npy"), &[2, 2], &[0.0; 3]).unwrap_err();
    assert!(matches!(
        e.kind,
        ErrorKind::SizeMismatch {
            expected: 4,
            found: 3
        }
    ));
    let e = write_npy_f32(&scratch("bad.npy"), &[usize::MAX, 2], &[0.0; 3]).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::SizeMismatch { .. }));
}

#[test]
fn png_decodes_back() {
    let path = scratch("img.png");
    let (w, h) = (7u32, 3u32);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 256) as u8).collect();
    write_png_rgb8(&path, w, h, &rgb).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (w, h));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    assert_eq!(&buf[..info.buffer_size()], &rgb[..]);
}

#[test]
fn png_rejects_wrong_length() {
    let e = write_png_rgb8(&scratch("bad.png"), 2, 2, &[0; 11]).unwrap_err();
    assert!(
        matches!(
            e.kind,
            ErrorKind::SizeMismatch {
                expected: 12,
                found: 11
            }
        ),
        "{e}"
    );
    let e = write_png_rgb8(&scratch("bad.png"), 0, 2, &[]).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::SizeMismatch { .. }));
    let e = write_png_rgb8(&scratch("no/such/dir.png"), 1, 1, &[0; 3]).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Io(_)), "{e}");
}
