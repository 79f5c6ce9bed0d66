//! Attribute keywords, named once (as serde_derive's `internals/symbol.rs`).

use core::fmt;
use syn::Ident;

/// A keyword of a macro attribute, e.g. `state` in `#[control_affine(state = [x1, x2], …)]`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Symbol(pub &'static str);

impl Symbol {
    /// The keyword's text.
    pub fn as_str(self) -> &'static str {
        self.0
    }
}

impl PartialEq<Symbol> for Ident {
    fn eq(&self, word: &Symbol) -> bool {
        self == word.0
    }
}

impl PartialEq<Symbol> for &Ident {
    fn eq(&self, word: &Symbol) -> bool {
        *self == word.0
    }
}

impl fmt::Display for Symbol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

// `#[control_affine(...)]`
/// State variables, `state = [x1, x2]`.
pub const STATE: Symbol = Symbol("state");
/// Inputs, `input = [u]`.
pub const INPUT: Symbol = Symbol("input");
/// Drift vector field f(x).
pub const F: Symbol = Symbol("f");
/// Input matrix g(x): one column per input.
pub const G: Symbol = Symbol("g");
/// Outputs y = h(x).
pub const OUTPUT: Symbol = Symbol("output");
/// Operating point x* (checks and linearisation are made there).
pub const OPERATING_POINT: Symbol = Symbol("operating_point");
/// Input at the operating point u*.
pub const OPERATING_INPUT: Symbol = Symbol("operating_input");
/// The relative degree the user expects; the build fails when the derivation disagrees.
pub const EXPECT_RELATIVE_DEGREE: Symbol = Symbol("expect_relative_degree");
/// Desired closed-loop poles of the outer loop.
pub const POLES: Symbol = Symbol("poles");
/// Outer-loop gains given directly.
pub const GAINS: Symbol = Symbol("gains");
/// `integral = true`: integral action in the outer loop, one extra pole (gain k_I) per output
/// (synth/feedback.rs).
pub const INTEGRAL: Symbol = Symbol("integral");

// `#[linear_mpc(...)]`
/// Discrete state matrix A (2.112).
pub const A: Symbol = Symbol("a");
/// Discrete input matrix B (2.112).
pub const B: Symbol = Symbol("b");
/// Output matrix C (2.112).
pub const C: Symbol = Symbol("c");
/// Continuous-time state matrix A_c.
pub const A_C: Symbol = Symbol("a_c");
/// Continuous-time input matrix B_c.
pub const B_C: Symbol = Symbol("b_c");
/// Sample time for discretisation.
pub const SAMPLE_TIME: Symbol = Symbol("sample_time");
/// State weight Q (2.111).
pub const Q: Symbol = Symbol("q");
/// Input weight R (2.111).
pub const R: Symbol = Symbol("r");
/// Terminal weight P.
pub const P: Symbol = Symbol("p");
/// Horizon N.
pub const HORIZON: Symbol = Symbol("horizon");
/// Input lower bound (2.115).
pub const U_MIN: Symbol = Symbol("u_min");
/// Input upper bound (2.115).
pub const U_MAX: Symbol = Symbol("u_max");
/// Terminal cost choice: `riccati`, `none`.
pub const TERMINAL: Symbol = Symbol("terminal");
/// `terminal = riccati`: P from the discrete Riccati equation (default).
pub const RICCATI: Symbol = Symbol("riccati");
/// `terminal = none`: no terminal weight, the seed's indexing (2.127).
pub const NONE: Symbol = Symbol("none");
/// `terminal = equality`: x(N) = x_r (2.117).
pub const EQUALITY: Symbol = Symbol("equality");
/// Lower state bounds, x(k) for k = 1..N.
pub const X_MIN: Symbol = Symbol("x_min");
/// Upper state bounds.
pub const X_MAX: Symbol = Symbol("x_max");
/// Lower corner of the box of states x(0) the rows are pruned for.
pub const X0_MIN: Symbol = Symbol("x0_min");
/// Upper corner of that box.
pub const X0_MAX: Symbol = Symbol("x0_max");
/// Lower output bounds on y = Cx.
pub const Y_MIN: Symbol = Symbol("y_min");
/// Upper output bounds on y = Cx.
pub const Y_MAX: Symbol = Symbol("y_max");
/// Lower input-rate bounds on u(k) − u(k−1).
pub const DU_MIN: Symbol = Symbol("du_min");
/// Upper input-rate bounds on u(k) − u(k−1).
pub const DU_MAX: Symbol = Symbol("du_max");
/// Initial state reference x_r (enables run-time references).
pub const X_REF: Symbol = Symbol("x_ref");
/// Initial input reference u_r.
pub const U_REF: Symbol = Symbol("u_ref");
/// Initial output reference y_r (needs `c`).
pub const Y_REF: Symbol = Symbol("y_ref");
/// `tracking = true`: references settable at run time (zero until set).
pub const TRACKING: Symbol = Symbol("tracking");
/// `offset_free = true`: constant input-disturbance model with an observer.
pub const OFFSET_FREE: Symbol = Symbol("offset_free");
/// Linear (exact) penalty of the slack of softened state/output bounds; enables soft bounds.
pub const SOFT_PENALTY: Symbol = Symbol("soft_penalty");
/// Quadratic weight of the slacks (default 1).
pub const SOFT_WEIGHT: Symbol = Symbol("soft_weight");
/// `prestabilize = true`: optimise v in u = −Kx + v with K the LQR gain.
pub const PRESTABILIZE: Symbol = Symbol("prestabilize");
/// Iteration limit of the QP solver.
pub const MAX_ITERATIONS: Symbol = Symbol("max_iterations");
/// Largest condition number of H accepted at compile time (default 1e10).
pub const MAX_CONDITION: Symbol = Symbol("max_condition");

