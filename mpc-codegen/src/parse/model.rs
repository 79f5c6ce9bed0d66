//! `#[control_affine(...)]` → [`ModelDecl`]: the declaration of a control-affine system
//! ẋ = f(x) + g(x)u, y = h(x), or of a manipulator in mechanical form
//! M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (2.154).
//!
//! The AST keeps the user's `syn` nodes, so every later error (an unknown identifier in `f`, a
//! relative degree that is not defined for an output, a decoupling matrix singular at the
//! operating point) is spanned on the token that caused it. This stage checks what can be checked
//! without symbolic work: keys, shapes, dimensions between `state`, `f`, `g`, `output`,
//! `operating_point`, the struct's fields as parameters, and names used twice.

use super::attr::{self, Args};
use super::ctxt::Ctxt;
use super::symbol::{self, Symbol};
use proc_macro2::{Span, TokenStream};
use syn::spanned::Spanned as _;
use syn::{Attribute, Expr, Fields, Ident, ItemStruct};

/// Every key `#[control_affine(...)]` accepts.
pub const KEYS: &[Symbol] = &[
    symbol::STATE,
    symbol::INPUT,
    symbol::F,
    symbol::G,
    symbol::OUTPUT,
    symbol::POSITION,
    symbol::VELOCITY,
    symbol::MASS,
    symbol::CORIOLIS,
    symbol::GRAVITY,
    symbol::OPERATING_POINT,
    symbol::OPERATING_INPUT,
    symbol::EXPECT_RELATIVE_DEGREE,
    symbol::POLES,
    symbol::GAINS,
    symbol::INTEGRAL,
    symbol::PARAMETERS,
    symbol::ALLOW_NON_MINIMUM_PHASE,
    symbol::SINGULAR_TOLERANCE,
    symbol::SELF_CHECK,
    symbol::DERIVATIVES,
    symbol::C_API,
];

/// Default tolerance of the singularity rule (`mpc_runtime::feedback::solve_decoupling`): det A(x)
/// relative to the magnitudes of its entries, at compile time and in the run-time law.
pub const DEFAULT_SINGULAR_TOLERANCE: f64 = 1e-9;

pub use super::Spanned;

/// How the emitted code evaluates the Lie derivatives z = Φ(x) and b(x) (`derivatives = …`).
/// The decoupling matrix A(x) is always emitted symbolically (within
/// `mpc_codegen::analyse::lie::MAX_EMITTED_OPS`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Derivatives {
    /// Symbolic expressions while they are small (at most
    /// `mpc_codegen::analyse::lie::TAYLOR_ABOVE` operations), Taylor mode above (default).
    #[default]
    Auto,
    /// Always the symbolic expressions (refused above `MAX_EMITTED_OPS`).
    Symbolic,
    /// Always Taylor mode: a program of O(size of f and h) operations run for each order
    /// (`mpc_runtime::taylor`), whose code does not grow with the relative degree.
    Taylor,
}

/// The keywords of `derivatives = …`.
pub const DERIVATIVES_KEYWORDS: [&str; 3] = ["auto", "symbolic", "taylor"];

/// How the dynamics are declared.
#[derive(Clone)]
pub enum Form {
    /// ẋ = f(x) + g(x)u.
    General {
        /// f(x), one expression per state.
        f: Vec<Expr>,
        /// The whole `f = [...]` value.
        f_expr: Box<Expr>,
        /// g(x) as an n × m matrix (row i: state i; column j: input j).
        g: Vec<Vec<Expr>>,
        /// The whole `g = ...` value.
        g_expr: Box<Expr>,
    },
    /// M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (2.154); the state is (q, q̇) (2.156).
    Mechanical {
        /// Joint positions q.
        position: Vec<Ident>,
        /// Joint velocities q̇ (named v in (2.156)).
        velocity: Vec<Ident>,
        /// M(q), nq × nq.
        mass: Vec<Vec<Expr>>,
        /// The whole `mass = ...` value.
        mass_expr: Box<Expr>,
        /// C(q, q̇), nq × nq.
        coriolis: Vec<Vec<Expr>>,
        /// g(q), nq.
        gravity: Vec<Expr>,
    },
}

/// A pole of the outer loop: a real number or a complex-conjugate pair re ± i·im.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pole {
    /// A real pole.
    Real(f64),
    /// The pair re ± i·im (counts as two poles).
    Pair {
        /// Real part.
        re: f64,
        /// Imaginary part (> 0).
        im: f64,
    },
}

impl Pole {
    /// How many poles this entry stands for.
    pub fn count(self) -> usize {
        match self {
            Pole::Real(_) => 1,
            Pole::Pair { .. } => 2,
        }
    }
    /// Real part.
    pub fn re(self) -> f64 {
        match self {
            Pole::Real(r) => r,
            Pole::Pair { re, .. } => re,
        }
    }
}

/// The outer loop v = y_ref^(r) − Σ k_i (z_i − y_ref^(i)) (2.145), (2.149), (2.160).
#[derive(Clone)]
pub enum OuterLoop {
    /// Not declared: only the linearising law is emitted.
    None,
    /// Desired closed-loop poles; one list for all outputs, or one list per output.
    Poles(Spanned<Vec<Vec<Pole>>>),
    /// Gains k_0 … k_(r−1) given directly; one list for all outputs, or one per output.
    Gains(Spanned<Vec<Vec<f64>>>),
}

