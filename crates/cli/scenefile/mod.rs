//! Scene files (TOML, docs/scene-files.md): what one command line cannot hold. Several data
//! files, each with a transform, its own radius and colour rules, type selection, material and
//! opacity; a camera; lights; renderer settings. Flags typed on the command line override it.
//!
//! Errors name the file, the line and column, and the key (`data[2].radius`): the toml crate
//! gives the byte span of the offending key or value, and `locate` turns the span into a line
//! and walks back to the key and the table header it belongs to.

mod apply;
mod schema;

use anyhow::{anyhow, Result};
use std::ops::Range;
use std::path::{Path, PathBuf};

pub use schema::SceneToml;

/// Whether `input` names a scene file (by its `.toml` extension).
pub fn is_scene(input: &str) -> bool {
    Path::new(input)
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// Reads `input` when it is a scene file.
pub fn open(input: &str) -> Result<Option<SceneFile>> {
    if is_scene(input) {
        SceneFile::read(Path::new(input)).map(Some)
    } else {
        Ok(None)
    }
}

/// One data file of a scene, its path resolved.
#[derive(Debug)]
pub struct DataFile {
    /// Path to load (relative paths resolved against the scene file's folder), or `demo`.
    pub input: String,
    /// `data[K] (NAME)`, for messages.
    pub label: String,
    pub entry: schema::DataToml,
}

/// A parsed, checked scene file.
#[derive(Debug)]
pub struct SceneFile {
    pub path: PathBuf,
    pub files: Vec<DataFile>,
    pub camera: schema::CameraToml,
    pub render: schema::RenderToml,
}

impl SceneFile {
    /// Reads and checks a scene file: syntax, keys, values, and that every data file exists.
    pub fn read(path: &Path) -> Result<SceneFile> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow!("{}: cannot read the scene file: {e}", path.display()))?;
        Self::parse(path, &text)
    }

    fn parse(path: &Path, text: &str) -> Result<SceneFile> {
        let toml: SceneToml = toml::from_str(text)
            .map_err(|e| anyhow!(describe(path, text, e.span(), e.message())))?;
        let Some(data) = toml.data else {
            return Err(anyhow!(
                "{}: no data: add `data = \"FILE\"` or a [[data]] table with `file = \"FILE\"`",
                path.display()
            ));
        };
        let data_span = data.span();
        let data = data.into_inner().0;
        if data.is_empty() {
            return Err(anyhow!(describe(
                path,
                text,
                Some(data_span),
                "`data` lists no files"
            )));
        }
        let dir = path.parent().unwrap_or(Path::new(""));
        let mut files = Vec::new();
        for (k, entry) in data.into_iter().enumerate() {
            let Some(file) = &entry.file else {
                return Err(anyhow!(describe(
                    path,
                    text,
                    Some(data_span.clone()),
                    &format!("data[{}] has no `file`", k + 1)
                )));
            };
            let name = file.get_ref();
            let input = if name == crate::job::DEMO {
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
                    return Err(anyhow!(describe(
                        path,
                        text,
                        Some(span),
                        &format!("data file `{}` not found", p.display())
                    )));
                }
                p.to_string_lossy().into_owned()
            };
            files.push(DataFile {
                label: format!("data[{}] ({name})", k + 1),
                input,
                entry,
            });
        }
        Ok(SceneFile {
            path: path.to_path_buf(),
            files,
            camera: toml.camera,
            render: toml.render,
        })
    }
}

/// `FILE:LINE:COL: key `KEY`: MESSAGE`, or `FILE: MESSAGE` without a span.
fn describe(path: &Path, text: &str, span: Option<Range<usize>>, msg: &str) -> String {
    let msg = msg.trim_end();
    match span {
        None => format!("{}: {msg}", path.display()),
        Some(span) => {
            let (line, col, key) = locate(text, span.start);
            match key {
                Some(k) => format!("{}:{line}:{col}: key `{k}`: {msg}", path.display()),
                None => format!("{}:{line}:{col}: {msg}", path.display()),
            }
        }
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
        SceneFile::parse(Path::new("s.toml"), text)
            .unwrap_err()
            .to_string()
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
        let s = SceneFile::parse(Path::new("s.toml"), "data = \"demo\"").unwrap();
        assert_eq!(s.files.len(), 1);
        let s = SceneFile::parse(
            Path::new("s.toml"),
            "[data]\nfile = \"demo\"\nmaterial = \"plastic\"\ntypes = [\"axon\", 3]\n",
        )
        .unwrap();
        assert_eq!(s.files[0].entry.types.as_ref().unwrap().0, "axon,3");
        assert!(err("").contains("no data"));
    }
}
