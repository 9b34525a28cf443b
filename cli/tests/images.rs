//! `scripts/images.sh`, which makes the README's pictures, still runs:
//! into a temporary folder, with the binary under test. The pictures are
//! decoded and sized, not compared with the committed ones.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::path::Path;
use std::process::Command;

use common::{scratch, text};

#[test]
fn the_images_script_makes_the_readme_pictures() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = scratch("images");
    let start = std::time::Instant::now();
    let o = Command::new("bash")
        .arg(root.join("scripts/images.sh"))
        .arg(&out)
        .env("SPACETIME_BIN", env!("CARGO_BIN_EXE_spacetime"))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "scripts/images.sh failed:\n{}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    println!(
        "scripts/images.sh: {:.1} s; {}",
        start.elapsed().as_secs_f64(),
        text(&o.stdout).trim()
    );
    // Every picture the README shows from docs/images/ but the editor's
    // screenshot; the robot's needs the G1 and a clip in ../shared
    // (always there under CI).
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let shown: Vec<&str> = readme
        .split("(docs/images/")
        .skip(1)
        .filter_map(|rest| rest.split(')').next())
        .filter(|name| *name != "editor.png")
        .collect();
    assert!(shown.contains(&"demo.png") && shown.len() >= 5, "{shown:?}");
    let robot_data = root
        .join("../shared/data/robots/unitree_g1/g1_29dof_rev_1_0.urdf")
        .is_file()
        && tests::mocap_location()
            .0
            .join("accad_f1_B09_walk_turn_left90.bvh")
            .is_file();
    for name in shown {
        let path = out.join(name);
        if name == "robot.png" && !robot_data && std::env::var("CI").as_deref() != Ok("true") {
            println!("SKIPPED: robot.png (no G1 URDF or B09 clip in ../shared)");
            continue;
        }
        let bytes = std::fs::read(&path)
            .unwrap_or_else(|e| panic!("scripts/images.sh did not make {name}: {e}"));
        let img = spacetime::render::decode_png(&bytes).unwrap();
        assert!(
            img.width >= 320 && img.height >= 200,
            "{name}: {}x{}",
            img.width,
            img.height
        );
    }
    std::fs::remove_dir_all(&out).unwrap();
}
