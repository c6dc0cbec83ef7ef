//! The solver's work space: its dimensions ([`Dims`]) and the one table that lays out its buffer.
//!
//! All memory of a solver is one buffer of `T`. Its blocks are listed once, in [`Block`], and
//! [`Dims::block_len`] gives each one's length: the buffer's length ([`Dims::buffer_len`]) is
//! their sum, and the solver carves the buffer by the same table ([`Layout`], [`Carver`]), so a
//! block added here is sized and carved at once.
//!
//! ```
//! use nanompc_ocp::{Dims, QpMethod};
//! // The static buffer of an f32 solver with 10 states, 4 inputs, N = 10 and no constraints.
//! const LEN: usize = Dims::new(10, 4, 10).with_method(QpMethod::Riccati).buffer_len();
//! static BUF: [f32; LEN] = [0.0; LEN];
//! assert_eq!(BUF.len(), LEN);
//! ```

use crate::linalg::packed_len;
use crate::qp::active_set::active_set_len;
use crate::qp::strategy::RiccatiParts;
use crate::qp::{ipm_vectors_len, soft_rows_len};
use crate::settings::QpMethod;

/// The sizes of one solver: states `nx`, inputs `nu`, horizon `n`, path-constraint rows per stage
/// `nc`, and the QP method (resolved for the horizon: never [`QpMethod::Auto`]).
///
/// Every function is `const`, so a microcontroller sizes its static buffer at compile time; the
/// builder ([`crate::RtiBuilder::dims`]) makes the same value from the settings and constraints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Shooting intervals `N`.
    pub n: usize,
    /// Path-constraint rows per stage.
    pub nc: usize,
    /// QP method, resolved for `n`.
    pub method: QpMethod,
    /// Whether the buffer holds the dual active-set method's scratch
    /// ([`crate::SolverSettings::active_set_scratch`]).
    pub active_set: bool,
}

/// The blocks of the buffer, in the order they are laid out (see [`Dims::block_len`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Block {
    /// States of the iterate, `N + 1` of `NX`.
    X,
    /// State references, `N + 1`.
    XRef,
    /// State steps, `N + 1`.
    Dx,
    /// Inputs of the iterate, `N` of `NU`.
    U,
    /// Input references, `N`.
    URef,
    /// Dynamics Jacobians `A_k`, `N` of `NX x NX`.
    A,
    /// Input Jacobians `B_k`, `N` of `NX x NU`.
    B,
    /// Gaps `c_k`, `N` of `NX`.
    C,
    /// The QP's gradient in the input steps, `N NU`.
    Grad,
    /// Lower bounds of the input steps.
    Lb,
    /// Upper bounds of the input steps.
    Ub,
    /// Condensed: the packed Hessian `H`.
    Hess,
    /// Condensed: the packed factor of `H` (or of the interior point's Newton matrix).
    Factor,
    /// Riccati: `Y_k`, `N` of `NU x NX`.
    RicY,
    /// Riccati: `L_k`, `N` of `NU x NU`.
    RicL,
    /// Riccati: one input vector per stage.
    RicV,
    /// Riccati: one state vector per stage boundary.
    RicDx,
    /// The interior point's vectors.
    Ipm,
    /// Rows: `C = dh/dx`, `(N + 1) nc` of `NX`.
    RowX,
    /// Rows: `D = dh/du`, `(N + 1) nc` of `NU`.
    RowU,
    /// Rows: values at the iterate.
    RowH,
    /// Rows: constants of the QP's rows (value at the free response).
    RowC,
    /// Rows: linear slack weights.
    RowL1,
    /// Rows: quadratic slack weights.
    RowL2,
    /// Rows: 1 for a row that is linearised, 0 for one that is off.
    RowOn,
    /// Rows: the rows of the QP being solved (`RowOn` less the screened ones).
    RowQpOn,
    /// Rows: scratch for row values.
    RowVal,
    /// Rows: the interior point's row vectors.
    RowSoft,
    /// The dual active-set method's scratch.
    ActiveSet,
    /// Condensed with rows: `G`, the rows in the input steps (row-major, `m x N NU`).
    RowG,
    /// Condensed with rows: the scratch `H + G' W G`.
    RowHw,
    /// Condensed with rows: the forward sensitivity `d dx_k / d du` (`NX x N NU`).
    RowGamma,
}

