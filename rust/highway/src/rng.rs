//! numpy's `SeedSequence`, `PCG64` and the `Generator` methods highway-env calls, bit for bit.
//!
//! [`Generator`] is `np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))`, which is
//! what gymnasium's `seeding.np_random(seed)` returns and what highway-env draws from. Every
//! method consumes the bit stream exactly as numpy 2.x does (same words, same order, same
//! rejection loops), so a twin seeded like highway-env makes the same draws.
//!
//! The floating-point methods use `f64` operations in numpy's order; the only transcendental
//! calls at draw time (`exp`, `log1p` in the normal sampler's rare branches) go to the platform
//! libm, as numpy's C code does. The ziggurat tables of the normal sampler are built once, from
//! the ziggurat construction, with correctly rounded `exp`/`log` (see [`ziggurat`]).

use std::sync::OnceLock;

/// numpy's `PCG64` bit-generator state, as in `bit_generator.state`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pcg64State {
    /// The 128-bit LCG state.
    pub state: u128,
    /// The LCG increment (odd when seeded; `set_state` takes any value, as numpy does).
    pub inc: u128,
    /// Whether the upper half of the last 64-bit word waits in `uinteger` for `next_u32`.
    pub has_uint32: bool,
    /// The buffered 32-bit word.
    pub uinteger: u32,
}

// --- SeedSequence ------------------------------------------------------------------------

const POOL_SIZE: usize = 4;
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;

/// numpy's `hashmix`: hashes `value`, advancing the running multiplier `hash_const`.
fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

/// numpy's `mix` of two pool words.
fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

/// `np.random.SeedSequence(entropy)` with the default pool size (4) and no spawn key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

impl SeedSequence {
    /// The sequence for entropy given as its little-endian 32-bit words (numpy's
    /// `_coerce_to_uint32_array` of a non-negative int: `0` is `[0]`); mixes it into the pool.
    pub fn new(entropy: &[u32]) -> Self {
        let mut pool = [0u32; POOL_SIZE];
        let mut hash_const = INIT_A;
        for (i, slot) in pool.iter_mut().enumerate() {
            *slot = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hash_const);
        }
        for i_src in 0..POOL_SIZE {
            for i_dst in 0..POOL_SIZE {
                if i_src != i_dst {
                    let h = hashmix(pool[i_src], &mut hash_const);
                    pool[i_dst] = mix(pool[i_dst], h);
                }
            }
        }
        for &word in entropy.iter().skip(POOL_SIZE) {
            for slot in pool.iter_mut() {
                let h = hashmix(word, &mut hash_const);
                *slot = mix(*slot, h);
            }
        }
        Self { pool }
    }

    /// The mixed entropy pool (`SeedSequence.pool`).
    pub fn pool(&self) -> [u32; POOL_SIZE] {
        self.pool
    }

    /// `generate_state(n_words, np.uint32)`.
    pub fn generate_state_u32(&self, n_words: usize) -> Vec<u32> {
        let mut hash_const = INIT_B;
        (0..n_words)
            .map(|i| {
                let mut v = self.pool[i % POOL_SIZE] ^ hash_const;
                hash_const = hash_const.wrapping_mul(MULT_B);
                v = v.wrapping_mul(hash_const);
                v ^ (v >> XSHIFT)
            })
            .collect()
    }

    /// `generate_state(n_words, np.uint64)`: pairs of 32-bit words, the first one low.
    pub fn generate_state_u64(&self, n_words: usize) -> Vec<u64> {
        self.generate_state_u32(2 * n_words)
            .chunks_exact(2)
            .map(|w| u64::from(w[0]) | (u64::from(w[1]) << 32))
            .collect()
    }
}

/// The little-endian 32-bit words of a non-negative integer, as numpy's SeedSequence reads a
/// Python int (`0` is `[0]`, no trailing zero words).
pub fn seed_words_from_u128(seed: u128) -> Vec<u32> {
    let mut words = Vec::new();
    let mut n = seed;
    loop {
        words.push((n & 0xffff_ffff) as u32);
        n >>= 32;
        if n == 0 {
            return words;
        }
    }
}

// --- PCG64 -------------------------------------------------------------------------------

const PCG_MULT: u128 = (2_549_297_995_355_413_924_u128 << 64) | 4_865_540_595_714_422_341_u128;

