//! The Clarabel interior-point backend (feature `clarabel`): the baseline, and an alternative
//! to the dense solver behind the same [`QpSolver`] interface.
//!
//! The problem (2.116)–(2.119) is posed as Clarabel's `min ½zᵀPz + qᵀz, Az + s = b,
//! s ∈ {0}^m_eq × ℝ₊^m` with A = [G; W; −I; I] (only the rows whose right-hand side is finite).
//! It is set up once; each solve only updates q (= F) and b, so presolve is off (Clarabel refuses
//! updates after presolve). If the set of rows with a finite right-hand side changes, the solver
//! is rebuilt (this allocates; it does not happen when the "none" bounds stay the same).

use std::vec::Vec;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{
    QpDims, QpError, QpInfo, QpSettings, QpSolver, QpStatus, QpStep, check_len, check_step,
    no_lower, no_upper,
};

/// The QP (2.116)–(2.119) solved by Clarabel, set up once and updated per solve.
pub struct ClarabelQp {
    dims: QpDims,
    settings: QpSettings<f64>,
    h: Vec<f64>,
    g: Vec<f64>,
    w: Vec<f64>,
    /// Which inequality rows (W rows, then lower bounds, then upper bounds) are in A.
    present: Vec<bool>,
    b: Vec<f64>,
    f: Vec<f64>,
    solver: Option<DefaultSolver<f64>>,
}

impl core::fmt::Debug for ClarabelQp {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ClarabelQp")
            .field("dims", &self.dims)
            .finish_non_exhaustive()
    }
}

/// Dense row-major block to CSC, keeping structural nonzeros (and the diagonal when `diag`).
fn csc_from_rows(rows: &[&[f64]], n: usize, upper_only: bool, diag: bool) -> CscMatrix<f64> {
    let m = rows.len();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for (i, row) in rows.iter().enumerate() {
            if upper_only && i > j {
                break;
            }
            let x = row[j];
            if x != 0.0 || (diag && i == j) {
                rowval.push(i);
                nzval.push(x);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

impl ClarabelQp {
    /// Sets up the problem: H (n×n, symmetric positive semidefinite), G (m_eq×n), W (m_in×n),
    /// row-major; `first` gives the right-hand sides whose "none" entries decide which rows are
    /// posed (and F, which Clarabel needs at setup). Checks dimensions, finiteness and settings.
    pub fn new(
        dims: QpDims,
        h: &[f64],
        g: &[f64],
        w: &[f64],
        first: &QpStep<'_, f64>,
        settings: QpSettings<f64>,
    ) -> Result<Self, QpError> {
        let n = dims.n;
        settings.validate()?;
        check_len("h", h.len(), n * n)?;
        check_len("g", g.len(), dims.m_eq * n)?;
        check_len("w", w.len(), dims.m_in * n)?;
        if h.iter().chain(g).chain(w).any(|x| !x.is_finite()) {
            return Err(QpError::NonFiniteData);
        }
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (h[i * n + j], h[j * n + i]);
                if (a - b).abs() > 1e-10 * (a.abs() + b.abs()) {
                    return Err(QpError::NotSymmetric);
                }
            }
        }
        check_step(&dims, first)?;
        let mut s = Self {
            dims,
            settings,
            h: h.to_vec(),
            g: g.to_vec(),
            w: w.to_vec(),
            present: Vec::new(),
            b: Vec::new(),
            f: Vec::new(),
            solver: None,
        };
        let present = s.mask(first);
        s.build(&present, first)?;
        Ok(s)
    }

    /// Which inequality rows have a finite right-hand side in `st`.
    fn mask(&self, st: &QpStep<'_, f64>) -> Vec<bool> {
        let mut m: Vec<bool> = st.v.iter().map(|&v| !no_upper(v)).collect();
        m.extend(st.lb.iter().map(|&l| !no_lower(l)));
        m.extend(st.ub.iter().map(|&u| !no_upper(u)));
        m
    }

    fn clarabel_settings(&self) -> Result<DefaultSettings<f64>, QpError> {
        let s = &self.settings;
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(s.max_iter)
            .tol_feas(s.tol_feas)
            .tol_gap_abs(s.tol_gap)
            .tol_gap_rel(s.tol_gap)
            .build()
            .map_err(|_| QpError::InvalidSettings("rejected by clarabel"))
    }

    fn build(&mut self, present: &[bool], st: &QpStep<'_, f64>) -> Result<(), QpError> {
        let n = self.dims.n;
        let hr: Vec<&[f64]> = (0..n).map(|i| &self.h[i * n..(i + 1) * n]).collect();
        let p = csc_from_rows(&hr, n, true, true);
        let mut unit = Vec::new();
        for j in 0..n {
            let mut e = std::vec![0.0; n];
            e[j] = 1.0;
            unit.push(e);
        }
        let neg: Vec<Vec<f64>> = unit
            .iter()
            .map(|e| e.iter().map(|x| -x).collect())
            .collect();
        let mut rows: Vec<&[f64]> = (0..self.dims.m_eq)
            .map(|i| &self.g[i * n..(i + 1) * n])
            .collect();
        let mut k = 0;
        for i in 0..self.dims.m_in {
            if present[k] {
                rows.push(&self.w[i * n..(i + 1) * n]);
            }
            k += 1;
        }
        if self.dims.bounds {
            for e in &neg {
                if present[k] {
                    rows.push(e);
                }
                k += 1;
            }
            for e in &unit {
                if present[k] {
                    rows.push(e);
                }
                k += 1;
            }
        }
        let a = csc_from_rows(&rows, n, false, false);
        let m_ineq = rows.len() - self.dims.m_eq;
        let mut cones = Vec::new();
        if self.dims.m_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(self.dims.m_eq));
        }
        if m_ineq > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(m_ineq));
        }
        self.present = present.to_vec();
        self.fill_b(st);
        let f: Vec<f64> = st.f.to_vec();
        let solver = DefaultSolver::new(&p, &f, &a, &self.b, &cones, self.clarabel_settings()?)
            .map_err(|_| QpError::Backend)?;
        self.solver = Some(solver);
        Ok(())
    }

    fn fill_b(&mut self, st: &QpStep<'_, f64>) {
        self.b.clear();
        self.b.extend_from_slice(st.q);
        let mut k = 0;
        for &v in st.v {
            if self.present[k] {
                self.b.push(v);
            }
            k += 1;
        }
        for &l in st.lb {
            if self.present[k] {
                self.b.push(-l);
            }
            k += 1;
        }
        for &u in st.ub {
            if self.present[k] {
                self.b.push(u);
            }
            k += 1;
        }
    }
}

