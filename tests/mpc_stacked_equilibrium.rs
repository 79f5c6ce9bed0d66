//! `#[linear_mpc]` stacked under `#[control_affine]` at an operating point that is not the
//! origin: the MPC is compiled from the linearisation at (x*, u*), so u* must hold x*. With the
//! input the compiler suggests when it refuses `operating_input` omitted (tests/ui/
//! mpc_stacked_not_equilibrium.rs), the loop on the nonlinear plant settles at x*.

/// The pendulum (2.150) held at 1 rad: u* = 9.81 sin 1.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [1.0, 0.0],
    operating_input = [8.254830360965467],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30, u_min = [-20.0], u_max = [20.0])]
pub struct Held;

fn rk4(x: [f64; 2], u: f64, h: f64) -> [f64; 2] {
    let f = |x: [f64; 2]| [x[1], -9.81 * x[0].sin() + u];
    let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
    let k1 = f(x);
    let k2 = f(add(x, k1, h / 2.0));
    let k3 = f(add(x, k2, h / 2.0));
    let k4 = f(add(x, k3, h));
    [
        x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}

#[test]
fn the_suggested_operating_input_holds_the_pendulum_at_one_radian() {
    let mut c = HeldMpc::new();
    let mut x = [0.7, 0.0];
    let mut u = 0.0;
    for _ in 0..400 {
        let s = c.step(&x).unwrap();
        assert!(s.status.is_solved(), "{:?}", s.status);
        u = s.u[0];
        // Input held over the sample, integrated finely.
        for _ in 0..10 {
            x = rk4(x, u, 0.005);
        }
    }
    assert!((x[0] - 1.0).abs() < 1e-6, "settles at {:?}", x);
    assert!((u - 9.81 * 1f64.sin()).abs() < 1e-5, "u = {u}");
}
