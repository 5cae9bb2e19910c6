//! Fuzz target `bvh`: arbitrary bytes through [`ecpf_fuzz::bvh`].
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ecpf_fuzz::bvh(data);
});