/// The declaration `#[control_affine(...)] struct …`.
#[derive(Clone)]
pub struct ModelDecl {
    /// The struct, with a stacked `#[linear_mpc(...)]` removed.
    pub item: ItemStruct,
    /// Span of the attribute arguments (for missing keys).
    pub span: Span,
    /// Parameters: the struct's fields (all `f64`).
    pub params: Vec<Ident>,
    /// State variables (in the mechanical form: positions, then velocities (2.156)).
    pub states: Vec<Ident>,
    /// Inputs.
    pub inputs: Vec<Ident>,
    /// Dynamics.
    pub form: Form,
    /// Outputs y = h(x).
    pub outputs: Vec<Expr>,
    /// The whole `output = [...]` value, if written.
    pub output_expr: Option<Expr>,
    /// Operating point x*.
    pub operating_point: Option<Spanned<Vec<f64>>>,
    /// Input at the operating point u*.
    pub operating_input: Option<Spanned<Vec<f64>>>,
    /// Relative degree the user expects, per output.
    pub expect_relative_degree: Option<Spanned<Vec<usize>>>,
    /// Outer loop.
    pub outer: OuterLoop,
    /// `integral = true`: the outer loop has integral action (one more pole or gain per output,
    /// k_I on ξ_i = ∫(y_i − y_ref,i) dt), the value's tokens kept for errors; `None` without it.
    pub integral: Option<Expr>,
    /// Nominal parameter values for compile-time checks.
    pub nominal: Vec<(Ident, f64)>,
    /// Accept unstable zero dynamics.
    pub allow_non_minimum_phase: bool,
    /// Tolerance of the singularity rule: det A(x) relative to the magnitudes of its entries.
    pub singular_tolerance: f64,
    /// Emit the `#[cfg(test)]` self-check module.
    pub self_check: bool,
    /// How z = Φ(x) and b(x) are evaluated (`derivatives = …`).
    pub derivatives: Derivatives,
    /// A stacked `#[linear_mpc(...)]` found among the item's attributes (passed on to the MPC
    /// emitter with the model linearised at its operating point).
    pub stacked_mpc: Option<Attribute>,
    /// `extern "C"` entry points of the law requested (`c_api = …`).
    pub c_api: Option<super::capi::CApi>,
    /// A stacked `#[normal_form_mpc(...)]` (the MPC on the exact normal form, emitted by
    /// `emit/normal_form_mpc.rs`).
    pub stacked_nf_mpc: Option<Attribute>,
    /// A stacked `#[nonlinear_mpc(...)]` (emitted by `emit/nonlinear_mpc.rs`).
    pub stacked_nmpc: Option<Attribute>,
}

impl ModelDecl {
    /// Number of states n.
    pub fn nx(&self) -> usize {
        self.states.len()
    }
    /// Number of inputs m.
    pub fn nu(&self) -> usize {
        self.inputs.len()
    }
    /// Number of outputs p.
    pub fn ny(&self) -> usize {
        self.outputs.len()
    }
    /// Whether the declaration is in mechanical form (2.154).
    pub fn is_mechanical(&self) -> bool {
        matches!(self.form, Form::Mechanical { .. })
    }
}

/// Sizes read as far as the declaration allows, for the stub API after an error.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Shape {
    /// n, if known.
    pub nx: Option<usize>,
    /// m, if known.
    pub nu: Option<usize>,
    /// p, if known.
    pub ny: Option<usize>,
    /// `integral = true` was given (the `<Struct>Integral` type is part of the API).
    pub integral: bool,
}

/// Best-effort sizes from raw attribute tokens (never fails).
pub fn shape(attr: &TokenStream) -> Shape {
    let Ok(args) = Args::parse(attr.clone()) else {
        return Shape::default();
    };
    let len = |k: Symbol| {
        args.get(k)
            .and_then(|a| attr::array_elems(&a.value, "").ok().map(|v| v.len()))
    };
    let nq = len(symbol::POSITION);
    let nx = len(symbol::STATE).or(nq.map(|n| 2 * n));
    let nu = len(symbol::INPUT);
    let ny = len(symbol::OUTPUT).or(nq);
    let integral = args.get(symbol::INTEGRAL).is_some_and(
        |a| matches!(&a.value, syn::Expr::Lit(l) if matches!(&l.lit, syn::Lit::Bool(b) if b.value)),
    );
    Shape {
        nx,
        nu,
        ny,
        integral,
    }
}

/// The identifier list of `key` (none given: `None`); an empty list is an error.
fn ident_arg(cx: &Ctxt, args: &Args, key: Symbol, what: &str) -> Option<Vec<Ident>> {
    let arg = args.get(key)?;
    let list = cx.ok(attr::ident_list(&arg.value, what))?;
    if list.is_empty() {
        cx.error_spanned_by(&arg.value, format!("the list of {what} is empty"));
        return None;
    }
    Some(list)
}

