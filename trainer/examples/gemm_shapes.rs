//! GFLOP/s of `linalg::matmul` at every product shape of one update with the paper's nets
//! (64 rows × 41 steps), hot, one thread. `GEMM=1` sends every product to the `gemm` crate;
//! `STEPONLY=1` times the per-step hidden product alone at 16–64 rows.
//! `cargo run --release -p trainer --example gemm_shapes`
use std::time::Instant;
use trainer::nets::linalg::matmul;

fn bench(name: &str, m: usize, n: usize, k: usize, a_t: bool, b_t: bool, reps: usize) {
    let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.71).cos()).collect();
    let mut d = vec![0.0f32; m * n];
    for _ in 0..3 {
        matmul(&mut d, m, n, k, &a, a_t, &b, b_t, true);
    }
    let t0 = Instant::now();
    for _ in 0..reps {
        matmul(&mut d, m, n, k, &a, a_t, &b, b_t, true);
    }
    let s = t0.elapsed().as_secs_f64() / reps as f64;
    let gf = 2.0 * (m * n * k) as f64 / s / 1e9;
    println!(
        "{name:28} m={m:6} n={n:4} k={k:6} at={a_t:5} bt={b_t:5}: {:8.3} ms {gf:6.1} GFLOP/s",
        s * 1e3
    );
}

fn main() {
    if std::env::var("GEMM").is_ok() {
        trainer::nets::linalg::set_own_kernel(false);
    }
    if std::env::var("STEPONLY").is_ok() {
        for m in [16usize, 18, 24, 30, 32, 36, 48, 64] {
            bench("gru_h step", m, 384, 128, false, false, 4000);
        }
        return;
    }
    let r = 64usize;
    let nn = 41 * r;
    bench("square 1024", 1024, 1024, 1024, false, false, 5);
    bench("trunk1 fwd", nn, 256, 66, false, false, 50);
    bench("trunk2 fwd", nn, 256, 256, false, false, 50);
    bench("gru_i fwd", nn, 384, 256, false, false, 50);
    bench("gru_h step fwd", r, 384, 128, false, false, 2000);
    bench("gru_h step fwd r32", 32, 384, 128, false, false, 2000);
    bench("head fwd", nn, 20, 128, false, false, 50);
    bench("head dW", 128, 20, nn, true, false, 50);
    bench("head dx", nn, 128, 20, false, true, 50);
    bench("dh step", r, 128, 384, false, true, 2000);
    bench("dh step r32", 32, 128, 384, false, true, 2000);
    bench("gru_h dW", 128, 384, nn, true, false, 50);
    bench("gru_i dW", 256, 384, nn, true, false, 50);
    bench("gru_i dx", nn, 256, 384, false, true, 50);
    bench("trunk2 dW", 256, 256, nn, true, false, 50);
    bench("trunk2 dx", nn, 256, 256, false, true, 50);
    bench("trunk1 dW", 66, 256, nn, true, false, 50);
}
