use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the gtubes binary built for this test run.
pub fn gtubes(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gtubes"))
        .args(args)
        .output()
        .expect("run gtubes")
}

/// Runs and asserts success, returning stdout.
pub fn ok(args: &[&str]) -> String {
    let out = gtubes(args);
    assert!(
        out.status.success(),
        "gtubes {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 stdout")
}

/// Runs and asserts failure, returning stderr.
pub fn fails(args: &[&str]) -> String {
    let out = gtubes(args);
    assert!(!out.status.success(), "gtubes {args:?} should fail");
    String::from_utf8(out.stderr).expect("utf-8 stderr")
}

/// A fresh scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository's own test data.
pub fn data(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
        .to_string_lossy()
        .into_owned()
}

/// The shared third-party data folder beside the repository (or beside the folder of its
/// worktrees), if present.
pub fn shared_data() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    ["../shared/data", "../../shared/data"]
        .iter()
        .map(|r| root.join(r))
        .find(|d| d.is_dir())
}

/// Width, height and the 8-bit samples of a PNG file.
pub fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// The 8-bit samples of the PNG at `out` and how many of them differ by more than 2 from the
/// stored reference `tests/data/ref/NAME.png`, which must be `size`.
pub fn against_reference(out: &Path, name: &str, size: (u32, u32)) -> (Vec<u8>, usize) {
    let (_, _, got) = read_png(out);
    let (w, h, want) = read_png(Path::new(&data(&format!("ref/{name}.png"))));
    assert_eq!((w, h), size);
    let differing = got
        .iter()
        .zip(&want)
        .filter(|(a, b)| a.abs_diff(**b) > 2)
        .count();
    (got, differing)
}
