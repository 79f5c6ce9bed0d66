//! The controller's data as `pub const` tables on the user's struct (the public ones
//! documented, the solver's hidden), and the `Tables<f64>`/`Tables<f32>` impls that hand them
//! to the runtime as [`mpc_runtime::controller::MpcData`].

use super::plan::Plan;
use super::{arr, lit, usz};
use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

/// A hidden solver table: its const's name (`__MPC_<name>`) and its entries.
type Hidden<'a> = (&'static str, &'a [f64]);

/// The hidden solver tables, in emission order (an empty one, of a part the controller does
/// not have, is not emitted).
fn hidden_tables<'a>(p: &Plan<'a>) -> [Hidden<'a>; 25] {
    let s = p.s;
    let boxed = |v: &'a [f64]| if s.prunes() { v } else { &[] };
    [
        ("LINV", &s.linv),
        ("F_P", &s.f_p),
        ("F0", &s.f0),
        ("K_P", &s.k_p),
        ("K0", &s.k0),
        ("W", &s.w),
        ("WK_P", &s.wk_p),
        ("WK0", &s.wk0),
        ("V_P", &s.v_p),
        ("V0", &s.v0),
        ("G", &s.g),
        ("Q_P", &s.q_p),
        ("Q0", &s.q0),
        ("LB", &s.lb),
        ("UB", &s.ub),
        ("T_Z", &s.t_z),
        ("T_P", &s.t_p),
        ("DU_MIN", &s.du_min),
        ("DU_MAX", &s.du_max),
        ("L_OBS", &s.l_obs),
        ("M_TARGET", &s.m_target),
        ("U_MIN_DEV", &s.u_min),
        ("U_MAX_DEV", &s.u_max),
        ("X0_LO", boxed(&s.x0_lo)),
        ("X0_HI", boxed(&s.x0_hi)),
    ]
}

/// The tables as emitted: the public consts and the hidden consts.
pub struct Emitted {
    pub public: Vec<TokenStream>,
    pub hidden: Vec<TokenStream>,
}

