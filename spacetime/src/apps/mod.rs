//! The applications of Sec. 6, as library functions.

pub mod terrain;
