//! `#[nonlinear_mpc]`: SQP with a Gauss–Newton Hessian on the declared model, real-time
//! iterations and the converge mode. References: tests/fixtures/nmpc/nmpc_fixtures.json, the
//! optima of the same NLP (same RK4, same M) from CasADi + IPOPT (tests/fixtures/nmpc/gen_nmpc.py).

use mpc::__private::controller::nonlinear::{self, NmpcModel, NmpcStatus};
use mpc::SVector;

const PI: f64 = core::f64::consts::PI;

/// The pendulum (2.150) with m = l = 1, g = 9.81 and |u| ≤ 5 (below mgl).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    parameters = [m = 1.0, l = 1.0, g = 9.81],
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 20, substeps = 2,
    q = [10.0, 1.0], r = [0.1], x_ref = [3.141592653589793, 0.0],
    u_min = [-5.0], u_max = [5.0], tolerance = 1e-11, sqp_iterations = 300,
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

const PEND: Pendulum = Pendulum {
    m: 1.0,
    l: 1.0,
    g: 9.81,
};

/// A cart-pole (θ = 0 hanging, π upright), cart position bounded to |p| ≤ 0.4.
#[mpc::control_affine(
    state = [p, th, v, om], input = [f_u],
    f = [v, om,
         (mp * th.sin() * (l * om.powi(2) + g * th.cos())) / (mc + mp * th.sin().powi(2)),
         (-mp * l * om.powi(2) * th.cos() * th.sin() - (mc + mp) * g * th.sin()) / (l * (mc + mp * th.sin().powi(2)))],
    g = [0.0, 0.0, 1.0 / (mc + mp * th.sin().powi(2)), -th.cos() / (l * (mc + mp * th.sin().powi(2)))],
    output = [p],
    operating_point = [0.0, 3.141592653589793, 0.0, 0.0],
    allow_non_minimum_phase = true,
    parameters = [mc = 1.0, mp = 0.2, l = 0.5, g = 9.81],
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 25, substeps = 2,
    q = [2.0, 10.0, 0.1, 0.1], r = [0.01],
    u_min = [-8.0], u_max = [8.0], x_min = [-0.4, -f64::INFINITY, -f64::INFINITY, -f64::INFINITY],
    x_max = [0.4, f64::INFINITY, f64::INFINITY, f64::INFINITY], tolerance = 1e-11, sqp_iterations = 300,
)]
pub struct CartPole {
    pub mc: f64,
    pub mp: f64,
    pub l: f64,
    pub g: f64,
}

/// The pendulum with the input rate limited to |u_k − u_{k−1}| ≤ 1 per sample.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    parameters = [m = 1.0, l = 1.0, g = 9.81],
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 20, substeps = 2,
    q = [10.0, 1.0], r = [0.1], x_ref = [3.141592653589793, 0.0],
    u_min = [-5.0], u_max = [5.0], du_min = [-1.0], du_max = [1.0],
    tolerance = 1e-11, sqp_iterations = 300,
)]
pub struct PendulumRate {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

const PEND_RATE: PendulumRate = PendulumRate {
    m: 1.0,
    l: 1.0,
    g: 9.81,
};

/// The cart-pole with the track bound soft (penalty 1000, slack weight 100).
#[mpc::control_affine(
    state = [p, th, v, om], input = [f_u],
    f = [v, om,
         (mp * th.sin() * (l * om.powi(2) + g * th.cos())) / (mc + mp * th.sin().powi(2)),
         (-mp * l * om.powi(2) * th.cos() * th.sin() - (mc + mp) * g * th.sin()) / (l * (mc + mp * th.sin().powi(2)))],
    g = [0.0, 0.0, 1.0 / (mc + mp * th.sin().powi(2)), -th.cos() / (l * (mc + mp * th.sin().powi(2)))],
    output = [p],
    operating_point = [0.0, 3.141592653589793, 0.0, 0.0],
    allow_non_minimum_phase = true,
    parameters = [mc = 1.0, mp = 0.2, l = 0.5, g = 9.81],
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 25, substeps = 2,
    q = [2.0, 10.0, 0.1, 0.1], r = [0.01],
    u_min = [-8.0], u_max = [8.0], x_min = [-0.4, -f64::INFINITY, -f64::INFINITY, -f64::INFINITY],
    x_max = [0.4, f64::INFINITY, f64::INFINITY, f64::INFINITY], soft_penalty = 1000.0, soft_weight = 100.0,
    tolerance = 1e-11, sqp_iterations = 300,
)]
pub struct CartPoleSoft {
    pub mc: f64,
    pub mp: f64,
    pub l: f64,
    pub g: f64,
}