/// Parses and validates a declaration. Every problem goes into `cx`; `None` when the
/// declaration is too broken to analyse.
pub fn parse(cx: &Ctxt, attr: TokenStream, item: &ItemStruct) -> Option<ModelDecl> {
    let span = if attr.is_empty() {
        item.ident.span()
    } else {
        attr.span()
    };
    let args = cx.ok(Args::parse(attr))?;
    args.check_keys(cx, "`control_affine`", KEYS);

    let mut item = item.clone();
    let stacked_nmpc = take_attr(&mut item, "nonlinear_mpc");
    let (params, stacked_mpc, stacked_nf_mpc) = struct_params(cx, &mut item);
    if let (Some(_), Some(why)) = (&stacked_mpc, reserved_controller_name(&item.ident)) {
        cx.error_spanned_by(&item.ident, why);
    }

    let ids = |key: Symbol, what: &str| ident_arg(cx, &args, key, what);

    // Form: general (state, f, g) or mechanical (position, velocity, mass, coriolis, gravity).
    let mech_keys = [
        symbol::POSITION,
        symbol::VELOCITY,
        symbol::MASS,
        symbol::CORIOLIS,
        symbol::GRAVITY,
    ];
    let general_keys = [symbol::STATE, symbol::F, symbol::G];
    let mechanical = mech_keys.iter().any(|k| args.get(*k).is_some());
    if mechanical {
        for k in general_keys {
            if let Some(a) = args.get(k) {
                cx.error_spanned_by(
                    &a.key,
                    format!(
                        "`{k}` cannot be combined with the mechanical form: declare either `state`, `f`, `g` \
                         (ẋ = f(x) + g(x)u) or `position`, `velocity`, `mass`, `coriolis`, `gravity` \
                         (M(q)q̈ + C(q, q̇)q̇ + g(q) = τ)"
                    ),
                );
            }
        }
    }
    let inputs = args
        .require(cx, span, symbol::INPUT, "the inputs, e.g. `input = [u]`")
        .and_then(|_| ids(symbol::INPUT, "inputs"));

    let (states, form) = if mechanical {
        parse_mechanical(cx, &args, span, &ids, inputs.as_deref())?
    } else {
        parse_general(cx, &args, span, &ids, inputs.as_deref())?
    };
    let inputs = inputs?;
    let n = states.len();
    let m = inputs.len();

    check_names(cx, &states, &inputs, &params);

    let output_arg = args.get(symbol::OUTPUT);
    let outputs = parse_outputs(cx, &args, span, &form, m)?;
    let p = outputs.len();

    // Operating point and input.
    let numbers = |key: Symbol, what: &str, len: usize| -> Option<Spanned<Vec<f64>>> {
        let a = args.get(key)?;
        let v = cx.ok(attr::number_list(&a.value, what))?;
        if v.len() != len {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "{what} has {} entr{}, but the model has {len}: one per {}",
                    v.len(),
                    if v.len() == 1 { "y" } else { "ies" },
                    if key == symbol::OPERATING_POINT {
                        "state"
                    } else {
                        "input"
                    }
                ),
            );
            return None;
        }
        Some(Spanned {
            value: v,
            expr: a.value.clone(),
        })
    };
    let operating_point = numbers(symbol::OPERATING_POINT, "`operating_point`", n);
    let operating_input = numbers(symbol::OPERATING_INPUT, "`operating_input`", m);

    let expect_relative_degree = parse_expect(cx, &args, p);

    let outer = parse_outer(cx, &args);
    let integral = parse_integral(cx, &args, &outer);
    let nominal = parse_nominal(cx, &args, &params);

    let flag = |key: Symbol, what: &str| {
        args.get(key)
            .and_then(|a| cx.ok(attr::bool_lit(&a.value, what)))
            .unwrap_or(false)
    };
    let allow_non_minimum_phase =
        flag(symbol::ALLOW_NON_MINIMUM_PHASE, "`allow_non_minimum_phase`");
    let self_check = flag(symbol::SELF_CHECK, "`self_check`");
    let derivatives = parse_derivatives(cx, &args);
    let singular_tolerance = match args.get(symbol::SINGULAR_TOLERANCE) {
        Some(a) => match cx.ok(attr::number(&a.value)) {
            Some(t) if t > 0.0 => t,
            Some(_) => {
                cx.error_spanned_by(
                    &a.value,
                    "`singular_tolerance` must be positive (it bounds det A(x), relative to the magnitudes of its entries, from below)",
                );
                DEFAULT_SINGULAR_TOLERANCE
            }
            None => DEFAULT_SINGULAR_TOLERANCE,
        },
        None => DEFAULT_SINGULAR_TOLERANCE,
    };
    let c_api = super::capi::parse(cx, &args, "struct's name in snake case");

    Some(ModelDecl {
        item,
        span,
        params,
        states,
        inputs,
        form,
        outputs,
        output_expr: output_arg.map(|a| a.value.clone()),
        operating_point,
        operating_input,
        expect_relative_degree,
        outer,
        integral,
        nominal,
        allow_non_minimum_phase,
        singular_tolerance,
        self_check,
        derivatives,
        stacked_mpc,
        c_api,
        stacked_nf_mpc,
        stacked_nmpc,
    })
}

/// `derivatives = auto | symbolic | taylor` (default `auto`).
fn parse_derivatives(cx: &Ctxt, args: &Args) -> Derivatives {
    args.get(symbol::DERIVATIVES)
        .and_then(|a| {
            cx.ok(attr::keyword(
                &a.value,
                "`derivatives` mode",
                &DERIVATIVES_KEYWORDS,
            ))
        })
        .map_or(Derivatives::Auto, |id| match id.to_string().as_str() {
            "symbolic" => Derivatives::Symbolic,
            "taylor" => Derivatives::Taylor,
            _ => Derivatives::Auto,
        })
}

