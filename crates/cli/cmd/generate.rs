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

pub fn generate(a: &GenerateArgs) -> Result<()> {
    let t0 = Instant::now();
    let g = if a.kind == "bundle" {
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
        gtubes_gen::dti_bundle(&p)?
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
        gtubes_gen::flow_lines(field, &p)?
    };
    let loaded = Loaded {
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
    };
    save(&a.output, &loaded, t0)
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
    let native = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gtubes"));
    if native {
        return assemble_to_file(a, &bases, side, t0);
    }
    let out = gtubes_gen::assemble_typed(&bases, a.count, side, a.seed)?;
    let loaded = Loaded {
        point_type: out.point_type,
        ..Loaded::from_tubes(out.tubes)
    };
    save(&a.output, &loaded, t0)
}

/// Points per piece of a streamed assembly (~64 MB of arrays).
const PIECE_POINTS: usize = 2 << 20;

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
