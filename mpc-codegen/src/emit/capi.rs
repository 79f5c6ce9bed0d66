//! `c_api = true | "prefix"`: `extern "C"` entry points for firmware written in C, next to the
//! Rust API of a controller (`#[linear_mpc]`) or a law (`#[control_affine]`).
//!
//! Every item is a plain top-level item with literal constants, so that cbindgen, run on the
//! expanded code (`mpc-codegen header`), writes the C header. Symbols are the prefix followed by
//! the function's name (`di_step`); constants the prefix in upper case (`DI_OK`, `DI_NX`). The
//! status codes are [`mpc_runtime::capi`]'s. The functions never panic and never write through
//! a pointer they did not check for null and alignment.

use crate::parse::capi::CApi;
use crate::parse::model::ModelDecl;
use mpc_runtime::capi as codes;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

fn sym(prefix: &str, name: &str) -> Ident {
    // Link-time names, seen by C: not hygienic on purpose.
    format_ident!("{}_{}", prefix, name, span = Span::call_site())
}

fn konst(prefix: &str, name: &str) -> Ident {
    format_ident!(
        "{}_{}",
        prefix.to_ascii_uppercase(),
        name,
        span = Span::call_site()
    )
}

fn usz(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

/// The status codes as `PREFIX_NAME` constants (literals, for the header), and sizes.
fn constants(prefix: &str, sizes: &[(&str, usize, &str)]) -> TokenStream {
    let codes = codes::CODES.iter().map(|(name, v, doc)| {
        let id = konst(prefix, name);
        let v = Literal::i32_unsuffixed(*v);
        let doc = format!(" Status code: {doc}.");
        quote! {
            #[doc = #doc]
            pub const #id: ::core::ffi::c_int = #v;
        }
    });
    let sizes = sizes.iter().map(|(name, v, doc)| {
        let id = konst(prefix, name);
        let doc = format!(" {doc}");
        let v = usz(*v);
        quote! {
            #[doc = #doc]
            pub const #id: usize = #v;
        }
    });
    quote!(#(#codes)* #(#sizes)*)
}

/// The entry points of a controller `ctrl` (`PlantMpc`): caller storage, no allocator.
///
/// `size()`/`align()` of the storage, `init(mem, len)` (builds the controller in place),
/// `step(ctrl, x, u)`, `reset(ctrl)`; with a Kalman filter of `ny` measured outputs
/// (`observer_ny`), also `step_output(ctrl, y, u)`.
pub fn controller(
    c_api: Option<&CApi>,
    ctrl: &Ident,
    (nx, nu, horizon): (usize, usize, usize),
    observer_ny: Option<usize>,
    bounds: &[(&'static str, usize)],
) -> TokenStream {
    let Some(c_api) = c_api else {
        return TokenStream::new();
    };
    let p = c_api.prefix_or(&ctrl.to_string());
    let mut sizes = vec![
        ("NX", nx, "Number of states: the length of `x`."),
        ("NU", nu, "Number of inputs: the length of `u`."),
        ("HORIZON", horizon, "Prediction horizon N."),
    ];
    if let Some(ny) = observer_ny {
        sizes.push(("NY", ny, "Number of measured outputs: the length of `y`."));
    }
    let consts = constants(&p, &sizes);
    let step_output = observer_ny.map(|ny| step_output(&p, ctrl, ny, nu));
    let set_bounds = bounds
        .iter()
        .map(|(kind, len)| set_bounds(&p, ctrl, kind, *len));
    let (size, align, init, step, reset) = (
        sym(&p, "size"),
        sym(&p, "align"),
        sym(&p, "init"),
        sym(&p, "step"),
        sym(&p, "reset"),
    );
    let (ok, null, misaligned, too_small) = (
        konst(&p, "OK"),
        konst(&p, "NULL_POINTER"),
        konst(&p, "MISALIGNED"),
        konst(&p, "TOO_SMALL"),
    );
    let rt = quote!(::mpc::__private);
    let ty = quote!(#ctrl<f64>);
    let step_body = step_body(ctrl, (quote!(x), nx), nu, quote!(step));
    let size_doc =
        format!(" Bytes of storage a `{ctrl}` (f64) needs: give at least this to `{init}`.");
    let init_doc = format!(
        " Builds the controller `{ctrl}` (cold start, declared references) in the storage `mem` of \
         `len` bytes. Returns `{ok}`, or `{null}`, `{misaligned}` (`mem` not aligned to `{align}()`), \
         `{too_small}` (`len < {size}()`), and then writes nothing.\n\n# Safety\n\n`mem` must be \
         null or valid for writes of `len` bytes, and not used otherwise while the controller lives."
    );
    let step_doc = format!(
        " One step: reads the state `x[{nx}]`, writes the input to apply `u[{nu}]`. Returns `{ok}` \
         (solved), a positive code (`u` is the fallback input) or a negative code (fault, `u` not \
         written).\n\n# Safety\n\n`ctrl` must be null or storage on which `{init}` returned `{ok}`, \
         not used by another call at the same time; `x` null or valid for reading {nx} doubles; \
         `u` null or valid for writing {nu} doubles, not overlapping `ctrl`."
    );
    let reset_doc = format!(
        " Forgets the history (warm start, previous input, disturbance estimate).\n\n# Safety\n\n\
         As for `{step}`: `ctrl` null or initialised by `{init}`, not in use by another call."
    );
    quote! {
        #consts

        #[doc = #size_doc]
        #[unsafe(no_mangle)]
        pub extern "C" fn #size() -> usize {
            ::core::mem::size_of::<#ty>()
        }

        /// Alignment in bytes the controller's storage needs.
        #[unsafe(no_mangle)]
        pub extern "C" fn #align() -> usize {
            ::core::mem::align_of::<#ty>()
        }

        #[doc = #init_doc]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #init(mem: *mut ::core::ffi::c_void, len: usize) -> ::core::ffi::c_int {
            let __mpc_slot = mem.cast::<::core::mem::MaybeUninit<#ty>>();
            if let ::core::result::Result::Err(code) = #rt::capi::check_ptr(__mpc_slot.cast_const()) {
                return code;
            }
            if len < ::core::mem::size_of::<#ty>() {
                return #too_small;
            }
            // SAFETY: non-null, aligned, `len` ≥ size bytes writable (checked / the contract).
            let __mpc_slot = unsafe { &mut *__mpc_slot };
            <#ty>::init_in_place(__mpc_slot);
            #ok
        }

        #[doc = #step_doc]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #step(ctrl: *mut ::core::ffi::c_void, x: *const f64, u: *mut f64) -> ::core::ffi::c_int {
            #step_body
        }

        #step_output
        #(#set_bounds)*

        #[doc = #reset_doc]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #reset(ctrl: *mut ::core::ffi::c_void) -> ::core::ffi::c_int {
            let __mpc_ctrl = ctrl.cast::<#ty>();
            if let ::core::result::Result::Err(code) = #rt::capi::check_ptr(__mpc_ctrl.cast_const()) {
                return code;
            }
            // SAFETY: non-null, aligned, initialised by `init`, not aliased (the contract).
            unsafe { &mut *__mpc_ctrl }.reset();
            #ok
        }
    }
}

