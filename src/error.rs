//! The one error type of the core. Every fallible call returns it; the Python
//! layer maps it to exceptions in one place (`src/python/errors.rs`).

use core::fmt;

/// Errors raised by the models, the simulator and the estimators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// A parameter is outside its physical or numerical domain. `name` is the
    /// user-facing key (for example `wheels[2].inertia`; wheels 1-based).
    InvalidParameter {
        /// The parameter's user-facing name.
        name: &'static str,
        /// 1-based index of the wheel the parameter belongs to, 0 if none.
        wheel: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A matrix that must be symmetric positive definite is not (for example an
    /// innovation covariance whose Cholesky factorization failed).
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// An input value is NaN or infinite where a finite value is required.
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
    /// An argument has the wrong number of values.
    WrongLength {
        /// Which argument.
        what: &'static str,
        /// Values expected.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// Time did not increase from one step to the next.
    NonIncreasingTime {
        /// The previous time, s.
        previous: f64,
        /// The offending time, s.
        current: f64,
    },
}

/// Result alias of the core.
pub type Result<T> = core::result::Result<T, Error>;

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidParameter {
                name,
                wheel,
                reason,
            } => {
                if *wheel > 0 {
                    write!(f, "wheels[{wheel}].{name}: {reason}")
                } else {
                    write!(f, "{name}: {reason}")
                }
            }
            Error::NotPositiveDefinite { what } => {
                write!(f, "{what} is not positive definite")
            }
            Error::NonFinite { what } => write!(f, "{what} contains a non-finite value"),
            Error::WrongLength {
                what,
                expected,
                got,
            } => write!(f, "{what}: expected {expected} values, got {got}"),
            Error::NonIncreasingTime { previous, current } => write!(
                f,
                "time must increase strictly: t = {current} s after t = {previous} s"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for Error {}

/// Returns an [`Error::InvalidParameter`] unless `v` is finite and within
/// `[lo, hi]` (the physical range of a configuration value; `reason` states
/// it with its unit).
pub(crate) fn ensure_range(
    v: f64,
    lo: f64,
    hi: f64,
    name: &'static str,
    wheel: usize,
    reason: &'static str,
) -> Result<()> {
    ensure(v.is_finite() && (lo..=hi).contains(&v), name, wheel, reason)
}

/// Returns an [`Error::InvalidParameter`] unless `ok`.
pub(crate) fn ensure(
    ok: bool,
    name: &'static str,
    wheel: usize,
    reason: &'static str,
) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            wheel,
            reason,
        })
    }
}
