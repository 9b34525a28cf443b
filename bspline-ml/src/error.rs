//! The crate's error type.

/// What is wrong with the input of a constructor or a fit.
///
/// Errors are for malformed input only: a fit that leaves a residual above
/// the tolerance is a result ([`Multilevel::max_residual`](crate::Multilevel::max_residual)),
/// not an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A knot spacing that is not finite and strictly positive.
    #[error("knot spacing must be finite and > 0 frames, got {value}")]
    InvalidSpacing {
        /// The rejected spacing, in frames.
        value: f64,
    },
    /// A domain whose ends are not finite or whose start is after its end.
    #[error("domain [{t0}, {t1}] must have finite ends with t0 <= t1")]
    InvalidDomain {
        /// Start of the rejected domain, in frames.
        t0: f64,
        /// End of the rejected domain, in frames.
        t1: f64,
    },
    /// A value dimension of zero.
    #[error("value dimension must be at least 1")]
    ZeroDimension,
    /// The flat value buffer does not hold `params × dim` numbers.
    #[error("{params} parameters of dimension {dim} need {expected} values, got {got}")]
    LengthMismatch {
        /// Number of data parameters.
        params: usize,
        /// Value dimension (row stride).
        dim: usize,
        /// `params * dim`.
        expected: usize,
        /// Length of the value buffer.
        got: usize,
    },
    /// A value (or a control point) whose dimension differs from the others.
    #[error("value {index} has dimension {got}, expected {expected}")]
    DimensionMismatch {
        /// Index of the offending value.
        index: usize,
        /// The dimension of the first value (or of the spline).
        expected: usize,
        /// The dimension of this value.
        got: usize,
    },
    /// A data parameter that is NaN or infinite.
    #[error("parameter of point {index} is not finite: {value}")]
    NonFiniteParam {
        /// Index of the data point.
        index: usize,
        /// The rejected parameter, in frames.
        value: f64,
    },
    /// A data value component that is NaN or infinite.
    #[error("component {component} of point {index} is not finite: {value}")]
    NonFiniteValue {
        /// Index of the data point (or control point).
        index: usize,
        /// Index of the component within the value.
        component: usize,
        /// The rejected component.
        value: f64,
    },
    /// A data parameter outside the spline's domain.
    #[error("parameter of point {index} is {value}, outside the domain [{t0}, {t1}]")]
    ParamOutOfDomain {
        /// Index of the data point.
        index: usize,
        /// The rejected parameter, in frames.
        value: f64,
        /// Start of the domain, in frames.
        t0: f64,
        /// End of the domain, in frames.
        t1: f64,
    },
    /// A control-point buffer whose length does not match the knots.
    #[error("{expected} control numbers expected ((n + 3) × dim), got {got}")]
    ControlLength {
        /// `(n + 3) * dim`.
        expected: usize,
        /// Length of the given buffer.
        got: usize,
    },
    /// A multilevel tolerance that is negative or NaN.
    #[error("tolerance must be >= 0 and not NaN, got {value}")]
    InvalidTolerance {
        /// The rejected tolerance.
        value: f64,
    },
    /// A multilevel level count of zero, or one so large that the finest
    /// grid cannot be represented.
    #[error("level count must be in 1..={max}, got {value}")]
    InvalidLevels {
        /// The rejected level count.
        value: usize,
        /// The largest accepted level count.
        max: usize,
    },
    /// Two splines that cannot be added or merged because their knot grids
    /// do not nest.
    #[error("knot grids do not nest: {reason}")]
    KnotsDoNotNest {
        /// Which property differs.
        reason: &'static str,
    },
}