/// The number of blocks.
pub const BLOCKS: usize = Block::RowGamma as usize + 1;

impl Block {
    /// Every block in layout order.
    pub const ALL: [Block; BLOCKS] = [
        Block::X,
        Block::XRef,
        Block::Dx,
        Block::U,
        Block::URef,
        Block::A,
        Block::B,
        Block::C,
        Block::Grad,
        Block::Lb,
        Block::Ub,
        Block::Hess,
        Block::Factor,
        Block::RicY,
        Block::RicL,
        Block::RicV,
        Block::RicDx,
        Block::Ipm,
        Block::RowX,
        Block::RowU,
        Block::RowH,
        Block::RowC,
        Block::RowL1,
        Block::RowL2,
        Block::RowOn,
        Block::RowQpOn,
        Block::RowVal,
        Block::RowSoft,
        Block::ActiveSet,
        Block::RowG,
        Block::RowHw,
        Block::RowGamma,
    ];
}

impl Dims {
    /// `nx` states, `nu` inputs, horizon `n`, no path constraints, [`QpMethod::Auto`].
    pub const fn new(nx: usize, nu: usize, n: usize) -> Self {
        Self {
            nx,
            nu,
            n,
            nc: 0,
            method: QpMethod::Auto.resolve(n),
            active_set: true,
        }
    }

    /// With QP method `method` (resolved for the horizon).
    pub const fn with_method(mut self, method: QpMethod) -> Self {
        self.method = method.resolve(self.n);
        self
    }

    /// With `nc` path-constraint rows per stage.
    pub const fn with_rows(mut self, nc: usize) -> Self {
        self.nc = nc;
        self
    }

    /// Without the dual active-set method's scratch (its QPs go to the interior point).
    pub const fn without_active_set(mut self) -> Self {
        self.active_set = false;
        self
    }

    /// Variables of the QP, `N NU`.
    pub const fn nv(&self) -> usize {
        self.n * self.nu
    }

    /// Path-constraint rows over the horizon, `(N + 1) nc`.
    pub const fn m(&self) -> usize {
        (self.n + 1) * self.nc
    }

    const fn riccati(&self) -> bool {
        matches!(self.method, QpMethod::Riccati)
    }

    /// The length of block `b` in `T`s (0 for a block this solver does not use).
    pub const fn block_len(&self, b: Block) -> usize {
        let (nx, nu, n, nv, m) = (self.nx, self.nu, self.n, self.nv(), self.m());
        let riccati = self.riccati();
        let rows = self.nc > 0;
        let dense_rows = rows && !riccati;
        match b {
            Block::X | Block::XRef | Block::Dx => (n + 1) * nx,
            Block::U | Block::URef => n * nu,
            Block::A => n * nx * nx,
            Block::B => n * nx * nu,
            Block::C => n * nx,
            Block::Grad | Block::Lb | Block::Ub => nv,
            Block::Hess | Block::Factor if !riccati => packed_len(nv),
            Block::RicY if riccati => n * nu * nx,
            Block::RicL if riccati => n * nu * nu,
            Block::RicV if riccati => n * nu,
            Block::RicDx if riccati => (n + 1) * nx,
            Block::Hess
            | Block::Factor
            | Block::RicY
            | Block::RicL
            | Block::RicV
            | Block::RicDx => 0,
            Block::Ipm => ipm_vectors_len(nv),
            Block::RowX => m * nx,
            Block::RowU => m * nu,
            Block::RowH
            | Block::RowC
            | Block::RowL1
            | Block::RowL2
            | Block::RowOn
            | Block::RowQpOn
            | Block::RowVal => m,
            Block::RowSoft => soft_rows_len(m),
            // The active-set method's scratch, for QPs with rows or bounds (only built with the
            // feature `active-set`).
            Block::ActiveSet if self.active_set && cfg!(feature = "active-set") => {
                active_set_len(nv, m)
            }
            Block::ActiveSet => 0,
            Block::RowG if dense_rows => m * nv,
            Block::RowHw if dense_rows => packed_len(nv),
            Block::RowGamma if dense_rows => nx * nv,
            Block::RowG | Block::RowHw | Block::RowGamma => 0,
        }
    }

