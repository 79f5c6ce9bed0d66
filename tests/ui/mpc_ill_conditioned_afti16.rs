// AFTI-16 (open-loop unstable) at N = 50: cond(H) is far too large without prestabilisation.
#[mpc::linear_mpc(
    a_c = [[-0.0151, -60.5651, 0.0, -32.174], [-0.0001, -1.3411, 0.9929, 0.0], [0.00018, 43.2541, -0.86939, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b_c = [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0.0, 0.0]],
    sample_time = 0.05,
    q = diag(1e-6, 10.000001, 1e-6, 10.000001), r = diag(0.01, 0.01), p = diag(1e-6, 10.000001, 1e-6, 10.000001),
    horizon = 50, u_min = [-25.0, -25.0], u_max = [25.0, 25.0],
)]
pub struct Afti16;

fn main() {}
