// With `integral = true`, after an error the stub also has `<Struct>Integral` and the
// integral methods, so the code using them sees only the declaration's error.
use mpc::__private::nalgebra::SVector;

#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2], g = [0.0, 1.0], output = [x1],
    poles = [-1.0, -2.0, -3.0], integral = true,
)]
pub struct Broken;

fn main() {
    let x = SVector::<f64, 2>::new(0.1, 0.0);
    let r = Broken::constant_reference(&SVector::<f64, 1>::new(0.0));
    let mut i = BrokenIntegral::new();
    let u = i.control(&Broken, &x, &r, 0.01);
    let w = i.control_clamped(&Broken, &x, &r, 0.01, &SVector::zeros(), &SVector::zeros());
    let _ = (u, w, Broken::INTEGRAL_GAINS, i.integral());
}
