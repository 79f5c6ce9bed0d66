//! The dual active-set method on the least-distance form of the QP, with a recursive LDLᵀ
//! factorisation of the active rows' Gram matrix (the ideas of DAQP: Arnström, Bemporad,
//! Axehill, "A dual active-set solver for embedded quadratic programming using recursive LDLᵀ
//! updates", IEEE TAC 2022). [`super::dense::DenseSolver`] uses it for every problem without
//! equality rows (all the MPC problems the compiler emits without terminal equalities).
//!
//! With H = LLᵀ (L⁻¹ precomputed) and z_unc = −H⁻¹F, the substitution z = z_unc + L⁻ᵀu turns
//! (2.116), (2.118), (2.119) into the least-distance problem
//!
//! ```text
//! minimize ½‖u‖²   subject to   mᵢ·u ≤ dᵢ,   mᵢ = L⁻¹aᵢ,   dᵢ = bᵢ − aᵢ·z_unc
//! ```
//!
//! for every one-sided constraint aᵢ·z ≤ bᵢ (a row of W, or ±e_j for a bound). Its dual is
//! maximised over λ ≥ 0 by active-set changes: on an active set A with Gram matrix
//! K = M_A M_Aᵀ = L_K D L_Kᵀ, λ* = −K⁻¹d_A; when λ* ≥ 0 the primal point u = −M_Aᵀλ* is the
//! optimum on A and the most violated constraint joins A (one forward substitution, O(|A|²)
//! after O(|A|·n) products); otherwise λ moves towards λ* until a multiplier reaches zero and
//! that constraint leaves A (a rank-one update of the trailing block of L_K, O(|A|²)).
//!
//! What keeps a step cheap besides the O(|A|²) factor updates:
//! - the d of a row is `v − W z_unc` from the tables the controller already evaluates, so the
//!   first feasibility test of a step costs nothing beyond that;
//! - two-sided rows: a row of W followed by its exact negation (the condensed state and output
//!   bounds) is evaluated once per scan, both sides tested on the one product;
//! - simple bounds are tested on z directly (no product) and enter with mᵢ = ±(column j of L⁻¹);
//! - a row's product is taken only up to its last nonzero (the prediction rows of stage k are
//!   zero beyond stage k's inputs), and rows that cannot have become violated since their last
//!   evaluation (slack minus ‖wᵢ‖ times the distance z travelled since) are skipped;
//! - the active set, its vectors mᵢ and the factor are kept between solves, so a warm start
//!   from an unchanged active set costs one O(|A|²) solve and one scan.

use super::{QpDims, QpInfo, QpSettings, QpStatus, QpStep, no_lower, no_upper};
use crate::Real;
use crate::linalg::dot;

/// iwork header entries (shared layout with the Goldfarb–Idnani path): active count, factor tag,
/// solves since the factor was rebuilt, row-tables tag.
const HDR: usize = 4;
/// Tag in iwork[1]: the active set's vectors mᵢ and LDLᵀ factor in the workspace are valid.
const FACTOR_VALID: usize = 0x1d9a_7c03;
/// Tag in iwork[1]: the factor is valid for the kept set, and the next solve starts from the
/// target set in the scratch copy instead ([`shift_active_set`]).
const FACTOR_RETARGET: usize = 0x47c2_19e5;
/// End of a target set shorter than n in the scratch copy.
const TARGET_END: usize = usize::MAX;
/// Flag of a target id during [`Ldp::retarget`] (with [`ACTIVE`]: also in the kept set).
const TARGET: usize = 2;
/// Tag in iwork[3]: the row norms, pairs and row lengths in the workspaces are valid.
const TABLES_VALID: usize = 0x52e4_b8a1;
/// Tag in iwork[3]: only the values of rows of W changed since the tables were computed (the
/// caller said so, [`rows_changed`]): the row tables are recomputed, the rows of H⁻¹ kept.
const ROWS_STALE: usize = 0x2b71_e90d;
/// Rebuild the factor from its ids after this many solves reusing it (bounds rounding drift).
const REFRESH_EVERY: usize = 256;
const NONE: usize = 0;
const ACTIVE: usize = 1;
/// Row kinds in the low bits of the row table (the row's length is kept above them).
const SINGLE: usize = 0;
const FIRST: usize = 1;
const SECOND: usize = 2;
/// Rows per block of the scan's block marks (`Ldp::scan_rows`).
const BLOCK: usize = 16;

/// Length of the `T` workspace of this method: the vectors H⁻¹aᵢ of the active set, L_K and
/// H⁻¹ (n² each), eleven n-vectors and four per row of W (norm, wake mark,
/// W z_unc when not given, W dz) and the largest row norm, one per block of rows (the block's
/// least wake mark) and the cache of bound columns ([`wh_len`]).
pub(crate) const fn work_len(dims: QpDims) -> usize {
    3 * dims.n * dims.n + 10 * dims.n + 2 + 4 * dims.m_in + dims.m_in.div_ceil(BLOCK) + wh_len(dims)
}

/// Largest cache of bound columns W H⁻¹eⱼ ([`wh_len`]) kept in the workspace, in entries
/// (2 MiB in `f64`); beyond it the first scan of a solve takes the rows' products directly.
const WH_MAX: usize = 1 << 18;

/// Length of the cache of the columns W H⁻¹eⱼ of the bounds: m × n entries when the problem
/// has bounds and that fits [`WH_MAX`], else none.
const fn wh_len(dims: QpDims) -> usize {
    if dims.bounds && dims.m_in * dims.n <= WH_MAX {
        dims.m_in * dims.n
    } else {
        0
    }
}

/// Offset of the multipliers in the `T` workspace (as in the Goldfarb–Idnani layout).
pub(crate) const fn lam_offset(n: usize) -> usize {
    2 * n * n + 4 * n
}

/// Length of the `usize` workspace: header, active set, scratch, one flag per constraint, one
/// table entry per row of W, one "row of H⁻¹ computed" flag per variable, the first
/// nonzero of each row of W and one "column W H⁻¹eⱼ cached" flag per variable.
pub(crate) const fn iwork_len(dims: QpDims) -> usize {
    rows_offset(dims.n, dims.m_in) + 2 * dims.m_in + 2 * dims.n + 1
}

/// Offset of the "the pairs of W extend to the caller's parameter tables" tag
/// ([`set_parameter_pairs`]) in the `usize` workspace: its last entry.
const fn pairs_tag_offset(n: usize, m: usize) -> usize {
    wh_flags_offset(n, m) + n
}

/// Tag of [`pairs_tag_offset`]: set while the row tables are valid and the caller checked them.
const PAIRS_EXTEND: usize = 0x7c1e_55a3;

/// The row table of W (kind in the low two bits, [`SINGLE`] / [`FIRST`] / [`SECOND`]) when it
/// is valid and the caller said ([`set_parameter_pairs`]) that its pairs extend to the tables it
/// forms the right-hand sides from.
pub(crate) fn parameter_pairs(iw: &[usize], dims: QpDims) -> Option<&[usize]> {
    let (n, m) = (dims.n, dims.m_in);
    (iw.len() >= iwork_len(dims)
        && iw[3] == TABLES_VALID
        && iw[pairs_tag_offset(n, m)] == PAIRS_EXTEND)
        .then(|| &iw[rows_offset(n, m)..rows_offset(n, m) + m])
}

/// The row table of W when valid (see [`parameter_pairs`]), for the caller's check.
pub(crate) fn row_table(iw: &[usize], dims: QpDims) -> Option<&[usize]> {
    let (n, m) = (dims.n, dims.m_in);
    (iw.len() >= iwork_len(dims) && iw[3] == TABLES_VALID)
        .then(|| &iw[rows_offset(n, m)..rows_offset(n, m) + m])
}

/// Records whether the pairs of W's row table (a row and its exact negation) are also pairs
/// of the caller's tables; forgotten when the row tables are recomputed.
pub(crate) fn set_parameter_pairs(iw: &mut [usize], dims: QpDims, extend: bool) {
    if iw.len() >= iwork_len(dims) && iw[3] == TABLES_VALID {
        iw[pairs_tag_offset(dims.n, dims.m_in)] = if extend { PAIRS_EXTEND } else { NONE };
    }
}

