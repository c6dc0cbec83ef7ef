//! The condensed QP of one RTI step, solved three ways: Clarabel, our interior point forced, and
//! our QP step as the RTI solver runs it.
//!
//! ```text
//!   min 0.5 z' H z + g' z   s.t.  lb <= z <= ub          (z = the N NU input steps)
//! ```
//! For Clarabel (`min 0.5 x' P x + q' x, A x + s = b, s in K`) the box becomes
//! `A = [I; -I]`, `b = [ub; -lb]`, `K = R_+^{2 n}`, and `P` is the upper triangle of `H` in
//! compressed-column form. Our packed lower triangle is stored row by row, and row `j` of the
//! lower triangle is column `j` of the upper one, so `P`'s values are our packed array as it is.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus, SupportedConeT,
};
use nanompc_ocp::CondensedQp;
use nanompc_ocp::linalg::{cholesky_packed, cholesky_solve_packed, packed_len, row_start};
use nanompc_ocp::qp::{BoxQp, IpmSettings, IpmWork, QpStatus, ipm_work_len, solve_box_qp};

/// An owned copy of a condensed QP.
#[derive(Clone, Debug, PartialEq)]
pub struct OwnedQp {
    /// Variables.
    pub n: usize,
    /// Packed lower triangle of `H`.
    pub h: Vec<f64>,
    /// Gradient.
    pub g: Vec<f64>,
    /// Lower bounds.
    pub lb: Vec<f64>,
    /// Upper bounds.
    pub ub: Vec<f64>,
}

impl OwnedQp {
    /// Copies the solver's QP.
    pub fn of(qp: &CondensedQp<'_, f64>) -> Self {
        Self {
            n: qp.n,
            h: qp.h[..packed_len(qp.n)].to_vec(),
            g: qp.g[..qp.n].to_vec(),
            lb: qp.lb[..qp.n].to_vec(),
            ub: qp.ub[..qp.n].to_vec(),
        }
    }

    /// As our interior point's input.
    pub fn box_qp(&self) -> BoxQp<'_, f64> {
        BoxQp {
            n: self.n,
            h: &self.h,
            g: &self.g,
            lb: &self.lb,
            ub: &self.ub,
        }
    }

    /// `0.5 z' H z + g' z`.
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut hz = vec![0.0; self.n];
        nanompc_ocp::linalg::symv_packed(self.n, &self.h, z, &mut hz);
        (0..self.n).map(|i| z[i] * (0.5 * hz[i] + self.g[i])).sum()
    }

    /// The number of bounds active at `z` (within `tol`).
    pub fn active_bounds(&self, z: &[f64], tol: f64) -> usize {
        (0..self.n)
            .filter(|&i| z[i] - self.lb[i] <= tol || self.ub[i] - z[i] <= tol)
            .count()
    }
}

/// Clarabel's settings for the comparison: its defaults (equilibration on, QDLDL), quiet,
/// gap and feasibility tolerances 1e-8 like our QP's.
pub fn clarabel_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-8)
        .tol_gap_rel(1e-8)
        .tol_feas(1e-8)
        // No effect on these data (no infinite bounds); off so that data updates are allowed.
        .presolve_enable(false)
        .build()
        .expect("valid Clarabel settings")
}

