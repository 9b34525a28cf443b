//! The hybrid IK solver (closed-form limbs, Sec. 5.2) on a small humanoid.

// Unwrapping in the helpers is as fine as in the tests themselves.
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use spacetime::ik::{
    BodyPoint, Constraint, HybridOptions, HybridSolver, IkProblem, IkSolution, IkStatus, Rigidity,
};
use spacetime::{HumanoidMap, LimbId, Pose, forward_kinematics, read_bvh_str};

const BVH: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Spine1
    {
      OFFSET 0 10 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT Neck
      {
        OFFSET 0 10 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT Head
        {
          OFFSET 0 5 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 0 8 0
          }
        }
      }
      JOINT LeftShoulder
      {
        OFFSET 3 8 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT LeftArm
        {
          OFFSET 5 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT LeftForeArm
          {
            OFFSET 12 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            JOINT LeftHand
            {
              OFFSET 11 0 0
              CHANNELS 3 Zrotation Xrotation Yrotation
              End Site
              {
                OFFSET 5 0 0
              }
            }
          }
        }
      }
      JOINT RightShoulder
      {
        OFFSET -3 8 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT RightArm
        {
          OFFSET -5 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT RightForeArm
          {
            OFFSET -12 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            JOINT RightHand
            {
              OFFSET -11 0 0
              CHANNELS 3 Zrotation Xrotation Yrotation
              End Site
              {
                OFFSET -5 0 0
              }
            }
          }
        }
      }
    }
  }
  JOINT LeftUpLeg
  {
    OFFSET 4 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -18 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -18 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT LeftToeBase
        {
          OFFSET 0 -3 5
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 0 0 3
          }
        }
      }
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -4 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT RightLeg
    {
      OFFSET 0 -18 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT RightFoot
      {
        OFFSET 0 -18 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT RightToeBase
        {
          OFFSET 0 -3 5
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 0 0 3
          }
        }
      }
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.033333
0 40 0 0 0 5  0 3 0  2 0 0  0 0 0  0 0 0  0 0 0  -40 10 0  30 0 10  5 0 0  0 0 0  40 10 0  -30 0 -10  -5 0 0  0 -10 0  0 20 0  0 0 0  0 0 0  0 -5 0  0 25 0  0 -5 0  0 0 0
";

struct Fixture {
    clip: spacetime::Clip,
    map: HumanoidMap,
    rig: Rigidity,
}

impl Fixture {
    /// The figure's IK problem at `reference` with `constraints`, no limits.
    fn problem<'a>(&'a self, reference: &'a Pose, constraints: &'a [Constraint]) -> IkProblem<'a> {
        IkProblem {
            skeleton: &self.clip.skeleton,
            reference,
            translations: &[],
            constraints,
            limits: &[],
            rigidity: &self.rig,
            length_scale: H,
        }
    }
}

fn fixture() -> Fixture {
    let clip = read_bvh_str(BVH).unwrap().clip;
    let map = HumanoidMap::detect(&clip.skeleton);
    let rig = Rigidity::for_skeleton(&clip.skeleton);
    for id in LimbId::ALL {
        assert!(
            map.limb(id).is_some(),
            "{id:?} missing: {:?}",
            map.missing()
        );
    }
    Fixture { clip, map, rig }
}

const H: f64 = 80.0;

#[test]
fn no_constraints_returns_the_reference_exactly() {
    let fx = fixture();
    let reference = fx.clip.motion.pose(0).clone();
    let p = fx.problem(&reference, &[]);
    let mut solver = HybridSolver::new(HybridOptions::default());
    let mut out = IkSolution::new();
    solver.solve(&p, &fx.map, &mut out).unwrap();
    assert_eq!(out.pose, reference);
    assert_eq!(out.iterations, 0);
    assert_eq!(out.objective, 0.0);
    assert_eq!(out.status, IkStatus::Reached);
}

