//! Fuzz target: `parse_native` must return Ok or a FormatError on any input, never panic, on
//! the input as given and with its checksums recomputed (so mutations get past the CRCs to
//! the structural and tube-set checks behind them).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = gtubes_formats::parse_native("fuzz.in", data);
    let mut resealed = data.to_vec();
    gtubes_formats::reseal_native(&mut resealed);
    let _ = gtubes_formats::parse_native("fuzz.in", &resealed);
});