/// Clarabel's status as ours; a reduced-accuracy ("almost") solution is not reported as solved.
fn map_status(s: SolverStatus) -> QpStatus {
    match s {
        SolverStatus::Solved => QpStatus::Solved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::PrimalInfeasible
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
        _ => QpStatus::NumericalError,
    }
}

impl QpSolver<f64> for ClarabelQp {
    fn dims(&self) -> QpDims {
        self.dims
    }

    fn solve(&mut self, step: &QpStep<'_, f64>, z: &mut [f64]) -> Result<QpInfo, QpError> {
        check_len("z", z.len(), self.dims.n)?;
        if !check_step(&self.dims, step)? {
            z.iter_mut().for_each(|x| *x = f64::NAN);
            return Ok(QpInfo::new(QpStatus::NonFiniteData, 0, 0));
        }
        if step.lb.iter().zip(step.ub).any(|(l, u)| l > u) {
            z.iter_mut().for_each(|x| *x = f64::NAN);
            return Ok(QpInfo::new(QpStatus::PrimalInfeasible, 0, 0));
        }
        let present = self.mask(step);
        if present != self.present || self.solver.is_none() {
            self.build(&present, step)?;
        } else {
            self.fill_b(step);
            self.f.clear();
            self.f.extend_from_slice(step.f);
            let solver = self.solver.as_mut().ok_or(QpError::Backend)?;
            solver.update_q(&self.f).map_err(|_| QpError::Backend)?;
            solver.update_b(&self.b).map_err(|_| QpError::Backend)?;
        }
        let solver = self.solver.as_mut().ok_or(QpError::Backend)?;
        solver.solve();
        let sol = &solver.solution;
        z.copy_from_slice(&sol.x);
        let status = map_status(sol.status);
        let status = if status == QpStatus::Solved && z.iter().any(|x| !x.is_finite()) {
            QpStatus::NumericalError
        } else {
            status
        };
        Ok(QpInfo::new(status, sol.iterations, 0))
    }
}
