//! Fuzz target: `parse_obj` must return Ok or a FormatError on any input, never panic.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = gtubes_formats::mesh::parse_obj("fuzz.in", data);
});
