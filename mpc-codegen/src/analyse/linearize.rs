//! Exact linearisation of ẋ = f(x) + g(x)u at an operating point (x*, u*):
//! A_c = ∂(f + g u)/∂x and B_c = ∂(f + g u)/∂u = g(x*), as expressions (symbolic Jacobians, no
//! finite differences). With struct-field parameters the entries stay expressions of the
//! parameters; without, they are numbers. This is the hook by which a stacked `#[linear_mpc]`
//! receives a nonlinear model (DESIGN.md, `ModelSource::Linearized`).

use super::lie::Model;
use crate::expr::{EmitOptions, ExprId, Graph};
use crate::parse::attr::Matrix;
use proc_macro2::TokenStream;

/// A_c and B_c at (x*, u*), as expressions of the parameters.
pub struct Linearization {
    /// A_c, n × n.
    pub a: Vec<Vec<ExprId>>,
    /// B_c, n × m.
    pub b: Vec<Vec<ExprId>>,
    /// x*.
    pub x_op: Vec<f64>,
    /// u*.
    pub u_op: Vec<f64>,
}

/// Substitutes the state names by `x_op`.
fn at_point(gr: &mut Graph, e: ExprId, names: &[String], values: &[f64]) -> ExprId {
    let mut e = e;
    for (s, v) in names.iter().zip(values) {
        let c = gr.constant(*v);
        e = gr.substitute(e, s, c);
    }
    gr.simplify(e)
}

/// The exact Jacobians of f(x) + g(x)u at (x_op, u_op).
pub fn linearize(model: &mut Model, x_op: &[f64], u_op: &[f64]) -> Linearization {
    let n = model.states.len();
    let m = model.inputs.len();
    let gr = &mut model.graph;
    // F(x) = f(x) + Σ_j u*_j g_j(x): the field whose Jacobian in x is A_c.
    let mut field = Vec::with_capacity(n);
    for i in 0..n {
        let mut acc = model.f[i];
        for (j, uj) in u_op.iter().enumerate().take(m) {
            if *uj != 0.0 {
                let t = gr.scale(model.g[j][i], *uj);
                acc = gr.add(acc, t);
            }
        }
        field.push(gr.simplify(acc));
    }
    let jac = gr.jacobian(&field, &model.states);
    let a = jac
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|e| at_point(gr, e, &model.states, x_op))
                .collect()
        })
        .collect();
    let b = (0..n)
        .map(|i| {
            (0..m)
                .map(|j| at_point(gr, model.g[j][i], &model.states, x_op))
                .collect()
        })
        .collect();
    Linearization {
        a,
        b,
        x_op: x_op.to_vec(),
        u_op: u_op.to_vec(),
    }
}

/// The drift at the operating point, f(x*) + g(x*)u*: the state derivative the linearisation
/// ẋ ≈ A_c (x − x*) + B_c (u − u*) leaves out. It must vanish (x* an equilibrium held by u*) for
/// an MPC on the linearised model to hold x*.
pub struct Drift {
    /// f(x*), n entries (expressions of the parameters).
    pub f: Vec<ExprId>,
    /// g(x*), n × m.
    pub g: Vec<Vec<ExprId>>,
    /// f(x*) + g(x*)u*.
    pub residual: Vec<ExprId>,
}

/// f(x*), g(x*) and the drift f(x*) + g(x*)u* (states substituted, simplified).
pub fn drift(model: &mut Model, x_op: &[f64], u_op: &[f64]) -> Drift {
    let n = model.states.len();
    let m = model.inputs.len();
    let gr = &mut model.graph;
    let f: Vec<ExprId> = (0..n)
        .map(|i| at_point(gr, model.f[i], &model.states, x_op))
        .collect();
    let g: Vec<Vec<ExprId>> = (0..n)
        .map(|i| {
            (0..m)
                .map(|j| at_point(gr, model.g[j][i], &model.states, x_op))
                .collect()
        })
        .collect();
    let residual = (0..n)
        .map(|i| {
            let mut acc = f[i];
            for (j, uj) in u_op.iter().enumerate().take(m) {
                let t = gr.scale(g[i][j], *uj);
                acc = gr.add(acc, t);
            }
            gr.simplify(acc)
        })
        .collect();
    Drift { f, g, residual }
}

/// The least-squares input holding x*: u minimising ‖f(x*) + g(x*)u‖ (minimum norm when g(x*) is
/// rank deficient), and the drift f(x*) + g(x*)u left with it. `g` is n × m.
pub fn holding_input(f: &[f64], g: &Matrix) -> (Vec<f64>, Vec<f64>) {
    let gm = nalgebra::DMatrix::from_row_slice(g.rows, g.cols, &g.data);
    let rhs = -nalgebra::DVector::from_column_slice(f);
    let scale = gm.amax().max(1e-300);
    let u = gm
        .clone()
        .svd(true, true)
        .solve(&rhs, 1e-12 * scale)
        .map(|u| u.iter().copied().collect::<Vec<f64>>())
        .unwrap_or_else(|_| vec![0.0; g.cols]);
    let left = (&gm * nalgebra::DVector::from_column_slice(&u)) - rhs;
    (u, left.iter().copied().collect())
}

impl Linearization {
    /// A_c and B_c as numbers, when no entry depends on a parameter without a value in `params`.
    pub fn numeric(&self, gr: &Graph, params: &[(String, f64)]) -> Option<(Matrix, Matrix)> {
        let env = |name: &str| params.iter().find(|(k, _)| k == name).map(|(_, v)| *v);
        let to = |rows: &[Vec<ExprId>]| -> Option<Matrix> {
            let r = rows.len();
            let c = rows.first().map_or(0, |row| row.len());
            let flat: Vec<ExprId> = rows.iter().flatten().copied().collect();
            let data = gr.eval_many(&flat, &env).ok()?;
            Some(Matrix {
                rows: r,
                cols: c,
                data,
            })
        };
        Some((to(&self.a)?, to(&self.b)?))
    }

