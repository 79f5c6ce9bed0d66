//! `#[control_affine(...)]`: declaration → feedback-linearising controller.

use crate::emit::fallback;
use crate::emit::model::ModelEmit;
use crate::expand::linear_mpc::{LINEAR_MPC, is_attr, without_attr};
use crate::parse::ctxt::Ctxt;
use crate::parse::model::{self, ModelDecl};
use crate::{analyse, synth};
use proc_macro2::TokenStream;
use quote::ToTokens;
use syn::ItemStruct;

/// The macro: attribute tokens and item tokens in, generated items (or the errors and a stub of
/// the API) out. Never panics.
pub fn control_affine(attr: TokenStream, item: TokenStream) -> TokenStream {
    let parsed: ItemStruct = match syn::parse2(item.clone()) {
        Ok(s) => s,
        Err(_) => {
            return match syn::parse2::<syn::Item>(item.clone()) {
                Ok(other) => {
                    let mut out = syn::Error::new_spanned(
                        item_head(&other),
                        "`#[control_affine]` goes on a struct: `pub struct Pendulum { pub m: f64 }` \
                         (its fields are the model's parameters)",
                    )
                    .into_compile_error();
                    out.extend(item);
                    out
                }
                // Not an item at all (`struct S { pub self: f64 }`): the parse error alone, not
                // the broken tokens again.
                Err(e) => e.into_compile_error(),
            };
        }
    };
    match expand_model(attr.clone(), &parsed) {
        Ok(ts) => ts,
        Err(err) => {
            // A stacked `#[linear_mpc]` left on the item would expand on its own and report a
            // missing model after the error that matters: it is taken off, and its controller
            // type stubbed; so is a stacked `#[normal_form_mpc]`.
            let shape = model::shape(&attr);
            let (parsed_nl, nl_stub) = super::nonlinear_mpc::strip_for_fallback(&parsed);
            let (parsed_nf, nf_stub) =
                super::normal_form_mpc::strip_for_fallback(&parsed_nl, &shape);
            let item = without_attr(&parsed_nf, LINEAR_MPC);
            let mut out = fallback::control_affine(&item, &shape, err);
            if item.attrs.len() != parsed_nf.attrs.len() {
                out.extend(crate::emit::fallback::linear_mpc(&item));
            }
            out.extend(nf_stub);
            out.extend(nl_stub);
            out
        }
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
    // parse/model.rs takes the first `#[linear_mpc]` off the item; another one is an error here.
    if let Some(a) = decl.item.attrs.iter().find(|a| is_attr(a, LINEAR_MPC)) {
        return Err(syn::Error::new_spanned(
            a.path(),
            format!(
                "a second `#[linear_mpc]` under `#[control_affine]`: only one MPC is compiled from the model of `{}` \
                 (it would emit `{}Mpc` twice); keep one `#[mpc::linear_mpc(…)]` directly below `#[control_affine]`",
                decl.item.ident, decl.item.ident
            ),
        ));
    }
    let mut analysis = analyse::lie::analyse(&decl)?;
    let outer = synth::feedback::outer_gains(&decl, &analysis)?;
    let mut out = ModelEmit {
        decl: &decl,
        an: &analysis,
        outer: outer.as_ref(),
    }
    .emit();
    if let Some(attr) = &decl.stacked_mpc {
        out.extend(stacked_linear_mpc(&decl, &mut analysis, attr)?);
    }
    if let Some(attr) = &decl.stacked_nf_mpc {
        out.extend(super::normal_form_mpc::stacked(&decl, &mut analysis, attr)?);
    }
    if let Some(attr) = &decl.stacked_nmpc {
        out.extend(super::nonlinear_mpc::stacked(&decl, &mut analysis, attr)?);
    }
    Ok(out)
}

/// A `#[linear_mpc(sample_time = …, …)]` stacked under `#[control_affine]`: the model is
/// linearised exactly at its operating point (analyse/linearize.rs) and handed to the MPC
/// emitter (emit/mpc.rs, DESIGN.md): as numbers with the operating point when the model has no
/// parameters, as code of the parameters otherwise.
fn stacked_linear_mpc(
    decl: &ModelDecl,
    analysis: &mut analyse::lie::Analysis,
    attr: &syn::Attribute,
) -> syn::Result<TokenStream> {
    let (args, source) = stacked_source(decl, analysis, attr)?;
    Ok(crate::emit::mpc::expand_with_model(
        args, &decl.item, source,
    ))
}

/// The stacked attribute's arguments and the linearised model it controls (shared with
/// `mpc-codegen report`).
pub(crate) fn stacked_source(
    decl: &ModelDecl,
    analysis: &mut analyse::lie::Analysis,
    attr: &syn::Attribute,
) -> syn::Result<(TokenStream, crate::emit::mpc::ModelSource)> {
    use crate::emit::mpc::ModelSource;
    let x_op = analysis.x_op.clone();
    let u_op = decl
        .operating_input
        .as_ref()
        .map(|u| u.value.clone())
        .unwrap_or_else(|| vec![0.0; decl.nu()]);
    check_equilibrium(decl, analysis, attr, &x_op, &u_op)?;
    let lin = analyse::linearize::linearize(&mut analysis.model, &x_op, &u_op);
    let args = match &attr.meta {
        syn::Meta::List(l) => l.tokens.clone(),
        _ => TokenStream::new(),
    };
    let source = if decl.params.is_empty() {
        let (a_c, b_c) = lin.numeric(&analysis.model.graph, &[]).ok_or_else(|| {
            syn::Error::new_spanned(
                attr,
                "the linearised model could not be evaluated at the operating point",
            )
        })?;
        let name = |v: &[syn::Ident]| {
            v.iter()
                .map(|i| syn::ext::IdentExt::unraw(i).to_string())
                .collect()
        };
        ModelSource::ContinuousAt {
            a_c,
            b_c,
            ts: None,
            x_op,
            u_op,
            names: (name(&decl.states), name(&decl.inputs)),
        }
    } else {
        let (a_c, b_c) = lin.tokens(&analysis.model.graph, &|name: &str| {
            let id = quote::format_ident!("{}", name);
            quote::quote!(T::lit(__mpc_model.#id))
        });
        ModelSource::Linearized {
            a_c,
            b_c,
            ts: None,
            params: decl.params.clone(),
            x_op,
            u_op,
        }
    };
    Ok((args, source))
}

/// A few significant digits, for values quoted in a message.
fn short(v: &[f64]) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|x| {
            let t = format!("{:.6}", x);
            let t = t.trim_end_matches('0').trim_end_matches('.');
            if t == "-0" {
                "0".to_string()
            } else {
                t.to_string()
            }
        })
        .collect();
    format!("[{}]", items.join(", "))
}

/// The values to paste into the declaration (shortest round-trip form).
fn exact(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Whether the drift is rounding-sized against the terms it sums, at three sets of parameter
/// values (when it depends on them).
fn drift_negligible(
    gr: &crate::expr::Graph,
    d: &analyse::linearize::Drift,
    u_op: &[f64],
    params: &[syn::Ident],
) -> bool {
    let names: Vec<String> = params.iter().map(|p| p.to_string()).collect();
    [0.7, 1.3, 2.9].iter().all(|base| {
        let env = |name: &str| {
            let i = names.iter().position(|p| p == name)?;
            Some(base * (1.0 + 0.37 * i as f64))
        };
        let ev = |es: &[crate::expr::ExprId]| gr.eval_many(es, &env).ok();
        let g: Vec<crate::expr::ExprId> = d.g.iter().flatten().copied().collect();
        let (Some(f), Some(r), Some(g)) = (ev(&d.f), ev(&d.residual), ev(&g)) else {
            return false;
        };
        let gu = g
            .iter()
            .enumerate()
            .map(|(k, v)| (v * u_op.get(k % u_op.len().max(1)).copied().unwrap_or(0.0)).abs())
            .fold(0.0, f64::max);
        let size = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        r.iter().all(|x| x.is_finite()) && size(&r) <= 1e-9 * size(&f).max(gu).max(1.0)
    })
}

/// A stacked MPC is compiled from the linearisation at (x*, u*), which drops the drift
/// f(x*) + g(x*)u*: refused unless it vanishes, with the input that holds x* (least squares on
/// g(x*)u* = −f(x*)) when there is one. Spanned on `operating_input`, else `operating_point`.
fn check_equilibrium(
    decl: &ModelDecl,
    analysis: &mut analyse::lie::Analysis,
    attr: &syn::Attribute,
    x_op: &[f64],
    u_op: &[f64],
) -> syn::Result<()> {
    let d = analyse::linearize::drift(&mut analysis.model, x_op, u_op);
    let gr = &mut analysis.model.graph;
    let given = if decl.operating_input.is_some() {
        "`operating_input`"
    } else {
        "`operating_input` not given, so 0"
    };
    let span: &dyn ToTokens = match (&decl.operating_input, &decl.operating_point) {
        (Some(u), _) => &u.expr,
        (None, Some(x)) => &x.expr,
        (None, None) => attr,
    };
    let head = format!(
        "the operating point x* = {} is not an equilibrium with u* = {} ({given}): f(x*) + g(x*)u* = ",
        short(x_op),
        short(u_op)
    );
    let tail = "the linearised model ẋ ≈ A_c(x − x*) + B_c(u − u*) the MPC is compiled from leaves this drift out, so \
                the controller would hold another state";
    let g_rows: Vec<crate::expr::ExprId> = d.g.iter().flatten().copied().collect();
    let num =
        |gr: &crate::expr::Graph, es: &[crate::expr::ExprId]| gr.eval_many(es, &|_| None).ok();
    let (Some(f), Some(r), Some(g_num)) = (num(gr, &d.f), num(gr, &d.residual), num(gr, &g_rows))
    else {
        // The drift depends on the parameters: it must vanish for every value of them
        // (identically, or to rounding at a few parameter values: sin(π) is 1.2e-16).
        if d.residual.iter().all(|e| gr.is_zero(*e)) || drift_negligible(gr, &d, u_op, &decl.params)
        {
            return Ok(());
        }
        let r: Vec<String> = d.residual.iter().map(|e| gr.to_math(*e)).collect();
        return Err(syn::Error::new_spanned(
            span,
            format!(
                "{head}[{}], not zero for every value of the parameters; {tail}; choose an operating point that is \
                 an equilibrium for all of them",
                r.join(", ")
            ),
        ));
    };
    let gu: f64 = (0..x_op.len())
        .flat_map(|i| (0..u_op.len()).map(move |j| (i, j)))
        .map(|(i, j)| (g_num[i * u_op.len() + j] * u_op[j]).abs())
        .fold(0.0, f64::max);
    let size = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let tol = 1e-9 * size(&f).max(gu).max(1.0);
    if size(&r) <= tol {
        return Ok(());
    }
    let g = crate::parse::attr::Matrix {
        rows: x_op.len(),
        cols: u_op.len(),
        data: g_num,
    };
    let (u_hold, left) = analyse::linearize::holding_input(&f, &g);
    let fix = if size(&left) <= tol {
        format!(
            "the input that holds x* is u* = {}: write `operating_input = {}`",
            short(&u_hold),
            exact(&u_hold)
        )
    } else {
        format!(
            "no constant input holds x* (the least-squares u* = {} still leaves f + g u* = {}); choose an \
             operating point that is an equilibrium, f(x*) + g(x*)u* = 0",
            short(&u_hold),
            short(&left)
        )
    };
    Err(syn::Error::new_spanned(
        span,
        format!("{head}{}; {tail}; {fix}", short(&r)),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn expand(attr: TokenStream, item: TokenStream) -> String {
        let ts = control_affine(attr, item);
        let file: syn::File = syn::parse2(ts).expect("generated code parses");
        prettyplease::unparse(&file)
    }

    #[test]
    fn pendulum_expands_to_readable_code() {
        let code = expand(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -(g / l) * x1.sin()],
                g = [0.0, 1.0 / (m * l.powi(2))],
                output = [x1],
                operating_point = [0.0, 0.0],
                poles = [-2.0, -3.0]
            ),
            quote!(
                pub struct Pendulum {
                    pub m: f64,
                    pub l: f64,
                    pub g: f64,
                }
            ),
        );
        assert!(!code.contains("compile_error"), "{code}");
        assert!(
            code.contains("pub const RELATIVE_DEGREE: [usize; 1] = [2];"),
            "{code}"
        );
        assert!(
            code.contains("pub const GAINS: [[f64; 2]; 1] = [[6.0, 5.0]];"),
            "{code}"
        );
        assert!(code.contains("fn linearizing_control"), "{code}");
        for m in crate::emit::fallback::METHODS {
            assert!(code.contains(&format!("pub fn {m}<")), "missing {m}");
        }
        if std::env::var("MPC_PRINT").is_ok() {
            println!("{code}");
        }
    }

    #[test]
    fn integral_action_is_opt_in() {
        let pendulum = |extra: TokenStream, poles: TokenStream| {
            control_affine(
                quote!(
                    state = [x1, x2], input = [u], f = [x2, -(g / l) * x1.sin()],
                    g = [0.0, 1.0 / (m * l.powi(2))], output = [x1], poles = #poles #extra
                ),
                quote!(
                    pub struct Pendulum {
                        pub m: f64,
                        pub l: f64,
                        pub g: f64,
                    }
                ),
            )
            .to_string()
        };
        // `integral = false` is the declaration without the key, token for token.
        let plain = pendulum(quote!(), quote!([-2.0, -3.0]));
        assert_eq!(
            plain,
            pendulum(quote!(, integral = false), quote!([-2.0, -3.0]))
        );
        assert!(!plain.contains("Integral") && !plain.contains("INTEGRAL_GAINS"));
        let code = expand(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -(g / l) * x1.sin()],
                g = [0.0, 1.0 / (m * l.powi(2))],
                output = [x1],
                poles = [-2.0, -3.0, -4.0],
                integral = true
            ),
            quote!(
                pub struct Pendulum {
                    pub m: f64,
                    pub l: f64,
                    pub g: f64,
                }
            ),
        );
        assert!(!code.contains("compile_error"), "{code}");
        // (s + 2)(s + 3)(s + 4) = s³ + 9s² + 26s + 24.
        assert!(
            code.contains("pub const INTEGRAL_GAINS: [f64; 1] = [24.0];"),
            "{code}"
        );
        assert!(
            code.contains("pub const GAINS: [[f64; 2]; 1] = [[26.0, 9.0]];"),
            "{code}"
        );
        for item in [
            "pub struct PendulumIntegral<T = f64>",
            "pub fn control_integral<",
            "pub fn control_clamped",
        ] {
            assert!(code.contains(item), "missing {item}");
        }
    }
}
