//! MPI jobs on this machine's loopback against the single-process images: `mpirun -n 1`, `-n 2`
//! and `-n 3 --oversubscribe` of the `gtubes` built with the feature `mpi` must write the same
//! files, byte for byte, as the same binary run without MPI, in both modes (image: ray caster,
//! scivis, path tracer with a fixed seed and spp, transparent tubes; data: opaque ray casting
//! with every AOV, both compositors, opaque scivis with its shadows and AO), data mode's
//! transparent images (ray caster and scivis, whose shadow and AO rays cross brick faces
//! through transparent tubes) agree with one process within 1/255 per channel (views whose
//! tubes cross brick faces, rays that start inside the bricks), rank 0 alone writes, and a failure on any rank ends the whole job with the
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
    job(ranks, dir, "render", args)
}

/// `gtubes COMMAND ARGS --threads 1` in `dir`: without MPI when `ranks` is 0, else as an MPI
/// job of `ranks` ranks.
fn job(ranks: usize, dir: &Path, command: &str, args: &[&str]) -> Output {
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
        .arg(command)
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
    // The gather to rank 0 composites the same fragments in the same order.
    let args = [
        SIZE,
        &[
            "demo",
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--orbit",
            "50",
            "--mpi-composite",
            "gather",
        ],
    ]
    .concat();
    same_as_one_process("data-gather", "data", &[2], &args);
    // Without a typed --spp data mode renders one sample (the ray caster's default is 4) and
    // says so once: the single-process image of --spp 1.
    let dir = scratch("data-default-spp");
    let one = [
        SIZE,
        &[
            "demo",
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "-o",
            "one.npy",
        ],
    ]
    .concat();
    ok(&render(0, &dir, &one), "the single-process render");
    let two = [SIZE, &["demo", "--renderer", "raycast", "-o", "two.npy"]].concat();
    let out = render(2, &dir, &[&two[..], &["--mpi-mode", "data"]].concat());
    ok(&out, "data mode without --spp");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("one sample per pixel").count(), 1, "{err}");
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    assert!(
        read("one.npy") == read("two.npy"),
        "data mode without --spp"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn data_mode_opaque_scivis_equals_one_process() {
    if !have_mpirun() {
        return;
    }
    // Shadows of the default key light and AO rays cross brick faces: the ghosts reach along
    // the light's direction and the AO distance, and secondary rays trace them unclipped.
    let args = [SIZE, &["demo", "--renderer", "scivis", "--spp", "1"]].concat();
    same_as_one_process("data-scivis", "data", &[2, 3], &args);
}

/// The 8-bit samples of a PNG.
fn read_png(path: &Path) -> Vec<u8> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

/// Data mode through transparent tubes: for each rank count of `runs` (ranks, extra flags),
/// the PNG is within 1/255 per channel of the single-process one, and the depth (the first
/// surface) is the same in all but a few pixels. Returns the PNGs, in `runs`' order.
fn transparent_close_to_one_process(
    name: &str,
    args: &[&str],
    runs: &[(usize, &[&str])],
) -> Vec<Vec<u8>> {
    let dir = scratch(name);
    let outs = ["-o", "image.png", "--depth", "depth.npy"];
    let reference = dir.join("reference");
    std::fs::create_dir_all(&reference).unwrap();
    let all = [args, &outs[..]].concat();
    ok(&render(0, &reference, &all), "the single-process render");
    let want = read_png(&reference.join("image.png"));
    let want_depth = std::fs::read(reference.join("depth.npy")).unwrap();
    let mut pngs = Vec::new();
    for (i, &(n, extra)) in runs.iter().enumerate() {
        let d = dir.join(format!("run{i}"));
        std::fs::create_dir_all(&d).unwrap();
        let all = [&all[..], &["--mpi-mode", "data"], extra].concat();
        ok(&render(n, &d, &all), &format!("{name} on {n} ranks"));
        let got = read_png(&d.join("image.png"));
        assert_eq!(got.len(), want.len());
        let worst = got.iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).max();
        let lit = want.iter().filter(|&&v| v > 8).count();
        assert!(
            lit * 10 > want.len(),
            "{name}: a nearly black reference proves little"
        );
        assert!(
            worst <= Some(1),
            "{name}, {n} ranks {extra:?}: a channel differs by {worst:?}/255"
        );
        let depth = std::fs::read(d.join("depth.npy")).unwrap();
        assert_eq!(depth.len(), want_depth.len());
        let off = depth
            .chunks(4)
            .zip(want_depth.chunks(4))
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            off * 1000 <= depth.len() / 4,
            "{name}, {n} ranks: {off} depths differ"
        );
        pngs.push(got);
    }
    let _ = std::fs::remove_dir_all(&dir);
    pngs
}