#[test]
fn limbs_alone_meet_reachable_goals_without_iterating() {
    let fx = fixture();
    let sk = &fx.clip.skeleton;
    let reference = fx.clip.motion.pose(0).clone();
    let w = forward_kinematics(sk, &reference, &[]);
    let mut cs = Vec::new();
    let mut goals = Vec::new();
    for (k, id) in LimbId::ALL.into_iter().enumerate() {
        let j = fx.map.limb(id).unwrap().lower();
        let goal = w[j].position_world + DVec3::new(0.5, 0.6 - k as f64 * 0.2, 0.8);
        goals.push((j, goal));
        cs.push(Constraint::position(BodyPoint::joint(j), goal).unwrap());
        if id.is_leg() {
            cs.push(Constraint::orientation(j, w[j].rotation_world).unwrap());
        }
    }
    let p = fx.problem(&reference, &cs);
    let mut solver = HybridSolver::new(HybridOptions::default());
    let mut out = IkSolution::new();
    solver.solve(&p, &fx.map, &mut out).unwrap();
    assert_eq!(solver.closed_form_limbs(), 4);
    assert_eq!(out.iterations, 0, "{:?}", out.residuals);
    assert_eq!(out.status, IkStatus::Reached);
    assert_eq!(out.residuals.len(), cs.len());
    let wo = forward_kinematics(sk, &out.pose, &[]);
    for &(j, g) in &goals {
        assert!((wo[j].position_world - g).length() < 1e-9 * H);
    }
    // The torso did not move.
    assert_eq!(out.pose.root_position, reference.root_position);
    let spine = fx.map.spine()[0];
    assert_eq!(out.pose.rotations[spine], reference.rotations[spine]);
    // Iterating (torso free too) only lowers the objective.
    let mut it = HybridSolver::new(HybridOptions::default().skip_iterations_when_reached(false));
    let mut out2 = IkSolution::new();
    it.solve(&p, &fx.map, &mut out2).unwrap();
    assert!(out2.objective <= out.objective + 1e-12);
    assert!(out2.iterations > 0);
}

#[test]
fn unreachable_goal_gives_a_finite_compromise() {
    let fx = fixture();
    let sk = &fx.clip.skeleton;
    let reference = fx.clip.motion.pose(0).clone();
    let w = forward_kinematics(sk, &reference, &[]);
    let hand = fx.map.limb(LimbId::LeftArm).unwrap().lower();
    let goal = w[hand].position_world + DVec3::new(3.0 * H, 0.0, 0.0);
    // The other hand pulled the other way: the two cannot both be met.
    let other = fx.map.limb(LimbId::RightArm).unwrap().lower();
    let goal2 = w[other].position_world - DVec3::new(3.0 * H, 0.0, 0.0);
    let cs = [
        Constraint::position(BodyPoint::joint(hand), goal).unwrap(),
        Constraint::position(BodyPoint::joint(other), goal2).unwrap(),
    ];
    let p = fx.problem(&reference, &cs);
    let mut solver = HybridSolver::new(HybridOptions::default());
    let mut out = IkSolution::new();
    solver.solve(&p, &fx.map, &mut out).unwrap();
    assert!(out.pose.is_finite());
    assert!(out.objective.is_finite());
    assert_ne!(out.status, IkStatus::Reached);
    assert!(out.residuals[0].is_finite() && out.residuals[0] > 0.1 * H);
    let wo = forward_kinematics(sk, &out.pose, &[]);
    let d = (wo[hand].position_world - goal).length();
    assert!((d - out.residuals[0]).abs() < 1e-9 * H);
    // Closer than with the reference torso.
    assert!(d < (w[hand].position_world - goal).length());
}

#[test]
fn constraints_off_the_limbs_fall_back_to_the_numerical_solver() {
    let fx = fixture();
    let sk = &fx.clip.skeleton;
    let reference = fx.clip.motion.pose(0).clone();
    let w = forward_kinematics(sk, &reference, &[]);
    let head = fx.map.head().unwrap();
    let cs = [
        Constraint::position(BodyPoint::joint(head), w[head].position_world + DVec3::X).unwrap(),
    ];
    let p = fx.problem(&reference, &cs);
    let mut hybrid = HybridSolver::new(HybridOptions::default());
    let mut out = IkSolution::new();
    hybrid.solve(&p, &fx.map, &mut out).unwrap();
    assert_eq!(hybrid.closed_form_limbs(), 0);
    let mut numerical = spacetime::ik::NumericalSolver::new(HybridOptions::default().numerical);
    let mut expected = IkSolution::new();
    numerical.solve(&p, &mut expected).unwrap();
    // The fallback's unknowns: the root and every joint down to the head.
    assert_eq!(hybrid.unknowns(), numerical.unknowns());
    let mut chain = 1;
    let mut j = Some(head);
    while let Some(a) = j {
        chain += 1;
        j = sk.parent(a);
    }
    assert_eq!(numerical.unknowns(), 3 * (chain - 1));
    assert_eq!(out.pose, expected.pose);
    assert_eq!(out.objective, expected.objective);
    assert_eq!(out.status, IkStatus::Reached);
}