/// Takes the first attribute named `name` (last path segment) off the item.
pub fn take_attr(item: &mut ItemStruct, name: &str) -> Option<Attribute> {
    let at = item
        .attrs
        .iter()
        .position(|a| a.path().segments.last().is_some_and(|s| s.ident == name))?;
    Some(item.attrs.remove(at))
}

/// The struct: no generics, named `f64` fields (the parameters, returned), and a stacked
/// `#[linear_mpc(...)]` taken off its attributes (returned).
/// The parameters (the struct's fields), and the stacked `linear_mpc` and `normal_form_mpc`
/// attributes taken off the item.
#[allow(clippy::type_complexity)]
fn struct_params(
    cx: &Ctxt,
    item: &mut ItemStruct,
) -> (Vec<Ident>, Option<Attribute>, Option<Attribute>) {
    // The struct: no generics, named f64 fields (the parameters), possibly a stacked linear_mpc.
    if !item.generics.params.is_empty() {
        cx.error_spanned_by(
            &item.generics,
            "a `control_affine` struct cannot be generic: its fields are the model's `f64` parameters",
        );
    }
    let mut params = Vec::new();
    match &item.fields {
        Fields::Named(named) => {
            for field in &named.named {
                let is_f64 = matches!(&field.ty, syn::Type::Path(p) if p.qself.is_none() && p.path.is_ident("f64"));
                if !is_f64 {
                    cx.error_spanned_by(
                        &field.ty,
                        "the fields of a `control_affine` struct are the model's parameters and must be `f64`",
                    );
                }
                if let Some(id) = &field.ident {
                    params.push(id.clone());
                }
            }
        }
        Fields::Unnamed(u) => cx.error_spanned_by(
            u,
            "use named fields (`struct Pendulum { m: f64, l: f64 }`): they are the parameters, named in the expressions",
        ),
        Fields::Unit => {}
    }
    let mut stacked_mpc = None;
    let mut stacked_nf_mpc = None;
    item.attrs.retain(|a| {
        if stacked_nf_mpc.is_none()
            && a.path()
                .segments
                .last()
                .is_some_and(|s| s.ident == "normal_form_mpc")
        {
            stacked_nf_mpc = Some(a.clone());
            return false;
        }
        let is_mpc = a
            .path()
            .segments
            .last()
            .is_some_and(|s| s.ident == "linear_mpc");
        if is_mpc && stacked_mpc.is_none() {
            stacked_mpc = Some(a.clone());
            false
        } else {
            true
        }
    });
    (params, stacked_mpc, stacked_nf_mpc)
}

/// `output = [...]` (in mechanical form, by default the positions): one output per input.
fn parse_outputs(cx: &Ctxt, args: &Args, span: Span, form: &Form, m: usize) -> Option<Vec<Expr>> {
    let output_arg = args.get(symbol::OUTPUT);
    let outputs: Vec<Expr> = match (output_arg, form) {
        (Some(a), _) => {
            let list = cx.ok(attr::expr_list(&a.value, "outputs"))?;
            if list.is_empty() {
                cx.error_spanned_by(&a.value, "the list of outputs is empty");
                return None;
            }
            list.into_iter().cloned().collect()
        }
        (None, Form::Mechanical { position, .. }) => position
            .iter()
            .map(|q| syn::parse_quote_spanned!(q.span()=> #q))
            .collect(),
        (None, Form::General { .. }) => {
            cx.error_at(
                span,
                "missing argument `output = […]` (the outputs y = h(x) to linearise, e.g. `output = [x1]`)",
            );
            return None;
        }
    };
    let p = outputs.len();
    if let Some(a) = output_arg {
        if p > m {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "{p} outputs but {m} input{}: the decoupling matrix A(x) = [L_gj L_f^(r_i−1) h_i] is {p}×{m} \
                     and cannot be inverted, so no law u = A(x)⁻¹(v − b(x)) can set every output \
                     derivative; declare at most {m} output{}",
                    plural(m),
                    plural(m)
                ),
            );
        } else if p < m {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "{p} output{} but {m} inputs: the decoupling matrix A(x) is {p}×{m}, not square, so the law \
                     u = A(x)⁻¹(v − b(x)) is not unique; declare one output per input",
                    plural(p)
                ),
            );
        }
    }
    if let (Form::Mechanical { position, .. }, Some(a)) = (form, output_arg) {
        let is_q = outputs.len() == position.len()
            && outputs
                .iter()
                .zip(position)
                .all(|(e, q)| matches!(attr::unparen(e), Expr::Path(pa) if pa.path.is_ident(q)));
        if !is_q {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "in mechanical form the outputs are the joint positions, `output = [{}]`: the law is \
                     τ = M(q)a_v + C(q, q̇)q̇ + g(q) (2.158) with a_v = q̈; omit `output` or use the general form",
                    position
                        .iter()
                        .map(|q| q.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            );
        }
    }
    Some(outputs)
}

/// Expected relative degree: one number (every output) or one per output.
fn parse_expect(cx: &Ctxt, args: &Args, p: usize) -> Option<Spanned<Vec<usize>>> {
    // Expected relative degree: one number (every output) or one per output.
    args.get(symbol::EXPECT_RELATIVE_DEGREE).and_then(|a| {
        let v = match attr::unparen(&a.value) {
            Expr::Array(_) => attr::array_elems(&a.value, "relative degrees").and_then(|els| {
                els.into_iter()
                    .map(|e| attr::usize_lit(e, "a relative degree"))
                    .collect::<syn::Result<Vec<_>>>()
            }),
            e => attr::usize_lit(e, "the relative degree").map(|r| vec![r; p]),
        };
        let v = cx.ok(v)?;
        if v.len() != p {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "`expect_relative_degree` lists {} relative degrees for {p} output{}",
                    v.len(),
                    plural(p)
                ),
            );
            return None;
        }
        Some(Spanned {
            value: v,
            expr: a.value.clone(),
        })
    })
}

