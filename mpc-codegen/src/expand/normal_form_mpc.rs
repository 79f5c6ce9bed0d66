//! `#[normal_form_mpc(...)]`: an MPC whose prediction model is the exactly linear normal form
//! (2.171) of a `#[control_affine]` model. It is only meaningful stacked under
//! `#[control_affine]`, which finds it among the item's attributes and calls [`stacked`]; the
//! attribute on its own (or above `control_affine`) is an error saying so.

use crate::analyse::lie::Analysis;
use crate::parse::attr::Args;
use crate::parse::ctxt::Ctxt;
use crate::parse::model::ModelDecl;
use crate::{emit, parse, synth};
use proc_macro2::{Span, TokenStream};
use syn::spanned::Spanned;

/// The macro on its own: always an error (the model must come from `#[control_affine]` above
/// it), with the item passed through unchanged.
pub fn normal_form_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    let span = attr.span();
    let span = if attr.is_empty() {
        Span::call_site()
    } else {
        span
    };
    let err = syn::Error::new(
        span,
        "`#[normal_form_mpc]` needs the model of a `#[control_affine(...)]` written above it on the same \
         struct: `#[mpc::control_affine(state = …, f = …, g = …, output = …)]` then \
         `#[mpc::normal_form_mpc(sample_time = …, horizon = …, q = […], r = […], …)]`",
    );
    let mut out = err.into_compile_error();
    out.extend(item);
    out
}

/// The stacked attribute: parse its keys, synthesise the fixed tables from the analysis, emit
/// the tables and the controller.
pub fn stacked(
    decl: &ModelDecl,
    analysis: &mut Analysis,
    attr: &syn::Attribute,
) -> syn::Result<TokenStream> {
    let (args, span) = match &attr.meta {
        syn::Meta::List(l) => (l.tokens.clone(), l.delimiter.span().join()),
        other => (TokenStream::new(), other.span()),
    };
    let args = Args::parse(args)?;
    let cx = Ctxt::new();
    let nf = parse::normal_form_mpc::parse(&cx, &args, span);
    cx.check()?;
    let nf = nf.ok_or_else(|| {
        syn::Error::new(span, "this `normal_form_mpc` declaration could not be read")
    })?;
    let data = synth::normal_form_mpc::synthesize(&nf, analysis, decl.nu())?;
    Ok(emit::normal_form_mpc::emit(decl, analysis, &data))
}
