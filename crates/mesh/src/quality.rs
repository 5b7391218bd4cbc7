//! How finely a tube set is cut into triangles.
//!
//! The counts follow from the construction in `tessellate.rs`:
//!
//! * a stump with `n` sides has two rings of `n` vertices joined by `2n` triangles, plus, with
//!   caps, a fan of `n - 2` triangles over each ring: `4n - 4` in all;
//! * a sphere with `k` stacks is a latitude–longitude sphere of `k` bands and `2k` slices:
//!   two poles and `k - 1` rings of `2k` vertices, `2·2k·(k - 1)` triangles.
//!
//! The paper's Table 3 tessellation (960 triangles per sphere, 124 per cylinder or cone) is
//! exactly `n = 32` with caps and `k = 16`: 4·32 − 4 = 124 and 4·16·15 = 960.

/// Tessellation parameters. Only built through the presets or [`Quality::new`], which checks
/// the ranges, so the tessellator may assume them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Quality {
    sides: u32,
    sphere_stacks: u32,
    caps: bool,
}

/// The most sides (and twice the most stacks) accepted: finer than any display needs, and it
/// keeps per-link counts far from `u32` overflow.
pub const MAX_SIDES: u32 = 4096;

impl Quality {
    /// The paper's Table 3 counts: 32 sides with caps (124 triangles per link) and 16-stack
    /// spheres (960 triangles per point).
    pub const PAPER: Quality = Quality {
        sides: 32,
        sphere_stacks: 16,
        caps: true,
    };

    /// What ParaView's and VTK's `vtkTubeFilter` gives at 12 sides without capping: 24
    /// triangles per link and no joint spheres. Not closed: where the tangent circles of two
    /// links at a joint differ (bends, radius changes) the exact stumps leave the gap that the
    /// spheres would fill, and line ends stay open, as they do in VTK's output.
    pub const VTK12: Quality = Quality {
        sides: 12,
        sphere_stacks: 0,
        caps: false,
    };

    /// Checks the ranges: `3 <= sides <= MAX_SIDES`; `sphere_stacks` 0 (no spheres) or
    /// `2..=MAX_SIDES / 2`.
    pub fn new(sides: u32, sphere_stacks: u32, caps: bool) -> Result<Quality, String> {
        if !(3..=MAX_SIDES).contains(&sides) {
            return Err(format!("--sides {sides} must lie in 3..={MAX_SIDES}"));
        }
        if sphere_stacks == 1 || sphere_stacks > MAX_SIDES / 2 {
            return Err(format!(
                "--sphere-stacks {sphere_stacks} must be 0 (no spheres) or lie in 2..={}",
                MAX_SIDES / 2
            ));
        }
        Ok(Quality {
            sides,
            sphere_stacks,
            caps,
        })
    }

    /// Sides of the stump's cross-section polygon.
    pub fn sides(&self) -> u32 {
        self.sides
    }

    /// Latitude bands of each sphere; 0 means no spheres.
    pub fn sphere_stacks(&self) -> u32 {
        self.sphere_stacks
    }

    /// Whether each stump is closed by a fan over each ring.
    pub fn caps(&self) -> bool {
        self.caps
    }

    /// Longitude slices of each sphere (twice the stacks, so cells are near square).
    pub fn sphere_slices(&self) -> u32 {
        2 * self.sphere_stacks
    }

    /// Triangles of one (non-degenerate) stump.
    pub fn triangles_per_link(&self) -> u32 {
        2 * self.sides + if self.caps { 2 * (self.sides - 2) } else { 0 }
    }

    /// Vertices of one stump (the caps reuse the ring vertices).
    pub fn vertices_per_link(&self) -> u32 {
        2 * self.sides
    }

    /// Triangles of one sphere (0 without spheres).
    pub fn triangles_per_sphere(&self) -> u32 {
        match self.sphere_stacks {
            0 => 0,
            k => 2 * self.sphere_slices() * (k - 1),
        }
    }

    /// Vertices of one sphere (0 without spheres).
    pub fn vertices_per_sphere(&self) -> u32 {
        match self.sphere_stacks {
            0 => 0,
            k => 2 + self.sphere_slices() * (k - 1),
        }
    }

    /// A short name for reports: `paper`, `vtk12` or `sides=N,stacks=K,caps=B`.
    pub fn name(&self) -> String {
        if *self == Quality::PAPER {
            "paper".into()
        } else if *self == Quality::VTK12 {
            "vtk12".into()
        } else {
            format!(
                "sides={},stacks={},caps={}",
                self.sides, self.sphere_stacks, self.caps
            )
        }
    }
}

impl Default for Quality {
    fn default() -> Self {
        Quality::PAPER
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_counts() {
        assert_eq!(Quality::PAPER.triangles_per_link(), 124);
        assert_eq!(Quality::PAPER.triangles_per_sphere(), 960);
        assert_eq!(Quality::VTK12.triangles_per_link(), 24);
        assert_eq!(Quality::VTK12.triangles_per_sphere(), 0);
        assert!(Quality::new(2, 0, true).is_err());
        assert!(Quality::new(8, 1, true).is_err());
        assert!(Quality::new(8, 4, false).is_ok());
    }
}