// `#[control_affine(...)]`, mechanical form M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (2.154)
/// Joint positions q of the mechanical form.
pub const POSITION: Symbol = Symbol("position");
/// Joint velocities q̇ of the mechanical form.
pub const VELOCITY: Symbol = Symbol("velocity");
/// Inertia matrix M(q) (2.154).
pub const MASS: Symbol = Symbol("mass");
/// Coriolis matrix C(q, q̇) (2.154).
pub const CORIOLIS: Symbol = Symbol("coriolis");
/// Gravity vector g(q) (2.154).
pub const GRAVITY: Symbol = Symbol("gravity");
/// Nominal parameter values for compile-time checks, `parameters = [m = 1.0, l = 0.5]`.
pub const PARAMETERS: Symbol = Symbol("parameters");
/// Opt-in to accept unstable zero dynamics at the operating point.
pub const ALLOW_NON_MINIMUM_PHASE: Symbol = Symbol("allow_non_minimum_phase");
/// Tolerance on |det A(x)| below which the law returns an error.
pub const SINGULAR_TOLERANCE: Symbol = Symbol("singular_tolerance");
/// Emit a `#[cfg(test)]` self-check module into the user's crate.
pub const SELF_CHECK: Symbol = Symbol("self_check");
/// `derivatives = auto | symbolic | taylor`: how the emitted code evaluates z = Φ(x) and b(x)
/// (`mpc_codegen::parse::model::Derivatives`).
pub const DERIVATIVES: Symbol = Symbol("derivatives");
/// `allow_large = true`: no compile-time warning for a controller above
/// `mpc_runtime::controller::place::LARGE_BYTES`.
pub const ALLOW_LARGE: Symbol = Symbol("allow_large");
/// `preview = true`: `step_with_preview(&x, &refs)`, a state reference per stage
/// (synth/preview.rs).
pub const PREVIEW: Symbol = Symbol("preview");
/// `allow_unstable_modes = true`: accept an unstable mode the MPC cannot act on
/// (synth/modes.rs).
pub const ALLOW_UNSTABLE_MODES: Symbol = Symbol("allow_unstable_modes");
/// `observer = kalman`: a steady-state Kalman filter from y = Cx (synth/kalman.rs).
pub const OBSERVER: Symbol = Symbol("observer");
/// `kalman`, the value of `observer`.
pub const KALMAN: Symbol = Symbol("kalman");
/// Process-noise covariance W of the Kalman filter.
pub const PROCESS_NOISE: Symbol = Symbol("process_noise");
/// Measurement-noise covariance V of the Kalman filter.
pub const MEASUREMENT_NOISE: Symbol = Symbol("measurement_noise");
/// Covariance W_d of the disturbance's random walk (Kalman filter with `offset_free`).
pub const DISTURBANCE_NOISE: Symbol = Symbol("disturbance_noise");
/// `state_names = ["p", "v"]`: names of the states in docs, reports and `STATE_NAMES`.
pub const STATE_NAMES: Symbol = Symbol("state_names");
/// `input_names = ["F"]`: names of the inputs (`INPUT_NAMES`).
pub const INPUT_NAMES: Symbol = Symbol("input_names");
/// `output_names = ["y"]`: names of the outputs y = Cx (`OUTPUT_NAMES`).
pub const OUTPUT_NAMES: Symbol = Symbol("output_names");
/// `c_api = true | "prefix"`: `extern "C"` entry points (emit/capi.rs), on both macros.
pub const C_API: Symbol = Symbol("c_api");
