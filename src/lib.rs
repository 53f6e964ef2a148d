#![cfg_attr(not(feature = "std"), no_std)]
// one exception, `estimators::bank`: the AVX2 build of a pack's filter step,
// called only where the processor has been found to support AVX2
#![deny(unsafe_code)]
#![deny(missing_docs)]
// Index loops mirror the equations (sums over wheels and hypotheses).
#![allow(clippy::needless_range_loop)]
#![doc = include_str!("../README.md")]

pub mod error;
pub mod estimators;
pub mod math;
pub mod models;
pub mod replay;
pub mod sim;

pub use error::{Error, Result};

#[cfg(feature = "python")]
mod python;
