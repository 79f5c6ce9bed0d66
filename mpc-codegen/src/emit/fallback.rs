//! After an error: the error, the user's struct unchanged, and a stub of the API with the same
//! names and (as far as the declaration allows) the same types, so that user code calling the
//! generated items sees the one error that matters instead of a cascade of "no function named
//! `linearizing_control`". The stubs never run: the build fails on the error.

use crate::parse::model::Shape;
use proc_macro2::TokenStream;
use quote::quote;
use syn::ItemStruct;

/// Names of the methods of the generated API (kept in step with emit/model.rs by a test).
pub const METHODS: &[&str] = &[
    "f",
    "g",
    "h",
    "dynamics",
    "normal_form",
    "lie_f_r",
    "decoupling_matrix",
    "linearizing_control",
    "outer_loop",
    "control",
    "constant_reference",
];

/// The error, the struct, and a stub `impl` of the control-affine API.
pub fn control_affine(item: &ItemStruct, shape: &Shape, err: syn::Error) -> TokenStream {
    let error = err.into_compile_error();
    let name = &item.ident;
    let (impl_g, ty_g, where_c) = item.generics.split_for_impl();
    let nx = shape.nx.unwrap_or(1);
    let nu = shape.nu.unwrap_or(1);
    let ny = shape.ny.unwrap_or(nu);
    // Unknown after an error: assume full relative degree, the common case.
    let nz = nx;
    let nr = nx + 1;
    let stub = quote!(::core::unreachable!(
        "stub emitted after a compile error in #[control_affine]"
    ));
    let integral = integral_stub(item, shape, &stub);
    quote! {
        #error
        #item
        #[allow(unused_variables, dead_code, missing_docs, clippy::all)]
        impl #impl_g #name #ty_g #where_c {
            pub const NX: usize = #nx;
            pub const NU: usize = #nu;
            pub const NY: usize = #ny;
            pub const NZ: usize = #nz;
            pub const ZERO_DYNAMICS: usize = 0;
            pub const RELATIVE_DEGREE: [usize; #ny] = [0; #ny];
            pub const SINGULAR_TOLERANCE: f64 = 0.0;
            pub fn f<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::mpc::__private::nalgebra::SVector<T, #nx> { #stub }
            pub fn g<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::mpc::__private::nalgebra::SMatrix<T, #nx, #nu> { #stub }
            pub fn h<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::mpc::__private::nalgebra::SVector<T, #ny> { #stub }
            pub fn dynamics<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>,
                u: &::mpc::__private::nalgebra::SVector<T, #nu>) -> ::mpc::__private::nalgebra::SVector<T, #nx> { #stub }
            pub fn normal_form<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::mpc::__private::nalgebra::SVector<T, #nz> { #stub }
            pub fn lie_f_r<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::mpc::__private::nalgebra::SVector<T, #ny> { #stub }
            pub fn decoupling_matrix<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>)
                -> ::mpc::__private::nalgebra::SMatrix<T, #ny, #nu> { #stub }
            pub fn linearizing_control<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>,
                v: &::mpc::__private::nalgebra::SVector<T, #ny>)
                -> ::core::result::Result<::mpc::__private::nalgebra::SVector<T, #nu>, ::mpc::__private::feedback::FeedbackError> { #stub }
            pub fn outer_loop<T: ::mpc::__private::Real>(&self, z: &::mpc::__private::nalgebra::SVector<T, #nz>,
                y_ref: &::mpc::__private::nalgebra::SMatrix<T, #ny, #nr>) -> ::mpc::__private::nalgebra::SVector<T, #ny> { #stub }
            pub fn control<T: ::mpc::__private::Real>(&self, x: &::mpc::__private::nalgebra::SVector<T, #nx>,
                y_ref: &::mpc::__private::nalgebra::SMatrix<T, #ny, #nr>)
                -> ::core::result::Result<::mpc::__private::nalgebra::SVector<T, #nu>, ::mpc::__private::feedback::FeedbackError> { #stub }
            pub fn constant_reference<T: ::mpc::__private::Real>(y: &::mpc::__private::nalgebra::SVector<T, #ny>)
                -> ::mpc::__private::nalgebra::SMatrix<T, #ny, #nr> { #stub }
        }
        #integral
    }
}

/// With `integral = true`: `INTEGRAL_GAINS`, `outer_loop_integral`, `control_integral` and the
/// `<Struct>Integral` type, as stubs.
fn integral_stub(item: &ItemStruct, shape: &Shape, stub: &TokenStream) -> TokenStream {
    if !shape.integral {
        return TokenStream::new();
    }
    let (name, vis) = (&item.ident, &item.vis);
    let (impl_g, ty_g, where_c) = item.generics.split_for_impl();
    let ny = shape.ny.unwrap_or(shape.nu.unwrap_or(1));
    let nu = shape.nu.unwrap_or(1);
    let nx = shape.nx.unwrap_or(1);
    let nr = nx + 1;
    let tname = quote::format_ident!("{}Integral", name, span = name.span());
    let fe = quote!(::mpc::__private::feedback::FeedbackError);
    let na = quote!(::mpc::__private::nalgebra);
    let ys = quote!(#na::SVector<T, #ny>);
    let us = quote!(#na::SVector<T, #nu>);
    let xs = quote!(#na::SVector<T, #nx>);
    let zs = quote!(#na::SVector<T, #nx>);
    let rs = quote!(#na::SMatrix<T, #ny, #nr>);
    quote! {
        #[allow(unused_variables, dead_code, missing_docs, clippy::all)]
        impl #impl_g #name #ty_g #where_c {
            pub const INTEGRAL_GAINS: [f64; #ny] = [0.0; #ny];
            pub fn outer_loop_integral<T: ::mpc::__private::Real>(&self, z: &#zs, y_ref: &#rs, xi: &#ys) -> #ys { #stub }
            pub fn control_integral<T: ::mpc::__private::Real>(&self, x: &#xs, y_ref: &#rs, xi: &#ys)
                -> ::core::result::Result<(#us, #ys), #fe> { #stub }
        }
        #[doc(hidden)]
        #vis struct #tname<T = f64>(::core::marker::PhantomData<T>);
        #[allow(unused_variables, dead_code, missing_docs, clippy::all)]
        impl<T: ::mpc::__private::Real> #tname<T> {
            pub fn new() -> Self { #stub }
            pub fn reset(&mut self) { #stub }
            pub fn integral(&self) -> #ys { #stub }
            pub fn set_integral(&mut self, xi: &#ys) -> ::core::result::Result<(), #fe> { #stub }
            pub fn control<M>(&mut self, model: M, x: &#xs, y_ref: &#rs, dt: T) -> ::core::result::Result<#us, #fe> { #stub }
            pub fn control_conditional<M>(&mut self, model: M, x: &#xs, y_ref: &#rs, dt: T, integrate: bool)
                -> ::core::result::Result<#us, #fe> { #stub }
            pub fn control_clamped<M>(&mut self, model: M, x: &#xs, y_ref: &#rs, dt: T, u_min: &#us, u_max: &#us)
                -> ::core::result::Result<#us, #fe> { #stub }
        }
    }
}

/// After an error: the controller type with its methods, so user code sees one error, not a
/// cascade of "no method" errors. It never builds into a program (the error stops the build).
pub fn linear_mpc(item: &ItemStruct) -> TokenStream {
    let ctrl = crate::emit::mpc::controller_ident(item);
    let vis = &item.vis;
    quote! {
        #[doc(hidden)]
        #vis struct #ctrl<T = f64>(::core::marker::PhantomData<T>);
        #[allow(dead_code, unused_variables, clippy::all)]
        impl<T: ::mpc::__private::Real> #ctrl<T> {
            /// Stub after a declaration error.
            pub fn new() -> Self { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn step<X>(&mut self, x: X) -> ::core::result::Result<::mpc::__private::controller::Step<T, 64>, ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_reference<X, U>(&mut self, x: X, u: U) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_output_reference<Y>(&mut self, y: Y) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn u_seq(&self) -> [T; 4096] { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_input_bounds<L, H>(&mut self, lo: L, hi: H) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_state_bounds<L, H>(&mut self, lo: L, hi: H) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_output_bounds<L, H>(&mut self, lo: L, hi: H) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_rate_bounds<L, H>(&mut self, lo: L, hi: H) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn reset(&mut self) { ::core::unreachable!() }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stub_has_every_method_and_the_error() {
        let item: ItemStruct = syn::parse_quote!(
            pub struct P {
                m: f64,
            }
        );
        let shape = Shape {
            nx: Some(2),
            nu: Some(1),
            ny: Some(1),
            integral: true,
        };
        let ts = control_affine(
            &item,
            &shape,
            syn::Error::new(proc_macro2::Span::call_site(), "boom"),
        );
        let file: syn::File = syn::parse2(ts).expect("stub parses as items");
        let text = quote!(#file).to_string();
        assert!(text.contains("compile_error"));
        for m in METHODS {
            assert!(text.contains(&format!("fn {m} <")), "{m}");
        }
        for m in [
            "control_integral <",
            "outer_loop_integral <",
            "control_clamped <",
        ] {
            assert!(text.contains(&format!("fn {m}")), "{m}");
        }
        assert!(text.contains("struct PIntegral"));
    }
}
