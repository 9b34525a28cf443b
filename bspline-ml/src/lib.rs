#![doc = include_str!("../README.md")]

mod basis;
mod error;
mod fit;
mod knots;
mod multilevel;
mod refine;
mod spline;
mod uniform;
mod value;

pub use basis::{cubic_basis, cubic_basis_derivative};
pub use error::Error;
pub use fit::FitScratch;
pub use knots::{Domain, KnotSpacing, Knots};
pub use multilevel::{Multilevel, MultilevelOptions, ResidualNorm};
pub use spline::Spline;
pub use uniform::UniformSpline;
pub use value::SplineValue;
