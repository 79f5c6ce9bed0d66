//! The optional `#[cfg(test)]` module of `self_check = true`: the emitted tables checked
//! against the model they came from.

use super::usz;
use crate::synth::mpc::MpcSynth;
use mpc_runtime::condense::Indexing;
use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote, quote_spanned};

/// The optional `#[cfg(test)]` module: the condensed prediction Āx0 + B̄U (2.131) equals a
/// step-by-step simulation of (2.112), and K x0 is a stationary point of the QP cost.
pub fn self_check(name: &Ident, s: &MpcSynth) -> TokenStream {
    // `r#` dropped, case kept (`Plant`/`PLANT`); not the model's `__mpc_self_check_` prefix.
    let modname = format_ident!("__mpc_mpc_self_check_{}", name);
    let seed = s.indexing == Some(Indexing::Seed);
    let first = if seed { quote!(0) } else { quote!(1) };
    let (n, m, nh, nz) = (usz(s.n), usz(s.m), usz(s.horizon), usz(s.nz));
    let sp = name.span();
    let plain = !s.prestabilized && s.layout.iter().all(|l| l.is_none()) && s.ns == 0;
    let stationary = plain.then(|| {
        quote! {
            #[test]
            fn unconstrained_optimum_is_stationary() {
                // H (K x0) + F_x x0 = 0 (2.135)–(2.136).
                let x0: [f64; #n] = ::core::array::from_fn(|i| __mpc_rand(i as u64 + 77));
                let nz = #nz;
                for i in 0..nz {
                    let mut g = 0.0;
                    for j in 0..nz {
                        let mut kj = 0.0;
                        for l in 0..#n { kj += #name::K[j * #n + l] * x0[l]; }
                        g += #name::H[i * nz + j] * kj;
                    }
                    for l in 0..#n { g += #name::F_X[i * #n + l] * x0[l]; }
                    let scale = 1.0 + #name::H[i * nz + i].abs();
                    assert!(g.abs() <= 1e-8 * scale, "gradient entry {} is {}", i, g);
                }
            }
        }
    });
    quote_spanned! {sp=>
        #[cfg(test)]
        #[allow(non_snake_case, unused_imports, dead_code, clippy::needless_range_loop)]
        mod #modname {
            use super::*;

            fn __mpc_rand(seed: u64) -> f64 {
                let mut z = seed.wrapping_add(0x9E3779B97F4A7C15);
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
                z ^= z >> 31;
                (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            }

            #[test]
            fn prediction_matches_simulation() {
                // X = Ā x(0) + B̄ U (2.131) against x(k+1) = A x(k) + B u(k) (2.112).
                let (n, m, nh) = (#n, #m, #nh);
                let x0: [f64; #n] = ::core::array::from_fn(|i| __mpc_rand(i as u64));
                let u: [f64; #nh * #m] = ::core::array::from_fn(|i| __mpc_rand(1000 + i as u64));
                let mut x = x0;
                let mut k = 0usize;
                let first: usize = #first;
                while k <= nh {
                    if k >= first && k < first + nh {
                        let row = k - first;
                        for i in 0..n {
                            let mut p = 0.0;
                            for j in 0..n { p += #name::A_BAR[(row * n + i) * n + j] * x0[j]; }
                            for j in 0..nh * m { p += #name::B_BAR[(row * n + i) * nh * m + j] * u[j]; }
                            let tol = 1e-9 * (1.0 + x[i].abs());
                            assert!((p - x[i]).abs() <= tol, "x({})[{}]: condensed {} vs simulated {}", k, i, p, x[i]);
                        }
                    }
                    if k == nh { break; }
                    let mut next = [0.0f64; #n];
                    for i in 0..n {
                        for j in 0..n { next[i] += #name::A[i * n + j] * x[j]; }
                        for j in 0..m { next[i] += #name::B[i * m + j] * u[k * m + j]; }
                    }
                    x = next;
                    k += 1;
                }
            }

            #stationary
        }
    }
}
