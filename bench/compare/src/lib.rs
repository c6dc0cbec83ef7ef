//! # nanompc-compare: nanompc side by side with OpEn and Clarabel on the reference problem
//!
//! - [`problem`]: the reference problem of BENCHMARK.md, one builder for every solver;
//! - [`shooting`]: the OCP in single-shooting form with an exact adjoint gradient (for OpEn);
//! - [`open`]: OpEn's PANOC on it, warm started, with the tolerance mapped onto ours;
//! - [`qp`]: the condensed QP of an RTI step for Clarabel and for our interior point;
//! - [`mod@bench`]: the closed loop that times them all at the same measured states.
//!
//! A workspace of its own, so that the main workspace never builds optimization_engine or
//! clarabel. Run with
//! `cargo run --release --manifest-path bench/compare/Cargo.toml -- --horizon 10`.

#![warn(missing_docs)]

pub mod bench;
pub mod open;
pub mod problem;
pub mod qp;
pub mod shooting;
