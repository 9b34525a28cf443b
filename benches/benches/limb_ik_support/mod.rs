//! Shared by `benches/limb_ik_solve.rs` and `examples/compare_k.rs`: a human arm
//! (upper 0.30, fore 0.25) as a `limb_ik::Limb` and as a `k::SerialChain`
//! of 3 + 1 + 3 revolute joints, and random reachable goals for both.

#![allow(dead_code, unreachable_pub)]

use glam::{DQuat, DVec3};
use k::nalgebra as na;
use k::prelude::*;
use limb_ik::{HingeLimits, Limb, LimbBuilder, LimbGoal, LimbStatus, SolveOptions};

/// Upper arm length.
pub const UPPER: f64 = 0.30;
/// Forearm length.
pub const FORE: f64 = 0.25;
/// Elbow flexion limits (radians), the same for both solvers.
pub const ELBOW_MIN: f64 = 0.0;
/// See [`ELBOW_MIN`].
pub const ELBOW_MAX: f64 = 2.6;

/// A small deterministic generator (SplitMix64), so runs are reproducible
/// without a `rand` dependency.
pub struct SplitMix(u64);

impl SplitMix {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// One random arm pose (7 joint angles, k's joint order) and its goal.
#[derive(Clone, Copy, Debug)]
pub struct ArmGoal {
    /// Generating joint angles: shoulder X, Y, Z; elbow X; wrist X, Y, Z.
    pub angles: [f64; 7],
    /// Wrist goal position (shoulder at the origin, torso = world).
    pub position: DVec3,
    /// Hand goal rotation, world.
    pub rotation: DQuat,
    /// Swivel angle of the generating pose.
    pub swivel: f64,
}

fn euler_xyz(a: f64, b: f64, c: f64) -> DQuat {
    DQuat::from_rotation_x(a) * DQuat::from_rotation_y(b) * DQuat::from_rotation_z(c)
}

/// The arm as a `limb_ik::Limb`: hanging along −Y, elbow about +X.
pub fn arm_limb() -> Limb {
    LimbBuilder::new(
        DVec3::new(0.0, -UPPER, 0.0),
        DVec3::X,
        DVec3::new(0.0, -FORE, 0.0),
    )
    .hinge_limits(HingeLimits::new(ELBOW_MIN, ELBOW_MAX).expect("valid limits"))
    .poles_parent(DVec3::NEG_Z, DVec3::X)
    .build()
    .expect("valid arm")
}

/// `n` random reachable position + orientation goals.
pub fn goals(limb: &Limb, n: usize, seed: u64) -> Vec<ArmGoal> {
    let mut rng = SplitMix::new(seed);
    (0..n)
        .map(|_| {
            let h = std::f64::consts::FRAC_PI_2;
            let angles = [
                rng.uniform(-h, h),
                rng.uniform(-h, h),
                rng.uniform(-h, h),
                rng.uniform(0.3, 2.4),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            ];
            let shoulder = euler_xyz(angles[0], angles[1], angles[2]);
            let elbow = DQuat::from_rotation_x(angles[3]);
            let wrist = euler_xyz(angles[4], angles[5], angles[6]);
            let position =
                shoulder * (DVec3::new(0.0, -UPPER, 0.0) + elbow * DVec3::new(0.0, -FORE, 0.0));
            ArmGoal {
                angles,
                position,
                rotation: shoulder * elbow * wrist,
                swivel: limb.swivel_of(shoulder, angles[3]).expect("finite pose"),
            }
        })
        .collect()
}

/// The goal in `limb_ik` form.
pub fn limb_goal(g: &ArmGoal) -> LimbGoal {
    LimbGoal::new(DVec3::ZERO, DQuat::IDENTITY, g.position).with_wrist_rotation_world(g.rotation)
}

/// Position and orientation error of a `limb_ik` answer, by its own FK.
pub fn limb_errors(limb: &Limb, g: &ArmGoal, o: &SolveOptions) -> (bool, f64, f64) {
    let s = limb.solve(&limb_goal(g), g.swivel, o).expect("valid goal");
    let upper = s.shoulder_local;
    let lower = upper * s.elbow_local;
    let wrist = upper * limb.elbow_upper() + lower * limb.wrist_lower();
    let hand = lower * s.wrist_local;
    (
        s.status == LimbStatus::Reached,
        (wrist - g.position).length(),
        rotation_angle(hand.inverse() * g.rotation),
    )
}

/// Angle of a rotation, accurate near zero (unlike `acos` of `w`).
pub fn rotation_angle(q: DQuat) -> f64 {
    2.0 * q.xyz().length().atan2(q.w.abs())
}

/// The arm as a `k` chain: shoulder X, Y, Z revolute at the origin; elbow X
/// revolute at (0, −0.30, 0) with the same limits; wrist X, Y, Z revolute at
/// (0, −0.25, 0) from the elbow.
pub fn k_arm() -> k::SerialChain<f64> {
    let joint = |name: &str, axis: na::Unit<na::Vector3<f64>>, y: f64| {
        k::NodeBuilder::<f64>::new()
            .name(name)
            .joint_type(k::JointType::Rotational { axis })
            .translation(na::Translation3::new(0.0, y, 0.0))
            .into_node()
    };
    let s1 = joint("shoulder_x", na::Vector3::x_axis(), 0.0);
    let s2 = joint("shoulder_y", na::Vector3::y_axis(), 0.0);
    let s3 = joint("shoulder_z", na::Vector3::z_axis(), 0.0);
    let e = k::NodeBuilder::<f64>::new()
        .name("elbow_x")
        .joint_type(k::JointType::Rotational {
            axis: na::Vector3::x_axis(),
        })
        .translation(na::Translation3::new(0.0, -UPPER, 0.0))
        .limits(Some(k::joint::Range::new(ELBOW_MIN, ELBOW_MAX)))
        .into_node();
    let w1 = joint("wrist_x", na::Vector3::x_axis(), -FORE);
    let w2 = joint("wrist_y", na::Vector3::y_axis(), 0.0);
    let w3 = joint("wrist_z", na::Vector3::z_axis(), 0.0);
    k::connect![s1 => s2 => s3 => e => w1 => w2 => w3];
    k::SerialChain::new_unchecked(k::Chain::from_root(s1))
}

/// The goal as a `k` target.
pub fn k_target(g: &ArmGoal) -> na::Isometry3<f64> {
    let q = na::UnitQuaternion::from_quaternion(na::Quaternion::new(
        g.rotation.w,
        g.rotation.x,
        g.rotation.y,
        g.rotation.z,
    ));
    na::Isometry3::from_parts(
        na::Translation3::new(g.position.x, g.position.y, g.position.z),
        q,
    )
}

/// The start pose given to k for every goal: slightly bent, away from the
/// straight-arm singularity.
pub const K_START: [f64; 7] = [0.1, 0.1, 0.1, 1.0, 0.1, 0.1, 0.1];

/// k's solver as benchmarked: 1e-6 position / 1e-6 rad tolerance, full
/// Newton step (multiplier 1.0; k's default 0.5 is 2.5x slower here), up
/// to 100 iterations. k's own defaults (1e-3, 5e-3 rad, 0.5, 10 iterations)
/// succeed on only about 70 % of these goals; see `examples/compare_k.rs`.
pub fn k_solver() -> k::JacobianIkSolver<f64> {
    k::JacobianIkSolver::new(1e-6, 1e-6, 1.0, 100)
}

/// One k solve from [`K_START`]: success, final position and orientation
/// error (of the pose k leaves; k restores the start pose on failure).
pub fn k_solve(
    arm: &k::SerialChain<f64>,
    solver: &k::JacobianIkSolver<f64>,
    g: &ArmGoal,
) -> (bool, f64, f64) {
    arm.set_joint_positions(&K_START).expect("7 joints");
    let target = k_target(g);
    let ok = solver.solve(arm, &target).is_ok();
    let end = arm.end_transform();
    let pos = (end.translation.vector - target.translation.vector).norm();
    let d = end.rotation.inverse() * target.rotation;
    let rot = 2.0 * d.imag().norm().atan2(d.scalar().abs());
    (ok, pos, rot)
}

/// Success rate, median and max errors.
pub struct Stats {
    pub success: f64,
    pub median_pos: f64,
    pub max_pos: f64,
    pub median_rot: f64,
    pub max_rot: f64,
}

pub fn stats(results: &[(bool, f64, f64)]) -> Stats {
    let mut pos: Vec<f64> = results.iter().map(|r| r.1).collect();
    let mut rot: Vec<f64> = results.iter().map(|r| r.2).collect();
    pos.sort_by(f64::total_cmp);
    rot.sort_by(f64::total_cmp);
    let ok = results.iter().filter(|r| r.0).count();
    Stats {
        success: ok as f64 / results.len() as f64,
        median_pos: pos[pos.len() / 2],
        max_pos: pos[pos.len() - 1],
        median_rot: rot[rot.len() / 2],
        max_rot: rot[rot.len() - 1],
    }
}

pub fn print_stats(name: &str, s: &Stats) {
    eprintln!(
        "{name}: success {:.1} %, position error median {:.2e} max {:.2e}, orientation error median {:.2e} max {:.2e} rad",
        100.0 * s.success,
        s.median_pos,
        s.max_pos,
        s.median_rot,
        s.max_rot
    );
}
