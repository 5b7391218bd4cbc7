//! Legacy VTK 4.2 `BINARY` polydata (big-endian, as the legacy format requires): `POINTS`,
//! `LINES`, then `POINT_DATA` with `radius` as the active scalars (so `vtkTubeFilter` with
//! "vary radius by scalar" and ParaView's Tube filter pick it up) and every per-point array
//! as a `FIELD`, then `CELL_DATA` with the per-line attributes.
//!
//! VTK lines cannot branch, so each tree is cut into its unbranched sections
//! ([`sections`]): a section runs from a root or a branch point down to a leaf or the next
//! branch point, and every section that leaves a branch point starts with that point's index
//! again. Every link (point, parent) is then exactly one consecutive pair of one section, so
//! the link count survives, and the points are written once (sections share indices), so the
//! point data needs no duplication. A chain (a streamline) is one section, so streamline files
//! map line for line; a per-line value of a branched tree is repeated on each of its sections.
//!
//! Version 4.2 rather than 5.1: every VTK since 4.2, ParaView, nibabel and MRtrix read it,
//! while 5.1's `OFFSETS`/`CONNECTIVITY` layout needs VTK 9. Its cell indices are `int`, so
//! the connectivity must stay below 2^31 entries ([`check`]).
//!
//! Checked by hand with VTK 9.x's own `vtkPolyDataReader` (the PyPI `vtk` wheel): it reads
//! the converted test files with the expected point and line counts, `radius` as the active
//! scalars, the other arrays as point and cell data, and `vtkTubeFilter` with
//! `VaryRadiusByAbsoluteScalar` tubes them. Not in CI (no VTK there).

use std::io::{self, Write};

use gtubes_tubes::NO_PARENT;

use crate::{Loaded, Per};