/// Shifts the kept active set by one stage for the next MPC step (the optimal sequence of step
/// k + 1 starts as the tail of step k's): a bound on variable j becomes one on j − `stage` and
/// bounds of the first stage are dropped. Nothing happens without a kept active set, or with
/// rows in it (their stage structure is not known here; the set is kept as it is).
///
/// With the factor of the kept set valid, the shifted set is recorded as the *target* of the
/// next solve, which keeps the factor's members that are in it, removes the others and adds the
/// missing ones ([`Ldp::retarget`]): a run of bounds active on consecutive stages shifts into
/// itself but for its two ends, so a shift costs a removal and an addition per run, O(|A|²),
/// instead of rebuilding the factor, O(|A|³). Without a valid factor the ids are renamed and
/// the next solve rebuilds it.
pub(crate) fn shift_active_set(iw: &mut [usize], dims: QpDims, stage: usize) {
    let (n, m) = (dims.n, dims.m_in);
    if iw.len() < iwork_len(dims) || stage == 0 {
        return;
    }
    let q = iw[0].min(n);
    if iw[HDR..HDR + q].iter().any(|&id| id < m) {
        return;
    }
    let retarget = iw[1] == FACTOR_VALID;
    // The target goes to the scratch copy (ends with TARGET_END when shorter than n), or in
    // place when the ids are renamed.
    let out = if retarget { HDR + n } else { HDR };
    let mut kept = 0;
    for k in 0..q {
        let id = iw[HDR + k];
        // Lower bounds are ids m..m+n, upper ones m+n..m+2n: j → j − stage within its side.
        let lower = id >= m + stage && id < m + n;
        let upper = id >= m + n + stage && id < m + 2 * n;
        if lower || upper {
            iw[out + kept] = id - stage;
            kept += 1;
        }
    }
    if retarget {
        if kept < n {
            iw[out + kept] = TARGET_END;
        }
        iw[1] = FACTOR_RETARGET;
    } else {
        iw[0] = kept;
        iw[1] = NONE;
    }
}

/// Whether a row-table entry is the second row of a pair (the negation of the row before it).
pub(crate) fn is_second(info: usize) -> bool {
    info & 3 == SECOND
}

/// Offset of the "column W H⁻¹eⱼ cached" flags (one per variable) in the `usize` workspace.
const fn wh_flags_offset(n: usize, m: usize) -> usize {
    starts_offset(n, m) + m
}

/// Marks, in an `iwork` of [`iwork_len`], the values of W's rows as changed (structure kept):
/// the next solve recomputes the row tables but keeps the computed rows of H⁻¹, which depend on
/// L⁻¹ alone. With the factor of the active set invalidated by the caller, the kept ids then
/// warm-start that solve.
pub(crate) fn rows_changed(iw: &mut [usize]) {
    if iw[3] == TABLES_VALID {
        iw[3] = ROWS_STALE;
    }
}

/// Offset of the first-nonzero table in the `usize` workspace.
const fn starts_offset(n: usize, m: usize) -> usize {
    rows_offset(n, m) + m + n
}

/// Offset of the row table in the `usize` workspace: after the header, the active set, its
/// scratch copy and the flags of the m rows and 2n bound sides.
const fn rows_offset(n: usize, m: usize) -> usize {
    HDR + 2 * n + m + 2 * n
}

/// The fixed data the method needs.
pub(crate) struct Fixed<'a, T> {
    pub dims: QpDims,
    pub linv: &'a [T],
    pub w: &'a [T],
}

/// One solve's state: slices carved out of the workspaces.
struct Ldp<'s, T> {
    n: usize,
    m: usize,
    w: &'s [T],
    st: &'s QpStep<'s, T>,
    set: &'s QpSettings<T>,
    zu: &'s [T],
    wz: &'s [T],
    /// H⁻¹aᵢ of the active constraints, row k for the k-th (so dz = −Σλᵢ H⁻¹aᵢ and the Gram
    /// entries are aⱼ·H⁻¹aᵢ: for a bound one entry of it).
    g: &'s mut [T],
    /// Rows of H⁻¹ = L⁻ᵀL⁻¹, each computed when its bound first enters an active set (flags in
    /// iwork), then kept.
    hinv: &'s mut [T],
    linv: &'s [T],
    /// Unit lower triangular L_K, row-major n×n.
    lf: &'s mut [T],
    /// D of the LDLᵀ factor.
    dg: &'s mut [T],
    cv: &'s mut [T],
    yv: &'s mut [T],
    /// Current z − z_unc.
    dz: &'s mut [T],
    lam: &'s mut [T],
    lams: &'s mut [T],
    /// L_K y = −d_A solved for the first `y_valid` active constraints ([`Self::solve_lams`]):
    /// a removal at position k leaves y[..k] as it is, an addition appends a row.
    ys: &'s mut [T],
    y_valid: usize,
    dzn: &'s mut [T],
    /// ‖wᵢ‖ per row of W, then the largest of them.
    wn: &'s [T],
    /// Per first row of a pair (or single row): the distance travelled (`acc`) up to which
    /// neither side can be violated, from its last evaluation; −∞: evaluate at the next scan.
    at: &'s mut [T],
    /// Per block of [`BLOCK`] rows: the least wake mark of its pairs.
    bmin: &'s mut [T],
    /// W dz of the first rows of pairs, when `use_tv` (the first scan of a solve whose active
    /// set holds only bounds).
    tv: &'s mut [T],
    use_tv: bool,
    /// Columns W H⁻¹eⱼ, column j at j·m (flags in iwork), computed when bound j is first
    /// active, kept with the row tables; empty: no cache ([`wh_len`]).
    wh: &'s mut [T],
    /// Distance z travelled in this solve (Σ‖Δz‖).
    acc: T,
    /// Whether dz is zero (no product needed).
    dz_zero: bool,
    /// Whether every scanned row's stored product belongs to this solve.
    rows_valid: bool,
    /// The last scan evaluated every row (no wake mark skipped one) and found no active side
    /// violated: in f64 the active rows then hold without evaluating them again.
    scan_active_ok: bool,
    iw: &'s mut [usize],
    q: usize,
    iters: u32,
}

/// Computes the row tables (norms, pairs, lengths, first nonzeros) once per workspace; `wn`
/// holds m + 1 entries, the last the largest norm ([`Ldp::snap_bounds`]).
fn init_tables<T: Real>(fx: &Fixed<'_, T>, wn: &mut [T], rows: &mut [usize], starts: &mut [usize]) {
    let (n, m) = (fx.dims.n, fx.dims.m_in);
    let w = fx.w;
    let mut i = 0;
    while i < m {
        let row = &w[i * n..(i + 1) * n];
        wn[i] = dot(row, row).sqrt();
        let len = row
            .iter()
            .rposition(|x| *x != T::zero())
            .map_or(0, |p| p + 1);
        let start = row[..len]
            .iter()
            .position(|x| *x != T::zero())
            .unwrap_or(len);
        starts[i] = start;
        if i + 1 < m {
            starts[i + 1] = start;
        }
        let paired = i + 1 < m
            && row
                .iter()
                .zip(&w[(i + 1) * n..(i + 2) * n])
                .all(|(a, b)| *a == -*b);
        if paired {
            wn[i + 1] = wn[i];
            rows[i] = FIRST | (len << 2);
            rows[i + 1] = SECOND | (len << 2);
            i += 2;
        } else {
            rows[i] = SINGLE | (len << 2);
            i += 1;
        }
    }
    wn[m] = wn[..m].iter().fold(T::zero(), |a, &x| a.max(x));
}

/// The row tables (norms, pairs, lengths, first nonzeros) when they are not valid; the rows of
/// H⁻¹ kept when only the values of W's rows changed ([`rows_changed`]), the cached columns
/// W H⁻¹eⱼ forgotten.
fn ensure_tables<T: Real>(fx: &Fixed<'_, T>, wn: &mut [T], iw: &mut [usize]) {
    if iw[3] == TABLES_VALID {
        return;
    }
    let (n, m) = (fx.dims.n, fx.dims.m_in);
    let keep_hinv = iw[3] == ROWS_STALE;
    let (rows, rest) = iw[rows_offset(n, m)..].split_at_mut(m);
    let (hinv_flags, rest) = rest.split_at_mut(n);
    init_tables(fx, wn, rows, &mut rest[..m]);
    for fl in &mut rest[m..m + n + 1] {
        *fl = NONE;
    }
    if !keep_hinv {
        for fl in hinv_flags {
            *fl = NONE;
        }
    }
    iw[3] = TABLES_VALID;
}

