//! The macro entry points, `TokenStream → TokenStream`: parse, analyse, synthesise, emit; after
//! an error, the error and a stub of the API.

pub(crate) mod control_affine;
pub mod linear_mpc;
pub mod nonlinear_mpc;
pub mod normal_form_mpc;
#[cfg(feature = "cli")]
pub mod report;

pub use control_affine::{control_affine, expand_model};
pub use linear_mpc::linear_mpc;
pub use nonlinear_mpc::nonlinear_mpc;
pub use normal_form_mpc::normal_form_mpc;

#[cfg(feature = "cli")]
/// The attribute macros the `mpc-codegen` CLI knows: each expands exactly as its proc-macro does
/// (the same functions, returning the errors instead of emitting them).
pub const MACROS: &[crate::inspect::Macro] = &[
    crate::inspect::Macro {
        name: "control_affine",
        expand: cli_control_affine,
        report: report::control_affine,
    },
    crate::inspect::Macro {
        name: "linear_mpc",
        expand: cli_linear_mpc,
        report: report::linear_mpc,
    },
    // Stacked under `control_affine` it is found there; listed so that a lone one reports its error.
    crate::inspect::Macro {
        name: "normal_form_mpc",
        expand: cli_normal_form_mpc,
        report: cli_normal_form_mpc_report,
    },
    crate::inspect::Macro {
        name: "nonlinear_mpc",
        expand: cli_nonlinear_mpc,
        report: cli_nonlinear_mpc_report,
    },
];

#[cfg(feature = "cli")]
fn cli_nonlinear_mpc(
    attr: proc_macro2::TokenStream,
    _item: proc_macro2::TokenStream,
) -> syn::Result<proc_macro2::TokenStream> {
    Err(nonlinear_mpc::unstacked(&attr))
}

#[cfg(feature = "cli")]
fn cli_nonlinear_mpc_report(
    attr: proc_macro2::TokenStream,
    _item: proc_macro2::TokenStream,
) -> syn::Result<crate::emit::report::ItemReport> {
    Err(nonlinear_mpc::unstacked(&attr))
}

#[cfg(feature = "cli")]
fn cli_normal_form_mpc(
    attr: proc_macro2::TokenStream,
    _item: proc_macro2::TokenStream,
) -> syn::Result<proc_macro2::TokenStream> {
    Err(normal_form_mpc::unstacked(&attr))
}

#[cfg(feature = "cli")]
fn cli_normal_form_mpc_report(
    attr: proc_macro2::TokenStream,
    _item: proc_macro2::TokenStream,
) -> syn::Result<crate::emit::report::ItemReport> {
    Err(normal_form_mpc::unstacked(&attr))
}

#[cfg(feature = "cli")]
fn cli_control_affine(
    attr: proc_macro2::TokenStream,
    item: proc_macro2::TokenStream,
) -> syn::Result<proc_macro2::TokenStream> {
    let item: syn::ItemStruct = syn::parse2(item)?;
    expand_model(attr, &item)
}

#[cfg(feature = "cli")]
fn cli_linear_mpc(
    attr: proc_macro2::TokenStream,
    item: proc_macro2::TokenStream,
) -> syn::Result<proc_macro2::TokenStream> {
    let item: syn::ItemStruct = syn::parse2(item)?;
    linear_mpc::expand_struct(attr, &item)
}
