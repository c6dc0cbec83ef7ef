//! # nanompc-onboard: the reference NMPC as it runs on a microcontroller
//!
//! Everything the controller needs on the drone, in `f32`, with no heap and no `f64` on the
//! controller's path:
//!
//! - [`config`]: the reference problem of BENCHMARK.md (and the Crazyflie's variant) as `f32`
//!   constants folded at compile time.
//! - [`constraints`]: the floor, the tilt limit and up to four obstacle rows in `f32`, with the
//!   obstacles set (and checked) at run time.
//! - [`controller`]: [`OnboardNmpc`], the RTI solver on the rate model with RK4, over a buffer the
//!   caller owns (a `static` array on the MCU), and the stage references it is given.
//! - [`reference`]: what the controller tracks: hover, the reference helix (in `f32`), a
//!   setpoint extrapolated over the horizon, and a piecewise polynomial trajectory in the
//!   firmware's `poly4d` layout.
//! - [`obstacle_loop`]: the host's `pillar` scenario in `f32` for the constrained controller,
//!   with the clearance measured every 5 ms.
//! - [`plant`] and [`closed_loop`]: the reference plant in `f32` and the closed loop that the
//!   emulator programs (firmware/qemu) and the host tests run, instrumented through a [`Probe`]
//!   (instruction counter, stack painting) that each target supplies.
//!
//! The same code runs on the host (tests), on the emulated STM32F405 and on the emulated RV32IMC;
//! all three compute in IEEE `f32` with the same operations, so their closed-loop results agree
//! to the bit.

#![no_std]
#![warn(missing_docs)]

pub mod closed_loop;
pub mod config;
pub mod constraints;
pub mod controller;
pub mod obstacle_loop;
pub mod plant;
pub mod reference;

pub use closed_loop::{LoopResult, Probe, Scenario, StepCost};
pub use config::OnboardConfig;
pub use constraints::{OnboardConstraints, OnboardLimits};
pub use controller::{OnboardNmpc, RtiF32};
pub use nanompc_quad::{NU, NX};
pub use reference::{Reference, StageRef};
