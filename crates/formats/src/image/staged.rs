//! All-or-nothing outputs: every file a run will write is checked before the work starts, each
//! is written under a temporary name beside its final one, and only when all are written are
//! they renamed into place.
//!
//! - **Checked first.** [`Staged::add`] creates the temporary file at once (an empty
//!   `.NAME.PID-K.tmp` in the output's directory): a missing directory, a read-only one, or a
//!   name that is a directory fails there, in milliseconds, before anything is loaded or
//!   rendered. Two outputs naming the same file are refused too.
//! - **Nothing partial.** Writers write to [`Staged::add`]'s temporary path; a failed write,
//!   an error later in the run, or a panic drops the `Staged`, which removes every temporary
//!   file: no partial file, and no earlier output of the same run, is left behind. An existing
//!   file of the same name is untouched until [`Staged::commit`].
//! - **Published together.** [`Staged::commit`] renames each temporary file onto its final
//!   name (`rename` within one directory replaces atomically on POSIX). Should a rename fail
//!   part way (the directory removed meanwhile), the outputs already renamed are removed as
//!   well, so the run still leaves none of its outputs; a file they replaced is lost then.
//!
//! A run killed outright (SIGKILL, power loss) can leave a `.NAME.PID-K.tmp` file, never a
//! truncated file under the final name.

use std::path::{Path, PathBuf};

use crate::{ErrorKind, FormatError, Location};

/// The outputs of one run: final names and the temporary files they are written to.
#[derive(Debug, Default)]
pub struct Staged {
    /// (final path, temporary path), in the order added.
    files: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    /// No outputs yet.
    pub fn new() -> Staged {
        Staged::default()
    }

    /// Checks that `path` can be written and returns the temporary path to write it to (already
    /// created, empty). Errors name `path`: its directory does not exist, it is a directory, it
    /// is already an output of this run, or the directory refuses a new file.
    pub fn add(&mut self, path: &Path) -> Result<PathBuf, FormatError> {
        let err = |kind| FormatError::new(path.display().to_string(), Location::None, kind);
        let Some(name) = path.file_name() else {
            return Err(err(ErrorKind::NotAFile));
        };
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return Err(err(ErrorKind::NoDirectory {
                dir: dir.display().to_string(),
            }));
        }
        if path.is_dir() {
            return Err(err(ErrorKind::NotAFile));
        }
        let same = |p: &Path| p == path || same_file(p, path);
        if self.files.iter().any(|(p, _)| same(p)) {
            return Err(err(ErrorKind::DuplicateOutput));
        }
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".{}-{}.tmp", std::process::id(), self.files.len()));
        let tmp = dir.join(tmp_name);
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| err(ErrorKind::Io(e)))?;
        self.files.push((path.to_path_buf(), tmp.clone()));
        Ok(tmp)
    }

    /// Renames every temporary file onto its final name; on failure none of the outputs is
    /// left (see the module docs).
    pub fn commit(mut self) -> Result<(), FormatError> {
        let files = std::mem::take(&mut self.files);
        for (k, (dest, tmp)) in files.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dest) {
                for (done, _) in &files[..k] {
                    let _ = std::fs::remove_file(done);
                }
                for (_, t) in &files[k..] {
                    let _ = std::fs::remove_file(t);
                }
                return Err(FormatError::io(dest, e));
            }
        }
        Ok(())
    }
}

/// Removes the temporary files of a run that did not commit.
impl Drop for Staged {
    fn drop(&mut self) {
        for (_, tmp) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Whether `a` and `b` name one existing file (`out.png` and `./out.png`).
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => {
            let dir = |p: &Path| {
                p.parent()
                    .filter(|d| !d.as_os_str().is_empty())
                    .unwrap_or(Path::new("."))
                    .canonicalize()
                    .ok()
            };
            a.file_name() == b.file_name() && dir(a).is_some() && dir(a) == dir(b)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gtubes-staged-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn listing(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_publishes_all_and_leaves_no_temporaries() {
        let d = scratch("commit");
        std::fs::write(d.join("a.png"), b"old").unwrap();
        let mut s = Staged::new();
        let ta = s.add(&d.join("a.png")).unwrap();
        let tb = s.add(&d.join("b.npy")).unwrap();
        assert_eq!(
            std::fs::read(d.join("a.png")).unwrap(),
            b"old",
            "untouched until commit"
        );
        std::fs::write(&ta, b"new a").unwrap();
        std::fs::write(&tb, b"new b").unwrap();
        s.commit().unwrap();
        assert_eq!(listing(&d), ["a.png", "b.npy"]);
        assert_eq!(std::fs::read(d.join("a.png")).unwrap(), b"new a");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn dropped_without_commit_leaves_nothing() {
        let d = scratch("drop");
        let mut s = Staged::new();
        std::fs::write(s.add(&d.join("a.png")).unwrap(), b"written").unwrap();
        let _ = s.add(&d.join("b.npy")).unwrap();
        drop(s);
        assert!(listing(&d).is_empty(), "{:?}", listing(&d));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn bad_outputs_fail_at_add_naming_the_file() {
        let d = scratch("bad");
        let mut s = Staged::new();
        let missing = d.join("no/such/dir/x.png");
        let e = s.add(&missing).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::NoDirectory { .. }), "{e}");
        assert!(
            e.to_string().starts_with(&missing.display().to_string()),
            "{e}"
        );
        assert!(matches!(s.add(&d).unwrap_err().kind, ErrorKind::NotAFile));
        s.add(&d.join("x.npy")).unwrap();
        let again = d.join(".").join("x.npy");
        assert!(matches!(
            s.add(&again).unwrap_err().kind,
            ErrorKind::DuplicateOutput
        ));
        drop(s);
        assert!(listing(&d).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
