//! SWC output: `id type x y z radius parent`, ids 1..N in point order, parent the parent's id
//! or -1. The type is the point's SWC type when the data has them, else 0 ("undefined" in the
//! SWC specification), since streamline data has no neuron compartments to claim.
//!
//! Numbers are the shortest decimals that read back as the same `f32` ([`push_f32`]), so
//! SWC -> SWC and anything -> SWC -> anything keep every coordinate and radius bit for bit.

use std::io::{self, Write};

use gtubes_tubes::NO_PARENT;

use super::{flush_big, push_f32};
use crate::Loaded;

pub(crate) fn write_swc(w: &mut dyn Write, data: &Loaded, lost: &[String]) -> io::Result<()> {
    use std::fmt::Write as _;
    let t = &data.tubes;
    let mut s = String::with_capacity(1 << 17);
    let _ = writeln!(
        s,
        "# written by gtubes-formats {}\n# {} points, {} trees",
        env!("CARGO_PKG_VERSION"),
        t.points().len(),
        data.lines.len()
    );
    if data.radius_is_default {
        s.push_str("# radii: the reader's default (the source file had none)\n");
    }
    for l in lost {
        let _ = writeln!(s, "# not kept: {l}");
    }
    s.push_str("# id type x y z radius parent\n");
    for (i, (p, &parent)) in t.points().iter().zip(t.parent()).enumerate() {
        let ty = data.point_type.get(i).copied().unwrap_or(0);
        let _ = write!(s, "{} {ty}", i + 1);
        for v in [p.center.x, p.center.y, p.center.z, p.radius] {
            s.push(' ');
            push_f32(&mut s, v);
        }
        if parent == NO_PARENT {
            s.push_str(" -1\n");
        } else {
            let _ = writeln!(s, " {}", parent as u64 + 1);
        }
        flush_big(w, &mut s)?;
    }
    w.write_all(s.as_bytes())
}