#[test]
fn data_mode_transparent_within_one_step_of_one_process() {
    if !have_mpirun() {
        return;
    }
    let base = [
        SIZE,
        &[
            "demo",
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--background",
            "0.2,0.3,0.4",
        ],
    ]
    .concat();
    // The fitted view at opacity 0.3, on 2 and 3 ranks by direct send and on 3 by the gather,
    // which blends the same fragments in the same order: the same file.
    let args = [&base[..], &["--opacity", "0.3"]].concat();
    let pngs = transparent_close_to_one_process(
        "transparent-fit",
        &args,
        &[(2, &[]), (3, &[]), (3, &["--mpi-composite", "gather"])],
    );
    assert!(pngs[1] == pngs[2], "direct send and gather differ");
    // A near view (rays that start inside the bricks, tubes crossing their faces), and an
    // orbited, raised one through the paper's CSG traversal.
    let args = [&base[..], &["--opacity", "0.3", "--camera-preset", "near"]].concat();
    transparent_close_to_one_process("transparent-near", &args, &[(3, &[])]);
    let args = [
        &base[..],
        &[
            "--opacity",
            "0.5",
            "--orbit",
            "70",
            "--elevation",
            "35",
            "--transparency",
            "csg",
        ],
    ]
    .concat();
    transparent_close_to_one_process("transparent-orbit", &args, &[(2, &[])]);
}

#[test]
fn data_mode_transparent_scivis_within_one_step_of_one_process() {
    if !have_mpirun() {
        return;
    }
    // Scivis through tubes of opacity 0.3: a pixel's surfaces lie in several bricks, and the
    // key light's shadow rays and the AO rays (2 per surface) leave a brick through transparent
    // tubes in others. Each transparent surface draws its own samples (seeded by the pixel
    // sample and its distance), so each rank shades its surfaces as one process does; the
    // ghosts hold every link the secondary rays cross. The fitted view on 2 and 3 ranks, a
    // near one (rays starting inside the bricks) on 3.
    let base = [
        SIZE,
        &[
            "demo",
            "--renderer",
            "scivis",
            "--spp",
            "1",
            "--ao-samples",
            "2",
            "--opacity",
            "0.3",
            "--background",
            "0.2,0.3,0.4",
        ],
    ]
    .concat();
    transparent_close_to_one_process("scivis-transparent-fit", &base, &[(2, &[]), (3, &[])]);
    let args = [&base[..], &["--camera-preset", "near"]].concat();
    transparent_close_to_one_process("scivis-transparent-near", &args, &[(3, &[])]);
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
            "pathtracer",
            "--mpi-mode",
            "data",
            "-o",
            "x.png",
        ],
        "ray caster and scivis only",
    );
}

/// `gtubes build ARGS` (no MPI), which must succeed.
fn build(dir: &Path, args: &[&str]) {
    let out = run({
        let mut c = Command::new(GTUBES);
        c.current_dir(dir).arg("build").args(args);
        c
    });
    ok(&out, "gtubes build");
}

