//! `gtubes convert IN OUT`: between formats, keeping the attributes where the target can.

use anyhow::Result;
use gtubes_request::{Overrides, Request};

use crate::flags::ConvertArgs;
use crate::job;

pub fn run(a: &ConvertArgs) -> Result<()> {
    let o = Overrides {
        style: crate::request::style(&a.style, &crate::request::given(&a.input, &a.explicit)),
        ..Default::default()
    };
    let req = crate::request::open(&a.input, &o)?;
    let loaded = if req.scene_file.is_some() {
        // A scene merges and styles its files: what is written is the merged tube set.
        gtubes_formats::Loaded::from_tubes(req.load(&job::Stderr)?.tubes)
    } else {
        convert_one(&req, a)?
    };
    for w in gtubes_formats::save_warnings(a.output_path(), &loaded) {
        eprintln!("gtubes: note: {w}");
    }
    gtubes_formats::save(a.output_path(), &loaded)?;
    Ok(())
}

/// One data file, styled by the flags, with its attributes kept unless type selection
/// renumbers the points.
fn convert_one(req: &Request, a: &ConvertArgs) -> Result<gtubes_formats::Loaded> {
    let style = &req.data[0].style;
    let mut loaded = gtubes_request::sample::load_sampled(&a.input, style, &job::Stderr)?;
    if style.changes_anything() {
        if style.types.is_some() {
            // Type selection renumbers points, so attributes and lines no longer line up.
            eprintln!("gtubes: note: --types drops attributes and per-point types from the output");
            let tubes = gtubes_request::style::apply(loaded, style, &job::Stderr)?;
            loaded = gtubes_formats::Loaded::from_tubes(tubes);
        } else {
            let radius_given = style.radius.is_some() || style.radius_by.is_some();
            let base = loaded.clone();
            loaded.tubes = gtubes_request::style::apply(base, style, &job::Stderr)?;
            loaded.radius_is_default &= !radius_given;
        }
    }
    Ok(loaded)
}