/// The body of a step entry point `(ctrl, input, u)`: checks the pointers, reads `len` doubles
/// from `input`, calls `method` of the controller with them and writes u, or returns the code.
fn step_body(
    ctrl: &Ident,
    (input, len): (TokenStream, usize),
    nu: usize,
    method: TokenStream,
) -> TokenStream {
    let (len_l, nu_l) = (usz(len), usz(nu));
    let rt = quote!(::mpc::__private);
    quote! {
        let __mpc_ctrl = ctrl.cast::<#ctrl<f64>>();
        let __mpc_checked = #rt::capi::check_ptr(__mpc_ctrl.cast_const())
            .and_then(|()| #rt::capi::check_ptr(u.cast_const()));
        if let ::core::result::Result::Err(code) = __mpc_checked {
            return code;
        }
        // SAFETY: the input is checked by `read`, valid for that many reads (the contract).
        let __mpc_in: [f64; #len_l] = match unsafe { #rt::capi::read::<#len_l>(#input) } {
            ::core::result::Result::Ok(v) => v,
            ::core::result::Result::Err(code) => return code,
        };
        // SAFETY: non-null, aligned, initialised by `init`, not aliased (the contract).
        let __mpc_ctrl = unsafe { &mut *__mpc_ctrl };
        match __mpc_ctrl.#method(&__mpc_in) {
            ::core::result::Result::Ok(s) => {
                // SAFETY: `u` non-null, aligned (checked), valid for NU writes (the contract).
                unsafe { u.cast::<[f64; #nu_l]>().write(s.u) };
                #rt::capi::status_code(s.status)
            }
            ::core::result::Result::Err(e) => #rt::capi::error_code(&e),
        }
    }
}

/// `step_output(ctrl, y, u)`: the Kalman filter's correction with the measurement `y`, the step
/// from the estimate, the time update with the input applied (`step_output` of the Rust API).
fn step_output(p: &str, ctrl: &Ident, ny: usize, nu: usize) -> TokenStream {
    let (name, init, step, ok) = (
        sym(p, "step_output"),
        sym(p, "init"),
        sym(p, "step"),
        konst(p, "OK"),
    );
    let body = step_body(ctrl, (quote!(y), ny), nu, quote!(step_output));
    let doc = format!(
        " One output-feedback step: reads the measurement `y[{ny}]`, corrects the Kalman \
         filter's estimate, steps the MPC from it, predicts with the input and writes it to \
         `u[{nu}]`. Returns `{ok}` (solved), a positive code (`u` is the fallback input) or a \
         negative code (fault, e.g. a non-finite `y`: `u` not written, the estimate unchanged).\n\n\
         # Safety\n\nAs for `{step}`: `ctrl` null or initialised by `{init}`, not in use by \
         another call; `y` null or valid for reading {ny} doubles; `u` null or valid for \
         writing {nu} doubles, not overlapping `ctrl`."
    );
    quote! {
        #[doc = #doc]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #name(ctrl: *mut ::core::ffi::c_void, y: *const f64, u: *mut f64) -> ::core::ffi::c_int {
            #body
        }
    }
}

/// `set_<kind>_bounds(ctrl, lo, hi)`: the Rust API's `set_<kind>_bounds` with `len` doubles
/// each.
fn set_bounds(p: &str, ctrl: &Ident, kind: &str, len: usize) -> TokenStream {
    let method = format_ident!("set_{}_bounds", kind);
    let (name, init, step, ok) = (
        sym(p, &format!("set_{kind}_bounds")),
        sym(p, "init"),
        sym(p, "step"),
        konst(p, "OK"),
    );
    let invalid = konst(p, "INVALID_BOUND");
    let len_l = usz(len);
    let rt = quote!(::mpc::__private);
    let doc = format!(
        " Sets the {kind} bounds `lo[{len}] ≤ · ≤ hi[{len}]` from the next step on (±INFINITY \
         lifts one). Returns `{ok}`, or `{invalid}` (NaN, lo > hi, an infinite bound on the wrong \
         side, or a finite one the declaration lacks) and then changes nothing.\n\n# Safety\n\n\
         As for `{step}`: `ctrl` null or initialised by `{init}`, not in use by another call; `lo` \
         and `hi` null or valid for reading {len} doubles."
    );
    quote! {
        #[doc = #doc]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #name(ctrl: *mut ::core::ffi::c_void, lo: *const f64, hi: *const f64) -> ::core::ffi::c_int {
            let __mpc_ctrl = ctrl.cast::<#ctrl<f64>>();
            if let ::core::result::Result::Err(code) = #rt::capi::check_ptr(__mpc_ctrl.cast_const()) {
                return code;
            }
            // SAFETY: checked by `read`, valid for that many reads (the contract).
            let __mpc_lo: [f64; #len_l] = match unsafe { #rt::capi::read::<#len_l>(lo) } {
                ::core::result::Result::Ok(v) => v,
                ::core::result::Result::Err(code) => return code,
            };
            // SAFETY: as for `lo`.
            let __mpc_hi: [f64; #len_l] = match unsafe { #rt::capi::read::<#len_l>(hi) } {
                ::core::result::Result::Ok(v) => v,
                ::core::result::Result::Err(code) => return code,
            };
            // SAFETY: non-null, aligned, initialised by `init`, not aliased (the contract).
            match unsafe { &mut *__mpc_ctrl }.#method(&__mpc_lo, &__mpc_hi) {
                ::core::result::Result::Ok(()) => #ok,
                ::core::result::Result::Err(e) => #rt::capi::error_code(&e),
            }
        }
    }
}