/// Offset of the rows of H⁻¹ in the `T` workspace (after the factor, ten n-vectors, the
/// three m-vectors of the rows and the largest row norm).
const fn hinv_offset(n: usize, m: usize) -> usize {
    2 * n * n + 9 * n + 2 + 3 * m
}

/// Offset of the cache of bound columns W H⁻¹eⱼ in the `T` workspace.
const fn wh_offset(n: usize, m: usize) -> usize {
    hinv_offset(n, m) + n * n + m.div_ceil(BLOCK) + m
}

/// Does at setup what the first solves would do on the way: the row tables, every row of H⁻¹
/// a bound needs and the cache of bound columns W H⁻¹eⱼ (O(n³ + m·n²) once), so no step pays
/// for them. A workspace so prepared solves exactly as one prepared lazily.
pub(crate) fn prepare<T: Real>(fx: &Fixed<'_, T>, work: &mut [T], iw: &mut [usize]) {
    let (n, m) = (fx.dims.n, fx.dims.m_in);
    let (head, tail) = work.split_at_mut(hinv_offset(n, m));
    let (rest, wn) = head.split_at_mut(hinv_offset(n, m) - 3 * m - 1);
    ensure_tables(fx, &mut wn[..=m], iw);
    if !fx.dims.bounds {
        return;
    }
    let yv = &mut rest[2 * n * n + 2 * n..2 * n * n + 3 * n];
    let (hinv, rest) = tail.split_at_mut(n * n);
    let wh = &mut rest[m.div_ceil(BLOCK) + m..][..wh_len(fx.dims)];
    let (hf, wf) = (rows_offset(n, m) + m, wh_flags_offset(n, m));
    for j in 0..n {
        if iw[hf + j] != ACTIVE {
            fill_hinv_row(fx.linv, n, j, yv, &mut hinv[j * n..(j + 1) * n]);
            iw[hf + j] = ACTIVE;
        }
        if !wh.is_empty() && iw[wf + j] != ACTIVE {
            let rows = &iw[rows_offset(n, m)..rows_offset(n, m) + m];
            fill_wh_col(
                fx.w,
                n,
                rows,
                &hinv[j * n..(j + 1) * n],
                &mut wh[j * m..(j + 1) * m],
            );
            iw[wf + j] = ACTIVE;
        }
    }
}

/// Row j of H⁻¹ (= L⁻ᵀ times column j of L⁻¹) into `out`; `yv` (n) is scratch.
fn fill_hinv_row<T: Real>(linv: &[T], n: usize, j: usize, yv: &mut [T], out: &mut [T]) {
    for r in 0..n {
        yv[r] = if r < j { T::zero() } else { linv[r * n + j] };
    }
    times_linv_t(linv, n, yv, out);
}

/// Column j of W H⁻¹ (wᵢ·H⁻¹eⱼ for the first row of each pair, 0 for second rows) into `out`
/// from row j of H⁻¹ (`hj`) and the row table.
fn fill_wh_col<T: Real>(w: &[T], n: usize, rows: &[usize], hj: &[T], out: &mut [T]) {
    for (i, o) in out.iter_mut().enumerate() {
        let info = rows[i];
        let len = info >> 2;
        *o = if info & 3 == SECOND {
            T::zero()
        } else {
            dot(&w[i * n..i * n + len], &hj[..len])
        };
    }
}

/// Solves with the method; `z_unc` and `wz_unc` as given to the dense solver (None: computed).
/// The step data was checked (lengths, finiteness) by the caller.
#[allow(clippy::too_many_arguments)] // the dense solver's pieces, passed once per solve
pub(crate) fn solve<T: Real>(
    fx: &Fixed<'_, T>,
    step: &QpStep<'_, T>,
    z_unc: Option<&[T]>,
    wz_unc: Option<&[T]>,
    work: &mut [T],
    iw: &mut [usize],
    set: &QpSettings<T>,
    z: &mut [T],
) -> QpInfo {
    let (n, m) = (fx.dims.n, fx.dims.m_in);
    let total = work.len();
    let (g, rest) = work.split_at_mut(n * n);
    let (lf, rest) = rest.split_at_mut(n * n);
    let (dg, rest) = rest.split_at_mut(n);
    let (cv, rest) = rest.split_at_mut(n);
    let (yv, rest) = rest.split_at_mut(n);
    let (dz, rest) = rest.split_at_mut(n);
    let (lam, rest) = rest.split_at_mut(n + 1);
    let (lams, rest) = rest.split_at_mut(n);
    let (ys, rest) = rest.split_at_mut(n);
    let (dzn, rest) = rest.split_at_mut(n);
    let (zbuf, rest) = rest.split_at_mut(n);
    let (wn, rest) = rest.split_at_mut(m + 1);
    let (at, rest) = rest.split_at_mut(m);
    let (wbuf, rest) = rest.split_at_mut(m);
    debug_assert_eq!(
        total - rest.len(),
        hinv_offset(n, m),
        "the layout `prepare` uses"
    );
    let (hinv, rest) = rest.split_at_mut(n * n);
    let (bmin, rest) = rest.split_at_mut(m.div_ceil(BLOCK));
    let (tv, rest) = rest.split_at_mut(m);
    debug_assert_eq!(
        total - rest.len(),
        wh_offset(n, m),
        "the layout `prepare` uses"
    );
    let (wh, _) = rest.split_at_mut(wh_len(fx.dims));
    for x in dz.iter_mut() {
        *x = T::zero();
    }
    ensure_tables(fx, wn, iw);
    let zu: &[T] = match z_unc {
        Some(zu) => zu,
        None => {
            unconstrained(fx.linv, step.f, n, zbuf);
            zbuf
        }
    };
    let wz: &[T] = match wz_unc {
        Some(wz) => wz,
        None => {
            for (i, o) in wbuf.iter_mut().enumerate() {
                *o = dot(&fx.w[i * n..(i + 1) * n], zu);
            }
            wbuf
        }
    };
    let mut s = Ldp {
        n,
        m,
        w: fx.w,
        st: step,
        set,
        zu,
        wz,
        g,
        hinv,
        linv: fx.linv,
        lf,
        dg,
        cv,
        yv,
        dz,
        lam,
        lams,
        ys,
        y_valid: 0,
        dzn,
        wn,
        at,
        bmin,
        tv,
        use_tv: false,
        wh,
        acc: T::zero(),
        dz_zero: true,
        rows_valid: false,
        scan_active_ok: false,
        iw,
        q: 0,
        iters: 0,
    };
    let status = s.run();
    s.finish(status, z)
}

/// v = L⁻ᵀy in place of `out` (zeroed first), L⁻¹ lower triangular n×n.
fn times_linv_t<T: Real>(linv: &[T], n: usize, y: &[T], out: &mut [T]) {
    for x in out.iter_mut() {
        *x = T::zero();
    }
    for (k, &yk) in y.iter().enumerate().take(n) {
        if yk != T::zero() {
            super::dense::axpy(yk, &linv[k * n..k * n + k + 1], &mut out[..k + 1]);
        }
    }
}

/// z = −H⁻¹F = −L⁻ᵀ(L⁻¹F).
fn unconstrained<T: Real>(linv: &[T], f: &[T], n: usize, z: &mut [T]) {
    for x in z.iter_mut() {
        *x = T::zero();
    }
    for k in 0..n {
        let row = &linv[k * n..k * n + k + 1];
        let wk = dot(row, &f[..k + 1]);
        super::dense::axpy(-wk, row, &mut z[..k + 1]);
    }
}

