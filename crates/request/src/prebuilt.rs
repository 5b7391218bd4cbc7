//! Prebuilt scenes (`.gtscene`, `gtubes build`): the built [`Scene`] of a request's tubes
//! saved with what the front ends need besides it: the `info --json` description of the
//! input (so `gtubes info` answers from the file), the build options, and what the camera fit
//! reads of the tubes (their outline in input order and their centroid), so that rendering the
//! scene file gives the image rendering the input gives, bit for bit.
//!
//! The metadata is JSON in the file's metadata section: `{"format": "gtscene", "source":
//! INPUT, "info": {...}, "build": {...}, "centroid": [x, y, z] | null}`.

use std::path::Path;

use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_render::Fit;
use gtubes_scene::{CompactScene, PartFile, Scene, SceneExtras, SceneFile};
use gtubes_tubes::TubeSet;
use serde_json::{json, Value};

use crate::info::FileInfo;
use crate::layout::TubeScene;
use crate::RequestError;

/// The file name extension of prebuilt scenes.
pub const EXTENSION: &str = "gtscene";

/// True when `input` names a prebuilt scene: a `.gtscene` name, or a file starting with the
/// scene magic.
pub fn is_prebuilt(input: &str) -> bool {
    let p = Path::new(input);
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(EXTENSION))
        || gtubes_scene::is_scene_file(p)
}

/// A scene read back from a `.gtscene`.
pub struct Prebuilt {
    /// The scene, its arrays mapped from the file, in the layout it was built in.
    pub scene: TubeScene,
    /// The `gtubes info --json` description of the input it was built from, with `input`
    /// naming the scene file, `source` the input and the scene's memory figures.
    pub info: Value,
    /// The tubes' outline (`Fit::outline` of the points in input order).
    pub outline: Vec<([f64; 3], f64)>,
    /// The centroid of the tubes' points.
    pub centroid: Option<[f64; 3]>,
}

/// Saves `scene`, built from `tubes` (the request's tubes for `input`), to `path`, with the
/// info description (`file`: what the data file holds besides the geometry, if it is one), in
/// the scene's layout.
pub fn save(
    path: &Path,
    input: &str,
    tubes: &TubeSet,
    file: Option<&FileInfo>,
    scene: &TubeScene,
    opts: &gtubes_scene::SceneOptions,
) -> Result<(), RequestError> {
    let r = match scene {
        TubeScene::F32(scene) => {
            let extras = extras(
                input,
                tubes,
                file,
                &scene.memory(),
                opts,
                scene.bvh_width(),
                scene.bvh_nodes(),
                None,
            );
            scene.save(path, &extras)
        }
        TubeScene::Compact(scene) => {
            let extras = extras(
                input,
                tubes,
                file,
                &scene.memory(),
                opts,
                8,
                scene.stats().nodes,
                None,
            );
            scene.save(path, &extras)
        }
    };
    r.map_err(|e| RequestError::Invalid(e.to_string()))
}

/// [`save`] with the bounded-memory build (`gtubes_scene::Scene::build_bucketed`, or
/// `CompactScene::build_bucketed` when `compact`): the scene of `tubes` built bucket by bucket,
/// at most `bucket_links` links a bucket, straight into `path`; `progress` hears of each step.
/// The metadata is that of [`save`] plus the bucket count.
#[allow(clippy::too_many_arguments)]
pub fn build_bucketed(
    path: &Path,
    input: &str,
    tubes: &TubeSet,
    file: Option<&FileInfo>,
    opts: &gtubes_scene::SceneOptions,
    bucket_links: usize,
    compact: bool,
    progress: &(dyn Fn(gtubes_scene::BuildStage, u64, u64) + Sync),
) -> Result<gtubes_scene::BucketedBuild, RequestError> {
    let ex = |b: &gtubes_scene::BucketedBuild| {
        extras(
            input,
            tubes,
            file,
            &b.memory,
            opts,
            b.width,
            b.nodes,
            Some(b.buckets),
        )
    };
    let links = tubes.into();
    if compact {
        CompactScene::build_bucketed(&links, opts, bucket_links, path, ex, progress)
    } else {
        Scene::build_bucketed(&links, opts, bucket_links, path, ex, progress)
    }
    .map_err(|e| RequestError::Invalid(e.to_string()))
}

#[allow(clippy::too_many_arguments)]
fn extras(
    input: &str,
    tubes: &TubeSet,
    file: Option<&FileInfo>,
    memory: &gtubes_scene::MemoryReport,
    opts: &gtubes_scene::SceneOptions,
    width: usize,
    nodes: usize,
    buckets: Option<usize>,
) -> SceneExtras {
    let mut info = crate::info::summary(input, tubes, memory);
    if let Some(f) = file {
        f.add_to(&mut info);
    }
    let build = &opts.bvh;
    let mut build = json!({
        "max_leaf": build.max_leaf, "traversal_cost": build.traversal_cost,
        "bins": build.bins, "width": width, "nodes": nodes,
    });
    if let Some(b) = buckets {
        build["buckets"] = json!(b);
    }
    let meta = json!({
        "format": "gtscene",
        "source": input,
        "info": info,
        "build": build,
        "centroid": crate::camera::centroid(tubes),
    });
    let outline = Fit::outline(tubes.points())
        .into_iter()
        .map(|(c, r)| Sphere::new(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32), r as f32))
        .collect();
    SceneExtras {
        meta: serde_json::to_vec(&meta).expect("JSON of plain values"),
        outline,
    }
}

