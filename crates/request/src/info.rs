//! What `gtubes info` reports about a tube set and the file it came from, as JSON: the one
//! description the command line's `info --json` prints and the Python binding's `Scene.info()`
//! returns, so the two have the same keys.
//!
//! - [`summary`]: counts, bounds, radii, memory and opacity of the tube set as rendered;
//! - [`FileInfo`] ([`describe`]): what a data file holds besides the geometry (lines,
//!   attributes, SWC types, the streamline header), added by [`FileInfo::add_to`].

use gtubes_formats::{Header, Loaded, Per};
use gtubes_scene::MemoryReport;
use gtubes_tubes::TubeSet;
use serde_json::{json, Value};

/// The keys of `gtubes info --json` that describe the tube set: `input`, the counts, `bounds`
/// (`null` when empty), the radius range, the memory of the built scene (`mem`) and the
/// per-point opacity range (`null` when opaque), and `layout`: `"f32"`, the layout `mem` is of
/// (`gtubes info --bvh --layout compact` overwrites it; [`summary_unbuilt`] sets `null`).
pub fn summary(input: &str, tubes: &TubeSet, mem: &MemoryReport) -> Value {
    summary_of(input, &tubes.stats(), opacity_range(tubes), mem)
}

/// [`summary`] from the tubes' figures and opacity range.
pub fn summary_of(
    input: &str,
    s: &gtubes_tubes::TubeStats,
    opacity: Option<(f32, f32)>,
    mem: &MemoryReport,
) -> Value {
    let b = s.bounds;
    let bounds = if b.is_empty() {
        json!(null)
    } else {
        json!({"min": [b.min.x, b.min.y, b.min.z], "max": [b.max.x, b.max.y, b.max.z]})
    };
    json!({
        "input": input,
        "points": s.points, "links": s.links, "roots": s.roots, "bifurcations": s.bifurcations,
        "cylinders": s.cylinders, "cones": s.cones, "degenerate": s.degenerate,
        "bounds": bounds, "radius_min": s.radius_min, "radius_max": s.radius_max,
        "geometry_bytes": mem.geometry, "bvh_bytes": mem.bvh, "attribute_bytes": mem.attributes,
        "bytes_per_link": mem.bytes_per_link(),
        "opacity_min": opacity.map(|o| o.0), "opacity_max": opacity.map(|o| o.1),
        // The layout `mem` describes: this is the f32 scene's; the compact one overwrites it.
        "layout": "f32",
    })
}

/// [`summary`] without a BVH build: the memory of the scene as
/// `gtubes_scene::Scene::memory_unbuilt` gives it, `bvh_bytes` and `bytes_per_link` `null`.
pub fn summary_unbuilt(input: &str, tubes: &TubeSet) -> Value {
    let mem = gtubes_scene::Scene::memory_unbuilt(tubes, &gtubes_scene::SceneOptions::default());
    let mut v = summary(input, tubes, &mem);
    v["bvh_bytes"] = json!(null);
    v["bytes_per_link"] = json!(null);
    v["layout"] = json!(null);
    v
}

/// The smallest and largest per-point opacity, or `None` (no per-point opacity: opaque).
pub fn opacity_range(tubes: &TubeSet) -> Option<(f32, f32)> {
    tubes
        .opacity()
        .iter()
        .fold(None, |r: Option<(f32, f32)>, &v| {
            Some(r.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))))
        })
}

/// What a data file holds besides the geometry.
#[derive(Clone, Debug)]
pub struct FileInfo {
    /// Streamlines or trees.
    pub lines: usize,
    /// The attributes, in file order.
    pub attributes: Vec<AttrInfo>,
    /// (SWC type, points), by type.
    pub types: Vec<(i32, usize)>,
    /// The streamline header as JSON (`null` for formats without one).
    pub header: Value,
}

/// One attribute of a data file.
#[derive(Clone, Debug)]
pub struct AttrInfo {
    /// Its name.
    pub name: String,
    /// `point` or `line`.
    pub per: &'static str,
    /// Values per tuple.
    pub components: usize,
    /// The type the file stored (TRX member types; `float32` for .trk and as held otherwise).
    pub dtype: String,
    /// Smallest and largest finite value, if any.
    pub range: Option<(f32, f32)>,
}

impl AttrInfo {
    /// As `info --json` lists it.
    pub fn json(&self) -> Value {
        json!({
            "name": self.name, "per": self.per, "components": self.components,
            "type": self.dtype,
            "min": self.range.map(|r| shortest(r.0)), "max": self.range.map(|r| shortest(r.1)),
        })
    }

    /// As `info` prints it: `fa  (float32, per point)  0.1 .. 0.9`.
    pub fn text(&self) -> String {
        let range = self
            .range
            .map_or("no finite value".to_string(), |(lo, hi)| {
                format!("{lo} .. {hi}")
            });
        let ty = if self.components == 1 {
            self.dtype.clone()
        } else {
            format!("{} x{}", self.dtype, self.components)
        };
        format!("{}  ({ty}, per {})  {range}", self.name, self.per)
    }
}

impl FileInfo {
    /// Adds the keys `lines`, `attributes`, `swc_types` and `header` to `v` (an object).
    pub fn add_to(&self, v: &mut Value) {
        v["lines"] = json!(self.lines);
        v["attributes"] = json!(self
            .attributes
            .iter()
            .map(AttrInfo::json)
            .collect::<Vec<_>>());
        v["swc_types"] = json!(self
            .types
            .iter()
            .map(|&(t, n)| json!({"type": t, "name": type_name(t), "points": n}))
            .collect::<Vec<_>>());
        v["header"] = self.header.clone();
    }
}

