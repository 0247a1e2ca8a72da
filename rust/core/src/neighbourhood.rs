//! Neighbourhood sampling: for each observation `z` (a row of `[N, D]`), `K`
//! states inside `N(z) = {s : ‖s − z‖_p ≤ ε} ∩ [low, high]`, as `[N, K, D]`.
//!
//! Row `i` draws from stream `i` of the sampler's seed, so a vector-env member
//! has a stream of its own and results do not depend on the thread count.
//! Large batches are split over threads by rows.

use crate::ball::{Ball, Mode, Norm};
use crate::error::{checked_size, CoreError, CoreResult};
use crate::rng::{self, Bulk, Stream};
use ndarray::{Array3, ArrayView2};

/// An observation element type: float32, float64, or uint8 pixels.
pub trait ObsScalar: Copy + Send + Sync + 'static {
    /// How many raw units one unit of `eps` is: 1 for floats, 255 for uint8
    /// (eps is given in [0, 1] units for images, as the literature does).
    const UNIT: f64;
    /// The largest finite value of the type, as f64: samples are clamped to `±MAX` so a bound
    /// near the type's end never rounds out to infinity.
    const MAX: f64;
    /// Whether values are integers.
    const INTEGER: bool;
    /// Zero (all bits clear, so a zeroed buffer comes straight from the allocator).
    const ZERO: Self;
    /// The value as f64.
    fn to_f64(self) -> f64;
    /// The nearest representable value to `v` that is no farther from `centre`
    /// than `v` is (rounding toward the centre), so stored samples never leave
    /// the ball through rounding.
    fn toward(v: f64, centre: f64) -> Self;
    /// The smallest value of this type >= `x` (bounds rounded into the ball).
    fn ceil_from(x: f64) -> Self;
    /// The largest value of this type <= `x`.
    fn floor_from(x: f64) -> Self;
    /// L∞ uniform samples of one row: `block` holds `block.len() / lo.len()` samples, each drawn
    /// uniformly on the box `[lo, hi]` (the row's ball ∩ bounds, already rounded inward: the
    /// intersection, not the ball clipped to the bounds), so no sample leaves it.
    fn uniform_box(rng: &mut Bulk, lo: &[Self], hi: &[Self], block: &mut [Self], scratch: &mut Scratch);
    /// The row's ball ∩ bounds rounded inward: `lo_j = ⌈max(c_j − r_j, low_j)⌉`,
    /// `hi_j = ⌊min(c_j + r_j, high_j)⌋` in this type's values. `radius_t` is the radius
    /// in this type; `unbounded` says the bounds are the type's whole range.
    #[allow(clippy::too_many_arguments)]
    fn row_bounds(centre: &[Self], radius: &[f64], _radius_t: &[Self], low: &[f64], high: &[f64], _unbounded: bool, lo: &mut [Self], hi: &mut [Self]) {
        for (((((l, h), c), r), low), high) in lo.iter_mut().zip(hi.iter_mut()).zip(centre).zip(radius).zip(low).zip(high) {
            let c = c.to_f64();
            *l = Self::ceil_from(crate::ball::add_inward(c, -r).max(*low).max(-Self::MAX));
            *h = Self::floor_from(crate::ball::add_inward(c, *r).min(*high).min(Self::MAX));
        }
    }
    /// Whether every value of `row` is finite and lies in `[low_j, high_j]`.
    fn row_in_bounds(row: &[Self], low: &[f64], high: &[f64]) -> bool {
        // Branch-free (vectorises); the caller locates a culprit only when there is one.
        row.iter().zip(low).zip(high).fold(true, |ok, ((v, lo), hi)| {
            let v = v.to_f64();
            ok & (v >= *lo) & (v <= *hi) & v.is_finite()
        })
    }
}

/// Buffers reused across the rows of a call, so no row allocates (or zeroes) its own.
#[derive(Debug, Default)]
pub struct Scratch {
    width: Vec<f32>,
    words: Vec<u32>,
    halves: Vec<u16>,
}

impl Scratch {
    /// A `width` buffer of `d` and a `words` buffer of `n` values (contents unspecified).
    fn split(&mut self, d: usize, n: usize) -> (&mut [f32], &mut [u32]) {
        if self.width.len() < d {
            self.width.resize(d, 0.0);
        }
        if self.words.len() < n {
            self.words.resize(n, 0);
        }
        (&mut self.width[..d], &mut self.words[..n])
    }

    /// A buffer of `n` 16-bit values (contents unspecified).
    fn halves(&mut self, n: usize) -> &mut [u16] {
        if self.halves.len() < n {
            self.halves.resize(n, 0);
        }
        &mut self.halves[..n]
    }
}

/// L∞ sign samples of one row: random corners of the box `[lo, hi]`. A corner is the
/// inward-rounded bound itself, exact and inside the ball.
fn corners<T: ObsScalar>(rng: &mut Bulk, lo: &[T], hi: &[T], block: &mut [T]) {
    for sample in block.chunks_exact_mut(lo.len()) {
        for_each_sign(rng, sample.len(), |j, up| sample[j] = if up { hi[j] } else { lo[j] });
    }
}

