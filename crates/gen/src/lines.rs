//! The output of the line generators, and the bookkeeping they share.
//!
//! A line generator allocates one *slot* of `slot` points per line, once, with exact capacity
//! (`lines × slot`), and fills the slots in parallel, one line per task, each line drawing from
//! its own random stream ([`crate::Pcg32::stream`]`(seed, line)`), so the output does not depend on
//! the thread count. A line that stops early (it left the domain) leaves the rest of its slot
//! unused; [`compact`] then closes the gaps in one in-place pass. The predecessors are implicit:
//! point `i` of a line follows point `i - 1`, so they are written at the end, never stored as the
//! 8-byte `i64` list that [`TubeSet::new`] takes.
//!
//! Validity holds by construction (finite positions, radii >= 0, predecessors `i - 1` within a
//! line), so the generators skip the `i64` staging copy and hand the `u32` predecessors to
//! [`TubeSet::from_indices`], whose validation is one streaming pass when every predecessor
//! precedes its point (no cycle search needed).

use gtubes_math::Sphere;
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;

/// A generated scene: the tubes and named per-point values (the CLI's `--color-by` and
/// `--radius-by` attributes).
#[derive(Clone, Debug, Default)]
pub struct Generated {
    /// The control points and their predecessors.
    pub tubes: TubeSet,
    /// Index of the first point of each line, increasing: exactly the roots of `tubes`.
    /// Matches `gtubes_formats::Loaded::lines`.
    pub lines: Vec<u32>,
    /// Per-point attributes `(name, values)`, each with exactly `tubes.len()` values.
    pub attributes: Vec<(String, Vec<f32>)>,
}

impl Generated {
    /// The values of attribute `name`, if the generator wrote one.
    pub fn attribute(&self, name: &str) -> Option<&[f32]> {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Number of links (points with a predecessor): points minus lines.
    pub fn links(&self) -> usize {
        self.tubes.len() - self.lines.len()
    }
}

/// Moves the used prefix `lens[l]` of each slot `l` (slot size `slot`) to the front, in line
/// order, and truncates. Lines shorter than 2 points must already have `lens[l] == 0`.
/// O(n), in place; a no-op when every line filled its slot.
pub(crate) fn compact<T: Copy>(v: &mut Vec<T>, slot: usize, lens: &[usize]) {
    if lens.iter().all(|&n| n == slot) {
        return;
    }
    let mut out = 0;
    for (l, &n) in lens.iter().enumerate() {
        v.copy_within(l * slot..l * slot + n, out);
        out += n;
    }
    v.truncate(out);
    v.shrink_to_fit();
}

/// Predecessors and line starts for consecutive lines of lengths `lens` (zeros skipped).
pub(crate) fn chain_parents(lens: &[usize], total: usize) -> (Vec<u32>, Vec<u32>) {
    let mut parent: Vec<u32> = (0..total as u32)
        .into_par_iter()
        .map(|i| i.wrapping_sub(1))
        .collect();
    let mut starts = Vec::with_capacity(lens.iter().filter(|&&n| n > 0).count());
    let mut at = 0usize;
    for &n in lens.iter().filter(|&&n| n > 0) {
        parent[at] = NO_PARENT;
        starts.push(at as u32);
        at += n;
    }
    debug_assert_eq!(at, total);
    (parent, starts)
}

/// Wraps points and predecessors that are valid by construction (see the module notes).
pub(crate) fn tubes_valid_by_construction(
    points: Vec<Sphere>,
    parent: Vec<u32>,
    colors: Vec<[f32; 3]>,
) -> TubeSet {
    TubeSet::from_indices(points, parent)
        .and_then(|set| set.with_colors(colors))
        .expect("generator output is valid by construction")
}
