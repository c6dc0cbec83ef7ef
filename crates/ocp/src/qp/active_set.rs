//! A dual active-set method (Goldfarb and Idnani) for the QP with soft rows, on the factor of
//! `H` the preparation phase already made.
//!
//! The QP of an RTI step with path constraints is
//! ```text
//!   min 0.5 z' H z + g' z + sum_j (l1_j s_j + 0.5 l2_j s_j^2)
//!   s.t. c_j + (G z)_j <= s_j,  s_j >= 0,  lb <= z <= ub,
//! ```
//! a strictly convex QP in `(z, s)` when every `l2_j > 0`. The dual method starts from the
//! minimiser with every soft slack held at zero (`z = -H^{-1} g`, `s = 0`, multipliers `l1` of
//! `s >= 0`: dual feasible), then adds the most violated constraint and moves along the
//! primal-dual direction, dropping constraints whose multiplier would turn negative, until none is
//! violated. It needs only solves with `H` (one per added constraint: the factor is never
//! changed) and a small dense Schur complement `N' H^{-1} N` of the active set, so a QP with a
//! few active constraints costs a few Riccati solves, against one factorisation per iteration
//! for the interior point. The solution is exact (to rounding): no barrier, no tolerance on
//! complementarity.
//!
//! It gives up (and the caller falls back to the interior point) when a row has `l2 = 0`, the
//! active set would exceed [`MAX_ACTIVE`], the Schur complement loses definiteness (nearly
//! dependent constraints), or after [`MAX_STEPS`] steps.

use crate::linalg::split_equal;
use crate::qp::KktSystem;
use crate::real::Real;

/// Largest active set.
pub const MAX_ACTIVE: usize = 48;
/// Largest number of steps (adds and drops).
pub const MAX_STEPS: usize = 200;

/// Scratch the method needs for `n` variables and `m` rows, in `T`s.
pub const fn active_set_len(n: usize, m: usize) -> usize {
    MAX_ACTIVE * (n + m) + 2 * MAX_ACTIVE * MAX_ACTIVE + MAX_ACTIVE + 4 * n + 8 * m
}

/// Why the method gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActiveSetError {
    /// A row without a quadratic slack weight (the QP is not strictly convex in `s`).
    NotStrictlyConvex,
    /// The scratch buffer is too short.
    Dimension,
    /// More than [`MAX_ACTIVE`] active constraints.
    TooManyActive,
    /// The active set's Schur complement is not positive definite (dependent constraints).
    Degenerate,
    /// [`MAX_STEPS`] reached.
    MaxSteps,
    /// Non-finite numbers appeared.
    NonFinite,
}

impl core::fmt::Display for ActiveSetError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ActiveSetError::NotStrictlyConvex => "a row without a quadratic slack weight",
            ActiveSetError::Dimension => "active-set scratch too short",
            ActiveSetError::TooManyActive => "more active constraints than MAX_ACTIVE",
            ActiveSetError::Degenerate => "dependent active constraints",
            ActiveSetError::MaxSteps => "MAX_STEPS reached",
            ActiveSetError::NonFinite => "non-finite numbers",
        })
    }
}

impl core::error::Error for ActiveSetError {}

impl ActiveSetError {
    /// A short machine-readable name (`not_strictly_convex`, ...).
    pub fn as_str(&self) -> &'static str {
        match self {
            ActiveSetError::NotStrictlyConvex => "not_strictly_convex",
            ActiveSetError::Dimension => "dimension",
            ActiveSetError::TooManyActive => "too_many_active",
            ActiveSetError::Degenerate => "degenerate",
            ActiveSetError::MaxSteps => "max_steps",
            ActiveSetError::NonFinite => "non_finite",
        }
    }
}

/// What a successful solve reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveSetInfo<T> {
    /// Steps taken (constraints added plus dropped).
    pub steps: usize,
    /// Constraints active at the solution.
    pub active: usize,
    /// Largest soft slack.
    pub slack_max: T,
}