const CART_SOFT: CartPoleSoft = CartPoleSoft {
    mc: 1.0,
    mp: 0.2,
    l: 0.5,
    g: 9.81,
};

const CART: CartPole = CartPole {
    mc: 1.0,
    mp: 0.2,
    l: 0.5,
    g: 9.81,
};

fn fixtures() -> serde_json::Value {
    let text = include_str!("fixtures/nmpc/nmpc_fixtures.json");
    serde_json::from_str(text).unwrap()
}

fn problem(name: &str) -> serde_json::Value {
    fixtures()["problems"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap()
        .clone()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// ∂F/∂x, ∂F/∂u of the emitted `rhs_jac` against central differences of the emitted `rhs`.
fn check_jacobians<M: NmpcModel<f64>>(m: &M, x: &[f64], u: &[f64]) {
    let (nx, nu) = (x.len(), u.len());
    let (mut f, mut jx, mut ju) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
    m.rhs_jac(x, u, &mut f, &mut jx, &mut ju);
    let mut f2 = vec![0.0; nx];
    m.rhs(x, u, &mut f2);
    assert_eq!(f, f2);
    let h = 1e-6;
    for j in 0..nx + nu {
        let (mut xp, mut xm, mut up, mut um) = (x.to_vec(), x.to_vec(), u.to_vec(), u.to_vec());
        if j < nx {
            xp[j] += h;
            xm[j] -= h;
        } else {
            up[j - nx] += h;
            um[j - nx] -= h;
        }
        let (mut fp, mut fm) = (vec![0.0; nx], vec![0.0; nx]);
        m.rhs(&xp, &up, &mut fp);
        m.rhs(&xm, &um, &mut fm);
        for i in 0..nx {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let ex = if j < nx {
                jx[i * nx + j]
            } else {
                ju[i * nu + j - nx]
            };
            assert!(
                (fd - ex).abs() < 1e-6 * (1.0 + ex.abs()),
                "F ({i},{j}): fd {fd} vs {ex}"
            );
        }
    }
    // Φ's sensitivities (RK4 differentiated through its stages) against differences of Φ.
    let mut rk = vec![0.0; nonlinear::phi_work_len(nx, nu)];
    let (mut xn, mut a, mut b) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
    assert!(nonlinear::phi(
        m,
        x,
        u,
        0.05,
        2,
        &mut xn,
        Some((&mut a, &mut b)),
        &mut rk
    ));
    for j in 0..nx + nu {
        let (mut xp, mut xm, mut up, mut um) = (x.to_vec(), x.to_vec(), u.to_vec(), u.to_vec());
        if j < nx {
            xp[j] += h;
            xm[j] -= h;
        } else {
            up[j - nx] += h;
            um[j - nx] -= h;
        }
        let (mut pp, mut pm) = (vec![0.0; nx], vec![0.0; nx]);
        nonlinear::phi(m, &xp, &up, 0.05, 2, &mut pp, None, &mut rk);
        nonlinear::phi(m, &xm, &um, 0.05, 2, &mut pm, None, &mut rk);
        for i in 0..nx {
            let fd = (pp[i] - pm[i]) / (2.0 * h);
            let ex = if j < nx {
                a[i * nx + j]
            } else {
                b[i * nu + j - nx]
            };
            assert!(
                (fd - ex).abs() < 1e-7 * (1.0 + ex.abs()),
                "Φ ({i},{j}): fd {fd} vs {ex}"
            );
        }
    }
}

#[test]
fn nonlinear_jacobians_are_exact() {
    for x in [[0.3, -0.2], [2.5, 1.0], [-1.0, 4.0]] {
        check_jacobians(&PEND, &x, &[1.5]);
    }
    for x in [
        [0.1, 2.0, 0.5, -1.0],
        [-0.3, 3.5, -0.2, 2.0],
        [0.0, 0.2, 1.0, 0.0],
    ] {
        check_jacobians(&CART, &x, &[-3.0]);
    }
}

/// J(U) from x0 with the controller's own data, and its gradient by central differences.
fn cost_and_gradient<M: NmpcModel<f64>>(
    m: &M,
    d: &nonlinear::NmpcData<'_, f64>,
    x0: &[f64],
    u: &[f64],
) -> (f64, Vec<f64>, Vec<Vec<f64>>) {
    let n = d.dims.horizon;
    let nx = d.dims.nx;
    let mut xs = vec![0.0; (n + 1) * nx];
    let mut rk = vec![0.0; nonlinear::phi_work_len(nx, d.dims.nu)];
    let (c, _) = nonlinear::nlp_cost(m, d, x0, u, &mut xs, &mut rk);
    let traj = |u: &[f64], xs: &mut Vec<f64>, rk: &mut Vec<f64>| {
        let (c, _) = nonlinear::nlp_cost(m, d, x0, u, xs, rk);
        (c, xs.clone())
    };
    let h = 1e-6;
    let mut grad = Vec::new();
    let mut dx = Vec::new();
    for j in 0..u.len() {
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[j] += h;
        um[j] -= h;
        let (cp, xp) = traj(&up, &mut xs, &mut rk);
        let (cm, xm) = traj(&um, &mut xs, &mut rk);
        grad.push((cp - cm) / (2.0 * h));
        dx.push(
            xp.iter()
                .zip(&xm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect(),
        );
    }
    (c, grad, dx)
}

/// The rate rows active at U (gradients of c(U) ≤ 0), after checking that every rate limit
/// holds (u_{−1} = `u_prev`; stage 0 is free without it).
fn active_rates(
    d: &nonlinear::NmpcData<'_, f64>,
    u: &[f64],
    u_prev: Option<&[f64]>,
) -> Vec<Vec<f64>> {
    let nu = d.dims.nu;
    let mut active = Vec::new();
    for (i, &ui) in u.iter().enumerate() {
        let j = i % nu;
        let prev = if i >= nu {
            u[i - nu]
        } else if let Some(p) = u_prev {
            p[j]
        } else {
            continue;
        };
        let du = ui - prev;
        assert!(
            du <= d.du_max[j] + 1e-9 && du >= d.du_min[j] - 1e-9,
            "rate {du} at {i} outside [{}, {}]",
            d.du_min[j],
            d.du_max[j]
        );
        for (s, b) in [(1.0, d.du_max[j]), (-1.0, -d.du_min[j])] {
            if b < 1e30 && (s * du - b).abs() < 1e-9 {
                let mut e = vec![0.0; u.len()];
                e[i] = s;
                if i >= nu {
                    e[i - nu] = -s;
                }
                active.push(e);
            }
        }
    }
    active
}

/// min ‖Aμ − b‖ over μ ≥ 0 (Lawson–Hanson): the active gradients may be dependent (a rate
/// chain ending on an input limit), so the multipliers need not be unique.
fn nnls(
    a: &mpc::__private::nalgebra::DMatrix<f64>,
    b: &mpc::__private::nalgebra::DVector<f64>,
) -> Vec<f64> {
    use mpc::__private::nalgebra::{DMatrix, DVector};
    let n = a.ncols();
    let mut x = DVector::<f64>::zeros(n);
    let mut passive = vec![false; n];
    for _ in 0..3 * n + 10 {
        let w = a.transpose() * (b - a * &x);
        let Some((j, wj)) = (0..n)
            .filter(|&j| !passive[j])
            .map(|j| (j, w[j]))
            .max_by(|p, q| p.1.total_cmp(&q.1))
        else {
            break;
        };
        if wj <= 1e-12 * (1.0 + b.norm()) {
            break;
        }
        passive[j] = true;
        loop {
            let idx: Vec<usize> = (0..n).filter(|&j| passive[j]).collect();
            let ap = DMatrix::from_fn(a.nrows(), idx.len(), |r, c| a[(r, idx[c])]);
            let z = ap.clone().svd(true, true).solve(b, 1e-12).unwrap();
            if z.iter().all(|v| *v > 0.0) {
                for (c, &j) in idx.iter().enumerate() {
                    x[j] = z[c];
                }
                break;
            }
            let mut alpha = 1.0f64;
            for (c, &j) in idx.iter().enumerate() {
                if z[c] <= 0.0 {
                    alpha = alpha.min(x[j] / (x[j] - z[c]));
                }
            }
            for (c, &j) in idx.iter().enumerate() {
                x[j] += alpha * (z[c] - x[j]);
                if x[j] <= 1e-15 {
                    x[j] = 0.0;
                    passive[j] = false;
                }
            }
        }
    }
    x.iter().copied().collect()
}

/// The KKT conditions of U for the NLP, with the gradients by differences of the simulation:
/// ∇J + Σ μ_i ∇c_i = 0 over the active input limits, rate limits and state bounds, μ ≥ 0
/// (multipliers by least squares on the active set), every constraint met.
fn check_kkt<M: NmpcModel<f64>>(
    m: &M,
    d: &nonlinear::NmpcData<'_, f64>,
    x0: &[f64],
    u: &[f64],
    u_prev: Option<&[f64]>,
) {
    let (nx, nu, n) = (d.dims.nx, d.dims.nu, d.dims.horizon);
    let (_, grad, dx) = cost_and_gradient(m, d, x0, u);
    let mut xs = vec![0.0; (n + 1) * nx];
    let mut rk = vec![0.0; nonlinear::phi_work_len(nx, nu)];
    let (_, viol) = nonlinear::nlp_cost(m, d, x0, u, &mut xs, &mut rk);
    assert!(viol <= 1e-8, "state bound violated by {viol}");
    // Active constraints as gradients of c(U) ≤ 0.
    let mut active: Vec<Vec<f64>> = Vec::new();
    for (i, &ui) in u.iter().enumerate() {
        let j = i % nu;
        assert!(ui >= d.u_min[j] - 1e-12 && ui <= d.u_max[j] + 1e-12);
        let mut e = vec![0.0; u.len()];
        if (ui - d.u_max[j]).abs() < 1e-9 {
            e[i] = 1.0;
            active.push(e);
        } else if (ui - d.u_min[j]).abs() < 1e-9 {
            e[i] = -1.0;
            active.push(e);
        }
    }
    active.extend(active_rates(d, u, u_prev));
    for k in 1..=n {
        for (b, &i) in d.xb_index.iter().enumerate() {
            let s = d.xb_sign[b];
            if (s * xs[k * nx + i] - d.xb_bound[b]).abs() < 1e-7 {
                active.push((0..u.len()).map(|j| s * dx[j][k * nx + i]).collect());
            }
        }
    }
    // Least squares for μ: min ‖∇J + Aᵀμ‖.
    let na = active.len();
    let scale = 1.0 + grad.iter().fold(0.0f64, |a, g| a.max(g.abs()));
    let mu = if na == 0 {
        Vec::new()
    } else {
        use mpc::nalgebra::{DMatrix, DVector};
        let a = DMatrix::from_fn(u.len(), na, |r, c| active[c][r]);
        let g = DVector::from_vec(grad.clone());
        nnls(&a, &(-g))
    };
    for (c, m) in mu.iter().enumerate() {
        assert!(*m >= -1e-5 * scale, "multiplier {c} = {m} < 0");
    }
    for r in 0..u.len() {
        let res = grad[r] + (0..na).map(|c| mu[c] * active[c][r]).sum::<f64>();
        assert!(
            res.abs() < 1e-5 * scale,
            "stationarity residual {res} at {r} (scale {scale})"
        );
    }
}

/// A KKT check of a solution, bound to its problem and x(t).
type Kkt = Box<dyn Fn(&[f64])>;

fn compare_with_ipopt<M, F>(name: &str, model: &M, mut solve: F)
where
    M: NmpcModel<f64>,
    F: FnMut(&[f64], &serde_json::Value) -> (Vec<f64>, NmpcStatus, f64, Kkt),
{
    let p = problem(name);
    for case in p["cases"].as_array().unwrap() {
        let x0 = floats(&case["x0"]);
        let want = floats(&case["u"]);
        let (got, status, cost, kkt) = solve(&x0, case);
        assert_eq!(status, NmpcStatus::Converged, "{name} at {x0:?}");
        let err = got
            .iter()
            .zip(&want)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-6, "{name} at {x0:?}: max |U − U_ipopt| = {err:e}");
        let c_ref = case["cost"].as_f64().unwrap();
        assert!(
            (cost - c_ref).abs() < 1e-6 * (1.0 + c_ref),
            "{name}: cost {cost} vs {c_ref}"
        );
        kkt(&got);
        let _ = model;
    }
}

#[test]
fn nonlinear_converge_mode_matches_ipopt_and_satisfies_kkt_pendulum() {
    compare_with_ipopt("pendulum", &PEND, |x0, _| {
        let mut c = PendulumNmpc::<f64>::new(PEND);
        let s = c.solve(&SVector::<f64, 2>::from_column_slice(x0)).unwrap();
        let u = c.u_seq().to_vec();
        let cost = s.info.cost.unwrap();
        let x0 = x0.to_vec();
        let kkt: Kkt = Box::new(move |u| {
            let mut c = PendulumNmpc::<f64>::new(PEND);
            let v = c.view();
            check_kkt(v.model, &v.data, &x0, u, None);
        });
        (u, s.info.status, cost, kkt)
    });
}

#[test]
fn nonlinear_converge_mode_matches_ipopt_and_satisfies_kkt_cart_pole() {
    compare_with_ipopt("cart_pole", &CART, |x0, _| {
        let mut c = CartPoleNmpc::<f64>::new(CART);
        let s = c.solve(&SVector::<f64, 4>::from_column_slice(x0)).unwrap();
        let u = c.u_seq().to_vec();
        let cost = s.info.cost.unwrap();
        let x0 = x0.to_vec();
        let kkt: Kkt = Box::new(move |u| {
            let mut c = CartPoleNmpc::<f64>::new(CART);
            let v = c.view();
            check_kkt(v.model, &v.data, &x0, u, None);
        });
        (u, s.info.status, cost, kkt)
    });
}

/// The plant: the same RK4 (M = 2) as the prediction, through the emitted model.
fn plant<M: NmpcModel<f64>>(m: &M, x: &[f64], u: &[f64]) -> Vec<f64> {
    let mut rk = vec![0.0; nonlinear::phi_work_len(x.len(), u.len())];
    let mut xn = vec![0.0; x.len()];
    assert!(nonlinear::phi(m, x, u, 0.05, 2, &mut xn, None, &mut rk));
    xn
}

#[test]
fn nonlinear_rti_closed_loop_reaches_upright_within_the_limits() {
    let mut c = PendulumNmpc::<f64>::new(PEND);
    // |u| ≤ 5 holds the pendulum up to |θ − π| ≈ 0.53 (mgl sin(0.53) = 5).
    let mut x = vec![PI - 0.45, 0.0];
    for _ in 0..100 {
        let s = c.step(&SVector::<f64, 2>::from_column_slice(&x)).unwrap();
        assert_eq!(s.info.status, NmpcStatus::Iterated);
        assert!(s.u[0] >= -5.0 && s.u[0] <= 5.0, "{}", s.u[0]);
        x = plant(&PEND, &x, &s.u);
    }
    assert!((x[0] - PI).abs() < 1e-3 && x[1].abs() < 1e-3, "{x:?}");
    // Split phases give the same input as `step`.
    let mut a = PendulumNmpc::<f64>::new(PEND);
    let mut b = PendulumNmpc::<f64>::new(PEND);
    let mut x = vec![PI + 0.5, -1.0];
    for _ in 0..10 {
        let xs = SVector::<f64, 2>::from_column_slice(&x);
        let sa = a.step(&xs).unwrap();
        b.prepare().unwrap();
        let sb = b.feedback(&xs).unwrap();
        assert_eq!(sa.u, sb.u);
        x = plant(&PEND, &x, &sa.u);
    }
}

#[test]
fn nonlinear_rti_respects_the_track_bound_of_the_cart_pole() {
    let mut c = CartPoleNmpc::<f64>::new(CART);
    let mut x = vec![0.3, PI + 0.3, 0.8, 0.0];
    let mut worst = 0.0f64;
    for _ in 0..120 {
        let s = c.step(&SVector::<f64, 4>::from_column_slice(&x)).unwrap();
        assert!(s.info.status.is_ok(), "{:?}", s.info.status);
        assert!(s.u[0].abs() <= 8.0);
        x = plant(&CART, &x, &s.u);
        worst = worst.max(x[0].abs() - 0.4);
    }
    // RTI meets the linearised bound; the nonlinear one to within the linearisation error.
    assert!(worst < 1e-3, "track bound exceeded by {worst}");
    assert!((x[1] - PI).abs() < 1e-2 && x[0].abs() < 1e-2, "{x:?}");
}

#[test]
fn nonlinear_non_finite_data_is_an_error_not_a_number() {
    let mut c = PendulumNmpc::<f64>::new(PEND);
    let e = c.step(&SVector::<f64, 2>::new(f64::NAN, 0.0)).unwrap_err();
    assert_eq!(e, nonlinear::NmpcError::NonFiniteState(0));
    let e = c
        .solve(&SVector::<f64, 2>::new(0.0, f64::INFINITY))
        .unwrap_err();
    assert_eq!(e, nonlinear::NmpcError::NonFiniteState(1));
    let e = c
        .set_reference(
            &SVector::<f64, 2>::new(f64::NAN, 0.0),
            &SVector::<f64, 1>::new(0.0),
        )
        .unwrap_err();
    assert_eq!(e, nonlinear::NmpcError::NonFiniteReference(0));
    let e = c
        .set_previous_input(&SVector::<f64, 1>::new(f64::NAN))
        .unwrap_err();
    assert_eq!(e, nonlinear::NmpcError::NonFiniteReference(0));
    // A parameter that makes the model blow up: an error at the stage, never a NaN input.
    let mut bad = PendulumNmpc::<f64>::new(Pendulum {
        m: 0.0,
        l: 1.0,
        g: 9.81,
    });
    let r = bad.solve(&SVector::<f64, 2>::new(0.1, 0.0));
    assert!(
        matches!(r, Err(nonlinear::NmpcError::NonFiniteModel(_))),
        "{r:?}"
    );
}

#[test]
fn nonlinear_f32_controller_tracks_the_f64_one() {
    let mut c32 = PendulumNmpc::<f32>::new(PEND);
    let mut c64 = PendulumNmpc::<f64>::new(PEND);
    let s32 = c32
        .solve(&SVector::<f32, 2>::new(PI as f32 + 0.5, -1.0))
        .unwrap();
    let s64 = c64.solve(&SVector::<f64, 2>::new(PI + 0.5, -1.0)).unwrap();
    assert_eq!(s32.info.status, NmpcStatus::Converged);
    assert!(
        (s32.u[0] as f64 - s64.u[0]).abs() < 1e-3,
        "{} vs {}",
        s32.u[0],
        s64.u[0]
    );
}

#[test]
fn nonlinear_rate_bounds_converge_mode_matches_ipopt_and_satisfies_kkt() {
    compare_with_ipopt("pendulum_rate", &PEND_RATE, |x0, case| {
        let u_prev = floats(&case["u_prev"]);
        let mut c = PendulumRateNmpc::<f64>::new(PEND_RATE);
        c.set_previous_input(&SVector::<f64, 1>::from_column_slice(&u_prev))
            .unwrap();
        let s = c.solve(&SVector::<f64, 2>::from_column_slice(x0)).unwrap();
        let u = c.u_seq().to_vec();
        // The first input moves by at most du_max from u_{−1}.
        assert!(
            (s.u[0] - u_prev[0]).abs() <= 1.0 + 1e-9,
            "{} from {u_prev:?}",
            s.u[0]
        );
        let cost = s.info.cost.unwrap();
        let x0 = x0.to_vec();
        let kkt: Kkt = Box::new(move |u| {
            let mut c = PendulumRateNmpc::<f64>::new(PEND_RATE);
            let v = c.view();
            check_kkt(v.model, &v.data, &x0, u, Some(&u_prev));
        });
        (u, s.info.status, cost, kkt)
    });
}

/// Every answer of the RTI loop and of the converge mode meets |u_k − u_{k−1}| ≤ 1 over the
/// whole planned sequence, the applied input included (u_{−1} = the input applied last).
#[test]
fn nonlinear_rate_bounds_hold_along_closed_loops() {
    for converge in [false, true] {
        let mut c = PendulumRateNmpc::<f64>::new(PEND_RATE);
        let mut x = vec![PI - 0.45, 0.0];
        let mut u_prev = 0.0;
        c.set_previous_input(&SVector::<f64, 1>::new(u_prev))
            .unwrap();
        let mut worst_first = 0.0f64;
        for _ in 0..200 {
            let xs = SVector::<f64, 2>::from_column_slice(&x);
            let s = if converge { c.solve(&xs) } else { c.step(&xs) }.unwrap();
            let want = if converge {
                NmpcStatus::Converged
            } else {
                NmpcStatus::Iterated
            };
            assert_eq!(s.info.status, want);
            assert!(s.u[0].abs() <= 5.0);
            worst_first = worst_first.max((s.u[0] - u_prev).abs());
            let v = c.view();
            let _ = active_rates(&v.data, v.u_seq(), Some(&[u_prev]));
            u_prev = s.u[0];
            x = plant(&PEND_RATE, &x, &s.u);
        }
        assert!(worst_first <= 1.0 + 1e-9, "first-input rate {worst_first}");
        // The limit binds at the start (the unconstrained answer jumps to u_max).
        assert!(
            worst_first >= 1.0 - 1e-9,
            "rate limit never active: {worst_first}"
        );
        assert!((x[0] - PI).abs() < 1e-3 && x[1].abs() < 1e-3, "{x:?}");
    }
    // Without the rate rows the same start jumps by more than 1.
    let mut c = PendulumNmpc::<f64>::new(PEND);
    let s = c.step(&SVector::<f64, 2>::new(PI - 0.45, 0.0)).unwrap();
    assert!(s.u[0].abs() > 1.0, "{}", s.u[0]);
}

#[test]
fn nonlinear_soft_state_bounds_converge_mode_matches_ipopt() {
    compare_with_ipopt("cart_pole_soft", &CART_SOFT, |x0, case| {
        let want_slack = floats(&case["slack"]);
        let mut c = CartPoleSoftNmpc::<f64>::new(CART_SOFT);
        let s = c.solve(&SVector::<f64, 4>::from_column_slice(x0)).unwrap();
        let u = c.u_seq().to_vec();
        let max_want = want_slack.iter().fold(0.0f64, |m, e| m.max(*e));
        assert!(
            (s.info.max_slack - max_want).abs() < 1e-6,
            "max slack {} vs IPOPT {max_want}",
            s.info.max_slack
        );
        let cost = s.info.cost.unwrap();
        let kkt: Kkt = Box::new(|_| {});
        (u, s.info.status, cost, kkt)
    });
}

/// Where the hard track bound cannot be met, the hard controller fails (RTI: the QP is
/// infeasible; converge mode: not `Converged`) and the soft one returns a solution with the
/// slack it needed.
#[test]
fn nonlinear_soft_state_bounds_give_a_solution_where_hard_ones_are_infeasible() {
    // Near the track's end moving out at 1 m/s: no force within 8 N keeps p_1 ≤ 0.4.
    let x0 = SVector::<f64, 4>::new(0.35, PI + 0.1, 1.0, 0.0);
    let mut hard = CartPoleNmpc::<f64>::new(CART);
    let h = hard.step(&x0).unwrap();
    assert!(
        matches!(h.info.status, NmpcStatus::QpFailed(_)),
        "{:?}",
        h.info.status
    );
    let mut hard = CartPoleNmpc::<f64>::new(CART);
    let h = hard.solve(&x0).unwrap();
    assert_ne!(h.info.status, NmpcStatus::Converged);
    let mut soft = CartPoleSoftNmpc::<f64>::new(CART_SOFT);
    let r = soft.step(&x0).unwrap();
    assert_eq!(r.info.status, NmpcStatus::Iterated);
    assert!(r.info.max_slack > 1e-3, "{:?}", r.info);
    let mut soft = CartPoleSoftNmpc::<f64>::new(CART_SOFT);
    let s = soft.solve(&x0).unwrap();
    assert_eq!(s.info.status, NmpcStatus::Converged);
    assert!(
        s.info.max_slack > 1e-3 && s.u[0].abs() <= 8.0,
        "{:?}",
        s.info
    );
    // A closed loop from there: every step solved, the violation shrinks to zero. (With this
    // penalty, starts further out can stay outside: returning needs the non-minimum-phase
    // move outward first, which the exact penalty prices above the stage cost of p.)
    let mut x = x0.as_slice().to_vec();
    let mut soft = CartPoleSoftNmpc::<f64>::new(CART_SOFT);
    let mut last_slack = f64::INFINITY;
    for k in 0..150 {
        let r = soft
            .step(&SVector::<f64, 4>::from_column_slice(&x))
            .unwrap();
        assert_eq!(r.info.status, NmpcStatus::Iterated, "step {k}");
        last_slack = r.info.max_slack;
        x = plant(&CART_SOFT, &x, &r.u);
    }
    assert!(last_slack < 1e-9, "slack {last_slack} at the end");
    assert!((x[1] - PI).abs() < 1e-2 && x[0].abs() < 1e-2, "{x:?}");
}

/// The swing-up of examples/nmpc_cart_pole.rs: N = 40, Riccati terminal weight, track ±0.5 m.
macro_rules! swing_up_cart_pole {
    ($name:ident $(, $key:ident = $val:expr)*) => {
        #[mpc::control_affine(
            state = [p, th, v, om], input = [f_u],
            f = [v, om,
                 (0.2 * th.sin() * (0.5 * om.powi(2) + 9.81 * th.cos())) / (1.0 + 0.2 * th.sin().powi(2)),
                 (-0.2 * 0.5 * om.powi(2) * th.cos() * th.sin() - 1.2 * 9.81 * th.sin()) / (0.5 * (1.0 + 0.2 * th.sin().powi(2)))],
            g = [0.0, 0.0, 1.0 / (1.0 + 0.2 * th.sin().powi(2)), -th.cos() / (0.5 * (1.0 + 0.2 * th.sin().powi(2)))],
            output = [p],
            operating_point = [0.0, 3.141592653589793, 0.0, 0.0],
            allow_non_minimum_phase = true,
        )]
        #[mpc::nonlinear_mpc(
            sample_time = 0.05, horizon = 40, substeps = 2,
            q = [5.0, 10.0, 0.1, 0.1], r = [0.01], terminal = riccati,
            u_min = [-8.0], u_max = [8.0],
            x_min = [-0.5, -f64::INFINITY, -f64::INFINITY, -f64::INFINITY],
            x_max = [0.5, f64::INFINITY, f64::INFINITY, f64::INFINITY]
            $(, $key = $val)*
        )]
        pub struct $name;
    };
}
swing_up_cart_pole!(SwingHard);
swing_up_cart_pole!(SwingSoft, soft_penalty = 1e4, soft_weight = 1e4);