/// Random float32 mantissas: 21 random bits in the top of the 23-bit field, three per 64-bit
/// draw (2^21 levels across the box: finer than float32 resolves for observations of
/// magnitude above 8·eps, and a third fewer draws than 32-bit words would need).
#[inline]
fn fill_mantissas(rng: &mut Bulk, out: &mut [u32]) {
    const MASK: u64 = (1 << 21) - 1;
    let mut triples = out.chunks_exact_mut(3);
    for t in &mut triples {
        let w = rng.next_u64();
        t[0] = ((w & MASK) as u32) << 2;
        t[1] = (((w >> 21) & MASK) as u32) << 2;
        t[2] = (((w >> 42) & MASK) as u32) << 2;
    }
    let rest = triples.into_remainder();
    if !rest.is_empty() {
        let w = rng.next_u64();
        for (i, o) in rest.iter_mut().enumerate() {
            *o = (((w >> (21 * i)) & MASK) as u32) << 2;
        }
    }
}

/// Random signs for each feature, 64 per word.
#[inline]
fn for_each_sign(rng: &mut Bulk, d: usize, mut f: impl FnMut(usize, bool)) {
    for start in (0..d).step_by(64) {
        let bits = rng.next_u64();
        for b in 0..64.min(d - start) {
            f(start + b, (bits >> b) & 1 == 1);
        }
    }
}

impl ObsScalar for f64 {
    const UNIT: f64 = 1.0;
    const MAX: f64 = f64::MAX;
    const INTEGER: bool = false;
    const ZERO: Self = 0.0;
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn toward(v: f64, _centre: f64) -> Self {
        v
    }
    #[inline]
    fn ceil_from(x: f64) -> Self {
        x
    }
    #[inline]
    fn floor_from(x: f64) -> Self {
        x
    }
    fn uniform_box(rng: &mut Bulk, lo: &[Self], hi: &[Self], block: &mut [Self], _scratch: &mut Scratch) {
        // lo + (hi − lo)·u never falls below lo, and the min keeps rounding from passing hi.
        const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
        for sample in block.chunks_exact_mut(lo.len()) {
            for ((o, &l), &h) in sample.iter_mut().zip(lo).zip(hi) {
                let u = ((rng.next_u64() >> 11) as f64) * SCALE;
                *o = (l + (h - l) * u).min(h);
            }
        }
    }
}

impl ObsScalar for f32 {
    const UNIT: f64 = 1.0;
    const MAX: f64 = f32::MAX as f64;
    const INTEGER: bool = false;
    const ZERO: Self = 0.0;
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn toward(v: f64, centre: f64) -> Self {
        // Branch-free: rounding direction is random, so a branch would mispredict half the time.
        let r = v as f32;
        let rd = r as f64;
        let farther = (rd - centre).abs() > (v - centre).abs();
        let stepped = if rd > centre { r.next_down() } else { r.next_up() };
        if farther {
            stepped
        } else {
            r
        }
    }
    #[inline]
    fn ceil_from(x: f64) -> Self {
        let r = x as f32;
        let up = r.next_up();
        if (r as f64) < x {
            up
        } else {
            r
        }
    }
    #[inline]
    fn floor_from(x: f64) -> Self {
        let r = x as f32;
        let down = r.next_down();
        if (r as f64) > x {
            down
        } else {
            r
        }
    }
    fn uniform_box(rng: &mut Bulk, lo: &[Self], hi: &[Self], block: &mut [Self], scratch: &mut Scratch) {
        // Raw mantissas first (the scalar generator's tight loop), then one vectorised pass that
        // makes them floats in [0, 1) (exponent of 1, random mantissa: [1, 2), minus 1; no
        // integer-to-float conversion) and maps them onto the box.
        let (width, bits) = scratch.split(lo.len(), block.len());
        for ((w, l), h) in width.iter_mut().zip(lo).zip(hi) {
            *w = h - l;
        }
        fill_mantissas(rng, bits);
        for (sample, bits) in block.chunks_exact_mut(lo.len()).zip(bits.chunks_exact(lo.len())) {
            for ((((o, &b), &l), &w), &h) in sample.iter_mut().zip(bits.iter()).zip(lo).zip(width.iter()).zip(hi) {
                *o = (l + w * (f32::from_bits(0x3F80_0000 | b) - 1.0)).min(h);
            }
        }
    }
}

impl ObsScalar for u8 {
    const UNIT: f64 = 255.0;
    const MAX: f64 = 255.0;
    const INTEGER: bool = true;
    const ZERO: Self = 0;
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn toward(v: f64, centre: f64) -> Self {
        let r = if v >= centre { v.floor() } else { v.ceil() };
        r.clamp(0.0, 255.0) as u8
    }
    #[inline]
    fn ceil_from(x: f64) -> Self {
        // On [0, 255] a cast truncates, i.e. floors; no libm call.
        let x = x.clamp(0.0, 255.0);
        let r = x as u8;
        r + u8::from((r as f64) < x)
    }
    #[inline]
    fn floor_from(x: f64) -> Self {
        x.clamp(0.0, 255.0) as u8
    }
    fn uniform_box(rng: &mut Bulk, lo: &[Self], hi: &[Self], block: &mut [Self], scratch: &mut Scratch) {
        // One sample's worth of noise at a time: the scratch stays in cache.
        let noise = scratch.halves(lo.len());
        for sample in block.chunks_exact_mut(lo.len()) {
            fill_u16(rng, noise);
            combine_u8(lo, hi, noise, sample);
        }
    }
    fn row_bounds(centre: &[Self], _radius: &[f64], radius_t: &[Self], low: &[f64], high: &[f64], unbounded: bool, lo: &mut [Self], hi: &mut [Self]) {
        // Integer arithmetic with saturation (vectorises): the radius is whole steps, and the
        // bounds of the usual image Box, [0, 255], need no clamp at all.
        for (((l, h), &c), &r) in lo.iter_mut().zip(hi.iter_mut()).zip(centre).zip(radius_t) {
            *l = c.saturating_sub(r);
            *h = c.saturating_add(r);
        }
        if !unbounded {
            for (((l, h), low), high) in lo.iter_mut().zip(hi.iter_mut()).zip(low).zip(high) {
                *l = (*l).max(Self::ceil_from(*low));
                *h = (*h).min(Self::floor_from(*high));
            }
        }
    }
}

