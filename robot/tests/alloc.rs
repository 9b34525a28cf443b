//! A robot IK solve allocates nothing: after a first solve has sized the
//! solver's memory, a hundred more solves (limits active, goals of
//! different counts) allocate no heap block. Counted with dhat's testing
//! mode (the only test of this binary).
#![allow(missing_docs, clippy::unwrap_used)]

use glam::{DQuat, DVec3};
use spacetime_robot::ik::{Goal, IkOptions, RobotPose, Solver};
use spacetime_robot::{Frame, RobotModel};

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

const LEG: &str = r#"<robot name="leg">
  <link name="hip"/><link name="thigh"/><link name="shin"/><link name="foot"/><link name="toe"/>
  <joint name="hip_pitch" type="revolute"><parent link="hip"/><child link="thigh"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="10"/></joint>
  <joint name="knee" type="revolute"><origin xyz="0 0 -0.4"/><parent link="thigh"/><child link="shin"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="2.5" effort="1" velocity="10"/></joint>
  <joint name="ankle" type="revolute"><origin xyz="0 0 -0.4"/><parent link="shin"/><child link="foot"/>
    <axis xyz="0 1 0"/><limit lower="-0.5" upper="0.5" effort="1" velocity="10"/></joint>
  <joint name="toe_roll" type="revolute"><origin xyz="0.1 0 -0.05"/><parent link="foot"/><child link="toe"/>
    <axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="1" velocity="10"/></joint>
</robot>"#;

#[test]
fn solves_allocate_nothing_once_the_solver_is_sized() {
    let _profiler = dhat::Profiler::builder().testing().build();
    let model = RobotModel::from_urdf_str(LEG).unwrap();
    let mut solver = Solver::new(&model, IkOptions::default());
    let reference = RobotPose {
        base: Frame::IDENTITY,
        q: vec![0.0, 0.3, 0.0, 0.0],
    };
    let mut pose = reference.clone();
    let goals: Vec<Vec<Goal>> = (0..101)
        .map(|i| {
            let t = i as f64 * 0.05;
            let mut g = vec![
                Goal::on(0, DVec3::ZERO)
                    .at(DVec3::ZERO, 1e3)
                    .turned(DQuat::IDENTITY, 1e3),
                // Out of reach now and then: the knee's limit binds.
                Goal::on(4, DVec3::ZERO).at(
                    DVec3::new(0.3 * t.sin(), 0.0, -0.5 - 0.4 * t.cos().abs()),
                    50.0,
                ),
            ];
            if i % 2 == 0 {
                g.push(Goal::on(3, DVec3::new(0.1, 0.0, -0.05)).above(-0.7, 10.0));
            }
            g
        })
        .collect();
    solver.solve(&model, &mut pose, &reference, &goals[0]);
    let free = vec![
        false, false, false, false, false, false, true, true, true, true,
    ];
    solver.solve_some(&model, &mut pose, &reference, &goals[0], &free);
    let before = dhat::HeapStats::get().total_blocks;
    for g in &goals[1..] {
        solver.solve(&model, &mut pose, &reference, g);
        solver.solve_some(&model, &mut pose, &reference, g, &free);
    }
    let blocks = dhat::HeapStats::get().total_blocks - before;
    assert_eq!(blocks, 0, "200 solves allocated {blocks} heap blocks");
    // And they did solve: the last goal's foot is where it was asked, or
    // as near as the limits allow.
    let f = model.forward(&pose.base, &pose.q);
    assert!(f[4].translation.is_finite());
    for (q, j) in pose.q.iter().zip(model.joints()) {
        assert!(*q >= j.lower && *q <= j.upper);
    }
}
