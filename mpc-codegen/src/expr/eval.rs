//! Evaluation in `f64`.

use super::{ExprId, FxMap, Graph, Node};

/// Why an expression could not be evaluated.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalError {
    /// The environment has no value for this variable.
    UnknownVariable(String),
    /// The result is infinite or NaN (division by zero, `ln` of a negative number, …).
    NonFinite {
        /// The non-finite value obtained.
        value: f64,
        /// The expression, in plain math syntax.
        expr: String,
    },
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalError::UnknownVariable(v) => write!(f, "no value for variable `{v}`"),
            EvalError::NonFinite { value, expr } => {
                write!(f, "`{expr}` evaluates to {value}")
            }
        }
    }
}

impl std::error::Error for EvalError {}

/// The value of one node given its children's values.
pub(crate) fn eval_node(node: &Node, val: impl Fn(ExprId) -> f64) -> f64 {
    match node {
        Node::Const(v) => *v,
        // Variables are looked up by the callers; never reached through them.
        Node::Var(_) => f64::NAN,
        Node::Add(ts, c) => ts.iter().fold(*c, |acc, &(t, k)| acc + k * val(t)),
        Node::Mul(fs) => fs.iter().fold(1.0, |acc, &(b, n)| acc * val(b).powi(n)),
        Node::Pow(a, b) => val(*a).powf(val(*b)),
        Node::Func(f, a) => f.apply(val(*a)),
        Node::Atan2(y, x) => val(*y).atan2(val(*x)),
    }
}

impl Graph {
    /// The value of `e` with variables looked up in `env`. An unknown variable or a non-finite
    /// result is an error, never a silent NaN.
    pub fn eval(&self, e: ExprId, env: &dyn Fn(&str) -> Option<f64>) -> Result<f64, EvalError> {
        Ok(self.eval_many(&[e], env)?[0])
    }

    /// The values of several expressions at once (shared subterms evaluated once).
    pub fn eval_many(
        &self,
        roots: &[ExprId],
        env: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Vec<f64>, EvalError> {
        let vals = self.eval_all(roots, env)?;
        roots
            .iter()
            .map(|r| {
                let v = vals[r];
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(EvalError::NonFinite {
                        value: v,
                        expr: self.to_math(*r),
                    })
                }
            })
            .collect()
    }

    /// Values of every node reachable from `roots` (non-finite values included).
    pub(crate) fn eval_all(
        &self,
        roots: &[ExprId],
        env: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<FxMap<ExprId, f64>, EvalError> {
        let order = self.reachable(roots);
        let mut vals: FxMap<ExprId, f64> = FxMap::default();
        vals.reserve(order.len());
        for n in order {
            let v = match self.node(n) {
                Node::Var(name) => {
                    env(name).ok_or_else(|| EvalError::UnknownVariable(name.to_string()))?
                }
                node => eval_node(node, |c| vals[&c]),
            };
            vals.insert(n, v);
        }
        Ok(vals)
    }
}
