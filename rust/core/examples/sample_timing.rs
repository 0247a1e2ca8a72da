//! Times the neighbourhood kernel alone: `cargo run --release -p rad-core --example sample_timing`.

use ndarray::Array2;
use rad_core::{Ball, Mode, NeighbourhoodSampler, Norm};
use std::time::Instant;

fn main() -> Result<(), rad_core::CoreError> {
    for (n, k, d) in [(1usize, 10usize, 25usize), (64, 10, 376)] {
        let ball = Ball::new(Norm::Linf, vec![3.0 / 255.0])?;
        let mut s = NeighbourhoodSampler::new(ball, k, Mode::Uniform, false, vec![-10.0; d], vec![10.0; d], 0)?;
        let obs = Array2::<f32>::from_shape_fn((n, d), |(i, j)| ((i + j) % 7) as f32 / 7.0);
        let reps = 200_000 / (n * d) + 10;
        let t = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(s.sample(obs.view())?);
        }
        let dt = t.elapsed().as_secs_f64() / reps as f64;
        println!("N={n} K={k} D={d}: {:.1} us/call, {:.2} ns/element", dt * 1e6, dt * 1e9 / (n * k * d) as f64);
    }
    for threads in [1usize, 2] {
        let ball = Ball::new(Norm::Linf, vec![3.0 / 255.0])?;
        let mut s = NeighbourhoodSampler::new(ball, 10, Mode::Uniform, false, vec![-10.0; 376], vec![10.0; 376], 0)?.with_threads(threads);
        let obs = Array2::<f32>::from_shape_fn((64, 376), |(i, j)| ((i + j) % 7) as f32 / 7.0);
        let t = Instant::now();
        for _ in 0..200 {
            std::hint::black_box(s.sample(obs.view())?);
        }
        println!("N=64 K=10 D=376 with {threads} thread(s): {:.1} us/call", t.elapsed().as_secs_f64() / 200.0 * 1e6);
    }
    let d = 4 * 84 * 84;
    let ball = Ball::new(Norm::Linf, vec![3.0 / 255.0])?;
    let mut s = NeighbourhoodSampler::new(ball, 10, Mode::Uniform, false, vec![0.0; d], vec![255.0; d], 0)?;
    let obs = Array2::<u8>::from_shape_fn((8, d), |(i, j)| ((i * 7 + j) % 256) as u8);
    let t = Instant::now();
    for _ in 0..20 {
        std::hint::black_box(s.sample(obs.view())?);
    }
    let dt = t.elapsed().as_secs_f64() / 20.0;
    println!("uint8 N=8 K=10 D={d}: {:.1} us/call, {:.2} ns/element", dt * 1e6, dt * 1e9 / (8 * 10 * d) as f64);
    Ok(())
}