/// L y = b in place of `x` for rows `from..q` of the unit lower triangular `lf` (row-major,
/// stride n; rows before `from` solved already). Four rows per pass over the solved x[..i]
/// (their dots in one pass, [`dot4`]), the 4×4 triangle after; the last rows one at a time.
fn forward_rows<T: Real>(lf: &[T], n: usize, from: usize, q: usize, x: &mut [T]) {
    let l = |r: usize, c: usize| lf[r * n + c];
    let mut i = from;
    while i + 3 < q {
        let row = |r: usize| &lf[r * n..r * n + i];
        let s = dot4([row(i), row(i + 1), row(i + 2), row(i + 3)], &x[..i]);
        let y0 = x[i] - s[0];
        let y1 = (x[i + 1] - s[1]) - l(i + 1, i) * y0;
        let y2 = ((x[i + 2] - s[2]) - l(i + 2, i) * y0) - l(i + 2, i + 1) * y1;
        let y3 =
            (((x[i + 3] - s[3]) - l(i + 3, i) * y0) - l(i + 3, i + 1) * y1) - l(i + 3, i + 2) * y2;
        x[i..i + 4].copy_from_slice(&[y0, y1, y2, y3]);
        i += 4;
    }
    while i < q {
        let y = x[i] - dot(&lf[i * n..i * n + i], &x[..i]);
        x[i] = y;
        i += 1;
    }
}

/// Lᵀ x = y in place of `x` (rows `..q` of the unit lower triangular `lf`, row-major, stride
/// n) by the rows of L (contiguous): from the last, x_k is final, then y[..k] −= x_k L[k, ..k];
/// four rows per pass over y (the 4×4 triangle first), then one.
fn backward_rows<T: Real>(lf: &[T], n: usize, q: usize, x: &mut [T]) {
    let l = |r: usize, c: usize| lf[r * n + c];
    let mut k = q;
    while k >= 4 {
        // Rows k − 4..k: their unknowns from the triangle, then their terms out of y[..k − 4].
        let b = k - 4;
        let x3 = x[b + 3];
        let x2 = x[b + 2] - l(b + 3, b + 2) * x3;
        let x1 = (x[b + 1] - l(b + 2, b + 1) * x2) - l(b + 3, b + 1) * x3;
        let x0 = ((x[b] - l(b + 1, b) * x1) - l(b + 2, b) * x2) - l(b + 3, b) * x3;
        x[b..b + 4].copy_from_slice(&[x0, x1, x2, x3]);
        let row = |r: usize| &lf[r * n..r * n + b];
        let (r0, r1, r2, r3, y) = (row(b), row(b + 1), row(b + 2), row(b + 3), &mut x[..b]);
        for j in 0..b {
            y[j] = (y[j] - x0 * r0[j] - x1 * r1[j]) - (x2 * r2[j] + x3 * r3[j]);
        }
        k = b;
    }
    while k > 1 {
        k -= 1;
        let xk = x[k];
        for (y, a) in x[..k].iter_mut().zip(&lf[k * n..k * n + k]) {
            *y -= xk * *a;
        }
    }
}

/// out = −Σₖ cₖ·(row k of the row-major `g`, width n), four rows per pass over `out`.
fn combine_rows<T: Real>(g: &[T], n: usize, c: &[T], out: &mut [T]) {
    let out = &mut out[..n];
    for o in out.iter_mut() {
        *o = T::zero();
    }
    let mut k = 0;
    while k + 4 <= c.len() {
        let row = |r: usize| &g[r * n..(r + 1) * n];
        let (r0, r1, r2, r3) = (row(k), row(k + 1), row(k + 2), row(k + 3));
        let (c0, c1, c2, c3) = (c[k], c[k + 1], c[k + 2], c[k + 3]);
        for j in 0..n {
            out[j] = (out[j] - c0 * r0[j] - c1 * r1[j]) - (c2 * r2[j] + c3 * r3[j]);
        }
        k += 4;
    }
    for (r, &ck) in c.iter().enumerate().skip(k) {
        super::dense::axpy(-ck, &g[r * n..(r + 1) * n], out);
    }
}

/// The dot products of four rows with `x` (the common length) in one pass over `x`: four
/// columns at a time with four partial sums per row, then the remaining columns in order.
#[inline]
fn dot4<T: Real>(rows: [&[T]; 4], x: &[T]) -> [T; 4] {
    let len = x.len();
    let whole = len / 4 * 4;
    let [a, b, c, d] = rows.map(|r| &r[..len]);
    let mut acc = [[T::zero(); 4]; 4];
    let mut j = 0;
    while j < whole {
        let xs: [T; 4] = [x[j], x[j + 1], x[j + 2], x[j + 3]];
        for (r, row) in [a, b, c, d].iter().enumerate() {
            let w = &row[j..j + 4];
            for l in 0..4 {
                acc[r][l] += w[l] * xs[l];
            }
        }
        j += 4;
    }
    let mut s = acc.map(|r| (r[0] + r[2]) + (r[1] + r[3]));
    for j in whole..len {
        s[0] += a[j] * x[j];
        s[1] += b[j] * x[j];
        s[2] += c[j] * x[j];
        s[3] += d[j] * x[j];
    }
    s
}

/// A one-sided constraint a·z ≤ b by id (rows of W, then lower, then upper bounds).
#[derive(Copy, Clone)]
enum Con {
    Row(usize),
    Lower(usize),
    Upper(usize),
}

