//! TrackVis `.trk` version 2, little-endian: the layout `trk.rs` reads (a 1000-byte header,
//! then per streamline an `i32` count, `count × (3 + n_scalars)` `f32`, `n_properties` `f32`).
//!
//! Points are RAS+ mm in a [`Loaded`]; the file stores TrackVis voxmm. The writer applies the
//! exact inverse (in `f64`, then rounded to `f32`) of the affine the reader and nibabel apply
//! (`trk::voxmm_to_rasmm`), so reading the file back gives the points again to `f32` rounding.
//!
//! The header ([`header_for`]): a `.trk` input's own (dims, voxel size, voxel order,
//! `vox_to_ras`), so a converted file round-trips; a TRX input's `VOXEL_TO_RASMM` and
//! `DIMENSIONS`; otherwise a RAS header with 1 mm voxels whose `vox_to_ras` is the identity
//! except for a whole-millimetre translation to the floor of the bounds' minimum, and dims that
//! cover the bounds (so every point lies inside the volume, as TrackVis wants, even for the
//! negative coordinates of brain data).
//!
//! Per-point attributes become scalars, per-line ones properties, under nibabel's names
//! (`colors\03` for 3 components). The header has 10 name slots of 20 bytes for each, so
//! attributes beyond 10, or with a name too long to encode, are left out ([`plan`];
//! `save_warnings` names them).

use std::io::{self, Write};

use crate::orient;
use crate::trk::voxmm_to_rasmm;
use crate::{Attribute, Header, Loaded, Per, TrkHeader};

/// Name slots per kind in a TrackVis header.
const SLOTS: usize = 10;

/// Which attributes go into the file: indices into `data.attributes`.
pub(crate) struct Plan {
    pub(crate) scalars: Vec<usize>,
    pub(crate) properties: Vec<usize>,
    /// Names of the attributes left out, with the reason.
    pub(crate) dropped: Vec<String>,
}

/// The 20-byte name field nibabel writes for `a`, if it fits.
fn encoded_name(a: &Attribute) -> Option<Vec<u8>> {
    let mut n = a.name.as_bytes().to_vec();
    if n.is_empty() || n.contains(&0) {
        return None;
    }
    if a.components > 1 {
        n.push(0);
        n.extend_from_slice(a.components.to_string().as_bytes());
    }
    (n.len() <= 20).then_some(n)
}

pub(crate) fn plan(data: &Loaded) -> Plan {
    let mut p = Plan {
        scalars: Vec::new(),
        properties: Vec::new(),
        dropped: Vec::new(),
    };
    let mut totals = [0usize; 2];
    for (i, a) in data.attributes.iter().enumerate() {
        let (list, total) = match a.per {
            Per::Point => (&mut p.scalars, &mut totals[0]),
            Per::Line => (&mut p.properties, &mut totals[1]),
        };
        if encoded_name(a).is_none() {
            p.dropped
                .push(format!("`{}` (name too long for 20 bytes)", a.name));
        } else if list.len() == SLOTS {
            p.dropped
                .push(format!("`{}` (the header has only {SLOTS} names)", a.name));
        } else if *total + a.components > i16::MAX as usize - 3 {
            p.dropped.push(format!("`{}` (too many values)", a.name));
        } else {
            list.push(i);
            *total += a.components;
        }
    }
    p
}

/// The header a `.trk` of `data` gets (see the module documentation).
pub(crate) fn header_for(data: &Loaded) -> TrkHeader {
    match &data.header {
        Some(Header::Trk(h)) => return h.clone(),
        Some(Header::Trx(h)) => {
            if let (Some(m), Some(d)) = (h.voxel_to_rasmm, h.dimensions) {
                if let Some(o) = orient::of_affine(&m) {
                    let voxel = [0, 1, 2].map(|c| {
                        let n = (0..3).map(|r| m[r][c] * m[r][c]).sum::<f64>().sqrt() as f32;
                        if n > 0.0 && n.is_finite() {
                            n
                        } else {
                            1.0
                        }
                    });
                    return TrkHeader {
                        dims: d.map(|v| v.clamp(1, i16::MAX as u64) as i16),
                        voxel_size: voxel,
                        voxel_order: orient::codes(&o),
                        vox_to_ras: m.map(|row| row.map(|v| v as f32)),
                        vox_to_ras_recorded: true,
                        version: 2,
                        n_count: 0,
                        big_endian: false,
                    };
                }
            }
        }
        _ => {}
    }
    let (lo, hi) = bounds(data);
    let mut vox_to_ras = [[0.0f32; 4]; 4];
    let mut dims = [1i16; 3];
    for i in 0..3 {
        vox_to_ras[i][i] = 1.0;
        let t = lo[i].floor();
        vox_to_ras[i][3] = t;
        // Voxel k spans indices k - 1/2 .. k + 1/2 (TrackVis' voxel centres).
        dims[i] = ((hi[i] - t + 0.5).floor() + 1.0).clamp(1.0, i16::MAX as f32) as i16;
    }
    vox_to_ras[3][3] = 1.0;
    TrkHeader {
        dims,
        voxel_size: [1.0; 3],
        voxel_order: "RAS".into(),
        vox_to_ras,
        vox_to_ras_recorded: true,
        version: 2,
        n_count: 0,
        big_endian: false,
    }
}

