//! Writers for rendered images and per-pixel arrays.

pub mod npy;
pub mod png;