/// A constraint of the QP in `(z, s)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Con {
    /// Row `j`: `(G z)_j - s_j <= -c_j`.
    Row(u32),
    /// `-s_j <= 0`.
    Slack(u32),
    /// `z_i <= ub_i`.
    Upper(u32),
    /// `-z_i <= -lb_i`.
    Lower(u32),
}

/// The active set of a solve, kept to start the next one from (the constraints of consecutive
/// RTI steps are nearly the same): row and bound constraints, in the order they were added.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WarmSet {
    ids: [Con; MAX_ACTIVE],
    n: usize,
}

impl Default for WarmSet {
    fn default() -> Self {
        Self {
            ids: [Con::Slack(0); MAX_ACTIVE],
            n: 0,
        }
    }
}

/// The soft rows: constants, weights and which rows take part (1) or not (0).
#[derive(Clone, Copy, Debug)]
pub struct Rows<'a, T> {
    /// Constant part of each row.
    pub c: &'a [T],
    /// Linear slack weights.
    pub l1: &'a [T],
    /// Quadratic slack weights (all positive for the rows that take part).
    pub l2: &'a [T],
    /// 1 for a row that takes part.
    pub on: &'a [T],
}

struct Work<'a, T> {
    w: &'a mut [T],
    /// `G` times the input part of each active column (zero for slack bounds).
    gw: &'a mut [T],
    s: &'a mut [T],
    l: &'a mut [T],
    u: &'a mut [T],
    vz: &'a mut [T],
    dz: &'a mut [T],
    xs: &'a mut [T],
    vs: &'a mut [T],
    ds: &'a mut [T],
    gx: &'a mut [T],
    gv: &'a mut [T],
    e: &'a mut [T],
    /// Activity flags (0/1): rows, slack bounds (`m` each), upper, lower bounds (`n` each).
    flags: &'a mut [T],
}

fn carve<T>(n: usize, m: usize, buf: &mut [T]) -> Option<Work<'_, T>> {
    if buf.len() < active_set_len(n, m) {
        return None;
    }
    let (w, r) = buf.split_at_mut(MAX_ACTIVE * n);
    let (gw, r) = r.split_at_mut(MAX_ACTIVE * m);
    let (s, r) = r.split_at_mut(MAX_ACTIVE * MAX_ACTIVE);
    let (l, r) = r.split_at_mut(MAX_ACTIVE * MAX_ACTIVE);
    let (u, r) = r.split_at_mut(MAX_ACTIVE);
    let (zs, r) = r.split_at_mut(2 * n);
    let [vz, dz] = split_equal(zs, n);
    let (rows, r) = r.split_at_mut(6 * m);
    let [xs, vs, ds, gx, gv, e] = split_equal(rows, m);
    let (flags, _) = r.split_at_mut(2 * m + 2 * n);
    Some(Work {
        w,
        gw,
        s,
        l,
        u,
        vz,
        dz,
        xs,
        vs,
        ds,
        gx,
        gv,
        e,
        flags,
    })
}

/// Cholesky of the leading `q x q` block of `s` (row-major, stride `MAX_ACTIVE`) into `l`.
fn chol<T: Real>(q: usize, s: &[T], l: &mut [T]) -> bool {
    for j in 0..q {
        let mut d = s[j * MAX_ACTIVE + j];
        for k in 0..j {
            d -= l[j * MAX_ACTIVE + k] * l[j * MAX_ACTIVE + k];
        }
        if !(d > T::ZERO) || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        l[j * MAX_ACTIVE + j] = d;
        for i in j + 1..q {
            let mut v = s[i * MAX_ACTIVE + j];
            for k in 0..j {
                v -= l[i * MAX_ACTIVE + k] * l[j * MAX_ACTIVE + k];
            }
            l[i * MAX_ACTIVE + j] = v / d;
        }
    }
    true
}

