//! Emission of `#[normal_form_mpc]`: the fixed tables as `pub const`s on the struct, ∂Φ/∂x
//! (when Σr = n), and `<Struct>NfMpc<T = f64>`, whose `step` evaluates z = Φ(x), b(x), A(x) with
//! the law's emitted methods, builds the rows of the input limits and solves the QP
//! (`mpc_runtime::controller::normal_form`).

use crate::analyse::lie::Analysis;
use crate::emit::model::ModelEmit;
use crate::parse::model::ModelDecl;
use crate::parse::normal_form_mpc::LaterStages;
use crate::synth::normal_form_mpc::NfMpcData;
use proc_macro2::{Literal, Span, TokenStream};
use quote::{format_ident, quote};

/// `quote!` with every token at `Span::mixed_site()`: the emitted locals are hygienic.
macro_rules! q {
    ($($t:tt)*) => { quote::quote_spanned!(Span::mixed_site()=> $($t)*) };
}

fn n(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

fn fl(v: f64) -> TokenStream {
    let l = Literal::f64_suffixed(v);
    quote!(#l)
}

fn flat(v: &[f64]) -> TokenStream {
    let items = v.iter().map(|x| fl(*x));
    quote!([#(#items),*])
}

fn doc(lines: &[String]) -> TokenStream {
    let l = lines.iter().map(|s| {
        let s = format!(" {s}");
        quote!(#[doc = #s])
    });
    quote!(#(#l)*)
}

/// Sizes used in array types.
struct Sizes {
    nx: usize,
    nz: usize,
    m: usize,
    nv: usize,
    /// nv + the slacks of soft output bounds.
    nd: usize,
    n_out: usize,
    m_in: usize,
    horizon: usize,
    rmax: usize,
}

/// Text of a small matrix, `[[1, 0.1], [0, 1]]`.
fn mat_text(v: &[f64], rows: usize, cols: usize) -> String {
    let r: Vec<String> = (0..rows)
        .map(|i| {
            let c: Vec<String> = (0..cols).map(|j| format!("{}", v[i * cols + j])).collect();
            format!("[{}]", c.join(", "))
        })
        .collect();
    format!("[{}]", r.join(", "))
}

/// The doc text shared by the controller's rustdoc and the report: prediction model, limits,
/// later stages.
pub fn description(d: &NfMpcData, later_available: bool) -> Vec<String> {
    let rs: Vec<String> = d.r.iter().map(|r| r.to_string()).collect();
    let mut lines = vec![
        format!(
            "MPC on the exactly linearised normal form (2.171) — not the Jacobian linearisation of `linear_mpc`: \
             z = Φ(x) (Σr = {}), prediction model y_i^(r_i) = v_i, chains of r = ({}) integrators, discretised \
             exactly under a held v at T_s = {} s: z(k+1) = A z(k) + B v(k) with A = {}, B = {}. \
             There is no linearisation error anywhere in the state space.",
            d.nz,
            rs.join(", "),
            d.ts,
            mat_text(&d.a, d.nz, d.nz),
            mat_text(&d.b, d.nz, d.m)
        ),
        String::new(),
        format!(
            "Cost Σ_(k<N) (z_k − z_r,k)ᵀQ(z_k − z_r,k) + (v_k − v_r)ᵀR(v_k − v_r) + (z_N − z_r,N)ᵀP(z_N − z_r,N), \
             N = {}, Q = diag{:?}, R = diag{:?}, P = diag{:?}; condensed (2.128)–(2.136) at compile time into \
             H ({}×{}, cond ≈ {:.3e}) and its inverse factor, which every step reuses.",
            d.horizon,
            d.q,
            d.r_w,
            d.p,
            d.horizon * d.m,
            d.horizon * d.m,
            d.cond_h
        ),
        String::new(),
        format!(
            "Input limits u_min = {:?} ≤ u ≤ u_max = {:?} on the physical input u = A(x)⁻¹(v − b(x)): at stage k the \
             rows u_min ≤ A(x_k)⁻¹(v_k − b(x_k)) ≤ u_max, linear in v_k{}. Stage 0 uses the measured x(0): exact, \
             so the applied u always respects the limits (the result is clamped into them to remove the solver's \
             rounding; when the QP is not solved, the unconstrained optimum's u clamped is the fallback).",
            d.u_min,
            d.u_max,
            if d.m == 1 {
                " (one input: an interval of v_k, passed to the solver as simple bounds)"
            } else {
                " (the QP is warm-started from the last constrained step's active set, its factor \
                 rebuilt when these rows change)"
            }
        ),
        String::new(),
        format!(
            "Later stages (an inner approximation of the reachable limits is not guaranteed): `Frozen` evaluates \
             A, b at x(0); `Predicted` at the states of the previous step's predicted trajectory, x recovered \
             from z by Newton's method on Φ with ∂Φ/∂x{}. Default: {:?}. Output bounds are linear in z: \
             exact at every stage ({} rows), {}.",
            if later_available {
                ""
            } else {
                " (not available: Σr < n)"
            },
            d.later,
            d.out_rows.len(),
            match d.soft {
                Some((rho, w)) => format!(
                    "soft: one slack ε ≥ 0 per bounded output ({} slacks) relaxes its rows, cost ρ·ε + ½w·ε² with ρ = {rho}, w = {w}",
                    d.ns
                ),
                None => "hard".to_string(),
            }
        ),
    ];
    lines.push(String::new());
    lines.push(
        "References: row i of `set_reference`'s matrix holds y_ref,i and its derivatives up to order r_i; \
         z_r is extrapolated over the horizon by the same chains under the held v_r = y_ref^(r_i)."
            .into(),
    );
    lines
}

/// The emitted items: tables, the Jacobian of Φ, the controller.
pub fn emit(decl: &ModelDecl, an: &mut Analysis, d: &NfMpcData) -> TokenStream {
    let nx = decl.nx();
    let s = Sizes {
        nx,
        nz: d.nz,
        m: d.m,
        nv: d.horizon * d.m,
        nd: d.nd(),
        n_out: d.out_rows.len(),
        // m = 1: the input limits are bounds on v, not rows of W.
        m_in: if d.m == 1 { 0 } else { 2 * d.horizon * d.m } + d.out_rows.len() + d.ns,
        horizon: d.horizon,
        rmax: d.r.iter().copied().max().unwrap_or(0),
    };
    let full = d.nz == nx;
    let name = &decl.item.ident;
    let states = an.model.states.clone();
    // A(x) without the state: M_k = M_0 at every stage (no inversion per stage).
    let a_const = an.chains.iter().all(|c| {
        c.decoupling_row
            .iter()
            .all(|&e| states.iter().all(|x| !an.model.graph.depends_on(e, x)))
    });
    let mut phi_inv = None;
    let jac = if full {
        let z_roots: Vec<_> = an
            .chains
            .iter()
            .flat_map(|c| c.lie[..c.r].iter().copied())
            .collect();
        let j = an.model.graph.jacobian(&z_roots, &states);
        phi_inv = affine_inverse(&an.model.graph, &j);
        let me = ModelEmit {
            decl,
            an,
            outer: None,
        };
        // (A method of the model's emitter: written for the block that aliases the runtime.)
        me.matrix_fn(
            "normal_form_jacobian",
            &["∂Φ/∂x, the Jacobian of the normal-form coordinates z = Φ(x) (used by `normal_form_mpc` to recover x from z).".into()],
            &j,
        )
    } else {
        quote!()
    };
    let tables = tables(d, &s);
    let inv_const = phi_inv.as_ref().map(|v| {
        let (len, v) = (n(v.len()), flat(v));
        quote! {
            /// Normal-form MPC: (∂Φ/∂x)⁻¹ (n × n, row-major), constant because Φ is affine in x:
            /// x is recovered from z by one exact Newton step.
            pub const NF_PHI_JACOBIAN_INVERSE: [f64; #len] = #v;
        }
    });
    let shape = Shape {
        full,
        phi_affine: phi_inv.is_some(),
        a_const,
    };
    let (ctrl, ctrl_impls) = controller(decl, d, &s, shape);
    // ∂Φ/∂x binds the states under the user's names, and its array literals carry the
    // call-site span (clippy's possible_missing_comma false positive), as the model's impl.
    let jac = (!jac.is_empty()).then(|| {
        quote! {
            #[allow(unused_parens, non_snake_case, clippy::possible_missing_comma)]
            impl #name {
                #jac
            }
        }
    });
    let impls = crate::emit::private_impls(quote!(#jac #ctrl_impls));
    quote! {
        // The tables are numbers computed at compile time; one may happen to be close to π or e.
        #[allow(clippy::approx_constant)]
        impl #name {
            #tables
            #inv_const
        }
        #ctrl
        #impls
    }
}

/// What the model's form lets the step skip.
#[derive(Clone, Copy)]
struct Shape {
    /// Σr = n: x is recovered from z (`later_stages = predicted` available).
    full: bool,
    /// Φ is affine in x (∂Φ/∂x constant and invertible): x from z by one step.
    phi_affine: bool,
    /// A(x) does not depend on x: M_k = M_0 at every stage.
    a_const: bool,
}

/// (∂Φ/∂x)⁻¹, row-major, when every entry of the square Jacobian `j` is a constant and the
/// matrix is well conditioned (then Φ is affine and one Newton step from any x is exact).
fn affine_inverse(g: &crate::expr::Graph, j: &[Vec<crate::expr::ExprId>]) -> Option<Vec<f64>> {
    let n = j.len();
    let mut v = Vec::with_capacity(n * n);
    for row in j {
        if row.len() != n {
            return None;
        }
        for &e in row {
            v.push(g.is_constant(e)?);
        }
    }
    let jm = nalgebra::DMatrix::from_row_slice(n, n, &v);
    let inv = jm.clone().try_inverse()?;
    let cond = jm.norm() * inv.norm();
    if !(cond.is_finite() && cond < 1e8) {
        return None;
    }
    Some(
        (0..n)
            .flat_map(|i| (0..n).map(move |k| (i, k)))
            .map(|(i, k)| inv[(i, k)])
            .collect(),
    )
}

fn tables(d: &NfMpcData, s: &Sizes) -> TokenStream {
    let (nz, m, nv, n_out) = (n(s.nz), n(s.m), n(s.nv), n(s.n_out));
    let nvv = n(s.nd * s.nd);
    let nvz = n(s.nd * s.nz);
    let nvm = n(s.nd * s.m);
    let n_slack = n(d.out_slack.len());
    let slack = d.out_slack.iter().map(|c| n(*c));
    let ns = n(d.ns);
    let soft = flat(&{
        let (rho, w) = d.soft.unwrap_or((0.0, 1.0));
        [rho, w]
    });
    let nzz = n(s.horizon * s.nz * s.nz);
    let nzv = n(s.horizon * s.nz * s.nv);
    let (a, b, h, linv) = (flat(&d.a), flat(&d.b), flat(&d.h), flat(&d.linv));
    let (f_e, h_v, k_e, sx, su) = (
        flat(&d.f_e),
        flat(&d.h_v),
        flat(&d.k_e),
        flat(&d.sx),
        flat(&d.su),
    );
    let (u_min, u_max, y_ref) = (flat(&d.u_min), flat(&d.u_max), flat(&d.y_ref));
    let oi = d.out_rows.iter().map(|r| n(r.0));
    let os = flat(&d.out_rows.iter().map(|r| r.1).collect::<Vec<_>>());
    let ob = flat(&d.out_rows.iter().map(|r| r.2).collect::<Vec<_>>());
    let ts = fl(d.ts);
    let horizon = n(d.horizon);
    let nza = n(s.nz * s.nz);
    let nzb = n(s.nz * s.m);
    let cond = fl(d.cond_h);
    quote! {
        /// Normal-form MPC: sample time T_s (s).
        pub const NF_SAMPLE_TIME: f64 = #ts;
        /// Normal-form MPC: horizon N.
        pub const NF_HORIZON: usize = #horizon;
        /// Normal-form MPC: the exact discretisation A (Σr × Σr, row-major) of the integrator chains.
        pub const NF_A: [f64; #nza] = #a;
        /// Normal-form MPC: B (Σr × m, row-major): z(k+1) = A z(k) + B v(k).
        pub const NF_B: [f64; #nzb] = #b;
        /// Normal-form MPC: the condensed Hessian H (nd × nd, nd = N·m + slacks, row-major).
        pub const NF_H: [f64; #nvv] = #h;
        /// Normal-form MPC: L⁻¹ with H = LLᵀ.
        pub const NF_LINV: [f64; #nvv] = #linv;
        /// Normal-form MPC: an estimate of cond(H).
        pub const NF_COND_H: f64 = #cond;
        /// Normal-form MPC: F_e, F = F_e (z(0) − z_r(0)) − H_v v_r.
        pub const NF_F_E: [f64; #nvz] = #f_e;
        /// Normal-form MPC: H_v = H (1 ⊗ I).
        pub const NF_H_V: [f64; #nvm] = #h_v;
        /// Normal-form MPC: K_e = −H⁻¹F_e.
        pub const NF_K_E: [f64; #nvz] = #k_e;
        /// Normal-form MPC: S_x, z(1..N) = S_x z(0) + S_u V.
        pub const NF_SX: [f64; #nzz] = #sx;
        /// Normal-form MPC: S_u.
        pub const NF_SU: [f64; #nzv] = #su;
        /// Normal-form MPC: input limits (±1e30: none).
        pub const NF_U_MIN: [f64; #m] = #u_min;
        /// Normal-form MPC: input limits (±1e30: none).
        pub const NF_U_MAX: [f64; #m] = #u_max;
        /// Normal-form MPC: the initial output reference.
        pub const NF_Y_REF: [f64; #m] = #y_ref;
        /// Normal-form MPC: output-bound rows, index of the bounded entry of z(1..N).
        pub const NF_OUT_INDEX: [usize; #n_out] = [#(#oi),*];
        /// Normal-form MPC: output-bound rows, +1 upper, −1 lower.
        pub const NF_OUT_SIGN: [f64; #n_out] = #os;
        /// Normal-form MPC: output-bound rows, signed bound.
        pub const NF_OUT_BOUND: [f64; #n_out] = #ob;
        /// Normal-form MPC: the slack relaxing each output-bound row (soft output bounds only).
        pub const NF_OUT_SLACK: [usize; #n_slack] = [#(#slack),*];
        /// Normal-form MPC: the number of slacks of soft output bounds (0: hard).
        pub const NF_SLACKS: usize = #ns;
        /// Normal-form MPC: soft output bounds' penalty ρ and slack weight w.
        pub const NF_SOFT: [f64; 2] = #soft;
        #[doc(hidden)]
        pub const NF_SIZES: [usize; 3] = [#nz, #m, #nv];
    }
}

/// The controller struct (public, full paths) and its impls (for the private block).
fn controller(
    decl: &ModelDecl,
    d: &NfMpcData,
    s: &Sizes,
    shape: Shape,
) -> (TokenStream, TokenStream) {
    let full = shape.full;
    let name = &decl.item.ident;
    let ctrl = format_ident!("{}NfMpc", name);
    let rt = q!(__mpc::controller::normal_form);
    let (nvv, nvz, nvm) = (n(s.nd * s.nd), n(s.nd * s.nz), n(s.nd * s.m));
    let (nzz, nzv) = (n(s.horizon * s.nz * s.nz), n(s.horizon * s.nz * s.nv));
    let (m, nz, n_out, min) = (n(s.m), n(s.nz), n(s.n_out), n(s.m_in));
    // Every array the QP touches has nd = nv + slacks entries per row.
    let nv = n(s.nd);
    let nmm = n(s.horizon * s.m * s.m);
    let nbm = n(s.horizon * s.m);
    let npz = n(s.horizon * s.nz);
    // The workspaces' lengths, in the struct (`::mpc::__private`) and in `new` (`__mpc`).
    let lens = |rt: TokenStream| {
        let dims = if s.m == 1 {
            q!(#rt::qp::QpDims::new(#nv).with_ineq(#min).with_bounds())
        } else {
            q!(#rt::qp::QpDims::new(#nv).with_ineq(#min))
        };
        (
            q!(#rt::qp::dense::work_len(#dims)),
            q!(#rt::qp::dense::iwork_len(#dims)),
        )
    };
    let ((work_pub, iwork_pub), (work, iwork)) = (lens(q!(::mpc::__private)), lens(q!(__mpc)));
    let later = match d.later {
        LaterStages::Frozen => q!(#rt::LaterStages::Frozen),
        LaterStages::Predicted => q!(#rt::LaterStages::Predicted),
    };
    let max_iter = d.max_iterations.map(|k| q!(settings.max_iter = #k;));
    let docs = doc(&description(d, full));
    let input_bounds = s.m == 1;
    let step = step_fn(decl, s, shape);
    let rs = d.r.iter().map(|r| n(*r));
    let accessors = accessors(s, full);
    let strukt = q! {
        #docs
        pub struct #ctrl<T: ::mpc::__private::Real = f64> {
            linv: [T; #nvv], f_e: [T; #nvz], h_v: [T; #nvm], k_e: [T; #nvz],
            sx: [T; #nzz], su: [T; #nzv],
            out_sign: [T; #n_out], out_bound: [T; #n_out], u_min: [T; #m], u_max: [T; #m], soft: [T; 2],
            w: [T; #min * #nv], v: [T; #min], wz: [T; #min], f: [T; #nv], z_unc: [T; #nv], z: [T; #nv],
            lb: [T; #nv], ub: [T; #nv], work: [T; #work_pub], iwork: [usize; #iwork_pub],
            minv: [T; #nmm], b: [T; #nbm], z_pred: [T; #npz], have_pred: bool,
            chain_a: [[T; #nz]; #nz], chain_b: [[T; #m]; #nz],
            z_ref: [T; #nz], v_ref: [T; #m], later: ::mpc::__private::controller::normal_form::LaterStages,
            settings: ::mpc::__private::qp::QpSettings<T>,
        }
    };
    let impls = q! {
        impl<T: __mpc::Real> ::core::default::Default for #ctrl<T> {
            fn default() -> Self {
                Self::new()
            }
        }

        impl<T: __mpc::Real> #ctrl<T> {
            const R: [usize; #m] = [#(#rs),*];

            /// A controller with the compile-time tables, the declared reference and approximation.
            pub fn new() -> Self {
                let c = |v: &[f64], out: &mut [T]| {
                    for (o, x) in out.iter_mut().zip(v) {
                        *o = T::lit(*x);
                    }
                };
                let z = T::zero();
                let mut settings = __mpc::qp::QpSettings::<T>::dense();
                #max_iter
                let mut s = Self {
                    linv: [z; #nvv], f_e: [z; #nvz], h_v: [z; #nvm], k_e: [z; #nvz],
                    sx: [z; #nzz], su: [z; #nzv],
                    out_sign: [z; #n_out], out_bound: [z; #n_out], u_min: [z; #m], u_max: [z; #m], soft: [z; 2],
                    w: [z; #min * #nv], v: [z; #min], wz: [z; #min], f: [z; #nv], z_unc: [z; #nv], z: [z; #nv],
                    lb: [z; #nv], ub: [z; #nv], work: [z; #work], iwork: [0; #iwork],
                    minv: [z; #nmm], b: [z; #nbm], z_pred: [z; #npz], have_pred: false,
                    chain_a: [[z; #nz]; #nz], chain_b: [[z; #m]; #nz],
                    z_ref: [z; #nz], v_ref: [z; #m], later: #later, settings,
                };
                c(&#name::NF_LINV, &mut s.linv);
                for i in 0..#nz {
                    c(&#name::NF_A[i * #nz..(i + 1) * #nz], &mut s.chain_a[i]);
                    c(&#name::NF_B[i * #m..(i + 1) * #m], &mut s.chain_b[i]);
                }
                c(&#name::NF_F_E, &mut s.f_e);
                c(&#name::NF_H_V, &mut s.h_v);
                c(&#name::NF_K_E, &mut s.k_e);
                c(&#name::NF_SX, &mut s.sx);
                c(&#name::NF_SU, &mut s.su);
                c(&#name::NF_OUT_SIGN, &mut s.out_sign);
                c(&#name::NF_OUT_BOUND, &mut s.out_bound);
                c(&#name::NF_U_MIN, &mut s.u_min);
                c(&#name::NF_U_MAX, &mut s.u_max);
                c(&#name::NF_SOFT, &mut s.soft);
                let mut off = 0;
                for (i, r) in Self::R.iter().enumerate() {
                    s.z_ref[off] = T::lit(#name::NF_Y_REF[i]);
                    off += r;
                }
                let t = s.tables();
                let mut w = [z; #min * #nv];
                #rt::init_rows(&t, &mut w);
                s.w = w;
                s
            }

            fn tables(&self) -> #rt::NfTables<'_, T> {
                #rt::NfTables {
                    nz: #nz, m: #m, horizon: #name::NF_HORIZON,
                    linv: &self.linv, f_e: &self.f_e, h_v: &self.h_v, k_e: &self.k_e,
                    sx: &self.sx, su: &self.su,
                    out_index: &#name::NF_OUT_INDEX, out_sign: &self.out_sign, out_bound: &self.out_bound,
                    ns: #name::NF_SLACKS, out_slack: &#name::NF_OUT_SLACK, soft: self.soft,
                    u_min: &self.u_min, u_max: &self.u_max,
                    singular_tolerance: #name::SINGULAR_TOLERANCE,
                    input_bounds: #input_bounds,
                    settings: self.settings,
                }
            }

            #accessors

            #step
        }
    };
    (strukt, impls)
}

/// `set_reference`, `set_later_stages` (when Σr = n), `v_seq`, `z_pred`.
fn accessors(s: &Sizes, full: bool) -> TokenStream {
    let rt = q!(__mpc::controller::normal_form);
    let (m, nr, nv_only) = (n(s.m), n(s.rmax + 1), n(s.nv));
    let setter = if full {
        q! {
            /// Chooses how the input limits of stages 1..N−1 are evaluated (stage 0 is always exact).
            pub fn set_later_stages(&mut self, later: #rt::LaterStages) {
                self.later = later;
                self.have_pred = false;
            }
        }
    } else {
        q!()
    };
    q! {
            /// Sets the reference: row i holds y_ref,i and its derivatives (entry r_i is v_r,i, the
            /// held r_i-th derivative; entries past it are ignored). Non-finite entries are refused.
            pub fn set_reference(
                &mut self,
                y_ref: &__mpc::nalgebra::SMatrix<T, #m, #nr>,
            ) -> ::core::result::Result<(), #rt::NfMpcError> {
                if let ::core::option::Option::Some(i) = __mpc::feedback::first_non_finite(y_ref.as_slice()) {
                    return ::core::result::Result::Err(#rt::NfMpcError::NonFiniteReference(i));
                }
                let mut off = 0;
                for (i, r) in Self::R.iter().enumerate() {
                    for k in 0..*r {
                        self.z_ref[off + k] = y_ref[(i, k)];
                    }
                    self.v_ref[i] = y_ref[(i, *r)];
                    off += r;
                }
                ::core::result::Result::Ok(())
            }

            #setter

            /// The optimal virtual-input sequence V of the last step (N·m).
            pub fn v_seq(&self) -> &[T] {
                &self.z[..#nv_only]
            }

            /// The predicted z(1..N) of the last step (N·Σr).
            pub fn z_pred(&self) -> &[T] {
                &self.z_pred
            }
    }
}

fn step_fn(decl: &ModelDecl, s: &Sizes, shape: Shape) -> TokenStream {
    let name = &decl.item.ident;
    let rt = q!(__mpc::controller::normal_form);
    let (m, nz, nx) = (n(s.m), n(s.nz), n(s.nx));
    let mm = n(s.m * s.m);
    let inv_s = n(s.m * s.m + s.m);
    let input_bounds = s.m == 1;
    let nv_only = n(s.nv);
    let xs = q!(__mpc::nalgebra::SVector<T, #nx>);
    let predicted = if shape.full {
        let recover = recover_fn(decl, s, shape.phi_affine);
        let stage_minv = if shape.a_const {
            // A does not depend on x: M_k = M_0.
            q! {
                let (head, tail) = self.minv.split_at_mut(#mm);
                tail[(k - 1) * #mm..k * #mm].copy_from_slice(head);
                true
            }
        } else {
            q! {
                let ak = model.decoupling_matrix(&xk);
                let mut af = [T::zero(); #mm];
                for i in 0..#m {
                    for j in 0..#m {
                        af[i * #m + j] = ak[(i, j)];
                    }
                }
                let dst = &mut self.minv[k * #mm..(k + 1) * #mm];
                #rt::invert_decoupling(&af, #m, dst, &mut scratch, #name::SINGULAR_TOLERANCE).is_ok()
            }
        };
        q! {
            if self.later == #rt::LaterStages::Predicted && self.have_pred {
                // Stage k's state is the previous prediction's z(k) (row k of z(1..N) shifted by one).
                let target = &self.z_pred[k * #nz..(k + 1) * #nz];
                let mut xk = x_prev;
                #recover
                if converged {
                    let bk = model.lie_f_r(&xk);
                    let inverted = { #stage_minv };
                    if inverted && bk.iter().all(|v| v.is_finite()) {
                        for i in 0..#m {
                            self.b[k * #m + i] = bk[i];
                        }
                        x_prev = xk;
                        done = true;
                    }
                }
            }
        }
    } else {
        q!()
    };
    q! {
        /// One receding-horizon step at the measured state x: z = Φ(x), the limits' rows, the QP,
        /// and u = A(x)⁻¹(v0 − b(x)) within the limits. Errors as the law (non-finite state or
        /// parameter, singular A(x)); QP outcomes in the status. No heap.
        pub fn step(
            &mut self,
            model: &#name,
            x: &#xs,
        ) -> ::core::result::Result<#rt::NfStep<T, #m>, #rt::NfMpcError> {
            use __mpc::feedback::{first_non_finite, FeedbackError};
            if let ::core::option::Option::Some(index) = first_non_finite(x.as_slice()) {
                return ::core::result::Result::Err(FeedbackError::NonFiniteState { index }.into());
            }
            let z0 = model.normal_form(x);
            let a0 = model.decoupling_matrix(x);
            let b0 = model.lie_f_r(x);
            if first_non_finite(z0.as_slice()).is_some() || first_non_finite(b0.as_slice()).is_some() {
                return ::core::result::Result::Err(FeedbackError::NonFiniteResult.into());
            }
            let mut af = [T::zero(); #mm];
            for i in 0..#m {
                for j in 0..#m {
                    af[i * #m + j] = a0[(i, j)];
                }
            }
            let mut scratch = [T::zero(); #inv_s];
            #rt::invert_decoupling(&af, #m, &mut self.minv[..#mm], &mut scratch, #name::SINGULAR_TOLERANCE)?;
            for i in 0..#m {
                self.b[i] = b0[i];
            }
            #[allow(unused_mut, unused_variables)]
            let mut x_prev = *x;
            for k in 1..#name::NF_HORIZON {
                #[allow(unused_mut)]
                let mut done = false;
                #predicted
                if !done {
                    let (head, tail) = self.minv.split_at_mut(#mm);
                    tail[(k - 1) * #mm..k * #mm].copy_from_slice(head);
                    let (head, tail) = self.b.split_at_mut(#m);
                    tail[(k - 1) * #m..k * #m].copy_from_slice(head);
                }
            }
            let t = #rt::NfTables {
                nz: #nz, m: #m, horizon: #name::NF_HORIZON,
                linv: &self.linv, f_e: &self.f_e, h_v: &self.h_v, k_e: &self.k_e,
                sx: &self.sx, su: &self.su,
                out_index: &#name::NF_OUT_INDEX, out_sign: &self.out_sign, out_bound: &self.out_bound,
                ns: #name::NF_SLACKS, out_slack: &#name::NF_OUT_SLACK, soft: self.soft,
                u_min: &self.u_min, u_max: &self.u_max,
                singular_tolerance: #name::SINGULAR_TOLERANCE,
                input_bounds: #input_bounds,
                settings: self.settings,
            };
            let mut st = #rt::NfState {
                w: &mut self.w, v: &mut self.v, wz: &mut self.wz, f: &mut self.f,
                z_unc: &mut self.z_unc, z: &mut self.z, lb: &mut self.lb, ub: &mut self.ub,
                work: &mut self.work, iwork: &mut self.iwork,
            };
            let info = #rt::step::<T, #nz, #m>(&t, &mut st, z0.as_slice(), &self.z_ref, &self.v_ref, &self.minv, &self.b)?;
            let status = #rt::status_of(info.status);
            if !status.is_solved() {
                self.z = self.z_unc;
            }
            #rt::predict_fixed(&self.chain_a, &self.chain_b, z0.as_slice(), &self.z[..#nv_only], &mut self.z_pred);
            self.have_pred = status.is_solved();
            let mut u = [T::zero(); #m];
            let mut v = [T::zero(); #m];
            v.copy_from_slice(&self.z[..#m]);
            #rt::apply(&t, &self.minv[..#mm], &v, &self.b[..#m], &mut u);
            if first_non_finite(&u).is_some() {
                self.have_pred = false;
                return ::core::result::Result::Err(FeedbackError::NonFiniteResult.into());
            }
            ::core::result::Result::Ok(#rt::NfStep { u, v, status, iterations: info.iterations })
        }
    }
}

/// Recovers x from z = `target` into `xk` (started at the previous stage's x) and sets
/// `converged`: one exact step with the constant (∂Φ/∂x)⁻¹ when Φ is affine, else up to four
/// Newton steps with the emitted Jacobian.
fn recover_fn(decl: &ModelDecl, s: &Sizes, affine: bool) -> TokenStream {
    let name = &decl.item.ident;
    let rt = q!(__mpc::controller::normal_form);
    let (nz, nx) = (n(s.nz), n(s.nx));
    if affine {
        return q! {
            let phi = model.normal_form(&xk);
            let mut converged = true;
            let mut dx = [T::zero(); #nx];
            for (i, d) in dx.iter_mut().enumerate() {
                for j in 0..#nz {
                    *d += T::lit(#name::NF_PHI_JACOBIAN_INVERSE[i * #nz + j]) * (phi[j] - target[j]);
                }
            }
            for i in 0..#nx {
                xk[i] -= dx[i];
                converged &= xk[i].is_finite();
            }
        };
    }
    q! {
        let mut converged = false;
        for _ in 0..4 {
            let phi = model.normal_form(&xk);
            let mut res = [T::zero(); #nz];
            let mut norm = T::zero();
            let mut scale = T::one();
            for i in 0..#nz {
                res[i] = phi[i] - target[i];
                norm = norm.max(res[i].abs());
                scale = scale.max(target[i].abs());
            }
            if !(norm <= T::epsilon().sqrt() * scale) {
                let jm = model.normal_form_jacobian(&xk);
                let mut jac = [T::zero(); #nz * #nx];
                for i in 0..#nz {
                    for j in 0..#nx {
                        jac[i * #nx + j] = jm[(i, j)];
                    }
                }
                if !#rt::newton_update(xk.as_mut_slice(), &mut jac, &mut res) {
                    break;
                }
            } else {
                converged = true;
                break;
            }
        }
    }
}

/// The stub of `<Struct>NfMpc` after an error of the declaration (the build fails on that error;
/// the stub only keeps user code from adding a cascade of "no type `…NfMpc`").
pub fn fallback(name: &syn::Ident, shape: &crate::parse::model::Shape) -> TokenStream {
    let ctrl = format_ident!("{}NfMpc", name);
    let nx = n(shape.nx.unwrap_or(1));
    let nu = n(shape.nu.unwrap_or(1));
    let nr = n(shape.nx.unwrap_or(1) + 1);
    let rt = quote!(::mpc::__private::controller::normal_form);
    let stub = quote!(::core::unreachable!(
        "stub emitted after a compile error in #[control_affine]"
    ));
    quote! {
        #[allow(unused_variables, dead_code, missing_docs, clippy::all)]
        pub struct #ctrl<T: ::mpc::__private::Real = f64>(::core::marker::PhantomData<T>);
        #[allow(unused_variables, dead_code, missing_docs, clippy::all)]
        impl<T: ::mpc::__private::Real> #ctrl<T> {
            pub fn new() -> Self { #stub }
            pub fn set_reference(&mut self, y_ref: &::mpc::__private::nalgebra::SMatrix<T, #nu, #nr>)
                -> ::core::result::Result<(), #rt::NfMpcError> { #stub }
            pub fn set_later_stages(&mut self, later: #rt::LaterStages) { #stub }
            pub fn v_seq(&self) -> &[T] { #stub }
            pub fn z_pred(&self) -> &[T] { #stub }
            pub fn step(&mut self, model: &#name, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::core::result::Result<#rt::NfStep<T, #nu>, #rt::NfMpcError> { #stub }
        }
    }
}