/// Clarabel's problem data for one QP.
#[derive(Debug)]
pub struct ClarabelData {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl ClarabelData {
    /// The data of `qp` (allocates; done outside the timed region).
    pub fn of(qp: &OwnedQp) -> Self {
        let n = qp.n;
        let colptr = (0..=n).map(row_start).collect();
        let rowval = (0..n).flat_map(|j| 0..=j).collect();
        let p = CscMatrix::new(n, n, colptr, rowval, qp.h.clone());
        let a = CscMatrix::new(
            2 * n,
            n,
            (0..=n).map(|j| 2 * j).collect(),
            (0..n).flat_map(|j| [j, n + j]).collect(),
            (0..n).flat_map(|_| [1.0, -1.0]).collect(),
        );
        let mut b = qp.ub.clone();
        b.extend(qp.lb.iter().map(|v| -v));
        Self {
            p,
            q: qp.g.clone(),
            a,
            b,
            cones: vec![NonnegativeConeT(2 * n)],
        }
    }
}

/// What a Clarabel solve reports.
#[derive(Clone, Debug, PartialEq)]
pub struct ClarabelResult {
    /// Solved to the tolerances.
    pub solved: bool,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Primal solution.
    pub z: Vec<f64>,
}

/// Builds a Clarabel solver on `data` (setup: equilibration, KKT pattern, symbolic
/// factorisation).
pub fn clarabel_setup(data: &ClarabelData) -> DefaultSolver<f64> {
    DefaultSolver::new(
        &data.p,
        &data.q,
        &data.a,
        &data.b,
        &data.cones,
        clarabel_settings(),
    )
    .expect("valid Clarabel problem")
}

/// Solves on an existing solver and reports.
pub fn clarabel_solve(solver: &mut DefaultSolver<f64>) -> ClarabelResult {
    solver.solve();
    clarabel_result(solver)
}

/// The result of the last solve (copies the solution).
pub fn clarabel_result(solver: &DefaultSolver<f64>) -> ClarabelResult {
    ClarabelResult {
        solved: solver.solution.status == SolverStatus::Solved,
        iterations: solver.solution.iterations,
        z: solver.solution.x.clone(),
    }
}

/// Overwrites an existing solver's `P`, `q` and `b` (same sparsity) for the next solve, reusing
/// its equilibration and symbolic factorisation (Clarabel's data-update path).
pub fn clarabel_update(solver: &mut DefaultSolver<f64>, data: &ClarabelData) {
    solver
        .update_P(&data.p.nzval)
        .and_then(|_| solver.update_q(&data.q))
        .and_then(|_| solver.update_b(&data.b))
        .expect("data updates are allowed (presolve off, no zeros dropped)");
}

/// Our interior point's work space.
#[derive(Debug)]
pub struct OurQp {
    n: usize,
    buf: Vec<f64>,
    /// The factor of `H` and the unconstrained minimiser of the "as run" path.
    l: Vec<f64>,
    settings: IpmSettings<f64>,
}

/// How our QP step solved a QP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OurInfo {
    /// Solved to the tolerance (always true for the unconstrained shortcut).
    pub solved: bool,
    /// Interior-point iterations (0: the unconstrained minimiser was inside the box).
    pub iterations: usize,
}

impl OurQp {
    /// Work space for `n` variables with the reference settings (tolerance 1e-8, 50 iterations).
    pub fn new(n: usize) -> Self {
        Self {
            n,
            buf: vec![0.0; ipm_work_len(n)],
            l: vec![0.0; packed_len(n)],
            settings: IpmSettings {
                tol: 1e-8,
                max_iter: 50,
                ..IpmSettings::default()
            },
        }
    }

    /// The primal solution of the last solve.
    pub fn z(&self) -> &[f64] {
        &self.buf[..self.n]
    }

    /// The interior point on every QP (`warm = false`: from the centre of the box).
    pub fn ipm_cold(&mut self, qp: &OwnedQp) -> OurInfo {
        let mut w = IpmWork::from_slice(qp.n, &mut self.buf).expect("work space sized for n");
        let info = solve_box_qp(&qp.box_qp(), &mut w, &self.settings, false).expect("QP solves");
        OurInfo {
            solved: info.status == QpStatus::Solved,
            iterations: info.iterations,
        }
    }

    /// Factorises `H` and writes the unconstrained minimiser `-H^{-1} g` into `z`; returns
    /// whether it lies inside the box.
    fn unconstrained(&mut self, qp: &OwnedQp) -> bool {
        let n = qp.n;
        assert!(cholesky_packed(n, &qp.h, &[], &mut self.l), "H is definite");
        let z = &mut self.buf[..n];
        for i in 0..n {
            z[i] = -qp.g[i];
        }
        cholesky_solve_packed(n, &self.l, z);
        (0..n).all(|i| z[i] >= qp.lb[i] && z[i] <= qp.ub[i])
    }

    /// The interior point on every QP, warm started as the RTI solver does: from the
    /// unconstrained minimiser moved into the box (its factorisation and solve included).
    pub fn ipm_warm(&mut self, qp: &OwnedQp) -> OurInfo {
        self.unconstrained(qp);
        self.ipm_from_z(qp)
    }