/// The outer loop: `poles` or `gains`, not both.
fn parse_outer(cx: &Ctxt, args: &Args) -> OuterLoop {
    // Outer loop.
    match (args.get(symbol::POLES), args.get(symbol::GAINS)) {
        (Some(a), Some(b)) => {
            cx.error_spanned_by(
                &b.key,
                "give either `poles` (the gains are computed from them) or `gains`, not both",
            );
            let _ = a;
            OuterLoop::None
        }
        (Some(a), None) => match cx.ok(parse_poles(&a.value)) {
            Some(v) => OuterLoop::Poles(Spanned {
                value: v,
                expr: a.value.clone(),
            }),
            None => OuterLoop::None,
        },
        (None, Some(b)) => match cx.ok(parse_gains(&b.value)) {
            Some(v) => OuterLoop::Gains(Spanned {
                value: v,
                expr: b.value.clone(),
            }),
            None => OuterLoop::None,
        },
        (None, None) => OuterLoop::None,
    }
}

/// `integral = true | false`: integral action needs an outer loop (`poles` or `gains`).
fn parse_integral(cx: &Ctxt, args: &Args, outer: &OuterLoop) -> Option<Expr> {
    let a = args.get(symbol::INTEGRAL)?;
    if !cx.ok(attr::bool_lit(&a.value, "`integral`"))? {
        return None;
    }
    let declared = args.get(symbol::POLES).is_some() || args.get(symbol::GAINS).is_some();
    if !declared {
        cx.error_spanned_by(
            &a.key,
            "`integral = true` adds integral action to the outer loop, but none is declared: give `poles = [...]` \
             (r_i + 1 per output) or `gains = [k_I, k_0, …, k_(r−1)]`",
        );
        return None;
    }
    // A refused `poles`/`gains` has been reported already.
    if matches!(outer, OuterLoop::None) {
        return None;
    }
    Some(a.value.clone())
}

/// Nominal parameter values `parameters = [m = 1.0, …]`, each naming a field.
fn parse_nominal(cx: &Ctxt, args: &Args, params: &[Ident]) -> Vec<(Ident, f64)> {
    // Nominal parameter values.
    let mut nominal = Vec::new();
    if let Some(a) = args.get(symbol::PARAMETERS)
        && let Some(els) = cx.ok(attr::array_elems(
            &a.value,
            "nominal parameter values, e.g. `parameters = [m = 1.0]`",
        ))
    {
        for el in els {
            match attr::unparen(el) {
                Expr::Assign(asg) => {
                    let name = match attr::unparen(&asg.left) {
                        Expr::Path(pa) => pa.path.get_ident().cloned(),
                        _ => None,
                    };
                    let Some(name) = name else {
                        cx.error_spanned_by(&asg.left, "expected a parameter name");
                        continue;
                    };
                    if !params.contains(&name) {
                        let names: Vec<String> = params.iter().map(|p| p.to_string()).collect();
                        let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
                        let hint = attr::closest(&name.to_string(), &refs)
                            .map(|b| format!("did you mean `{b}`? "))
                            .unwrap_or_default();
                        cx.error_spanned_by(
                            &name,
                            format!(
                                "`{name}` is not a parameter: {hint}the parameters are the struct's fields{}",
                                if refs.is_empty() {
                                    " (this struct has none)".to_string()
                                } else {
                                    format!(", {}", attr::quoted_list(&refs))
                                }
                            ),
                        );
                        continue;
                    }
                    if let Some(v) = cx.ok(attr::number(&asg.right)) {
                        nominal.push((name, v));
                    }
                }
                other => cx.error_spanned_by(
                    other,
                    "expected `name = value`, e.g. `parameters = [m = 1.0, l = 0.5]`",
                ),
            }
        }
    }
    nominal
}

/// The prefix of every name the macros emit (locals, hidden items, test modules).
pub const RESERVED_PREFIX: &str = "__mpc";

/// Keywords an identifier token can spell but no binding may use.
const KEYWORD_NAMES: &[&str] = &["self", "Self", "super", "crate"];

/// Variants of the standard prelude: bound by `let NAME: T = …` they would be patterns.
const PRELUDE_VARIANTS: &[&str] = &["None", "Some", "Ok", "Err"];

/// Why `id` cannot name a state, input or parameter, if it cannot. `bound` says whether the
/// name becomes a local binding of the emitted code (states and parameters do).
pub fn reserved_name(id: &Ident, bound: bool) -> Option<String> {
    let name = syn::ext::IdentExt::unraw(id).to_string();
    if name.to_lowercase().starts_with(RESERVED_PREFIX) {
        return Some(format!(
            "`{id}` starts with `{RESERVED_PREFIX}`, the prefix reserved for the names the macro emits; \
             choose a name without it (any other identifier, raw or unicode, is accepted)"
        ));
    }
    if KEYWORD_NAMES.contains(&name.as_str()) {
        return Some(format!(
            "`{id}` is a Rust keyword and cannot name a variable of the model; choose an ordinary identifier"
        ));
    }
    if bound && PRELUDE_VARIANTS.contains(&name.as_str()) {
        return Some(format!(
            "`{id}` is a variant of the standard prelude (`Option`/`Result`), so it cannot name a state or \
             a parameter (the generated code binds them as local variables); choose another name"
        ));
    }
    None
}