    /// The number of `T`s the solver's buffer needs.
    pub const fn buffer_len(&self) -> usize {
        let mut len = 0;
        let mut i = 0;
        while i < BLOCKS {
            len += self.block_len(Block::ALL[i]);
            i += 1;
        }
        len
    }
}

/// The buffer's layout for one [`Dims`]: the length of every block, computed once when the
/// solver is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    len: [usize; BLOCKS],
}

impl Layout {
    /// The block lengths of `d`.
    pub const fn of(d: &Dims) -> Self {
        let mut len = [0; BLOCKS];
        let mut i = 0;
        while i < BLOCKS {
            len[i] = d.block_len(Block::ALL[i]);
            i += 1;
        }
        Self { len }
    }

    /// The buffer's length (the end of the last block).
    pub const fn len(&self) -> usize {
        let mut s = 0;
        let mut i = 0;
        while i < BLOCKS {
            s += self.len[i];
            i += 1;
        }
        s
    }

    /// Whether every block is empty.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Where block `b` starts.
    #[inline(always)]
    pub fn start(&self, b: Block) -> usize {
        self.len[..b as usize].iter().sum()
    }

    /// The length of block `b`.
    #[inline(always)]
    pub fn block_len(&self, b: Block) -> usize {
        self.len[b as usize]
    }

    /// A carver of `buf` (at least [`Self::len`] long) by this layout.
    #[inline(always)]
    pub fn carver<'a, 'l, T>(&'l self, buf: &'a mut [T]) -> Carver<'a, 'l, T> {
        Carver {
            rest: buf,
            next: 0,
            layout: self,
        }
    }
}

/// Hands out the blocks of one buffer in layout order, as typed slices (the blocks before the one
/// asked for are stepped over); a block asked for out of order is a programming error (the carve
/// panics).
#[derive(Debug)]
pub struct Carver<'a, 'l, T> {
    rest: &'a mut [T],
    /// The block `rest` starts with.
    next: usize,
    layout: &'l Layout,
}

impl<'a, T> Carver<'a, '_, T> {
    /// Block `b` (skipping the blocks before it that were not asked for).
    #[inline(always)]
    pub fn take(&mut self, b: Block) -> &'a mut [T] {
        let mut r = core::mem::take(&mut self.rest);
        let b = b as usize;
        if self.next != b {
            assert!(self.next < b, "blocks carved out of order");
            let skip: usize = self.layout.len[self.next..b].iter().sum();
            r = r.split_at_mut(skip).1;
        }
        let (head, tail) = r.split_at_mut(self.layout.len[b]);
        self.rest = tail;
        self.next = b + 1;
        head
    }

    /// Block `b` as rows of `C` numbers.
    #[inline(always)]
    pub fn rows<const C: usize>(&mut self, b: Block) -> &'a mut [[T; C]] {
        self.take(b).as_chunks_mut::<C>().0
    }

    /// Block `b` as `R x C` matrices.
    #[inline(always)]
    pub fn mats<const R: usize, const C: usize>(&mut self, b: Block) -> &'a mut [[[T; C]; R]] {
        self.take(b).as_chunks_mut::<C>().0.as_chunks_mut::<R>().0
    }
}

/// The solver's blocks of the buffer, carved by the layout (see [`crate::workspace`]).
pub(crate) struct Views<'a, 'l, T, const NX: usize, const NU: usize> {
    pub(crate) x: &'a mut [[T; NX]],
    pub(crate) xref: &'a mut [[T; NX]],
    pub(crate) dx: &'a mut [[T; NX]],
    pub(crate) u: &'a mut [[T; NU]],
    pub(crate) uref: &'a mut [[T; NU]],
    pub(crate) a: &'a mut [[[T; NX]; NX]],
    pub(crate) b: &'a mut [[[T; NU]; NX]],
    pub(crate) c: &'a mut [[T; NX]],
    pub(crate) g: &'a mut [T],
    pub(crate) lb: &'a mut [T],
    pub(crate) ub: &'a mut [T],
    /// Condensed: `H` and its factor.
    pub(crate) hess: &'a mut [T],
    pub(crate) factor: &'a mut [T],
    /// Riccati: its factors and scratch.
    pub(crate) ric: RiccatiParts<'a, T, NX, NU>,
    /// Interior-point vectors.
    pub(crate) ipm: &'a mut [T],
    /// The rest of the buffer: the path-constraint rows ([`row_views`]).
    pub(crate) rows: Carver<'a, 'l, T>,
}