    /// Our QP step as the RTI solver runs it: factor `H` (in the solver this happens in
    /// `prepare`), the unconstrained minimiser, and the interior point (warm from it) only if
    /// the minimiser is outside the box.
    pub fn as_run(&mut self, qp: &OwnedQp) -> OurInfo {
        if self.unconstrained(qp) {
            OurInfo {
                solved: true,
                iterations: 0,
            }
        } else {
            self.ipm_from_z(qp)
        }
    }

    fn ipm_from_z(&mut self, qp: &OwnedQp) -> OurInfo {
        let mut w = IpmWork::from_slice(qp.n, &mut self.buf).expect("work space sized for n");
        let info = solve_box_qp(&qp.box_qp(), &mut w, &self.settings, true).expect("QP solves");
        OurInfo {
            solved: info.status == QpStatus::Solved,
            iterations: info.iterations,
        }
    }
}

/// `max_i |a_i - b_i|`.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The exact solution of a box QP by an active-set iteration started from an approximate
/// solution `z`: bounds within `1e-6 (1 + ub - lb)` of `z` are fixed, the free variables solve
/// `H_FF z_F = -(g_F + H_FA z_A)` by Cholesky; free variables outside the box are then fixed at
/// the bound they cross, fixed ones whose multiplier has the wrong sign are freed, until neither
/// happens (at most `2 n` rounds, else `None`). An independent reference for the agreement
/// checks, exact to rounding once the active set is right (for a QP whose unconstrained
/// minimiser is inside the box it is that minimiser).
pub fn polish(qp: &OwnedQp, z: &[f64]) -> Option<Vec<f64>> {
    let n = qp.n;
    let h = |i: usize, j: usize| {
        let (a, b) = if i >= j { (i, j) } else { (j, i) };
        qp.h[row_start(a) + b]
    };
    let mut fixed: Vec<Option<f64>> = (0..n)
        .map(|i| {
            let d = 1e-6 * (1.0 + qp.ub[i] - qp.lb[i]);
            if z[i] - qp.lb[i] <= d {
                Some(qp.lb[i])
            } else if qp.ub[i] - z[i] <= d {
                Some(qp.ub[i])
            } else {
                None
            }
        })
        .collect();
    let g_scale = 1.0 + qp.g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut out = vec![0.0; n];
    let mut grad = vec![0.0; n];
    for _ in 0..=2 * n {
        for i in 0..n {
            out[i] = fixed[i].unwrap_or(0.0);
        }
        let free: Vec<usize> = (0..n).filter(|&i| fixed[i].is_none()).collect();
        let nf = free.len();
        let mut hf = vec![0.0; packed_len(nf)];
        let mut rhs = vec![0.0; nf];
        for (a, &i) in free.iter().enumerate() {
            for (b, &j) in free.iter().enumerate().take(a + 1) {
                hf[row_start(a) + b] = h(i, j);
            }
            let mut r = -qp.g[i];
            for j in 0..n {
                if fixed[j].is_some() {
                    r -= h(i, j) * out[j];
                }
            }
            rhs[a] = r;
        }
        let mut l = vec![0.0; packed_len(nf)];
        if !cholesky_packed(nf, &hf, &[], &mut l) {
            return None;
        }
        cholesky_solve_packed(nf, &l, &mut rhs);
        for (a, &i) in free.iter().enumerate() {
            out[i] = rhs[a];
        }
        nanompc_ocp::linalg::symv_packed(n, &qp.h, &out, &mut grad);
        let mut changed = false;
        for i in 0..n {
            let r = grad[i] + qp.g[i];
            let w = 1e-12 * (1.0 + qp.ub[i] - qp.lb[i]);
            match fixed[i] {
                None if out[i] < qp.lb[i] - w => fixed[i] = Some(qp.lb[i]),
                None if out[i] > qp.ub[i] + w => fixed[i] = Some(qp.ub[i]),
                // At the lower bound the multiplier is r >= 0, at the upper one -r >= 0.
                Some(b) if b == qp.lb[i] && r < -1e-12 * g_scale => fixed[i] = None,
                Some(b) if b == qp.ub[i] && r > 1e-12 * g_scale => fixed[i] = None,
                _ => continue,
            }
            changed = true;
        }
        if !changed {
            return Some(out);
        }
    }
    None
}
