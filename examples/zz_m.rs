#[path = "bench_models/mod.rs"]
mod bench_models;
use bench_models::*;
use std::hint::black_box;
fn main() {
    let mut xs = Vec::new();
    let mut c = MassesMpc::<f64>::new();
    let mut x = [0.0f64; 12];
    x[0] = 1.0;
    let mut seed = 0x5EED_0000u64 + 30;
    let mut its = 0;
    for _ in 0..200 {
        xs.push(x);
        let s = c.step(&x).unwrap();
        its += s.iterations;
        let mut xn = [0.0; 12];
        for i in 0..12 {
            for j in 0..12 {
                xn[i] += Masses::A[i * 12 + j] * x[j];
            }
            for j in 0..3 {
                xn[i] += Masses::B[i * 3 + j] * s.u[j];
            }
            if i >= 6 {
                seed ^= seed >> 12;
                seed ^= seed << 25;
                seed ^= seed >> 27;
                let r = seed.wrapping_mul(0x2545_F491_4F6C_DD1D);
                xn[i] += -0.5 + ((r >> 11) as f64 / (1u64 << 53) as f64);
            }
        }
        x = xn;
    }
    println!("mean iterations {}", its as f64 / 200.0);
    let t = std::time::Instant::now();
    for _ in 0..20 {
        let mut c = MassesMpc::<f64>::new();
        for x in &xs {
            black_box(c.step(black_box(x)).unwrap());
        }
    }
    println!("{:.1} us/step", t.elapsed().as_secs_f64() * 1e6 / 4000.0);
}