impl<'a, 'l, T, const NX: usize, const NU: usize> Views<'a, 'l, T, NX, NU> {
    /// The per-stage blocks sliced to horizon `n` (they are that long already): one length
    /// check each here, and none in the loops over the stages that follow.
    #[inline(always)]
    pub(crate) fn fit(self, n: usize) -> Self {
        let nv = n * NU;
        Self {
            x: &mut self.x[..n + 1],
            xref: &mut self.xref[..n + 1],
            dx: &mut self.dx[..n + 1],
            u: &mut self.u[..n],
            uref: &mut self.uref[..n],
            a: &mut self.a[..n],
            b: &mut self.b[..n],
            c: &mut self.c[..n],
            g: &mut self.g[..nv],
            lb: &mut self.lb[..nv],
            ub: &mut self.ub[..nv],
            ..self
        }
    }
}

/// The path-constraint blocks of the buffer.
pub(crate) struct RowViews<'a, T, const NX: usize, const NU: usize> {
    pub(crate) rx: &'a mut [[T; NX]],
    pub(crate) ru: &'a mut [[T; NU]],
    pub(crate) h: &'a mut [T],
    pub(crate) c: &'a mut [T],
    pub(crate) l1: &'a mut [T],
    pub(crate) l2: &'a mut [T],
    pub(crate) on: &'a mut [T],
    /// The rows of the QP being solved (`on` less the screened ones).
    pub(crate) qp_on: &'a mut [T],
    /// Scratch: row values.
    pub(crate) val: &'a mut [T],
    pub(crate) soft: &'a mut [T],
    /// Scratch of the dual active-set method.
    pub(crate) aset: &'a mut [T],
    /// Dense path only: `G` (row-major, `m x N NU`), `H + G' W G`, `d dx_k / d du` (`NX x N NU`).
    pub(crate) g_dense: &'a mut [T],
    pub(crate) hw: &'a mut [T],
    pub(crate) gamma: &'a mut [T],
}

pub(crate) fn row_views<'a, T, const NX: usize, const NU: usize>(
    mut r: Carver<'a, '_, T>,
) -> RowViews<'a, T, NX, NU> {
    RowViews {
        rx: r.rows::<NX>(Block::RowX),
        ru: r.rows::<NU>(Block::RowU),
        h: r.take(Block::RowH),
        c: r.take(Block::RowC),
        l1: r.take(Block::RowL1),
        l2: r.take(Block::RowL2),
        on: r.take(Block::RowOn),
        qp_on: r.take(Block::RowQpOn),
        val: r.take(Block::RowVal),
        soft: r.take(Block::RowSoft),
        aset: r.take(Block::ActiveSet),
        g_dense: r.take(Block::RowG),
        hw: r.take(Block::RowHw),
        gamma: r.take(Block::RowGamma),
    }
}