impl Pcg64State {
    /// `PCG64(seed_seq)`: seeds from `generate_state(4, np.uint64)` as numpy's `pcg64_set_seed`
    /// (state words 0–1, increment words 2–3, high word first), with an empty `uint32` buffer.
    pub fn from_seed_sequence(seq: &SeedSequence) -> Self {
        let v = seq.generate_state_u64(4);
        let init_state = (u128::from(v[0]) << 64) | u128::from(v[1]);
        let init_seq = (u128::from(v[2]) << 64) | u128::from(v[3]);
        let mut st = Self {
            state: 0,
            inc: (init_seq << 1) | 1,
            has_uint32: false,
            uinteger: 0,
        };
        st.step();
        st.state = st.state.wrapping_add(init_state);
        st.step();
        st
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// Advances the LCG and returns its XSL-RR output (`pcg64_next64`).
    fn next64(&mut self) -> u64 {
        self.step();
        let hi = (self.state >> 64) as u64;
        let lo = self.state as u64;
        (hi ^ lo).rotate_right((self.state >> 122) as u32)
    }
}

// --- Generator ---------------------------------------------------------------------------

/// `np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Generator {
    st: Pcg64State,
}

/// numpy's `gen_mask`: the smallest all-ones mask covering `max`.
fn gen_mask(max: u64) -> u64 {
    let mut m = max;
    m |= m >> 1;
    m |= m >> 2;
    m |= m >> 4;
    m |= m >> 8;
    m |= m >> 16;
    m |= m >> 32;
    m
}

impl Generator {
    /// The generator for a non-negative integer seed given as its little-endian 32-bit words
    /// (how numpy's `SeedSequence` reads a Python int; `0` is `[0]`).
    pub fn from_seed_words(words: &[u32]) -> Self {
        Self {
            st: Pcg64State::from_seed_sequence(&SeedSequence::new(words)),
        }
    }
    /// `from_seed_words` of a `u64` seed.
    pub fn from_seed(seed: u64) -> Self {
        Self::from_seed_words(&seed_words_from_u128(u128::from(seed)))
    }
    /// `from_seed_words` of a `u128` seed.
    pub fn from_seed_u128(seed: u128) -> Self {
        Self::from_seed_words(&seed_words_from_u128(seed))
    }
    /// The generator in a given state (numpy's `bit_generator.state = ...`).
    pub fn from_state(state: Pcg64State) -> Self {
        Self { st: state }
    }
    /// The current state (numpy's `bit_generator.state`).
    pub fn state(&self) -> Pcg64State {
        self.st
    }
    /// Replaces the state, `uint32` buffer included.
    pub fn set_state(&mut self, state: Pcg64State) {
        self.st = state
    }
    /// The next 64-bit word (`next_uint64`); leaves the `uint32` buffer alone, as numpy does.
    pub fn next_u64(&mut self) -> u64 {
        self.st.next64()
    }
    /// The next 32-bit word (`next_uint32`): the buffered upper half if there is one, else the
    /// lower half of a fresh 64-bit word, whose upper half is buffered.
    pub fn next_u32(&mut self) -> u32 {
        if self.st.has_uint32 {
            self.st.has_uint32 = false;
            return self.st.uinteger;
        }
        let next = self.st.next64();
        self.st.has_uint32 = true;
        self.st.uinteger = (next >> 32) as u32;
        next as u32
    }
    /// `Generator.random()`: the top 53 bits of a 64-bit word, scaled into `[0, 1)`.
    pub fn random(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
    /// `Generator.uniform(low, high)` (`low + (high - low) * random()`; numpy rejects a
    /// non-finite or negative `high - low`, this does not check).
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let range = high - low;
        low + range * self.random()
    }

    /// Lemire's method on 32 bits: uniform in `[0, rng]`, `rng < 2^32 - 1`.
    fn lemire_u32(&mut self, rng: u32) -> u32 {
        let rng_excl = rng.wrapping_add(1);
        let mut m = u64::from(self.next_u32()) * u64::from(rng_excl);
        let mut leftover = m as u32;
        if leftover < rng_excl {
            let threshold = (u32::MAX - rng) % rng_excl;
            while leftover < threshold {
                m = u64::from(self.next_u32()) * u64::from(rng_excl);
                leftover = m as u32;
            }
        }
        (m >> 32) as u32
    }

