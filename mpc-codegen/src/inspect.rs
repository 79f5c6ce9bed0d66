//! What the `mpc-codegen` CLI does, as a library: find the annotated items of a source file,
//! expand them exactly as the macros do, pretty-print the result, and build their reports.

use crate::emit::report::{self, Format, ItemReport};
use proc_macro2::TokenStream;
use quote::ToTokens;
use std::fmt;

/// One of the compiler's attribute macros, as the CLI sees it.
#[derive(Clone, Copy)]
pub struct Macro {
    /// The attribute's name (`control_affine`, `linear_mpc`).
    pub name: &'static str,
    /// Expansion: attribute arguments and the item (without this attribute) → emitted code.
    pub expand: fn(TokenStream, TokenStream) -> syn::Result<TokenStream>,
    /// The derivation report of the item.
    pub report: fn(TokenStream, TokenStream) -> syn::Result<ItemReport>,
}

/// An error located in the inspected file.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What the compiler says.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: error: {}", self.line, self.column, self.message)
    }
}

fn diagnostics(err: syn::Error) -> Vec<Diagnostic> {
    err.into_iter()
        .map(|e| {
            let start = e.span().start();
            Diagnostic {
                line: start.line,
                column: start.column + 1,
                message: e.to_string(),
            }
        })
        .collect()
}

/// An annotated struct found in a file.
pub struct Found<'m> {
    /// The macro that handles it.
    pub mac: &'m Macro,
    /// The attribute's arguments.
    pub args: TokenStream,
    /// The item without that attribute (other attributes stay: a stacked `linear_mpc` is the
    /// outer macro's business, exactly as in a build).
    pub item: TokenStream,
    /// The struct's name.
    pub name: String,
}

/// Finds every struct carrying one of `macros` (also inside inline modules), in file order.
pub fn find<'m>(file: &syn::File, macros: &'m [Macro]) -> Vec<Found<'m>> {
    let mut out = Vec::new();
    collect(&file.items, macros, &mut out);
    out
}

fn collect<'m>(items: &[syn::Item], macros: &'m [Macro], out: &mut Vec<Found<'m>>) {
    for item in items {
        match item {
            syn::Item::Struct(s) => {
                let hit = s.attrs.iter().enumerate().find_map(|(i, a)| {
                    let last = a.path().segments.last()?.ident.to_string();
                    macros.iter().find(|m| m.name == last).map(|m| (i, m))
                });
                if let Some((i, mac)) = hit {
                    let args = match &s.attrs[i].meta {
                        syn::Meta::List(l) => l.tokens.clone(),
                        _ => TokenStream::new(),
                    };
                    let mut rest = s.clone();
                    rest.attrs.remove(i);
                    out.push(Found {
                        mac,
                        args,
                        item: rest.into_token_stream(),
                        name: s.ident.to_string(),
                    });
                }
            }
            syn::Item::Mod(m) => {
                if let Some((_, inner)) = &m.content {
                    collect(inner, macros, out);
                }
            }
            _ => {}
        }
    }
}

/// The `compile_error!("…")` invocations in emitted tokens, located at their span.
pub fn emitted_errors(tokens: &TokenStream) -> Vec<Diagnostic> {
    use proc_macro2::TokenTree;
    let mut out = Vec::new();
    let toks: Vec<TokenTree> = tokens.clone().into_iter().collect();
    for (i, t) in toks.iter().enumerate() {
        match t {
            TokenTree::Ident(id) if id == "compile_error" => {
                let bang =
                    matches!(toks.get(i + 1), Some(TokenTree::Punct(p)) if p.as_char() == '!');
                if let (true, Some(TokenTree::Group(g))) = (bang, toks.get(i + 2))
                    && let Ok(msg) = syn::parse2::<syn::LitStr>(g.stream())
                {
                    let start = id.span().start();
                    out.push(Diagnostic {
                        line: start.line,
                        column: start.column + 1,
                        message: msg.value(),
                    });
                }
            }
            TokenTree::Group(g) => out.extend(emitted_errors(&g.stream())),
            _ => {}
        }
    }
    out
}

fn parse_source(src: &str) -> Result<syn::File, Vec<Diagnostic>> {
    syn::parse_file(src).map_err(diagnostics)
}

