//! The applications of Sec. 6, as library functions.

pub mod edit;
pub mod morph;
pub mod retarget;
pub mod terrain;
pub mod transition;
