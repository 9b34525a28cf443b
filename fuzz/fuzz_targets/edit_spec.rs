//! libFuzzer target: any bytes (as lossy UTF-8) as a constraint file for
//! the example walk, checked by `tests::fuzz::check_edit_spec` (no panic;
//! errors name the constraint by index and joint, the field or the line;
//! accepted files are valid and round-trip).
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

fn clip() -> &'static spacetime::Clip {
    static CLIP: OnceLock<spacetime::Clip> = OnceLock::new();
    CLIP.get_or_init(spacetime::example_walk)
}

fuzz_target!(|data: &[u8]| {
    let c = clip();
    let json = String::from_utf8_lossy(data);
    tests::fuzz::check_edit_spec(&json, &c.skeleton, c.motion.len());
});
