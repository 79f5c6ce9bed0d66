//! Run-time limits of a compile-time controller (issue 15.3, [`mpc_runtime::controller::limits`]):
//! the controller keeps its limits vector b, the rows' constant part v0 and the simple bounds
//! lb/ub in its own arrays (initialised from the declaration), hands them to every step in
//! place of the compile-time tables, and offers `set_input_bounds`, `set_state_bounds`,
//! `set_output_bounds`, `set_rate_bounds` (for each kind of bound the declaration has) with
//! their getters.

use super::plan::Plan;
use super::{arr, fixed, usz};
use crate::synth::mpc::MpcSynth;
use mpc_runtime::controller::limits::LimitKind;
use mpc_runtime::qp::NO_BOUND;
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

/// Length of the controller's lb/ub arrays: N_VAR with simple bounds or the fixed path (which
/// tests lb < z < ub, ±1e30 without bounds), else 0.
pub fn bounds_len(p: &Plan<'_>) -> usize {
    if p.s.bounds || p.fixed { p.s.nz } else { 0 }
}

/// The initial lb/ub arrays (see [`bounds_len`]).
fn initial_bounds(p: &Plan<'_>) -> (Vec<f64>, Vec<f64>) {
    let s = p.s;
    if s.bounds {
        (s.lb.clone(), s.ub.clone())
    } else {
        let len = bounds_len(p);
        (vec![-NO_BOUND; len], vec![NO_BOUND; len])
    }
}