/// RK4 of the swing-up model with `m` substeps per sample.
fn swing_plant<M: NmpcModel<f64>>(model: &M, x: &[f64], u: &[f64], m: usize) -> Vec<f64> {
    let mut rk = vec![0.0; nonlinear::phi_work_len(4, 1)];
    let mut xn = vec![0.0; 4];
    assert!(nonlinear::phi(model, x, u, 0.05, m, &mut xn, None, &mut rk));
    xn
}

/// 200 RTI steps from hanging at rest: (steps not solved, largest slack, max track excess, x_N).
fn swing_up(
    mut step: impl FnMut(&[f64]) -> nonlinear::NmpcStep<f64, 1>,
    plant_substeps: usize,
) -> (usize, f64, f64, Vec<f64>) {
    let mut x = vec![0.0; 4];
    let (mut failed, mut slack, mut excess) = (0, 0.0f64, 0.0f64);
    for _ in 0..200 {
        let s = step(&x);
        match s.info.status {
            NmpcStatus::Iterated => {}
            NmpcStatus::QpFailed(mpc::qp::QpStatus::PrimalInfeasible) => failed += 1,
            other => panic!("{other:?}"),
        }
        assert!(s.u[0].abs() <= 8.0);
        slack = slack.max(s.info.max_slack);
        x = swing_plant(&SwingHard, &x, &s.u, plant_substeps);
        excess = excess.max(x[0].abs() - 0.5);
    }
    (failed, slack, excess, x)
}

