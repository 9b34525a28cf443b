//! Walking on rough terrain (Sec. 6): foot contacts moved onto a height
//! field, as constraints for the fitter.

use glam::DVec3;

use crate::fit::FrameConstraints;
use crate::ik::{BodyPoint, Constraint, HeightField};
use crate::{Contacts, Error, Foot, Motion, Skeleton, WorldTransform, forward_kinematics_into};

/// One contact moved onto the surface: the foot, its frames and how far it
/// was lifted (world units; negative is lowered).
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedContact {
    /// The foot.
    pub foot: Foot,
    /// Its planted frames (end exclusive).
    pub frames: std::ops::Range<usize>,
    /// The lift applied to the whole contact.
    pub lift: f64,
}

/// Constraints that put every foot contact of `motion` onto `surface`.
///
/// Each contact (a planted interval of one foot, [`Contacts`]) is lifted
/// by `surface.height(x, z) − ground`, measured under the ankle at the
/// contact's middle frame, where `ground` is the height of the original
/// floor. Through the whole contact the ankle is constrained in position
/// (its original per-frame position, lifted) and orientation (its
/// original world orientation), so the foot keeps its roll from heel
/// strike to toe off and lands on the new ground.
///
/// Returns the constraints and, per contact, its lift.
///
/// # Errors
/// [`Error::InvalidArgument`] when a contact lies outside the motion or a
/// lifted target is not finite.
pub fn contacts_on_surface(
    skeleton: &Skeleton,
    motion: &Motion,
    contacts: &Contacts,
    surface: &dyn HeightField,
    ground: f64,
) -> Result<(FrameConstraints, Vec<LiftedContact>), Error> {
    let mut out = FrameConstraints::new();
    let mut lifts = Vec::new();
    let mut world: Vec<WorldTransform> = Vec::new();
    for foot in Foot::BOTH {
        let fc = contacts.foot(foot);
        let ankle = fc.heel_joint;
        for r in &fc.foot {
            if r.end > motion.len() || r.start >= r.end {
                return Err(Error::InvalidArgument(format!(
                    "{} foot contact {}..{} is outside the clip's {} frames",
                    foot.name(),
                    r.start,
                    r.end,
                    motion.len()
                )));
            }
            let mid = (r.start + r.end - 1) / 2;
            forward_kinematics_into(
                skeleton,
                motion.pose(mid),
                motion.frame_translations(mid),
                &mut world,
            );
            let p = world[ankle].position_world;
            let lift = surface.height(p.x, p.z) - ground;
            if !lift.is_finite() {
                return Err(Error::InvalidArgument(format!(
                    "the surface height under the {} foot at frame {mid} is not finite",
                    foot.name()
                )));
            }
            for f in r.clone() {
                forward_kinematics_into(
                    skeleton,
                    motion.pose(f),
                    motion.frame_translations(f),
                    &mut world,
                );
                let w = world[ankle];
                out.add(
                    f,
                    Constraint::position(
                        BodyPoint::joint(ankle),
                        w.position_world + DVec3::new(0.0, lift, 0.0),
                    )?,
                );
                out.add(
                    f,
                    Constraint::orientation(ankle, w.rotation_world)?.as_contact(true),
                );
            }
            lifts.push(LiftedContact {
                foot,
                frames: r.clone(),
                lift,
            });
        }
    }
    Ok((out, lifts))
}