/// Why `id` cannot name a struct carrying a `#[linear_mpc]` controller, if it cannot: the
/// controller `<Name>Mpc<T>` is generic over the float type `T`, and its code names the struct,
/// which `T` would shadow.
pub fn reserved_controller_name(id: &Ident) -> Option<String> {
    (syn::ext::IdentExt::unraw(id) == "T").then(|| {
        format!(
            "`{id}` cannot name a struct with a `linear_mpc` controller: the generated `{id}Mpc<T>` is generic \
             over its float type `T`, which would hide the struct; choose another name"
        )
    })
}

/// States, inputs and parameters: none reserved, all distinct (`r#x` and `x` are one name).
fn check_names(cx: &Ctxt, states: &[Ident], inputs: &[Ident], params: &[Ident]) {
    let mut seen: Vec<(String, &str, &Ident)> = Vec::new();
    for (list, what, bound) in [
        (states, "a state", true),
        (inputs, "an input", false),
        (params, "a parameter (struct field)", true),
    ] {
        for id in list {
            if let Some(why) = reserved_name(id, bound) {
                cx.error_spanned_by(id, why);
                continue;
            }
            let key = syn::ext::IdentExt::unraw(id).to_string();
            if let Some((_, other, first)) = seen.iter().find(|(s, _, _)| *s == key) {
                let spelled = if *id != first.to_string() {
                    format!(" (written `{first}`, the same identifier)")
                } else {
                    String::new()
                };
                cx.error_spanned_by(
                    id,
                    format!(
                        "`{id}` is already {other}{spelled}: states, inputs and parameters need distinct names"
                    ),
                );
            } else {
                seen.push((key, what, id));
            }
        }
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

type IdsFn<'a> = dyn Fn(Symbol, &str) -> Option<Vec<Ident>> + 'a;

fn parse_general(
    cx: &Ctxt,
    args: &Args,
    span: Span,
    ids: &IdsFn<'_>,
    inputs: Option<&[Ident]>,
) -> Option<(Vec<Ident>, Form)> {
    let state_arg = args.require(
        cx,
        span,
        symbol::STATE,
        "the state variables, e.g. `state = [x1, x2]`",
    );
    let f_arg = args.require(
        cx,
        span,
        symbol::F,
        "the drift f(x) of ẋ = f(x) + g(x)u, one expression per state",
    );
    let g_arg = args.require(
        cx,
        span,
        symbol::G,
        "the input matrix g(x) of ẋ = f(x) + g(x)u: a list for one input, a matrix for several",
    );
    let states = state_arg.and_then(|_| ids(symbol::STATE, "states"));
    let f = f_arg.and_then(|a| cx.ok(attr::expr_list(&a.value, "f")));
    let g = g_arg.and_then(|a| cx.ok(attr::expr_matrix(&a.value, "g", true)));
    let (states, f, g, f_arg, g_arg) = (states?, f?, g?, f_arg?, g_arg?);
    let n = states.len();
    if f.len() != n {
        cx.error_spanned_by(
            &f_arg.value,
            format!(
                "`f` has {} entr{} but there {} {n} state{} ({}): ẋ = f(x) + g(x)u needs one entry per state",
                f.len(),
                if f.len() == 1 { "y" } else { "ies" },
                if n == 1 { "is" } else { "are" },
                plural(n),
                names(&states)
            ),
        );
    }
    if g.len() != n {
        cx.error_spanned_by(
            &g_arg.value,
            format!(
                "`g` has {} row{} but there {} {n} state{}: g(x) is n×m, one row per state (a flat list is the \
                 single column of one input)",
                g.len(),
                plural(g.len()),
                if n == 1 { "is" } else { "are" },
                plural(n)
            ),
        );
    } else if let Some(inputs) = inputs {
        let cols = g.first().map_or(0, |r| r.len());
        if cols != inputs.len() {
            cx.error_spanned_by(
                &g_arg.value,
                format!(
                    "`g` has {cols} column{} but there {} {} input{} ({}): g(x) is n×m, one column per input",
                    plural(cols),
                    if inputs.len() == 1 { "is" } else { "are" },
                    inputs.len(),
                    plural(inputs.len()),
                    names(inputs)
                ),
            );
        }
    }
    let form = Form::General {
        f: f.into_iter().cloned().collect(),
        f_expr: Box::new(f_arg.value.clone()),
        g: g.into_iter()
            .map(|r| r.into_iter().cloned().collect())
            .collect(),
        g_expr: Box::new(g_arg.value.clone()),
    };
    Some((states, form))
}

fn parse_mechanical(
    cx: &Ctxt,
    args: &Args,
    span: Span,
    ids: &IdsFn<'_>,
    inputs: Option<&[Ident]>,
) -> Option<(Vec<Ident>, Form)> {
    let req = |k: Symbol, what: &str| args.require(cx, span, k, what);
    let pos_arg = req(
        symbol::POSITION,
        "the joint positions q of M(q)q̈ + C(q, q̇)q̇ + g(q) = τ, e.g. `position = [q1, q2]`",
    );
    let vel_arg = req(
        symbol::VELOCITY,
        "the joint velocities q̇, e.g. `velocity = [v1, v2]`",
    );
    let mass_arg = req(symbol::MASS, "the inertia matrix M(q)");
    let cor_arg = req(symbol::CORIOLIS, "the Coriolis matrix C(q, q̇)");
    let grav_arg = req(symbol::GRAVITY, "the gravity vector g(q)");
    let position = pos_arg.and_then(|_| ids(symbol::POSITION, "positions"));
    let velocity = vel_arg.and_then(|_| ids(symbol::VELOCITY, "velocities"));
    let square = |a: Option<&attr::Arg>, what: &str, nq: Option<usize>| {
        let a = a?;
        let m = cx.ok(attr::expr_matrix(&a.value, what, false))?;
        if let Some(nq) = nq
            && (m.len() != nq || m.iter().any(|r| r.len() != nq))
        {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "{what} is {}×{} but there {} {nq} joint{}: it must be {nq}×{nq}",
                    m.len(),
                    m.first().map_or(0, |r| r.len()),
                    if nq == 1 { "is" } else { "are" },
                    plural(nq)
                ),
            );
            return None;
        }
        Some(
            m.into_iter()
                .map(|r| r.into_iter().cloned().collect::<Vec<Expr>>())
                .collect::<Vec<_>>(),
        )
    };
    let nq = position.as_ref().map(|p| p.len());
    let mass = square(mass_arg, "`mass` M(q)", nq);
    let coriolis = square(cor_arg, "`coriolis` C(q, q̇)", nq);
    let gravity = grav_arg.and_then(|a| {
        let v = cx.ok(attr::expr_list(&a.value, "`gravity` g(q)"))?;
        if let Some(nq) = nq
            && v.len() != nq
        {
            cx.error_spanned_by(
                &a.value,
                format!(
                    "`gravity` g(q) has {} entr{} but there {} {nq} joint{}",
                    v.len(),
                    if v.len() == 1 { "y" } else { "ies" },
                    if nq == 1 { "is" } else { "are" },
                    plural(nq)
                ),
            );
            return None;
        }
        Some(v.into_iter().cloned().collect::<Vec<Expr>>())
    });
    let (position, velocity) = (position?, velocity?);
    let nq = position.len();
    if velocity.len() != nq {
        cx.error_spanned_by(
            &vel_arg?.value,
            format!(
                "{} velocities for {nq} position{}: one velocity per joint",
                velocity.len(),
                plural(nq)
            ),
        );
        return None;
    }
    if let Some(inputs) = inputs
        && inputs.len() != nq
    {
        cx.error_spanned_by(
            &args.get(symbol::INPUT)?.value,
            format!(
                "{} input{} for {nq} joint{}: the mechanical form has one torque per joint (τ in (2.154))",
                inputs.len(),
                plural(inputs.len()),
                plural(nq)
            ),
        );
    }
    let (mass, coriolis, gravity) = (mass?, coriolis?, gravity?);
    let mass_expr = Box::new(mass_arg?.value.clone());
    let states = position.iter().chain(velocity.iter()).cloned().collect();
    Some((
        states,
        Form::Mechanical {
            position,
            velocity,
            mass,
            mass_expr,
            coriolis,
            gravity,
        },
    ))
}