/// Random 16-bit words, four per 64-bit draw.
#[inline]
fn fill_u16(rng: &mut Bulk, out: &mut [u16]) {
    let mut quads = out.chunks_exact_mut(4);
    for q in &mut quads {
        let w = rng.next_u64();
        q[0] = w as u16;
        q[1] = (w >> 16) as u16;
        q[2] = (w >> 32) as u16;
        q[3] = (w >> 48) as u16;
    }
    let rest = quads.into_remainder();
    if !rest.is_empty() {
        let w = rng.next_u64();
        for (i, o) in rest.iter_mut().enumerate() {
            *o = (w >> (16 * i)) as u16;
        }
    }
}

/// Pixels uniform among the integers of `[lo, hi]` (the ball ∩ bounds): Lemire's multiply-shift
/// on 16-bit draws, `lo + ⌊u·(hi − lo + 1) / 2^16⌋` (bias below (hi − lo + 1)/2^16), never
/// outside `[lo, hi]`. 16/32-bit lanes throughout, so it vectorises.
#[inline]
fn combine_u8(lo: &[u8], hi: &[u8], noise: &[u16], out: &mut [u8]) {
    for (((o, &l), &h), &u) in out.iter_mut().zip(lo).zip(hi).zip(noise) {
        let span = (h - l) as u32 + 1;
        *o = l + ((u as u32 * span) >> 16) as u8;
    }
}

/// Elements per call above which rows are split over threads.
const PARALLEL_THRESHOLD: usize = 1 << 16;

/// Elements per chunk of rows handed to a thread.
const CHUNK_ELEMENTS: usize = 1 << 14;

/// Draws `K` neighbours per observation inside the ball and the bounds.
#[derive(Debug, Clone)]
pub struct NeighbourhoodSampler {
    ball: Ball,
    k: usize,
    mode: Mode,
    include_centre: bool,
    low: Vec<f64>,
    high: Vec<f64>,
    seed: u64,
    streams: Vec<Stream>,
    /// Threads for large batches: 1 (default) serial, 0 all cores, n at most n.
    threads: usize,
    /// Whether the bounds hold every uint8 value (each `low_j <= 0`, `high_j >= 255`), so
    /// uint8 observations need no bounds check and uint8 samples no clamp; fixed by `new`.
    full_u8_range: bool,
}

impl NeighbourhoodSampler {
    /// A sampler for observations of `low.len()` features.
    ///
    /// `low`/`high` are the observation space's bounds in raw units (±inf where
    /// unbounded). With `include_centre`, sample 0 of each row is the
    /// observation itself and the other `k − 1` are drawn.
    pub fn new(
        ball: Ball,
        k: usize,
        mode: Mode,
        include_centre: bool,
        low: Vec<f64>,
        high: Vec<f64>,
        seed: u64,
    ) -> CoreResult<Self> {
        if k < 1 {
            return Err(CoreError::invalid("k", "it is 0: ask for at least one neighbour (k >= 1)"));
        }
        crate::ball::check_bounds(&low, &high)?;
        ball.check_dim(low.len())?;
        // One observation's samples must fit in one call (see `crate::error::MAX_ELEMENTS`).
        checked_size("k", "k * D (samples of one observation)", &[k, low.len()], 8)?;
        let full_u8_range = low.iter().all(|l| *l <= 0.0) && high.iter().all(|h| *h >= 255.0);
        Ok(NeighbourhoodSampler { ball, k, mode, include_centre, low, high, seed, streams: Vec::new(), threads: 1, full_u8_range })
    }

    /// Splits batches of at least 2^16 output values over `threads` threads (0: every core;
    /// 1, the default: serial). Rows keep their own streams, so the numbers do not change.
    /// On this project's 2-vCPU VMs a second thread did not reliably pay (docs/benchmarks.md).
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Number of samples per observation.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Number of features per observation.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// The ball.
    pub fn ball(&self) -> &Ball {
        &self.ball
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Restarts every stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.streams.clear();
    }

    /// Gives each row in `rows` the stream a fresh sampler of the matching seed in `seeds` gives
    /// its row 0, so row `i` draws what a one-row sampler of seed `seeds[i]` would draw (each
    /// vector-env member its own seed). Rows not named keep their streams (rows not yet drawn
    /// from still start from this sampler's seed); later calls never overwrite the rows set.
    /// [`Self::reseed`] undoes it. Nothing changes on an error.
    ///
    /// # Errors
    /// [`CoreError::Shape`] on `seeds` when it is not as long as `rows`; [`CoreError::InvalidValue`]
    /// on `rows` for a row named twice, or a row no batch could reach (`(row + 1)·K·D` past
    /// [`crate::MAX_ELEMENTS`], as sampling that batch would be refused).
    pub fn reseed_rows(&mut self, rows: &[usize], seeds: &[u64]) -> CoreResult<()> {
        if rows.len() != seeds.len() {
            return Err(CoreError::shape("seeds", format!("{} seeds (one per row of `rows`)", rows.len()), format!("{}", seeds.len())));
        }
        let Some(&last) = rows.iter().max() else { return Ok(()) };
        checked_size("rows", "(largest row + 1) * k * D (samples of a batch holding that row)", &[last.saturating_add(1), self.k, self.dim()], 8)?;
        let mut seen = std::collections::HashSet::with_capacity(rows.len());
        if let Some(dup) = rows.iter().find(|r| !seen.insert(**r)) {
            return Err(CoreError::invalid("rows", format!("row {dup} is named twice: name each row once, with its seed")));
        }
        self.ensure_streams(last + 1);
        for (&row, &seed) in rows.iter().zip(seeds) {
            self.streams[row] = rng::stream(seed, 0);
        }
        Ok(())
    }

