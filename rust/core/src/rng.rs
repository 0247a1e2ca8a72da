//! Seeded random streams. Every random thing in the core draws from a
//! [`Stream`] derived from a user seed and a stream index, so the same seed
//! gives the same numbers whatever the batch split or thread count, and each
//! vector-env member (row) has a stream of its own.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// The generator behind every stream: Xoshiro256++ (portable, fast, 2^256 period).
pub type Stream = Xoshiro256PlusPlus;

/// SplitMix64 finaliser: a bijective mixer with good avalanche.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream with index `index` of the seed `seed`.
pub fn stream(seed: u64, index: u64) -> Stream {
    Stream::seed_from_u64(splitmix64(seed ^ splitmix64(index.wrapping_add(0x5EED))))
}

/// Appends streams `streams.len()..n` of `seed` to `streams` (nothing if it already has `n`),
/// so stream `i` is always [`stream`]`(seed, i)`.
pub fn extend_streams(streams: &mut Vec<Stream>, seed: u64, n: usize) {
    while streams.len() < n {
        let i = streams.len() as u64;
        streams.push(stream(seed, i));
    }
}

/// A uniform draw in `[-1, 1)`.
#[inline]
pub fn symmetric_unit(rng: &mut Stream) -> f64 {
    2.0 * rng.random::<f64>() - 1.0
}

/// A random sign, `-1.0` or `1.0`.
#[inline]
pub fn sign(rng: &mut Stream) -> f64 {
    if rng.random::<bool>() {
        1.0
    } else {
        -1.0
    }
}

/// A uniform integer in `[-m, m]`.
#[inline]
pub fn symmetric_int(rng: &mut Stream, m: i64) -> f64 {
    if m <= 0 {
        0.0
    } else {
        rng.random_range(-m..=m) as f64
    }
}

/// Fills `out` with independent standard normal draws (Box–Muller).
pub fn fill_standard_normal(rng: &mut Stream, out: &mut [f64]) {
    let mut chunks = out.chunks_exact_mut(2);
    for pair in &mut chunks {
        let (a, b) = box_muller(rng);
        pair[0] = a;
        pair[1] = b;
    }
    if let [last] = chunks.into_remainder() {
        *last = box_muller(rng).0;
    }
}

fn box_muller(rng: &mut Stream) -> (f64, f64) {
    // 1 - U lies in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let theta = std::f64::consts::TAU * u2;
    (r * theta.cos(), r * theta.sin())
}

/// The bulk-noise generator: a 64-bit Weyl sequence finalised by a 64×64→128-bit
/// multiply (the "wyrand" construction), about five instructions per 64 random
/// bits. Each row seeds one from its [`Stream`] per call, so bulk noise inherits
/// the stream's determinism while costing a fraction of a Xoshiro step.
#[derive(Debug, Clone)]
pub struct Bulk {
    state: u64,
}

impl Bulk {
    /// A generator seeded by one draw of `rng`.
    pub fn from_stream(rng: &mut Stream) -> Self {
        Bulk { state: next_u64(rng) }
    }

    /// The next 64 random bits.
    #[inline(always)]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0xA076_1D64_78BD_642F);
        let t = (self.state as u128).wrapping_mul((self.state ^ 0xE703_7ED1_A0B4_28DB) as u128);
        ((t >> 64) as u64) ^ (t as u64)
    }
}

/// A raw 64-bit draw.
#[inline]
pub fn next_u64(rng: &mut Stream) -> u64 {
    rand::Rng::next_u64(rng)
}

/// A uniform draw in `[0, 1)`.
#[inline]
pub fn unit(rng: &mut Stream) -> f64 {
    rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_indices_differ() {
        let a: Vec<f64> = (0..5).map(|_| unit(&mut stream(7, 0))).collect();
        let mut s = stream(7, 0);
        let b: Vec<f64> = (0..5).map(|_| unit(&mut s)).collect();
        assert_eq!(a[0], b[0]);
        let mut s0 = stream(7, 0);
        let mut s1 = stream(7, 1);
        assert_ne!(unit(&mut s0), unit(&mut s1));
    }

    #[test]
    fn bulk_is_deterministic_and_uniform() {
        let mut a = Bulk::from_stream(&mut stream(5, 0));
        let mut b = Bulk::from_stream(&mut stream(5, 0));
        assert_eq!(a.next_u64(), b.next_u64());
        // Each of the 64 bits is set about half the time.
        let mut ones = [0u32; 64];
        for _ in 0..100_000 {
            let w = a.next_u64();
            for (bit, count) in ones.iter_mut().enumerate() {
                *count += ((w >> bit) & 1) as u32;
            }
        }
        assert!(ones.iter().all(|&c| (c as f64 / 100_000.0 - 0.5).abs() < 0.01), "{ones:?}");
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut s = stream(1, 0);
        let mut v = vec![0.0; 100_001];
        fill_standard_normal(&mut s, &mut v);
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }
}
