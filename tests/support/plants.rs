//! The plants and the seeded generator the run-time-bounds and pruning tests share.

/// xorshift64*.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn uni(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// The double integrator x⁺ = [[1, 0.1], [0, 1]] x + [0.005, 0.1] u.
pub fn di(x: [f64; 2], u: f64) -> [f64; 2] {
    [x[0] + 0.1 * x[1] + 0.005 * u, x[1] + 0.1 * u]
}

/// The damped oscillator x⁺ = [[1, 0.1], [−0.1, 0.98]] x + [0, 0.1] u.
pub fn osc(x: [f64; 2], u: f64) -> [f64; 2] {
    [x[0] + 0.1 * x[1], -0.1 * x[0] + 0.98 * x[1] + 0.1 * u]
}

/// The pendulum ẍ = −9.81 sin x + u over one 0.05 s sample (RK4, 10 substeps).
pub fn pendulum(x: [f64; 2], u: f64) -> [f64; 2] {
    let h = 0.05 / 10.0;
    let f = |x: [f64; 2]| [x[1], -9.81 * x[0].sin() + u];
    let mut x = x;
    for _ in 0..10 {
        let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
        let k1 = f(x);
        let k2 = f(add(x, k1, h / 2.0));
        let k3 = f(add(x, k2, h / 2.0));
        let k4 = f(add(x, k3, h));
        x = [
            x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        ];
    }
    x
}
