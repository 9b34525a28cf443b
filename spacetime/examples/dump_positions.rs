//! Prints the world positions of every joint and End Site of a BVH clip as
//! JSON, `{"positions": {"<frame>": {"<joint>": [x, y, z]}}}`, the format
//! `shared/tools/bvh_fk.py --compare` reads. End Sites are named
//! `<joint>_end`.
//!
//! ```text
//! cargo run -p spacetime --example dump_positions -- CLIP.bvh [0,10,-1 | all] > ours.json
//! ```

use std::process::ExitCode;

use serde_json::{Map, Value, json};
use spacetime::{end_site_world, forward_kinematics, read_bvh_file};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: dump_positions CLIP.bvh [FRAMES: 0,10,-1 | all]");
        return ExitCode::from(2);
    };
    let read = match read_bvh_file(path) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    for w in &read.warnings {
        eprintln!("{w}");
    }
    let clip = read.clip;
    let n = clip.motion.len() as i64;
    let spec = args.get(1).map_or("0,-1", String::as_str);
    let frames: Vec<usize> = if spec == "all" {
        (0..clip.motion.len()).collect()
    } else {
        let mut out = Vec::new();
        for s in spec.split(',') {
            let Ok(f) = s.trim().parse::<i64>() else {
                eprintln!("error: bad frame '{s}'");
                return ExitCode::from(2);
            };
            let f = if f < 0 { n + f } else { f };
            if !(0..n).contains(&f) {
                eprintln!("error: frame {s} is outside 0..{n}");
                return ExitCode::from(2);
            }
            out.push(f as usize);
        }
        out
    };
    let sk = &clip.skeleton;
    let mut positions = Map::new();
    for f in frames {
        let world = forward_kinematics(sk, clip.motion.pose(f), clip.motion.frame_translations(f));
        let mut joints = Map::new();
        for (i, j) in sk.joints().iter().enumerate() {
            let p = world[i].position_world;
            joints.insert(j.name.clone(), json!([p.x, p.y, p.z]));
            if let Some(e) = end_site_world(sk, &world, i) {
                joints.insert(format!("{}_end", j.name), json!([e.x, e.y, e.z]));
            }
        }
        positions.insert(f.to_string(), Value::Object(joints));
    }
    println!("{}", json!({ "positions": positions }));
    ExitCode::SUCCESS
}
