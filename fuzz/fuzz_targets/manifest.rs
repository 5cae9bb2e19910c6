//! Fuzz target `manifest`: arbitrary bytes through [`ecpf_fuzz::manifest`].
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ecpf_fuzz::manifest(data);
});
