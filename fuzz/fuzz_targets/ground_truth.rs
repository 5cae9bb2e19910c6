//! Fuzz target `ground_truth`: arbitrary bytes through [`ecpf_fuzz::ground_truth`].
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ecpf_fuzz::ground_truth(data);
});
