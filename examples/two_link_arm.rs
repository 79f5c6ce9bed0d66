//! The fixture's two-link arm (state q1, q2, v1, v2; fields m1, m2, l1, l2, gg) declared twice:
//! in mechanical form M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (2.154), whose law is (2.158)
//! τ = M(q)a_v + C(q, q̇)q̇ + g(q) (M never inverted), and in the general form ẋ = f(x) + g(x)u with
//! M⁻¹ expanded, whose 2×2 decoupling system is solved at run time. Both track the same joint
//! reference; the two closed loops agree.
//!
//!     cargo run --release --example two_link_arm

use mpc::{SMatrix, SVector};
#[path = "common/mod.rs"]
mod common;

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

fn rk4(
    rhs: &dyn Fn(&SVector<f64, 4>) -> SVector<f64, 4>,
    x: &SVector<f64, 4>,
    dt: f64,
) -> SVector<f64, 4> {
    let k1 = rhs(x);
    let k2 = rhs(&(x + k1 * (dt / 2.0)));
    let k3 = rhs(&(x + k2 * (dt / 2.0)));
    let k4 = rhs(&(x + k3 * dt));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

fn main() {
    let general = TwoLinkArm {
        m1: 1.0,
        m2: 0.8,
        l1: 0.6,
        l2: 0.4,
        gg: 9.81,
    };
    let mech = TwoLinkArmMechanical {
        m1: 1.0,
        m2: 0.8,
        l1: 0.6,
        l2: 0.4,
        gg: 9.81,
    };
    println!(
        "two-link arm: relative degree {:?}, gains per joint {:?}",
        TwoLinkArm::RELATIVE_DEGREE,
        TwoLinkArm::GAINS
    );
    // A smooth joint-space trajectory with its derivatives.
    let reference = |t: f64| {
        SMatrix::<f64, 2, 3>::new(
            0.8 * (0.5 * t).sin(),
            0.4 * (0.5 * t).cos(),
            -0.2 * (0.5 * t).sin(),
            -0.5 + 0.3 * t.sin(),
            0.3 * t.cos(),
            -0.3 * t.sin(),
        )
    };
    let mut xg = SVector::<f64, 4>::new(0.3, -0.9, 0.0, 0.0);
    let mut xm = xg;
    let dt = 1e-3;
    println!(
        "{:>6} {:>9} {:>9} {:>9} {:>9} {:>11} {:>9} {:>9}",
        "t", "q1", "q1_ref", "q2", "q2_ref", "|Δ forms|", "τ1", "τ2"
    );
    let mut log = common::plot::Log::default();
    for k in 0..=6000 {
        let t = k as f64 * dt;
        let r = reference(t);
        let ug = general
            .control(&xg, &r)
            .expect("M(q) is positive definite: never singular");
        let um = mech.control(&xm, &r).expect("finite state");
        if k % 10 == 0 {
            log.push(t, &[xm[0], r[(0, 0)], xm[1], r[(1, 0)]], &[um[0], um[1]]);
        }
        if k % 500 == 0 {
            println!(
                "{:6.2} {:9.5} {:9.5} {:9.5} {:9.5} {:11.2e} {:9.4} {:9.4}",
                t,
                xm[0],
                r[(0, 0)],
                xm[1],
                r[(1, 0)],
                (xg - xm).norm(),
                um[0],
                um[1]
            );
        }
        xg = rk4(&|x| general.dynamics(x, &ug), &xg, dt);
        xm = rk4(&|x| mech.dynamics(x, &um), &xm, dt);
    }
    log.write(
        "two_link_arm",
        "Two-link arm (2.154) tracking a joint trajectory, law (2.158)",
        (&["q1", "q1_ref", "q2", "q2_ref"], &[]),
        (&["τ1", "τ2"], &[]),
    );
}
