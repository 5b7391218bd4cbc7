//! `gtubes generate` and `gtubes assemble`: the paper's evaluation data, written to any format
//! `convert` writes (`.gtubes` loads fastest).

use anyhow::{bail, Result};
use gtubes_formats::{Attribute, Loaded, Per};
use gtubes_gen::{BundleParams, Field, FlowParams, RadiusRule};
use std::time::Instant;

use crate::flags::{AssembleArgs, GenerateArgs};

fn parse_range(s: &str) -> Result<(f32, f32)> {
    let Some((a, b)) = s.split_once(',') else {
        bail!("--radius-range: expected MIN,MAX, got `{s}`")
    };
    let (a, b): (f32, f32) = (a.trim().parse()?, b.trim().parse()?);
    if !(a.is_finite() && b.is_finite() && 0.0 <= a && a <= b) {
        bail!("--radius-range {s}: need 0 <= MIN <= MAX");
    }
    Ok((a, b))
}

fn save(out: &std::path::Path, loaded: &Loaded, t0: Instant) -> Result<()> {
    for w in gtubes_formats::save_warnings(out, loaded) {
        eprintln!("gtubes: note: {w}");
    }
    gtubes_formats::save(out, loaded)?;
    let s = loaded.tubes.stats();
    eprintln!(
        "gtubes: wrote {} ({} points, {} links, {} lines) in {:.2} s",
        out.display(),
        s.points,
        s.links,
        s.roots,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// What `generate` runs: the bundle or a flow field, with its parameters.
enum Generator {
    Bundle(BundleParams),
    Flow(Field, FlowParams),
}

fn generator(a: &GenerateArgs) -> Result<Generator> {
    Ok(if a.kind == "bundle" {
        let mut p = BundleParams::default();
        if let Some(l) = a.lines {
            p.lines = l;
        }
        if let Some(s) = a.steps {
            p.points_per_line = s;
        }
        if let Some(n) = a.links {
            p.lines = n.div_ceil(p.points_per_line.saturating_sub(1).max(1));
        }
        if let Some(r) = a.radius {
            p.radius = r;
        }
        p.seed = a.seed;
        if a.radius_by.is_some() || a.pathlines || a.dt.is_some() {
            bail!("bundle takes --lines, --steps (points per fibre), --links, --radius, --seed");
        }
        Generator::Bundle(p)
    } else {
        let field: Field = a.kind.parse()?;
        let mut p = FlowParams::new(field);
        if let Some(s) = a.steps {
            p.steps = s;
        }
        if let Some(l) = a.lines {
            p.lines = l;
        }
        if let Some(n) = a.links {
            p = p.with_links(n);
        }
        if let Some(dt) = a.dt {
            p.dt = dt;
        }
        p.seed = a.seed;
        p.pathlines = a.pathlines;
        match (a.radius, a.radius_by.as_deref()) {
            (Some(_), Some(_)) => bail!("--radius and --radius-by exclude each other"),
            (Some(r), None) => p.radius = RadiusRule::Constant(r),
            (None, Some("speed")) => {
                if let Some(r) = &a.radius_range {
                    let (min, max) = parse_range(r)?;
                    p.radius = RadiusRule::BySpeed { min, max };
                }
            }
            (None, Some(other)) => bail!("--radius-by {other}: only `speed` is known here"),
            (None, None) => {}
        }
        Generator::Flow(field, p)
    })
}

pub fn generate(a: &GenerateArgs) -> Result<()> {
    let t0 = Instant::now();
    let job = generator(a)?;
    if is_native(&a.output) {
        return generate_to_file(a, &job, t0);
    }
    let g = match &job {
        Generator::Bundle(p) => gtubes_gen::dti_bundle(p)?,
        Generator::Flow(field, p) => gtubes_gen::flow_lines(*field, p)?,
    };
    save(&a.output, &loaded_of(g), t0)
}

pub fn assemble(a: &AssembleArgs) -> Result<()> {
    let t0 = Instant::now();
    if a.count == 0 {
        bail!("--count must be at least 1");
    }
    let loaded: Vec<Loaded> = a
        .bases
        .iter()
        .map(|b| Ok(gtubes_request::load_raw(b, &crate::job::Stderr)?))
        .collect::<Result<_>>()?;
    let bases: Vec<gtubes_gen::Base> = loaded
        .iter()
        .map(|l| gtubes_gen::Base {
            tubes: &l.tubes,
            point_type: &l.point_type,
        })
        .collect();
    let side = match a.box_size {
        Some(s) if s.is_finite() && s > 0.0 => s,
        Some(s) => bail!("--box {s}: must be a positive size"),
        None => gtubes_gen::density_box(loaded.iter().map(|l| &l.tubes), a.count, a.density),
    };
    if is_native(&a.output) {
        return assemble_to_file(a, &bases, side, t0);
    }
    let out = gtubes_gen::assemble_typed(&bases, a.count, side, a.seed)?;
    let loaded = Loaded {
        point_type: out.point_type,
        ..Loaded::from_tubes(out.tubes)
    };
    save(&a.output, &loaded, t0)
}

/// Points per piece of a streamed assembly or generation (~64 MB of arrays).
const PIECE_POINTS: usize = 2 << 20;

/// A `.gtubes` output, written piece by piece.
fn is_native(out: &std::path::Path) -> bool {
    out.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gtubes"))
}

/// `generate` to `.gtubes`: the generator's pieces streamed into the file
/// (`gtubes_gen::flow_lines_stream`, `dti_bundle_stream`, `gtubes_formats::NativeStream`), so
/// memory is one piece whatever `--links` is; the file is the one `save` writes of the
/// generated set, byte for byte. Flow lines are traced twice (their counts come first).
fn generate_to_file(a: &GenerateArgs, job: &Generator, t0: Instant) -> Result<()> {
    let plan = stream_to(&a.output, job, PIECE_POINTS)?;
    eprintln!(
        "gtubes: wrote {} ({} points, {} links, {} lines) in {:.2} s",
        a.output.display(),
        plan.points,
        plan.points - plan.lines,
        plan.lines,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Streams `job` into the `.gtubes` file `path`, about `piece_points` points a piece.
fn stream_to(
    path: &std::path::Path,
    job: &Generator,
    piece_points: usize,
) -> Result<gtubes_gen::GenPlan> {
    use gtubes_formats::{NativeStream, StreamLayout, StreamPiece};
    let out: std::cell::RefCell<Option<NativeStream>> = Default::default();
    let bar = crate::progress::Bar::new("generating", 1);
    let (mut done, total) = (0u64, std::cell::Cell::new(1u64));
    let start = |p: &gtubes_gen::GenPlan| -> Result<()> {
        *out.borrow_mut() = Some(NativeStream::create(
            path,
            StreamLayout {
                points: p.points,
                lines: p.lines,
                point_attributes: p.attributes.clone(),
                ..StreamLayout::default()
            },
        )?);
        total.set(p.points.max(1));
        bar.set("writing", 0, total.get());
        Ok(())
    };
    let piece = |p: &gtubes_gen::GenPiece<'_>| -> Result<()> {
        out.borrow_mut()
            .as_mut()
            .expect("started")
            .push(&StreamPiece {
                spheres: p.points,
                parent: p.parent,
                colors: &[],
                point_type: &[],
                roots: p.roots,
                attributes: p.attributes,
            })?;
        done += p.points.len() as u64;
        bar.set("writing", done, total.get());
        Ok(())
    };
    let plan = match job {
        Generator::Bundle(p) => gtubes_gen::dti_bundle_stream(p, piece_points, start, piece)?,
        Generator::Flow(field, p) => {
            gtubes_gen::flow_lines_stream(*field, p, piece_points, start, piece)?
        }
    };
    out.take().expect("started").finish()?;
    Ok(plan)
}

/// The generated set as `save` writes it: its lines and its per-point attributes.
fn loaded_of(g: gtubes_gen::Generated) -> Loaded {
    Loaded {
        lines: g.lines,
        attributes: g
            .attributes
            .into_iter()
            .map(|(name, values)| Attribute {
                name,
                per: Per::Point,
                components: 1,
                values,
            })
            .collect(),
        ..Loaded::from_tubes(g.tubes)
    }
}

/// `assemble` to `.gtubes`: streamed piece by piece into the file (`gtubes_formats::NativeStream`),
/// so memory is one piece whatever `--count` is; the file is that `save` would write.
fn assemble_to_file(
    a: &AssembleArgs,
    bases: &[gtubes_gen::Base],
    side: f32,
    t0: Instant,
) -> Result<()> {
    use gtubes_formats::{NativeStream, StreamLayout, StreamPiece};
    let out: std::cell::RefCell<Option<NativeStream>> = Default::default();
    let bar = crate::progress::Bar::new("assembling", 1);
    let (mut done, total) = (0u64, std::cell::Cell::new(1u64));
    let plan = gtubes_gen::assemble_stream::<anyhow::Error>(
        bases,
        a.count,
        side,
        a.seed,
        PIECE_POINTS,
        |p| {
            *out.borrow_mut() = Some(NativeStream::create(
                &a.output,
                StreamLayout {
                    points: p.points,
                    lines: p.roots,
                    colors: p.colors,
                    point_type: p.point_type,
                    point_attributes: Vec::new(),
                },
            )?);
            total.set(p.points.max(1));
            bar.set("assembling", 0, total.get());
            Ok(())
        },
        |p| {
            let mut s = out.borrow_mut();
            s.as_mut().expect("started").push(&StreamPiece {
                spheres: p.points,
                parent: p.parent,
                colors: p.colors,
                point_type: p.point_type,
                roots: p.roots,
                attributes: &[],
            })?;
            done += p.points.len() as u64;
            bar.set("assembling", done, total.get());
            Ok(())
        },
    )?;
    out.take().expect("started").finish()?;
    drop(bar);
    eprintln!(
        "gtubes: wrote {} ({} points, {} links, {} lines) in {:.2} s",
        a.output.display(),
        plan.points,
        plan.points - plan.roots,
        plan.roots,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `generate -o X.gtubes` streams; its file is the one `save` writes of the set generated
    /// in memory, byte for byte, for the flow fields (the tornado's lines stop early and are
    /// dropped; radius by speed and constant) and the bundle, in many pieces.
    #[test]
    fn streamed_generation_writes_the_saved_file() {
        let d = std::env::temp_dir().join(format!("gtubes-genstream-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let flow = |f: Field, r: Option<RadiusRule>| {
            let mut p = FlowParams::new(f);
            p.steps = 50;
            p = p.with_links(3000);
            p.seed = 9;
            if let Some(r) = r {
                p.radius = r;
            }
            Generator::Flow(f, p)
        };
        let jobs = [
            flow(Field::Tornado, None),
            flow(Field::Abc, Some(RadiusRule::Constant(0.02))),
            flow(Field::DoubleGyre, None),
            Generator::Bundle(BundleParams {
                lines: 70,
                points_per_line: 33,
                seed: 4,
                ..BundleParams::default()
            }),
        ];
        for (k, job) in jobs.iter().enumerate() {
            let (a, b) = (
                d.join(format!("a{k}.gtubes")),
                d.join(format!("b{k}.gtubes")),
            );
            let plan = stream_to(&a, job, 500).unwrap();
            let g = match job {
                Generator::Bundle(p) => gtubes_gen::dti_bundle(p).unwrap(),
                Generator::Flow(f, p) => gtubes_gen::flow_lines(*f, p).unwrap(),
            };
            assert_eq!(plan.points as usize, g.tubes.len());
            gtubes_formats::save(&b, &loaded_of(g)).unwrap();
            let (fa, fb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
            assert!(fa == fb, "job {k}: the streamed file differs");
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