/// The unbranched sections of every tree, as (tree, point indices): trees in the order of
/// `data.lines`, each tree's sections depth first, children in increasing index order.
pub(crate) fn sections(data: &Loaded) -> Vec<(usize, Vec<u32>)> {
    let parent = data.tubes.parent();
    let n = parent.len();
    // Children lists in CSR form.
    let mut start = vec![0u32; n + 1];
    for &p in parent {
        if p != NO_PARENT {
            start[p as usize + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut child = vec![0u32; n - data.lines.len().min(n)];
    for (i, &p) in parent.iter().enumerate() {
        if p != NO_PARENT {
            child[fill[p as usize] as usize] = i as u32;
            fill[p as usize] += 1;
        }
    }
    let kids = |i: u32| &child[start[i as usize] as usize..start[i as usize + 1] as usize];
    let mut out = Vec::with_capacity(data.lines.len());
    let mut stack: Vec<(Option<u32>, u32)> = Vec::new();
    for (tree, &root) in data.lines.iter().enumerate() {
        if kids(root).len() >= 2 {
            // A forking root starts no section of its own: each child's section starts at it.
            stack.extend(kids(root).iter().rev().map(|&c| (Some(root), c)));
        } else {
            stack.push((None, root));
        }
        while let Some((from, first)) = stack.pop() {
            let mut sec: Vec<u32> = from.into_iter().collect();
            let mut cur = first;
            sec.push(cur);
            while let [only] = kids(cur) {
                cur = *only;
                sec.push(cur);
            }
            stack.extend(kids(cur).iter().rev().map(|&c| (Some(cur), c)));
            out.push((tree, sec));
        }
    }
    out
}

/// The index limits of legacy VTK: `int` cell entries.
pub(crate) fn check(data: &Loaded) -> Result<(), String> {
    let n = data.tubes.points().len() as u64;
    // Each section adds its count and, when it leaves a branch point, one repeated index.
    let size = n + 2 * data.lines.len() as u64 + 2 * n;
    if size > i32::MAX as u64 {
        return Err(format!(
            "{n} points: legacy VTK cell arrays are 32-bit; write .gtubes instead"
        ));
    }
    Ok(())
}

/// `name` as a legacy VTK token: whitespace, `%` and non-ASCII bytes as `%XX` (VTK's own
/// escaping, which the reader decodes).
fn escape(name: &str) -> String {
    let mut s = String::new();
    for &b in name.as_bytes() {
        if b.is_ascii_graphic() && b != b'%' {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    if s.is_empty() {
        s.push_str("unnamed");
    }
    s
}

fn floats(w: &mut dyn Write, vs: impl Iterator<Item = f32>) -> io::Result<()> {
    let mut buf = Vec::with_capacity(1 << 16);
    for v in vs {
        buf.extend_from_slice(&v.to_be_bytes());
        if buf.len() >= 1 << 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    buf.push(b'\n');
    w.write_all(&buf)
}

pub(crate) fn write_vtk(w: &mut dyn Write, data: &Loaded) -> io::Result<()> {
    let t = &data.tubes;
    let n = t.points().len();
    write!(
        w,
        "# vtk DataFile Version 4.2\nwritten by gtubes-formats {}\nBINARY\nDATASET POLYDATA\n\
         POINTS {n} float\n",
        env!("CARGO_PKG_VERSION")
    )?;
    floats(w, t.points().iter().flat_map(|p| p.center.to_array()))?;

    let secs = sections(data);
    let size: usize = secs.iter().map(|(_, s)| s.len() + 1).sum();
    writeln!(w, "LINES {} {size}", secs.len())?;
    let mut buf = Vec::with_capacity(1 << 16);
    for (_, s) in &secs {
        buf.extend_from_slice(&(s.len() as i32).to_be_bytes());
        for &i in s {
            buf.extend_from_slice(&(i as i32).to_be_bytes());
        }
        if buf.len() >= 1 << 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    buf.push(b'\n');
    w.write_all(&buf)?;

    // Point data: radius as the active scalars, the rest as one FIELD.
    writeln!(
        w,
        "POINT_DATA {n}\nSCALARS radius float 1\nLOOKUP_TABLE default"
    )?;
    floats(w, t.points().iter().map(|p| p.radius))?;
    let point_attrs: Vec<_> = data
        .attributes
        .iter()
        .filter(|a| a.per == Per::Point)
        .collect();
    let extra = !data.point_type.is_empty() as usize + !t.colors().is_empty() as usize;
    if point_attrs.len() + extra > 0 {
        writeln!(w, "FIELD FieldData {}", point_attrs.len() + extra)?;
        if !data.point_type.is_empty() {
            writeln!(w, "point_type 1 {n} int")?;
            let mut buf: Vec<u8> = data
                .point_type
                .iter()
                .flat_map(|v| v.to_be_bytes())
                .collect();
            buf.push(b'\n');
            w.write_all(&buf)?;
        }
        if !t.colors().is_empty() {
            writeln!(w, "colors 3 {n} float")?;
            floats(w, t.colors().iter().flatten().copied())?;
        }
        for a in point_attrs {
            writeln!(w, "{} {} {n} float", escape(&a.name), a.components)?;
            floats(w, a.values.iter().copied())?;
        }
    }

    // Cell data: each section takes its tree's row.
    let line_attrs: Vec<_> = data
        .attributes
        .iter()
        .filter(|a| a.per == Per::Line)
        .collect();
    if !line_attrs.is_empty() && !secs.is_empty() {
        writeln!(
            w,
            "CELL_DATA {}\nFIELD FieldData {}",
            secs.len(),
            line_attrs.len()
        )?;
        for a in line_attrs {
            let k = a.components;
            writeln!(w, "{} {k} {} float", escape(&a.name), secs.len())?;
            floats(
                w,
                secs.iter()
                    .flat_map(|&(t, _)| a.values[t * k..(t + 1) * k].iter().copied()),
            )?;
        }
    }
    Ok(())
}