    /// Rust expressions (generic over `T`) for every entry of A_c and of B_c, with each parameter
    /// written as `param(name)`: the form `ModelSource::Linearized` takes.
    pub fn tokens(
        &self,
        gr: &Graph,
        param: &dyn Fn(&str) -> TokenStream,
    ) -> (Vec<Vec<TokenStream>>, Vec<Vec<TokenStream>>) {
        let go = |rows: &[Vec<ExprId>]| -> Vec<Vec<TokenStream>> {
            rows.iter()
                .map(|row| {
                    row.iter()
                        .map(|e| {
                            let em = gr.emit_rust(
                                &[*e],
                                &EmitOptions {
                                    var: param,
                                    temp_prefix: "__mpc_lin",
                                },
                            );
                            let block = em.to_block();
                            if em.lets.is_empty() {
                                block
                            } else {
                                quote::quote!({ #block })
                            }
                        })
                        .collect()
                })
                .collect()
        };
        (go(&self.a), go(&self.b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analyse::lie::build_model;
    use crate::parse::ctxt::Ctxt;
    use crate::parse::model;
    use quote::quote;

    fn model_of(attr: TokenStream, item: TokenStream) -> Model {
        let item: syn::ItemStruct = syn::parse2(item).unwrap();
        let cx = Ctxt::new();
        let decl = model::parse(&cx, attr, &item).unwrap();
        let m = build_model(&cx, &decl);
        cx.check().unwrap();
        m.unwrap()
    }

    #[test]
    fn pendulum_jacobians_are_exact() {
        let mut m = model_of(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -(g / l) * x1.sin()],
                g = [0.0, 1.0 / (m * l.powi(2))],
                output = [x1]
            ),
            quote!(
                struct P {
                    m: f64,
                    l: f64,
                    g: f64,
                }
            ),
        );
        let lin = linearize(&mut m, &[0.3, 0.0], &[0.0]);
        let p = [
            ("m".to_string(), 2.0),
            ("l".to_string(), 0.5),
            ("g".to_string(), 9.81),
        ];
        let (a, b) = lin.numeric(&m.graph, &p).unwrap();
        assert_eq!(a.data[0], 0.0);
        assert_eq!(a.data[1], 1.0);
        assert!((a.data[2] + 9.81 / 0.5 * 0.3f64.cos()).abs() < 1e-14);
        assert!((b.data[1] - 2.0).abs() < 1e-14);
        // Without parameter values, they stay symbolic.
        assert!(lin.numeric(&m.graph, &[]).is_none());
        let (ta, _) = lin.tokens(&m.graph, &|name| {
            let id = quote::format_ident!("{}", name);
            quote!(#id)
        });
        let t = ta[1][0].to_string();
        assert!(
            t.contains("g / l") && t.contains("0.955336489125606"),
            "{t}"
        );
    }

    #[test]
    fn drift_of_the_pendulum_off_its_equilibrium() {
        // ẋ2 = −9.81 sin x1 + u: at x* = (1, 0) with u* = 0 the drift is (0, −9.81 sin 1).
        let mut m = model_of(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -9.81 * x1.sin()],
                g = [0.0, 1.0],
                output = [x1]
            ),
            quote!(
                struct S;
            ),
        );
        let d = drift(&mut m, &[1.0, 0.0], &[0.0]);
        let r = m.graph.eval_many(&d.residual, &|_| None).unwrap();
        assert_eq!(r[0], 0.0);
        assert!((r[1] + 9.81 * 1f64.sin()).abs() < 1e-14, "{r:?}");
        let g = Matrix {
            rows: 2,
            cols: 1,
            data: vec![0.0, 1.0],
        };
        let (u, left) = holding_input(&[0.0, -9.81 * 1f64.sin()], &g);
        assert!((u[0] - 9.81 * 1f64.sin()).abs() < 1e-13 && left[1].abs() < 1e-13);
        // No input moves x1: the drift (1, 0) stays.
        let (u, left) = holding_input(&[1.0, 0.0], &g);
        assert!(
            u[0].abs() < 1e-14 && (left[0] - 1.0).abs() < 1e-14,
            "{u:?} {left:?}"
        );
        let d = drift(&mut m, &[1.0, 0.0], &[9.81 * 1f64.sin()]);
        let r = m.graph.eval_many(&d.residual, &|_| None).unwrap();
        assert!(r[1].abs() < 1e-14, "{r:?}");
        assert_eq!(m.graph.eval_many(&d.g[1], &|_| None).unwrap(), vec![1.0]);
    }

    #[test]
    fn input_dependent_jacobian_at_nonzero_input() {
        // ẋ = -x + x² u: A_c = -1 + 2 x* u*, B_c = x*².
        let mut m = model_of(
            quote!(
                state = [x],
                input = [u],
                f = [-x],
                g = [x.powi(2)],
                output = [x]
            ),
            quote!(
                struct S;
            ),
        );
        let lin = linearize(&mut m, &[2.0], &[0.5]);
        let (a, b) = lin.numeric(&m.graph, &[]).unwrap();
        assert_eq!(a.data, vec![-1.0 + 2.0 * 2.0 * 0.5]);
        assert_eq!(b.data, vec![4.0]);
    }
}
