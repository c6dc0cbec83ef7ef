//! # nanompc-sim: closed-loop simulation
//!
//! A [`runner`] drives a [`Controller`] at its period against a [`Plant`] integrated more finely,
//! logging every control step; [`metrics`] turns the log into the summary the CLI prints.
//!
//! - [`plant`]: the reference problem's plant (the 10-state model, RK4 with 10 steps per period,
//!   quaternion re-normalised after each period).
//! - [`nmpc`]: the NMPC controller built on `nanompc-ocp`, with per-phase timing.
//! - [`scenario`]: named scenarios (hover, helix).

#![warn(missing_docs)]

pub mod controller;
pub mod log;
pub mod metrics;
pub mod nmpc;
pub mod plant;
pub mod runner;
pub mod scenario;
pub mod summary;

pub use controller::{Command, Controller, StepStats};
pub use plant::{Plant, RatePlant, State};
pub use runner::{RunConfig, RunResult, run};
pub use scenario::Scenario;

/// The README's Rust example, compiled and run as a doctest.
#[doc = include_str!("../../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