    /// Lemire's method on 64 bits: uniform in `[0, rng]`, `rng < 2^64 - 1`.
    fn lemire_u64(&mut self, rng: u64) -> u64 {
        let rng_excl = rng.wrapping_add(1);
        let mut m = u128::from(self.next_u64()) * u128::from(rng_excl);
        let mut leftover = m as u64;
        if leftover < rng_excl {
            let threshold = (u64::MAX - rng) % rng_excl;
            while leftover < threshold {
                m = u128::from(self.next_u64()) * u128::from(rng_excl);
                leftover = m as u64;
            }
        }
        (m >> 64) as u64
    }

    /// numpy's `random_bounded_uint64(state, 0, rng, 0, use_masked=False)`: uniform in
    /// `[0, rng]` (inclusive). `rng == 0` draws nothing; a range that fits 32 bits draws
    /// 32-bit words (through the `uint32` buffer).
    pub fn bounded_u64(&mut self, rng: u64) -> u64 {
        if rng == 0 {
            0
        } else if rng <= 0xffff_ffff {
            if rng == 0xffff_ffff {
                u64::from(self.next_u32())
            } else {
                u64::from(self.lemire_u32(rng as u32))
            }
        } else if rng == u64::MAX {
            self.next_u64()
        } else {
            self.lemire_u64(rng)
        }
    }

    /// numpy's `random_interval(state, max)`: uniform in `[0, max]` by masked rejection (the
    /// draw `shuffle` uses). `max == 0` draws nothing.
    pub fn random_interval(&mut self, max: u64) -> u64 {
        if max == 0 {
            return 0;
        }
        let mask = gen_mask(max);
        if max <= 0xffff_ffff {
            loop {
                let v = u64::from(self.next_u32()) & mask;
                if v <= max {
                    return v;
                }
            }
        } else {
            loop {
                let v = self.next_u64() & mask;
                if v <= max {
                    return v;
                }
            }
        }
    }

    /// `Generator.integers(low, high)` (int64, high exclusive). numpy raises for
    /// `high <= low`; here that returns `low` and draws nothing.
    pub fn integers(&mut self, low: i64, high: i64) -> i64 {
        if high <= low {
            return low;
        }
        // (high - 1) - low fits u64 because both ends are i64.
        let rng = (i128::from(high) - 1 - i128::from(low)) as u64;
        (low as u64).wrapping_add(self.bounded_u64(rng)) as i64
    }
    /// The index `Generator.choice(seq)` picks from a sequence of length `n`
    /// (`integers(0, n)`). numpy raises for `n == 0`; here that returns 0 and draws nothing.
    pub fn choice_index(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        self.bounded_u64(n as u64 - 1) as usize
    }
    /// `Generator.choice(range(n), size, replace=False)` (with numpy's default
    /// `shuffle=True`): Floyd's algorithm with numpy's open-addressing set, or, for
    /// `n > 10000` and `size > n // 50`, a partial Fisher–Yates on the tail of `0..n`.
    /// numpy raises for `size > n`; here `size` is then clamped to `n`.
    pub fn choice_no_replace(&mut self, n: usize, size: usize) -> Vec<usize> {
        let size = size.min(n);
        let (pop, sz) = (n as u64, size as u64);
        if n > 10_000 && size > n / 50 {
            let mut idx: Vec<u64> = (0..pop).collect();
            self.shuffle_int(&mut idx, (pop - sz).max(1));
            return idx[n - size..].iter().map(|&v| v as usize).collect();
        }
        // `<uint64_t>(1.2 * size)`, rounded up to a power of two by its mask.
        let mask = gen_mask((1.2 * size as f64) as u64);
        let empty = u64::MAX;
        let mut hash_set = vec![empty; (mask + 1) as usize];
        let mut idx = vec![0u64; size];
        for j in pop - sz..pop {
            let val = self.bounded_u64(j);
            let mut loc = (val & mask) as usize;
            while hash_set[loc] != empty && hash_set[loc] != val {
                loc = ((loc as u64 + 1) & mask) as usize;
            }
            let out = if hash_set[loc] == empty {
                hash_set[loc] = val;
                val
            } else {
                loc = (j & mask) as usize;
                while hash_set[loc] != empty {
                    loc = ((loc as u64 + 1) & mask) as usize;
                }
                hash_set[loc] = j;
                j
            };
            idx[(j - (pop - sz)) as usize] = out;
        }
        self.shuffle_int(&mut idx, 1);
        idx.into_iter().map(|v| v as usize).collect()
    }

