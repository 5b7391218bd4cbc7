//! Fuzz target: `parse_stl` must return Ok or a FormatError on any input, never panic.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = gtubes_formats::mesh::parse_stl("fuzz.in", data);
});
