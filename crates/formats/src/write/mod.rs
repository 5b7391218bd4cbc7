//! Writing a [`Loaded`] to a file: [`save`] picks the format by extension (`.gtubes`, `.swc`,
//! `.vtk`, `.tubes`, and the tractography formats `.trk`, `.tck`, `.trx`), checks that the data can be written, and writes through a temporary file
//! next to the target that is renamed over it only once complete, so a failed or interrupted
//! write never leaves a truncated file under the target's name (nor destroys the input when
//! converting a file onto itself).
//!
//! What a format cannot hold (attributes in SWC, colours in `.tubes`, ...) is listed by
//! [`save_warnings`], so the caller can say so: nothing is dropped silently.

mod swc;
mod tck;
mod trk;
mod trx;
mod tubes;
mod vtk;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use gtubes_tubes::NO_PARENT;

use crate::native::write::{max_attribute_name, write_native};
use crate::{ErrorKind, FormatError, Loaded, Location, Per};

/// The output formats [`save`] writes, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Out {
    Native,
    Swc,
    Vtk,
    Tubes,
    Trk,
    Tck,
    Trx,
}

impl Out {
    fn from_path(path: &Path) -> Option<Out> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "gtubes" => Some(Out::Native),
            "swc" => Some(Out::Swc),
            "vtk" => Some(Out::Vtk),
            "tubes" => Some(Out::Tubes),
            "trk" => Some(Out::Trk),
            "tck" => Some(Out::Tck),
            "trx" => Some(Out::Trx),
            _ => None,
        }
    }
}

/// Writes `data` to `path` in the format its extension names: `.gtubes` (native, keeps
/// everything), `.swc`, `.vtk` (legacy VTK 4.2 binary polydata), `.tubes` (the peer
/// benchmarks' binary point list), or the tractography formats `.trk` (TrackVis v2; the input
/// `.trk`'s header kept), `.tck` (MRtrix) and `.trx` (stored zip). Trees are written to the
/// streamline formats as their unbranched sections, each repeating its branch point.
///
/// The file appears complete or not at all (written to a temporary file in the same
/// directory, then renamed). Errors name `path`: an unknown extension, data that this format
/// cannot represent (more points than its 32-bit indices address, an inconsistent
/// [`Loaded`]), or an I/O failure. What the format cannot keep is not an error; see
/// [`save_warnings`].
///
/// ```
/// # let dir = std::env::temp_dir().join(format!("gtubes-doc-save-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir).unwrap();
/// let swc = b"1 1 0 0 0 1 -1\n2 3 0 5 0 0.5 1\n3 3 1 9 0 0.25 2\n4 3 -1 9 0 0.25 2\n";
/// let cell = gtubes_formats::parse_swc("cell.swc", swc)?;
/// let path = dir.join("cell.gtubes");
/// gtubes_formats::save(&path, &cell)?;
/// let back = gtubes_formats::load(&path)?;
/// assert_eq!(back.tubes.points(), cell.tubes.points());
/// assert_eq!(back.tubes.parent(), cell.tubes.parent());
/// assert_eq!(back.point_type, [1, 3, 3, 3]);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), gtubes_formats::FormatError>(())
/// ```
pub fn save(path: &Path, data: &Loaded) -> Result<(), FormatError> {
    let name = path.display().to_string();
    let Some(out) = Out::from_path(path) else {
        let extension = path.extension().map(|e| e.to_string_lossy().into_owned());
        let kind = ErrorKind::UnknownOutputFormat {
            extension: extension.unwrap_or_default(),
        };
        return Err(FormatError::new(name, Location::None, kind));
    };
    check(out, data)
        .map_err(|msg| FormatError::new(&*name, Location::None, ErrorKind::CannotWrite(msg)))?;
    let tmp = temp_path(path);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        match out {
            Out::Native => write_native(&mut w, data)?,
            Out::Swc => swc::write_swc(&mut w, data, &save_warnings(path, data))?,
            Out::Vtk => vtk::write_vtk(&mut w, data)?,
            Out::Tubes => tubes::write_tubes(&mut w, data)?,
            Out::Trk => trk::write_trk(&mut w, data)?,
            Out::Tck => tck::write_tck(&mut w, data)?,
            Out::Trx => trx::write_trx(&mut w, data)?,
        }
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        FormatError::new(name, Location::None, ErrorKind::Io(e))
    })
}