fn names(ids: &[Ident]) -> String {
    let s: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
    let r: Vec<&str> = s.iter().map(|s| s.as_str()).collect();
    attr::quoted_list(&r)
}

fn parse_poles(e: &Expr) -> syn::Result<Vec<Vec<Pole>>> {
    let one = |e: &Expr| -> syn::Result<Pole> {
        match attr::unparen(e) {
            Expr::Tuple(t) if t.elems.len() == 2 => {
                let re = attr::number(&t.elems[0])?;
                let im = attr::number(&t.elems[1])?;
                if im == 0.0 {
                    return Err(syn::Error::new_spanned(
                        t,
                        "a pair `(re, im)` stands for re ± i·im and needs im ≠ 0; write a real pole as a number",
                    ));
                }
                Ok(Pole::Pair { re, im: im.abs() })
            }
            _ => attr::number(e).map(Pole::Real).map_err(|_| {
                syn::Error::new_spanned(
                    e,
                    "expected a pole: a number such as `-2.0`, or `(re, im)` for the pair re ± i·im",
                )
            }),
        }
    };
    let els = attr::array_elems(e, "poles")?;
    let nested = els
        .iter()
        .any(|el| matches!(attr::unparen(el), Expr::Array(_)));
    let lists: Vec<Vec<Pole>> = if nested {
        els.into_iter()
            .map(|row| {
                attr::array_elems(row, "the poles of one output")?
                    .into_iter()
                    .map(one)
                    .collect()
            })
            .collect::<syn::Result<_>>()?
    } else {
        vec![els.into_iter().map(one).collect::<syn::Result<_>>()?]
    };
    for (row, list) in lists.iter().enumerate() {
        for (k, p) in list.iter().enumerate() {
            if p.re() >= 0.0 {
                let els = attr::array_elems(e, "poles")?;
                let tok = if nested {
                    attr::array_elems(els[row], "")?[k]
                } else {
                    els[k]
                };
                return Err(syn::Error::new_spanned(
                    tok,
                    format!(
                        "pole with real part {} ≥ 0: the outer loop would not be stable; desired poles need a negative real part",
                        p.re()
                    ),
                ));
            }
        }
    }
    Ok(lists)
}