/// Carves the solver's blocks, each per-stage block sliced to its length in `n`. Out of line
/// (it is called by every phase); the hot phases re-slice with [`Views::fit`] so that the
/// compiler sees equal lengths in their loops.
#[inline(never)]
pub(crate) fn views<'a, 'l, T, const NX: usize, const NU: usize>(
    layout: &'l Layout,
    n: usize,
    buf: &'a mut [T],
) -> Views<'a, 'l, T, NX, NU> {
    let mut c = layout.carver(buf);
    let nv = n * NU;
    Views {
        x: &mut c.rows::<NX>(Block::X)[..n + 1],
        xref: &mut c.rows::<NX>(Block::XRef)[..n + 1],
        dx: &mut c.rows::<NX>(Block::Dx)[..n + 1],
        u: &mut c.rows::<NU>(Block::U)[..n],
        uref: &mut c.rows::<NU>(Block::URef)[..n],
        a: &mut c.mats::<NX, NX>(Block::A)[..n],
        b: &mut c.mats::<NX, NU>(Block::B)[..n],
        c: &mut c.rows::<NX>(Block::C)[..n],
        g: &mut c.take(Block::Grad)[..nv],
        lb: &mut c.take(Block::Lb)[..nv],
        ub: &mut c.take(Block::Ub)[..nv],
        hess: c.take(Block::Hess),
        factor: c.take(Block::Factor),
        ric: RiccatiParts {
            y: c.mats::<NU, NX>(Block::RicY),
            l: c.mats::<NU, NU>(Block::RicL),
            v: c.rows::<NU>(Block::RicV),
            dx: c.rows::<NX>(Block::RicDx),
        },
        ipm: c.take(Block::Ipm),
        rows: c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::riccati::riccati_len;

    #[test]
    fn without_the_active_set_the_buffer_is_its_scratch_shorter() {
        for nc in [0, 1, 6] {
            let d = Dims::new(10, 4, 10)
                .with_method(QpMethod::Riccati)
                .with_rows(nc);
            let lean = d.without_active_set();
            assert_eq!(lean.block_len(Block::ActiveSet), 0);
            assert_eq!(
                d.buffer_len() - lean.buffer_len(),
                d.block_len(Block::ActiveSet)
            );
        }
        // 6 rows per stage at N = 10: 6,736 + 56 per row, 66 rows.
        let d = Dims::new(10, 4, 10)
            .with_method(QpMethod::Riccati)
            .with_rows(6);
        assert_eq!(d.block_len(Block::ActiveSet), 6_736 + 56 * 66);
    }

    #[test]
    fn every_block_is_carved_where_the_layout_puts_it() {
        for (method, nc) in [
            (QpMethod::Riccati, 0),
            (QpMethod::Riccati, 3),
            (QpMethod::Condensed, 0),
            (QpMethod::Condensed, 2),
        ] {
            let d = Dims::new(3, 2, 5).with_method(method).with_rows(nc);
            let l = Layout::of(&d);
            assert_eq!(l.len(), d.buffer_len());
            let mut buf: [usize; 16384] = core::array::from_fn(|i| i);
            assert!(buf.len() >= l.len());
            let mut c = l.carver(&mut buf);
            let mut end = 0;
            for b in Block::ALL {
                let s = c.take(b);
                assert_eq!(s.len(), d.block_len(b), "{b:?}");
                if let Some(first) = s.first() {
                    // Contiguous, in order: each block starts where the previous one ended.
                    assert_eq!(*first, end, "{b:?}");
                }
                end += s.len();
            }
            assert_eq!(end, l.len());
        }
    }

    #[test]
    fn skipped_blocks_are_stepped_over() {
        let d = Dims::new(2, 1, 4).with_method(QpMethod::Riccati);
        let l = Layout::of(&d);
        let mut buf: [usize; 16384] = core::array::from_fn(|i| i);
        let mut c = l.carver(&mut buf);
        let u = c.take(Block::U);
        assert_eq!(u[0], 3 * 5 * 2);
        let g = c.take(Block::Grad);
        assert_eq!(g[0], l.start(Block::Grad));
    }

    #[test]
    fn lengths_of_the_reference_sizes() {
        // Riccati, NX = 10, NU = 4, N = 10, no rows: 3 (N + 1) NX + 2 N NU + N NX (NX + NU + 1)
        // + 3 N NU + Riccati + IPM (+ active set with the feature).
        let d = Dims::new(10, 4, 10);
        assert_eq!(d.method, QpMethod::Riccati);
        let (n, nx, nu) = (10, 10, 4);
        let common = 3 * (n + 1) * nx + 2 * n * nu + n * nx * (nx + nu + 1) + 3 * n * nu;
        let aset = if cfg!(feature = "active-set") {
            active_set_len(n * nu, 0)
        } else {
            0
        };
        assert_eq!(
            d.buffer_len(),
            common + riccati_len(nx, nu, n) + ipm_vectors_len(n * nu) + aset
        );
    }
}
