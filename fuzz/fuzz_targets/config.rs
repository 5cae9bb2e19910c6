//! Fuzz target `config`: arbitrary bytes through [`ecpf_fuzz::config`].
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ecpf_fuzz::config(data);
});
