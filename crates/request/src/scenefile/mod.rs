//! Scene files (TOML, docs/scene-files.md): what one command line cannot hold. Several data
//! files, each with a transform, its own radius and colour rules, type selection, material and
//! opacity; a camera; lights; renderer settings. Flags typed on the command line override it.
//!
//! Errors name the file, the line and column, and the key (`data[2].radius`): the toml crate
//! gives the byte span of the offending key or value, and `locate` turns the span into a line
//! and walks back to the key and the table header it belongs to.

mod schema;
mod volume;

use std::ops::Range;
use std::path::Path;

use crate::{DataSpec, Request, RequestError, StyleSpec, Transform};
use schema::{DataToml, SceneToml};

/// Whether `input` names a scene file (by its `.toml` extension).
pub fn is_scene(input: &str) -> bool {
    Path::new(input)
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

impl Request {
    /// Reads and checks a scene file: syntax, keys, values, and that every data file exists.
    pub fn from_scene_file(path: &Path) -> Result<Request, RequestError> {
        let text = std::fs::read_to_string(path).map_err(|e| RequestError::SceneFile {
            path: path.to_path_buf(),
            loc: None,
            key: None,
            message: format!("cannot read the scene file: {e}"),
        })?;
        parse(path, &text)
    }
}

/// The error at byte span `span` of `text` (or of the whole file).
fn error(path: &Path, text: &str, span: Option<Range<usize>>, msg: &str) -> RequestError {
    let (loc, key) = match span {
        None => (None, None),
        Some(span) => {
            let (line, col, key) = locate(text, span.start);
            (Some((line, col)), key)
        }
    };
    RequestError::SceneFile {
        path: path.to_path_buf(),
        loc,
        key,
        message: msg.trim_end().to_string(),
    }
}

fn parse(path: &Path, text: &str) -> Result<Request, RequestError> {
    let toml: SceneToml =
        toml::from_str(text).map_err(|e| error(path, text, e.span(), e.message()))?;
    let Some(data) = toml.data else {
        return Err(error(
            path,
            text,
            None,
            "no data: add `data = \"FILE\"` or a [[data]] table with `file = \"FILE\"`",
        ));
    };
    let data_span = data.span();
    let data = data.into_inner().0;
    if data.is_empty() {
        return Err(error(path, text, Some(data_span), "`data` lists no files"));
    }
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut files = Vec::new();
    for (k, entry) in data.into_iter().enumerate() {
        let Some(file) = &entry.file else {
            return Err(error(
                path,
                text,
                Some(data_span.clone()),
                &format!("data[{}] has no `file`", k + 1),
            ));
        };
        let name = file.get_ref();
        let input = if name == crate::DEMO {
            name.clone()
        } else {
            let p = dir.join(name);
            if !p.is_file() {
                // The `data = "FILE"` form has no span of its own: use the table's.
                let span = if file.span().is_empty() {
                    data_span.clone()
                } else {
                    file.span()
                };
                return Err(error(
                    path,
                    text,
                    Some(span),
                    &format!("data file `{}` not found", p.display()),
                ));
            }
            p.to_string_lossy().into_owned()
        };
        let mut spec = data_spec(format!("data[{}] ({name})", k + 1), input, &entry);
        spec.style.sample =
            crate::sample::from_scene(entry.sample.as_ref(), entry.sample_outside.as_ref(), dir)
                .map_err(|(span, msg)| error(path, text, Some(span), &msg))?;
        files.push(spec);
    }
    let mut req = Request::for_input(crate::DEMO);
    // A scene file's renderer defaults to the ray caster, whatever its data.
    req.render.renderer = crate::Renderer::Raycast;
    req.scene_file = Some(path.to_path_buf());
    req.data = files;
    let (f, c) = (&toml.camera, &mut req.camera);
    macro_rules! set {
        ($dst:expr, $src:expr) => {
            if let Some(v) = $src {
                $dst = v;
            }
        };
    }
    set!(c.size, toml.render.size.map(|s| s.0));
    c.pos = f.pos.map(|v| v.0);
    c.target = f.target.map(|v| v.0);
    if let Some(up) = f.up {
        c.up = Some(up.0);
    }
    set!(c.fovy, f.fovy.map(|v| v.0 as f64));
    if let Some(v) = f.view {
        c.set_view(v.0);
    }
    set!(c.preset, f.preset);
    set!(c.orbit, f.orbit.map(|v| v.0 as f64));
    set!(c.elevation, f.elevation.map(|v| v.0 as f64));
    let (f, r) = (&toml.render, &mut req.render);
    set!(r.renderer, f.renderer);
    r.spp = f.spp.map(|v| v.0);
    r.time_limit = f.time_limit.map(|v| v.0 as f64);
    set!(r.seed, f.seed);
    set!(r.max_depth, f.max_depth.map(|v| v.0));
    set!(r.ao_samples, f.ao_samples.map(|v| v.0));
    r.ao_distance = f.ao_distance.map(|v| v.0);
    set!(r.min_pixel_width, f.min_pixel_width.map(|v| v.0));
    set!(r.transparency, f.transparency);
    set!(r.exposure, f.exposure.map(|v| v.0));
    set!(r.tonemap, f.tonemap);
    set!(r.background, f.background.map(|c| c.0));
    if let Some(l) = &f.lights {
        r.lights = l.iter().map(|l| l.0.clone()).collect();
    }
    for m in toml.mesh.iter().flatten() {
        let p = dir.join(m.file.get_ref());
        if !p.is_file() {
            let msg = format!("mesh file `{}` not found", p.display());
            return Err(error(path, text, Some(m.file.span()), &msg));
        }
        req.context.meshes.push(crate::context::MeshSpec {
            path: p.to_string_lossy().into_owned(),
            color: m.color.map(|c| c.0),
            opacity: m.opacity.map_or(1.0, |o| o.0),
            material: m.material,
        });
    }
    for c in toml.clip.iter().flatten() {
        let mut clip = crate::context::parse_clip_spec(c.shape.get_ref())
            .map_err(|e| error(path, text, Some(c.shape.span()), &e))?;
        clip.cap |= c.cap.unwrap_or(false);
        clip.invert |= c.invert.unwrap_or(false);
        if let Some(on) = &c.on {
            clip.targets = crate::context::parse_targets(on.get_ref(), on.get_ref())
                .map_err(|e| error(path, text, Some(on.span()), &e))?;
        }
        if let gtubes_world::Targets::Mesh(ks) = &clip.targets {
            if let Some(k) = ks.iter().find(|&&k| k >= req.context.meshes.len()) {
                let msg = format!(
                    "names mesh{k}, but the file has {} [[mesh]] tables",
                    req.context.meshes.len()
                );
                return Err(error(path, text, c.on.as_ref().map(|o| o.span()), &msg));
            }
        }
        req.context.clips.push(clip);
    }
    req.volume = volume::volume_request(toml.volume.as_ref(), &toml.slice, dir, |span, m| {
        error(path, text, span, m)
    })?;
    Ok(req)
}

/// One `[[data]]` entry as a data spec.
fn data_spec(label: String, input: String, e: &DataToml) -> DataSpec {
    let material = e.material.map(|m| m.0);
    let d = StyleSpec::default();
    DataSpec {
        input,
        label,
        transform: Transform {
            scale: e.scale.map_or(1.0, |v| v.0 as f64),
            rotate: e.rotate.map(|r| r.0),
            translate: e.translate.map_or([0.0; 3], |v| v.0),
        },
        style: StyleSpec {
            radius: e.radius.map(|v| v.0),
            radius_scale: e.radius_scale.map_or(1.0, |v| v.0),
            radius_by: e.radius_by.clone(),
            radius_range: e.radius_range.map(|v| v.0),
            color_by: e.color_by.clone(),
            colormap: e.colormap.clone().unwrap_or(d.colormap),
            color_range: e.color_range.map(|v| v.0),
            // A material's colour is the file's colour unless a colour rule is given.
            color: e.color.map(|c| c.0).or(material.and_then(|m| m.color)),
            types: e.types.as_ref().map(|t| t.0.clone()),
            opacity_by: e.opacity_by.clone(),
            opacity_range: e.opacity_range.map(|v| v.0),
            opacity_tf: e.opacity_tf.as_ref().map_or(d.opacity_tf, |t| t.0.clone()),
            emission_by: e.emission_by.clone(),
            emission_range: e.emission_range.map(|v| v.0),
            // Filled in by the caller, which knows the scene file's directory.
            sample: Vec::new(),
        },
        material,
        opacity: e.opacity.map_or(1.0, |o| o.0),
    }
}

/// `FILE:LINE:COL: key `KEY`: MESSAGE`, `FILE:LINE:COL: MESSAGE`, or `FILE: MESSAGE` without a
/// location.
pub(crate) fn describe_loc(
    path: &Path,
    loc: Option<(usize, usize)>,
    key: Option<&str>,
    msg: &str,
) -> String {
    match (loc, key) {
        (None, _) => format!("{}: {msg}", path.display()),
        (Some((line, col)), Some(k)) => {
            format!("{}:{line}:{col}: key `{k}`: {msg}", path.display())
        }
        (Some((line, col)), None) => format!("{}:{line}:{col}: {msg}", path.display()),
    }
}

/// Line and column (1-based) of byte `at`, and the dotted key there (`render.spp`,
/// `data[2].rotate.axis`).
fn locate(text: &str, at: usize) -> (usize, usize, Option<String>) {
    let at = at.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = before[line_start..].chars().count() + 1;
    let line_end = text[at..].find('\n').map_or(text.len(), |i| at + i);
    let this_line = &text[line_start..line_end];
    let trimmed = this_line.trim_start();

    // The table this line belongs to: the last header at or above it.
    let mut table: Option<String> = None;
    let mut data_count = 0;
    for l in text[..line_end].lines() {
        let l = l.trim();
        if let Some(h) = l.strip_prefix("[[").and_then(|h| h.split("]]").next()) {
            let h = h.trim();
            if h == "data" {
                data_count += 1;
                table = Some(format!("data[{data_count}]"));
            } else {
                table = Some(h.to_string());
            }
        } else if let Some(h) = l.strip_prefix('[').and_then(|h| h.split(']').next()) {
            table = Some(h.trim().to_string());
        }
    }
    if trimmed.starts_with('[') {
        return (line, col, table);
    }
    let key = key_at(text, line_start, at);
    let full = match (table, key) {
        (Some(t), Some(k)) => Some(format!("{t}.{k}")),
        (None, k) => k,
        (t, None) => t,
    };
    (line, col, full)
}

/// The key at or before byte `at`: the identifier starting at `at` when an `=` follows it (an
/// unknown key), else the one before the last `=` before `at`, searching back over earlier lines
/// (multi-line arrays) but not past a table header.
fn key_at(text: &str, line_start: usize, at: usize) -> Option<String> {
    let is_key = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.';
    let rest = &text[at..];
    let ident: String = rest.chars().take_while(|&c| is_key(c)).collect();
    if !ident.is_empty() && rest[ident.len()..].trim_start().starts_with('=') {
        // Inside an inline table the key is nested under the one that opened it.
        let outer = text[line_start..at]
            .contains('{')
            .then(|| {
                key_at(
                    text,
                    line_start,
                    line_start + text[line_start..at].find('{')?,
                )
            })
            .flatten();
        return Some(match outer {
            Some(o) => format!("{o}.{ident}"),
            None => ident,
        });
    }
    let mut end = at;
    loop {
        let start = text[..end].rfind('\n').map_or(0, |i| i + 1);
        let seg = &text[start..end];
        if seg.trim_start().starts_with('[') && start < line_start {
            return None;
        }
        if let Some(eq) = seg.rfind('=') {
            let head = &seg[..eq];
            let name: String = head
                .trim_end()
                .chars()
                .rev()
                .take_while(|&c| is_key(c))
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            if name.is_empty() {
                return None;
            }
            let open = head.rfind('{');
            return Some(match open {
                Some(o) if start + o > 0 => match key_at(text, start, start + o) {
                    Some(outer) => format!("{outer}.{name}"),
                    None => name,
                },
                _ => name,
            });
        }
        if start == 0 {
            return None;
        }
        end = start - 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse(Path::new("s.toml"), text).unwrap_err().to_string()
    }

    #[test]
    fn volume_and_slice_tables() {
        let dir = std::env::temp_dir().join("gtubes_scene_volume_tables");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("v.nii"), b"not read while parsing").unwrap();
        let text = "data = \"demo\"\n[volume]\nfile = \"v.nii\"\nindex = 2\ntf = \"off\"\n\
                    range = [10, 200]\nstep = 0.25\nshading = true\n\
                    [[slice]]\nat = \"k=40\"\n[[slice]]\nat = \"j=0.5\"\nopacity = 0.4\ncolor = \"tf\"\n";
        let req = parse(&dir.join("s.toml"), text).unwrap();
        let v = req.volume.unwrap();
        assert_eq!(
            (v.index, v.tf, v.range, v.step, v.shading),
            (Some(2), None, Some([10.0, 200.0]), 0.25, true)
        );
        assert_eq!(v.slices.len(), 2);
        assert_eq!(
            v.slices[1].opacity,
            gtubes_volume::SliceOpacity::Constant(0.4)
        );
        assert_eq!(v.slices[1].color, gtubes_volume::SliceColor::Tf);
        let e = err("data = \"demo\"\n[[slice]]\nat = \"k=4\"\n");
        assert!(
            e.contains("s.toml:3:6") && e.contains("needs a [volume]"),
            "{e}"
        );
        let e = parse(
            &dir.join("s.toml"),
            "data = \"demo\"\n[volume]\nfile = \"v.nii\"\n[[slice]]\nat = \"q=4\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(":5:6") && e.contains("unknown axis"), "{e}");
        let e = err("data = \"demo\"\n[volume]\nfile = \"none.nii\"\n");
        assert!(e.contains("s.toml:3:8") && e.contains("not found"), "{e}");
        let e = err("data = \"demo\"\n[volume]\nfile = \"v.nii\"\ntf = \"0:5\"\n");
        assert!(e.contains("s.toml:4:6"), "{e}");
    }

    #[test]
    fn errors_name_line_and_key() {
        let e = err("data = \"demo\"\n[render]\nspp = 0\n");
        assert!(e.starts_with("s.toml:3:7: key `render.spp`"), "{e}");
        let e = err("data = \"demo\"\n[camera]\nfov = 30\n");
        assert!(e.contains("s.toml:3:1: key `camera.fov`"), "{e}");
        assert!(e.contains("unknown field `fov`"), "{e}");
        let e = err("[[data]]\nfile = \"demo\"\n[[data]]\nfile = \"demo\"\nradius = -1\n");
        assert!(e.contains("s.toml:5:10: key `data[2].radius`"), "{e}");
        let e = err("[[data]]\nfile = \"demo\"\nrotate = { axis = [0, 0, 1], degres = 4 }\n");
        assert!(e.contains("key `data[1].rotate"), "{e}");
        let e = err("[[data]]\nfile = \"nope.swc\"\n");
        assert!(e.contains("s.toml:2:8: key `data[1].file`"), "{e}");
        assert!(e.contains("nope.swc` not found"), "{e}");
        let e = err("data = \"demo\"\n[render]\nlights = [\n  \"dir:0,0,0\",\n]\n");
        assert!(e.contains("s.toml:3:10: key `render.lights`"), "{e}");
    }

    #[test]
    fn forms_of_data() {
        let s = parse(Path::new("s.toml"), "data = \"demo\"").unwrap();
        assert_eq!(s.data.len(), 1);
        let s = parse(
            Path::new("s.toml"),
            "[data]\nfile = \"demo\"\nmaterial = \"plastic\"\ntypes = [\"axon\", 3]\n",
        )
        .unwrap();
        assert_eq!(s.data[0].style.types.as_deref(), Some("axon,3"));
        assert_eq!(
            s.data[0].material.unwrap().kind,
            crate::MaterialKind::Plastic
        );
        assert!(err("").contains("no data"));
    }
}
