//! The browser editor end to end: `e2e/editor.test.mjs` drives Debian's
//! Chromium with playwright-core against a real `spacetime serve`: it
//! drags a joint, waits for the refit, checks through the API that the
//! joint reached its pin and that the view changed, then undoes.
//!
//! Needs Node.js, `/usr/bin/chromium` (or `$CHROMIUM`) and
//! `npm ci --prefix e2e`; `.ci/run` installs them. Elsewhere the test says
//! what is missing and skips, except under `CI=true`, where it fails.

use std::path::{Path, PathBuf};
use std::process::Command;

fn missing(what: &str) {
    let msg = format!("browser end-to-end test: {what}");
    assert!(
        !std::env::var("CI").is_ok_and(|v| v == "true"),
        "{msg}; under CI=true it must run (.ci/run installs it)"
    );
    eprintln!("SKIPPED: {msg}");
}

#[test]
fn dragging_a_joint_in_the_browser_pins_it() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../e2e");
    let chromium = std::env::var_os("CHROMIUM")
        .map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    if Command::new("node").arg("--version").output().is_err() {
        return missing("node is not installed");
    }
    if !chromium.is_file() {
        return missing(&format!(
            "{} is not installed (apt-get install chromium)",
            chromium.display()
        ));
    }
    if !Path::new(&e2e)
        .join("node_modules/playwright-core")
        .is_dir()
    {
        return missing("playwright-core is not installed (npm ci --prefix e2e)");
    }
    let mut node = Command::new("node");
    // The robot view too, when the shared robot is there.
    if let Some(urdf) = tests::g1_urdf() {
        node.env("SPACETIME_ROBOT", urdf);
    }
    let out = node
        .arg("editor.test.mjs")
        .current_dir(&e2e)
        .env("SPACETIME_BIN", env!("CARGO_BIN_EXE_spacetime"))
        .env("CHROMIUM", &chromium)
        .output()
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}{stderr}");
    assert!(
        out.status.success(),
        "the browser test failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("e2e ok"), "{stdout}");
}
