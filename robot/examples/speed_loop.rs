//! Retargets one clip many times (for profiling): `cargo run --release
//! -p spacetime-robot --example speed_loop -- ROBOT.urdf CLIP.bvh [N]`.
#![allow(clippy::unwrap_used, missing_docs)]
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = spacetime_robot::RobotModel::from_urdf_file(&a[1]).unwrap();
    let map = spacetime_robot::RobotMap::detect(&m).unwrap();
    let clip = spacetime::read_bvh_file(&a[2]).unwrap().clip;
    let n: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    for _ in 0..n {
        let _ = spacetime_robot::retarget(
            &clip,
            &m,
            &map,
            &spacetime_robot::RetargetOptions::default(),
        )
        .unwrap();
    }
}
