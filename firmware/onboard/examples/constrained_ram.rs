//! The constrained controller's buffer, in bytes, by horizon and rows per stage, with and without
//! the dual active-set method's scratch (the engine's `Dims::buffer_len`, the same `const fn`
//! the static buffers are sized with). `cargo run -p nanompc-onboard --example constrained_ram`
//!
//! The controller's struct comes on top (measured on the Cortex-M4F by `cargo xtask onboard`).

use nanompc_ocp::{Dims, QpMethod};
use nanompc_quad::{NU, NX};

fn bytes(n: usize, rows: usize, active_set: bool) -> usize {
    let d = Dims::new(NX, NU, n)
        .with_method(QpMethod::Auto)
        .with_rows(rows);
    4 * if active_set {
        d.buffer_len()
    } else {
        d.without_active_set().buffer_len()
    }
}

fn main() {
    println!(
        "buffer bytes (f32): N, rows per stage, interior point only, with the active-set scratch"
    );
    for n in [5, 6, 7, 8, 10, 20] {
        for rows in [0, 1, 2, 3, 6] {
            println!(
                "N = {n:>2}  rows {rows}  {:>6} B  {:>6} B",
                bytes(n, rows, false),
                bytes(n, rows, true)
            );
        }
    }
}
