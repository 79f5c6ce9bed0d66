//! Benchmark of the nonlinear MPC's real-time iteration on the pendulum (2.150) at N = 20, 40,
//! 80: the step split into integration + sensitivities (RK4 with its exact forward derivatives
//! along the horizon), condensing + factoring H (the rest of `prepare`), and the QP
//! (`feedback`), each the median over the run and as a ratio to the step of the linear MPC of the same size measured in the
//! same run (the linear MPC prestabilised: unstabilised, its H at N = 80 has cond 1.4e11 and
//! `linear_mpc` refuses it), around upright with |u| ≤ 5 from alternating perturbed states.
//!
//!     cargo run --release -p mpc-examples --example bench_nmpc

use mpc::__private::controller::nonlinear::{self, NmpcModel};
use mpc::SVector;
use std::hint::black_box;
use std::time::Instant;

macro_rules! pendulum {
    ($name:ident, $ctrl:ident, $lin:ident, $n:literal) => {
        #[mpc::control_affine(
                    state = [x1, x2], input = [u], f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0],
                    output = [x1], operating_point = [PI, 0.0],
                )]
        #[mpc::nonlinear_mpc(
                    sample_time = 0.05, horizon = $n, substeps = 2, q = [10.0, 1.0], r = [0.05],
                    terminal = riccati, u_min = [-5.0], u_max = [5.0],
                )]
        #[mpc::linear_mpc(
                    sample_time = 0.05, horizon = $n, q = diag(10.0, 1.0), r = [[0.05]],
                    terminal = riccati, u_min = [-5.0], u_max = [5.0], prestabilize = true,
                )]
        pub struct $name;
    };
}

pendulum!(P20, P20Nmpc, P20Mpc, 20);
pendulum!(P40, P40Nmpc, P40Mpc, 40);
pendulum!(P80, P80Nmpc, P80Mpc, 80);

/// Integration + sensitivities of one horizon along the controller's current guess.
fn integrate<M: NmpcModel<f64>>(m: &M, x0: &[f64; 2], u: &[f64]) -> f64 {
    let mut rk = [0.0; nonlinear::phi_work_len(2, 1)];
    let (mut x, mut xn, mut a, mut b) = (*x0, [0.0; 2], [0.0; 4], [0.0; 2]);
    for uk in u {
        nonlinear::phi(
            m,
            &x,
            &[*uk],
            0.05,
            2,
            &mut xn,
            Some((&mut a, &mut b)),
            &mut rk,
        );
        x = xn;
    }
    black_box(a[0] + b[0])
}

const REPS: usize = 400;
const PI: f64 = core::f64::consts::PI;

macro_rules! bench {
    ($name:ident, $ctrl:ident, $lin:ident, $n:literal) => {{
        let mut c = $ctrl::<f64>::new($name);
        let mut lin = $lin::new();
        let mut t: [Vec<f64>; 4] = Default::default();
        for k in 0..REPS {
            let d = if k % 2 == 0 { 0.3 } else { -0.25 };
            let x = SVector::<f64, 2>::new(PI + d, 0.0);
            let t0 = Instant::now();
            black_box(integrate(&$name, &[x[0], x[1]], c.u_seq()));
            let t1 = Instant::now();
            c.prepare().unwrap();
            let t2 = Instant::now();
            black_box(c.feedback(&x).unwrap());
            let t3 = Instant::now();
            black_box(lin.step(&[x[0], x[1]]).unwrap());
            let t4 = Instant::now();
            for (v, d) in t.iter_mut().zip([t1 - t0, t2 - t1, t3 - t2, t4 - t3]) {
                v.push(d.as_secs_f64());
            }
        }
        // Medians (the machine is shared; means are dominated by preemptions).
        let [t_int, t_prep, t_fb, t_lin] = t.map(|mut v| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        });
        let us = |t: f64| t * 1e6;
        let cond = (t_prep - t_int).max(0.0);
        println!(
            "nmpc bench N={} rti_step_us={:.2} integration_sens_us={:.2} condensing_us={:.2} qp_us={:.2} linear_mpc_us={:.3} ratio_rti={:.1} ratio_integration={:.1} ratio_condensing={:.1} ratio_qp={:.1}",
            $n,
            us(t_prep + t_fb),
            us(t_int),
            us(cond),
            us(t_fb),
            us(t_lin),
            (t_prep + t_fb) / t_lin,
            t_int / t_lin,
            cond / t_lin,
            t_fb / t_lin
        );
    }};
}

fn main() {
    bench!(P20, P20Nmpc, P20Mpc, 20);
    bench!(P40, P40Nmpc, P40Mpc, 40);
    bench!(P80, P80Nmpc, P80Mpc, 80);
}
