//! One controller and one law with `c_api`: the same file is the static library's content and,
//! in tests/c_api.rs, the Rust reference the C results are compared with.

/// The double integrator with input bounds (2.112), (2.115): entry points `di_*`.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    horizon = 20,
    u_min = [-1.0],
    u_max = [1.0],
    c_api = "di",
)]
pub struct DoubleIntegrator;

/// The seed's pendulum (2.150) with the law (2.153): entry points `pendulum_*`.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [0.0, 0.0],
    poles = [-2.0, -3.0],
    parameters = [m = 2.0, l = 0.5, g = 9.81],
    c_api = true,
)]
pub struct Pendulum {
    /// Mass.
    pub m: f64,
    /// Length.
    pub l: f64,
    /// Gravity.
    pub g: f64,
}

/// The double integrator measuring only its position, under an input disturbance: the
/// steady-state Kalman filter of the offset-free model feeds the MPC; entry points `kf_*`
/// (with `kf_step_output`).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    c = [[1.0, 0.0]],
    q = diag(1.0, 0.1),
    r = [[0.1]],
    horizon = 20,
    u_min = [-2.0],
    u_max = [2.0],
    y_ref = [0.5],
    offset_free = true,
    process_noise = [1e-6, 1e-4],
    measurement_noise = [1e-4],
    disturbance_noise = [1e-3],
    c_api = "kf",
)]
pub struct Measured;
