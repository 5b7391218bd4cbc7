//! Fuzz target: `parse_tubes_txt` must return Ok or a FormatError on any input, never panic.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = gtubes_formats::parse_tubes_txt("fuzz.in", data);
});