    /// numpy's `_shuffle_int(n, first, data)`: swaps `data[i]` with `data[bounded_u64(i)]`
    /// for `i = n-1, …, first`.
    fn shuffle_int(&mut self, data: &mut [u64], first: u64) {
        for i in (first..data.len() as u64).rev() {
            let j = self.bounded_u64(i) as usize;
            data.swap(i as usize, j);
        }
    }

    /// `Generator.standard_normal()`: numpy's 256-level ziggurat (`random_standard_normal`).
    pub fn standard_normal(&mut self) -> f64 {
        let z = ziggurat::tables();
        loop {
            let r = self.next_u64();
            let idx = (r & 0xff) as usize;
            let r = r >> 8;
            let rabs = (r >> 1) & 0x000f_ffff_ffff_ffff;
            let mut x = rabs as f64 * z.wi[idx];
            if r & 1 == 1 {
                x = -x;
            }
            if rabs < z.ki[idx] {
                return x;
            }
            if idx == 0 {
                loop {
                    // 1 - U, as numpy (GH 13361), so log1p never sees -1.
                    let xx = -ziggurat::NOR_INV_R * (-self.random()).ln_1p();
                    let yy = -(-self.random()).ln_1p();
                    if yy + yy > xx * xx {
                        return if (rabs >> 8) & 1 == 1 {
                            -(ziggurat::NOR_R + xx)
                        } else {
                            ziggurat::NOR_R + xx
                        };
                    }
                }
            } else if (z.fi[idx - 1] - z.fi[idx]) * self.random() + z.fi[idx] < (-0.5 * x * x).exp()
            {
                return x;
            }
        }
    }
    /// `Generator.normal(loc, scale)` (`loc + scale * standard_normal()`; numpy rejects a
    /// negative `scale`, this does not check).
    pub fn normal(&mut self, loc: f64, scale: f64) -> f64 {
        loc + scale * self.standard_normal()
    }
    /// `Generator.shuffle(xs)` along the first axis: Fisher–Yates from the end, swapping
    /// `xs[i]` with `xs[random_interval(i)]` for `i = len-1, …, 1`.
    pub fn shuffle<T>(&mut self, xs: &mut [T]) {
        for i in (1..xs.len()).rev() {
            let j = self.random_interval(i as u64) as usize;
            xs.swap(i, j);
        }
    }
}

// --- Ziggurat tables ---------------------------------------------------------------------

pub mod ziggurat {
    //! The tables of numpy's normal ziggurat (`ki_double`, `wi_double`, `fi_double`), built
    //! from the ziggurat construction rather than copied.
    //!
    //! numpy's tables come from a script (randomgen's) that, in `f64`, starts at the base
    //! strip's edge `x₂₅₅ = r` and walks up the 255 strips of area `v` with
    //! `x_{i-1} = sqrt(-2·log(f(x_i) + v/x_i))`, `f(x) = exp(-0.5·x·x)`, `x₀ = 0`; then
    //! `ki[i] = round(x_{i-1}/x_i · 2^52)`, `ki[0] = round(r·f(r)/v · 2^52)`,
    //! `wi[i] = x_i / 2^52`, `wi[0] = v/f(r) / 2^52`, `fi[i] = f(x_i)`.
    //!
    //! Here the same `f64` recurrence runs with correctly rounded `exp` and `log` (evaluated
    //! in double-double and rounded once), so the result does not depend on the platform's
    //! libm. That reproduces numpy's 768 entries bit for bit but for one rounding: the `exp`
    //! numpy's script ran returned the upper neighbour of `f(x₃₈)`, whose exact value lies
    //! 0.498 ulp above the lower one (a near-tie that a correctly rounded `exp` rounds down).
    //! The construction applies that one rounding; the error propagates through the rest of
    //! the recurrence (`x₁…x₃₇`, `ki[1..=38]`, `fi[1..=38]`) exactly as in numpy's tables.
    //! A test checks the near-tie and a checksum of all 768 entries against numpy's header.

    use super::OnceLock;

    /// The right edge of the base strip, `r` (numpy: 3.6541528853610087963519472518).
    pub const NOR_R: f64 = 3.654_152_885_361_009;
    /// `1 / r` (numpy's literal; equal to `1.0 / NOR_R` in `f64`).
    pub const NOR_INV_R: f64 = 0.273_661_237_329_758_3;
    /// The area of each of the 256 blocks, `v` (randomgen's script: 0.0049286732339746519).
    pub const NOR_V: f64 = 0.004_928_673_233_974_652;
    /// The strip whose `f(x)` numpy's tables round up (see the module doc).
    pub const ROUNDED_UP_STRIP: usize = 38;