/// Every table const of the controller (each distinct table emitted once: [`TableSet`]).
pub fn consts(p: &Plan<'_>) -> Emitted {
    let mut set = TableSet::new(p.name, p.s.n, p.s.m, p.s.horizon);
    let public = public_consts(p, &mut set);
    let mut hidden = Vec::new();
    for (id, v) in hidden_tables(p) {
        if v.is_empty() {
            continue;
        }
        let ident = format_ident!("__MPC_{}", id);
        let len = usz(v.len());
        let a = set.init(&ident, v);
        hidden.push(quote! {
            #[doc(hidden)]
            pub const #ident: [f64; #len] = #a;
        });
    }
    if p.s.prunes() {
        let len = usz(p.s.pruned.len());
        let marks = p.s.pruned.iter().map(Option::is_some);
        hidden.push(quote! {
            /// Per row of W z ≤ v: proved never active for x(0) in [X0_LO, X0_HI]
            /// (`controller::prune`).
            #[doc(hidden)]
            pub const __MPC_PRUNED: [bool; #len] = [#(#marks),*];
        });
    }
    Emitted { public, hidden }
}

/// The public, documented tables (A, B, C, Ā, B̄, H, F_x, K, P, K_LQR, bounds, operating point).
fn public_consts(p: &Plan<'_>, set: &mut TableSet<'_>) -> Vec<TokenStream> {
    let s = p.s;
    let (n, m, nh) = (s.n, s.m, s.horizon);
    let nun = nh * m;
    let mut consts = Vec::new();
    let mut push = |id: &str, doc: String, v: &[f64]| {
        let id = format_ident!("{}", id);
        let len = usz(v.len());
        let a = set.init(&id, v);
        consts.push(quote! {
            #[doc = #doc]
            #[allow(long_running_const_eval)]
            pub const #id: [f64; #len] = #a;
        });
    };
    push(
        "A",
        format!("Discrete state matrix A of x(k+1) = Ax(k) + Bu(k) (2.112), {n}×{n} row-major."),
        &s.a,
    );
    push(
        "B",
        format!("Discrete input matrix B (2.112), {n}×{m} row-major."),
        &s.b,
    );
    if s.ny > 0 {
        push(
            "C",
            format!("Output matrix C of y = Cx (2.112), {}×{n} row-major.", s.ny),
            &s.c,
        );
    }
    let idx = if p.seed {
        "the seed's indexing X = x(0..N−1) (2.127): u(N−1) enters no state and is left to its own weight"
    } else {
        "X = x(1..N), with the terminal weight on x(N)"
    };
    push(
        "A_BAR",
        format!(
            "Ā of X = Āx(0) + B̄U (2.131)–(2.132), {}×{n} row-major, in {idx}.",
            nh * n
        ),
        &s.a_bar,
    );
    push(
        "B_BAR",
        format!("B̄ of (2.131)–(2.132), {}×{nun} row-major.", nh * n),
        &s.b_bar,
    );
    push("H", hessian_doc(p), &s.h);
    let x_part = |t: &[f64]| -> Vec<f64> {
        (0..s.nz)
            .flat_map(|i| t[i * s.np..i * s.np + n].to_vec())
            .collect()
    };
    push(
        "F_X",
        format!("F_x of F = F_x x(0) + … (2.136), {}×{n} row-major.", s.nz),
        &x_part(&s.f_p),
    );
    push(
        "K",
        format!(
            "K = −H⁻¹F_x: the unconstrained optimum z = K x(0) (no reference), {}×{n}.",
            s.nz
        ),
        &x_part(&s.k_p),
    );
    if !s.p_term.is_empty() {
        push(
            "P",
            format!("Terminal weight P on x(N), {n}×{n}."),
            &s.p_term,
        );
    }
    if !s.k_lqr.is_empty() {
        push(
            "K_LQR",
            format!("LQR gain K of u = −Kx from the discrete Riccati equation, {m}×{n}."),
            &s.k_lqr,
        );
    }
    let absolute = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(&p.u_op)
            .map(|(b, o)| {
                if b.abs() < mpc_runtime::qp::NO_BOUND {
                    b + o
                } else {
                    *b
                }
            })
            .collect()
    };
    push(
        "U_MIN",
        "Input lower bounds (2.115); ±1e30 means none.".into(),
        &absolute(&s.u_min),
    );
    push(
        "U_MAX",
        "Input upper bounds (2.115).".into(),
        &absolute(&s.u_max),
    );
    if p.op.is_some() {
        push(
            "X_OP",
            "Operating point x* of the linearisation: the model (2.112) is in δx = x − x*.".into(),
            &p.x_op,
        );
        push(
            "U_OP",
            "Operating input u* of the linearisation: the model is in δu = u − u*.".into(),
            &p.u_op,
        );
    }
    consts
}

fn hessian_doc(p: &Plan<'_>) -> String {
    let s = p.s;
    format!(
        "The QP Hessian H (2.135) in the decision vector z ({} entries: {}{}), row-major.",
        s.nz,
        if s.prestabilized {
            "V of u = −Kx + v"
        } else {
            "U (2.129)"
        },
        if s.ns > 0 {
            ", then one slack per softened channel"
        } else {
            ""
        }
    )
}

