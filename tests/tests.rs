//! End-to-end tests of the `gtubes` binary, as a user runs it.

mod util;

mod cli_camera;
mod cli_context;
mod cli_convert;
mod cli_errors;
mod cli_generate;
mod cli_info;
mod cli_mesh;
mod cli_outputs;
mod cli_peers;
mod cli_prebuilt;
mod cli_render;
mod cli_sample;
mod cli_scene;
mod cli_shading;
mod cli_style;
mod cli_transparency;
mod cli_variants;
mod cli_volume;
