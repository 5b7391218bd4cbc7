//! The viewer in a real (virtual) X server: `gtubes view` runs under Xvfb, xdotool drags the
//! mouse and presses keys, and the viewer's own screenshots must show the scene and change with
//! the orbit.
//!
//! Needs `Xvfb` and `xdotool` (`apt-get install -y xvfb xdotool`; `.ci/run` installs them).
//! Without them the tests print why and pass: a machine without an X server cannot run a
//! window, which is not a bug of the viewer.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

const GTUBES: &str = env!("CARGO_BIN_EXE_gtubes");
/// The demo neuron's dendrites are a pixel or two wide at these window sizes; thicker tubes
/// make the pixel counts below robust.
const RADIUS_SCALE: &str = "3";
/// Least fraction of lit pixels that counts as "shows the scene" (the demo at radius x3 covers
/// about 3% of a 240x180 window).
const MIN_COVERAGE: f64 = 0.01;

fn installed(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd} >/dev/null 2>&1")])
        .status()
        .is_ok_and(|s| s.success())
}

/// Skips (returns false, with a message) unless every command is installed.
fn require(cmds: &[&str]) -> bool {
    let missing: Vec<_> = cmds.iter().filter(|c| !installed(c)).collect();
    if missing.is_empty() {
        return true;
    }
    eprintln!(
        "SKIPPED: {missing:?} not installed; install with `apt-get install -y xvfb xdotool` \
         to run the viewer under a virtual X server"
    );
    false
}

/// A private X server on a free display, killed on drop.
struct Xvfb {
    child: Child,
    display: String,
    /// Its stdout, kept open: a server writing to a closed pipe would die of SIGPIPE.
    _stdout: BufReader<std::process::ChildStdout>,
}