/// Extends the Cholesky factor of the leading `(q-1) x (q-1)` block of `s` by its row `q - 1`.
fn chol_append<T: Real>(q: usize, s: &[T], l: &mut [T]) -> bool {
    let r = q - 1;
    let mut d = s[r * MAX_ACTIVE + r];
    for i in 0..r {
        let mut v = s[r * MAX_ACTIVE + i];
        for k in 0..i {
            v -= l[r * MAX_ACTIVE + k] * l[i * MAX_ACTIVE + k];
        }
        let v = v / l[i * MAX_ACTIVE + i];
        l[r * MAX_ACTIVE + i] = v;
        d -= v * v;
    }
    if !(d > T::ZERO) || !d.is_finite() {
        return false;
    }
    l[r * MAX_ACTIVE + r] = d.sqrt();
    true
}

/// `x = (L L')^{-1} x` for the leading `q` block.
fn chol_solve<T: Real>(q: usize, l: &[T], x: &mut [T]) {
    for i in 0..q {
        let mut v = x[i];
        for k in 0..i {
            v -= l[i * MAX_ACTIVE + k] * x[k];
        }
        x[i] = v / l[i * MAX_ACTIVE + i];
    }
    for i in (0..q).rev() {
        let mut v = x[i];
        for k in i + 1..q {
            v -= l[k * MAX_ACTIVE + i] * x[k];
        }
        x[i] = v / l[i * MAX_ACTIVE + i];
    }
}

/// Solves the soft QP. On entry `sys` holds the factor of `H` (so `sys.solve` applies
/// `H^{-1}`) and its rows mask selects `rows.on`; `z` is `-H^{-1} g`. On exit `z` and `sig` (the
/// soft slacks, 0 for rows that do not take part) are the solution.
///
/// The steps: `State::start` (every soft slack on its bound), then while a constraint is
/// violated (`State::most_violated`, the previous solve's set first): its direction
/// (`State::direction`), and partial steps (`State::step`) that remove active constraints
/// (`State::remove`) until a full step adds it (`State::add`); `State::finish` writes the
/// solution and keeps the set for the next solve.
#[allow(clippy::too_many_arguments)]
pub fn solve_soft_active_set<T: Real, K: KktSystem<T>>(
    sys: &mut K,
    lb: &[T],
    ub: &[T],
    rows: Rows<'_, T>,
    z: &mut [T],
    sig: &mut [T],
    buf: &mut [T],
    tol: T,
    warm: &mut WarmSet,
) -> Result<ActiveSetInfo<T>, ActiveSetError> {
    let n = sys.dim();
    let m = rows.c.len();
    let wk = carve(n, m, buf).ok_or(ActiveSetError::Dimension)?;
    if sig.len() < m || z.len() < n || lb.len() < n || ub.len() < n || sys.rows() < m {
        return Err(ActiveSetError::Dimension);
    }
    let b = Bounds { lb, ub };
    let mut st = State::start(n, m, wk, rows)?;
    sys.rows_mul(z, st.wk.gx);
    // The last solve's constraints are tried first, in their order, each one while violated.
    let mut warm_next = WarmCursor {
        prev: *warm,
        next: 0,
    };
    let mut steps = 0usize;
    while let Some(p) = st.most_violated(&mut warm_next, z, rows, b, tol) {
        st.direction(sys, p, rows);
        // p's multiplier so far.
        let mut up = T::ZERO;
        loop {
            steps += 1;
            if steps > MAX_STEPS {
                return Err(ActiveSetError::MaxSteps);
            }
            match st.step(p, z, rows, b, &mut up)? {
                Step::Add => {
                    st.add(p, up)?;
                    break;
                }
                Step::Remove(k) => st.remove(k)?,
            }
        }
    }
    st.finish(warm, rows, z, sig, steps)
}

/// The box of the inputs.
#[derive(Clone, Copy)]
struct Bounds<'a, T> {
    lb: &'a [T],
    ub: &'a [T],
}

