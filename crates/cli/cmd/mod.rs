pub mod bench;
pub mod convert;
pub mod generate;
pub mod info;
pub mod render;
pub mod view;