    /// Streams `0..n`: those missing are appended from the seed, so rows set by
    /// [`Self::reseed_rows`] (always below the current length) keep their streams.
    fn ensure_streams(&mut self, n: usize) {
        rng::extend_streams(&mut self.streams, self.seed, n);
    }

    /// Checks shape, finiteness and bounds of a batch of observations.
    fn check_obs<T: ObsScalar>(&self, obs: &ArrayView2<T>) -> CoreResult<()> {
        let d = self.dim();
        if obs.ncols() != d {
            return Err(CoreError::shape(
                "obs",
                format!("[N, {d}] (flattened observations)"),
                format!("{:?}", obs.shape()),
            ));
        }
        if T::INTEGER && self.full_u8_range {
            return Ok(()); // every uint8 value lies in [0, 255]
        }
        for (i, row) in obs.outer_iter().enumerate() {
            if let Some(r) = row.as_slice() {
                if T::row_in_bounds(r, &self.low, &self.high) {
                    continue;
                }
            }
            for (j, v) in row.iter().enumerate() {
                let v = v.to_f64();
                if v.is_nan() {
                    return Err(CoreError::invalid("obs", format!("row {i}, feature {j} is NaN")));
                }
                if v.is_infinite() {
                    // An infinite observation has no neighbourhood (inf ± eps is inf), even
                    // where the space is unbounded.
                    return Err(CoreError::invalid("obs", format!("row {i}, feature {j} is {v}: pass finite observations")));
                }
                if v < self.low[j] || v > self.high[j] {
                    return Err(CoreError::OutOfBounds {
                        arg: "obs",
                        row: i,
                        feature: j,
                        value: v,
                        low: self.low[j],
                        high: self.high[j],
                    });
                }
            }
        }
        Ok(())
    }

    /// The number of values `[n, K, D]` that sampling `n` observations makes, if it is at most
    /// [`crate::MAX_ELEMENTS`]; else an [`CoreError::InvalidValue`] on `k` naming the size.
    pub fn sample_len<T: ObsScalar>(&self, n: usize) -> CoreResult<usize> {
        checked_size("k", "k * N * D (samples of the batch)", &[self.k, n, self.dim()], std::mem::size_of::<T>())
    }

    /// `[N, K, D]` neighbours of the `[N, D]` observations; row `i` draws from stream `i`.
    pub fn sample<T: ObsScalar>(&mut self, obs: ArrayView2<T>) -> CoreResult<Array3<T>> {
        let (n, d, k) = (obs.nrows(), self.dim(), self.k);
        let mut out = vec![T::ZERO; self.sample_len::<T>(n)?];
        self.sample_into(obs, &mut out)?;
        Array3::from_shape_vec((n, k, d), out).map_err(|e| CoreError::invalid("obs", e.to_string()))
    }

    /// [`Self::sample`] into a caller's buffer of `N·K·D` values (laid out `[N, K, D]`), so a
    /// caller sampling every step can reuse one buffer instead of allocating (and the OS
    /// zeroing) fresh memory each time.
    pub fn sample_into<T: ObsScalar>(&mut self, obs: ArrayView2<T>, out: &mut [T]) -> CoreResult<()> {
        self.check_obs(&obs)?;
        let (n, d, k) = (obs.nrows(), self.dim(), self.k);
        let len = self.sample_len::<T>(n)?;
        if out.len() != len {
            return Err(CoreError::shape("out", format!("{len} values ([{n}, {k}, {d}])"), format!("{}", out.len())));
        }
        self.ensure_streams(n);
        let obs = obs.as_standard_layout();
        let src = obs.as_slice().unwrap_or(&[]);
        // The streams leave the sampler for the call, so the job can borrow the rest of it.
        let mut all_streams = std::mem::take(&mut self.streams);
        let job = RowJob::<T>::new(self);
        let threads = if self.threads != 1 && n * k * d >= PARALLEL_THRESHOLD && n > 1 {
            let all = std::thread::available_parallelism().map_or(1, |t| t.get());
            (if self.threads == 0 { all } else { self.threads.min(all) }).min(n)
        } else {
            1
        };
        let streams = &mut all_streams[..n];
        if threads <= 1 {
            job.rows(src, out, streams);
        } else {
            // Rows go out in small chunks to whichever thread is free (the caller's too), so a
            // core busy with other work slows the call down no more than running serially.
            let per = (CHUNK_ELEMENTS / (k * d)).max(1);
            let queue = std::sync::Mutex::new(src.chunks(per * d).zip(out.chunks_mut(per * k * d)).zip(streams.chunks_mut(per)));
            let drain = || loop {
                let next = match queue.lock() {
                    Ok(mut q) => q.next(),
                    Err(_) => None,
                };
                match next {
                    Some(((s, o), st)) => job.rows(s, o, st),
                    None => break,
                }
            };
            std::thread::scope(|scope| {
                for _ in 1..threads {
                    scope.spawn(drain);
                }
                drain();
            });
        }
        self.streams = all_streams;
        Ok(())
    }
}