impl Xvfb {
    /// Starts a server and waits until it accepts clients. Several tests start servers at
    /// once; one that printed its display but then lost the race for it (seen on a loaded
    /// machine: the viewer got "Failed to open connection to X server") is replaced.
    fn start() -> Xvfb {
        for _ in 0..5 {
            let x = Self::spawn();
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(30) {
                let ok = Command::new("xdotool")
                    .arg("getdisplaygeometry")
                    .env("DISPLAY", &x.display)
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .status()
                    .is_ok_and(|s| s.success());
                if ok {
                    return x;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        panic!("no Xvfb server accepted connections");
    }

    fn spawn() -> Xvfb {
        // -displayfd: Xvfb picks a free display number and writes it to fd 1 once it accepts
        // connections, so parallel tests and other X servers never collide.
        let mut child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "640x480x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start Xvfb");
        let mut line = String::new();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        stdout.read_line(&mut line).expect("Xvfb display number");
        let n: u32 = line.trim().parse().expect("Xvfb printed a display number");
        Xvfb {
            child,
            display: format!(":{n}"),
            _stdout: stdout,
        }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn tempdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gtubes viewer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Fraction of pixels that are not the black background.
fn coverage(rgb: &[u8]) -> f64 {
    let lit = rgb
        .chunks_exact(3)
        .filter(|p| p.iter().any(|&c| c > 8))
        .count();
    lit as f64 / (rgb.len() / 3) as f64
}

/// Fraction of pixels that differ between two images of the same size.
fn changed(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    let n = a
        .chunks_exact(3)
        .zip(b.chunks_exact(3))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 8))
        .count();
    n as f64 / (a.len() / 3) as f64
}

fn wait_child(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("viewer did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn scripted_screenshot_shows_the_scene() {
    if !require(&["Xvfb"]) {
        return;
    }
    let x = Xvfb::start();
    let dir = tempdir("scripted");
    let shot = dir.join("shot.png");
    let mut child = Command::new(GTUBES)
        .args([
            "view",
            "demo",
            "--size",
            "160x120",
            "--radius-scale",
            RADIUS_SCALE,
            "--screenshot-after-frames",
            "1",
            "--screenshot",
        ])
        .arg(&shot)
        .args(["--exit-after-frames", "1"])
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::null())
        .spawn()
        .expect("run gtubes view");
    let status = wait_child(&mut child, Duration::from_secs(120));
    assert!(status.success(), "gtubes view failed: {status}");
    let (w, h, rgb) = read_png(&shot);
    assert_eq!((w, h), (160, 120), "screenshots are full resolution");
    let c = coverage(&rgb);
    assert!(
        c > MIN_COVERAGE,
        "the screenshot is background only ({:.2}% lit)",
        100.0 * c
    );
}

/// The viewer under xdotool: output lines arrive on a channel.
struct Session {
    child: Child,
    lines: Receiver<String>,
    window: String,
    display: String,
}

impl Session {
    fn xdotool(&self, args: &[&str]) -> String {
        let out = Command::new("xdotool")
            .args(args)
            .env("DISPLAY", &self.display)
            .output()
            .expect("run xdotool");
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }

    fn title(&self) -> String {
        self.xdotool(&["getwindowname", &self.window])
    }

    fn key(&self, key: &str) {
        self.xdotool(&["windowfocus", &self.window]);
        self.xdotool(&["key", key]);
    }

    /// The next stdout line starting with `prefix`.
    fn expect_line(&self, prefix: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(60);
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) if l.starts_with(prefix) => return l,
                Ok(_) => {}
                Err(_) => break,
            }
        }
        panic!("no line starting with {prefix:?} from the viewer");
    }

    fn wait_title(&self, what: &str, pred: impl Fn(&str) -> bool) -> String {
        let t0 = Instant::now();
        loop {
            let t = self.title();
            if pred(&t) {
                return t;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "title never showed {what}: {t:?}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Presses P and returns the screenshot it saved.
    fn screenshot(&self) -> (u32, u32, Vec<u8>) {
        self.key("p");
        let line = self.expect_line("saved ");
        read_png(Path::new(line.trim_start_matches("saved ")))
    }
}

impl Session {
    /// Starts `gtubes view ARGS --screenshot-dir DIR` on `x` and waits for its window.
    fn start(x: &Xvfb, args: &[&str], dir: &Path) -> Session {
        // A viewer that exits before its window appears (a transient X connection failure
        // under load) is started again, up to three times; any other failure still shows.
        for attempt in 0..3 {
            if let Some(s) = Self::try_start(x, args, dir) {
                return s;
            }
            eprintln!("gtubes view exited before its window appeared (attempt {attempt})");
            std::thread::sleep(Duration::from_millis(500));
        }
        panic!("gtubes view exited before its window appeared, three times");
    }

    fn try_start(x: &Xvfb, args: &[&str], dir: &Path) -> Option<Session> {
        let mut child = Command::new(GTUBES)
            .arg("view")
            .args(args)
            .arg("--screenshot-dir")
            .arg(dir)
            .env("DISPLAY", &x.display)
            .env_remove("WAYLAND_DISPLAY")
            .stdout(Stdio::piped())
            .spawn()
            .expect("run gtubes view");
        let (tx, lines) = channel();
        let out = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        // The window appears at once; its title names the scene size once the build is done.
        let t0 = Instant::now();
        let window = loop {
            let out = Command::new("xdotool")
                .args(["search", "--name", "^gtubes view"])
                .env("DISPLAY", &x.display)
                .output()
                .expect("run xdotool");
            let id = String::from_utf8_lossy(&out.stdout);
            if let Some(id) = id.lines().next() {
                break id.trim().to_string();
            }
            if child.try_wait().ok().flatten().is_some() {
                return None;
            }
            // Generous: on a loaded 2-core machine (other builds running) the X server and
            // the viewer's first frame were seen to take over a minute.
            assert!(
                t0.elapsed() < Duration::from_secs(180),
                "no viewer window appeared"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        Some(Session {
            child,
            lines,
            window,
            display: x.display.clone(),
        })
    }

    /// Presses `key` (K or M) and waits until the title shows `label` with no rebuild left.
    fn restyle(&self, key: &str, label: &str) {
        self.key(key);
        self.wait_title(label, |t| t.contains(label) && !t.contains("rebuilding"));
    }

    /// Presses Esc; the viewer must exit cleanly.
    fn quit(self) {
        self.key("Escape");
        let mut child = self.child;
        let status = wait_child(&mut child, Duration::from_secs(30));
        assert!(status.success(), "gtubes view failed: {status}");
    }
}

#[test]
fn mouse_and_keys_drive_the_view() {
    if !require(&["Xvfb", "xdotool"]) {
        return;
    }
    let x = Xvfb::start();
    let dir = tempdir("input");
    let s = Session::start(
        &x,
        &["demo", "--size", "240x180", "--radius-scale", RADIUS_SCALE],
        &dir,
    );
    let title = s.wait_title("the scene size", |t| t.contains(" links"));
    assert!(title.contains("points") && title.contains("fps"), "{title}");

    // P waits for the full-resolution frame of the current view.
    let (w, h, before) = s.screenshot();
    assert_eq!((w, h), (240, 180));
    let c = coverage(&before);
    assert!(
        c > MIN_COVERAGE,
        "the view is background only ({:.2}% lit)",
        100.0 * c
    );
    s.key("c");
    let cam_before = s.expect_line("--size 240x180 --camera-pos ");

    // Orbit: a left drag across the window, in steps so the viewer sees motion events.
    let win = s.window.clone();
    s.xdotool(&["mousemove", "--window", &win, "60", "90", "mousedown", "1"]);
    for x in [80, 100, 120, 140, 160] {
        std::thread::sleep(Duration::from_millis(40));
        s.xdotool(&["mousemove", "--window", &win, &x.to_string(), "95"]);
    }
    s.xdotool(&["mouseup", "1"]);
    let (_, _, after) = s.screenshot();
    let d = changed(&before, &after);
    assert!(
        d > 0.5 * coverage(&before),
        "the orbit changed only {:.2}% of the pixels",
        100.0 * d
    );
    assert!(
        coverage(&after) > MIN_COVERAGE,
        "the orbited view is background only"
    );
    s.key("c");
    let cam_after = s.expect_line("--size 240x180 --camera-pos ");
    assert_ne!(cam_before, cam_after, "the camera did not move");

    // Zoom in with the wheel (button 4): the tubes grow, more pixels are lit.
    for _ in 0..3 {
        s.xdotool(&["click", "4"]);
    }
    let (_, _, zoomed) = s.screenshot();
    assert!(
        coverage(&zoomed) > coverage(&after),
        "zooming in did not enlarge the scene"
    );

    // Renderer switch, radius rebuild in the background, reset.
    s.key("r");
    s.expect_line("renderer: ");
    s.key("plus");
    s.wait_title("the rebuilt radius", |t| {
        t.contains("radius x3.750") && !t.contains("rebuilding")
    });
    s.key("Home");
    let (_, _, home) = s.screenshot();
    assert!(
        coverage(&home) > coverage(&before),
        "thicker tubes cover more pixels"
    );

    assert!(
        title.contains("colour file, map viridis"),
        "the title names the colouring: {title}"
    );

    // K: the demo's own (type) colours, then colour by direction.
    s.restyle("k", "colour direction");
    let (_, _, direction) = s.screenshot();
    let d = changed(&home, &direction);
    assert!(
        d > 0.5 * coverage(&home),
        "colouring by direction changed only {:.2}% of the pixels",
        100.0 * d
    );
    s.quit();
}

#[test]
fn colour_keys_recolour_a_file_by_attribute() {
    if !require(&["Xvfb", "xdotool"]) {
        return;
    }
    let x = Xvfb::start();
    let dir = tempdir("colour");
    let trk = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/trk/nibabel_complex.trk"
    );
    let s = Session::start(
        &x,
        &[trk, "--size", "200x150", "--radius-scale", "10"],
        &dir,
    );
    let title = s.wait_title("the scene size", |t| t.contains(" links"));
    assert!(title.contains("colour file, map viridis"), "{title}");
    let (_, _, file) = s.screenshot();
    assert!(
        coverage(&file) > MIN_COVERAGE,
        "the file is background only"
    );

    // K: `colors` (RGB per point), then the scalar `fa` through viridis.
    s.restyle("k", "colour colors, map viridis");
    s.restyle("k", "colour fa, map viridis");
    let (_, _, fa) = s.screenshot();
    let d = changed(&file, &fa);
    assert!(
        d > 0.5 * coverage(&file),
        "colouring by fa changed only {:.2}% of the pixels",
        100.0 * d
    );
    // M: the same scalar through the next map.
    s.restyle("m", "colour fa, map magma");
    let (_, _, magma) = s.screenshot();
    let d = changed(&fa, &magma);
    assert!(
        d > 0.5 * coverage(&fa),
        "the magma map changed only {:.2}% of the pixels",
        100.0 * d
    );
    s.quit();
}

/// Sum of all channel values: the light an image shows.
fn brightness(rgb: &[u8]) -> u64 {
    rgb.iter().map(|&c| u64::from(c)).sum()
}

#[test]
fn transparency_and_opacity_keys_see_through_the_tubes() {
    if !require(&["Xvfb", "xdotool"]) {
        return;
    }
    let x = Xvfb::start();
    let dir = tempdir("transparency");
    let s = Session::start(
        &x,
        &["demo", "--size", "240x180", "--radius-scale", RADIUS_SCALE],
        &dir,
    );
    let title = s.wait_title("the scene size", |t| t.contains(" links"));
    assert!(!title.contains("opacity"), "opaque at start: {title}");
    let (_, _, opaque) = s.screenshot();
    let lit = coverage(&opaque);
    assert!(lit > MIN_COVERAGE, "the view is background only");

    // T: auto -> exact. O (lower) steps by 1/1.25 — each step on stdout and in the title.
    s.key("t");
    assert_eq!(s.expect_line("transparency: "), "transparency: exact");
    s.wait_title("the transparency mode", |t| {
        t.contains("opacity 1.00 (exact)")
    });
    // Opaque tubes through the exact sweep: the same image.
    let (_, _, exact) = s.screenshot();
    assert!(
        changed(&opaque, &exact) < 0.001,
        "opaque tubes drawn by the exact sweep changed {:.2}% of the pixels",
        100.0 * changed(&opaque, &exact)
    );
    for want in ["0.800", "0.640", "0.512", "0.410", "0.328"] {
        s.key("o");
        assert_eq!(s.expect_line("opacity: "), format!("opacity: {want}"));
    }
    s.wait_title("the lowered opacity", |t| {
        t.contains("opacity 0.33 (exact)")
    });
    let (_, _, seethrough) = s.screenshot();
    let d = changed(&opaque, &seethrough);
    assert!(
        d > 0.5 * lit,
        "opacity 0.328 changed only {:.2}% of the pixels ({:.2}% lit)",
        100.0 * d,
        100.0 * lit
    );
    // The black background shows through: the tubes are still there, but most of their
    // pixels are darker (a back wall or a tube behind adds less than the front one loses).
    assert!(
        coverage(&seethrough) > 0.5 * lit,
        "the transparent tubes vanished"
    );
    let n = opaque.len() / 3;
    let darker = (0..n)
        .filter(|&i| {
            let (p, q) = (&opaque[3 * i..3 * i + 3], &seethrough[3 * i..3 * i + 3]);
            p.iter()
                .zip(q)
                .map(|(&a, &b)| a as i32 - b as i32)
                .sum::<i32>()
                > 24
        })
        .count();
    assert!(
        darker as f64 > 0.5 * lit * n as f64,
        "only {darker} of {:.0} tube pixels got darker over the black background",
        lit * n as f64
    );
    let (b0, b1) = (brightness(&opaque), brightness(&seethrough));
    assert!(
        (b1 as f64) < 0.85 * b0 as f64,
        "the transparent view is not darker over black: {b1} vs {b0} opaque"
    );

    // Shift+O raises it again and snaps to exactly 1: the opaque image comes back.
    for want in ["0.410", "0.512", "0.640", "0.800", "1.000"] {
        s.key("shift+o");
        assert_eq!(s.expect_line("opacity: "), format!("opacity: {want}"));
    }
    s.wait_title("the raised opacity", |t| t.contains("opacity 1.00 (exact)"));
    let (_, _, back) = s.screenshot();
    assert!(
        changed(&opaque, &back) < 0.001,
        "back at opacity 1 the view differs from the opaque one"
    );

    // T twice more: csg, off. Off ignores the opacity.
    s.key("t");
    assert_eq!(s.expect_line("transparency: "), "transparency: csg");
    s.key("t");
    assert_eq!(s.expect_line("transparency: "), "transparency: off");
    s.key("o");
    assert_eq!(s.expect_line("opacity: "), "opacity: 0.800");
    s.wait_title("opacity with transparency off", |t| {
        t.contains("opacity 0.80 (off)")
    });
    let (_, _, off) = s.screenshot();
    assert!(
        changed(&opaque, &off) < 0.001,
        "with transparency off, opacity 0.8 changed {:.2}% of the pixels",
        100.0 * changed(&opaque, &off)
    );
    s.quit();
}

/// Runs `gtubes render ARGS -o OUT` and returns its PNG (and stdout: `--print-camera`).
fn render_png(args: &[&str], out: &Path) -> ((u32, u32, Vec<u8>), String) {
    let o = Command::new(GTUBES)
        .arg("render")
        .args(args)
        .arg("-o")
        .arg(out)
        .output()
        .expect("run gtubes render");
    assert!(
        o.status.success(),
        "gtubes render failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (
        read_png(out),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

/// Tracts over a slice of their image: `]` moves the slice by one voxel without a rebuild,
/// and the frame matches `gtubes render` of the moved slice (same camera, one sample per
/// pixel); `H` lets the tracts behind the slice show through.
#[test]
fn slice_keys_move_the_slice_as_render_draws_it() {
    if !require(&["Xvfb", "xdotool"]) {
        return;
    }
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/");
    let trk = format!("{data}trk/nibabel_standard.trk");
    let nii = format!("{data}nifti/nibabel_standard.nii.gz");
    let dir = tempdir("slices");
    let scene = |k: &str| -> Vec<String> {
        [
            trk.as_str(),
            "--radius",
            "0.2",
            "--volume",
            nii.as_str(),
            "--volume-tf",
            "off",
            "--slice",
            k,
            "--size",
            "120x90",
        ]
        .map(String::from)
        .to_vec()
    };
    let refs = |k: &str, name: &str, cam: &str| {
        let mut a = scene(k);
        a.extend(["--spp", "1", "--print-camera"].map(String::from));
        if cam.is_empty() {
            a.extend(["--orbit", "30", "--elevation", "20"].map(String::from));
        }
        a.extend(cam.split_whitespace().map(String::from));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        render_png(&a, &dir.join(name))
    };
    // The camera fitted to the tracts and the slice at k = 3, for every image below.
    let ((_, _, at3), cam) = refs("k=3", "k3.png", "");
    let ((_, _, at4), _) = refs("k=4", "k4.png", &cam);
    let moved = changed(&at3, &at4);
    assert!(moved > 0.01, "k = 3 and 4 differ in {:.2}%", 100.0 * moved);

    let x = Xvfb::start();
    // --orbit and --elevation: the viewer fits them to the tracts and the drawn volume's box
    // once loaded, as render does (the box is larger than the tracts: another camera).
    let shot = dir.join("posed.png");
    let mut posed: Vec<String> = scene("k=3")[..5].to_vec();
    posed.extend(["--size", "120x90", "--orbit", "30", "--elevation", "20"].map(String::from));
    let mut r = posed.clone();
    r.extend(["--spp", "1"].map(String::from));
    let r: Vec<&str> = r.iter().map(String::as_str).collect();
    let ((_, _, boxed), _) = render_png(&r, &dir.join("boxed.png"));
    posed.extend(["--exit-after-frames", "1"].map(String::from));
    let status = Command::new(GTUBES)
        .arg("view")
        .args(&posed)
        .arg("--screenshot")
        .arg(&shot)
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::null())
        .status()
        .expect("run gtubes view");
    assert!(status.success());
    let d = changed(&read_png(&shot).2, &boxed);
    assert!(
        d < 0.01,
        "the posed viewer differs from render in {:.2}%",
        100.0 * d
    );
    // The viewer with the camera render fitted, given explicitly.
    let mut args: Vec<String> = scene("k=3");
    args.extend(cam.split_whitespace().map(String::from));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let s = Session::start(&x, &args, &dir);
    s.wait_title("the scene size", |t| t.contains(" links"));
    let (w, h, before) = s.screenshot();
    assert_eq!((w, h), (120, 90));
    let d = changed(&before, &at3);
    assert!(
        d < 0.01,
        "the viewer differs from render at k = 3 in {:.2}%",
        100.0 * d
    );

    s.key("bracketright");
    assert_eq!(s.expect_line("slice 0: "), "slice 0: k = 4");
    let (_, _, after) = s.screenshot();
    let d = changed(&after, &at4);
    assert!(
        d < 0.01,
        "the moved slice differs from render at k = 4 in {:.2}%",
        100.0 * d
    );
    // The pixels that changed are the slice's: the tube pixels in front of both slices stay.
    let only_slice = changed(&before, &after);
    assert!((only_slice - moved).abs() < 0.01, "{only_slice} vs {moved}");
    // H: the slice shows what lies behind it (opacity 0.5): the tracts behind it appear.
    s.key("h");
    assert_eq!(
        s.expect_line("slice 0: "),
        "slice 0: shows what lies behind it"
    );
    let (_, _, through) = s.screenshot();
    assert!(changed(&after, &through) > 0.005, "H changed nothing");
    s.key("h");
    s.expect_line("slice 0: hides");
    // Past the volume: a named message, no move, no crash.
    s.key("shift+bracketright");
    s.key("shift+bracketright");
    let l = s.expect_line("slice 0: ");
    assert!(
        l.contains("not moved") || l.starts_with("slice 0: k = "),
        "{l}"
    );
    s.quit();
}

/// Bad context input in the viewer: a named error and a failed exit, never a panic or a hang.
#[test]
fn view_refuses_bad_context_input() {
    if !require(&["Xvfb"]) {
        return;
    }
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/");
    let trk = format!("{data}trk/nibabel_standard.trk");
    let nii = format!("{data}nifti/nibabel_standard.nii.gz");
    let x = Xvfb::start();
    let run = |args: &[&str]| {
        let o = Command::new(GTUBES)
            .arg("view")
            .args(args)
            .args(["--size", "64x48", "--exit-after-frames", "1"])
            .env("DISPLAY", &x.display)
            .env_remove("WAYLAND_DISPLAY")
            .output()
            .expect("run gtubes view");
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!e.contains("panicked"), "{e}");
        e
    };
    let e = run(&[&trk, "--slice", "k=3"]);
    assert!(e.contains("need a volume"), "{e}");
    let e = run(&[&trk, "--volume", &nii, "--slice", "k=7"]);
    assert!(
        e.contains("k = 7") && e.contains("nibabel_standard.nii.gz"),
        "{e}"
    );
    let e = run(&[&trk, "--mesh", "/nonexistent/brain.obj"]);
    assert!(e.contains("/nonexistent/brain.obj"), "{e}");
    let e = run(&[&trk, "--clip", "plane:0,0,0:0,0,0"]);
    assert!(e.contains("non-zero normal"), "{e}");
}

/// The clip keys: `.` (shift: ten steps) moves the active clip plane along its normal, `X`
/// flips it; each changes the frame without a rebuild, and a flip shows the other half of the
/// tracts.
#[test]
fn clip_keys_move_and_flip_the_plane() {
    if !require(&["Xvfb", "xdotool"]) {
        return;
    }
    let trk = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/trk/nibabel_standard.trk"
    );
    let x = Xvfb::start();
    let dir = tempdir("clip");
    let s = Session::start(
        &x,
        &[
            trk,
            "--radius",
            "0.3",
            "--size",
            "120x90",
            "--clip",
            "plane:0,6,0:0,1,0",
        ],
        &dir,
    );
    s.wait_title("the scene size", |t| t.contains(" links"));
    let (_, _, cut) = s.screenshot();
    let lit = coverage(&cut);
    assert!(lit > MIN_COVERAGE, "the cut view is background only");
    s.key("shift+period");
    let l = s.expect_line("clip 0: ");
    assert!(l.starts_with("clip 0: through "), "{l}");
    let (_, _, moved) = s.screenshot();
    assert!(
        changed(&cut, &moved) > 0.001,
        "moving the plane changed nothing"
    );
    s.key("x");
    assert_eq!(s.expect_line("clip 0: "), "clip 0: flipped");
    let (_, _, flipped) = s.screenshot();
    assert!(
        changed(&moved, &flipped) > 0.5 * lit,
        "the flipped plane shows the same half"
    );
    s.key("g");
    assert_eq!(s.expect_line("clip"), "clip 0: active");
    s.quit();
}

/// A prebuilt scene (`gtubes build`, both layouts) is mapped by the viewer, not rebuilt: its
/// frames are `gtubes render`'s of the same scene and camera (the fitted one and an explicit
/// one), the keys that would rebuild (radius, colour, minimum width) say in the title that a
/// prebuilt scene cannot change them, and a radius flag is refused with a named error.
#[test]
fn prebuilt_scenes_are_mapped_and_drawn_as_render_draws_them() {
    if !require(&["Xvfb", "xdotool"]) {
        return;
    }
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/");
    let trk = format!("{data}trk/nibabel_standard.trk");
    let dir = tempdir("prebuilt");
    let x = Xvfb::start();
    for layout in ["f32", "compact"] {
        let scene = dir.join(format!("{layout}.gtscene"));
        let o = Command::new(GTUBES)
            .args(["build", &trk, "--radius", "0.2", "--layout", layout, "-o"])
            .arg(&scene)
            .output()
            .expect("run gtubes build");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = scene.to_str().unwrap();
        let size = ["--size", "120x90"];
        let ((_, _, fitted), _) = render_png(
            &[s, size[0], size[1], "--spp", "1"],
            &dir.join(format!("{layout}-fit.png")),
        );
        assert!(
            coverage(&fitted) > MIN_COVERAGE,
            "{layout}: render shows nothing"
        );
        // The fitted view, scripted: the first full-resolution frame.
        let shot = dir.join(format!("{layout}-view.png"));
        let o = Command::new(GTUBES)
            .args(["view", s, size[0], size[1], "--exit-after-frames", "1"])
            .arg("--screenshot")
            .arg(&shot)
            .env("DISPLAY", &x.display)
            .env_remove("WAYLAND_DISPLAY")
            .stdout(Stdio::null())
            .output()
            .expect("run gtubes view");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{layout}: {err}");
        assert!(err.contains("prebuilt, mapped in"), "{layout}: {err}");
        let d = changed(&read_png(&shot).2, &fitted);
        assert!(
            d < 0.01,
            "{layout}: the viewer's fitted view differs from render in {:.2}%",
            100.0 * d
        );
        // Another camera, given explicitly, in a session: P's screenshot is render's frame.
        let mut other: Vec<String> = vec![s.into(), "--orbit".into(), "40".into()];
        other.extend(size.map(String::from));
        let a: Vec<&str> = other.iter().map(String::as_str).collect();
        let ((_, _, turned_ref), turned_cam) = render_png(
            &[&a[..], &["--spp", "1", "--print-camera"]].concat(),
            &dir.join(format!("{layout}-turned.png")),
        );
        assert!(
            changed(&turned_ref, &fitted) > 0.01,
            "{layout}: the orbit changed nothing"
        );
        let mut args = vec![s.to_string(), size[0].into(), size[1].into()];
        args.extend(turned_cam.split_whitespace().map(String::from));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let v = Session::start(&x, &args, &dir);
        v.wait_title("the scene size", |t| t.contains(" links"));
        let (w, h, turned) = v.screenshot();
        assert_eq!((w, h), (120, 90));
        let d = changed(&turned, &turned_ref);
        assert!(
            d < 0.01,
            "{layout}: the viewer differs from render in {:.2}%",
            100.0 * d
        );
        for (key, what) in [
            ("plus", "radius"),
            ("k", "colour source"),
            ("m", "colour map"),
            ("l", "min pixel width"),
        ] {
            v.key(key);
            let t = v.wait_title(what, |t| {
                t.contains(&format!("{what}: fixed in a prebuilt scene"))
            });
            assert!(!t.contains("rebuilding"), "{layout}: {t}");
        }
        // Nothing was rebuilt: the frame is the same.
        let (_, _, after) = v.screenshot();
        assert_eq!(
            changed(&after, &turned),
            0.0,
            "{layout}: the keys changed the frame"
        );
        v.quit();
    }
    // Style flags need a rebuild: refused before any window opens.
    let o = Command::new(GTUBES)
        .arg("view")
        .arg(dir.join("f32.gtscene"))
        .args(["--radius-scale", "2", "--exit-after-frames", "1"])
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("run gtubes view");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("f32.gtscene") && e.contains("prebuilt"),
        "{e}"
    );
}
