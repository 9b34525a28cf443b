#![doc = include_str!("../README.md")]

mod angle;
pub mod apps;
mod atomic;
#[cfg(feature = "bench")]
mod bench;
mod bvh;
mod contacts;
#[cfg(feature = "editor")]
pub mod editor;
mod error;
mod example;
pub mod feet;
mod fit;
#[cfg(feature = "bench")]
mod fit_global;
mod fk;
pub mod frames;
#[cfg(feature = "gltf")]
pub mod gltf;
mod height;
mod humanoid;
pub mod ik;
pub mod message;
mod motion;
pub mod quality;
#[cfg(feature = "render")]
pub mod render;
mod skeleton;
mod terrain;
mod travel;

pub use atomic::{would_replace, write_atomic, write_file_atomic};
#[cfg(feature = "bench")]
pub use bench::{
    BaselineReport, BenchOptions, BenchReport, ScenarioReport, TerrainWalkProblem, morphing,
    retarget_with_hands, terrain_walk, terrain_walk_problem, transition_scenario,
};
pub use bvh::{
    BvhRead, MAX_BVH_DEPTH, MAX_BVH_FRAME_VALUES, MAX_BVH_JOINTS, MAX_BVH_LINE_BYTES,
    MAX_BVH_VALUE, MIN_BVH_FRAME_TIME, Warning, is_same_file, read_bvh, read_bvh_file,
    read_bvh_str, write_bvh, write_bvh_file_atomic,
};
pub use contacts::{
    ContactOptions, Contacts, Foot, FootContacts, FootPointKind, PointContacts, ToePoint,
    detect_contacts, detect_contacts_with_height, foot_points,
};
pub use error::Error;
pub use example::{ExampleWalkOptions, example_skeleton, example_walk, example_walk_with};
pub use feet::{Ground, HoldOptions, eased_envelope, hold_weight, nearest_interval};
pub use fit::{
    FitOptions, FitReport, FrameConstraints, IkBackend, IncrementalFitter, InitialGuess,
    LevelReport, fit_motion,
};
#[cfg(feature = "bench")]
pub use fit_global::{GlobalFitOptions, GlobalFitReport, fit_motion_global};
pub use fk::{WorldTransform, end_site_world, forward_kinematics, forward_kinematics_into};
pub use height::{Height, HeightSource, character_height, measure_height};
pub use humanoid::{HumanoidMap, HumanoidNames, Limb, LimbId, PartRule};
pub use motion::{Clip, Motion};
pub use quality::{QualityOptions, QualityReport, measure_quality};
pub use quatmap::{Displacement, Pose};
pub use skeleton::{Channel, Joint, MAX_JOINT_NAME_BYTES, Skeleton};
pub use terrain::{Terrain, TerrainOptions};
pub use travel::{TravelJoint, travel_links};