/// The per-row work, shared by the serial and threaded paths.
struct RowJob<'a, T> {
    ball: &'a Ball,
    mode: Mode,
    include_centre: bool,
    k: usize,
    d: usize,
    low: &'a [f64],
    high: &'a [f64],
    /// L∞ radius per feature in raw units (whole steps for integer types); empty for other norms.
    radius: Vec<f64>,
    /// The same radius in the observation's type; empty for other norms.
    eps_t: Vec<T>,
    /// Whether the bounds span the whole range of the type (uint8 images in [0, 255]).
    unbounded: bool,
    /// The bounds rounded inward to values of the type (as f64), for the generic path: a sample
    /// clamped to them and rounded stays inside the bounds (a bound between two values of the
    /// type would otherwise round out of them).
    low_t: Vec<f64>,
    high_t: Vec<f64>,
}

impl<'a, T: ObsScalar> RowJob<'a, T> {
    /// The work of one call, with the per-feature radii computed once (for L∞, the only
    /// path that uses them).
    fn new(sampler: &'a NeighbourhoodSampler) -> Self {
        let d = sampler.dim();
        let (radius, eps_t) = if sampler.ball.norm() == Norm::Linf {
            // Integer types move by whole steps: the usable radius is ⌊ε⌋ (ε ≥ 0, so truncation floors).
            let radius: Vec<f64> = (0..d)
                .map(|j| sampler.ball.eps_at(j, T::UNIT))
                .map(|e| if T::INTEGER { (e.min(255.0) as u64) as f64 } else { e })
                .collect();
            let eps_t = radius.iter().map(|&e| T::floor_from(e)).collect();
            (radius, eps_t)
        } else {
            (Vec::new(), Vec::new())
        };
        let unbounded = T::INTEGER && sampler.full_u8_range;
        let low_t = sampler.low.iter().map(|l| T::ceil_from(l.max(-T::MAX)).to_f64()).collect();
        let high_t = sampler.high.iter().map(|h| T::floor_from(h.min(T::MAX)).to_f64()).collect();
        RowJob {
            ball: &sampler.ball,
            mode: sampler.mode,
            include_centre: sampler.include_centre,
            k: sampler.k,
            d,
            low: &sampler.low,
            high: &sampler.high,
            radius,
            eps_t,
            unbounded,
            low_t,
            high_t,
        }
    }

    fn rows(&self, src: &[T], out: &mut [T], streams: &mut [Stream]) {
        match self.ball.norm() {
            Norm::Linf => self.linf_rows(src, out, streams),
            Norm::L2 => self.generic_rows(src, out, streams),
        }
    }

    /// L∞: per row, the ball ∩ bounds rounded inward once, then each sample is
    /// one draw and one clamp per feature.
    fn linf_rows(&self, src: &[T], out: &mut [T], streams: &mut [Stream]) {
        let d = self.d;
        let (radius, eps_t) = (&self.radius, &self.eps_t);
        let mut lo = vec![T::ZERO; d];
        let mut hi = lo.clone();
        let mut scratch = Scratch::default();
        for ((centre, block), rng) in src.chunks(d).zip(out.chunks_mut(self.k * d)).zip(streams.iter_mut()) {
            T::row_bounds(centre, radius, eps_t, self.low, self.high, self.unbounded, &mut lo, &mut hi);
            let mut bulk = Bulk::from_stream(rng);
            let drawn = if self.include_centre {
                let (first, rest) = block.split_at_mut(d);
                first.copy_from_slice(centre);
                rest
            } else {
                block
            };
            match self.mode {
                Mode::Uniform => T::uniform_box(&mut bulk, &lo, &hi, drawn, &mut scratch),
                Mode::Sign => corners(&mut bulk, &lo, &hi, drawn),
            }
        }
    }

