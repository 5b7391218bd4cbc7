//! MRtrix `.tck`: the text header (`mrtrix tracks`, the input `.tck`'s own `key: value` lines
//! when it was one, `datatype: Float32LE`, `count`, `file: . OFFSET`, `END`), then each
//! streamline's points as little-endian `f32` triples in RAS+ mm followed by a NaN triple, and
//! an infinite triple at the end. The format has no attributes (MRtrix keeps per-point values
//! in separate `.tsf` files), nor radii.

use std::io::{self, Write};

use crate::{Header, Loaded};

pub(crate) fn write_tck(w: &mut impl Write, data: &Loaded) -> io::Result<()> {
    let sections = super::vtk::sections(data);
    let mut head = String::from("mrtrix tracks\n");
    if let Some(Header::Tck(h)) = &data.header {
        for (key, value) in &h.fields {
            // A value continued over lines is written as the key repeated, one line each, which
            // MRtrix and nibabel read as the same key given several times.
            for part in value.split('\n') {
                head.push_str(&format!("{}: {}\n", one_line(key), one_line(part)));
            }
        }
    }
    head.push_str(&format!("datatype: Float32LE\ncount: {}\n", sections.len()));
    // `file: . OFFSET` names the byte after `END\n`, which depends on its own digits.
    let mut offset = head.len() + "file: . \nEND\n".len();
    loop {
        let total = head.len() + format!("file: . {offset}\nEND\n").len();
        if total == offset {
            break;
        }
        offset = total;
    }
    head.push_str(&format!("file: . {offset}\nEND\n"));
    debug_assert_eq!(head.len(), offset);
    w.write_all(head.as_bytes())?;
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    let triple = |buf: &mut Vec<u8>, v: [f32; 3]| {
        for x in v {
            buf.extend_from_slice(&x.to_le_bytes());
        }
    };
    for (_, sec) in &sections {
        for &p in sec {
            triple(&mut buf, data.tubes.points()[p as usize].center.to_array());
            if buf.len() >= 1 << 16 {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        triple(&mut buf, [f32::NAN; 3]);
    }
    triple(&mut buf, [f32::INFINITY; 3]);
    w.write_all(&buf)
}

/// A header key or value with no line break and no leading or trailing blanks, so it reads back
/// as one field.
fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ").trim().to_string()
}
