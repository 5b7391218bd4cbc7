//! `--layout f32|compact|auto`: which memory layout the tube scene is built in.
//!
//! * `f32` (the default): [`gtubes_scene::Scene`], the exact input, ~34 bytes per link.
//! * `compact`: [`gtubes_scene::CompactScene`], ~14 bytes per link, the points snapped to a
//!   power-of-two grid (the step and the largest move are reported by `gtubes info` and
//!   `bench --json`).
//! * `auto`: compact when the `f32` scene would take more than [`AUTO_SHARE`] of the
//!   machine's physical memory, else `f32`.
//!
//! The choice is made once, at the build; front ends dispatch on [`TubeScene`] once per frame
//! (a `match` outside the per-ray loop), so each layout runs its own monomorphised renderer.

use gtubes_scene::{CompactScene, Scene, SceneOptions};
use gtubes_tubes::TubeSet;

use crate::RequestError;

/// Share of physical memory above which `auto` picks the compact layout.
pub const AUTO_SHARE: f64 = 0.7;

/// BVH bytes per link of the `f32` scene, for the estimate of `auto` (measured on the
/// peers' 1M-link scenes: 13-17 B).
const F32_BVH_PER_LINK: usize = 17;

/// The requested layout.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// The exact input in `f32`.
    #[default]
    F32,
    /// The compact exact layout of the snapped input.
    Compact,
    /// Compact when `f32` would not fit in [`AUTO_SHARE`] of physical memory.
    Auto,
}

impl Layout {
    /// The flag value.
    pub fn name(self) -> &'static str {
        match self {
            Layout::F32 => "f32",
            Layout::Compact => "compact",
            Layout::Auto => "auto",
        }
    }

    /// Whether `set` is built compact: `auto` compares the `f32` scene's estimated bytes
    /// with `AUTO_SHARE` of `physical` bytes (unknown: `f32`).
    pub fn is_compact(self, set: &TubeSet, physical: Option<u64>) -> bool {
        self.is_compact_for(
            &Scene::memory_unbuilt(set, &SceneOptions::default()),
            physical,
        )
    }

    /// [`Layout::is_compact`] from the unbuilt `f32` scene's memory `m`
    /// (`Scene::memory_unbuilt`, or `crate::prebuilt::mapped_unbuilt` for a mapped file).
    pub fn is_compact_for(self, m: &gtubes_scene::MemoryReport, physical: Option<u64>) -> bool {
        match self {
            Layout::F32 => false,
            Layout::Compact => true,
            Layout::Auto => {
                let bytes = m.geometry + m.attributes + m.links * F32_BVH_PER_LINK;
                physical.is_some_and(|p| bytes as f64 > AUTO_SHARE * p as f64)
            }
        }
    }
}

impl std::str::FromStr for Layout {
    type Err = String;
    fn from_str(s: &str) -> Result<Layout, String> {
        match s {
            "f32" => Ok(Layout::F32),
            "compact" => Ok(Layout::Compact),
            "auto" => Ok(Layout::Auto),
            _ => Err(format!("unknown layout '{s}' (f32, compact or auto)")),
        }
    }
}

/// The tube scene in the layout chosen.
pub enum TubeScene {
    /// [`Layout::F32`].
    F32(Scene),
    /// [`Layout::Compact`].
    Compact(CompactScene),
}

impl TubeScene {
    /// Builds `set` in `layout` (`auto` resolved against this machine's memory).
    pub fn build(set: &TubeSet, layout: Layout) -> Result<TubeScene, RequestError> {
        if layout.is_compact(set, physical_memory()) {
            CompactScene::build(set)
                .map(TubeScene::Compact)
                .map_err(|e| RequestError::Invalid(e.to_string()))
        } else {
            Ok(TubeScene::F32(Scene::build(set)))
        }
    }

    /// Bytes held, by kind.
    pub fn memory(&self) -> gtubes_scene::MemoryReport {
        match self {
            TubeScene::F32(s) => s.memory(),
            TubeScene::Compact(s) => s.memory(),
        }
    }

    /// Box of everything.
    pub fn bounds(&self) -> gtubes_math::Aabb {
        match self {
            TubeScene::F32(s) => s.bounds(),
            TubeScene::Compact(s) => s.bounds(),
        }
    }

    /// Number of control points.
    pub fn points(&self) -> usize {
        match self {
            TubeScene::F32(s) => s.points(),
            TubeScene::Compact(s) => s.points(),
        }
    }

    /// The layout built.
    pub fn layout(&self) -> Layout {
        match self {
            TubeScene::F32(_) => Layout::F32,
            TubeScene::Compact(_) => Layout::Compact,
        }
    }
}

/// Physical memory in bytes (Linux `/proc/meminfo`), `None` where it cannot be read.
pub fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_is_compact_only_when_f32_would_not_fit() {
        let set = gtubes_gen::y_branch();
        let m = Scene::memory_unbuilt(&set, &SceneOptions::default());
        let bytes = (m.geometry + m.attributes + m.links * F32_BVH_PER_LINK) as u64;
        // f32 needs `bytes`: it fits in a machine of twice that, not in one of the same size.
        assert!(!Layout::Auto.is_compact(&set, Some(2 * bytes)));
        assert!(Layout::Auto.is_compact(&set, Some(bytes)));
        assert!(!Layout::Auto.is_compact(&set, None));
        assert!(Layout::Compact.is_compact(&set, Some(u64::MAX)));
        assert!(!Layout::F32.is_compact(&set, Some(1)));
        assert_eq!("compact".parse(), Ok(Layout::Compact));
        assert!("f16".parse::<Layout>().is_err());
        assert!(physical_memory().is_some_and(|p| p > 0));
    }
}
