//! [`Medium`]: a volume made ready to render: its transfer function, its min/max grid and the
//! sampling options, with the index-space constants the march needs precomputed.

use std::sync::Arc;

use gtubes_math::Vec3;

use crate::cells::Macrocells;
use crate::tf::TransferFunction;
use crate::Volume;

/// How the march and the slices read the volume between voxel centres.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Interp {
    /// Trilinear between the eight surrounding centres (clamped to the edge voxels).
    #[default]
    Trilinear,
    /// The voxel that contains the point.
    Nearest,
}

/// Options of a [`Medium`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MediumOptions {
    /// Sampling step as a fraction of the smallest voxel size (default 1: one sample per voxel;
    /// the jitter averages the positions over progressive frames). Must be positive.
    pub step: f32,
    /// Trilinear or nearest.
    pub interp: Interp,
    /// Gradient shading: each sample's colour is scaled by `0.2 + 0.8 |n · d|`, `n` the unit
    /// gradient of the field (central differences, one voxel apart), `d` the ray direction (the
    /// ray caster's eye light; samples with no gradient keep their colour).
    pub shading: bool,
    /// Step of the transmittance-only marches of shadow and AO rays, as a multiple of `step`.
    pub coarse: f32,
}

impl Default for MediumOptions {
    fn default() -> Self {
        MediumOptions {
            step: 1.0,
            interp: Interp::Trilinear,
            shading: false,
            coarse: 4.0,
        }
    }
}

/// A volume with its transfer function, ready to march (module docs). Cheap to clone (the
/// voxels are shared).
#[derive(Clone, Debug)]
pub struct Medium {
    pub(crate) volume: Arc<Volume>,
    pub(crate) tf: TransferFunction,
    pub(crate) cells: Arc<Macrocells>,
    pub(crate) occupied: Vec<u8>,
    pub(crate) opts: MediumOptions,
    /// World → index, f32 rows `[m0, m1, m2, t]`.
    pub(crate) to_index: [[f32; 4]; 3],
    /// `n − ½` per axis: the box is `[−½, n − ½]³` in index space.
    pub(crate) box_hi: [f32; 3],
    /// World step of the march.
    pub(crate) step: f32,
    /// `x = raw · ka + kb`: the transfer function's coordinate straight from a stored value.
    pub(crate) ka: f32,
    pub(crate) kb: f32,
    /// The samplers' per-axis constants.
    pub(crate) lattice: crate::march::Lattice,
    /// The march takes eight samples at a time (`lanes.rs`): the CPU has AVX2 and the voxel
    /// indices fit the gathers' 32 bits.
    pub(crate) lanes: bool,
}

impl Medium {
    /// Prepares `volume` for rendering through `tf` (builds the min/max grid).
    pub fn new(volume: Arc<Volume>, tf: TransferFunction, opts: MediumOptions) -> Medium {
        let cells = Arc::new(Macrocells::build(&volume));
        Self::with_cells(volume, cells, tf, opts)
    }

    /// The same volume through another transfer function or options (keeps the min/max grid).
    pub fn retuned(&self, tf: TransferFunction, opts: MediumOptions) -> Medium {
        Self::with_cells(self.volume.clone(), self.cells.clone(), tf, opts)
    }

    fn with_cells(
        volume: Arc<Volume>,
        cells: Arc<Macrocells>,
        tf: TransferFunction,
        opts: MediumOptions,
    ) -> Medium {
        let occupied = cells.occupancy(&tf);
        let inv = volume.to_index().0;
        let to_index = inv.map(|r| r.map(|x| x as f32));
        let box_hi = volume.dims().map(|n| n as f32 - 0.5);
        let vs = volume.voxel_size();
        let min_voxel = vs[0].min(vs[1]).min(vs[2]) as f32;
        let step = (opts.step.max(1e-3) * min_voxel).max(1e-6);
        let (slope, inter) = volume.scaling();
        let (lo, hi) = tf.window();
        let ka = (slope / (hi - lo)) as f32;
        let kb = ((inter - lo) / (hi - lo)) as f32;
        let lattice = crate::march::Lattice::new(volume.dims());
        let lanes = lanes_usable(volume.voxels().len());
        Medium {
            volume,
            tf,
            cells,
            occupied,
            opts,
            to_index,
            box_hi,
            step,
            ka,
            kb,
            lattice,
            lanes,
        }
    }

    /// The volume.
    pub fn volume(&self) -> &Arc<Volume> {
        &self.volume
    }

    /// The transfer function.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }

    /// The options.
    pub fn options(&self) -> MediumOptions {
        self.opts
    }

    /// World step of the march.
    pub fn step(&self) -> f32 {
        self.step
    }

    /// Bytes of acceleration beside the voxels (min/max grid and occupancy flags).
    pub fn acceleration_bytes(&self) -> usize {
        self.cells.bytes() + self.occupied.len()
    }

    /// The continuous index of a world point (f32, as the march computes it).
    #[inline]
    pub fn index_of(&self, p: Vec3) -> [f32; 3] {
        let m = &self.to_index;
        [0, 1, 2].map(|r| m[r][0] * p.x + m[r][1] * p.y + m[r][2] * p.z + m[r][3])
    }

    /// True when index `q` is inside the box `[−½, n − ½]³`.
    #[inline]
    pub fn inside(&self, q: [f32; 3]) -> bool {
        (0..3).all(|a| q[a] >= -0.5 && q[a] <= self.box_hi[a])
    }

    /// The scaled value at index `q` (trilinear or nearest per the options), `None` outside the
    /// box.
    pub fn value_at(&self, q: [f32; 3]) -> Option<f64> {
        if !self.inside(q) {
            return None;
        }
        let (slope, inter) = self.volume.scaling();
        Some(self.raw_at(q) as f64 * slope + inter)
    }

    /// The world box of the volume: the bounds of its eight corners (`−½` and `n − ½`).
    pub fn bounds(&self) -> gtubes_math::Aabb {
        let mut b = gtubes_math::Aabb::EMPTY;
        let hi = self.box_hi.map(|x| x as f64);
        for c in 0..8 {
            let q = [0, 1, 2].map(|a| if c >> a & 1 == 1 { hi[a] } else { -0.5 });
            b = b.grow(self.volume.world_of(q));
        }
        b
    }
}

/// True when the eight-lane march runs here: an x86-64 CPU with AVX2 (detected at run time) and
/// between 4 and 2³¹ − 1 voxels.
fn lanes_usable(voxels: usize) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        (4..=i32::MAX as usize).contains(&voxels) && is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = voxels;
        false
    }
}