/// What [`save`] to `path` would not keep of `data`, one sentence each (empty for an unknown
/// extension, which [`save`] refuses). `.gtubes` keeps everything the file formats carry, but no
/// format has a slot for the per-point opacity and material ids a scene file or `--opacity-by`
/// gives the tubes.
///
/// ```
/// let cell = gtubes_formats::parse_swc("cell.swc", b"1 1 0 0 0 1 -1\n2 3 0 5 0 0.5 1\n")?;
/// let lost = gtubes_formats::save_warnings(std::path::Path::new("cell.tubes"), &cell);
/// assert_eq!(lost, ["the SWC types (point_type) are not kept: .tubes has no type column"]);
/// # Ok::<(), gtubes_formats::FormatError>(())
/// ```
pub fn save_warnings(path: &Path, data: &Loaded) -> Vec<String> {
    let Some(out) = Out::from_path(path) else {
        return Vec::new();
    };
    let ext = match out {
        Out::Native => ".gtubes",
        Out::Swc => ".swc",
        Out::Vtk => ".vtk",
        Out::Tubes => ".tubes",
        Out::Trk => ".trk",
        Out::Tck => ".tck",
        Out::Trx => ".trx",
    };
    let mut w = Vec::new();
    if !data.tubes.opacity().is_empty() {
        w.push(format!(
            "the per-point opacity is not kept: {ext} has no opacity (give --opacity-by or \
             the scene file when rendering)"
        ));
    }
    if !data.tubes.material().is_empty() {
        w.push(format!(
            "the per-point material ids are not kept: {ext} has no materials"
        ));
    }
    if out == Out::Native {
        return w;
    }
    let names = |per: Per| {
        let v: Vec<&str> = data
            .attributes
            .iter()
            .filter(|a| a.per == per)
            .map(|a| a.name.as_str())
            .collect();
        v.join(", ")
    };
    let (point_attrs, line_attrs) = (names(Per::Point), names(Per::Line));
    if out == Out::Vtk {
        if !data.point_type.is_empty() {
            w.push(
                "the SWC types are written as the VTK point array `point_type`, which readers \
                 load as an attribute"
                    .to_string(),
            );
        }
        let sections = vtk::sections(data).len();
        if !line_attrs.is_empty() && sections != data.lines.len() {
            w.push(format!(
                "the per-line attributes ({line_attrs}) are repeated on each of the {sections} \
                 unbranched sections of the {} trees",
                data.lines.len()
            ));
        }
        if !data.radius_is_default {
            w.push(
                "radii are written as the point array `radius` (vtkTubeFilter's input; \
                 `gtubes render` takes it as the radius again)"
                    .to_string(),
            );
        }
        return w;
    }
    if matches!(out, Out::Trk | Out::Tck | Out::Trx) {
        streamline_warnings(out, ext, data, &mut w);
        return w;
    }
    if out == Out::Tubes && !data.point_type.is_empty() {
        w.push(format!(
            "the SWC types (point_type) are not kept: {ext} has no type column"
        ));
    }
    if !data.tubes.colors().is_empty() {
        w.push(format!(
            "the per-point colours are not kept: {ext} has no colours"
        ));
    }
    if !point_attrs.is_empty() {
        w.push(format!(
            "the per-point attributes ({point_attrs}) are not kept: {ext} has no attributes"
        ));
    }
    if !line_attrs.is_empty() {
        w.push(format!(
            "the per-line attributes ({line_attrs}) are not kept: {ext} has no attributes"
        ));
    }
    w
}

/// Why `data` cannot be written as `out`, if it cannot: a [`Loaded`] built by hand may break
/// the invariants the parsers guarantee, and each format has its own index limits.
fn check(out: Out, data: &Loaded) -> Result<(), String> {
    let t = &data.tubes;
    let n = t.points().len();
    if t.parent().len() != n {
        return Err(format!("{} parents for {n} points", t.parent().len()));
    }
    if let Some(i) = t
        .parent()
        .iter()
        .position(|&p| p != NO_PARENT && p as usize >= n)
    {
        return Err(format!(
            "point {i}: parent {} is out of range",
            t.parent()[i]
        ));
    }
    if !t.colors().is_empty() && t.colors().len() != n {
        return Err(format!("{} colours for {n} points", t.colors().len()));
    }
    if !data.point_type.is_empty() && data.point_type.len() != n {
        return Err(format!(
            "{} point types for {n} points",
            data.point_type.len()
        ));
    }
    let roots = t.parent().iter().filter(|&&p| p == NO_PARENT).count();
    let lines_ok = data.lines.len() == roots
        && data
            .lines
            .iter()
            .all(|&l| (l as usize) < n && t.parent()[l as usize] == NO_PARENT)
        && data.lines.windows(2).all(|w| w[0] < w[1]);
    if !lines_ok {
        return Err("`lines` is not the list of roots in increasing order".into());
    }
    for a in &data.attributes {
        let rows = match a.per {
            Per::Point => n,
            Per::Line => data.lines.len(),
        };
        if a.components == 0 || a.components > u32::MAX as usize {
            return Err(format!(
                "attribute `{}` has {} components",
                a.name, a.components
            ));
        }
        if a.values.len() as u64 != rows as u64 * a.components as u64 {
            return Err(format!(
                "attribute `{}` has {} values; {rows} rows of {} need {}",
                a.name,
                a.values.len(),
                a.components,
                rows as u64 * a.components as u64
            ));
        }
    }
    match out {
        Out::Native => {
            let mut seen = std::collections::HashSet::new();
            for a in &data.attributes {
                let max = max_attribute_name(a.per);
                if a.name.is_empty() || a.name.len() > max || a.name.contains('\0') {
                    return Err(format!(
                        "attribute name `{}` must be 1 to {max} bytes without NUL",
                        a.name.escape_debug()
                    ));
                }
                if !seen.insert((a.per == Per::Point, a.name.as_str())) {
                    return Err(format!("two attributes are called `{}`", a.name));
                }
            }
        }
        Out::Vtk => vtk::check(data)?,
        Out::Tubes if n > i32::MAX as usize => {
            return Err(format!("{n} points: .tubes parents are i32"));
        }
        Out::Trk => {
            trk::rasmm_to_voxmm(&trk::header_for(data))?;
            too_long(data, i32::MAX as usize)?;
        }
        Out::Tck | Out::Trx => too_long(data, u32::MAX as usize - 1)?,
        Out::Swc | Out::Tubes => {}
    }
    Ok(())
}

