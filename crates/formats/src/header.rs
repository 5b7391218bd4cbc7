//! What a streamline file's header says besides the points: kept on [`Loaded`](crate::Loaded)
//! so `gtubes info` can show it and the writers can give a file its own header back (a `.trk`
//! converted to `.gtubes` and back keeps its volume, voxel order and affine).

/// The header of the file a [`Loaded`](crate::Loaded) came from, for the formats that have
/// one worth keeping.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Header {
    /// TrackVis `.trk`.
    Trk(TrkHeader),
    /// MRtrix `.tck`.
    Tck(TckHeader),
    /// TRX.
    Trx(TrxHeader),
}

/// The fields of a TrackVis header that place the points in the reference volume.
#[derive(Clone, Debug, PartialEq)]
pub struct TrkHeader {
    /// `dim`: voxels along each axis of the reference volume.
    pub dims: [i16; 3],
    /// `voxel_size` in mm.
    pub voxel_size: [f32; 3],
    /// `voxel_order` as used (three axis codes such as `LPS`; `LPS` when the file left it empty,
    /// as nibabel assumes).
    pub voxel_order: String,
    /// `vox_to_ras`, row-major, as used: the identity when the file did not record one
    /// (version 1, or `vox_to_ras[3][3] == 0`).
    pub vox_to_ras: [[f32; 4]; 4],
    /// Whether the file recorded `vox_to_ras` (false: the identity above was assumed).
    pub vox_to_ras_recorded: bool,
    /// `version` (1 or 2; 3 is read as 2).
    pub version: i32,
    /// `n_count` as the header gave it (0: unknown).
    pub n_count: i32,
    /// Whether the file was big-endian.
    pub big_endian: bool,
}

/// An MRtrix `.tck` header.
#[derive(Clone, Debug, PartialEq)]
pub struct TckHeader {
    /// Every `key: value` line in file order except `datatype`, `file` and `count` (those are
    /// below or rewritten by a writer). A repeated key appears once per line; a value continued
    /// on following lines holds them joined by `\n`.
    pub fields: Vec<(String, String)>,
    /// `datatype` (`Float32LE`, ...), as used.
    pub datatype: String,
    /// `count` as the header gave it, if it gave one (never trusted: the reader counts).
    pub count: Option<String>,
}

/// A TRX `header.json` and the data types of its arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct TrxHeader {
    /// `VOXEL_TO_RASMM`, row-major, when present and a 4x4 array of numbers.
    pub voxel_to_rasmm: Option<[[f64; 4]; 4]>,
    /// `DIMENSIONS`, when present and three whole numbers.
    pub dimensions: Option<[u64; 3]>,
    /// The data type of the positions (`float16`, `float32` or `float64`).
    pub positions: String,
    /// The data type of the offsets (`uint32`, `uint64`, ...).
    pub offsets: String,
    /// Each `dpv/` and `dps/` member read as an attribute: (attribute name, data type), in
    /// the order of [`Loaded::attributes`](crate::Loaded::attributes).
    pub arrays: Vec<(String, String)>,
}

impl Header {
    /// The format's name, as `gtubes info` prints it.
    pub fn format(&self) -> &'static str {
        match self {
            Header::Trk(_) => "TrackVis .trk",
            Header::Tck(_) => "MRtrix .tck",
            Header::Trx(_) => "TRX",
        }
    }
}
