//! `gtubes convert IN OUT`: between formats, keeping the attributes where the target can.

use anyhow::Result;

use crate::flags::ConvertArgs;
use crate::job;

pub fn run(a: &ConvertArgs) -> Result<()> {
    if let Some(sc) = crate::scenefile::open(&a.input)? {
        // A scene merges and styles its files: what is written is the merged tube set.
        let tubes = sc.load(&a.style, &a.explicit)?.tubes;
        let loaded = gtubes_formats::Loaded::from_tubes(tubes);
        for w in gtubes_formats::save_warnings(a.output_path(), &loaded) {
            eprintln!("gtubes: note: {w}");
        }
        gtubes_formats::save(a.output_path(), &loaded)?;
        return Ok(());
    }
    let mut loaded = job::load_raw(&a.input)?;
    let styled = a.style.changes_anything();
    if styled {
        if a.style.types.is_some() {
            // Type selection renumbers points, so attributes and lines no longer line up.
            eprintln!("gtubes: note: --types drops attributes and per-point types from the output");
            let tubes = crate::style::apply(loaded, &a.style)?;
            loaded = gtubes_formats::Loaded::from_tubes(tubes);
        } else {
            let radius_given = a.style.radius.is_some() || a.style.radius_by.is_some();
            let base = loaded.clone();
            loaded.tubes = crate::style::apply(base, &a.style)?;
            loaded.radius_is_default &= !radius_given;
        }
    }
    for w in gtubes_formats::save_warnings(a.output_path(), &loaded) {
        eprintln!("gtubes: note: {w}");
    }
    gtubes_formats::save(a.output_path(), &loaded)?;
    Ok(())
}
