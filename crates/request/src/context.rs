//! Context beside the tubes: triangle meshes and clips ([`ContextSpec`]), their flag syntax,
//! and the hooks the loading path calls (load the meshes, fit the camera to them too, join
//! everything into a `gtubes_world::World`, give the meshes their materials).
//!
//! # `--mesh FILE[:KEY=VALUE,...]`
//!
//! A triangle mesh (`.obj`, `.ply`, `.stl`, `.gii`, `.vtk`) drawn beside the tubes, in the
//! same world units. Keys: `color=#RRGGBB` (sRGB; default the file's vertex colours, else light
//! grey), `opacity=A` in [0, 1] (default 1; below 1 the mesh is composited exactly with
//! transparent tubes), `material=diffuse|metal|plastic|glass|emissive` (path tracer; default
//! the render's material). The options start after the last `:` that is followed by `KEY=`.
//! Example: `--mesh navis_neuropil.obj:color=#8899aa,opacity=0.15`.
//!
//! # `--clip SHAPE:...[:OPTION...]`
//!
//! * `plane:X,Y,Z:NX,NY,NZ` removes the half-space the normal points into;
//! * `box:X0,Y0,Z0:X1,Y1,Z1` removes the inside of the axis-aligned box (corners in any order);
//! * `sphere:X,Y,Z:R` removes the inside of the sphere.
//!
//! Options, `:`-separated: `cap` (close the cut with the exact cross-section of the tubes;
//! default open, showing the far inner wall), `invert` (remove the outside instead: keep only
//! what is in the box or sphere, or behind the plane), `on=tubes|meshes|all|meshK[+meshJ...]`
//! (what it cuts, 0-based mesh indices in `--mesh` order; default `all`: the tubes, the meshes,
//! the volume and its slices; `on=volume` cuts the volume and its slices only).
//! Example: `--clip plane:0,0,20000:0,0,1:cap:on=tubes`.
//!
//! `--clip-shadows clipped|whole`: secondary rays (shadows, AO, bounces) see the clipped scene
//! (default) or the whole one.

use std::path::Path;

use gtubes_math::{Aabb, Vec3};
use gtubes_world::{Clip, ClipShape, ContextMesh, MeshLook, SecondaryRays, Targets, World};

use crate::{MaterialKind, MaterialSpec, Report, RequestError};

/// One context mesh as requested.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSpec {
    /// The file.
    pub path: String,
    /// Linear RGB; `None`: the file's vertex colours, or light grey.
    pub color: Option<[f32; 3]>,
    /// Opacity in [0, 1].
    pub opacity: f32,
    /// Path-tracer material kind; `None`: the render's material.
    pub material: Option<MaterialKind>,
}

impl MeshSpec {
    /// A mesh with every default.
    pub fn new(path: &str) -> MeshSpec {
        MeshSpec {
            path: path.to_string(),
            color: None,
            opacity: 1.0,
            material: None,
        }
    }
}

/// Meshes and clips beside the tubes (module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContextSpec {
    /// The meshes, in order (clips name them by index).
    pub meshes: Vec<MeshSpec>,
    /// The clips.
    pub clips: Vec<Clip>,
    /// What secondary rays see.
    pub secondary: SecondaryRays,
}

impl ContextSpec {
    /// No meshes and no clips: the front end renders the plain tube scene.
    pub fn is_empty(&self) -> bool {
        self.meshes.is_empty() && self.clips.is_empty()
    }

    /// Reads every mesh (warnings to `report`) and builds its BVH.
    pub fn load_meshes(&self, report: &impl Report) -> Result<Vec<ContextMesh>, RequestError> {
        self.meshes
            .iter()
            .map(|m| {
                let _stage = report.stage(format!("loading mesh {}", m.path));
                let data = gtubes_formats::load_mesh(Path::new(&m.path))?;
                for w in &data.warnings {
                    report.warning(w);
                }
                let look = MeshLook {
                    color: m.color,
                    opacity: m.opacity,
                };
                ContextMesh::new(&data, look)
                    .map_err(|e| RequestError::Invalid(format!("{}: {e}", m.path)))
            })
            .collect()
    }

    /// Joins the tube scene, the loaded meshes and the clips.
    pub fn world(
        &self,
        tubes: gtubes_scene::Scene,
        meshes: Vec<ContextMesh>,
    ) -> Result<World, RequestError> {
        World::new(tubes, meshes, self.clips.clone(), self.secondary)
            .map_err(|e| RequestError::Invalid(format!("--clip/--mesh: {e}")))
    }

    /// The render materials with the meshes' appended, in the world's id order (the tubes'
    /// `tube_materials` ids first, padded with `base`, then one per mesh).
    pub fn materials(
        &self,
        mut tubes: Vec<gtubes_render::Material>,
        tube_materials: u32,
        base: MaterialSpec,
    ) -> Vec<gtubes_render::Material> {
        tubes.resize(tube_materials as usize, base.material());
        tubes.extend(self.meshes.iter().map(|m| {
            MaterialSpec {
                kind: m.material.unwrap_or(base.kind),
                ..base
            }
            .material()
        }));
        tubes
    }
}