/// Where the previous solve's active set is in being tried again.
struct WarmCursor {
    prev: WarmSet,
    next: usize,
}

/// What a partial step ended on.
enum Step {
    /// The violated constraint's own step was the shorter one: it joins the active set.
    Add,
    /// The multiplier of active constraint `k` reached zero first: it leaves.
    Remove(usize),
}

impl<T: Real> Rows<'_, T> {
    #[inline(always)]
    fn takes_part(&self, j: usize) -> bool {
        self.on[j] != T::ZERO
    }
}

/// The dual method's state: the active constraints `act[..q]` (their multipliers in `wk.u`,
/// their `H^{-1} n_a` in `wk.w`, the Schur complement `S = N' H^{-1} N` and its factor) and the
/// primal point's slacks and rows (`wk.xs`, `wk.gx = G z`).
struct State<'a, T> {
    n: usize,
    m: usize,
    act: [Con; MAX_ACTIVE],
    q: usize,
    wk: Work<'a, T>,
}

impl<'a, T: Real> State<'a, T> {
    /// Every soft slack of a row that takes part held at zero by its bound, with multiplier
    /// `l1` (dual feasible); `S = diag(1 / l2)`.
    #[inline(always)]
    fn start(
        n: usize,
        m: usize,
        wk: Work<'a, T>,
        rows: Rows<'_, T>,
    ) -> Result<Self, ActiveSetError> {
        let mut st = Self {
            n,
            m,
            act: [Con::Slack(0); MAX_ACTIVE],
            q: 0,
            wk,
        };
        let wk = &mut st.wk;
        wk.flags.iter_mut().for_each(|f| *f = T::ZERO);
        for j in 0..m {
            wk.xs[j] = T::ZERO;
            if !rows.takes_part(j) {
                continue;
            }
            if !(rows.l2[j] > T::ZERO) {
                return Err(ActiveSetError::NotStrictlyConvex);
            }
            if st.q == MAX_ACTIVE {
                return Err(ActiveSetError::TooManyActive);
            }
            let q = st.q;
            st.act[q] = Con::Slack(j as u32);
            wk.flags[m + j] = T::ONE;
            wk.u[q] = rows.l1[j];
            wk.w[q * n..(q + 1) * n]
                .iter_mut()
                .for_each(|x| *x = T::ZERO);
            st.q += 1;
        }
        let q = st.q;
        for a in 0..q {
            for b in 0..q {
                wk.s[a * MAX_ACTIVE + b] = T::ZERO;
            }
            if let Con::Slack(j) = st.act[a] {
                wk.s[a * MAX_ACTIVE + a] = T::ONE / rows.l2[j as usize];
            }
        }
        if !chol(q, wk.s, wk.l) {
            return Err(ActiveSetError::Degenerate);
        }
        Ok(st)
    }

    /// Index of a constraint in the flags.
    #[inline(always)]
    fn slot(&self, c: Con) -> usize {
        match c {
            Con::Row(j) => j as usize,
            Con::Slack(j) => self.m + j as usize,
            Con::Upper(i) => 2 * self.m + i as usize,
            Con::Lower(i) => 2 * self.m + self.n + i as usize,
        }
    }

    #[inline(always)]
    fn is_active(&self, c: Con) -> bool {
        self.wk.flags[self.slot(c)] != T::ZERO
    }

