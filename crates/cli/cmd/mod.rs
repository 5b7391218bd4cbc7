pub mod bench;
pub mod bench_mesh;
pub mod convert;
pub mod generate;
pub mod info;
pub mod render;
pub mod tessellate;
pub mod view;
