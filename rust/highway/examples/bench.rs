//! Step throughput of the twin: `cargo run --release -p rad-highway --example bench [env_id] [steps]`.

use rad_highway::Env;
use std::time::Instant;

fn main() -> Result<(), rad_highway::HighwayError> {
    let args: Vec<String> = std::env::args().collect();
    let env_id = args.get(1).map(String::as_str).unwrap_or("highway-fast-v0");
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20000);
    let mut env = Env::new(env_id, None)?;
    let mut obs = vec![0.0f32; env.obs_len()];
    env.reset(Some(&[0]), &mut obs);
    let mut rng = rad_highway::rng::Generator::from_seed(1);
    let (mut n, mut resets) = (0usize, 0usize);
    let t = Instant::now();
    while n < steps {
        let a = rng.integers(0, env.n_actions() as i64);
        let out = env.step(a, &mut obs)?;
        n += 1;
        if out.terminated || out.truncated {
            env.reset(None, &mut obs);
            resets += 1;
        }
    }
    let s = t.elapsed().as_secs_f64();
    let t2 = Instant::now();
    for k in 0..2000u32 {
        env.reset(Some(&[k]), &mut obs);
    }
    println!("{env_id}: reset {:.2} us", t2.elapsed().as_secs_f64() * 1e6 / 2000.0);
    println!("{env_id}: {n} steps ({resets} resets) in {s:.3} s: {:.2} us/step, {:.0} steps/s", s * 1e6 / n as f64, n as f64 / s);
    Ok(())
}