/// The hidden consts: the declared limits, each row's source entry, the initial lb/ub, and
/// the runtime's `LimitTables`.
pub fn tables(p: &Plan<'_>) -> TokenStream {
    let (name, s) = (p.name, p.s);
    let lay = &s.limit_layout;
    let (nb_l, min_l, nzl_l) = (usz(s.limits.len()), &p.l.min, usz(bounds_len(p)));
    let limits = arr(&s.limits);
    let sources = s.row_source.iter().map(|&i| usz(i));
    // Without rows, no table of row sources.
    let (row_source_const, row_source) = if s.row_source.is_empty() {
        (TokenStream::new(), quote!(&[]))
    } else {
        (
            quote! {
                /// For each row of W z ≤ v, the entry of b its v0 is (± by the block).
                #[doc(hidden)]
                pub const __MPC_ROW_SOURCE: [usize; #min_l] = [#(#sources),*];
            },
            quote!(&#name::__MPC_ROW_SOURCE),
        )
    };
    let (lb, ub) = initial_bounds(p);
    let (lb, ub) = (arr(&lb), arr(&ub));
    let (nu, nx, ny, nr) = (usz(lay.nu), usz(lay.nx), usz(lay.ny), usz(lay.nr));
    let (nh_l, simple) = (&p.l.nh, s.bounds && !s.prestabilized);
    quote! {
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            /// The declared limits b = [u_max; u_min; x_max; x_min; y_max; y_min; du_max;
            /// du_min] in the controller's coordinates (`controller::limits`).
            #[doc(hidden)]
            pub const __MPC_LIMITS: [f64; #nb_l] = #limits;
            #row_source_const
            #[doc(hidden)]
            pub const __MPC_LB0: [f64; #nzl_l] = #lb;
            #[doc(hidden)]
            pub const __MPC_UB0: [f64; #nzl_l] = #ub;
            #[doc(hidden)]
            pub const __MPC_LIMIT_TABLES: ::mpc::__private::controller::limits::LimitTables<'static> =
                ::mpc::__private::controller::limits::LimitTables {
                    layout: ::mpc::__private::controller::limits::LimitLayout {
                        nu: #nu,
                        nx: #nx,
                        ny: #ny,
                        nr: #nr,
                    },
                    declared: &#name::__MPC_LIMITS,
                    row_source: #row_source,
                    horizon: #nh_l,
                    simple_inputs: #simple,
                };
        }
    }
}

/// The controller's fields.
pub fn fields(p: &Plan<'_>) -> TokenStream {
    let (nb_l, min_l, nzl_l) = (usz(p.s.limits.len()), &p.l.min, usz(bounds_len(p)));
    let prune = p.s.prunes().then(|| {
        quote! {
            /// Whether the rows proved never active for the declared box of x(0) still are
            /// with the current limits (`controller::prune::holds`, re-checked when they change).
            __mpc_prune: bool,
        }
    });
    quote! {
        __mpc_limits: [T; #nb_l],
        __mpc_v0: [T; #min_l],
        __mpc_lb: [T; #nzl_l],
        __mpc_ub: [T; #nzl_l],
        #prune
    }
}

/// Their initial values, written through the slot pointer `p` of `init_in_place`.
pub fn init_in_place(p: &Plan<'_>) -> TokenStream {
    let name = p.name;
    let write = |field: &str, table: TokenStream| {
        let f = format_ident!("{}", field);
        quote! {
            __mpc::controller::place::fill_with(
                ::core::ptr::addr_of_mut!((*p).#f),
                |i| T::lit(#table[i]),
            );
        }
    };
    let (b, lb, ub) = (
        write("__mpc_limits", quote!(#name::__MPC_LIMITS)),
        write("__mpc_lb", quote!(#name::__MPC_LB0)),
        write("__mpc_ub", quote!(#name::__MPC_UB0)),
    );
    // (Without rows there is no V0 table: the array is empty.)
    let v0 = if p.s.v0.is_empty() {
        quote!(|_| T::zero())
    } else {
        quote!(|i| T::lit(#name::__MPC_V0[i]))
    };
    let prune = p.s.prunes().then(|| {
        quote! {
            ::core::ptr::addr_of_mut!((*p).__mpc_prune).write(true);
        }
    });
    quote! {
        #b
        __mpc::controller::place::fill_with(
            ::core::ptr::addr_of_mut!((*p).__mpc_v0),
            #v0,
        );
        #lb
        #ub
        #prune
    }
}

/// `MpcData` for a step of `this` (`self` or `__mpc_s`): the compile-time tables with the
/// controller's limits, v0 and simple bounds in place of the declared ones.
pub fn data_expr(p: &Plan<'_>, this: &TokenStream) -> TokenStream {
    let (name, s) = (p.name, p.s);
    let lay = &s.limit_layout;
    let (m, r0) = (lay.nu, lay.block(LimitKind::Rate).0);
    let nr = lay.nr;
    let (m_l, m2_l) = (usz(m), usz(2 * m));
    let (r0_l, r1_l, r2_l) = (usz(r0), usz(r0 + nr), usz(r0 + 2 * nr));
    let ctl = quote!(__mpc::controller);
    let bounds = if s.bounds {
        quote!(::core::option::Option::Some(#ctl::Bounds { lb: &#this.__mpc_lb, ub: &#this.__mpc_ub }))
    } else {
        quote!(::core::option::Option::None)
    };
    let rate = if nr > 0 {
        quote!(::core::option::Option::Some(#ctl::RateLimits {
            du_max: &#this.__mpc_limits[#r0_l..#r1_l],
            du_min: &#this.__mpc_limits[#r1_l..#r2_l],
        }))
    } else {
        quote!(::core::option::Option::None)
    };
    let prune = p.s.prunes().then(|| quote!(.pruned_if(#this.__mpc_prune)));
    quote! {
        <#name as #ctl::Tables<T>>::DATA.with_limits(
            &#this.__mpc_v0,
            #bounds,
            #ctl::InputLimits {
                u_max: &#this.__mpc_limits[..#m_l],
                u_min: &#this.__mpc_limits[#m_l..#m2_l],
                rate: #rate,
            },
        )#prune
    }
}

/// The fixed path's `FixedBounds` from the controller's lb/ub.
pub fn fixed_bounds(this: &TokenStream) -> TokenStream {
    quote! {
        __mpc::controller::fixed::FixedBounds {
            lb: &#this.__mpc_lb,
            ub: &#this.__mpc_ub,
        }
    }
}

/// The kinds of bound, by the name their methods carry (`set_<name>_bounds`, `<name>_bounds`),
/// their keys and the constraint they set.
const KINDS: [(LimitKind, &str, &str, &str, &str); 4] = [
    (
        LimitKind::Input,
        "input",
        "u_min",
        "u_max",
        "u_min ≤ u(k) ≤ u_max (2.115), k = 0..N−1",
    ),
    (
        LimitKind::State,
        "state",
        "x_min",
        "x_max",
        "x_min ≤ x(k) ≤ x_max over the predicted states",
    ),
    (
        LimitKind::Output,
        "output",
        "y_min",
        "y_max",
        "y_min ≤ C x(k) ≤ y_max over the predicted outputs",
    ),
    (
        LimitKind::Rate,
        "rate",
        "du_min",
        "du_max",
        "du_min ≤ u(k) − u(k−1) ≤ du_max, u(−1) the input applied last",
    ),
];

/// One kind of bound as the API shows it (a row of [`KINDS`]) and the operating-point offset
/// of its entries (absolute API, deviations inside).
struct Kind {
    kind: LimitKind,
    what: &'static str,
    lo: &'static str,
    hi: &'static str,
    eq: &'static str,
    offset: Vec<f64>,
}

/// The kinds the declaration has, with their offsets.
fn kinds(p: &Plan<'_>) -> Vec<Kind> {
    KINDS
        .into_iter()
        .filter(|k| declared(p.s, k.0))
        .map(|(kind, what, lo, hi, eq)| Kind {
            kind,
            what,
            lo,
            hi,
            eq,
            offset: match kind {
                LimitKind::Input => p.u_op.clone(),
                LimitKind::State => p.x_op.clone(),
                LimitKind::Output => p.y_op.clone(),
                LimitKind::Rate => vec![0.0; p.s.limit_layout.nr],
            },
        })
        .collect()
}

/// Whether the declaration has some bound of `kind` (then the controller has its setter).
fn declared(s: &MpcSynth, kind: LimitKind) -> bool {
    let (at, len) = s.limit_layout.block(kind);
    s.limits[at..at + 2 * len]
        .iter()
        .any(|v| v.abs() < NO_BOUND)
}

/// The kinds of bound the controller can change (`"input"`, `"state"`, `"output"`, `"rate"`)
/// and their lengths, for the C API.
pub fn declared_kinds(s: &MpcSynth) -> Vec<(&'static str, usize)> {
    KINDS
        .into_iter()
        .filter(|k| declared(s, k.0))
        .map(|(k, name, ..)| (name, s.limit_layout.block(k).1))
        .collect()
}

/// `set_*_bounds` and `*_bounds` for each kind the declaration has, and the private setter
/// they share.
pub fn methods(p: &Plan<'_>) -> TokenStream {
    let name = p.name;
    let this = quote!(self);
    let data = data_expr(p, &this);
    let refresh = if p.fixed {
        let tab = fixed::tables_ref(p);
        quote! {
            self.__mpc_fixed.set_references(&#data, #tab, &self.__mpc_ws.x_ref, &self.__mpc_ws.u_ref);
        }
    } else {
        quote! {
            __mpc::controller::init_screen(&#data, &mut self.__mpc_ws.screen);
        }
    };
    let per_kind = kinds(p).into_iter().map(|k| kind_methods(p, &k));
    let reprove = p.s.prunes().then(|| reprove(p));
    quote! {
        /// Sets one kind of bound (`controller::limits::set_limits`) and forgets what the
        /// old right-hand sides certified: the warm-start active set, the certified balls.
        fn __mpc_set_limits(&mut self, kind: __mpc::controller::limits::LimitKind, lo: &[T], hi: &[T]) -> ::core::result::Result<(), __mpc::controller::MpcError> {
            __mpc::controller::limits::set_limits(
                &#name::__MPC_LIMIT_TABLES,
                kind,
                lo,
                hi,
                __mpc::controller::limits::LimitState {
                    b: &mut self.__mpc_limits,
                    v0: &mut self.__mpc_v0,
                    lb: &mut self.__mpc_lb,
                    ub: &mut self.__mpc_ub,
                },
            )?;
            __mpc::qp::dense::DenseSolver::<T>::clear_active_set(&mut self.__mpc_ws.iwork);
            #refresh
            #reprove
            ::core::result::Result::Ok(())
        }

        #(#per_kind)*
    }
}

/// The pruned rows' proof re-checked on the new limits (`controller::prune::holds`): the rows
/// stay out of the steps only while it holds.
fn reprove(p: &Plan<'_>) -> TokenStream {
    let name = p.name;
    let ctl = quote!(__mpc::controller);
    let (nz_l, np_l) = (usz(p.s.nz), usz(p.s.np));
    quote! {
        let __mpc_d = <#name as #ctl::Tables<T>>::DATA;
        self.__mpc_prune = match (__mpc_d.prune, __mpc_d.ineq) {
            (::core::option::Option::Some(pr), ::core::option::Option::Some(rows)) => #ctl::prune::holds(
                &pr,
                (rows.w, rows.v_p, &self.__mpc_v0),
                (&self.__mpc_lb, &self.__mpc_ub),
                (#nz_l, #np_l),
            ),
            _ => false,
        };
    }
}

fn kind_methods(p: &Plan<'_>, k: &Kind) -> TokenStream {
    let s = p.s;
    let (at, len) = s.limit_layout.block(k.kind);
    let len_l = usz(len);
    let (at_l, at2_l) = (usz(at), usz(at + len));
    let (set, get) = (
        format_ident!("set_{}_bounds", k.what),
        format_ident!("{}_bounds", k.what),
    );
    let (lo, hi) = (format_ident!("{}", k.lo), format_ident!("{}", k.hi));
    let kind = format_ident!("{}", format!("{:?}", k.kind));
    let shifted = k.offset.iter().any(|v| *v != 0.0);
    let off = arr(&k.offset);
    let bind = if shifted {
        quote!(let (mut a, mut b) = (*#lo, *#hi);)
    } else {
        quote!(let (a, b) = (*#lo, *#hi);)
    };
    let (shift_in, shift_out) = if shifted {
        (
            quote! {
                let off: [f64; #len_l] = #off;
                for i in 0..#len_l {
                    a[i] -= T::lit(off[i]);
                    b[i] -= T::lit(off[i]);
                }
            },
            quote! {
                let off: [f64; #len_l] = #off;
                for i in 0..#len_l {
                    a[i] += T::lit(off[i]);
                    b[i] += T::lit(off[i]);
                }
            },
        )
    } else {
        (TokenStream::new(), TokenStream::new())
    };
    let what = k.what;
    let set_doc = format!(
        "Sets the {what} bounds {} from the next step on (absolute values; ±∞ lifts a bound). Only the QP's right-hand sides change — H and the gains, factorised at compile time, stay — and the next step starts cold (the warm-start active set is forgotten). Errors change nothing: `MpcError::InvalidBound(i)` for a NaN, a lower bound of +∞, an upper one of −∞ or `{lo}[i] > {hi}[i]`; `MpcError::UndeclaredBound(i)` for a finite value where the declaration has no bound (the QP has no row for it). The index is into [`{lo}`; `{hi}`].",
        k.eq,
        lo = k.lo,
        hi = k.hi,
    );
    let get_doc = format!(
        "The {what} bounds in use ({}, `{}`), absolute; ±∞ where there is none.",
        k.lo, k.hi
    );
    let none = Literal::f64_unsuffixed(NO_BOUND);
    quote! {
        #[doc = #set_doc]
        pub fn #set(&mut self, #lo: &[T; #len_l], #hi: &[T; #len_l]) -> ::core::result::Result<(), __mpc::controller::MpcError> {
            #bind
            #shift_in
            self.__mpc_set_limits(__mpc::controller::limits::LimitKind::#kind, &a, &b)
        }

        #[doc = #get_doc]
        pub fn #get(&self) -> ([T; #len_l], [T; #len_l]) {
            let mut b = [T::zero(); #len_l];
            let mut a = [T::zero(); #len_l];
            b.copy_from_slice(&self.__mpc_limits[#at_l..#at2_l]);
            a.copy_from_slice(&self.__mpc_limits[#at2_l..#at2_l + #len_l]);
            #shift_out
            for v in a.iter_mut().chain(b.iter_mut()) {
                if v.abs() >= T::lit(#none) * T::lit(0.5) {
                    *v = if *v > T::zero() { T::infinity() } else { -T::infinity() };
                }
            }
            (a, b)
        }
    }
}
