//! What the simulator's integration tests share.

#![allow(dead_code)]

/// Asserts `|got - want| <= tol`, naming the quantity and the tolerance when it fails (a NaN
/// fails too).
#[track_caller]
pub fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    let diff = (got - want).abs();
    assert!(
        diff <= tol,
        "{what}: {got} vs {want} (|difference| {diff:e} > tolerance {tol:e})"
    );
}