/// `STATE_NAMES`, `INPUT_NAMES`, `OUTPUT_NAMES` (`state_names = […]` or `x1`, `u1`, `y1`, …).
fn names_consts(n: &crate::synth::names::Names) -> TokenStream {
    let list = |v: &[String]| {
        let len = usz(v.len());
        quote!([&'static str; #len] = [#(#v),*])
    };
    let (x, u, y) = (list(&n.states), list(&n.inputs), list(&n.outputs));
    quote! {
        /// The states' names (`state_names = […]`; default `x1`, `x2`, …), in state order.
        pub const STATE_NAMES: #x;
        /// The inputs' names (`input_names = […]`; default `u1`, …).
        pub const INPUT_NAMES: #u;
        /// The outputs' names y = Cx (`output_names = […]`; default `y1`, …; empty without C).
        pub const OUTPUT_NAMES: #y;
    }
}

/// `impl Plant { sizes; tables }`.
pub fn consts_impl(p: &Plan<'_>, t: &Emitted) -> TokenStream {
    let (name, s, l) = (p.name, p.s, &p.l);
    let doc_impl = format!(
        "Compile-time tables of the MPC generated by `#[linear_mpc]` for `{name}` (row-major `f64`)."
    );
    // NX, NU, NY are the model macro's when stacked on `control_affine` (same meaning for NX, NU).
    let (nx_l, nu_l, ny_l) = (&l.nx, &l.nu, &l.ny);
    let sizes = p.with_item.then(|| {
        quote! {
            /// Number of states n.
            pub const NX: usize = #nx_l;
            /// Number of inputs m.
            pub const NU: usize = #nu_l;
            /// Number of outputs (rows of C; 0 without C).
            pub const NY: usize = #ny_l;
        }
    });
    let (nh_l, nz_l, ns_l, min_l, meq_l, np_l) = (&l.nh, &l.nz, &l.ns, &l.min, &l.meq, &l.np);
    let cond = lit(s.cond_h);
    let indexing_tok = if p.seed {
        quote!(Seed)
    } else {
        quote!(Terminal)
    };
    let bounds_tok = if s.bounds {
        quote!(true)
    } else {
        quote!(false)
    };
    let (consts, hidden) = (&t.public, &t.hidden);
    let names = names_consts(&s.names);
    quote! {
        #[doc = #doc_impl]
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            #sizes
            /// Horizon N (2.113).
            pub const HORIZON: usize = #nh_l;
            /// Number of QP decision variables (N·m plus slacks).
            pub const N_VAR: usize = #nz_l;
            /// Number of slack variables of softened bounds.
            pub const NS: usize = #ns_l;
            /// Number of inequality rows W z ≤ v (2.118).
            pub const N_INEQ: usize = #min_l;
            /// Number of equality rows G z = q (2.117).
            pub const N_EQ: usize = #meq_l;
            /// Length of the parameter vector p = [x(0); x_r; u_r; e; u(−1)].
            pub const NP: usize = #np_l;
            /// Condition number (2-norm) of H, checked at compile time.
            pub const COND_H: f64 = #cond;
            /// Indexing of A_BAR, B_BAR.
            pub const INDEXING: ::mpc::__private::condense::Indexing = ::mpc::__private::condense::Indexing::#indexing_tok;
            /// Sizes of the QP (2.116)–(2.119).
            pub const QP_DIMS: ::mpc::__private::qp::QpDims = ::mpc::__private::qp::QpDims {
                n: #nz_l,
                m_eq: #meq_l,
                m_in: #min_l,
                bounds: #bounds_tok,
            };
            #names
            #(#consts)*
            #(#hidden)*
        }
    }
}

/// `impl Tables<ty> for Plant`: the tables as `MpcData`, grouped by part (an absent part is
/// `None`), cast to `f32` at compile time when `f32`.
pub fn data_impl(p: &Plan<'_>, ty: TokenStream, f32: bool) -> TokenStream {
    let (name, l, s) = (p.name, &p.l, p.s);
    // A table's reference (`&[]` when it is empty, so not emitted).
    let tab = |c: &str, v: &[f64]| {
        let c = format_ident!("{}", c);
        if v.is_empty() {
            quote!(&[])
        } else if f32 {
            quote!(&__mpc::controller::cast_f32(&#name::#c))
        } else {
            quote!(&#name::#c)
        }
    };
    let ctl = quote!(__mpc::controller);
    let some = |present: bool, t: TokenStream| {
        if present {
            quote!(::core::option::Option::Some(#t))
        } else {
            quote!(::core::option::Option::None)
        }
    };
    let opt = |o: Option<usize>| {
        let v = o.map(usz);
        some(o.is_some(), quote!(#v))
    };
    let lay = &s.layout;
    let (lx, lu, ld, lp) = (opt(lay[0]), opt(lay[1]), opt(lay[2]), opt(lay[3]));
    let (linv, f_p, k_p) = (
        tab("__MPC_LINV", &s.linv),
        tab("__MPC_F_P", &s.f_p),
        tab("__MPC_K_P", &s.k_p),
    );
    let f0 = some(!s.f0.is_empty(), tab("__MPC_F0", &s.f0));
    let k0 = some(!s.k0.is_empty(), tab("__MPC_K0", &s.k0));
    let (w, wk_p, wk0, v_p, v0) = (
        tab("__MPC_W", &s.w),
        tab("__MPC_WK_P", &s.wk_p),
        tab("__MPC_WK0", &s.wk0),
        tab("__MPC_V_P", &s.v_p),
        tab("__MPC_V0", &s.v0),
    );
    let ineq = some(
        !s.w.is_empty(),
        quote!(#ctl::Inequality { w: #w, wk_p: #wk_p, wk0: #wk0, v_p: #v_p, v0: #v0 }),
    );
    let (g, q_p, q0) = (
        tab("__MPC_G", &s.g),
        tab("__MPC_Q_P", &s.q_p),
        tab("__MPC_Q0", &s.q0),
    );
    let eq = some(
        !s.g.is_empty(),
        quote!(#ctl::Equality { g: #g, q_p: #q_p, q0: #q0 }),
    );
    let (lb, ub) = (tab("__MPC_LB", &s.lb), tab("__MPC_UB", &s.ub));
    let bounds = some(!s.lb.is_empty(), quote!(#ctl::Bounds { lb: #lb, ub: #ub }));
    let (t_z, t_p) = (tab("__MPC_T_Z", &s.t_z), tab("__MPC_T_P", &s.t_p));
    let prestab = some(
        !s.t_z.is_empty(),
        quote!(#ctl::Prestabilisation { t_z: #t_z, t_p: #t_p }),
    );
    let (umin, umax) = (
        tab("__MPC_U_MIN_DEV", &s.u_min),
        tab("__MPC_U_MAX_DEV", &s.u_max),
    );
    let (dmin, dmax) = (
        tab("__MPC_DU_MIN", &s.du_min),
        tab("__MPC_DU_MAX", &s.du_max),
    );
    let rate = some(
        !s.du_min.is_empty(),
        quote!(#ctl::RateLimits { du_min: #dmin, du_max: #dmax }),
    );
    let l_obs = some(!s.l_obs.is_empty(), tab("__MPC_L_OBS", &s.l_obs));
    let (ta, tb) = (tab("A", &s.a), tab("B", &s.b));
    let dist = some(
        p.observer,
        quote!(#ctl::Disturbance { a: #ta, b: #tb, l_obs: #l_obs }),
    );
    let (ny_l, mt) = (&l.ny, tab("__MPC_M_TARGET", &s.m_target));
    let target = some(
        !s.m_target.is_empty(),
        quote!(#ctl::Target { ny: #ny_l, m: #mt }),
    );
    let (x_lo, x_hi) = (tab("__MPC_X0_LO", &s.x0_lo), tab("__MPC_X0_HI", &s.x0_hi));
    let prune = some(
        s.prunes(),
        quote!(#ctl::prune::Pruning { x_lo: #x_lo, x_hi: #x_hi, rows: &#name::__MPC_PRUNED }),
    );
    let (nx_l, nu_l, nh_l, np_l) = (&l.nx, &l.nu, &l.nh, &l.np);
    quote! {
        impl #ctl::Tables<#ty> for #name {
            const DATA: #ctl::MpcData<'static, #ty> = #ctl::MpcData {
                nx: #nx_l,
                nu: #nu_l,
                horizon: #nh_l,
                np: #np_l,
                dims: #name::QP_DIMS,
                layout: #ctl::Layout { x_ref: #lx, u_ref: #lu, dist: #ld, u_prev: #lp },
                cost: #ctl::Cost { linv: #linv, f_p: #f_p, f0: #f0, k_p: #k_p, k0: #k0 },
                ineq: #ineq,
                eq: #eq,
                bounds: #bounds,
                prestab: #prestab,
                limits: #ctl::InputLimits { u_min: #umin, u_max: #umax, rate: #rate },
                disturbance: #dist,
                target: #target,
                prune: #prune,
            };
        }
    }
}

/// The tables of one controller as emitted: each distinct table once (a later identical one,
/// e.g. K and K_P without references, refers to the first), and the two large public tables
/// that the step never reads — H, symmetric, and B̄, block lower-triangular Toeplitz (2.132)
/// — from their independent entries, expanded by a `const fn` only if the user's code reads
/// them (associated consts are evaluated lazily). At horizon 1000 that is 1.5 of H's and B̄'s
/// 3 million literals fewer for rustc to parse and lower.
struct TableSet<'a> {
    name: &'a Ident,
    n: usize,
    m: usize,
    horizon: usize,
    seen: std::collections::HashMap<Vec<u64>, Ident>,
}

/// Tables smaller than this are always plain literals.
const PACK_MIN: usize = 1024;

impl<'a> TableSet<'a> {
    fn new(name: &'a Ident, n: usize, m: usize, horizon: usize) -> Self {
        TableSet {
            name,
            n,
            m,
            horizon,
            seen: Default::default(),
        }
    }

    /// The initialiser of the table const `id` with entries `v`.
    fn init(&mut self, id: &Ident, v: &[f64]) -> TokenStream {
        let name = self.name;
        let key: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
        if let Some(first) = self.seen.get(&key) {
            return quote!(#name::#first);
        }
        self.seen.insert(key, id.clone());
        let packed = if v.len() < PACK_MIN {
            None
        } else if id == "H" {
            symmetric_upper(v)
        } else if id == "B_BAR" {
            self.toeplitz_column(v)
        } else if id == "__MPC_LINV" {
            lower_packed(v)
        } else {
            None
        };
        match packed {
            Some((f, data, dims)) => {
                let data = arr(&data);
                let dims = dims.iter().map(|d| usz(*d));
                quote!(::mpc::__private::controller::tables::#f(&#data, #(#dims),*))
            }
            None => arr(v),
        }
    }

    /// B̄ (N·n × N·m) from its first block column when block (i, j) = block (i − j, 0) for
    /// i ≥ j and 0 above (checked exactly).
    fn toeplitz_column(&self, v: &[f64]) -> Option<(Ident, Vec<f64>, Vec<usize>)> {
        let (n, m, nh) = (self.n, self.m, self.horizon);
        let cols = nh * m;
        if v.len() != nh * n * cols {
            return None;
        }
        let at = |r: usize, c: usize| v[r * cols + c];
        for i in 0..nh {
            for j in 0..nh {
                for r in 0..n {
                    for c in 0..m {
                        let want = if i >= j { at((i - j) * n + r, c) } else { 0.0 };
                        if at(i * n + r, j * m + c).to_bits() != want.to_bits() {
                            return None;
                        }
                    }
                }
            }
        }
        let col: Vec<f64> = (0..nh * n)
            .flat_map(|r| (0..m).map(move |c| (r, c)))
            .map(|(r, c)| at(r, c))
            .collect();
        Some((format_ident!("block_toeplitz"), col, vec![n, m, nh]))
    }
}

/// A square table whose entries above the diagonal are exactly +0, from its lower triangle
/// (row by row).
fn lower_packed(v: &[f64]) -> Option<(Ident, Vec<f64>, Vec<usize>)> {
    let k = (v.len() as f64).sqrt().round() as usize;
    if k * k != v.len() {
        return None;
    }
    let mut low = Vec::with_capacity(k * (k + 1) / 2);
    for i in 0..k {
        for j in 0..k {
            if j <= i {
                low.push(v[i * k + j]);
            } else if v[i * k + j].to_bits() != 0 {
                return None;
            }
        }
    }
    Some((format_ident!("lower_triangular"), low, vec![k]))
}

/// A square, exactly symmetric table from its upper triangle (row by row).
fn symmetric_upper(v: &[f64]) -> Option<(Ident, Vec<f64>, Vec<usize>)> {
    let k = (v.len() as f64).sqrt().round() as usize;
    if k * k != v.len() {
        return None;
    }
    let mut up = Vec::with_capacity(k * (k + 1) / 2);
    for i in 0..k {
        for j in i..k {
            if v[i * k + j].to_bits() != v[j * k + i].to_bits() {
                return None;
            }
            up.push(v[i * k + j]);
        }
    }
    Some((format_ident!("symmetric"), up, vec![k]))
}
