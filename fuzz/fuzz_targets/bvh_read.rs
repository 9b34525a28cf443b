//! libFuzzer target: any bytes as a BVH file, checked by
//! `tests::fuzz::check_bvh` (no panic; errors name a line and column;
//! accepted clips are finite, have the declared frame count and round-trip
//! through the writer).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    tests::fuzz::check_bvh(data);
});