/// An error when the streamline file of `data` would hold more than `max` points (sections
/// repeat their branch points, so a tree writes more points than it has).
fn too_long(data: &Loaded, max: usize) -> Result<(), String> {
    let n = data.tubes.points().len();
    let written = if n > max / 2 {
        vtk::sections(data).iter().map(|s| s.1.len()).sum()
    } else {
        n
    };
    if written > max {
        return Err(format!("{written} points to write: more than {max}"));
    }
    Ok(())
}

/// What `.trk`, `.tck` and `.trx` cannot keep.
fn streamline_warnings(out: Out, ext: &str, data: &Loaded, w: &mut Vec<String>) {
    let sections = vtk::sections(data).len();
    if sections != data.lines.len() {
        w.push(format!(
            "the {} trees are written as {sections} unbranched streamlines that repeat their \
             branch points{}",
            data.lines.len(),
            if out == Out::Tck {
                ""
            } else {
                " (per-line attributes repeated on each)"
            }
        ));
    }
    if !data.radius_is_default {
        w.push(format!(
            "radii are not kept: {ext} has none (readers give every point a default radius; \
             --radius sets one)"
        ));
    }
    if !data.point_type.is_empty() {
        w.push(format!(
            "the SWC types (point_type) are not kept: {ext} has no type column"
        ));
    }
    if !data.tubes.colors().is_empty() && data.attribute("colors").is_none() {
        w.push(format!(
            "the per-point colours are not kept: {ext} has no colours"
        ));
    }
    match out {
        Out::Tck if !data.attributes.is_empty() => {
            let names: Vec<&str> = data.attributes.iter().map(|a| a.name.as_str()).collect();
            w.push(format!(
                "the attributes ({}) are not kept: .tck has none (MRtrix keeps them in .tsf \
                 files)",
                names.join(", ")
            ));
        }
        Out::Trk => {
            let p = trk::plan(data);
            if !p.dropped.is_empty() {
                w.push(format!(
                    "attributes left out of the .trk header: {}",
                    p.dropped.join(", ")
                ));
            }
            if !matches!(
                data.header,
                Some(crate::Header::Trk(_) | crate::Header::Trx(_))
            ) {
                w.push(
                    "the .trk gets a 1 mm RAS reference volume covering the points (the input \
                     had none)"
                        .to_string(),
                );
            }
        }
        Out::Trx => {
            let mut seen = std::collections::HashSet::new();
            for a in &data.attributes {
                let m = trx::member_name(&a.name);
                if m != a.name {
                    w.push(format!("attribute `{}` is written as `{m}`", a.name));
                }
                if !seen.insert((a.per == Per::Point, m.clone())) {
                    w.push(format!(
                        "attribute `{}`: a second one named `{m}` is left out",
                        a.name
                    ));
                }
            }
        }
        _ => {}
    }
}

/// `DIR/.NAME.PID.tmp` next to `path`, so the final rename stays on one file system.
pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let file = path
        .file_name()
        .map_or("out".into(), |f| f.to_string_lossy());
    path.with_file_name(format!(".{file}.{}.tmp", std::process::id()))
}

/// Writes out and clears the text writers' buffer `s` once it holds 64 KiB.
pub(crate) fn flush_big(w: &mut dyn Write, s: &mut String) -> std::io::Result<()> {
    if s.len() >= 1 << 16 {
        w.write_all(s.as_bytes())?;
        s.clear();
    }
    Ok(())
}

/// Appends the shortest decimal that reads back as exactly `v` (Rust's float formatting is
/// shortest-round-trip): plain notation for ordinary magnitudes, exponent notation for tiny
/// and huge ones, which plain notation would spell with dozens of zeros.
pub(crate) fn push_f32(s: &mut String, v: f32) {
    use std::fmt::Write as _;
    let a = v.abs();
    let _ = if a == 0.0 || (1e-5..1e16).contains(&a) {
        write!(s, "{v}")
    } else {
        write!(s, "{v:e}")
    };
}