    /// The three tables.
    #[derive(Debug)]
    pub struct Tables {
        pub ki: [u64; 256],
        pub wi: [f64; 256],
        pub fi: [f64; 256],
    }

    /// The tables, built on first use.
    pub fn tables() -> &'static Tables {
        static TABLES: OnceLock<Tables> = OnceLock::new();
        TABLES.get_or_init(build)
    }

    fn build() -> Tables {
        const SCALE: f64 = 4_503_599_627_370_496.0; // 2^52
        let pdf = |x: f64| exp_cr(-0.5 * x * x);
        let mut x = [0.0f64; 256];
        let mut fi = [0.0f64; 256];
        x[255] = NOR_R;
        for i in (2..=255).rev() {
            let mut f = pdf(x[i]);
            if i == ROUNDED_UP_STRIP {
                f = f64::from_bits(f.to_bits() + 1);
            }
            fi[i] = f;
            x[i - 1] = (-2.0 * log_cr(f + NOR_V / x[i])).sqrt();
        }
        fi[1] = pdf(x[1]);
        fi[0] = pdf(x[0]);
        let f_r = fi[255];
        let mut ki = [0u64; 256];
        let mut wi = [0.0f64; 256];
        ki[0] = (NOR_R * f_r / NOR_V * SCALE).round_ties_even() as u64;
        wi[0] = NOR_V / f_r / SCALE;
        for i in 1..256 {
            ki[i] = (x[i - 1] / x[i] * SCALE).round_ties_even() as u64;
            wi[i] = x[i] / SCALE;
        }
        Tables { ki, wi, fi }
    }

    /// A double-double number `hi + lo`, `|lo| <= ulp(hi)/2`.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Dd {
        pub(crate) hi: f64,
        pub(crate) lo: f64,
    }

    fn two_sum(a: f64, b: f64) -> Dd {
        let s = a + b;
        let bb = s - a;
        Dd {
            hi: s,
            lo: (a - (s - bb)) + (b - bb),
        }
    }

    fn quick_two_sum(a: f64, b: f64) -> Dd {
        let s = a + b;
        Dd {
            hi: s,
            lo: b - (s - a),
        }
    }

    impl Dd {
        pub(crate) fn from(a: f64) -> Self {
            Self { hi: a, lo: 0.0 }
        }
        fn neg(self) -> Self {
            Self {
                hi: -self.hi,
                lo: -self.lo,
            }
        }
        fn add(self, o: Self) -> Self {
            let s = two_sum(self.hi, o.hi);
            let t = two_sum(self.lo, o.lo);
            let s = quick_two_sum(s.hi, s.lo + t.hi);
            quick_two_sum(s.hi, s.lo + t.lo)
        }
        fn mul(self, o: Self) -> Self {
            let p = self.hi * o.hi;
            let e = self.hi.mul_add(o.hi, -p);
            quick_two_sum(p, e + (self.hi * o.lo + self.lo * o.hi))
        }
        fn div_f(self, d: f64) -> Self {
            let q1 = self.hi / d;
            let p = q1 * d;
            let pe = q1.mul_add(d, -p);
            let rem = ((self.hi - p) - pe) + self.lo;
            quick_two_sum(q1, rem / d)
        }
        /// The nearest `f64`.
        pub(crate) fn round(self) -> f64 {
            self.hi + self.lo
        }
    }

    /// `exp(x)` in double-double for `|x| <= 16`: `exp(x / 2^13)` by its Taylor series,
    /// squared 13 times (relative error ~1e-28).
    pub(crate) fn exp_dd(x: Dd) -> Dd {
        const HALVINGS: i32 = 13;
        let scale = 2f64.powi(-HALVINGS);
        let r = Dd {
            hi: x.hi * scale,
            lo: x.lo * scale,
        };
        let one = Dd::from(1.0);
        let mut s = one;
        for k in (1..=14).rev() {
            s = one.add(s.mul(r).div_f(f64::from(k)));
        }
        for _ in 0..HALVINGS {
            s = s.mul(s);
        }
        s
    }

    /// `log(p)` in double-double for `p > 0` of moderate size: Newton on `exp`, from libm's
    /// `ln` (any start within a few ulps converges; three steps reach double-double accuracy).
    pub(crate) fn log_dd(p: f64) -> Dd {
        let mut y = Dd::from(p.ln());
        for _ in 0..3 {
            let t = exp_dd(y.neg()).mul(Dd::from(p)).add(Dd::from(-1.0));
            y = y.add(t);
        }
        y
    }

    /// Correctly rounded `exp` (for the arguments the construction needs).
    pub(crate) fn exp_cr(x: f64) -> f64 {
        exp_dd(Dd::from(x)).round()
    }

    /// Correctly rounded `log` (for the arguments the construction needs).
    pub(crate) fn log_cr(p: f64) -> f64 {
        log_dd(p).round()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_sequence_pool_and_state_match_numpy() {
        // np.random.SeedSequence(0).pool / .generate_state(4, np.uint64)
        let seq = SeedSequence::new(&[0]);
        assert_eq!(
            seq.pool(),
            [4_265_667_335, 1_328_953_910, 1_320_288_413, 3_365_567_143]
        );
        assert_eq!(
            seq.generate_state_u64(4),
            vec![
                15_793_235_383_387_715_774,
                12_390_638_538_380_655_177,
                2_361_836_109_651_742_017,
                3_188_717_715_514_472_916
            ]
        );
    }

    #[test]
    fn seeding_matches_numpy_state() {
        // np.random.default_rng(0).bit_generator.state
        let g = Generator::from_seed(0);
        assert_eq!(
            g.state(),
            Pcg64State {
                state: 35_399_562_948_360_463_058_890_781_895_381_311_971,
                inc: 87_136_372_517_582_989_555_478_159_403_783_844_777,
                has_uint32: false,
                uinteger: 0
            }
        );
    }

    #[test]
    fn seed_words() {
        assert_eq!(seed_words_from_u128(0), vec![0]);
        assert_eq!(seed_words_from_u128(1 << 32), vec![0, 1]);
        assert_eq!(seed_words_from_u128(u128::MAX), vec![u32::MAX; 4]);
    }

    #[test]
    fn first_draws_of_default_rng_0() {
        // np.random.default_rng(0).random(3), then .integers(0, 10, 5), then
        // .standard_normal(3), continuing the same generator.
        let mut g = Generator::from_seed(0);
        let u: Vec<f64> = (0..3).map(|_| g.random()).collect();
        assert_eq!(
            u,
            vec![0.6369616873214543, 0.2697867137638703, 0.04097352393619469]
        );
        let k: Vec<i64> = (0..5).map(|_| g.integers(0, 10)).collect();
        assert_eq!(k, vec![0, 0, 1, 8, 6]);
        let z: Vec<f64> = (0..3).map(|_| g.standard_normal()).collect();
        assert_eq!(
            z,
            vec![1.3040000451301372, 0.9470809631292422, -0.7037352358069926]
        );
    }

    #[test]
    fn mixed_draws_of_a_wide_seed_match_numpy() {
        // g = np.random.default_rng(2**100 + 12345); the calls below in this order.
        let mut g = Generator::from_seed_u128((1u128 << 100) + 12345);
        assert_eq!(
            g.state().state,
            194_974_820_047_497_407_603_308_355_942_756_337_385
        );
        assert_eq!(
            g.state().inc,
            255_824_499_444_561_730_563_096_388_189_622_439_243
        );
        let a: Vec<i64> = (0..4).map(|_| g.integers(-5, 1 << 33)).collect();
        assert_eq!(
            a,
            vec![1_628_125_890, 1_234_996_582, 3_228_005_497, 1_480_713_848]
        );
        let b: Vec<i64> = (0..3).map(|_| g.integers(0, 1 << 32)).collect();
        assert_eq!(b, vec![4_041_168_423, 822_651_999, 4_185_492_276]);
        let c: Vec<i64> = (0..2).map(|_| g.integers(i64::MIN, i64::MAX)).collect();
        assert_eq!(
            c,
            vec![4_525_907_659_172_127_612, -1_240_301_755_677_687_167]
        );
        assert_eq!(g.uniform(-2.0, 3.0), 2.9231541520612474);
        assert_eq!(g.normal(1.0, 2.0), 0.1450969490599322);
        assert_eq!(g.choice_no_replace(4, 2), vec![3, 1]);
        assert_eq!(
            g.choice_no_replace(20_000, 5),
            vec![9355, 19735, 5899, 14604, 10201]
        );
        let mut xs: Vec<usize> = (0..8).collect();
        g.shuffle(&mut xs);
        assert_eq!(xs, vec![3, 1, 6, 0, 4, 7, 5, 2]);
        assert_eq!(
            g.state(),
            Pcg64State {
                state: 159_262_891_260_813_499_043_726_775_249_260_346_794,
                inc: 255_824_499_444_561_730_563_096_388_189_622_439_243,
                has_uint32: false,
                uinteger: 992_245_951
            }
        );
    }

    #[test]
    fn inverse_r_literal_is_one_over_r() {
        assert_eq!(ziggurat::NOR_INV_R, 1.0 / ziggurat::NOR_R);
    }

    /// FNV-1a over the bits of the 768 table entries (ki, then wi, then fi).
    fn table_hash(t: &ziggurat::Tables) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let words =
            t.ki.iter()
                .copied()
                .chain(t.wi.iter().map(|w| w.to_bits()))
                .chain(t.fi.iter().map(|f| f.to_bits()));
        for w in words {
            for b in w.to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    #[test]
    fn ziggurat_tables_equal_numpys() {
        let t = ziggurat::tables();
        // Spot values and the hash of numpy's ziggurat_constants.h (ki_double, wi_double,
        // fi_double), computed from the header with the same FNV-1a.
        assert_eq!(t.ki[0], 0x000E_F33D_8025_EF6A);
        assert_eq!(t.ki[1], 0);
        assert_eq!(t.ki[2], 0x000C_08BE_98FB_C6A8);
        assert_eq!(t.ki[255], 0x000F_1A5A_4B33_1C4A);
        assert_eq!(t.wi[0], 8.683627060801306e-16);
        assert_eq!(t.wi[1], 4.779330175727737e-17);
        assert_eq!(t.wi[255], 8.113849337656484e-16);
        assert_eq!(t.fi[0], 1.0);
        assert_eq!(t.fi[1], 0.9771017012676716);
        assert_eq!(t.fi[255], 0.001260285930498598);
        assert_eq!(table_hash(t), NUMPY_TABLE_HASH);
    }

    const NUMPY_TABLE_HASH: u64 = 0x2aaf_6f8c_d434_5568;

    #[test]
    fn the_rounded_up_strip_is_a_near_tie() {
        // The exact f(x_38) lies within 0.01 ulp of the midpoint between the correctly
        // rounded value and its upper neighbour, which numpy's tables hold.
        let t = ziggurat::tables();
        let x = t.wi[ziggurat::ROUNDED_UP_STRIP] * 4_503_599_627_370_496.0;
        let exact = ziggurat::exp_dd(ziggurat::Dd::from(-0.5 * x * x));
        let down = exact.round();
        let up = t.fi[ziggurat::ROUNDED_UP_STRIP];
        assert_eq!(up.to_bits(), down.to_bits() + 1);
        let ulp = up - down;
        let above_down = ((exact.hi - down) + exact.lo) / ulp;
        assert!(above_down > 0.49 && above_down < 0.5, "{above_down}");
    }

    #[test]
    fn next_u32_buffers_the_upper_half() {
        let mut a = Generator::from_seed(7);
        let mut b = a.clone();
        let w = b.next_u64();
        assert_eq!(a.next_u32(), w as u32);
        assert!(a.state().has_uint32);
        assert_eq!(a.next_u32(), (w >> 32) as u32);
        assert!(!a.state().has_uint32);
    }

    #[test]
    fn choice_no_replace_is_a_sample_without_repeats() {
        let mut g = Generator::from_seed(3);
        for &(n, size) in &[
            (4usize, 2usize),
            (10, 10),
            (20_000, 1000),
            (100_000, 50),
            (5, 0),
        ] {
            let mut s = g.choice_no_replace(n, size);
            assert_eq!(s.len(), size);
            assert!(s.iter().all(|&v| v < n));
            s.sort_unstable();
            s.dedup();
            assert_eq!(s.len(), size);
        }
    }

    #[test]
    fn degenerate_ranges_draw_nothing() {
        let mut g = Generator::from_seed(1);
        let before = g.state();
        assert_eq!(g.integers(5, 6), 5);
        assert_eq!(g.integers(5, 5), 5);
        assert_eq!(g.choice_index(1), 0);
        assert_eq!(g.choice_index(0), 0);
        assert_eq!(g.state(), before);
    }
}
