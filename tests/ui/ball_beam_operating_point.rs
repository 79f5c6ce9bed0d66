// Ball and beam at the origin: L_g L_f² h = 2 B x1 x4 vanishes at the declared operating point.
#[mpc::control_affine(
    state = [x1, x2, x3, x4], input = [u],
    f = [x2, b * (x1 * x4.powi(2) - gg * x3.sin()), x4, 0.0],
    g = [0.0, 0.0, 0.0, 1.0],
    output = [x1],
    operating_point = [0.0, 0.0, 0.0, 0.0],
)]
pub struct BallBeam {
    pub b: f64,
    pub gg: f64,
}

fn main() {}