impl<T: Real> Ldp<'_, T> {
    #[inline]
    fn con(&self, id: usize) -> Con {
        if id < self.m {
            Con::Row(id)
        } else if id < self.m + self.n {
            Con::Lower(id - self.m)
        } else {
            Con::Upper(id - self.m - self.n)
        }
    }

    #[inline]
    fn flags(&self) -> usize {
        HDR + 2 * self.n
    }

    #[inline]
    fn row_len(&self, i: usize) -> usize {
        self.iw[rows_offset(self.n, self.m) + i] >> 2
    }

    /// b of a·z ≤ b, None when the constraint is absent.
    #[inline]
    fn rhs(&self, id: usize) -> Option<T> {
        let st = self.st;
        match self.con(id) {
            Con::Row(i) => (!no_upper(st.v[i])).then_some(st.v[i]),
            Con::Lower(j) => (!no_lower(st.lb[j])).then(|| -st.lb[j]),
            Con::Upper(j) => (!no_upper(st.ub[j])).then_some(st.ub[j]),
        }
    }

    /// d = b − a·z_unc (the constraint's right-hand side in the least-distance form).
    #[inline]
    fn dval(&self, id: usize) -> T {
        match self.con(id) {
            Con::Row(i) => self.st.v[i] - self.wz[i],
            Con::Lower(j) => self.zu[j] - self.st.lb[j],
            Con::Upper(j) => self.st.ub[j] - self.zu[j],
        }
    }

    /// a·v for constraint `id` (a row of W up to its last nonzero, or ±v_j).
    fn a_dot(&self, id: usize, v: &[T]) -> T {
        match self.con(id) {
            Con::Row(i) => {
                let len = self.row_len(i);
                dot(&self.w[i * self.n..i * self.n + len], &v[..len])
            }
            Con::Lower(j) => -v[j],
            Con::Upper(j) => v[j],
        }
    }

    /// Row j of H⁻¹ (= L⁻ᵀ times column j of L⁻¹), computed once per workspace.
    fn hinv_row(&mut self, j: usize) {
        let (n, m) = (self.n, self.m);
        let flag = rows_offset(n, m) + m + j;
        if self.iw[flag] == ACTIVE {
            return;
        }
        fill_hinv_row(self.linv, n, j, self.yv, &mut self.hinv[j * n..(j + 1) * n]);
        self.iw[flag] = ACTIVE;
    }

    /// Writes H⁻¹a of constraint `id` into row `k` of `g` (uses `yv`).
    fn compute_g(&mut self, id: usize, k: usize) {
        let n = self.n;
        match self.con(id) {
            Con::Row(i) => {
                let len = self.row_len(i);
                let start = self.iw[starts_offset(n, self.m) + i];
                if 4 * (len - start) <= n {
                    // Few nonzeros (e.g. one stage's block): H⁻¹a as the combination of the
                    // rows of H⁻¹ they select, which are computed once and kept.
                    for c in start..len {
                        if self.w[i * n + c] != T::zero() {
                            self.hinv_row(c);
                        }
                    }
                    let out = &mut self.g[k * n..(k + 1) * n];
                    for o in out.iter_mut() {
                        *o = T::zero();
                    }
                    for c in start..len {
                        let a = self.w[i * n + c];
                        if a != T::zero() {
                            super::dense::axpy(a, &self.hinv[c * n..(c + 1) * n], out);
                        }
                    }
                    return;
                }
                let w = &self.w[i * n..i * n + len];
                for r in 0..n {
                    let l = len.min(r + 1);
                    self.yv[r] = dot(&self.linv[r * n..r * n + l], &w[..l]);
                }
                times_linv_t(self.linv, n, self.yv, &mut self.g[k * n..(k + 1) * n]);
            }
            Con::Lower(j) => {
                self.hinv_row(j);
                let out = &mut self.g[k * n..(k + 1) * n];
                for (o, h) in out.iter_mut().zip(&self.hinv[j * n..(j + 1) * n]) {
                    *o = -*h;
                }
            }
            Con::Upper(j) => {
                self.hinv_row(j);
                self.g[k * n..(k + 1) * n].copy_from_slice(&self.hinv[j * n..(j + 1) * n]);
            }
        }
    }

    /// Appends constraint `id` with multiplier `lam0`: m into g's row q, the new row of L_K by
    /// one forward substitution. `false` (nothing changed but `cv` = K⁻¹ M_A m) when m is
    /// linearly dependent on the active vectors.
    fn add(&mut self, id: usize, lam0: T) -> bool {
        let (n, q) = (self.n, self.q);
        for i in 0..q {
            self.cv[i] = self.a_dot(id, &self.g[i * n..(i + 1) * n]);
        }
        self.compute_g(id, q);
        let delta = self.a_dot(id, &self.g[q * n..(q + 1) * n]);
        // L y = c, ℓ = D⁻¹y (into yv), d_new = δ − ℓ·y.
        let mut dnew = delta;
        for i in 0..q {
            let y = self.cv[i] - dot(&self.lf[i * n..i * n + i], &self.yv[..i]);
            // yv holds y for the products of later rows; ℓ is formed below.
            self.yv[i] = y;
        }
        for i in 0..q {
            let l = self.yv[i] / self.dg[i];
            dnew -= l * self.yv[i];
            self.yv[i] = l;
        }
        // The pivot is the squared distance of m from the active span; its rounding error is
        // ~ε·δ, so dependence is declared below √ε·δ (tol_dep·δ), not ε·δ.
        let dep = self.set.tol_dep * delta;
        if dnew > dep && dnew > T::zero() && dnew.is_finite() {
            self.lf[q * n..q * n + q].copy_from_slice(&self.yv[..q]);
            self.dg[q] = dnew;
            self.lam[q] = lam0;
            self.iw[HDR + q] = id;
            let f = self.flags();
            self.iw[f + id] = ACTIVE;
            self.q += 1;
            return true;
        }
        // Dependent: β = K⁻¹c = L_K⁻ᵀ ℓ into cv.
        for i in (0..q).rev() {
            let mut b = self.yv[i];
            for k in i + 1..q {
                b -= self.lf[k * n + i] * self.cv[k];
            }
            self.cv[i] = b;
        }
        false
    }

    /// Removes the active constraint at position k: deletes row and column k of K, the
    /// trailing block of L_K takes the rank-one term d_k ℓ ℓᵀ (ℓ = column k below the diagonal).
    fn remove(&mut self, k: usize) {
        let (n, q) = (self.n, self.q);
        let id = self.iw[HDR + k];
        let f = self.flags();
        self.iw[f + id] = NONE;
        if let Con::Row(i) = self.con(id) {
            // Its stored product may predate this solve (an active row is not evaluated):
            // force an evaluation at the next scan (on the pair's first row, which holds it).
            let first = if self.iw[rows_offset(self.n, self.m) + i] & 3 == SECOND {
                i - 1
            } else {
                i
            };
            self.at[first] = -T::infinity();
            self.bmin[first / BLOCK] = -T::infinity();
        }
        // The rank-one update row by row, each row written one row up (and from column k on
        // one column left) as it is formed: row i's entry j takes c ← c − p_j L_ij,
        // L_ij ← L_ij + β_j c (c starting at L_ik), then c is row i's p_i, which with α gives
        // its pivot and β_i (p_j in cv, β_j in yv). The same operations in the same order per
        // entry as the update by columns.
        self.y_valid = self.y_valid.min(k);
        let mut alpha = self.dg[k];
        for i in k + 1..q {
            let (src, dst) = (i * n, (i - 1) * n);
            let mut c = self.lf[src + k];
            {
                let (head, tail) = self.lf.split_at_mut(src);
                let len = i - k - 1;
                let (p, beta) = (&self.cv[k + 1..i], &self.yv[k + 1..i]);
                let (out, l) = (&mut head[dst + k..dst + k + len], &tail[k + 1..k + 1 + len]);
                for j in 0..len {
                    c -= p[j] * l[j];
                    out[j] = l[j] + beta[j] * c;
                }
            }
            self.lf.copy_within(src..src + k, dst);
            let di = self.dg[i];
            let dnew = di + alpha * c * c;
            let beta = c * alpha / dnew;
            alpha = di * alpha / dnew;
            self.cv[i] = c;
            self.yv[i] = beta;
            self.dg[i - 1] = dnew;
            self.lam[i - 1] = self.lam[i];
            self.iw[HDR + i - 1] = self.iw[HDR + i];
        }
        self.g.copy_within((k + 1) * n..q * n, k * n);
        self.q -= 1;
    }

    /// λ* = −K⁻¹ d_A into lams. The forward substitution starts after the rows still solved
    /// from the previous call of this solve (`ys`, `y_valid`): after an addition only its row,
    /// after a removal the rows from its position on.
    fn solve_lams(&mut self) {
        let (q, from) = (self.q, self.y_valid.min(self.q));
        self.lams[..from].copy_from_slice(&self.ys[..from]);
        for i in from..q {
            self.lams[i] = -self.dval(self.iw[HDR + i]);
        }
        self.forward(from);
        self.ys[..q].copy_from_slice(&self.lams[..q]);
        self.y_valid = q;
        self.diagonal_backward();
    }

    /// lams ← K⁻¹ lams (forward, diagonal, backward substitution with L_K D L_Kᵀ).
    fn ldl_solve(&mut self) {
        self.forward(0);
        self.diagonal_backward();
    }

    /// L_K y = b in lams for rows `from..q` (rows before it solved already).
    fn forward(&mut self, from: usize) {
        forward_rows(self.lf, self.n, from, self.q, self.lams);
    }

    /// lams ← L_K⁻ᵀ D⁻¹ lams (after [`Self::forward`]).
    fn diagonal_backward(&mut self) {
        let q = self.q;
        for (x, d) in self.lams[..q].iter_mut().zip(&self.dg[..q]) {
            *x /= *d;
        }
        backward_rows(self.lf, self.n, q, self.lams);
    }

    /// dz = L⁻ᵀu = −Σλᵢ H⁻¹aᵢ (u = −M_Aᵀλ); adds the distance moved to `acc`.
    fn primal(&mut self) {
        let (n, q) = (self.n, self.q);
        combine_rows(&self.g[..q * n], n, &self.lam[..q], self.dzn);
        let mut d2 = T::zero();
        for (a, b) in self.dzn.iter().zip(self.dz.iter()) {
            d2 += (*a - *b) * (*a - *b);
        }
        self.acc += d2.sqrt();
        self.dz.copy_from_slice(self.dzn);
        self.dz_zero = q == 0;
    }

    /// The rows of W in [`most_violated`](Self::most_violated)'s scan: the most violated
    /// inactive side into `best`; `true` when a slack is NaN (then recorded).
    ///
    /// Each pair (or single row) keeps a wake mark (`at`): the distance travelled up to which
    /// neither side can be violated, from its last evaluation (its margin over ‖wᵢ‖); each block
    /// of [`BLOCK`] rows keeps the least mark of its pairs, so a block none of whose rows can
    /// have moved to its threshold costs one comparison.
    fn scan_rows(&mut self, b: &mut Option<(usize, T)>) -> bool {
        let (n, m) = (self.n, self.m);
        let rows0 = rows_offset(n, m);
        let (acc, inf) = (self.acc, T::infinity());
        // Stored marks belong to this solve and dz moved (else every row is evaluated: on a
        // solve's first scan the products are new, with dz = 0 they cost nothing).
        let marks = self.rows_valid && !self.dz_zero;
        self.scan_active_ok = !marks;
        self.use_tv = !self.rows_valid && !self.dz_zero && self.bound_products();
        let mut i = 0;
        for blk in 0..m.div_ceil(BLOCK) {
            let end = ((blk + 1) * BLOCK).min(m);
            if marks && acc <= self.bmin[blk] {
                // A pair begun in this block and ending in the next is in this block's mark.
                i = end + usize::from(end < m && self.iw[rows0 + end] & 3 == SECOND);
                continue;
            }
            let mut low = inf;
            while i < end {
                let paired = self.iw[rows0 + i] & 3 == FIRST;
                let j = if paired { i + 1 } else { i };
                if !(marks && acc <= self.at[i]) && self.evaluate_row(i, j, b) {
                    self.use_tv = false;
                    return true;
                }
                let a = self.at[i];
                low = if a < low || a.is_nan() { a } else { low };
                i = j + 1;
            }
            self.bmin[blk] = low;
        }
        self.use_tv = false;
        false
    }

    /// W dz into `tv` from the cached bound columns when every active constraint is a bound
    /// (dz = −Σ λₖ H⁻¹aₖ, aₖ = ±eⱼ: W dz = −Σ ±λₖ W H⁻¹eⱼ, O(m·|A|) instead of the rows'
    /// products); a column not yet cached is computed (O(m·n), once per workspace). `false`
    /// (nothing done) without a cache, with an active row, or when |A| is not small against n.
    fn bound_products(&mut self) -> bool {
        let (n, m, q) = (self.n, self.m, self.q);
        if self.wh.is_empty() || q == 0 || 4 * q > n {
            return false;
        }
        if (0..q).any(|k| matches!(self.con(self.iw[HDR + k]), Con::Row(_))) {
            return false;
        }
        for t in self.tv.iter_mut() {
            *t = T::zero();
        }
        let (fl0, rows0) = (wh_flags_offset(n, m), rows_offset(n, m));
        for k in 0..q {
            let (j, c) = match self.con(self.iw[HDR + k]) {
                Con::Lower(j) => (j, self.lam[k]),
                Con::Upper(j) => (j, -self.lam[k]),
                Con::Row(_) => unreachable!("checked above"),
            };
            if self.iw[fl0 + j] != ACTIVE {
                self.hinv_row(j);
                fill_wh_col(
                    self.w,
                    n,
                    &self.iw[rows0..rows0 + m],
                    &self.hinv[j * n..(j + 1) * n],
                    &mut self.wh[j * m..(j + 1) * m],
                );
                self.iw[fl0 + j] = ACTIVE;
            }
            super::dense::axpy(c, &self.wh[j * m..(j + 1) * m], self.tv);
        }
        true
    }

    /// Evaluates the pair (i, j) (j = i: a single row) at z = z_unc + dz: its wake mark, and
    /// its violated sides into `best`; `true` when a slack is NaN.
    #[inline]
    fn evaluate_row(&mut self, i: usize, j: usize, b: &mut Option<(usize, T)>) -> bool {
        let (n, m) = (self.n, self.m);
        let (tol, inf) = (self.set.tol_feas, T::infinity());
        let f = self.flags();
        let info = self.iw[rows_offset(n, m) + i];
        let paired = j > i;
        let (vi, vj) = (self.st.v[i], self.st.v[j]);
        if no_upper(vi) && no_upper(vj) {
            // Both sides absent (a lifted bound, a pruned row): never evaluated again.
            self.at[i] = inf;
            return false;
        }
        let t = if self.dz_zero {
            T::zero()
        } else if self.use_tv {
            self.tv[i]
        } else {
            let len = info >> 2;
            dot(&self.w[i * n..i * n + len], &self.dz[..len])
        };
        let (s_hi, s_lo) = (vi - self.wz[i] - t, vj - self.wz[j] + t);
        // The distance z may travel before a side can reach its threshold −tol(1 + |v|).
        let m_hi = s_hi + tol * (T::one() + vi.abs());
        let m_lo = if paired {
            s_lo + tol * (T::one() + vj.abs())
        } else {
            inf
        };
        if m_hi >= T::zero() && m_lo >= T::zero() {
            // Neither side violated (whether active, absent or not): only the mark, from
            // both margins (an active side's is about 0, so its row is simply seen again).
            self.at[i] = self.acc + m_hi.min(m_lo) / self.wn[i];
            return false;
        }
        let (ai, aj) = (self.iw[f + i] != NONE, paired && self.iw[f + j] != NONE);
        let off = |m: T| m < T::zero() || m.is_nan();
        if (ai && off(m_hi)) || (aj && off(m_lo)) {
            // An active side off its threshold: [`Self::active_hold`] decides.
            self.scan_active_ok = false;
        }
        let (hi_on, lo_on) = (!ai && !no_upper(vi), paired && !aj && !no_upper(vj));
        if !(hi_on || lo_on) {
            // Both sides active or absent: evaluated again when a side is released.
            self.at[i] = inf;
            return false;
        }
        // (A side left out has an infinite margin.)
        let m_hi = if hi_on { m_hi } else { inf };
        let m_lo = if lo_on { m_lo } else { inf };
        self.at[i] = self.acc + m_hi.min(m_lo) / self.wn[i];
        (hi_on && consider(b, tol, i, s_hi, vi)) || (lo_on && consider(b, tol, j, s_lo, vj))
    }

    /// The most violated inactive constraint at z = z_unc + dz: (id, slack b − a·z < 0).
    fn most_violated(&mut self) -> Option<(usize, T)> {
        let (n, m) = (self.n, self.m);
        let tol = self.set.tol_feas;
        let f = self.flags();
        let mut best: Option<(usize, T)> = None;
        let b = &mut best;
        if self.scan_rows(b) {
            return best;
        }
        self.rows_valid = true;
        if !self.st.lb.is_empty() && !self.bounds_hold() {
            for j in 0..n {
                let zj = self.zu[j] + self.dz[j];
                let (l, u) = (self.st.lb[j], self.st.ub[j]);
                if zj - l >= -tol * (T::one() + l.abs()) && u - zj >= -tol * (T::one() + u.abs()) {
                    // Neither side violated (active, absent or not).
                    continue;
                }
                if self.iw[f + m + j] == NONE && !no_lower(l) && consider(b, tol, m + j, zj - l, l)
                {
                    return best;
                }
                if self.iw[f + m + n + j] == NONE
                    && !no_upper(u)
                    && consider(b, tol, m + n + j, u - zj, u)
                {
                    return best;
                }
            }
        }
        best
    }
}