    /// The next constraint to add: the previous solve's next one that is violated by more than
    /// `tol`, else the most violated inactive one, if by more than `tol`.
    #[inline(always)]
    fn most_violated(
        &self,
        warm: &mut WarmCursor,
        z: &[T],
        rows: Rows<'_, T>,
        b: Bounds<'_, T>,
        tol: T,
    ) -> Option<Con> {
        let (n, m) = (self.n, self.m);
        let valid = |c: Con| match c {
            Con::Row(j) | Con::Slack(j) => (j as usize) < m && rows.takes_part(j as usize),
            Con::Upper(i) | Con::Lower(i) => (i as usize) < n,
        };
        let wk = &self.wk;
        while warm.next < warm.prev.n {
            let c = warm.prev.ids[warm.next];
            warm.next += 1;
            if valid(c)
                && !self.is_active(c)
                && violation(c, z, wk.gx, wk.xs, rows, b.lb, b.ub) > tol
            {
                return Some(c);
            }
        }
        let mut best = (T::ZERO, None::<Con>);
        for j in 0..m {
            if !rows.takes_part(j) {
                continue;
            }
            let v = rows.c[j] + wk.gx[j] - wk.xs[j];
            if v > best.0 && !self.is_active(Con::Row(j as u32)) {
                best = (v, Some(Con::Row(j as u32)));
            }
            let v = -wk.xs[j];
            if v > best.0 && !self.is_active(Con::Slack(j as u32)) {
                best = (v, Some(Con::Slack(j as u32)));
            }
        }
        for i in 0..n {
            let v = z[i] - b.ub[i];
            if v > best.0 && !self.is_active(Con::Upper(i as u32)) {
                best = (v, Some(Con::Upper(i as u32)));
            }
            let v = b.lb[i] - z[i];
            if v > best.0 && !self.is_active(Con::Lower(i as u32)) {
                best = (v, Some(Con::Lower(i as u32)));
            }
        }
        match best.1 {
            Some(p) if best.0 > tol => Some(p),
            _ => None,
        }
    }

    /// `v = H^{-1} n_p` (input part `wk.vz`, slack part `wk.vs`: one entry at most) and
    /// `wk.gv = G vz`.
    #[inline(always)]
    fn direction<K: KktSystem<T>>(&mut self, sys: &mut K, p: Con, rows: Rows<'_, T>) {
        let wk = &mut self.wk;
        wk.vs.iter_mut().for_each(|x| *x = T::ZERO);
        wk.vz.iter_mut().for_each(|x| *x = T::ZERO);
        match p {
            Con::Row(j) => {
                let j = j as usize;
                wk.e.iter_mut().for_each(|x| *x = T::ZERO);
                wk.e[j] = T::ONE;
                sys.rows_tmul_add(wk.e, wk.vz);
                sys.solve(wk.vz);
                wk.vs[j] = -T::ONE / rows.l2[j];
            }
            Con::Slack(j) => wk.vs[j as usize] = -T::ONE / rows.l2[j as usize],
            Con::Upper(i) | Con::Lower(i) => {
                let sgn = if matches!(p, Con::Upper(_)) {
                    T::ONE
                } else {
                    -T::ONE
                };
                wk.vz[i as usize] = sgn;
                sys.solve(wk.vz);
            }
        }
        if matches!(p, Con::Slack(_)) {
            wk.gv.iter_mut().for_each(|x| *x = T::ZERO);
        } else {
            sys.rows_of_last_solve(wk.vz, wk.gv);
        }
    }

    /// One step towards satisfying `p`: raising its multiplier `up` by `t` moves the primal
    /// point by `-t d` and the active multipliers by `-t r` (`Self::directions`); `t` is the
    /// shorter of p's full step and the first active multiplier's reaching zero.
    #[inline(always)]
    fn step(
        &mut self,
        p: Con,
        z: &mut [T],
        rows: Rows<'_, T>,
        b: Bounds<'_, T>,
        up: &mut T,
    ) -> Result<Step, ActiveSetError> {
        let q = self.q;
        let (nv_, r) = self.directions(rows);
        let wk = &self.wk;
        // n_p' d = n_p' v - (N' v)' r (H^{-1} symmetric), and the violation of p now.
        let mut np_d = dot_con(p, wk.vz, wk.gv, wk.vs);
        for a in 0..q {
            np_d -= nv_[a] * r[a];
        }
        let viol = violation(p, z, wk.gx, wk.xs, rows, b.lb, b.ub);
        // Partial step: the first active multiplier to reach zero.
        let mut t1 = T::INFINITY;
        let mut k = usize::MAX;
        for a in 0..q {
            if r[a] > T::ZERO {
                let t = wk.u[a] / r[a];
                if t < t1 {
                    t1 = t;
                    k = a;
                }
            }
        }
        let full = np_d > T::EPSILON * T::of(100.0);
        let t2 = if full { viol / np_d } else { T::INFINITY };
        let t = t1.min(t2);
        if !t.is_finite() {
            return Err(ActiveSetError::Degenerate);
        }
        // p's violation falls by t n_p' d.
        if full {
            self.move_primal(z, t, &r);
        }
        let wk = &mut self.wk;
        for a in 0..q {
            wk.u[a] -= t * r[a];
        }
        *up += t;
        Ok(if t2 <= t1 { Step::Add } else { Step::Remove(k) })
    }

