//! Writers for rendered images and per-pixel arrays.

pub mod exr;
pub mod npy;
pub mod png;
