//! `#[control_affine(...)]`: declaration → feedback-linearising controller.

use crate::emit::fallback;
use crate::parse::ctxt::Ctxt;
use crate::parse::model::{self, ModelDecl};
use proc_macro2::TokenStream;
use quote::ToTokens;
use syn::ItemStruct;

/// The macro: attribute tokens and item tokens in, generated items (or the errors and a stub of
/// the API) out. Never panics.
pub fn control_affine(attr: TokenStream, item: TokenStream) -> TokenStream {
    let parsed: ItemStruct = match syn::parse2(item.clone()) {
        Ok(s) => s,
        Err(_) => {
            let err = match syn::parse2::<syn::Item>(item.clone()) {
                Ok(other) => syn::Error::new_spanned(
                    item_head(&other),
                    "`#[control_affine]` goes on a struct: `pub struct Pendulum { pub m: f64 }` \
                     (its fields are the model's parameters)",
                ),
                Err(e) => e,
            };
            let mut out = err.into_compile_error();
            out.extend(item);
            return out;
        }
    };
    match expand_model(attr.clone(), &parsed) {
        Ok(ts) => ts,
        Err(err) => fallback::control_affine(&parsed, &model::shape(&attr), err),
    }
}

/// The tokens naming an item (`enum Foo`, `fn foo`), for an error span.
fn item_head(item: &syn::Item) -> TokenStream {
    match item {
        syn::Item::Enum(e) => {
            let (k, i) = (&e.enum_token, &e.ident);
            quote::quote!(#k #i)
        }
        syn::Item::Fn(f) => f.sig.to_token_stream(),
        syn::Item::Union(u) => {
            let (k, i) = (&u.union_token, &u.ident);
            quote::quote!(#k #i)
        }
        other => other.to_token_stream(),
    }
}

/// Parse, analyse, synthesise and emit; every error of the declaration in one `syn::Error`.
pub fn expand_model(attr: TokenStream, item: &ItemStruct) -> syn::Result<TokenStream> {
    let cx = Ctxt::new();
    let decl = model::parse(&cx, attr, item);
    cx.check()?;
    let decl: ModelDecl = decl.ok_or_else(|| {
        syn::Error::new_spanned(
            &item.ident,
            "this `control_affine` declaration could not be read",
        )
    })?;
    Err(syn::Error::new(
        decl.span,
        "the feedback-linearization compiler is not built yet (waiting for the symbolic engine)",
    ))
}