    /// `N' v` and `r = S^{-1} N' v` (returned), and the primal direction `d = v - W r` (input
    /// part `wk.dz`, slack part `wk.ds`).
    #[inline(always)]
    fn directions(&mut self, rows: Rows<'_, T>) -> ([T; MAX_ACTIVE], [T; MAX_ACTIVE]) {
        let (n, m, q) = (self.n, self.m, self.q);
        let act = &self.act;
        let wk = &mut self.wk;
        let mut nv_ = [T::ZERO; MAX_ACTIVE];
        for a in 0..q {
            nv_[a] = dot_con(act[a], wk.vz, wk.gv, wk.vs);
        }
        let mut r = nv_;
        chol_solve(q, wk.l, &mut r);
        wk.dz.copy_from_slice(&wk.vz[..n]);
        wk.ds.copy_from_slice(&wk.vs[..m]);
        for a in 0..q {
            let ra = r[a];
            if ra == T::ZERO {
                continue;
            }
            let col = &wk.w[a * n..(a + 1) * n];
            for i in 0..n {
                wk.dz[i] -= ra * col[i];
            }
            match act[a] {
                Con::Row(j) | Con::Slack(j) => {
                    let j = j as usize;
                    wk.ds[j] += ra / rows.l2[j];
                }
                _ => {}
            }
        }
        (nv_, r)
    }

    /// The primal point moves by `-t d`: `z`, the soft slacks, and `G z` by linearity
    /// (`G d = G v - sum_a r_a G W_a`).
    #[inline(always)]
    fn move_primal(&mut self, z: &mut [T], t: T, r: &[T; MAX_ACTIVE]) {
        let (n, m, q) = (self.n, self.m, self.q);
        let act = &self.act;
        let wk = &mut self.wk;
        for i in 0..n {
            z[i] -= t * wk.dz[i];
        }
        for j in 0..m {
            wk.xs[j] -= t * wk.ds[j];
        }
        for j in 0..m {
            wk.e[j] = wk.gv[j];
        }
        for a in 0..q {
            if r[a] == T::ZERO || matches!(act[a], Con::Slack(_)) {
                continue;
            }
            let col = &wk.gw[a * m..(a + 1) * m];
            for j in 0..m {
                wk.e[j] -= r[a] * col[j];
            }
        }
        for j in 0..m {
            wk.gx[j] -= t * wk.e[j];
        }
    }