impl<T: Real> Ldp<'_, T> {
    /// Whether every simple bound holds at z = z_unc + dz to the tolerance (active, absent or
    /// not; NaN: false): one branch-free pass, so the scan for the most violated bound runs
    /// only when one is off.
    #[inline]
    fn bounds_hold(&self) -> bool {
        let (tol, one) = (self.set.tol_feas, T::one());
        let mut ok = true;
        let it = self.zu.iter().zip(self.dz.iter());
        for ((a, b), (l, u)) in it.zip(self.st.lb.iter().zip(self.st.ub)) {
            let zj = *a + *b;
            ok &= (zj - *l >= -tol * (one + l.abs())) & (*u - zj >= -tol * (one + u.abs()));
        }
        ok
    }
}

/// Records (id, s) in `best` when s is a violation (below −tol(1 + |b|)) larger than the one
/// there; `true` (and s recorded) when s is NaN.
#[inline]
fn consider<T: Real>(best: &mut Option<(usize, T)>, tol: T, id: usize, s: T, b: T) -> bool {
    if s.is_nan() {
        *best = Some((id, s));
        return true;
    }
    if s < -tol * (T::one() + b.abs()) && best.is_none_or(|(_, bs)| s < bs) {
        *best = Some((id, s));
    }
    false
}

