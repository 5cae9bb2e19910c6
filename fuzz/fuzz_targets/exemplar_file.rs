//! Fuzz target `exemplar_file`: arbitrary bytes through [`ecpf_fuzz::exemplar_file`].
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ecpf_fuzz::exemplar_file(data);
});
