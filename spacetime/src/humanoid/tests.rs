//! The humanoid map's tests.

use super::*;
use glam::DVec3;

use super::names::{Side, parse_name, tokens};
use crate::{Channel, Error, Joint, Skeleton};

fn joint(name: &str, parent: Option<usize>, offset: [f64; 3]) -> Joint {
    Joint {
        name: name.into(),
        parent,
        offset: DVec3::from(offset),
        channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
        end_site: None,
    }
}

/// A skeleton from (name, parent name, offset) rows in depth-first order.
fn build(rows: &[(&str, &str, [f64; 3])]) -> Skeleton {
    let mut joints: Vec<Joint> = Vec::new();
    for (name, parent, off) in rows {
        let p = joints.iter().position(|j| j.name == *parent);
        joints.push(joint(name, p, *off));
    }
    Skeleton::new(joints).unwrap()
}

fn names_of(s: &Skeleton, m: &HumanoidMap, id: LimbId) -> Vec<String> {
    m.limb(id)
        .map(|l| {
            l.joints()
                .into_iter()
                .map(|i| s.joint(i).name.clone())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn tokens_split_common_styles() {
    assert_eq!(tokens("LeftUpLeg"), ["left", "up", "leg"]);
    assert_eq!(tokens("mixamorig:LeftForeArm"), ["left", "fore", "arm"]);
    assert_eq!(tokens("UpperLeg_L"), ["upper", "leg", "l"]);
    assert_eq!(tokens("LHipJoint"), ["l", "hip", "joint"]);
    assert_eq!(tokens("lThigh"), ["l", "thigh"]);
    assert_eq!(tokens("LeftHandIndex1"), ["left", "hand", "index"]);
    assert_eq!(tokens("joint_Root"), ["joint", "root"]);
}

#[test]
fn names_parse_to_side_and_base() {
    let p = |s: &str| {
        let n = parse_name(s);
        (n.side, n.base)
    };
    assert_eq!(p("LeftUpLeg"), (Some(Side::Left), "upleg".into()));
    assert_eq!(p("RightForeArm"), (Some(Side::Right), "forearm".into()));
    assert_eq!(p("Toes_L"), (Some(Side::Left), "toes".into()));
    assert_eq!(p("lShldr"), (Some(Side::Left), "shldr".into()));
    assert_eq!(p("rButtock"), (Some(Side::Right), "buttock".into()));
    assert_eq!(p("lhand"), (Some(Side::Left), "hand".into()));
    assert_eq!(p("lowerback"), (None, "lowerback".into()));
    assert_eq!(p("l_knee"), (Some(Side::Left), "knee".into()));
    assert_eq!(p("mixamorig:RightLeg"), (Some(Side::Right), "leg".into()));
    assert_eq!(p("Neck1"), (None, "neck".into()));
    assert_eq!(p("hip"), (None, "hip".into()));
}

/// The CMU MotionBuilder layout: `LeftShoulder` is a zero-length
/// clavicle and `LeftArm` the ball joint.
fn cmu_mb() -> Skeleton {
    build(&[
        ("Hips", "", [0.0, 0.0, 0.0]),
        ("LHipJoint", "Hips", [0.0, 0.0, 0.0]),
        ("LeftUpLeg", "LHipJoint", [1.6, -1.8, 0.6]),
        ("LeftLeg", "LeftUpLeg", [2.6, -7.1, 0.0]),
        ("LeftFoot", "LeftLeg", [2.5, -6.8, 0.0]),
        ("LeftToeBase", "LeftFoot", [0.2, -0.5, 2.1]),
        ("RHipJoint", "Hips", [0.0, 0.0, 0.0]),
        ("RightUpLeg", "RHipJoint", [-1.6, -1.8, 0.6]),
        ("RightLeg", "RightUpLeg", [-2.6, -7.1, 0.0]),
        ("RightFoot", "RightLeg", [-2.5, -6.8, 0.0]),
        ("RightToeBase", "RightFoot", [-0.2, -0.5, 2.1]),
        ("LowerBack", "Hips", [0.0, 0.0, 0.0]),
        ("Spine", "LowerBack", [0.0, 2.0, 0.0]),
        ("Spine1", "Spine", [0.0, 2.0, 0.0]),
        ("Neck", "Spine1", [0.0, 0.0, 0.0]),
        ("Neck1", "Neck", [0.0, 1.5, 0.0]),
        ("Head", "Neck1", [0.0, 1.5, 0.0]),
        ("LeftShoulder", "Spine1", [0.0, 0.0, 0.0]),
        ("LeftArm", "LeftShoulder", [3.5, 0.9, 0.0]),
        ("LeftForeArm", "LeftArm", [4.9, 0.0, 0.0]),
        ("LeftHand", "LeftForeArm", [3.4, 0.0, 0.0]),
        ("LeftFingerBase", "LeftHand", [0.0, 0.0, 0.0]),
        ("LeftHandIndex1", "LeftFingerBase", [0.5, 0.0, 0.0]),
        ("LThumb", "LeftHand", [0.0, 0.0, 0.0]),
        ("RightShoulder", "Spine1", [0.0, 0.0, 0.0]),
        ("RightArm", "RightShoulder", [-3.5, 0.8, 0.0]),
        ("RightForeArm", "RightArm", [-5.0, 0.0, 0.0]),
        ("RightHand", "RightForeArm", [-3.4, 0.0, 0.0]),
    ])
}

#[test]
fn cmu_mb_layout() {
    let s = cmu_mb();
    let m = HumanoidMap::detect(&s);
    assert_eq!(
        names_of(&s, &m, LimbId::LeftArm),
        ["LeftArm", "LeftForeArm", "LeftHand", "LeftHandIndex1"]
    );
    assert_eq!(
        names_of(&s, &m, LimbId::RightArm),
        ["RightArm", "RightForeArm", "RightHand"]
    );
    assert_eq!(
        names_of(&s, &m, LimbId::LeftLeg),
        ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"]
    );
    assert_eq!(s.joint(m.pelvis()).name, "Hips");
    assert_eq!(m.head().map(|h| s.joint(h).name.as_str()), Some("Head"));
    assert_eq!(m.neck().map(|h| s.joint(h).name.as_str()), Some("Neck"));
    let spine: Vec<&str> = m
        .spine()
        .iter()
        .map(|&i| s.joint(i).name.as_str())
        .collect();
    assert_eq!(spine, ["LowerBack", "Spine", "Spine1"]);
    assert_eq!(m.chest().map(|h| s.joint(h).name.as_str()), Some("Spine1"));
    assert!(m.missing().is_empty(), "{:?}", m.missing());
}

/// The 3ds Max / boxing layout: `LeftShoulder` is the ball joint.
#[test]
fn max_layout() {
    let s = build(&[
        ("Hips", "", [0.0, 0.0, 0.0]),
        ("LHipJoint", "Hips", [0.0, 0.0, 0.0]),
        ("LeftHip", "LHipJoint", [1.2, -1.6, 0.7]),
        ("LeftKnee", "LeftHip", [2.5, -6.9, 0.0]),
        ("LeftAnkle", "LeftKnee", [2.4, -6.5, 0.0]),
        ("LeftToe", "LeftAnkle", [0.1, -0.4, 2.2]),
        ("lowerback", "Hips", [0.0, 0.0, 0.0]),
        ("Chest", "lowerback", [0.0, 2.0, 0.0]),
        ("Chest2", "Chest", [0.0, 2.0, 0.0]),
        ("lowerneck", "Chest2", [0.0, 0.0, 0.0]),
        ("Neck", "lowerneck", [0.0, 1.6, 0.1]),
        ("Head", "Neck", [0.0, 1.6, 0.0]),
        ("LeftCollar", "Chest2", [0.0, 0.0, 0.0]),
        ("LeftShoulder", "LeftCollar", [3.0, 1.5, 0.0]),
        ("LeftElbow", "LeftShoulder", [0.0, -4.3, 0.0]),
        ("LeftWrist", "LeftElbow", [0.0, -3.3, 0.0]),
        ("lhand", "LeftWrist", [0.0, 0.0, 0.0]),
        ("LFingers", "lhand", [0.0, -0.7, 0.0]),
    ]);
    let m = HumanoidMap::detect(&s);
    assert_eq!(
        names_of(&s, &m, LimbId::LeftArm),
        ["LeftShoulder", "LeftElbow", "LeftWrist", "LFingers"]
    );
    assert_eq!(
        names_of(&s, &m, LimbId::LeftLeg),
        ["LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"]
    );
    assert_eq!(
        m.neck().map(|h| s.joint(h).name.as_str()),
        Some("lowerneck")
    );
    assert_eq!(m.missing(), ["right_arm", "right_leg"]);
    assert!(!m.has_head_and_limbs());
}

#[test]
fn daz_and_bandai_layouts() {
    let daz = build(&[
        ("hip", "", [0.0, 0.0, 0.0]),
        ("abdomen", "hip", [0.0, 20.0, 0.0]),
        ("chest", "abdomen", [0.0, 12.0, 0.0]),
        ("neck", "chest", [0.0, 22.0, 0.0]),
        ("head", "neck", [0.0, 7.0, 0.0]),
        ("lCollar", "chest", [2.7, 19.0, 0.0]),
        ("lShldr", "lCollar", [8.8, -2.0, 0.0]),
        ("lForeArm", "lShldr", [28.0, 0.0, 0.0]),
        ("lHand", "lForeArm", [22.0, 0.0, 0.0]),
        ("lThumb1", "lHand", [1.0, 0.0, 3.0]),
        ("lMid1", "lHand", [4.0, 0.0, 0.0]),
        ("lButtock", "hip", [8.8, 4.4, 1.0]),
        ("lThigh", "lButtock", [0.0, -1.7, -2.0]),
        ("lShin", "lThigh", [0.0, -37.0, 0.0]),
        ("lFoot", "lShin", [0.0, -45.0, 0.0]),
    ]);
    let m = HumanoidMap::detect(&daz);
    assert_eq!(
        names_of(&daz, &m, LimbId::LeftArm),
        ["lShldr", "lForeArm", "lHand", "lMid1"]
    );
    assert_eq!(
        names_of(&daz, &m, LimbId::LeftLeg),
        ["lThigh", "lShin", "lFoot"]
    );
    let spine: Vec<&str> = m
        .spine()
        .iter()
        .map(|&i| daz.joint(i).name.as_str())
        .collect();
    assert_eq!(spine, ["abdomen", "chest"]);

    let bandai = build(&[
        ("joint_Root", "", [0.0, 0.0, 0.0]),
        ("Hips", "joint_Root", [0.0, 93.0, 0.0]),
        ("Spine", "Hips", [15.0, 0.0, 0.0]),
        ("Chest", "Spine", [9.0, 0.0, 0.0]),
        ("Neck", "Chest", [16.0, 0.0, 0.0]),
        ("Head", "Neck", [6.0, 0.0, 0.0]),
        ("Shoulder_R", "Chest", [13.0, 0.0, -5.0]),
        ("UpperArm_R", "Shoulder_R", [-5.0, 0.0, 0.0]),
        ("LowerArm_R", "UpperArm_R", [-24.0, 0.0, 0.0]),
        ("Hand_R", "LowerArm_R", [-22.0, 0.0, 0.0]),
        ("UpperLeg_R", "Hips", [-2.0, 6.5, 0.0]),
        ("LowerLeg_R", "UpperLeg_R", [-39.0, 0.0, 0.0]),
        ("Foot_R", "LowerLeg_R", [-41.0, 0.0, 0.0]),
        ("Toes_R", "Foot_R", [-11.0, 0.0, 0.0]),
    ]);
    let m = HumanoidMap::detect(&bandai);
    assert_eq!(
        names_of(&bandai, &m, LimbId::RightArm),
        ["UpperArm_R", "LowerArm_R", "Hand_R"]
    );
    assert_eq!(
        names_of(&bandai, &m, LimbId::RightLeg),
        ["UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"]
    );
    assert_eq!(bandai.joint(m.pelvis()).name, "Hips");
}

#[test]
fn zero_length_middle_is_rejected() {
    // "LeftForeArm" at the elbow's place has zero length: no arm.
    let s = build(&[
        ("Hips", "", [0.0, 0.0, 0.0]),
        ("LeftArm", "Hips", [3.0, 0.0, 0.0]),
        ("LeftForeArm", "LeftArm", [0.0, 0.0, 0.0]),
        ("LeftHand", "LeftForeArm", [0.0, 0.0, 0.0]),
    ]);
    let m = HumanoidMap::detect(&s);
    assert!(m.limb(LimbId::LeftArm).is_none());
    assert!(m.missing().contains(&"left_arm"));
}

#[test]
fn overrides_from_json() {
    let s = build(&[
        ("root", "", [0.0, 0.0, 0.0]),
        ("a", "root", [3.0, 0.0, 0.0]),
        ("b", "a", [0.0, -4.0, 0.0]),
        ("c", "b", [0.0, -4.0, 0.0]),
        ("top", "root", [0.0, 5.0, 0.0]),
    ]);
    let m = HumanoidMap::detect(&s);
    assert!(m.limb(LimbId::LeftLeg).is_none());
    let json = r#"{ "left_leg": ["a", "b", "c"], "head": "top" }"#;
    let m = HumanoidMap::from_json_str(&s, json).unwrap();
    let l = m.limb(LimbId::LeftLeg).unwrap();
    assert_eq!((l.upper(), l.middle(), l.lower(), l.end()), (1, 2, 3, None));
    assert_eq!(m.head(), Some(4));
    // The reported names round-trip through the override format.
    let names = m.names(&s);
    let back = HumanoidNames::from_json_str(&names.to_json_string()).unwrap();
    assert_eq!(back, names);
    assert_eq!(HumanoidMap::detect_with(&s, &back).unwrap(), m);
    // Unknown joints, keys, wrong chains and bad JSON are errors.
    assert!(HumanoidMap::from_json_str(&s, r#"{"left_leg": ["a", "b", "zz"]}"#).is_err());
    assert!(HumanoidMap::from_json_str(&s, r#"{"left_leg": ["c", "b", "a"]}"#).is_err());
    assert!(HumanoidMap::from_json_str(&s, r#"{"left_leg": ["a", "b"]}"#).is_err());
    assert!(matches!(
        HumanoidMap::from_json_str(&s, r#"{"tail": "a"}"#),
        Err(Error::Parse { .. })
    ));
    let with = HumanoidMap::detect(&s)
        .with_overrides(&s, &HumanoidNames::from_json_str(json).unwrap())
        .unwrap();
    assert_eq!(with, m);
}

#[test]
fn serialises_indices_and_missing() {
    let s = cmu_mb();
    let m = HumanoidMap::detect(&s);
    let v: serde_json::Value = serde_json::to_value(&m).unwrap();
    assert_eq!(v["pelvis"], 0);
    assert_eq!(v["left_leg"]["middle"], 3);
    assert_eq!(v["missing"], serde_json::json!([]));
}

#[test]
fn single_joint_rig_is_valid_but_empty() {
    let s = build(&[("only", "", [0.0, 0.0, 0.0])]);
    let m = HumanoidMap::detect(&s);
    assert_eq!(m.pelvis(), 0);
    assert_eq!(m.missing().len(), 7);
}

/// A Blender Rigify deform rig (Blender 2.8+ human metarig names): the
/// head and neck are `spine.004`–`spine.006`, found by structure.
fn rigify(prefix: &str) -> Skeleton {
    let n = |s: &str| format!("{prefix}{s}");
    let rows: Vec<(String, String, [f64; 3])> = {
        let mut r = vec![
            (n("spine"), String::new(), [0.0, 100.0, 0.0]),
            (n("spine.001"), n("spine"), [0.0, 10.0, 0.0]),
            (n("spine.002"), n("spine.001"), [0.0, 12.0, 0.0]),
            (n("spine.003"), n("spine.002"), [0.0, 12.0, 0.0]),
            (n("spine.004"), n("spine.003"), [0.0, 15.0, 0.0]),
            (n("spine.005"), n("spine.004"), [0.0, 5.0, 0.0]),
            (n("spine.006"), n("spine.005"), [0.0, 5.0, 0.0]),
        ];
        for (s, x) in [("L", 1.0), ("R", -1.0)] {
            r.extend([
                (
                    n(&format!("shoulder.{s}")),
                    n("spine.003"),
                    [2.0 * x, 12.0, 0.0],
                ),
                (
                    n(&format!("upper_arm.{s}")),
                    n(&format!("shoulder.{s}")),
                    [15.0 * x, 0.0, 0.0],
                ),
                (
                    n(&format!("forearm.{s}")),
                    n(&format!("upper_arm.{s}")),
                    [28.0 * x, 0.0, 0.0],
                ),
                (
                    n(&format!("hand.{s}")),
                    n(&format!("forearm.{s}")),
                    [25.0 * x, 0.0, 0.0],
                ),
                (
                    n(&format!("breast.{s}")),
                    n("spine.003"),
                    [10.0 * x, 0.0, 8.0],
                ),
                (n(&format!("thigh.{s}")), n("spine"), [10.0 * x, 0.0, 0.0]),
                (
                    n(&format!("shin.{s}")),
                    n(&format!("thigh.{s}")),
                    [0.0, -45.0, 0.0],
                ),
                (
                    n(&format!("foot.{s}")),
                    n(&format!("shin.{s}")),
                    [0.0, -45.0, 0.0],
                ),
                (
                    n(&format!("toe.{s}")),
                    n(&format!("foot.{s}")),
                    [0.0, -8.0, 14.0],
                ),
                (n(&format!("pelvis.{s}")), n("spine"), [8.0 * x, 5.0, 5.0]),
            ]);
        }
        r
    };
    // Depth-first order: build() needs parents first; the rows are.
    let rows: Vec<(&str, &str, [f64; 3])> = rows
        .iter()
        .map(|(a, b, o)| (a.as_str(), b.as_str(), *o))
        .collect();
    build(&rows)
}

#[test]
fn rigify_names_map_every_part() {
    for prefix in ["", "DEF-"] {
        let s = rigify(prefix);
        let m = HumanoidMap::detect(&s);
        let name = |i: usize| s.joint(i).name.clone();
        let n = |x: &str| format!("{prefix}{x}");
        assert!(m.missing().is_empty(), "{prefix}: {:?}", m.missing());
        assert_eq!(name(m.pelvis()), n("spine"));
        assert_eq!(
            m.spine().iter().map(|&i| name(i)).collect::<Vec<_>>(),
            [n("spine.001"), n("spine.002"), n("spine.003")]
        );
        assert_eq!(m.neck().map(name), Some(n("spine.004")));
        assert_eq!(m.head().map(name), Some(n("spine.006")));
        assert_eq!(m.chest().map(name), Some(n("spine.003")));
        assert_eq!(m.clavicle(LimbId::LeftArm).map(name), Some(n("shoulder.L")));
        assert_eq!(
            m.clavicle(LimbId::RightArm).map(name),
            Some(n("shoulder.R"))
        );
        assert_eq!(
            names_of(&s, &m, LimbId::LeftArm),
            [n("upper_arm.L"), n("forearm.L"), n("hand.L")]
        );
        assert_eq!(
            names_of(&s, &m, LimbId::RightLeg),
            [n("thigh.R"), n("shin.R"), n("foot.R"), n("toe.R")]
        );
        // Every mapped joint has the rule that found it.
        let rule = |part: &str| {
            m.rules()
                .iter()
                .find(|r| r.part == part)
                .map(|r| (name(r.joint), r.rule.clone()))
                .unwrap()
        };
        assert_eq!(
            rule("left_arm.elbow"),
            (n("forearm.L"), "name 'forearm'".into())
        );
        assert!(rule("left_arm.shoulder").1.starts_with("structure"));
        assert!(rule("head").1.starts_with("structure"));
        assert_eq!(rule("right_arm.clavicle").0, n("shoulder.R"));
        let mut joints: Vec<usize> = m.rules().iter().map(|r| r.joint).collect();
        joints.sort_unstable();
        for l in LimbId::ALL {
            for j in m.limb(l).unwrap().joints() {
                assert!(joints.binary_search(&j).is_ok(), "{} has no rule", name(j));
            }
        }
    }
}

#[test]
fn overrides_name_their_rule_and_clavicles() {
    let s = rigify("");
    let o = HumanoidNames::from_json_str(
        r#"{"head": "spine.005", "left_clavicle": "breast.L",
            "left_arm": ["upper_arm.L", "forearm.L", "hand.L"]}"#,
    )
    .unwrap();
    let m = HumanoidMap::detect_with(&s, &o).unwrap();
    assert_eq!(s.joint(m.head().unwrap()).name, "spine.005");
    assert_eq!(
        s.joint(m.clavicle(LimbId::LeftArm).unwrap()).name,
        "breast.L"
    );
    for part in ["head", "left_arm.clavicle", "left_arm.elbow"] {
        let r = m.rules().iter().find(|r| r.part == part).unwrap();
        assert_eq!(r.rule, "the --humanoid map file", "{part}");
    }
    let names = m.names(&s);
    assert_eq!(names.left_clavicle.as_deref(), Some("breast.L"));
    assert_eq!(names.right_clavicle.as_deref(), Some("shoulder.R"));
    let bad = HumanoidNames::from_json_str(r#"{"right_clavicle": "nope"}"#).unwrap();
    let e = HumanoidMap::detect_with(&s, &bad).unwrap_err().to_string();
    assert!(e.contains("nope"), "{e}");
}
