//! The `c_api = true | "prefix"` key shared by `#[linear_mpc]` and `#[control_affine]`: emit
//! `extern "C"` entry points whose symbols start with the prefix (emit/capi.rs).

use super::attr::{self, Args};
use super::ctxt::Ctxt;
use super::symbol;
use proc_macro2::Span;
use syn::{Expr, Lit};

/// A requested C API.
#[derive(Clone, Debug)]
pub struct CApi {
    /// Prefix of every C symbol (`prefix_step`, `PREFIX_OK`): a C identifier; `None` for
    /// `c_api = true` (the emitter's default, from the type's name: [`CApi::prefix_or`]).
    pub prefix: Option<String>,
    /// Span of the key's value, for errors about the request.
    pub span: Span,
}

impl CApi {
    /// The prefix given, or `snake_case(type_name)` for `c_api = true`.
    pub fn prefix_or(&self, type_name: &str) -> String {
        self.prefix.clone().unwrap_or_else(|| snake_case(type_name))
    }
}

/// `DoubleIntegratorMpc` → `double_integrator_mpc`.
pub fn snake_case(name: &str) -> String {
    let mut out = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if c.is_ascii_uppercase() {
            let prev_lower =
                i > 0 && (chars[i - 1].is_ascii_lowercase() || chars[i - 1].is_ascii_digit());
            let next_lower = chars.get(i + 1).is_some_and(|n| n.is_ascii_lowercase());
            let prev_upper = i > 0 && chars[i - 1].is_ascii_uppercase();
            if i > 0 && (prev_lower || (prev_upper && next_lower)) && !out.ends_with('_') {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// Whether `s` is usable as the prefix of C identifiers: ASCII letters, digits and `_`, not
/// starting with a digit, and not `_` + uppercase or `__` (reserved in C).
fn is_c_prefix(s: &str) -> bool {
    let b = s.as_bytes();
    let reserved = b.first() == Some(&b'_')
        && b.get(1)
            .is_some_and(|c| *c == b'_' || c.is_ascii_uppercase());
    !b.is_empty()
        && b.iter().all(|c| c.is_ascii_alphanumeric() || *c == b'_')
        && !b[0].is_ascii_digit()
        && !reserved
}

/// `Some(None)`: `true` (default prefix); `Some(Some(p))`: a string; `None`: `false`.
fn prefix_of(e: &Expr, default: &str) -> syn::Result<Option<Option<String>>> {
    if let Expr::Lit(l) = attr::unparen(e)
        && let Lit::Str(s) = &l.lit
    {
        let v = s.value();
        if is_c_prefix(&v) {
            return Ok(Some(Some(v)));
        }
        return Err(syn::Error::new_spanned(
            e,
            format!(
                "`c_api = \"{v}\"`: the prefix of the C symbols must be a C identifier (ASCII letters, digits and `_`, not starting with a digit, `__` or `_` + uppercase), e.g. `c_api = \"plant\"`"
            ),
        ));
    }
    match attr::bool_lit(e, "`c_api`") {
        Ok(true) => Ok(Some(None)),
        Ok(false) => Ok(None),
        Err(_) => Err(syn::Error::new_spanned(
            e,
            format!(
                "expected `c_api = true` (C symbols prefixed by the {default}), `c_api = false` or `c_api = \"prefix\"`"
            ),
        )),
    }
}

/// Reads `c_api` from `args`; `default` says (in errors) what prefix `c_api = true` gives. Errors
/// go to `cx`.
pub fn parse(cx: &Ctxt, args: &Args, default: &str) -> Option<CApi> {
    let arg = args.get(symbol::C_API)?;
    let prefix = cx.ok(prefix_of(&arg.value, default))??;
    Some(CApi {
        prefix,
        span: syn::spanned::Spanned::span(&arg.value),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snake_case_of_struct_names() {
        assert_eq!(snake_case("DoubleIntegratorMpc"), "double_integrator_mpc");
        assert_eq!(snake_case("Pendulum"), "pendulum");
        assert_eq!(snake_case("PIDPlant"), "pid_plant");
        assert_eq!(snake_case("Arm2Dof"), "arm2_dof");
    }

    #[test]
    fn prefixes_are_c_identifiers() {
        for ok in ["plant", "di_1", "_x", "P"] {
            assert!(is_c_prefix(ok), "{ok}");
        }
        for bad in ["", "1a", "a-b", "__a", "_A", "é"] {
            assert!(!is_c_prefix(bad), "{bad}");
        }
    }
}
