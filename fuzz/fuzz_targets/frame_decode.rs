//! Fuzz target `frame_decode`: arbitrary bytes through [`ecpf_fuzz::frame_decode`].
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = ecpf_fuzz::frame_decode(data);
});