/// What the camera fit frames beside the tubes: the loaded meshes' box and corners, joined
/// with the volume's box when it is drawn, else its slices' pieces of it
/// ([`crate::volume::LoadedVolumeScene::fit_extent`]). Every front end fits with this.
pub fn fit_extent(
    meshes: &[ContextMesh],
    volume: Option<&crate::volume::LoadedVolumeScene>,
) -> (Aabb, Vec<([f64; 3], f64)>) {
    let mut bounds = mesh_bounds(meshes);
    let mut outline = mesh_outline(meshes);
    if let Some(v) = volume {
        let (b, o) = v.fit_extent();
        bounds = bounds.union(&b);
        outline.extend(o);
    }
    (bounds, outline)
}

/// The box of the loaded meshes (empty without any): the camera fit adds it to the tubes'.
pub fn mesh_bounds(meshes: &[ContextMesh]) -> Aabb {
    meshes.iter().fold(Aabb::EMPTY, |b, m| b.union(&m.bounds()))
}

/// The corners of the loaded meshes' boxes, as outline points (radius 0) for the tight camera
/// fit beside the tubes'.
pub fn mesh_outline(meshes: &[ContextMesh]) -> Vec<([f64; 3], f64)> {
    let mut out = Vec::with_capacity(8 * meshes.len());
    for m in meshes {
        let b = m.bounds();
        for k in 0..8 {
            let c =
                |axis: usize, lo: f32, hi: f32| f64::from(if k >> axis & 1 == 0 { lo } else { hi });
            out.push((
                [
                    c(0, b.min.x, b.max.x),
                    c(1, b.min.y, b.max.y),
                    c(2, b.min.z, b.max.z),
                ],
                0.0,
            ));
        }
    }
    out
}

/// Parses `FILE[:KEY=VALUE,...]` (module docs).
pub fn parse_mesh_spec(s: &str) -> Result<MeshSpec, String> {
    let (path, opts) = match s.rfind(':') {
        Some(i) if s[i + 1..].split(',').all(|kv| kv.contains('=')) && i + 1 < s.len() => {
            (&s[..i], Some(&s[i + 1..]))
        }
        _ => (s, None),
    };
    if path.is_empty() {
        return Err(format!("`{s}`: the mesh file is missing"));
    }
    let mut m = MeshSpec::new(path);
    for kv in opts.into_iter().flat_map(|o| o.split(',')) {
        let (k, v) = kv.split_once('=').expect("checked above");
        match k.trim() {
            "color" | "colour" => m.color = Some(parse_hex(v.trim())?),
            "opacity" => {
                m.opacity = crate::value::parse_unit(v.trim())
                    .map_err(|e| format!("`{s}`: opacity: {e}"))?
            }
            "material" => {
                m.material = Some(match v.trim() {
                    "diffuse" => MaterialKind::Diffuse,
                    "metal" => MaterialKind::Metal,
                    "plastic" => MaterialKind::Plastic,
                    "glass" => MaterialKind::Glass,
                    "emissive" => MaterialKind::Emissive,
                    o => return Err(format!("`{s}`: unknown material `{o}`")),
                })
            }
            o => {
                return Err(format!(
                    "`{s}`: unknown mesh option `{o}` (expected color, opacity or material)"
                ))
            }
        }
    }
    Ok(m)
}

/// `#RRGGBB` (sRGB) to linear RGB.
fn parse_hex(v: &str) -> Result<[f32; 3], String> {
    let h = v.strip_prefix('#').unwrap_or(v);
    if h.len() != 6 || !h.bytes().all(|c| c.is_ascii_hexdigit()) {
        return Err(format!("colour `{v}`: expected #RRGGBB"));
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).expect("hex digits");
    Ok([0, 2, 4].map(|i| gtubes_math::srgb::srgb8_to_linear(byte(i))))
}

