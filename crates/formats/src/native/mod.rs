//! The native `.gtubes` format: a small header, a table of contents (TOC) of named arrays, and
//! the arrays themselves, each 64-byte aligned and little-endian, so the file can be
//! memory-mapped and every array used in place (`numpy.memmap`, `mmap` + a cast in C).
//!
//! The full specification, with a NumPy reader, is `docs/native-format.md`; this module holds
//! its constants. Layout (all integers little-endian):
//!
//! ```text
//! header (64 bytes)  magic "\x89GTUBES\n", u16 major, u16 minor, u32 flags, u64 file_size,
//!                    u64 points, u64 lines, u64 toc_offset, u32 toc_count, u32 toc_entry_size,
//!                    u32 crc (CRC-32 of header bytes 0..56, then the TOC), u32 reserved
//! TOC (toc_count x toc_entry_size bytes, entries of 128 bytes in 1.0)
//!                    [u8; 80] name, [u8; 4] dtype ("<f4", "<u4", "<i4", "|u1"),
//!                    u32 components, u64 count, u64 offset, u64 byte_length,
//!                    u32 per (0 point, 1 line), u32 crc (CRC-32 of the array), u64 reserved
//! arrays             each at a multiple of 64, zero padding between, no overlaps
//! ```
//!
//! Why this shape: a TOC of self-describing arrays (as in TRX and NumPy's `.npy`) lets a
//! reader skip arrays it does not know, so minor versions can add arrays without breaking old
//! readers; fixed-size entries make the TOC itself a NumPy structured array. CRC-32 is zlib's,
//! so Python checks it with `zlib.crc32`, and `crc32fast` computes it at several GB/s, well
//! above disk and page-cache speed (measured in the crate README).

pub(crate) mod index;
pub(crate) mod map;
pub(crate) mod mapped;
pub(crate) mod partial;
pub(crate) mod read;
pub(crate) mod stream;
pub(crate) mod write;

pub use index::{outline_runs, OUTLINE_SPHERES};
pub use mapped::{MappedAttribute, MappedColors, MappedNative};
pub use partial::{NativeIndex, NativePart};
pub use read::{parse_native, reseal_native};
pub use stream::{NativeStream, StreamLayout, StreamPiece};

/// The first 8 bytes of a `.gtubes` file: a high byte (catches 7-bit transfers), the name,
/// and a newline (catches newline conversion), as PNG's signature does.
pub const NATIVE_MAGIC: &[u8; 8] = b"\x89GTUBES\n";

/// The major version this crate writes and reads; a file with another major is refused.
pub(crate) const MAJOR: u16 = 1;
/// The minor version this crate writes for a file without a brick index; readers accept any
/// minor of their major.
pub(crate) const MINOR: u16 = 0;
/// The minor version of a file with a brick index (`index/chunks`, [`index`]).
pub(crate) const MINOR_INDEXED: u16 = 1;

pub(crate) const HEADER_LEN: usize = 64;
pub(crate) const ENTRY_LEN: usize = 128;
pub(crate) const NAME_LEN: usize = 80;
/// Every array starts at a multiple of this (a cache line; enough for any SIMD load).
pub(crate) const ALIGN: u64 = 64;

/// Header flag: the radii are a reader's default, not data (`Loaded::radius_is_default`).
pub(crate) const FLAG_RADIUS_IS_DEFAULT: u32 = 1;

/// Byte offsets of the header fields.
pub(crate) mod hdr {
    pub(crate) const MAJOR: usize = 8;
    pub(crate) const MINOR: usize = 10;
    pub(crate) const FLAGS: usize = 12;
    pub(crate) const FILE_SIZE: usize = 16;
    pub(crate) const POINTS: usize = 24;
    pub(crate) const LINES: usize = 32;
    pub(crate) const TOC_OFFSET: usize = 40;
    pub(crate) const TOC_COUNT: usize = 48;
    pub(crate) const TOC_ENTRY_SIZE: usize = 52;
    pub(crate) const CRC: usize = 56;
}

/// Byte offsets of the fields of a TOC entry.
pub(crate) mod ent {
    pub(crate) const DTYPE: usize = 80;
    pub(crate) const COMPONENTS: usize = 84;
    pub(crate) const COUNT: usize = 88;
    pub(crate) const OFFSET: usize = 96;
    pub(crate) const BYTE_LENGTH: usize = 104;
    pub(crate) const PER: usize = 112;
    pub(crate) const CRC: usize = 116;
}

/// Element types of native arrays, spelled as NumPy type strings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Dtype {
    F32,
    U32,
    I32,
    U8,
}

impl Dtype {
    pub(crate) fn code(self) -> [u8; 4] {
        match self {
            Dtype::F32 => *b"<f4\0",
            Dtype::U32 => *b"<u4\0",
            Dtype::I32 => *b"<i4\0",
            Dtype::U8 => *b"|u1\0",
        }
    }

    pub(crate) fn from_code(c: [u8; 4]) -> Option<Dtype> {
        [Dtype::F32, Dtype::U32, Dtype::I32, Dtype::U8]
            .into_iter()
            .find(|d| d.code() == c)
    }

    pub(crate) fn size(self) -> u64 {
        match self {
            Dtype::U8 => 1,
            _ => 4,
        }
    }

    pub(crate) fn name(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::U32 => "<u4",
            Dtype::I32 => "<i4",
            Dtype::U8 => "|u1",
        }
    }
}

/// Array names with a meaning of their own; attributes are `point/NAME` and `line/NAME`.
pub(crate) const SPHERES: &str = "spheres";
pub(crate) const PARENT: &str = "parent";
pub(crate) const POINT_TYPE: &str = "point_type";
pub(crate) const LINES: &str = "lines";
pub(crate) const COLORS: &str = "colors";
pub(crate) const POINT_ATTR: &str = "point/";
pub(crate) const LINE_ATTR: &str = "line/";

/// `n` rounded up to the next multiple of [`ALIGN`].
pub(crate) fn align_up(n: u64) -> u64 {
    n.div_ceil(ALIGN) * ALIGN
}
