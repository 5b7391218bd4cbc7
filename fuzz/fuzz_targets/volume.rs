//! Fuzz target: `parse_volume` (NIfTI-1/2 plain or gzip, MRtrix .mif, VTK STRUCTURED_POINTS)
//! must return Ok or a FormatError on any input, never panic; the first byte picks the volume
//! index, so 4-D selection is fuzzed too.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let index = data.first().map(|&b| (b % 4) as usize);
    let _ = gtubes_formats::parse_volume("fuzz.in", data.get(1..).unwrap_or(&[]), index);
});
