//! `#[linear_mpc(...)]`: parse (stage 1), discretise and synthesise at compile time (stages 2–3),
//! emit the tables and the controller (stage 4).

use crate::emit::mpc as emit;
use crate::parse::attr::Args;
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc as parse;
use proc_macro2::{Span, TokenStream};
use quote::quote;

/// Expands `#[linear_mpc(attr)] item`. Never panics: every problem is a `compile_error!`
/// spanned on the user's tokens, followed by the item and a stub of the controller API.
pub fn linear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    let item: syn::ItemStruct = match syn::parse2(item.clone()) {
        Ok(s) => s,
        Err(_) => {
            let err = syn::Error::new(
                Span::call_site(),
                "`#[linear_mpc]` goes on a struct (e.g. `pub struct Plant;`)",
            )
            .to_compile_error();
            return quote!(#err #item);
        }
    };
    let cx = Ctxt::new();
    if !item.generics.params.is_empty() {
        cx.error_spanned_by(
            &item.generics,
            "`#[linear_mpc]` does not support generic structs: the controller is generic over its float type instead",
        );
    }
    // The attribute's own span is not available to an attribute macro; the struct name is the
    // closest user token for errors about missing arguments.
    let span = item.ident.span();
    let out = match Args::parse(attr) {
        // Numeric checks run even after argument errors, so all are reported in one build.
        Ok(args) => parse::parse(&args, &cx, span, false)
            .and_then(|decl| emit::emit_declared(&cx, &decl, &item)),
        Err(e) => {
            cx.syn_error(e);
            None
        }
    };
    emit::finish(cx, out, &item)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_the_double_integrator() {
        let out = linear_mpc(
            quote!(
                a = [[1.0, 0.1], [0.0, 1.0]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[0.1]],
                horizon = 3,
                u_min = [-1.0],
                u_max = [1.0]
            ),
            quote!(
                pub struct Di;
            ),
        );
        let s = out.to_string();
        assert!(!s.contains("compile_error"), "{s}");
        assert!(s.contains("pub const H"), "{s}");
        assert!(s.contains("struct DiMpc"));
        // Parses as Rust items.
        syn::parse2::<syn::File>(out).unwrap();
    }

    #[test]
    fn errors_are_spanned_and_collected() {
        let out = linear_mpc(
            quote!(
                a = [[1.0, 0.1]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[-0.1]],
                horizon = 3
            ),
            quote!(
                pub struct Di;
            ),
        );
        let s = out.to_string();
        assert!(s.contains("must be square"), "{s}");
        assert!(s.contains("struct DiMpc"), "stub emitted: {s}");
    }
}
