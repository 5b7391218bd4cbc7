//! `gtubes-view INPUT|demo [options]`: the viewer as a small stand-alone binary (the test drives
//! it; `gtubes view` calls the same `gtubes_viewer::run`).

use std::path::PathBuf;
use std::process::ExitCode;

use gtubes_viewer::{run, InitialView, Input, ViewerOptions, CONTROLS};

const USAGE: &str = "\
usage: gtubes-view INPUT|demo [options]

options:
  --size WxH                      window size in pixels (default 1024x768)
  --threads N                     render/build threads (default: all cores)
  --fovy DEG                      vertical field of view (default 40)
  --view X,Y,Z                    fitted view from this direction (default 0,0,1)
  --camera-pos X,Y,Z --camera-target X,Y,Z [--camera-up X,Y,Z]
                                  explicit camera (as printed by the C key)
  --radius-scale S                multiply every radius by S
  --opacity A                     opacity of every tube in [0, 1] (O / shift+O change it)
  --transparency MODE             auto, exact, csg or off (T cycles)
  --motion-factor N               render at 1/N resolution while moving (default: adaptive;
                                  1: always full resolution)
  --screenshot-dir DIR            where P saves gtubes-view-NNN.png (default .)
  --screenshot-after-frames N --screenshot FILE
                                  save FILE from the first full-resolution frame after N frames
  --exit-after-frames N           close after N frames (and after a due screenshot)

controls:
";

fn main() -> ExitCode {
    match parse(std::env::args().skip(1).collect()) {
        Ok(Some(opts)) => match run(opts) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("gtubes-view: {e}");
                ExitCode::FAILURE
            }
        },
        Ok(None) => {
            println!("{USAGE}{CONTROLS}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("gtubes-view: {e}\n\n{USAGE}{CONTROLS}");
            ExitCode::from(2)
        }
    }
}

/// Options, or `None` for `--help`.
fn parse(args: Vec<String>) -> Result<Option<ViewerOptions>, String> {
    let mut input = None;
    let mut opts = ViewerOptions::new(Input::Demo);
    let (mut pos, mut target, mut up) = (None, None, [0.0, 1.0, 0.0]);
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "-h" | "--help" => return Ok(None),
            "--size" => {
                let v = value()?;
                let (w, h) = v
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                    .filter(|&(w, h): &(u32, u32)| w > 0 && h > 0)
                    .ok_or_else(|| format!("--size {v}: expected WxH, e.g. 800x600"))?;
                (opts.width, opts.height) = (w, h);
            }
            "--threads" => opts.threads = Some(number(&a, &value()?)?),
            "--fovy" => opts.fovy = number(&a, &value()?)?,
            "--radius-scale" => opts.radius_scale = number(&a, &value()?)?,
            "--motion-factor" => opts.motion_factor = Some(number(&a, &value()?)?),
            "--opacity" => {
                let v: f32 = number(&a, &value()?)?;
                if !(0.0..=1.0).contains(&v) {
                    return Err(format!("--opacity {v}: must lie in [0, 1]"));
                }
                opts.opacity = v;
            }
            "--transparency" => {
                let v = value()?;
                opts.transparency = gtubes_viewer::TRANSPARENCY
                    .into_iter()
                    .find(|&t| gtubes_viewer::transparency_name(t) == v)
                    .ok_or_else(|| format!("--transparency {v}: use auto, exact, csg or off"))?;
            }
            "--view" => {
                opts.view = InitialView::Fit {
                    from: vec3(&a, &value()?)?,
                }
            }
            "--camera-pos" => pos = Some(vec3(&a, &value()?)?),
            "--camera-target" => target = Some(vec3(&a, &value()?)?),
            "--camera-up" => up = vec3(&a, &value()?)?,
            "--screenshot-dir" => opts.screenshot_dir = PathBuf::from(value()?),
            "--screenshot" => opts.script.screenshot = Some(PathBuf::from(value()?)),
            "--screenshot-after-frames" => {
                opts.script.screenshot_after_frames = Some(number(&a, &value()?)?)
            }
            "--exit-after-frames" => opts.script.exit_after_frames = Some(number(&a, &value()?)?),
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            _ if input.is_some() => return Err(format!("a second input {a}: give one")),
            "demo" => input = Some(Input::Demo),
            _ => input = Some(Input::Path(PathBuf::from(a))),
        }
    }
    opts.input = input.ok_or("no input: give a file or `demo`")?;
    match (pos, target) {
        (Some(pos), Some(target)) => opts.view = InitialView::LookAt { pos, target, up },
        (None, None) => {}
        _ => return Err("--camera-pos and --camera-target go together".into()),
    }
    if opts.script.screenshot.is_some() && opts.script.screenshot_after_frames.is_none() {
        opts.script.screenshot_after_frames = Some(1);
    }
    if opts.script.screenshot_after_frames.is_some() && opts.script.screenshot.is_none() {
        return Err("--screenshot-after-frames needs --screenshot FILE".into());
    }
    Ok(Some(opts))
}

fn number<T: std::str::FromStr>(flag: &str, v: &str) -> Result<T, String> {
    v.parse()
        .map_err(|_| format!("{flag} {v}: not a valid number"))
}

fn vec3(flag: &str, v: &str) -> Result<[f64; 3], String> {
    let p: Vec<f64> = v
        .split(',')
        .map(|c| c.trim().parse())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{flag} {v}: expected X,Y,Z"))?;
    p.try_into()
        .map_err(|_| format!("{flag} {v}: expected X,Y,Z"))
}