/// Data mode from a `.gtscene`, each rank reading its part of the file through the file's
/// BVH: the same files as one process rendering the scene file (opaque ray casting with
/// every AOV and opaque scivis bit for bit, transparent within 1/255), at 1, 2 and 3 ranks.
#[test]
fn data_mode_from_a_scene_file_equals_one_process() {
    if !have_mpirun() {
        return;
    }
    let dir = scratch("scene-file");
    let scene = dir.join("demo.gtscene");
    build(&dir, &["demo", "-o", scene.to_str().unwrap()]);
    let s = scene.to_str().unwrap();
    let args = [SIZE, &[s, "--renderer", "raycast", "--spp", "1"]].concat();
    same_as_one_process("file-raycast", "data", &[1, 2, 3], &args);
    let args = [
        SIZE,
        &[
            s,
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--camera-preset",
            "near",
        ],
    ]
    .concat();
    same_as_one_process("file-near", "data", &[3], &args);
    let args = [SIZE, &[s, "--renderer", "scivis", "--spp", "1"]].concat();
    same_as_one_process("file-scivis", "data", &[2, 3], &args);
    let args = [
        SIZE,
        &[
            s,
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--background",
            "0.2,0.3,0.4",
            "--opacity",
            "0.3",
        ],
    ]
    .concat();
    transparent_close_to_one_process("file-transparent", &args, &[(1, &[]), (2, &[]), (3, &[])]);
    // Transparent scivis, each rank's ghosts read from the file with the secondary rays' reach.
    let args = [
        SIZE,
        &[
            s,
            "--renderer",
            "scivis",
            "--spp",
            "1",
            "--background",
            "0.2,0.3,0.4",
            "--opacity",
            "0.3",
        ],
    ]
    .concat();
    transparent_close_to_one_process("file-scivis-transparent", &args, &[(3, &[])]);
    // The compact layout: each rank decodes its part into an f32 scene (one rank maps it).
    let compact = dir.join("compact.gtscene");
    build(
        &dir,
        &[
            "demo",
            "-o",
            compact.to_str().unwrap(),
            "--layout",
            "compact",
        ],
    );
    let c = compact.to_str().unwrap();
    let args = [SIZE, &[c, "--renderer", "raycast", "--spp", "1"]].concat();
    same_as_one_process("compact-raycast", "data", &[1, 2, 3], &args);
    let args = [SIZE, &[c, "--renderer", "scivis", "--spp", "1"]].concat();
    same_as_one_process("compact-scivis", "data", &[3], &args);
    let args = [
        SIZE,
        &[
            c,
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--background",
            "0.2,0.3,0.4",
            "--opacity",
            "0.3",
        ],
    ]
    .concat();
    transparent_close_to_one_process("compact-transparent", &args, &[(2, &[])]);
    // bench of both files: image mode maps the file on every rank, data mode reads parts;
    // the composited frames have the same hits, and no rank reads more than the file.
    for f in [s, c] {
        let bench = |mode: &str| -> serde_json::Value {
            let args = [
                f,
                "--size",
                "64x64",
                "--frames",
                "1",
                "--json",
                "--mpi-mode",
                mode,
            ];
            let out = job(2, &dir, "bench", &args);
            ok(&out, &format!("bench {f} --mpi-mode {mode}"));
            let text = String::from_utf8_lossy(&out.stdout);
            serde_json::from_str(text.lines().last().unwrap_or("")).expect("bench --json")
        };
        let (image, data) = (bench("image"), bench("data"));
        assert_eq!(image["mpi_mode"], "image");
        let hits = image["hits"].as_u64().unwrap();
        assert!(hits > 20, "{f}: {hits} hits");
        assert_eq!(data["hits"].as_u64(), Some(hits), "{f}");
        // Counted in whole 4 KiB pages of the file.
        let file = data["file_bytes"].as_u64().unwrap().next_multiple_of(4096);
        for t in data["touched_bytes_per_rank"].as_array().unwrap() {
            let t = t.as_f64().unwrap();
            assert!(t > 0.0 && t <= file as f64, "{f}: {t} of {file} bytes");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `gtubes COMMAND ARGS` (no MPI), which must succeed.
fn plain(dir: &Path, command: &str, args: &[&str]) {
    let out = run({
        let mut c = Command::new(GTUBES);
        c.current_dir(dir).arg(command).args(args);
        c
    });
    ok(&out, &format!("gtubes {command}"));
}

/// Data mode from a `.gtubes` with a brick index (`gtubes convert` writes format 1.1), each
/// rank reading only the chunks its brick needs: the same files as one process rendering the
/// file (opaque ray casting with every AOV and opaque scivis bit for bit, transparent within
/// 1/255) at 1, 2 and 3 ranks, with no note about reading the whole input; the file bytes a
/// rank reads fall with the rank count.
#[test]
fn data_mode_from_an_indexed_gtubes_equals_one_process() {
    if !have_mpirun() {
        return;
    }
    let dir = scratch("indexed-gtubes");
    let file = dir.join("demo.gtubes");
    plain(&dir, "convert", &["demo", file.to_str().unwrap()]);
    let bytes = std::fs::read(&file).unwrap();
    assert_eq!(u16::from_le_bytes([bytes[10], bytes[11]]), 1, "format 1.1");
    let f = file.to_str().unwrap();
    let args = [SIZE, &[f, "--renderer", "raycast", "--spp", "1"]].concat();
    same_as_one_process("ix-raycast", "data", &[1, 2, 3], &args);
    let near = [&args[..], &["--camera-preset", "near"]].concat();
    same_as_one_process("ix-near", "data", &[3], &near);
    let args = [SIZE, &[f, "--renderer", "scivis", "--spp", "1"]].concat();
    same_as_one_process("ix-scivis", "data", &[2, 3], &args);
    let args = [
        SIZE,
        &[
            f,
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--background",
            "0.2,0.3,0.4",
            "--opacity",
            "0.3",
        ],
    ]
    .concat();
    transparent_close_to_one_process("ix-transparent", &args, &[(2, &[]), (3, &[])]);
    // No rank read the whole input (the note of the fallback is not printed).
    let out = render(
        3,
        &dir,
        &[
            f,
            "--mpi-mode",
            "data",
            "--spp",
            "1",
            "--size",
            "32x32",
            "-o",
            "x.png",
        ],
    );
    ok(&out, "render at 3 ranks");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("read the whole"), "{err}");
    // bench of an assembly of 16 copies (written by `assemble`'s streaming writer, with its
    // index): the same hits as image mode; the most bytes a rank reads fall with P.
    let asm = dir.join("asm.gtubes");
    let a = asm.to_str().unwrap();
    plain(&dir, "assemble", &[f, "--count", "16", "-o", a]);
    let bench = |ranks: usize, mode: &str| -> serde_json::Value {
        let args = [
            a,
            "--size",
            "64x64",
            "--frames",
            "1",
            "--json",
            "--mpi-mode",
            mode,
        ];
        let out = job(ranks, &dir, "bench", &args);
        ok(&out, &format!("bench {a} --mpi-mode {mode} at {ranks}"));
        let text = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(text.lines().last().unwrap_or("")).expect("bench --json")
    };
    let hits = bench(2, "image")["hits"].as_u64().unwrap();
    assert!(hits > 20, "{hits} hits");
    let mut most = Vec::new();
    for p in [1, 2, 3] {
        let data = bench(p, "data");
        assert_eq!(data["hits"].as_u64(), Some(hits), "{p} ranks");
        let file_bytes = data["file_bytes"].as_u64().unwrap().next_multiple_of(4096);
        let touched: Vec<f64> = data["touched_bytes_per_rank"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_f64().unwrap())
            .collect();
        assert_eq!(touched.len(), p);
        assert!(
            touched.iter().all(|&t| t > 0.0 && t <= file_bytes as f64),
            "{touched:?}"
        );
        most.push(touched.iter().cloned().fold(0.0, f64::max));
    }
    assert!(
        most[1] < most[0] && most[2] < most[1],
        "bytes read per rank: {most:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A `.gtubes` whose `spheres` are damaged in one chunk (the array CRCs resealed, so only the
/// brick index's chunk CRC knows): a data-mode job ends on every rank with the error naming
/// the array and chunk printed once.
#[test]
fn damaged_indexed_gtubes_ends_a_data_mode_job_with_one_message() {
    if !have_mpirun() {
        return;
    }
    let dir = scratch("indexed-gtubes-bad");
    let file = dir.join("demo.gtubes");
    plain(&dir, "convert", &["demo", file.to_str().unwrap()]);
    let mut b = std::fs::read(&file).unwrap();
    // The spheres: the first TOC entry (at byte 64), its offset at byte 96 of the entry.
    let at = u64::from_le_bytes(b[64 + 96..64 + 104].try_into().unwrap()) as usize;
    // Every 64th sphere of the first 1024 (the first chunks of 256).
    for k in 0..16 {
        b[at + 16 * 64 * k + 2] ^= 0x10;
    }
    // Reseal the whole-array CRCs (entry CRC at byte 116) and the header's.
    let count = u32::from_le_bytes(b[48..52].try_into().unwrap()) as usize;
    for i in 0..count {
        let e = 64 + 128 * i;
        let off = u64::from_le_bytes(b[e + 96..e + 104].try_into().unwrap()) as usize;
        let len = u64::from_le_bytes(b[e + 104..e + 112].try_into().unwrap()) as usize;
        let crc = crc32fast_hash(&b[off..off + len]);
        b[e + 116..e + 120].copy_from_slice(&crc.to_le_bytes());
    }
    let mut head = b[..56].to_vec();
    head.extend_from_slice(&b[64..64 + 128 * count]);
    let crc = crc32fast_hash(&head);
    b[56..60].copy_from_slice(&crc.to_le_bytes());
    let bad = dir.join("bad.gtubes");
    std::fs::write(&bad, &b).unwrap();
    fails_once(
        3,
        &[
            bad.to_str().unwrap(),
            "--mpi-mode",
            "data",
            "--renderer",
            "raycast",
            "--spp",
            "1",
            "--size",
            "32x32",
            "-o",
            "x.png",
        ],
        "of the brick index (points ",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// zlib's CRC-32, bit by bit (the test binary has no CRC dependency).
fn crc32fast_hash(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A truncated `.gtscene`, and one whose predecessor array is damaged where one rank's part
/// reads it, end every rank of a data-mode job with the problem printed once, no hang.
#[test]
fn damaged_scene_files_end_a_data_mode_job_with_one_message() {
    if !have_mpirun() {
        return;
    }
    let dir = scratch("scene-file-bad");
    let scene = dir.join("demo.gtscene");
    build(&dir, &["demo", "-o", scene.to_str().unwrap()]);
    let bytes = std::fs::read(&scene).unwrap();
    let cut = dir.join("cut.gtscene");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let run_data = |p: &Path, want: &str| {
        fails_once(
            3,
            &[
                p.to_str().unwrap(),
                "--mpi-mode",
                "data",
                "--renderer",
                "raycast",
                "--spp",
                "1",
                "--size",
                "32x32",
                "-o",
                "x.png",
            ],
            want,
        )
    };
    run_data(&cut, "truncated");
    // The predecessor section's offset: its section-table entry (the second, after the
    // 112-byte fixed header, 48 bytes each) holds it at byte 16.
    let entry = 112 + 48;
    let at = u64::from_le_bytes(bytes[entry + 16..entry + 24].try_into().unwrap()) as usize;
    let mut bad = bytes.clone();
    bad[at + 4 * 9..at + 4 * 10].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    let broken = dir.join("broken.gtscene");
    std::fs::write(&broken, &bad).unwrap();
    run_data(
        &broken,
        "predecessor index 4294967280 of slot 9 out of range",
    );
    let _ = std::fs::remove_dir_all(&dir);
}