impl<T: Real> Ldp<'_, T> {
    /// The starting active set: the previous one with its factor when valid (constraints now
    /// absent dropped), else rebuilt from the kept ids (dependent ones and second sides
    /// skipped), else empty.
    fn start(&mut self) {
        let (n, m) = (self.n, self.m);
        let f = self.flags();
        let kept = if self.set.warm_start {
            self.iw[0].min(n)
        } else {
            0
        };
        let valid = self.iw[1] == FACTOR_VALID || self.iw[1] == FACTOR_RETARGET;
        if kept > 0 && valid && self.iw[2] < REFRESH_EVERY {
            self.q = kept;
            self.iw[2] += 1;
            if self.iw[1] == FACTOR_RETARGET {
                self.retarget();
            }
            let mut i = 0;
            while i < self.q {
                if self.rhs(self.iw[HDR + i]).is_none() {
                    self.remove(i);
                } else {
                    i += 1;
                }
            }
            for l in &mut self.lam[..self.q] {
                *l = T::zero();
            }
            return;
        }
        for fl in &mut self.iw[f..f + m + 2 * n] {
            *fl = NONE;
        }
        self.q = 0;
        self.iw[2] = 0;
        let kept = if self.iw[1] == FACTOR_RETARGET && kept > 0 {
            // The target is in the scratch copy already.
            let t = &self.iw[HDR + n..HDR + 2 * n];
            t.iter().position(|&id| id == TARGET_END).unwrap_or(n)
        } else {
            self.iw.copy_within(HDR..HDR + kept, HDR + n);
            kept
        };
        for k in 0..kept {
            let id = self.iw[HDR + n + k];
            let other = match self.con(id) {
                Con::Row(_) => id,
                Con::Lower(j) => m + n + j,
                Con::Upper(j) => m + j,
            };
            if id >= m + 2 * n
                || self.iw[f + id] != NONE
                || self.iw[f + other] != NONE
                || self.rhs(id).is_none()
            {
                continue;
            }
            self.add(id, T::zero());
        }
    }

    /// Turns the kept set (factor valid) into the target set of [`shift_active_set`]: the
    /// members not in the target are removed (rank-one updates), the target's other ids added
    /// (one forward substitution each; a dependent one is left out), the kept members'
    /// vectors and factor rows reused.
    fn retarget(&mut self) {
        let n = self.n;
        let f = self.flags();
        let t0 = HDR + n;
        let len = self.iw[t0..t0 + n]
            .iter()
            .position(|&id| id == TARGET_END)
            .unwrap_or(n);
        for k in 0..len {
            let id = self.iw[t0 + k];
            self.iw[f + id] |= TARGET;
        }
        let mut i = 0;
        while i < self.q {
            let id = self.iw[HDR + i];
            if self.iw[f + id] & TARGET == 0 {
                self.remove(i);
            } else {
                self.iw[f + id] = ACTIVE;
                i += 1;
            }
        }
        for k in 0..len {
            let id = self.iw[t0 + k];
            if self.iw[f + id] == TARGET {
                self.iw[f + id] = NONE;
                if self.q < n {
                    self.add(id, T::zero());
                }
            }
        }
        self.iw[1] = FACTOR_VALID;
    }

    /// The iterations (DAQP's outer loop); returns the status at the end.
    fn run(&mut self) -> QpStatus {
        let st = self.st;
        if st.lb.iter().zip(st.ub).fold(false, |b, (l, u)| b | (l > u)) {
            return QpStatus::PrimalInfeasible;
        }
        self.start();
        let max_iter = self.set.max_iter;
        loop {
            self.solve_lams();
            // Step from the dual-feasible λ towards λ*; the first multiplier to reach zero
            // leaves the set.
            let q = self.q;
            let mut block: Option<(usize, T)> = None;
            for (i, (&l, &ls)) in self.lam[..q].iter().zip(&self.lams[..q]).enumerate() {
                if ls < T::zero() {
                    let a = l / (l - ls);
                    if block.is_none_or(|(_, b)| a < b) {
                        block = Some((i, a));
                    }
                }
            }
            if let Some((k, a)) = block {
                if !a.is_finite() {
                    return QpStatus::NumericalError;
                }
                if self.iters >= max_iter {
                    return QpStatus::MaxIterations;
                }
                for (l, &ls) in self.lam[..q].iter_mut().zip(&self.lams[..q]) {
                    *l += a * (ls - *l);
                }
                self.remove(k);
                self.iters += 1;
                continue;
            }
            self.lam[..self.q].copy_from_slice(&self.lams[..self.q]);
            if self.q > 0 || !self.dz_zero {
                self.primal();
            }
            let found = match self.most_violated() {
                None => {
                    self.refine(false);
                    self.direct_violation(false)
                }
                v => v,
            };
            let Some((p, s)) = found else {
                // The scan skips the active constraints: check the active rows (a factor
                // spoiled by rounding would show here), so a Solved answer meets every one.
                // In f64 a scan that evaluated every row has checked the active sides on the
                // same products (z unchanged since: `refine` does nothing in f64).
                let f64_scanned = T::epsilon() < T::lit(1e-10) && self.scan_active_ok;
                if f64_scanned || self.active_hold() {
                    return QpStatus::Solved;
                }
                // Rounding of the least-distance form (a large z_unc cancelled by dz): one
                // refinement step evaluated directly, then every constraint checked directly.
                self.refine(true);
                return if self.active_hold() && self.direct_violation(true).is_none() {
                    QpStatus::Solved
                } else {
                    QpStatus::NumericalError
                };
            };
            if s.is_nan() || self.lam[..self.q].iter().any(|l| !l.is_finite()) {
                return QpStatus::NumericalError;
            }
            if let Err(status) = self.enter(p) {
                return status;
            }
        }
    }

    /// Adds the violated constraint p; while its vector depends on the active ones, moves
    /// along the dual ray (λ_p up, λ_A − tβ) until an active multiplier reaches zero and
    /// removes that constraint; no such constraint: the problem is infeasible.
    fn enter(&mut self, p: usize) -> Result<(), QpStatus> {
        let mut lp = T::zero();
        loop {
            if self.iters >= self.set.max_iter {
                return Err(QpStatus::MaxIterations);
            }
            if self.q < self.n && self.add(p, lp) {
                self.iters += 1;
                return Ok(());
            }
            if self.q >= self.n {
                // A full active set: p depends on it; β = K⁻¹ M_A m_p.
                self.dependent_direction(p);
            }
            let mut block: Option<(usize, T)> = None;
            for i in 0..self.q {
                let b = self.cv[i];
                if b > T::zero() {
                    let t = self.lam[i] / b;
                    if block.is_none_or(|(_, bt)| t < bt) {
                        block = Some((i, t));
                    }
                }
            }
            let Some((k, t)) = block else {
                return Err(QpStatus::PrimalInfeasible);
            };
            for i in 0..self.q {
                self.lam[i] -= t * self.cv[i];
            }
            self.lam[k] = T::zero();
            lp += t;
            self.remove(k);
            self.iters += 1;
        }
    }

    /// In f32 only: the most violated inactive row evaluated directly at z = z_unc + dz
    /// (v − w·z), after the scan (which adds w·dz to W z_unc, and in f32 that sum of two large
    /// terms can hide a violation of the order of the tolerance). In f64 that rounding is far
    /// below the tolerance and this costs nothing.
    /// `force`: also in f64.
    fn direct_violation(&mut self, force: bool) -> Option<(usize, T)> {
        if !force && T::epsilon() < T::lit(1e-10) {
            return None;
        }
        let (n, m) = (self.n, self.m);
        let tol = self.set.tol_feas;
        let f = self.flags();
        for ((z, a), b) in self.dzn.iter_mut().zip(self.zu).zip(self.dz.iter()) {
            *z = *a + *b;
        }
        let mut best: Option<(usize, T)> = None;
        for i in 0..m {
            let v = self.st.v[i];
            if self.iw[f + i] != NONE || no_upper(v) {
                continue;
            }
            let len = self.row_len(i);
            let s = v - dot(&self.w[i * n..i * n + len], &self.dzn[..len]);
            if consider(&mut best, tol, i, s, v) {
                return best;
            }
        }
        for j in 0..self.st.lb.len() {
            let (l, u, zj) = (self.st.lb[j], self.st.ub[j], self.dzn[j]);
            if self.iw[f + m + j] == NONE
                && !no_lower(l)
                && consider(&mut best, tol, m + j, zj - l, l)
            {
                return best;
            }
            if self.iw[f + m + n + j] == NONE
                && !no_upper(u)
                && consider(&mut best, tol, m + n + j, u - zj, u)
            {
                return best;
            }
        }
        best
    }

    /// In f32 only: one step of iterative refinement of the active constraints, evaluated
    /// directly at z (r = b_A − A_A z, dz += H⁻¹A_Aᵀ K⁻¹ r), which removes the rounding the
    /// least-distance form leaves in them (in f64 it is far below the tolerance).
    /// `force`: also in f64.
    fn refine(&mut self, force: bool) {
        if (!force && T::epsilon() < T::lit(1e-10)) || self.q == 0 {
            return;
        }
        let (n, q) = (self.n, self.q);
        for ((z, a), b) in self.dzn.iter_mut().zip(self.zu).zip(self.dz.iter()) {
            *z = *a + *b;
        }
        for k in 0..q {
            let id = self.iw[HDR + k];
            let b = self.rhs(id).unwrap_or(T::zero());
            self.lams[k] = b - self.a_dot(id, self.dzn);
        }
        self.ldl_solve();
        for k in 0..q {
            super::dense::axpy(self.lams[k], &self.g[k * n..(k + 1) * n], self.dz);
        }
    }

    /// Whether every active row holds at z = z_unc + dz (to the feasibility tolerance),
    /// evaluated directly (b − w·z).
    fn active_hold(&mut self) -> bool {
        let n = self.n;
        let tol = self.set.tol_feas;
        for ((z, a), b) in self.dzn.iter_mut().zip(self.zu).zip(self.dz.iter()) {
            *z = *a + *b;
        }
        (0..self.q).all(|k| {
            let id = self.iw[HDR + k];
            let b = self.rhs(id).unwrap_or(T::zero());
            let s = match self.con(id) {
                Con::Row(i) => {
                    let len = self.row_len(i);
                    b - dot(&self.w[i * n..i * n + len], &self.dzn[..len])
                }
                // An active bound is met exactly: `finish` puts z_j on it.
                Con::Lower(_) | Con::Upper(_) => T::zero(),
            };
            s >= -tol * (T::one() + b.abs())
        })
    }

    /// β = K⁻¹ M_A m_p into cv for a full active set (no room to try the addition).
    fn dependent_direction(&mut self, p: usize) {
        let (n, q) = (self.n, self.q);
        for i in 0..q {
            self.cv[i] = self.a_dot(p, &self.g[i * n..(i + 1) * n]);
        }
        for i in 0..q {
            let y = self.cv[i] - dot(&self.lf[i * n..i * n + i], &self.yv[..i]);
            self.yv[i] = y;
        }
        for i in 0..q {
            self.yv[i] /= self.dg[i];
        }
        for i in (0..q).rev() {
            let mut b = self.yv[i];
            for k in i + 1..q {
                b -= self.lf[k * n + i] * self.cv[k];
            }
            self.cv[i] = b;
        }
    }

    /// Puts the variables of the active bounds exactly on their values; `false` when that moved
    /// one by more than rounding and a constraint then fails its tolerance, evaluated directly
    /// at the moved point ([`Self::active_hold`], [`Self::direct_violation`]).
    ///
    /// No evaluation is needed when every move is of the order of ε·|b|, or when the moves δ
    /// together cannot change any row by more than a thousandth of the tolerance
    /// (|wᵢ·δ| ≤ ‖wᵢ‖‖δ‖ ≤ max‖wᵢ‖·‖δ‖; the bounds themselves are met exactly): in f64 with a
    /// z_unc far from the bounds, z = z_unc + dz rounds ~ε|z_unc| off an active bound, which
    /// moves no row measurably. In f32 the least-distance step can leave an active bound's
    /// variable ~1e-5 off its value (a slack variable of a soft row on 0, weighted by the
    /// penalty), which moves the rows it enters, and those are evaluated.
    fn snap_bounds(&mut self, z: &mut [T]) -> bool {
        let (mut moved, mut sq) = (T::zero(), T::zero());
        for k in 0..self.q {
            let (j, b) = match self.con(self.iw[HDR + k]) {
                Con::Lower(j) => (j, self.st.lb[j]),
                Con::Upper(j) => (j, self.st.ub[j]),
                Con::Row(_) => continue,
            };
            let d = z[j] - b;
            moved = moved.max(d.abs() / (T::one() + b.abs()));
            sq += d * d;
            z[j] = b;
            self.dz[j] = b - self.zu[j];
        }
        if moved <= T::lit(64.0) * T::epsilon() {
            return true;
        }
        let wmax = self.wn[self.m];
        // (NaN moves fail the comparison and are evaluated.)
        wmax * sq.sqrt() <= T::lit(1e-3) * self.set.tol_feas
            || (self.active_hold() && self.direct_violation(true).is_none())
    }

    /// z = z_unc + dz, active bounds exactly on their values; keeps the active set (with its
    /// vectors and factor) for the next warm start when solved or stopped by the iteration
    /// limit.
    fn finish(&mut self, status: QpStatus, z: &mut [T]) -> QpInfo {
        for ((z, a), b) in z.iter_mut().zip(self.zu).zip(self.dz.iter()) {
            *z = *a + *b;
        }
        let status = if status == QpStatus::Solved && z.iter().any(|v| !v.is_finite()) {
            QpStatus::NumericalError
        } else {
            status
        };
        let (n, m) = (self.n, self.m);
        let status = if status == QpStatus::Solved && !self.snap_bounds(z) {
            QpStatus::NumericalError
        } else {
            status
        };
        if status == QpStatus::Solved {
            self.iw[0] = self.q;
            self.iw[1] = FACTOR_VALID;
        } else if status == QpStatus::MaxIterations {
            // The limit is checked between iterations, where the active set, its flags and the
            // factor agree: keep them, so the next (warm-started) solve continues this one.
            self.iw[0] = self.q;
            self.iw[1] = FACTOR_VALID;
        } else {
            self.iw[0] = 0;
            self.iw[1] = 0;
            let f = self.flags();
            for fl in &mut self.iw[f..f + m + 2 * n] {
                *fl = NONE;
            }
        }
        QpInfo::new(status, self.iters, self.q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked kernels against the plain loops (to rounding) for every size up to 13 and
    /// every starting row of the forward substitution, rows stored with a stride n > q and
    /// garbage beyond each row's length (which they must not read).
    #[test]
    fn blocked_kernels_are_the_plain_loops() {
        let mut next = crate::linalg::test_uniform(0x5851_f42d_4c95_7f2d);
        let n = 14;
        for q in 0..n {
            let mut lf = vec![f64::NAN; n * n];
            for i in 0..q {
                for j in 0..i {
                    lf[i * n + j] = next() - 0.5;
                }
            }
            let b: Vec<f64> = (0..n).map(|_| next()).collect();
            for from in 0..=q {
                // Rows before `from` are solved: the plain loop does all of them, then the
                // kernel continues from the plain values.
                let mut plain = b.clone();
                for i in 0..q {
                    plain[i] -= (0..i).map(|j| lf[i * n + j] * plain[j]).sum::<f64>();
                }
                let mut x = b.clone();
                x[..from].copy_from_slice(&plain[..from]);
                forward_rows(&lf, n, from, q, &mut x);
                for i in 0..q {
                    assert!(
                        (x[i] - plain[i]).abs() <= 1e-12 * (1.0 + plain[i].abs()),
                        "q {q}"
                    );
                }
            }
            let mut plain = b.clone();
            for k in (0..q).rev() {
                for j in 0..k {
                    plain[j] -= lf[k * n + j] * plain[k];
                }
            }
            let mut x = b.clone();
            backward_rows(&lf, n, q, &mut x);
            for i in 0..q {
                assert!(
                    (x[i] - plain[i]).abs() <= 1e-12 * (1.0 + plain[i].abs()),
                    "q {q}"
                );
            }
            let g: Vec<f64> = (0..q * n).map(|_| next() - 0.5).collect();
            let c: Vec<f64> = (0..q).map(|_| next() - 0.5).collect();
            let mut out = vec![f64::NAN; n];
            combine_rows(&g, n, &c, &mut out);
            for (j, o) in out.iter().enumerate() {
                let want = -(0..q).map(|k| c[k] * g[k * n + j]).sum::<f64>();
                assert!((o - want).abs() <= 1e-13, "q {q}");
            }
            let rows: Vec<Vec<f64>> = (0..4).map(|_| (0..q).map(|_| next()).collect()).collect();
            let s = dot4([&rows[0], &rows[1], &rows[2], &rows[3]], &b[..q]);
            for (r, sr) in rows.iter().zip(s) {
                assert!((sr - dot(r, &b[..q])).abs() <= 1e-13, "q {q}");
            }
        }
    }
}
