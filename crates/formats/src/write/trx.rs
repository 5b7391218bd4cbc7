//! TRX: an uncompressed zip (members stored and 64-byte aligned, so readers can map them) of
//! `header.json` (`DIMENSIONS`, `VOXEL_TO_RASMM`, `NB_VERTICES`, `NB_STREAMLINES`),
//! `positions.3.float32` (`float16` when the input TRX had float16 positions: they are exactly
//! representable), `offsets.uint64` (`uint32` when the input had it and the count fits) with
//! `NB_STREAMLINES + 1` entries ending in `NB_VERTICES`, as trx-python 0.6 writes, and the
//! attributes as `dpv/NAME[.K].float32` and `dps/NAME[.K].float32`.
//!
//! The reference volume: a TRX input's own; a `.trk` input's `dims` and `vox_to_ras`;
//! otherwise the same 1 mm RAS volume covering the bounds as the `.trk` writer's
//! (`trk::header_for`). Positions are RAS+ mm in TRX, so the volume does not change them.
//!
//! Attribute names become file names: a `/`, `.`, NUL or other character that a member name
//! cannot keep apart is replaced by `_` (`save_warnings` says so), and a name used twice for the
//! same kind is written once.

use std::io::{self, Seek, Write};

use half::f16;
use zip::write::SimpleFileOptions;

use crate::{Header, Loaded, Per};

/// A member name for attribute `name`: its characters, with those that would change how the
/// reader splits `NAME[.K].TYPE` (or the zip path) replaced by `_`.
pub(crate) fn member_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c == '/' || c == '.' || c == '\\' || c.is_control() {
                '_'
            } else {
                c
            }
        })
        .collect();
    if s.is_empty() {
        "_".into()
    } else {
        s
    }
}

/// (positions dtype, offsets dtype) to write.
fn dtypes(data: &Loaded, vertices: usize) -> (&'static str, &'static str) {
    match &data.header {
        Some(Header::Trx(h)) => (
            if h.positions == "float16" {
                "float16"
            } else {
                "float32"
            },
            if h.offsets == "uint32" && vertices <= u32::MAX as usize {
                "uint32"
            } else {
                "uint64"
            },
        ),
        _ => ("float32", "uint64"),
    }
}

/// The reference volume: (`DIMENSIONS`, `VOXEL_TO_RASMM`).
fn volume(data: &Loaded) -> ([u64; 3], [[f64; 4]; 4]) {
    if let Some(Header::Trx(h)) = &data.header {
        if let (Some(d), Some(m)) = (h.dimensions, h.voxel_to_rasmm) {
            return (d, m);
        }
    }
    let h = super::trk::header_for(data);
    let d = h.dims.map(|v| v.max(1) as u64);
    (d, h.vox_to_ras.map(|row| row.map(f64::from)))
}

pub(crate) fn write_trx<W: Write + Seek>(w: W, data: &Loaded) -> io::Result<()> {
    let sections = super::vtk::sections(data);
    let vertices: usize = sections.iter().map(|(_, s)| s.len()).sum();
    let (pos_type, off_type) = dtypes(data, vertices);
    let (dims, affine) = volume(data);
    let header = serde_json::json!({
        "DIMENSIONS": dims,
        "VOXEL_TO_RASMM": affine,
        "NB_VERTICES": vertices,
        "NB_STREAMLINES": sections.len(),
    });
    let zerr = |e: zip::result::ZipError| io::Error::other(e.to_string());
    let opts = |bytes: usize| {
        SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(bytes as u64 >= u32::MAX as u64)
            .with_alignment(64)
    };
    let mut z = zip::ZipWriter::new(w);
    let json = serde_json::to_vec(&header).map_err(io::Error::other)?;
    z.start_file("header.json", opts(json.len()))
        .map_err(zerr)?;
    z.write_all(&json)?;

    let psize = if pos_type == "float16" { 2 } else { 4 };
    z.start_file(
        format!("positions.3.{pos_type}"),
        opts(vertices * 3 * psize),
    )
    .map_err(zerr)?;
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    for (_, sec) in &sections {
        for &p in sec {
            for v in data.tubes.points()[p as usize].center.to_array() {
                if psize == 2 {
                    buf.extend_from_slice(&f16::from_f32(v).to_le_bytes());
                } else {
                    buf.extend_from_slice(&v.to_le_bytes());
                }
            }
            if buf.len() >= 1 << 16 {
                z.write_all(&buf)?;
                buf.clear();
            }
        }
    }
    z.write_all(&buf)?;
    buf.clear();

    let osize = if off_type == "uint32" { 4 } else { 8 };
    z.start_file(
        format!("offsets.{off_type}"),
        opts((sections.len() + 1) * osize),
    )
    .map_err(zerr)?;
    let mut at = 0u64;
    for o in sections
        .iter()
        .map(|(_, s)| s.len())
        .chain(std::iter::once(0))
    {
        if osize == 4 {
            buf.extend_from_slice(&(at as u32).to_le_bytes());
        } else {
            buf.extend_from_slice(&at.to_le_bytes());
        }
        at += o as u64;
        if buf.len() >= 1 << 16 {
            z.write_all(&buf)?;
            buf.clear();
        }
    }
    z.write_all(&buf)?;
    buf.clear();

    let mut seen = std::collections::HashSet::new();
    for a in &data.attributes {
        let dir = match a.per {
            Per::Point => "dpv",
            Per::Line => "dps",
        };
        let base = member_name(&a.name);
        if !seen.insert((dir, base.clone())) {
            continue;
        }
        let k = a.components;
        let member = if k == 1 {
            format!("{dir}/{base}.float32")
        } else {
            format!("{dir}/{base}.{k}.float32")
        };
        let rows = match a.per {
            Per::Point => vertices,
            Per::Line => sections.len(),
        };
        z.start_file(member, opts(rows * k * 4)).map_err(zerr)?;
        let row = |r: usize, buf: &mut Vec<u8>| {
            for v in &a.values[r * k..(r + 1) * k] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        };
        for (tree, sec) in &sections {
            match a.per {
                Per::Point => sec.iter().for_each(|&p| row(p as usize, &mut buf)),
                Per::Line => row(*tree, &mut buf),
            }
            if buf.len() >= 1 << 16 {
                z.write_all(&buf)?;
                buf.clear();
            }
        }
        z.write_all(&buf)?;
        buf.clear();
    }
    z.finish().map_err(zerr)?;
    Ok(())
}
