//! The fixture's five systems declared with `#[control_affine]` (the two-link arm twice: general
//! form with the fixture's f, g, and mechanical form with its M, C, g), shared by the feedback tests.
#![allow(dead_code, non_snake_case)]

/// (2.162), output (2.165).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x1.powi(2) + x2, x1],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [0.0, 0.0],
    expect_relative_degree = 2,
    poles = [-1.0, -2.0],
    self_check = true,
)]
pub struct PredatorPrey;

/// (2.150).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [0.0, 0.0],
    poles = [-2.0, -3.0],
    parameters = [m = 2.0, l = 0.5, g = 9.81],
    self_check = true,
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

/// (2.146) with n = 3.
#[mpc::control_affine(
    state = [x1, x2, x3], input = [u],
    f = [x2, x3, -a0 * x1 - a1 * x2 - a2 * x3],
    g = [0.0, 0.0, 1.0],
    output = [x1],
    poles = [-1.0, (-1.0, 1.0)],
)]
pub struct Companion3 {
    pub a0: f64,
    pub a1: f64,
    pub a2: f64,
}

/// Ball and beam: relative degree 3 of 4, decoupling L_g L_f² h = 2B x1 x4, singular at every
/// equilibrium, so the zero dynamics cannot be checked there and are accepted explicitly.
#[mpc::control_affine(
    state = [x1, x2, x3, x4], input = [u],
    f = [x2, B * (x1 * x4.powi(2) - G * x3.sin()), x4, 0.0],
    g = [0.0, 0.0, 0.0, 1.0],
    output = [x1],
    expect_relative_degree = 3,
    allow_non_minimum_phase = true,
)]
pub struct BallBeam {
    pub B: f64,
    pub G: f64,
}

/// The two-link arm in the general form, f and g as the fixture gives them (M⁻¹ expanded).
#[mpc::control_affine(
    state = [q1, q2, v1, v2], input = [t1, t2],
    f = [ v1,
 v2,
 -(-18*l1*cos(q2) - 12*l2)*(gg*l2*m2*cos(q1 + q2)/2 + l1*l2*m2*v1.powi(2)*sin(q2)/2)/(4*l1.powi(2)*l2*m1 - 9*l1.powi(2)*l2*m2*cos(q2).powi(2) + 12*l1.powi(2)*l2*m2) - 12*(gg*l2*m2*cos(q1 + q2)/2 + gg*(l1*m1/2 + l1*m2)*cos(q1) - l1*l2*m2*v1*v2*sin(q2)/2 - l1*l2*m2*v2*(v1 + v2)*sin(q2)/2)/(4*l1.powi(2)*m1 - 9*l1.powi(2)*m2*cos(q2).powi(2) + 12*l1.powi(2)*m2),
 -(-18*l1*cos(q2) - 12*l2)*(gg*l2*m2*cos(q1 + q2)/2 + gg*(l1*m1/2 + l1*m2)*cos(q1) - l1*l2*m2*v1*v2*sin(q2)/2 - l1*l2*m2*v2*(v1 + v2)*sin(q2)/2)/(4*l1.powi(2)*l2*m1 - 9*l1.powi(2)*l2*m2*cos(q2).powi(2) + 12*l1.powi(2)*l2*m2) - (gg*l2*m2*cos(q1 + q2)/2 + l1*l2*m2*v1.powi(2)*sin(q2)/2)*(12*l1.powi(2)*m1 + 36*l1.powi(2)*m2 + 36*l1*l2*m2*cos(q2) + 12*l2.powi(2)*m2)/(4*l1.powi(2)*l2.powi(2)*m1*m2 - 9*l1.powi(2)*l2.powi(2)*m2.powi(2)*cos(q2).powi(2) + 12*l1.powi(2)*l2.powi(2)*m2.powi(2)) ],
    g = [[0, 0],
 [0, 0],
 [12/(4*l1.powi(2)*m1 - 9*l1.powi(2)*m2*cos(q2).powi(2) + 12*l1.powi(2)*m2), (-18*l1*cos(q2) - 12*l2)/(4*l1.powi(2)*l2*m1 - 9*l1.powi(2)*l2*m2*cos(q2).powi(2) + 12*l1.powi(2)*l2*m2)],
 [(-18*l1*cos(q2) - 12*l2)/(4*l1.powi(2)*l2*m1 - 9*l1.powi(2)*l2*m2*cos(q2).powi(2) + 12*l1.powi(2)*l2*m2), (12*l1.powi(2)*m1 + 36*l1.powi(2)*m2 + 36*l1*l2*m2*cos(q2) + 12*l2.powi(2)*m2)/(4*l1.powi(2)*l2.powi(2)*m1*m2 - 9*l1.powi(2)*l2.powi(2)*m2.powi(2)*cos(q2).powi(2) + 12*l1.powi(2)*l2.powi(2)*m2.powi(2))] ],
    output = [q1, q2],
    poles = [-3.0, -4.0],
    parameters = [m1 = 1.0, m2 = 0.8, l1 = 0.6, l2 = 0.4, gg = 9.81],
    self_check = true,
)]
pub struct TwoLinkArm {
    pub m1: f64,
    pub m2: f64,
    pub l1: f64,
    pub l2: f64,
    pub gg: f64,
}

/// The two-link arm in mechanical form M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (2.154).
#[mpc::control_affine(
    position = [q1, q2], velocity = [v1, v2], input = [t1, t2],
    mass = [[l1.powi(2)*m1/3 + l2.powi(2)*m2/12 + m2*(l1.powi(2) + l1*l2*cos(q2) + l2.powi(2)/4), l2.powi(2)*m2/12 + m2*(l1*l2*cos(q2)/2 + l2.powi(2)/4)], [l2.powi(2)*m2/12 + m2*(l1*l2*cos(q2)/2 + l2.powi(2)/4), l2.powi(2)*m2/3]],
    coriolis = [[-l1*l2*m2*v2*sin(q2)/2, -l1*l2*m2*(v1 + v2)*sin(q2)/2], [l1*l2*m2*v1*sin(q2)/2, 0]],
    gravity = [gg*l2*m2*cos(q1 + q2)/2 + gg*(l1*m1/2 + l1*m2)*cos(q1), gg*l2*m2*cos(q1 + q2)/2],
    poles = [-3.0, -4.0],
    parameters = [m1 = 1.0, m2 = 0.8, l1 = 0.6, l2 = 0.4, gg = 9.81],
    self_check = true,
)]
pub struct TwoLinkArmMechanical {
    pub m1: f64,
    pub m2: f64,
    pub l1: f64,
    pub l2: f64,
    pub gg: f64,
}

pub const ARM: TwoLinkArm = TwoLinkArm {
    m1: 1.0,
    m2: 0.8,
    l1: 0.6,
    l2: 0.4,
    gg: 9.81,
};
pub const ARM_MECH: TwoLinkArmMechanical = TwoLinkArmMechanical {
    m1: 1.0,
    m2: 0.8,
    l1: 0.6,
    l2: 0.4,
    gg: 9.81,
};
pub const PENDULUM: Pendulum = Pendulum {
    m: 2.0,
    l: 0.5,
    g: 9.81,
};
pub const COMPANION: Companion3 = Companion3 {
    a0: 2.0,
    a1: 3.0,
    a2: 0.5,
};
pub const BALL_BEAM: BallBeam = BallBeam { B: 0.7143, G: 9.81 };
