//! MPI jobs on this machine's loopback against the single-process images: `mpirun -n 1`, `-n 2`
//! and `-n 3 --oversubscribe` of the `gtubes` built with the feature `mpi` must write the same
//! files, byte for byte, as the same binary run without MPI, in both modes (image: ray caster,
//! scivis, path tracer with a fixed seed and spp, transparent tubes; data: opaque ray casting
//! with every AOV), rank 0 alone writes, and a failure on any rank ends the whole job with the
//! message printed once and status 1, never a hang.
//!
//! Built only with `--features mpi` (`cargo test --features mpi --test mpi`). Needs `mpirun`
//! (Open MPI: `apt-get install -y libopenmpi-dev openmpi-bin libclang-dev`; `.ci/run`
//! installs them as root). Without it each test prints SKIPPED and why, and passes: a machine
//! without MPI cannot start a job, which is not a bug of gtubes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const GTUBES: &str = env!("CARGO_BIN_EXE_gtubes");
/// Longest a job may take here (2 shared cores, 3 ranks) before it counts as a hang.
const HANG: Duration = Duration::from_secs(120);

fn have_mpirun() -> bool {
    let ok = Command::new("mpirun")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!(
            "SKIPPED: mpirun not found; install Open MPI (`apt-get install -y libopenmpi-dev \
             openmpi-bin libclang-dev`) to run gtubes' MPI jobs"
        );
    }
    ok
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gtubes-mpi-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `cmd` to the end, failing the test if it runs past [`HANG`] (then it is killed).
fn run(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if t0.elapsed() > HANG {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "hung for {HANG:?}: {cmd:?}\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `gtubes render ARGS` in `dir`: without MPI when `ranks` is 0, else as an MPI job.
fn render(ranks: usize, dir: &Path, args: &[&str]) -> Output {
    let mut cmd = if ranks == 0 {
        Command::new(GTUBES)
    } else {
        let mut c = Command::new("mpirun");
        c.args([
            "-n",
            &ranks.to_string(),
            "--oversubscribe",
            "--bind-to",
            "none",
        ]);
        // The TCP path over loopback, as across a cluster's nodes (not shared memory).
        c.args([
            "--mca",
            "btl",
            "tcp,self",
            "--mca",
            "btl_tcp_if_include",
            "lo",
        ]);
        c.arg(GTUBES);
        c
    };
    cmd.current_dir(dir)
        .arg("render")
        .args(args)
        .args(["--threads", "1"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_mpi_yield_when_idle", "1");
    run(cmd)
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The files a render writes: the image and the AOVs, as float32 .npy (exact values).
const FILES: [&str; 4] = ["image.npy", "depth.npy", "normal.npy", "albedo.npy"];

fn outputs() -> Vec<&'static str> {
    vec![
        "-o",
        "image.npy",
        "--depth",
        "depth.npy",
        "--normal",
        "normal.npy",
        "--albedo",
        "albedo.npy",
    ]
}

/// The single-process files of `args`, then for each rank count the MPI job's: equal byte for
/// byte, and nothing else written (no file of another rank, no temporary left).
fn same_as_one_process(name: &str, mode: &str, ranks: &[usize], args: &[&str]) {
    let dir = scratch(name);
    let reference = dir.join("reference");
    std::fs::create_dir_all(&reference).unwrap();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(outputs());
    ok(&render(0, &reference, &all), "the single-process render");
    let want: Vec<Vec<u8>> = FILES
        .iter()
        .map(|f| std::fs::read(reference.join(f)).unwrap())
        .collect();
    // A reference with nothing in it would prove nothing.
    let depth = &want[1];
    assert!(depth.len() > 128 && depth[128..].chunks(4).any(|c| c != [0, 0, 0x80, 0x7f]));
    all.extend(["--mpi-mode", mode]);
    for &n in ranks {
        let d = dir.join(format!("n{n}"));
        std::fs::create_dir_all(&d).unwrap();
        ok(&render(n, &d, &all), &format!("{name} on {n} ranks"));
        for (f, w) in FILES.iter().zip(&want) {
            let got = std::fs::read(d.join(f)).unwrap();
            assert!(
                got == *w,
                "{name}, {mode} mode, {n} ranks: {f} differs from the single-process file"
            );
        }
        let mut written: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        written.sort();
        let mut expected: Vec<String> = FILES.iter().map(|s| s.to_string()).collect();
        expected.sort();
        assert_eq!(written, expected, "{name}, {n} ranks: files written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const SIZE: &[&str] = &["--size", "72x44"];

#[test]
fn image_mode_raycast_equals_one_process() {
    if !have_mpirun() {
        return;
    }
    let args = [SIZE, &["demo", "--renderer", "raycast", "--spp", "2"]].concat();
    same_as_one_process("raycast", "image", &[1, 2, 3], &args);
}

#[test]
fn image_mode_scivis_and_pathtracer_equal_one_process() {
    if !have_mpirun() {
        return;
    }
    let args = [SIZE, &["demo", "--renderer", "scivis", "--spp", "2"]].concat();
    same_as_one_process("scivis", "image", &[3], &args);
    let args = [
        SIZE,
        &[
            "demo",
            "--renderer",
            "pathtracer",
            "--spp",
            "2",
            "--seed",
            "11",
        ],
    ]
    .concat();
    same_as_one_process("pathtracer", "image", &[2], &args);
}

#[test]
fn image_mode_transparent_equals_one_process() {
    if !have_mpirun() {
        return;
    }
    let args = [SIZE, &["demo", "--renderer", "raycast", "--opacity", "0.4"]].concat();
    same_as_one_process("transparent", "image", &[2, 3], &args);
}

#[test]
fn data_mode_opaque_raycast_equals_one_process() {
    if !have_mpirun() {
        return;
    }
    // The fitted view, and a near one whose rays start inside the bricks' box.
    let args = [SIZE, &["demo", "--renderer", "raycast", "--spp", "1"]].concat();
    same_as_one_process("data", "data", &[1, 2, 3], &args);
    let args = [
        SIZE,
        &[
            "demo",
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--camera-preset",
            "near",
        ],
    ]
    .concat();
    same_as_one_process("data-near", "data", &[3], &args);
}

/// A failed job: status 1, the message once (rank 0's), nothing written, no hang.
fn fails_once(ranks: usize, args: &[&str], message: &str) {
    let dir = scratch(&format!("fail-{ranks}-{}", message.len()));
    let out = render(ranks, &dir, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert_eq!(
        err.matches("gtubes: error:").count(),
        1,
        "{args:?}: the error must be printed once:\n{err}"
    );
    assert!(err.contains(message), "{args:?}: {err}");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "{args:?} wrote files"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn failures_end_every_rank_with_one_message() {
    if !have_mpirun() {
        return;
    }
    // Every rank fails to read the file.
    let missing = "/nonexistent/gtubes-mpi-test.swc";
    fails_once(3, &[missing, "-o", "x.png"], missing);
    // Rank 0 alone fails (it alone stages the outputs) while the others load the scene and
    // wait for it at the checkpoint.
    fails_once(
        3,
        &["demo", "-o", "/nonexistent/dir/x.png", "--size", "32x32"],
        "/nonexistent/dir",
    );
    // Data mode refuses what it would render wrong.
    fails_once(
        2,
        &[
            "demo",
            "--renderer",
            "scivis",
            "--mpi-mode",
            "data",
            "-o",
            "x.png",
        ],
        "ray caster only",
    );
}