    /// `p` joins the active set with multiplier `up`: a row and a column of `S`, one more row
    /// of its factor (O(q^2)).
    #[inline(always)]
    fn add(&mut self, p: Con, up: T) -> Result<(), ActiveSetError> {
        let (n, m, q) = (self.n, self.m, self.q);
        if q == MAX_ACTIVE {
            return Err(ActiveSetError::TooManyActive);
        }
        let slot = self.slot(p);
        let wk = &mut self.wk;
        for a in 0..q {
            let v = dot_con(self.act[a], wk.vz, wk.gv, wk.vs);
            wk.s[q * MAX_ACTIVE + a] = v;
            wk.s[a * MAX_ACTIVE + q] = v;
        }
        wk.s[q * MAX_ACTIVE + q] = dot_con(p, wk.vz, wk.gv, wk.vs);
        self.act[q] = p;
        wk.flags[slot] = T::ONE;
        wk.u[q] = up;
        wk.w[q * n..(q + 1) * n].copy_from_slice(&wk.vz[..n]);
        wk.gw[q * m..(q + 1) * m].copy_from_slice(&wk.gv[..m]);
        self.q += 1;
        if !chol_append(self.q, wk.s, wk.l) {
            return Err(ActiveSetError::Degenerate);
        }
        Ok(())
    }

    /// Active constraint `k` leaves: the later ones shift down, and the factor is recomputed
    /// from row `k` on (the rows before it are unchanged).
    #[inline(always)]
    fn remove(&mut self, k: usize) -> Result<(), ActiveSetError> {
        let (n, m, q) = (self.n, self.m, self.q);
        let slot = self.slot(self.act[k]);
        let wk = &mut self.wk;
        wk.flags[slot] = T::ZERO;
        for a in k..q - 1 {
            self.act[a] = self.act[a + 1];
            wk.u[a] = wk.u[a + 1];
            wk.w.copy_within((a + 1) * n..(a + 2) * n, a * n);
            wk.gw.copy_within((a + 1) * m..(a + 2) * m, a * m);
            for b in 0..q {
                wk.s[a * MAX_ACTIVE + b] = wk.s[(a + 1) * MAX_ACTIVE + b];
            }
        }
        for a in 0..q - 1 {
            for b in k..q - 1 {
                wk.s[a * MAX_ACTIVE + b] = wk.s[a * MAX_ACTIVE + b + 1];
            }
        }
        self.q -= 1;
        for r in k + 1..=self.q {
            if !chol_append(r, wk.s, wk.l) {
                return Err(ActiveSetError::Degenerate);
            }
        }
        Ok(())
    }

    /// The soft slacks into `sig`, the row and bound constraints kept for the next solve, and
    /// the report; non-finite numbers are an error.
    #[inline(always)]
    fn finish(
        &self,
        warm: &mut WarmSet,
        rows: Rows<'_, T>,
        z: &[T],
        sig: &mut [T],
        steps: usize,
    ) -> Result<ActiveSetInfo<T>, ActiveSetError> {
        warm.n = 0;
        for &c in &self.act[..self.q] {
            if !matches!(c, Con::Slack(_)) {
                warm.ids[warm.n] = c;
                warm.n += 1;
            }
        }
        let mut slack_max = T::ZERO;
        for j in 0..self.m {
            sig[j] = if rows.takes_part(j) {
                self.wk.xs[j].max(T::ZERO)
            } else {
                T::ZERO
            };
            slack_max = slack_max.max(sig[j]);
        }
        if z[..self.n].iter().any(|v| !v.is_finite()) || !slack_max.is_finite() {
            return Err(ActiveSetError::NonFinite);
        }
        Ok(ActiveSetInfo {
            steps,
            active: self.q,
            slack_max,
        })
    }
}

/// `n_c' y` for `y = (yz, ys)` with `gy = G yz`.
#[inline(always)]
fn dot_con<T: Real>(c: Con, yz: &[T], gy: &[T], ys: &[T]) -> T {
    match c {
        Con::Row(j) => gy[j as usize] - ys[j as usize],
        Con::Slack(j) => -ys[j as usize],
        Con::Upper(i) => yz[i as usize],
        Con::Lower(i) => -yz[i as usize],
    }
}