/// A `.gtscene` opened with its header and metadata read, its arrays not yet touched: a
/// data-parallel rank reads its part of it (`gtubes_scene::SceneFile::part`).
pub struct PrebuiltFile {
    /// The mapped file, in its layout.
    pub file: PartFile,
    /// As [`Prebuilt::info`].
    pub info: Value,
    /// As [`Prebuilt::outline`].
    pub outline: Vec<([f64; 3], f64)>,
    /// As [`Prebuilt::centroid`].
    pub centroid: Option<[f64; 3]>,
}

/// Opens a `.gtscene` of either layout (memory-mapped: no parse, no build; see
/// `gtubes_scene::Scene::open` and `gtubes_scene::CompactScene::open` for what is checked).
pub fn open(path: &Path) -> Result<Prebuilt, RequestError> {
    let invalid = |e: gtubes_scene::SceneFileError| RequestError::Invalid(e.to_string());
    let version = gtubes_scene::scene_file_version(path).map_err(invalid)?;
    let (scene, mut meta) = if version == gtubes_scene::COMPACT_VERSION {
        let (s, e) = CompactScene::open(path).map_err(invalid)?;
        (TubeScene::Compact(s), read_meta(path, &e)?)
    } else {
        let f = SceneFile::open(path).map_err(invalid)?;
        let meta = read_meta(path, f.extras())?;
        let (s, _) = f.into_scene().map_err(invalid)?;
        (TubeScene::F32(s), meta)
    };
    // The layout and its figures from the scene itself, not the metadata.
    let info = &mut meta.info;
    let m = scene.memory();
    info["layout"] = json!(scene.layout().name());
    info["geometry_bytes"] = json!(m.geometry);
    info["bvh_bytes"] = json!(m.bvh);
    info["attribute_bytes"] = json!(m.attributes);
    info["bytes_per_link"] = json!(m.bytes_per_link());
    if let TubeScene::Compact(c) = &scene {
        let (s, st) = (c.snap(), c.stats());
        info["snap_step"] = json!(s.step);
        info["snap_ulp"] = json!(s.ulp);
        info["snap_max_displacement"] = json!(s.max_displacement);
        info["compact_wide_blocks"] = json!(st.wide_blocks);
        info["compact_explicit_predecessors"] = json!(st.explicit_predecessors);
    }
    Ok(Prebuilt {
        scene,
        info: meta.info,
        outline: meta.outline,
        centroid: meta.centroid,
    })
}

/// Opens a `.gtscene` of either layout for reading a part of it: the header, the section
/// table and the metadata are read and checked (and, for the compact layout, the tree and
/// the point blocks: `gtubes_scene::CompactFile`), nothing else.
pub fn open_file(path: &Path) -> Result<PrebuiltFile, RequestError> {
    let invalid = |e: gtubes_scene::SceneFileError| RequestError::Invalid(e.to_string());
    let file = PartFile::open(path).map_err(invalid)?;
    let meta = read_meta(path, file.extras())?;
    Ok(PrebuiltFile {
        file,
        info: meta.info,
        outline: meta.outline,
        centroid: meta.centroid,
    })
}

/// What the metadata section of a `.gtscene` holds for a caller.
struct Meta {
    info: Value,
    outline: Vec<([f64; 3], f64)>,
    centroid: Option<[f64; 3]>,
}

/// The metadata gtubes writes beside a scene, read back and checked.
fn read_meta(path: &Path, extras: &SceneExtras) -> Result<Meta, RequestError> {
    let bad = |m: &str| RequestError::Invalid(format!("{}: metadata: {m}", path.display()));
    let meta: Value = serde_json::from_slice(&extras.meta).map_err(|e| bad(&e.to_string()))?;
    if meta["format"] != json!("gtscene") || !meta["info"].is_object() {
        return Err(bad("not the metadata gtubes writes"));
    }
    let mut info = meta["info"].clone();
    info["source"] = meta["source"].clone();
    info["input"] = json!(path.display().to_string());
    info["build"] = meta["build"].clone();
    let centroid = match &meta["centroid"] {
        Value::Null => None,
        v => Some(serde_json::from_value::<[f64; 3]>(v.clone()).map_err(|e| bad(&e.to_string()))?),
    };
    let outline = extras
        .outline
        .iter()
        .map(|s| {
            let c = s.center;
            ([c.x as f64, c.y as f64, c.z as f64], s.radius as f64)
        })
        .collect();
    Ok(Meta {
        info,
        outline,
        centroid,
    })
}

impl Prebuilt {
    /// The bounds of the scene (the tubes' bounds, radii included).
    pub fn bounds(&self) -> Aabb {
        self.scene.bounds()
    }
}