fn parse_gains(e: &Expr) -> syn::Result<Vec<Vec<f64>>> {
    let els = attr::array_elems(e, "gains")?;
    let nested = els
        .iter()
        .any(|el| matches!(attr::unparen(el), Expr::Array(_)));
    if nested {
        els.into_iter()
            .map(|row| attr::number_list(row, "the gains of one output"))
            .collect()
    } else {
        Ok(vec![
            els.into_iter()
                .map(attr::number)
                .collect::<syn::Result<_>>()?,
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn run(attr: TokenStream, item: TokenStream) -> Result<ModelDecl, Vec<String>> {
        let item: ItemStruct = syn::parse2(item).unwrap();
        let cx = Ctxt::new();
        let decl = parse(&cx, attr, &item);
        match cx.check() {
            Ok(()) => Ok(decl.unwrap()),
            Err(e) => Err(e.into_iter().map(|e| e.to_string()).collect()),
        }
    }

    #[test]
    fn pendulum_parses_with_fields_as_parameters() {
        let d = run(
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
        )
        .unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!((d.nx(), d.nu(), d.ny()), (2, 1, 1));
        assert_eq!(d.params.len(), 3);
        assert!(
            matches!(&d.outer, OuterLoop::Poles(p) if p.value == vec![vec![Pole::Real(-2.0), Pole::Real(-3.0)]])
        );
        let Form::General { g, .. } = &d.form else {
            panic!()
        };
        assert_eq!((g.len(), g[0].len()), (2, 1));
    }

    #[test]
    fn mechanical_form_defaults_outputs_to_positions() {
        let d = run(
            quote!(
                position = [q1, q2],
                velocity = [v1, v2],
                input = [t1, t2],
                mass = [[a, 0.0], [0.0, a]],
                coriolis = [[0.0, 0.0], [0.0, 0.0]],
                gravity = [0.0, 0.0],
                poles = [(-2.0, 1.0)]
            ),
            quote!(
                struct Arm {
                    a: f64,
                }
            ),
        )
        .unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!((d.nx(), d.nu(), d.ny()), (4, 2, 2));
        assert!(d.is_mechanical());
        assert_eq!(d.states[2], "v1");
    }

    #[test]
    fn every_dimension_error_is_reported_at_once() {
        let e = run(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2],
                g = [0.0, 1.0, 2.0],
                output = [x1, x2],
                operating_point = [0.0]
            ),
            quote!(
                struct S;
            ),
        )
        .err()
        .unwrap();
        assert_eq!(e.len(), 4, "{e:?}");
        assert!(
            e[0].contains("`f` has 1 entry but there are 2 states"),
            "{}",
            e[0]
        );
        assert!(e[1].contains("`g` has 3 rows"), "{}", e[1]);
        assert!(e[2].contains("2 outputs but 1 input"), "{}", e[2]);
        assert!(e[3].contains("`operating_point` has 1 entry"), "{}", e[3]);
    }

    #[test]
    fn names_fields_and_keys() {
        let e = run(
            quote!(
                state = [x1, m],
                input = [u],
                f = [m, 0.0],
                g = [0.0, 1.0],
                outptu = [x1]
            ),
            quote!(
                struct S {
                    m: f64,
                    k: i32,
                }
            ),
        )
        .err()
        .unwrap();
        assert!(
            e.iter().any(|m| m.contains("did you mean `output`?")),
            "{e:?}"
        );
        assert!(e.iter().any(|m| m.contains("must be `f64`")), "{e:?}");
        assert!(
            e.iter().any(|m| m.contains("`m` is already a state")),
            "{e:?}"
        );
        assert!(
            e.iter().any(|m| m.contains("missing argument `output")),
            "{e:?}"
        );
    }

    #[test]
    fn poles_and_gains() {
        assert!(parse_poles(&syn::parse_quote!([-1.0, 0.5])).is_err());
        assert_eq!(
            parse_poles(&syn::parse_quote!([[-1.0], [(-1.0, -2.0)]])).unwrap(),
            vec![
                vec![Pole::Real(-1.0)],
                vec![Pole::Pair { re: -1.0, im: 2.0 }]
            ]
        );
        assert_eq!(
            parse_gains(&syn::parse_quote!([6.0, 5.0])).unwrap(),
            vec![vec![6.0, 5.0]]
        );
    }

    #[test]
    fn stacked_linear_mpc_is_taken_off_the_item() {
        let d = run(
            quote!(
                state = [x1],
                input = [u],
                f = [x1],
                g = [1.0],
                output = [x1]
            ),
            quote!(
                #[mpc::linear_mpc(sample_time = 0.1)]
                #[derive(Debug)]
                struct S;
            ),
        )
        .unwrap_or_else(|e| panic!("{e:?}"));
        assert!(d.stacked_mpc.is_some());
        assert_eq!(d.item.attrs.len(), 1);
    }

    #[test]
    fn shape_is_best_effort() {
        let s = shape(&quote!(state = [a, b, c], input = [u], output = [a], f = ));
        assert_eq!(s, Shape::default());
        let s = shape(&quote!(position = [q1, q2], input = [t1, t2]));
        assert_eq!((s.nx, s.nu, s.ny), (Some(4), Some(2), Some(2)));
    }
}