/// The cause of the hard-bound example's failed steps: the plant/prediction mismatch (plant 10
/// RK4 substeps, prediction 2) while the plan rides the track bound under full braking makes the
/// linearised bound infeasible (none fails with the plant equal to the prediction); the soft
/// bound solves every step with a slack of that mismatch's size, and the same swing-up.
#[test]
fn nonlinear_cart_pole_swing_up_failed_qps_are_the_model_mismatch_and_soft_bounds_remove_them() {
    let mut hard = SwingHardNmpc::<f64>::new(SwingHard);
    let (failed, _, excess, x) = swing_up(
        |x| hard.step(&SVector::<f64, 4>::from_column_slice(x)).unwrap(),
        10,
    );
    assert!((1..=20).contains(&failed), "{failed} steps failed");
    assert!(excess < 1e-5, "{excess}");
    assert!((x[1] - PI).abs() < 1e-2 && x[0].abs() < 1e-2, "{x:?}");
    let mut matched = SwingHardNmpc::<f64>::new(SwingHard);
    let (failed, _, excess, _) = swing_up(
        |x| {
            matched
                .step(&SVector::<f64, 4>::from_column_slice(x))
                .unwrap()
        },
        2,
    );
    assert_eq!(failed, 0);
    assert!(excess < 1e-9, "{excess}");
    let mut soft = SwingSoftNmpc::<f64>::new(SwingSoft);
    let (failed, slack, excess, x) = swing_up(
        |x| soft.step(&SVector::<f64, 4>::from_column_slice(x)).unwrap(),
        10,
    );
    assert_eq!(failed, 0);
    assert!(slack > 0.0 && slack < 1e-5, "largest slack {slack}");
    assert!(excess < 1e-5, "{excess}");
    assert!((x[1] - PI).abs() < 1e-2 && x[0].abs() < 1e-2, "{x:?}");
}