/// Bounds of the point centres; the unit cube at the origin for no points.
pub(crate) fn bounds(data: &Loaded) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in data.tubes.points() {
        let c = p.center.to_array();
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    if data.tubes.points().is_empty() {
        return ([0.0; 3], [0.0; 3]);
    }
    (lo, hi)
}

/// The RAS+ mm → voxmm affine for `h`, or why it has none.
pub(crate) fn rasmm_to_voxmm(h: &TrkHeader) -> Result<[[f64; 4]; 4], String> {
    if h.voxel_size.iter().any(|v| !v.is_finite() || *v == 0.0) {
        return Err(format!(
            "voxel_size {:?} must be finite and non-zero",
            h.voxel_size
        ));
    }
    let v2r = h.vox_to_ras.map(|row| row.map(f64::from));
    let affine_ornt = orient::of_affine(&v2r).ok_or("vox_to_ras is singular")?;
    let header_ornt = orient::from_codes(h.voxel_order.as_bytes())
        .ok_or_else(|| format!("voxel_order {:?} is not like LPS", h.voxel_order))?;
    let dims = h.dims.map(f64::from);
    let full = voxmm_to_rasmm(dims, h.voxel_size, &v2r, &header_ornt, &affine_ornt);
    orient::invert_affine(&full).ok_or_else(|| "the voxmm to RAS affine is singular".into())
}

pub(crate) fn write_trk(w: &mut impl Write, data: &Loaded) -> io::Result<()> {
    let h = header_for(data);
    let inv = rasmm_to_voxmm(&h).map_err(io::Error::other)?;
    let plan = plan(data);
    let sections = super::vtk::sections(data);
    let attrs = &data.attributes;
    let n_scalars: usize = plan.scalars.iter().map(|&i| attrs[i].components).sum();
    let n_props: usize = plan.properties.iter().map(|&i| attrs[i].components).sum();

    let mut hdr = vec![0u8; 1000];
    let put = |hdr: &mut Vec<u8>, at: usize, b: &[u8]| hdr[at..at + b.len()].copy_from_slice(b);
    put(&mut hdr, 0, b"TRACK\0");
    for k in 0..3 {
        put(&mut hdr, 6 + 2 * k, &h.dims[k].to_le_bytes());
        put(&mut hdr, 12 + 4 * k, &h.voxel_size[k].to_le_bytes());
    }
    put(&mut hdr, 36, &(n_scalars as i16).to_le_bytes());
    for (slot, &i) in plan.scalars.iter().enumerate() {
        put(
            &mut hdr,
            38 + 20 * slot,
            &encoded_name(&attrs[i]).unwrap_or_default(),
        );
    }
    put(&mut hdr, 238, &(n_props as i16).to_le_bytes());
    for (slot, &i) in plan.properties.iter().enumerate() {
        put(
            &mut hdr,
            240 + 20 * slot,
            &encoded_name(&attrs[i]).unwrap_or_default(),
        );
    }
    for r in 0..4 {
        for c in 0..4 {
            put(
                &mut hdr,
                440 + 16 * r + 4 * c,
                &h.vox_to_ras[r][c].to_le_bytes(),
            );
        }
    }
    put(&mut hdr, 948, h.voxel_order.as_bytes());
    let n_count = i32::try_from(sections.len()).unwrap_or(0);
    put(&mut hdr, 988, &n_count.to_le_bytes());
    put(&mut hdr, 992, &2i32.to_le_bytes());
    put(&mut hdr, 996, &1000i32.to_le_bytes());
    w.write_all(&hdr)?;

    let a: [[f64; 4]; 3] = [inv[0], inv[1], inv[2]];
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    for (tree, sec) in &sections {
        let n = i32::try_from(sec.len())
            .map_err(|_| io::Error::other("a streamline has more than 2^31 points"))?;
        buf.extend_from_slice(&n.to_le_bytes());
        for &p in sec {
            let c = data.tubes.points()[p as usize]
                .center
                .to_array()
                .map(f64::from);
            for row in &a {
                let v = row[0] * c[0] + row[1] * c[1] + row[2] * c[2] + row[3];
                buf.extend_from_slice(&(v as f32).to_le_bytes());
            }
            for &i in &plan.scalars {
                let k = attrs[i].components;
                for v in &attrs[i].values[p as usize * k..(p as usize + 1) * k] {
                    buf.extend_from_slice(&v.to_le_bytes());
                }
            }
            if buf.len() >= 1 << 16 {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        for &i in &plan.properties {
            let k = attrs[i].components;
            for v in &attrs[i].values[tree * k..(tree + 1) * k] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    w.write_all(&buf)
}