/// The parameters argument of a law's entry points (omitted when the struct has no fields) and
/// the expression building the model value from it.
fn law_params(decl: &ModelDecl) -> (TokenStream, TokenStream, TokenStream) {
    let name = &decl.item.ident;
    let rt = quote!(::mpc::__private);
    if decl.params.is_empty() {
        return (quote!(), quote!(), quote!(#name {}));
    }
    let np = usz(decl.params.len());
    let fields = decl.params.iter().enumerate().map(|(i, f)| {
        let i = usz(i);
        quote!(#f: __mpc_p[#i])
    });
    (
        quote!(params: *const f64,),
        quote! {
            // SAFETY: checked by `read`, valid for NPARAM reads (the contract).
            let __mpc_p: [f64; #np] = match unsafe { #rt::capi::read::<#np>(params) } {
                ::core::result::Result::Ok(v) => v,
                ::core::result::Result::Err(code) => return code,
            };
        },
        quote!(#name { #(#fields),* }),
    )
}

/// One law entry point `name(params, x, r, u)`: reads `x[NX]` and `r[nr]`, calls `call`
/// (an expression of `__mpc_m`, `__mpc_x`, `__mpc_r`) and writes `u[NU]`.
fn law_fn(
    decl: &ModelDecl,
    name: &Ident,
    doc: &str,
    r_arg: &Ident,
    nr: usize,
    call: TokenStream,
) -> TokenStream {
    let rt = quote!(::mpc::__private);
    let (nx, nu) = (usz(decl.nx()), usz(decl.nu()));
    let nr_l = usz(nr);
    let (p_arg, p_read, model) = law_params(decl);
    let ok = Literal::i32_unsuffixed(codes::OK);
    quote! {
        #[doc = #doc]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #name(#p_arg x: *const f64, #r_arg: *const f64, u: *mut f64) -> ::core::ffi::c_int {
            if let ::core::result::Result::Err(code) = #rt::capi::check_ptr(u.cast_const()) {
                return code;
            }
            #p_read
            // SAFETY: checked by `read`, valid for the documented reads (the contract).
            let __mpc_x: [f64; #nx] = match unsafe { #rt::capi::read::<#nx>(x) } {
                ::core::result::Result::Ok(v) => v,
                ::core::result::Result::Err(code) => return code,
            };
            // SAFETY: as above.
            let __mpc_r: [f64; #nr_l] = match unsafe { #rt::capi::read::<#nr_l>(#r_arg) } {
                ::core::result::Result::Ok(v) => v,
                ::core::result::Result::Err(code) => return code,
            };
            let __mpc_m = #model;
            let __mpc_x = #rt::nalgebra::SVector::<f64, #nx>::from(__mpc_x);
            match #call {
                ::core::result::Result::Ok(v) => {
                    let __mpc_u: [f64; #nu] = v.into();
                    // SAFETY: `u` non-null, aligned (checked), valid for NU writes (the contract).
                    unsafe { u.cast::<[f64; #nu]>().write(__mpc_u) };
                    #ok
                }
                ::core::result::Result::Err(e) => #rt::capi::feedback_code(&e),
            }
        }
    }
}

/// The entry points of a `#[control_affine]` law: `linearizing_control(params, x, v, u)` and,
/// with an outer loop, `control(params, x, y_ref, u)` (`y_ref` row-major NY × NR: output i's
/// reference and its derivatives at `y_ref[i·NR + k]`). `params` are the struct's fields in
/// declaration order, omitted when it has none.
pub fn law(decl: &ModelDecl, rmax: usize, has_outer: bool) -> TokenStream {
    let Some(c_api) = &decl.c_api else {
        return TokenStream::new();
    };
    let name = &decl.item.ident;
    let p = c_api.prefix_or(&name.to_string());
    let (ny, nr) = (decl.ny(), rmax + 1);
    let consts = constants(
        &p,
        &[
            ("NX", decl.nx(), "Number of states: the length of `x`."),
            ("NU", decl.nu(), "Number of inputs: the length of `u`."),
            ("NY", ny, "Number of outputs: the length of `v`."),
            (
                "NR",
                nr,
                "Columns of `y_ref`: each output's reference and its derivatives up to the largest relative degree.",
            ),
            (
                "NPARAM",
                decl.params.len(),
                "Number of parameters (the struct's fields, in declaration order).",
            ),
        ],
    );
    let params: Vec<String> = decl.params.iter().map(|p| p.to_string()).collect();
    let contract = format!(
        "\n\n# Safety\n\n{}`x` null or valid for reading {} doubles; `u` null or valid for writing {} doubles.",
        if params.is_empty() {
            String::new()
        } else {
            format!(
                "`params` null or valid for reading {} doubles ({}); ",
                params.len(),
                params.join(", ")
            )
        },
        decl.nx(),
        decl.nu()
    );
    let lin_doc = format!(
        " The linearising law of `{name}` for the virtual input `v[{ny}]`: writes `u`. Returns \
         `{}_OK` or a negative code (`u` not written).{contract} `v` null or valid for reading {ny} doubles.",
        p.to_ascii_uppercase()
    );
    let lin = law_fn(
        decl,
        &sym(&p, "linearizing_control"),
        &lin_doc,
        &format_ident!("v"),
        ny,
        {
            let ny_l = usz(ny);
            quote!(__mpc_m.linearizing_control(&__mpc_x, &::mpc::__private::nalgebra::SVector::<f64, #ny_l>::from(__mpc_r)))
        },
    );
    let ctl = if has_outer {
        let doc = format!(
            " The whole law of `{name}` (normal form, outer loop, linearising law) for the reference \
             `y_ref[{ny}·{nr}]` (row-major: output i's reference and its derivatives at \
             `y_ref[i·{nr} + k]`): writes `u`. Returns `{}_OK` or a negative code (`u` not written).\
             {contract} `y_ref` null or valid for reading {} doubles.",
            p.to_ascii_uppercase(),
            ny * nr
        );
        let (ny_l, nr_l) = (usz(ny), usz(nr));
        law_fn(
            decl,
            &sym(&p, "control"),
            &doc,
            &format_ident!("y_ref"),
            ny * nr,
            quote!(__mpc_m.control(&__mpc_x, &::mpc::__private::nalgebra::SMatrix::<f64, #ny_l, #nr_l>::from_fn(|i, k| __mpc_r[i * #nr_l + k]))),
        )
    } else {
        quote!()
    };
    quote!(#consts #lin #ctl)
}

#[cfg(test)]
mod tests {
    use crate::expand::control_affine;
    use crate::expand::linear_mpc::linear_mpc;
    use quote::quote;

    fn mpc(c_api: proc_macro2::TokenStream) -> String {
        linear_mpc(
            quote!(a = [[1.0]], b = [[1.0]], q = [[1.0]], r = [[1.0]], horizon = 2, #c_api),
            quote!(
                pub struct DoubleIntegrator;
            ),
        )
        .to_string()
    }

    #[test]
    fn controller_entry_points_are_prefixed() {
        let s = mpc(quote!(c_api = true));
        for f in ["size", "align", "init", "step", "reset"] {
            let want = format!("extern \"C\" fn double_integrator_mpc_{f}");
            assert!(s.contains(&want), "missing `{want}`");
        }
        assert!(s.contains("pub const DOUBLE_INTEGRATOR_MPC_OK"));
        let s = mpc(quote!(c_api = "di"));
        assert!(s.contains("extern \"C\" fn di_step"), "{s}");
        assert!(s.contains("pub const DI_HORIZON : usize = 2"), "{s}");
        let s = mpc(quote!(c_api = false));
        assert!(!s.contains("extern \"C\""), "{s}");
        assert!(!mpc(quote!()).contains("extern \"C\""));
    }

    #[test]
    fn bad_prefixes_are_spanned_errors() {
        let s = mpc(quote!(c_api = "1st"));
        assert!(s.contains("must be a C identifier"), "{s}");
        let s = mpc(quote!(c_api = 3));
        assert!(s.contains("expected `c_api = true`"), "{s}");
    }

    #[test]
    fn law_entry_points_take_the_parameters_in_field_order() {
        let s = control_affine(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -(g / l) * x1.sin()],
                g = [0.0, 1.0 / (m * l.powi(2))],
                output = [x1],
                poles = [-2.0, -3.0],
                c_api = true
            ),
            quote!(
                pub struct Pendulum {
                    pub m: f64,
                    pub l: f64,
                    pub g: f64,
                }
            ),
        )
        .to_string();
        assert!(s.contains("extern \"C\" fn pendulum_control (params : * const f64 , x : * const f64 , y_ref : * const f64 , u : * mut f64)"), "{s}");
        assert!(s.contains("extern \"C\" fn pendulum_linearizing_control"));
        assert!(
            s.contains("Pendulum { m : __mpc_p [0] , l : __mpc_p [1] , g : __mpc_p [2] }"),
            "{s}"
        );
        assert!(s.contains("pub const PENDULUM_NR : usize = 3"), "{s}");
    }
}
