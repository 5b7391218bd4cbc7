//! The peer benchmarks' binary `.tubes` (see `peer.rs`): magic `TUBEPTS1`, `u64` count, then
//! per point `f32 x, y, z, radius` and `i32 parent` (-1 for none), little-endian, no padding.

use std::io::{self, Write};

use gtubes_tubes::NO_PARENT;

use crate::peer::TUBES_MAGIC;
use crate::Loaded;

/// The caller has checked that the point count fits in `i32`.
pub(crate) fn write_tubes(w: &mut dyn Write, data: &Loaded) -> io::Result<()> {
    let t = &data.tubes;
    w.write_all(TUBES_MAGIC)?;
    w.write_all(&(t.points().len() as u64).to_le_bytes())?;
    let mut buf = Vec::with_capacity(20 * 4096);
    for (ps, parents) in t.points().chunks(4096).zip(t.parent().chunks(4096)) {
        buf.clear();
        for (p, &parent) in ps.iter().zip(parents) {
            for v in [p.center.x, p.center.y, p.center.z, p.radius] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
            let parent = if parent == NO_PARENT {
                -1
            } else {
                parent as i32
            };
            buf.extend_from_slice(&parent.to_le_bytes());
        }
        w.write_all(&buf)?;
    }
    Ok(())
}