/// The annotated items of `file`, or only the one named `only`.
fn select<'m>(
    file: &syn::File,
    macros: &'m [Macro],
    only: Option<&str>,
) -> Result<Vec<Found<'m>>, Vec<Diagnostic>> {
    let all = find(file, macros);
    let Some(name) = only else { return Ok(all) };
    let names: Vec<String> = all.iter().map(|f| f.name.clone()).collect();
    let picked: Vec<Found<'m>> = all.into_iter().filter(|f| f.name == name).collect();
    if picked.is_empty() {
        return Err(vec![Diagnostic {
            line: 1,
            column: 1,
            message: format!(
                "no annotated struct named `{name}` in this file; annotated are: {}",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ),
        }]);
    }
    Ok(picked)
}

/// `mpc-codegen expand --full`: the code the macros emit for every annotated item (or only
/// the one named `only`), pretty-printed, every table in full.
pub fn expand_source(
    src: &str,
    macros: &[Macro],
    only: Option<&str>,
) -> Result<String, Vec<Diagnostic>> {
    expand_source_with(src, macros, only, None)
}

/// Tables of more literals than this are elided by `mpc-codegen expand` (without `--full`).
pub const ELIDE_ABOVE: usize = 16;

/// [`expand_source`], with every array literal of more than `elide` numbers (nested arrays
/// counted through) printed as `[/* N numbers (--full prints them) */]`.
pub fn expand_source_with(
    src: &str,
    macros: &[Macro],
    only: Option<&str>,
    elide: Option<usize>,
) -> Result<String, Vec<Diagnostic>> {
    let file = parse_source(src)?;
    let mut out = String::new();
    let mut errors = Vec::new();
    for found in select(&file, macros, only)? {
        match (found.mac.expand)(found.args, found.item) {
            // A part of the output may itself be an error (a stacked attribute's): report it as
            // the compiler would.
            Ok(tokens) if !emitted_errors(&tokens).is_empty() => {
                errors.extend(emitted_errors(&tokens))
            }
            Ok(tokens) => match syn::parse2::<syn::File>(match elide {
                Some(min) => elide_tables(tokens, min),
                None => tokens,
            }) {
                Ok(f) => {
                    out += &format!(
                        "// ---- #[{}] {} ----\n{}\n",
                        found.mac.name,
                        found.name,
                        unmark(&prettyplease::unparse(&f))
                    );
                }
                Err(e) => errors.push(Diagnostic {
                    line: 0,
                    column: 0,
                    message: format!("mpc-codegen bug: emitted code does not parse: {e}"),
                }),
            },
            Err(e) => errors.extend(diagnostics(e)),
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

/// The marker an elided table is printed as before [`unmark`] turns it into a comment.
const ELIDED: &str = "__mpc_elided_";

/// Replaces every bracket group of literals (and `-`, `,`, nested such groups) holding more
/// than `min` literals by the identifier `__mpc_elided_N` (N the count), recursively.
fn elide_tables(tokens: TokenStream, min: usize) -> TokenStream {
    use proc_macro2::{Delimiter, Group, Ident, Span, TokenTree};
    tokens
        .into_iter()
        .map(|tt| match tt {
            TokenTree::Group(g) => {
                if g.delimiter() == Delimiter::Bracket
                    && let Some(n) = literal_count(&g.stream())
                    && n > min
                {
                    return TokenTree::Ident(Ident::new(
                        &format!("{ELIDED}{n}"),
                        Span::call_site(),
                    ));
                }
                let mut out = Group::new(g.delimiter(), elide_tables(g.stream(), min));
                out.set_span(g.span());
                TokenTree::Group(out)
            }
            other => other,
        })
        .collect()
}

/// The number of literals of an array made of literals only (`None` otherwise).
fn literal_count(tokens: &TokenStream) -> Option<usize> {
    use proc_macro2::{Delimiter, TokenTree};
    let mut n = 0;
    for tt in tokens.clone() {
        match tt {
            TokenTree::Literal(_) => n += 1,
            TokenTree::Punct(p) if p.as_char() == ',' || p.as_char() == '-' => {}
            TokenTree::Group(g) if g.delimiter() == Delimiter::Bracket => {
                n += literal_count(&g.stream())?
            }
            _ => return None,
        }
    }
    (n > 0).then_some(n)
}

/// The printed markers of [`elide_tables`] as comments.
fn unmark(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find(ELIDED) {
        out.push_str(&rest[..at]);
        let tail = &rest[at + ELIDED.len()..];
        let digits = tail.chars().take_while(|c| c.is_ascii_digit()).count();
        out.push_str(&format!(
            "[/* {} numbers (--full prints them) */]",
            &tail[..digits]
        ));
        rest = &tail[digits..];
    }
    out.push_str(rest);
    out
}

/// `mpc-codegen report`: the derivation of every annotated item (or only the one named
/// `only`) in `format`.
pub fn report_source(
    src: &str,
    macros: &[Macro],
    format: Format,
    only: Option<&str>,
) -> Result<String, Vec<Diagnostic>> {
    let file = parse_source(src)?;
    let mut items = Vec::new();
    let mut errors = Vec::new();
    for found in select(&file, macros, only)? {
        match (found.mac.report)(found.args, found.item) {
            Ok(r) => items.push(r),
            Err(e) => errors.extend(diagnostics(e)),
        }
    }
    if errors.is_empty() {
        Ok(report::render(&items, format))
    } else {
        Err(errors)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn echo(args: TokenStream, item: TokenStream) -> syn::Result<TokenStream> {
        if args.is_empty() {
            return Err(syn::Error::new(proc_macro2::Span::call_site(), "no args"));
        }
        let s: syn::ItemStruct = syn::parse2(item)?;
        let name = &s.ident;
        Ok(quote!(#s impl #name { pub const ARGS: &str = stringify!(#args); }))
    }

    fn rep(_args: TokenStream, item: TokenStream) -> syn::Result<ItemReport> {
        let s: syn::ItemStruct = syn::parse2(item)?;
        match s.fields.iter().next() {
            Some(f) => Err(syn::Error::new_spanned(f, "fields are not allowed here")),
            None => Ok(ItemReport {
                name: s.ident.to_string(),
                ..Default::default()
            }),
        }
    }

    const MACROS: &[Macro] = &[Macro {
        name: "demo",
        expand: echo,
        report: rep,
    }];

    #[test]
    fn expands_annotated_items_in_modules_too() {
        let src =
            "#[mpc::demo(a = 1)] pub struct A;\nmod m { #[demo(b = 2)] struct B; }\nstruct C;";
        let out = expand_source(src, MACROS, None).unwrap();
        assert!(out.contains("// ---- #[demo] A ----"), "{out}");
        assert!(
            out.contains("pub const ARGS: &str = stringify!(a = 1);"),
            "{out}"
        );
        assert!(out.contains("// ---- #[demo] B ----"), "{out}");
        assert!(!out.contains(" C "), "{out}");
    }

    #[test]
    fn errors_carry_line_and_column() {
        let src = "\n#[demo(a = 1)]\nstruct A {\n    x: f64,\n}\n";
        let errs = report_source(src, MACROS, Format::Json, None).unwrap_err();
        assert_eq!(errs.len(), 1);
        assert_eq!((errs[0].line, errs[0].column), (4, 5), "{errs:?}");
        assert_eq!(
            errs[0].to_string(),
            "4:5: error: fields are not allowed here"
        );
        let errs = expand_source("struct {", MACROS, None).unwrap_err();
        assert_eq!(errs[0].line, 1);
    }

    #[test]
    fn report_json_lists_items() {
        let src = "#[demo(a = 1)] struct A; #[demo(a = 2)] struct B;";
        let out = report_source(src, MACROS, Format::Json, None).unwrap();
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["items"][0]["name"], "A");
        assert_eq!(v["items"][1]["name"], "B");
        let out = report_source(src, MACROS, Format::Json, Some("B")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["items"].as_array().unwrap().len(), 1);
        assert_eq!(v["items"][0]["name"], "B");
        let errs = report_source(src, MACROS, Format::Json, Some("C")).unwrap_err();
        assert!(errs[0].message.contains("annotated are: A, B"), "{errs:?}");
    }
}