/// How much constraint `c` is violated at `(z, s)` (`gx = G z`); positive: violated.
#[inline(always)]
fn violation<T: Real>(
    c: Con,
    z: &[T],
    gx: &[T],
    xs: &[T],
    rows: Rows<'_, T>,
    lb: &[T],
    ub: &[T],
) -> T {
    match c {
        Con::Row(j) => {
            let j = j as usize;
            rows.c[j] + gx[j] - xs[j]
        }
        Con::Slack(j) => -xs[j as usize],
        Con::Upper(i) => z[i as usize] - ub[i as usize],
        Con::Lower(i) => lb[i as usize] - z[i as usize],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::packed_len;
    use crate::qp::dense::DenseKkt;
    use crate::qp::dense::tests::{N, hessian, lq};
    use crate::qp::{BoxQp, IpmSettings, IpmWork, ipm_work_len, solve_box_qp};

    extern crate std;
    use std::vec;

    #[test]
    fn bound_constrained_qp_as_the_interior_point_solves_it() {
        let h = hessian(&lq());
        let g = [3.0, -2.5, 1.0, 4.0];
        let (lb, ub) = ([-1.0; N], [0.5; N]);
        let mut l = vec![0.0; packed_len(N)];
        let mut sys = DenseKkt::new(N, &h, &g, &mut l);
        assert!(sys.factor(&[]));
        let mut z: [f64; N] = core::array::from_fn(|i| -g[i]);
        sys.solve(&mut z);
        let mut buf = vec![0.0; active_set_len(N, 0)];
        let rows = Rows {
            c: &[],
            l1: &[],
            l2: &[],
            on: &[],
        };
        let mut warm = WarmSet::default();
        let info = solve_soft_active_set(
            &mut sys,
            &lb,
            &ub,
            rows,
            &mut z,
            &mut [],
            &mut buf,
            1e-12,
            &mut warm,
        )
        .unwrap();
        assert!(info.active > 0, "some bound is active");
        let mut wbuf = vec![0.0; ipm_work_len(N)];
        let mut w = IpmWork::from_slice(N, &mut wbuf).unwrap();
        let qp = BoxQp {
            n: N,
            h: &h,
            g: &g,
            lb: &lb,
            ub: &ub,
        };
        let settings = IpmSettings {
            tol: 1e-12,
            ..IpmSettings::default()
        };
        solve_box_qp(&qp, &mut w, &settings, false).unwrap();
        for i in 0..N {
            // The active set is exact; the interior point stops at a KKT residual of 1e-12.
            assert!(
                (z[i] - w.z[i]).abs() < 1e-8,
                "z[{i}]: {} vs {}",
                z[i],
                w.z[i]
            );
        }
        // Started from that active set, the same QP takes no more steps than it has constraints.
        let mut z2: [f64; N] = core::array::from_fn(|i| -g[i]);
        sys.solve(&mut z2);
        let again = solve_soft_active_set(
            &mut sys,
            &lb,
            &ub,
            rows,
            &mut z2,
            &mut [],
            &mut buf,
            1e-12,
            &mut warm,
        )
        .unwrap();
        assert!(again.steps <= info.active, "{again:?} after {info:?}");
    }

    #[test]
    fn a_row_without_quadratic_weight_is_refused() {
        let h = hessian(&lq());
        let g = [0.0; N];
        let mut l = vec![0.0; packed_len(N)];
        let mut sys = DenseKkt::new(N, &h, &g, &mut l);
        let g_rows = [1.0, 0.0, 0.0, 0.0];
        sys.g_rows = &g_rows;
        sys.m = 1;
        assert!(sys.factor(&[]));
        let mut z = [0.0; N];
        let mut buf = vec![0.0; active_set_len(N, 1)];
        let rows = Rows {
            c: &[1.0],
            l1: &[1.0],
            l2: &[0.0],
            on: &[1.0],
        };
        let r = solve_soft_active_set(
            &mut sys,
            &[-1.0; N],
            &[1.0; N],
            rows,
            &mut z,
            &mut [0.0],
            &mut buf,
            1e-12,
            &mut WarmSet::default(),
        );
        assert_eq!(r.unwrap_err(), ActiveSetError::NotStrictlyConvex);
    }
}
