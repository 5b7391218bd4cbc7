//! Prebuilt scenes (`.gtscene`, `gtubes build`): the built [`Scene`] of a request's tubes
//! saved with what the front ends need besides it: the `info --json` description of the
//! input (so `gtubes info` answers from the file), the build options, and what the camera fit
//! reads of the tubes (their outline in input order and their centroid), so that rendering the
//! scene file gives the image rendering the input gives, bit for bit.
//!
//! The metadata is JSON in the file's metadata section: `{"format": "gtscene", "source":
//! INPUT, "info": {...}, "build": {...}, "centroid": [x, y, z] | null}`.

use std::path::Path;

use gtubes_formats::{MappedColors, MappedNative};
use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_render::Fit;
use gtubes_scene::{CompactScene, LinkColors, LinkInput, PartFile, Scene, SceneExtras, SceneFile};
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

/// What the metadata describes of the tubes a scene is built from: their figures, opacity
/// range, centroid and outline, from a [`TubeSet`] or a mapped file.
struct Described {
    stats: gtubes_tubes::TubeStats,
    opacity: Option<(f32, f32)>,
    centroid: Option<[f64; 3]>,
    outline: Vec<Sphere>,
}

impl Described {
    fn of(tubes: &TubeSet) -> Described {
        Described::of_arrays(
            tubes.points(),
            tubes.parent(),
            crate::info::opacity_range(tubes),
            &|| {},
        )
    }

    /// Each pass calls `consumed` after each run of points it has read.
    fn of_arrays(
        points: &[Sphere],
        parent: &[u32],
        opacity: Option<(f32, f32)>,
        consumed: &dyn Fn(),
    ) -> Described {
        Described {
            stats: gtubes_tubes::TubeStats::of(points, parent, consumed),
            opacity,
            centroid: crate::camera::centroid_of(points, consumed),
            outline: Fit::outline_with(points, consumed)
                .into_iter()
                .map(|(c, r)| {
                    Sphere::new(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32), r as f32)
                })
                .collect(),
        }
    }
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
    let d = Described::of(tubes);
    extras_of(input, &d, file, memory, opts, width, nodes, buckets)
}

#[allow(clippy::too_many_arguments)]
fn extras_of(
    input: &str,
    d: &Described,
    file: Option<&FileInfo>,
    memory: &gtubes_scene::MemoryReport,
    opts: &gtubes_scene::SceneOptions,
    width: usize,
    nodes: usize,
    buckets: Option<usize>,
) -> SceneExtras {
    let mut info = crate::info::summary_of(input, &d.stats, d.opacity, memory);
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
        "centroid": d.centroid,
    });
    SceneExtras {
        meta: serde_json::to_vec(&meta).expect("JSON of plain values"),
        outline: d.outline.clone(),
    }
}

/// The memory of the `f32` scene of a mapped file before the build, as
/// `gtubes_scene::Scene::memory_unbuilt` gives it for the file as loaded (a `.gtubes` has no
/// opacities or material ids): what `--layout auto` decides by.
pub fn mapped_unbuilt(m: &MappedNative) -> gtubes_scene::MemoryReport {
    let n = m.points();
    gtubes_scene::MemoryReport {
        geometry: n * (std::mem::size_of::<Sphere>() + 4),
        bvh: 0,
        attributes: if m.colors().is_empty() { 0 } else { n * 4 },
        links: n - m.lines(),
    }
}

/// [`build_bucketed`] of a `.gtubes` file used in place ([`MappedNative`], opened by
/// `crate::Request::open_mapped`): the same file, bit for bit, as [`build_bucketed`] of the
/// request's tubes loaded from it, without the 20 B per point the loaded arrays take. The
/// passes over the map drop the pages they have read from the process as they go
/// ([`MappedNative::release`]), so the resident set holds the build's working memory and what
/// it reads at the moment, not the file.
pub fn build_mapped(
    path: &Path,
    input: &str,
    m: &MappedNative,
    opts: &gtubes_scene::SceneOptions,
    bucket_links: usize,
    compact: bool,
    progress: &(dyn Fn(gtubes_scene::BuildStage, u64, u64) + Sync),
) -> Result<gtubes_scene::BucketedBuild, RequestError> {
    let file = crate::info::describe_mapped(m);
    build_in_place(path, input, m, &file, opts, bucket_links, compact, progress)
}