/// The rate rows and the slacks in f32: the same answers as f64 to f32 accuracy.
#[test]
fn nonlinear_f32_rate_and_soft_bounds_track_f64() {
    let mut c32 = PendulumRateNmpc::<f32>::new(PEND_RATE);
    let mut c64 = PendulumRateNmpc::<f64>::new(PEND_RATE);
    let (mut x, mut prev) = (vec![PI - 0.45, 0.0], 0.0f32);
    c32.set_previous_input(&SVector::<f32, 1>::new(0.0))
        .unwrap();
    c64.set_previous_input(&SVector::<f64, 1>::new(0.0))
        .unwrap();
    for _ in 0..40 {
        let s32 = c32
            .step(&SVector::<f32, 2>::new(x[0] as f32, x[1] as f32))
            .unwrap();
        let s64 = c64.step(&SVector::<f64, 2>::from_column_slice(&x)).unwrap();
        assert_eq!(s32.info.status, NmpcStatus::Iterated);
        assert!(
            (s32.u[0] - prev).abs() <= 1.0 + 1e-5,
            "{} from {prev}",
            s32.u[0]
        );
        assert!((s32.u[0] as f64 - s64.u[0]).abs() < 1e-3);
        prev = s32.u[0];
        x = plant(&PEND_RATE, &x, &s64.u);
    }
    let x0 = [0.35, PI + 0.1, 1.0, 0.0];
    let mut s32 = CartPoleSoftNmpc::<f32>::new(CART_SOFT);
    let mut s64 = CartPoleSoftNmpc::<f64>::new(CART_SOFT);
    let a = s32
        .step(&SVector::<f32, 4>::from_iterator(
            x0.iter().map(|v| *v as f32),
        ))
        .unwrap();
    let b = s64
        .step(&SVector::<f64, 4>::from_column_slice(&x0))
        .unwrap();
    assert_eq!(a.info.status, NmpcStatus::Iterated);
    assert!(
        (a.info.max_slack as f64 - b.info.max_slack).abs() < 1e-3 * (1.0 + b.info.max_slack),
        "{} vs {}",
        a.info.max_slack,
        b.info.max_slack
    );
}