fn vec3(t: &str, what: &str, s: &str) -> Result<Vec3, String> {
    crate::value::parse_vec3(t)
        .map(|v| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
        .map_err(|e| format!("`{s}`: {what}: {e}"))
}

/// Parses `plane:...`, `box:...` or `sphere:...` with options (module docs).
pub fn parse_clip_spec(s: &str) -> Result<Clip, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let need = |n: usize, form: &str| {
        if parts.len() < n {
            Err(format!("`{s}`: expected {form}"))
        } else {
            Ok(())
        }
    };
    let shape = match parts[0] {
        "plane" => {
            need(3, "plane:X,Y,Z:NX,NY,NZ")?;
            ClipShape::Plane {
                point: vec3(parts[1], "point", s)?,
                normal: vec3(parts[2], "normal", s)?,
            }
        }
        "box" => {
            need(3, "box:X0,Y0,Z0:X1,Y1,Z1")?;
            let (a, b) = (vec3(parts[1], "corner", s)?, vec3(parts[2], "corner", s)?);
            ClipShape::Box {
                min: a.min(b),
                max: a.max(b),
            }
        }
        "sphere" => {
            need(3, "sphere:X,Y,Z:R")?;
            ClipShape::Sphere {
                center: vec3(parts[1], "centre", s)?,
                radius: crate::value::parse_positive(parts[2])
                    .map_err(|e| format!("`{s}`: radius: {e}"))?,
            }
        }
        o => {
            return Err(format!(
                "`{s}`: unknown clip shape `{o}` (expected plane, box or sphere)"
            ))
        }
    };
    let mut clip = Clip {
        shape,
        invert: false,
        cap: false,
        targets: Targets::All,
    };
    for o in &parts[3..] {
        match *o {
            "cap" => clip.cap = true,
            "open" => clip.cap = false,
            "invert" => clip.invert = true,
            _ if o.starts_with("on=") => clip.targets = parse_targets(&o[3..], s)?,
            _ => {
                return Err(format!(
                    "`{s}`: unknown clip option `{o}` (expected cap, open, invert or on=...)"
                ))
            }
        }
    }
    clip.check().map_err(|e| format!("`{s}`: {e}"))?;
    Ok(clip)
}

/// `tubes`, `meshes`, `volume`, `all`, or `meshK[+meshJ...]`.
pub fn parse_targets(t: &str, s: &str) -> Result<Targets, String> {
    Ok(match t {
        "all" => Targets::All,
        "tubes" => Targets::Tubes,
        "meshes" => Targets::Meshes,
        "volume" => Targets::Volume,
        _ => Targets::Mesh(
            t.split('+')
                .map(|m| {
                    m.strip_prefix("mesh")
                        .and_then(|k| k.parse::<usize>().ok())
                        .ok_or_else(|| {
                            format!(
                                "`{s}`: on=`{t}`: expected tubes, meshes, volume, all or meshK[+meshJ...]"
                            )
                        })
                })
                .collect::<Result<_, _>>()?,
        ),
    })
}

/// `clipped` or `whole`.
pub fn parse_secondary(s: &str) -> Result<SecondaryRays, String> {
    match s {
        "clipped" => Ok(SecondaryRays::Clipped),
        "whole" => Ok(SecondaryRays::Whole),
        _ => Err(format!("`{s}`: expected clipped or whole")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_specs() {
        let m = parse_mesh_spec("a/b.obj:color=#ff0000,opacity=0.25,material=glass").unwrap();
        assert_eq!(m.path, "a/b.obj");
        assert_eq!(m.color, Some([1.0, 0.0, 0.0]));
        assert_eq!((m.opacity, m.material), (0.25, Some(MaterialKind::Glass)));
        assert_eq!(parse_mesh_spec("c:/x.ply").unwrap().path, "c:/x.ply");
        assert!(parse_mesh_spec("x.obj:opacity=2")
            .unwrap_err()
            .contains("opacity"));
        assert!(parse_mesh_spec("x.obj:shine=1")
            .unwrap_err()
            .contains("unknown mesh option"));
        assert!(parse_mesh_spec("x.obj:color=#12345")
            .unwrap_err()
            .contains("#RRGGBB"));
    }

    #[test]
    fn clip_specs() {
        let c = parse_clip_spec("plane:1,2,3:0,0,1:cap:on=tubes").unwrap();
        assert!(c.cap && !c.invert && c.targets == Targets::Tubes);
        assert_eq!(
            c.shape,
            ClipShape::Plane {
                point: Vec3::new(1.0, 2.0, 3.0),
                normal: Vec3::Z
            }
        );
        let b = parse_clip_spec("box:1,1,1:0,0,0:invert:on=mesh0+mesh2").unwrap();
        assert_eq!(
            b.shape,
            ClipShape::Box {
                min: Vec3::ZERO,
                max: Vec3::ONE
            }
        );
        assert_eq!(b.targets, Targets::Mesh(vec![0, 2]));
        let v = parse_clip_spec("plane:0,0,0:1,0,0:on=volume").unwrap();
        assert_eq!(v.targets, Targets::Volume);
        assert!(parse_clip_spec("sphere:0,0,0:-1").is_err());
        assert!(parse_clip_spec("plane:0,0,0:0,0,0")
            .unwrap_err()
            .contains("non-zero normal"));
        assert!(parse_clip_spec("cone:0,0,0:1")
            .unwrap_err()
            .contains("unknown clip shape"));
        assert!(parse_clip_spec("plane:0,0,0:0,0,1:on=mesh")
            .unwrap_err()
            .contains("meshK"));
    }
}