/// An input converted to a temporary `.gtubes` in pieces ([`convert`]), mapped and checked;
/// on Unix the file has no name from the moment it is created
/// (`gtubes_formats::NativeStream::create_unnamed`), elsewhere it is removed when this is
/// dropped.
pub struct Converted {
    /// The converted file, mapped.
    pub mapped: MappedNative,
    /// What the input holds besides the geometry, as `info` describes the loaded input.
    pub file: FileInfo,
    tmp: std::path::PathBuf,
}

impl Drop for Converted {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Converts `s` (with the request's constant `rule`, from `crate::Request::open_streamed`)
/// into a temporary `.gtubes` beside `output`, in pieces, so that [`build_converted`] builds
/// it in place with bounded memory whatever the input's size. The loader's warnings and its
/// note about default radii go to `report`; `progress(done, total)` hears of the bytes read.
pub fn convert(
    output: &Path,
    s: &gtubes_formats::StreamedInput,
    rule: &gtubes_formats::PointRule,
    report: &impl crate::Report,
    progress: &dyn Fn(u64, u64),
) -> Result<Converted, RequestError> {
    let dir = output
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(RequestError::Invalid(format!(
            "{}: cannot write: the directory {} does not exist",
            output.display(),
            dir.display()
        )));
    }
    let stem = output
        .file_name()
        .map_or("scene".into(), |f| f.to_string_lossy());
    let tmp = dir.join(format!(".{stem}.input-{}.gtubes", std::process::id()));
    // On Unix the file written has no name (it is removed as soon as it is open), so nothing
    // is left behind however the build ends (an error, Ctrl-C, a kill), during the conversion
    // as after it; elsewhere dropping the `Converted` removes it.
    let (streamed, mapped) = s.convert(&tmp, rule, progress)?;
    for w in &streamed.warnings {
        report.warning(w);
    }
    if let Some(name) = &streamed.radius_from {
        report.note(&format!("radius from the point array `{name}`"));
    }
    if let Some(r) = streamed.default_radius {
        report.note(&format!(
            "the input has no radii; using {r} (set --radius R or --radius-by ATTR)"
        ));
    }
    let attributes = streamed
        .attributes
        .iter()
        .map(|a| crate::info::AttrInfo {
            name: a.name.clone(),
            per: crate::info::per_name(a.per),
            components: a.components,
            dtype: "float32".into(),
            range: a.range,
        })
        .collect();
    let file = FileInfo {
        lines: streamed.lines,
        attributes,
        types: streamed.types.clone(),
        header: crate::info::header_json(streamed.header.as_ref()),
    };
    Ok(Converted { mapped, file, tmp })
}

/// [`build_mapped`] of a [`Converted`] input: the file [`build_bucketed`] of the loaded,
/// styled input writes, bit for bit (the metadata describes the input, not the temporary
/// file).
pub fn build_converted(
    path: &Path,
    input: &str,
    c: &Converted,
    opts: &gtubes_scene::SceneOptions,
    bucket_links: usize,
    compact: bool,
    progress: &(dyn Fn(gtubes_scene::BuildStage, u64, u64) + Sync),
) -> Result<gtubes_scene::BucketedBuild, RequestError> {
    build_in_place(
        path,
        input,
        &c.mapped,
        &c.file,
        opts,
        bucket_links,
        compact,
        progress,
    )
}

/// The bucketed build of the mapped `m`, described as `file`.
#[allow(clippy::too_many_arguments)]
fn build_in_place(
    path: &Path,
    input: &str,
    m: &MappedNative,
    file: &FileInfo,
    opts: &gtubes_scene::SceneOptions,
    bucket_links: usize,
    compact: bool,
    progress: &(dyn Fn(gtubes_scene::BuildStage, u64, u64) + Sync),
) -> Result<gtubes_scene::BucketedBuild, RequestError> {
    let release = || m.release();
    let d = Described::of_arrays(m.spheres(), m.parent(), None, &release);
    let ex = |b: &gtubes_scene::BucketedBuild| {
        extras_of(
            input,
            &d,
            Some(file),
            &b.memory,
            opts,
            b.width,
            b.nodes,
            Some(b.buckets),
        )
    };
    let colors = match m.colors() {
        MappedColors::None => LinkColors::Linear(&[]),
        MappedColors::Linear(c) => LinkColors::Linear(c),
        MappedColors::Bytes(c) => LinkColors::Bytes(c),
    };
    let links = LinkInput {
        points: m.spheres(),
        parent: m.parent(),
        colors,
        opacity: &[],
        material: &[],
        release: Some(&release),
    };
    let r = if compact {
        CompactScene::build_bucketed(&links, opts, bucket_links, path, ex, progress)
    } else {
        Scene::build_bucketed(&links, opts, bucket_links, path, ex, progress)
    };
    m.release();
    r.map_err(|e| RequestError::Invalid(e.to_string()))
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
        for (k, v) in crate::info::compact_json(&s, &st) {
            info[k] = v;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The mapped build (`build_mapped`, the `.gtubes` used in place) writes the file the
    /// loaded build writes (`build_bucketed` of the loaded tubes, with the loaded file's
    /// description), byte for byte, in both layouts, on test scenes with colours, attributes
    /// and SWC types, and with predecessors that come after their points (the cycle walk).
    #[test]
    fn mapped_build_writes_the_loaded_build_bit_for_bit() {
        let d = std::env::temp_dir().join(format!("gtubes-mapped-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let trk = gtubes_formats::load(&root.join("tests/data/trk/nibabel_complex.trk")).unwrap();
        let (neuron, types) = gtubes_gen::demo_neuron_typed(3);
        let n = neuron.len();
        let colored = neuron
            .clone()
            .with_colors((0..n).map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.2]).collect())
            .unwrap();
        let mut typed = gtubes_formats::Loaded::from_tubes(colored);
        typed.point_type = types;
        // A chain whose predecessors follow their points.
        let m = 500;
        let pts = (0..m)
            .map(|i| Sphere::new(Vec3::new(i as f32, (i % 5) as f32, 0.0), 0.3))
            .collect();
        let parent: Vec<i64> = (0..m as i64)
            .map(|i| if i + 1 < m as i64 { i + 1 } else { -1 })
            .collect();
        let backwards = gtubes_formats::Loaded::from_tubes(TubeSet::new(pts, &parent).unwrap());
        let opts = gtubes_scene::SceneOptions::default();
        let none = |_: gtubes_scene::BuildStage, _: u64, _: u64| {};
        for (k, l) in [trk, typed, backwards].into_iter().enumerate() {
            let src = d.join(format!("s{k}.gtubes"));
            gtubes_formats::save(&src, &l).unwrap();
            let input = src.to_str().unwrap();
            let loaded = gtubes_formats::load(&src).unwrap();
            let file = crate::info::describe(&loaded);
            let req = crate::Request::for_input(input);
            let mapped = req.open_mapped(&crate::Quiet).unwrap().expect("mapped");
            for compact in [false, true] {
                let (a, b) = (d.join("a.gtscene"), d.join("b.gtscene"));
                let ba = build_bucketed(
                    &a,
                    input,
                    &loaded.tubes,
                    Some(&file),
                    &opts,
                    64,
                    compact,
                    &none,
                )
                .unwrap();
                let bb = build_mapped(&b, input, &mapped, &opts, 64, compact, &none).unwrap();
                assert!(k != 1 || ba.buckets > 5, "{} buckets", ba.buckets);
                assert_eq!(ba.buckets, bb.buckets);
                let (fa, fb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
                assert!(fa == fb, "scene {k} compact {compact}: the files differ");
                let p = open(&b).unwrap();
                assert_eq!(p.info["points"], json!(loaded.tubes.len()));
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    /// The converted build (`convert` + `build_converted`, a `.tck`, `.trk`, `.trx` or `.vtk`
    /// (their attributes described in the metadata), `.swc` (its types), `.tubes` or `.txt`
    /// written to a
    /// temporary `.gtubes` in pieces and built in place) writes the file the loaded build of
    /// the styled input writes, byte for byte, in both layouts, with default radii, with
    /// `--radius` and `--color`, and with `--radius-scale`; the temporary file is gone after.
    #[test]
    fn converted_build_writes_the_loaded_build_bit_for_bit() {
        let d = std::env::temp_dir().join(format!("gtubes-converted-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let opts = gtubes_scene::SceneOptions::default();
        let none = |_: gtubes_scene::BuildStage, _: u64, _: u64| {};
        let inputs = [
            "tests/data/tck/mrtrix_test_data_tracks.tck",
            "tests/data/trk/dipy_tracks300.trk",
            "tests/data/trk/nibabel_complex.trk",
            "tests/data/trx/derived_trxpy_nibabel_complex_f16_u64.trx",
            "tests/data/tck/nibabel_matlab_nan.tck",
            "tests/data/peers/stream_2k.tubes",
            "tests/data/vtk/derived_vtk9_v51_binary_mrtrix_tracks.vtk",
            "tests/data/vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk",
            "tests/data/swc/neurom_Neuron_missing_parents.swc",
            "tests/data/peers/y_branch.txt",
        ];
        let mut compared = 0;
        for rel in inputs {
            let input = root.join(rel);
            let input = input.to_str().unwrap();
            for k in 0..3 {
                let mut req = crate::Request::for_input(input);
                let st = &mut req.data[0].style;
                match k {
                    1 => (st.radius, st.color) = (Some(0.3), Some([0.8, 0.1, 0.3])),
                    2 => st.radius_scale = 2.5,
                    _ => {}
                }
                let loaded = req.load(&crate::Quiet).unwrap();
                let file = crate::info::describe(&gtubes_formats::load(Path::new(input)).unwrap());
                let (s, rule) = req.open_streamed().unwrap().expect("streamable");
                let c =
                    convert(&d.join("b.gtscene"), &s, &rule, &crate::Quiet, &|_, _| {}).unwrap();
                let tmp = c.tmp.clone();
                assert!(!tmp.exists() || cfg!(not(unix)), "the file has no name");
                for compact in [false, true] {
                    let (a, b) = (d.join("a.gtscene"), d.join("b.gtscene"));
                    let ba = build_bucketed(
                        &a,
                        input,
                        &loaded.tubes,
                        Some(&file),
                        &opts,
                        64,
                        compact,
                        &none,
                    )
                    .unwrap();
                    let bb = build_converted(&b, input, &c, &opts, 64, compact, &none).unwrap();
                    assert_eq!(ba.buckets, bb.buckets);
                    let (fa, fb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
                    assert!(
                        fa == fb,
                        "{rel} style {k} compact {compact}: the files differ"
                    );
                    compared += 1;
                }
                drop(c);
                assert!(!tmp.exists(), "the temporary input is removed");
                assert!(std::fs::read_dir(&d).unwrap().all(|e| !e
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with('.')));
            }
        }
        assert_eq!(compared, 60);
        // A rule that needs the whole file is not streamed.
        let mut req = crate::Request::for_input(inputs[0]);
        req.data[0].style.color_by = Some("length".into());
        assert!(req.open_streamed().unwrap().is_none());
        let _ = std::fs::remove_dir_all(&d);
    }
}