/// [`describe`] of a `.gtubes` file used in place: what [`describe`] of the file as loaded
/// gives, from the mapped arrays (each pass releasing the pages it has read).
pub fn describe_mapped(m: &gtubes_formats::MappedNative) -> FileInfo {
    let attributes = m
        .attributes()
        .iter()
        .map(|a| {
            let mut range: Option<(f32, f32)> = None;
            for run in a.values.chunks(gtubes_tubes::STATS_RUN) {
                run.iter()
                    .for_each(|&v| gtubes_formats::widen(&mut range, v));
                m.release();
            }
            AttrInfo {
                name: a.name.to_string(),
                per: per_name(a.per),
                components: a.components,
                dtype: "float32".into(),
                range,
            }
        })
        .collect();
    let mut types = std::collections::BTreeMap::new();
    for run in m.point_type().chunks(gtubes_tubes::STATS_RUN) {
        for &t in run {
            *types.entry(t).or_insert(0usize) += 1;
        }
        m.release();
    }
    FileInfo {
        lines: m.lines(),
        attributes,
        types: types.into_iter().collect(),
        header: json!(null),
    }
}

/// `point` or `line`, as `info --json` names what an attribute belongs to.
pub fn per_name(per: Per) -> &'static str {
    match per {
        Per::Point => "point",
        Per::Line => "line",
    }
}

/// What `l` holds besides the geometry.
pub fn describe(l: &Loaded) -> FileInfo {
    let stored = |i: usize| match &l.header {
        Some(Header::Trx(h)) => h.arrays.get(i).map(|a| a.1.clone()),
        _ => None,
    };
    let attributes = l
        .attributes
        .iter()
        .enumerate()
        .map(|(i, at)| AttrInfo {
            name: at.name.clone(),
            per: per_name(at.per),
            components: at.components,
            dtype: stored(i).unwrap_or_else(|| "float32".into()),
            range: at.range(),
        })
        .collect();
    let mut types = std::collections::BTreeMap::new();
    for &t in &l.point_type {
        *types.entry(t).or_insert(0usize) += 1;
    }
    FileInfo {
        lines: l.lines.len(),
        attributes,
        types: types.into_iter().collect(),
        header: header_json(l.header.as_ref()),
    }
}

/// A streamline header as `info --json` lists it (`null` for none).
pub fn header_json(header: Option<&Header>) -> Value {
    match header {
        Some(Header::Trk(h)) => json!({
            "format": "trk", "version": h.version, "n_count": h.n_count,
            "byte_order": if h.big_endian { "big" } else { "little" },
            "dims": h.dims, "voxel_size": h.voxel_size, "voxel_order": h.voxel_order,
            "vox_to_ras": h.vox_to_ras, "vox_to_ras_recorded": h.vox_to_ras_recorded,
        }),
        Some(Header::Tck(h)) => json!({
            "format": "tck", "datatype": h.datatype, "count": h.count,
            "fields": h.fields.iter().map(|(k, v)| json!([k, v])).collect::<Vec<_>>(),
        }),
        Some(Header::Trx(h)) => json!({
            "format": "trx", "dimensions": h.dimensions, "voxel_to_rasmm": h.voxel_to_rasmm,
            "positions": h.positions, "offsets": h.offsets,
        }),
        _ => json!(null),
    }
}

/// `v` as the f64 with the same shortest decimal (0.8, not 0.800000011920929), for JSON.
fn shortest(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// The SWC convention's name of a type (NeuroMorpho / NEURON).
pub fn type_name(t: i32) -> &'static str {
    match t {
        0 => "undefined",
        1 => "soma",
        2 => "axon",
        3 => "basal dendrite",
        4 => "apical dendrite",
        _ => "custom",
    }
}

/// The compact layout's figures as `info --json` and `bench --json` report them: the snap
/// and the encoding's counts.
pub fn compact_json(
    snap: &gtubes_scene::SnapReport,
    stats: &gtubes_scene::CompactStats,
) -> serde_json::Map<String, Value> {
    let v = json!({
        "snap_step": snap.step,
        "snap_ulp": snap.ulp,
        "snap_max_displacement": snap.max_displacement,
        "compact_nodes": stats.nodes,
        "compact_wide_blocks": stats.wide_blocks,
        "compact_explicit_predecessors": stats.explicit_predecessors,
        "compact_near_predecessors": stats.near_predecessors,
        "compact_short_predecessors": stats.short_predecessors,
    });
    match v {
        Value::Object(m) => m,
        _ => unreachable!("a JSON object"),
    }
}

/// [`compact_json`] of a compact scene's figures, or its keys with `null` values for a scene
/// in the `f32` layout (`bench --json` reports the same keys for both).
pub fn compact_json_or_null(
    compact: Option<(gtubes_scene::SnapReport, gtubes_scene::CompactStats)>,
) -> serde_json::Map<String, Value> {
    match compact {
        Some((s, c)) => compact_json(&s, &c),
        None => compact_json(&Default::default(), &Default::default())
            .into_iter()
            .map(|(k, _)| (k, Value::Null))
            .collect(),
    }
}

/// The compact layout in one line of `info` and `bench`: the grid, the blocks kept in `f32`
/// and how the predecessors that are not the previous slot are stored.
pub fn compact_line(snap: &gtubes_scene::SnapReport, stats: &gtubes_scene::CompactStats) -> String {
    format!(
        "points snapped to a grid of step {:e} ({} ulps of the largest coordinate), largest \
         move {:e}; {} of {} point blocks in f32; predecessors: {} near ({} in 1 byte, {} in \
         2), {} explicit",
        snap.step,
        snap.step / snap.ulp,
        snap.max_displacement,
        stats.wide_blocks,
        stats.blocks,
        stats.near_predecessors,
        stats.short_predecessors,
        stats.near_predecessors - stats.short_predecessors,
        stats.explicit_predecessors
    )
}
