//! Controllers too large for a thread's stack (issue 11, item 16): built in place, never on
//! the stack. Horizon 500 is 4 MB (the dense solver's workspace grows as N²); `new()` on a
//! default 2 MiB thread aborts, `Box::new(new())` too (it builds on the stack first).
//! `allow_large = true` silences the compile-time size warning: this file denies it.
#![deny(deprecated)]

use mpc::controller::MpcStatus;
use mpc::controller::place::InPlace;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 500,
    u_min = [-1.0], u_max = [1.0], allow_large = true,
)]
pub struct Long;

/// The same problem at horizon 20 (small): its U(0) is close to the long horizon's.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0],
)]
pub struct Short;

#[test]
fn size_is_exposed() {
    assert_eq!(
        LongMpc::<f64>::SIZE_BYTES,
        core::mem::size_of::<LongMpc<f64>>()
    );
    const { assert!(LongMpc::<f64>::SIZE_BYTES > 4_000_000) };
    const { assert!(LongMpc::<f32>::SIZE_BYTES < LongMpc::<f64>::SIZE_BYTES) };
    const { assert!(ShortMpc::<f64>::SIZE_BYTES < mpc::controller::place::LARGE_BYTES) };
}

#[test]
fn horizon_500_is_built_in_place_on_a_2_mib_thread() {
    let worker = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(|| {
            // In a fresh heap allocation.
            let mut c = LongMpc::<f64>::new_boxed();
            // In caller storage.
            let mut slot = Box::<LongMpc<f64>>::new_uninit();
            let d = LongMpc::init_in_place(&mut slot);
            let mut x = [3.0, -1.0];
            let mut solved = 0;
            for _ in 0..40 {
                let s = c.step(&x).unwrap();
                let t = d.step(&x).unwrap();
                assert_eq!(s, t, "the two constructions are one controller");
                solved += usize::from(s.status == MpcStatus::Solved);
                assert!(s.u[0].abs() <= 1.0);
                x = [x[0] + 0.1 * x[1] + 0.005 * s.u[0], x[1] + 0.1 * s.u[0]];
            }
            assert_eq!(solved, 40);
            assert!(x[0].abs() < 1.0, "{x:?}");
            x
        })
        .unwrap();
    let x_long = worker.join().expect("no stack overflow on a 2 MiB thread");
    // The same loop with the short horizon ends nearby.
    let mut c = ShortMpc::new();
    let mut x = [3.0, -1.0];
    for _ in 0..40 {
        let s = c.step(&x).unwrap();
        x = [x[0] + 0.1 * x[1] + 0.005 * s.u[0], x[1] + 0.1 * s.u[0]];
    }
    assert!((x[0] - x_long[0]).abs() < 0.5, "{x:?} vs {x_long:?}");
}

#[test]
fn default_is_the_in_place_controller() {
    let mut a = ShortMpc::new();
    let mut b = ShortMpc::<f64>::new_boxed();
    let mut slot = core::mem::MaybeUninit::<ShortMpc<f32>>::uninit();
    let c = ShortMpc::<f32>::init_in_place(&mut slot);
    for x in [[1.0, 0.5], [-2.0, 0.3], [0.1, -0.1]] {
        let (sa, sb) = (a.step(&x).unwrap(), b.step(&x).unwrap());
        assert_eq!(sa, sb);
        let sc = c.step(&[x[0] as f32, x[1] as f32]).unwrap();
        assert!((sc.u[0] as f64 - sa.u[0]).abs() < 1e-4);
    }
    assert_eq!(a.u_seq(), b.u_seq());
}

/// Horizon 40: H and B̄ are emitted packed (symmetric, block Toeplitz) and expanded by a
/// `const fn` when read; they equal the condensed matrices (2.132), (2.135) recomputed here.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], p = diag(1.0, 1.0), horizon = 40,
    u_min = [-1.0], u_max = [1.0],
)]
pub struct Mid;

#[test]
fn packed_tables_expand_to_the_condensed_matrices() {
    const N: usize = 40;
    let (a, b) = (&Mid::A, &Mid::B);
    // Blocks A^k B of B̄ (X = x(1..N)).
    let mut blocks = vec![[b[0], b[1]]];
    for k in 1..N {
        let p = blocks[k - 1];
        blocks.push([a[0] * p[0] + a[1] * p[1], a[2] * p[0] + a[3] * p[1]]);
    }
    let bb = &Mid::B_BAR;
    for i in 0..N {
        for j in 0..N {
            for r in 0..2 {
                let want = if i >= j { blocks[i - j][r] } else { 0.0 };
                let got = bb[(i * 2 + r) * N + j];
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "B̄ ({i},{j},{r})"
                );
            }
        }
    }
    // H = c (B̄ᵀB̄ + 0.1 I) (Q̄ = I, P = Q): symmetric, and proportional entry by entry.
    let h = &Mid::H;
    let btb = |i: usize, j: usize| {
        (0..2 * N)
            .map(|r| bb[r * N + i] * bb[r * N + j])
            .sum::<f64>()
    };
    let c = h[0] / (btb(0, 0) + 0.1);
    for i in 0..N {
        for j in 0..N {
            assert_eq!(h[i * N + j], h[j * N + i]);
            let want = c * (btb(i, j) + if i == j { 0.1 } else { 0.0 });
            assert!(
                (h[i * N + j] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "H ({i},{j})"
            );
        }
    }
}