    /// Any norm: an offset drawn in f64, clipped to the bounds, rounded toward the centre.
    fn generic_rows(&self, src: &[T], out: &mut [T], streams: &mut [Stream]) {
        let mut offset = vec![0.0; self.d];
        for ((centre, block), rng) in src.chunks(self.d).zip(out.chunks_mut(self.k * self.d)).zip(streams.iter_mut()) {
            for (s, sample) in block.chunks_mut(self.d).enumerate() {
                if s == 0 && self.include_centre {
                    sample.copy_from_slice(centre);
                    continue;
                }
                self.ball.draw_offset(rng, self.mode, T::UNIT, T::INTEGER, &mut offset);
                for j in 0..self.d {
                    let c = centre[j].to_f64();
                    // The observation lies in the bounds, so low_t <= c <= high_t (no empty clamp).
                    let v = crate::ball::add_inward(c, offset[j]).clamp(self.low_t[j], self.high_t[j]);
                    sample[j] = T::toward(v, c);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn sampler(norm: Norm, eps: Vec<f64>, mode: Mode, d: usize, lo: f64, hi: f64, k: usize) -> NeighbourhoodSampler {
        let ball = Ball::new(norm, eps).unwrap_or_else(|e| unreachable!("{e}"));
        NeighbourhoodSampler::new(ball, k, mode, false, vec![lo; d], vec![hi; d], 42).unwrap_or_else(|e| unreachable!("{e}"))
    }

    fn check_inside<T: ObsScalar>(s: &NeighbourhoodSampler, obs: &Array2<T>, out: &Array3<T>) {
        for i in 0..obs.nrows() {
            let c: Vec<f64> = obs.row(i).iter().map(|v| v.to_f64()).collect();
            for k in 0..s.k() {
                let p: Vec<f64> = out.slice(ndarray::s![i, k, ..]).iter().map(|v| v.to_f64()).collect();
                assert!(s.ball().contains(&c, &p, T::UNIT, 1e-12), "row {i} sample {k} outside ball: {c:?} {p:?}");
                for (j, v) in p.iter().enumerate() {
                    assert!(*v >= s.low[j] && *v <= s.high[j], "outside bounds");
                }
            }
        }
    }

    /// Property: every sample lies inside the ball and the bounds, for both
    /// norms, both modes, scalar and per-feature radii, and all three dtypes.
    #[test]
    fn samples_inside_ball_and_bounds_all_dtypes() {
        let mut r = rng::stream(9, 9);
        for trial in 0..40 {
            let d = 1 + trial % 7;
            let n = 1 + trial % 5;
            for norm in [Norm::Linf, Norm::L2] {
                for mode in [Mode::Uniform, Mode::Sign] {
                    let per_feature: Vec<f64> = (0..d).map(|_| 0.3 * rng::unit(&mut r)).collect();
                    for eps in [vec![0.05 + 0.2 * rng::unit(&mut r)], per_feature] {
                        let mut s = sampler(norm, eps.clone(), mode, d, -1.0, 1.0, 7);
                        let obs64 = Array2::from_shape_fn((n, d), |_| rng::symmetric_unit(&mut r));
                        let out = s.sample(obs64.view()).unwrap_or_else(|e| unreachable!("{e}"));
                        check_inside(&s, &obs64, &out);
                        let obs32 = obs64.mapv(|v| v as f32);
                        let out = s.sample(obs32.view()).unwrap_or_else(|e| unreachable!("{e}"));
                        check_inside(&s, &obs32, &out);
                        let mut s8 = sampler(norm, eps.iter().map(|e| e / 10.0).collect(), mode, d, 0.0, 255.0, 7);
                        let obs8 = Array2::from_shape_fn((n, d), |_| (rng::unit(&mut r) * 256.0).floor().min(255.0) as u8);
                        let out = s8.sample(obs8.view()).unwrap_or_else(|e| unreachable!("{e}"));
                        check_inside(&s8, &obs8, &out);
                    }
                }
            }
        }
    }

    #[test]
    fn same_seed_same_samples_and_rows_have_own_streams() {
        let obs = Array2::from_shape_fn((3, 4), |(i, j)| (i as f64 - j as f64) * 0.1);
        let mut a = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 4, -5.0, 5.0, 5);
        let mut b = a.clone();
        assert_eq!(a.sample(obs.view()).ok(), b.sample(obs.view()).ok());
        // Row 0 of a 1-row batch equals row 0 of a 3-row batch from a fresh sampler.
        let mut c = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 4, -5.0, 5.0, 5);
        let mut d = c.clone();
        let one = c.sample(obs.slice(ndarray::s![0..1, ..])).unwrap_or_else(|e| unreachable!("{e}"));
        let three = d.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(one.slice(ndarray::s![0, .., ..]), three.slice(ndarray::s![0, .., ..]));
        assert_ne!(three.slice(ndarray::s![1, 0, ..]).to_vec(), three.slice(ndarray::s![0, 0, ..]).to_vec());
    }

    #[test]
    fn threaded_equals_serial() {
        let (n, d) = (64, 1200);
        let obs = Array2::from_shape_fn((n, d), |(i, j)| ((i * 31 + j) % 17) as f32 / 17.0);
        let mut a = sampler(Norm::L2, vec![0.2], Mode::Uniform, d, -1.0, 2.0, 10).with_threads(0);
        let big = a.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        let l = sampler(Norm::Linf, vec![0.2], Mode::Uniform, d, -1.0, 2.0, 10);
        let serial = l.clone().sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(l.with_threads(2).sample(obs.view()).ok(), Some(serial));
        // Row by row goes down the serial path (n = 1 never splits).
        let mut b = sampler(Norm::L2, vec![0.2], Mode::Uniform, d, -1.0, 2.0, 10);
        b.ensure_streams(n);
        for i in 0..n {
            let mut one = b.clone();
            one.streams = vec![b.streams[i].clone()];
            let row = one.sample(obs.slice(ndarray::s![i..i + 1, ..])).unwrap_or_else(|e| unreachable!("{e}"));
            assert_eq!(row.slice(ndarray::s![0, .., ..]), big.slice(ndarray::s![i, .., ..]));
        }
    }

    #[test]
    fn include_centre_and_sign_mode_hit_corners() {
        let ball = Ball::new(Norm::Linf, vec![0.25]).unwrap_or_else(|e| unreachable!("{e}"));
        let mut s = NeighbourhoodSampler::new(ball, 4, Mode::Sign, true, vec![-9.0; 3], vec![9.0; 3], 1)
            .unwrap_or_else(|e| unreachable!("{e}"));
        let obs = Array2::<f64>::from_shape_vec((1, 3), vec![0.5, 1.0, -2.0]).unwrap_or_else(|e| unreachable!("{e}"));
        let out = s.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(out.slice(ndarray::s![0, 0, ..]), obs.row(0));
        for k in 1..4 {
            for j in 0..3 {
                assert!(((out[[0, k, j]] - obs[[0, j]]).abs() - 0.25_f64).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rejects_bad_input() {
        let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
        assert!(matches!(
            NeighbourhoodSampler::new(ball.clone(), 0, Mode::Uniform, false, vec![0.0], vec![1.0], 0),
            Err(CoreError::InvalidValue { arg: "k", .. })
        ));
        let bad = Ball::new(Norm::Linf, vec![0.1, 0.2]).unwrap_or_else(|e| unreachable!("{e}"));
        assert!(matches!(
            NeighbourhoodSampler::new(bad, 3, Mode::Uniform, false, vec![0.0; 3], vec![1.0; 3], 0),
            Err(CoreError::Shape { arg: "eps", .. })
        ));
        let mut s = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 2, 0.0, 1.0, 3);
        let wrong = Array2::<f64>::zeros((2, 3));
        assert!(matches!(s.sample(wrong.view()), Err(CoreError::Shape { arg: "obs", .. })));
        let nan = Array2::from_elem((1, 2), f64::NAN);
        assert!(matches!(s.sample(nan.view()), Err(CoreError::InvalidValue { arg: "obs", .. })));
        let out = Array2::from_elem((1, 2), 2.0);
        assert!(matches!(s.sample(out.view()), Err(CoreError::OutOfBounds { feature: 0, .. })));
        // Infinite observations are refused even in an unbounded space.
        let mut open = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 2, f64::NEG_INFINITY, f64::INFINITY, 3);
        let inf = Array2::from_shape_vec((1, 2), vec![0.0, f64::INFINITY]).unwrap_or_else(|e| unreachable!("{e}"));
        assert!(matches!(open.sample(inf.view()), Err(CoreError::InvalidValue { arg: "obs", .. })));
        let inf32 = inf.mapv(|v| v as f32);
        assert!(matches!(open.sample(inf32.view()), Err(CoreError::InvalidValue { arg: "obs", .. })));
    }

    /// Row `i` after `reseed_rows` draws what row 0 of a fresh sampler of seed `s_i` draws (also
    /// on later calls), other rows keep their streams, and rows past the set ones start from the
    /// sampler's seed as before.
    #[test]
    fn reseed_rows_gives_each_row_the_first_stream_of_its_seed() {
        let obs = Array2::from_shape_fn((4, 3), |(i, j)| (i as f64 - j as f64) * 0.1);
        let fresh = |seed: u64| {
            let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
            NeighbourhoodSampler::new(ball, 5, Mode::Uniform, false, vec![-5.0; 3], vec![5.0; 3], seed).unwrap_or_else(|e| unreachable!("{e}"))
        };
        let mut plain = fresh(42);
        let mut set = fresh(42);
        set.reseed_rows(&[2, 0], &[7, 9]).unwrap_or_else(|e| unreachable!("{e}"));
        let (mut one7, mut one9) = (fresh(7), fresh(9));
        for call in 0..3 {
            let want = plain.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
            let got = set.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
            let r7 = one7.sample(obs.slice(ndarray::s![2..3, ..])).unwrap_or_else(|e| unreachable!("{e}"));
            let r9 = one9.sample(obs.slice(ndarray::s![0..1, ..])).unwrap_or_else(|e| unreachable!("{e}"));
            assert_eq!(got.slice(ndarray::s![2, .., ..]), r7.slice(ndarray::s![0, .., ..]), "call {call}");
            assert_eq!(got.slice(ndarray::s![0, .., ..]), r9.slice(ndarray::s![0, .., ..]), "call {call}");
            for i in [1, 3] {
                assert_eq!(got.slice(ndarray::s![i, .., ..]), want.slice(ndarray::s![i, .., ..]), "call {call}, row {i}");
            }
        }
        // Setting one row after draws leaves the others mid-stream, and a smaller batch first does
        // not lose the set rows; reseed restarts everything from the seed.
        let mut a = fresh(42);
        a.reseed_rows(&[3], &[11]).unwrap_or_else(|e| unreachable!("{e}"));
        let _ = a.sample(obs.slice(ndarray::s![0..2, ..])).unwrap_or_else(|e| unreachable!("{e}"));
        let got = a.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        let r11 = fresh(11).sample(obs.slice(ndarray::s![3..4, ..])).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(got.slice(ndarray::s![3, .., ..]), r11.slice(ndarray::s![0, .., ..]));
        a.reseed(42);
        assert_eq!(a.sample(obs.view()).ok(), fresh(42).sample(obs.view()).ok());
        // No rows: nothing changes.
        let mut b = fresh(42);
        b.reseed_rows(&[], &[]).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(b.sample(obs.view()).ok(), fresh(42).sample(obs.view()).ok());
    }

    /// Bad `reseed_rows` arguments are typed errors on the argument, and change nothing.
    #[test]
    fn reseed_rows_rejects_bad_input_without_change() {
        let obs = Array2::from_shape_fn((2, 3), |(i, j)| (i as f64 - j as f64) * 0.1);
        let base = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 3, -5.0, 5.0, 5);
        let want = base.clone().sample(obs.view()).ok();
        let mut s = base.clone();
        assert!(matches!(s.reseed_rows(&[0, 1], &[3]), Err(CoreError::Shape { arg: "seeds", .. })));
        assert!(matches!(s.reseed_rows(&[0], &[3, 4]), Err(CoreError::Shape { arg: "seeds", .. })));
        assert!(matches!(s.reseed_rows(&[1, 1], &[3, 4]), Err(CoreError::InvalidValue { arg: "rows", .. })));
        for row in [usize::MAX, 1 << 40, crate::error::MAX_ELEMENTS] {
            assert!(matches!(s.reseed_rows(&[0, row], &[3, 4]), Err(CoreError::InvalidValue { arg: "rows", .. })), "row {row}");
        }
        assert_eq!(s.sample(obs.view()).ok(), want);
    }

    /// Sizes sized by the caller are checked before allocating: a huge `k` fails on `k` at
    /// construction (k * D) or at sampling (k * N * D), never with an allocation failure.
    #[test]
    fn refuses_sizes_past_the_limit() {
        let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
        for k in [1usize << 62, usize::MAX, 1_000_000_000] {
            let r = NeighbourhoodSampler::new(ball.clone(), k, Mode::Uniform, false, vec![0.0; 11], vec![1.0; 11], 0);
            assert!(matches!(r, Err(CoreError::InvalidValue { arg: "k", .. })), "k = {k}");
        }
        let mut s = NeighbourhoodSampler::new(ball, 1 << 30, Mode::Uniform, false, vec![0.0], vec![1.0], 0)
            .unwrap_or_else(|e| unreachable!("{e}"));
        let obs = Array2::<f64>::zeros((4, 1));
        let err = s.sample(obs.view()).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("`k`") && err.contains("4.29e9"), "{err}");
    }

    /// Any memory layout gives the samples of its standard-layout copy.
    #[test]
    fn layouts_do_not_change_the_samples() {
        let obs = Array2::from_shape_fn((3, 4), |(i, j)| (i as f64 * 0.3 - j as f64 * 0.2).clamp(-0.9, 0.9));
        let base = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 4, -1.0, 1.0, 5);
        let want = base.clone().sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        let fortran = obs.t().as_standard_layout().into_owned();
        let got = base.clone().sample(fortran.t()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(got, want);
        let flipped = obs.slice(ndarray::s![..;-1, ..;-1]).to_owned();
        let got = base.clone().sample(flipped.slice(ndarray::s![..;-1, ..;-1])).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(got, want);
    }

    /// Uniform L∞ marginals: a chi-square goodness-of-fit test on 20 bins of
    /// each feature's offset; the 99.9 % critical value for 19 degrees of
    /// freedom is 43.8.
    #[test]
    fn uniform_marginals_pass_chi_square() {
        for norm in [Norm::Linf] {
            let d = 5;
            let mut s = sampler(norm, vec![0.5], Mode::Uniform, d, -10.0, 10.0, 2000);
            let obs = Array2::<f64>::zeros((4, d));
            let out = s.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
            for j in 0..d {
                let mut bins = [0usize; 20];
                for v in out.slice(ndarray::s![.., .., j]).iter() {
                    let b = (((v + 0.5) / 1.0) * 20.0).floor().clamp(0.0, 19.0) as usize;
                    bins[b] += 1;
                }
                let n: usize = bins.iter().sum();
                let expect = n as f64 / 20.0;
                let chi2: f64 = bins.iter().map(|&c| (c as f64 - expect).powi(2) / expect).sum();
                assert!(chi2 < 43.8, "feature {j}: chi2 {chi2}");
            }
        }
    }

    /// Near a bound, L∞ uniform draws are uniform on the intersection box, with no mass piled
    /// on the bound (as clipping a uniform draw would give): centre 0.95, eps 0.1, bound 1.
    #[test]
    fn linf_uniform_is_uniform_on_the_intersection_box() {
        for dtype_f32 in [true, false] {
            let mut s = sampler(Norm::Linf, vec![0.1], Mode::Uniform, 1, -1.0, 1.0, 20_000);
            let (on_bound, mean, lo) = if dtype_f32 {
                let out = s.sample(Array2::from_elem((1, 1), 0.95f32).view()).unwrap_or_else(|e| unreachable!("{e}"));
                let v: Vec<f64> = out.iter().map(|x| *x as f64).collect();
                (v.iter().filter(|x| **x >= 1.0).count(), v.iter().sum::<f64>() / v.len() as f64, v.iter().cloned().fold(1.0, f64::min))
            } else {
                let out = s.sample(Array2::from_elem((1, 1), 0.95f64).view()).unwrap_or_else(|e| unreachable!("{e}"));
                let v: Vec<f64> = out.iter().copied().collect();
                (v.iter().filter(|x| **x >= 1.0).count(), v.iter().sum::<f64>() / v.len() as f64, v.iter().cloned().fold(1.0, f64::min))
            };
            assert!(on_bound < 5, "{on_bound} samples on the bound");
            assert!((mean - 0.925).abs() < 0.002, "mean {mean}");
            assert!((0.85 - 1e-6..0.851).contains(&lo), "low end {lo}");
        }
    }

    /// Uniform in the L2 ball: the radius r has P(r ≤ t) = t^D; test the
    /// distribution of (r/ε)^D against uniform with chi-square.
    #[test]
    fn uniform_l2_radii_pass_chi_square() {
        let d = 3;
        let mut s = sampler(Norm::L2, vec![0.5], Mode::Uniform, d, -10.0, 10.0, 4000);
        let obs = Array2::<f64>::zeros((2, d));
        let out = s.sample(obs.view()).unwrap_or_else(|e| unreachable!("{e}"));
        let mut bins = [0usize; 20];
        for row in out.outer_iter() {
            for p in row.outer_iter() {
                let r = p.iter().map(|x| x * x).sum::<f64>().sqrt() / 0.5;
                bins[((r.powi(d as i32)) * 20.0).floor().clamp(0.0, 19.0) as usize] += 1;
            }
        }
        let n: usize = bins.iter().sum();
        let expect = n as f64 / 20.0;
        let chi2: f64 = bins.iter().map(|&c| (c as f64 - expect).powi(2) / expect).sum();
        assert!(chi2 < 43.8, "chi2 {chi2}");
    }
}
