//! Bookkeeping of the critical-point attack (Sun et al. 2020).
//!
//! Every `M` steps the adversary tries N-step forced action sequences from a
//! snapshot of the real env, scores each with a damage metric, and attacks
//! with the most damaging one if its damage exceeds `Δ`. The simulation lives
//! in Python (it steps the real env); this module owns the sequences and the
//! choice:
//! - [`discrete_sequences`]: all `A^N` sequences in lexicographic order when
//!   there are at most `max_sequences` of them, else `max_sequences` distinct
//!   ones drawn uniformly from stream `draw` of `seed`;
//! - [`box_sequences`]: `count` sequences of continuous actions drawn uniformly
//!   in the action box from stream `draw` of `seed`;
//! - [`critical_choice`]: the first sequence of largest damage, if that damage
//!   exceeds `Δ`.

use crate::error::{checked_size, CoreError, CoreResult};
use crate::rng;
use ndarray::{Array2, Array3};
use rand::RngExt;
use std::collections::HashSet;

fn at_least_one(arg: &'static str, v: usize, what: &str) -> CoreResult<()> {
    if v == 0 {
        return Err(CoreError::invalid(arg, format!("it is 0: {what}")));
    }
    Ok(())
}

/// The number of N-step sequences over `n_actions` actions, if it fits in a `u64`.
pub fn sequence_count(n_actions: usize, horizon: usize) -> Option<u64> {
    let h = u32::try_from(horizon).ok()?;
    (n_actions as u64).checked_pow(h)
}

/// The most forced sequences one call makes: each is a rollout of the real env in Python, so a
/// million per decision is already far past any useful search; the cap also bounds the set of
/// sequences kept to draw distinct ones.
pub const MAX_SEQUENCES: usize = 1 << 20;

fn check_sequences(rows: usize, horizon: usize, per_step: usize) -> CoreResult<()> {
    if rows > MAX_SEQUENCES {
        return Err(CoreError::invalid(
            "max_sequences",
            format!("it asks for {rows} sequences: pass at most {MAX_SEQUENCES} (each one is a rollout of the env)"),
        ));
    }
    checked_size("max_sequences", "max_sequences * n * action width (forced actions)", &[rows, horizon, per_step], 8).map(|_| ())
}

/// `[S, horizon]` forced action sequences over `0..n_actions`.
pub fn discrete_sequences(n_actions: usize, horizon: usize, max_sequences: usize, seed: u64, draw: u64) -> CoreResult<Array2<i64>> {
    at_least_one("n_actions", n_actions, "the action space has no actions")?;
    at_least_one("n", horizon, "force at least one step (n >= 1)")?;
    at_least_one("max_sequences", max_sequences, "try at least one sequence")?;
    if n_actions as u128 > i64::MAX as u128 {
        return Err(CoreError::invalid("n_actions", format!("it is {n_actions}: the action codes are int64, so pass at most {}", i64::MAX)));
    }
    let total = sequence_count(n_actions, horizon);
    let rows = match total {
        Some(t) if t <= max_sequences as u64 => t as usize,
        _ => max_sequences,
    };
    check_sequences(rows, horizon, 1)?;
    let flat: Vec<i64> = match total {
        Some(t) if t <= max_sequences as u64 => (0..t).flat_map(|i| digits(i, n_actions, horizon)).collect(),
        _ => sample_distinct(n_actions, horizon, max_sequences, total, seed, draw),
    };
    Array2::from_shape_vec((rows, horizon), flat).map_err(|e| CoreError::internal(format!("shaping the sequences: {e}")))
}

/// Sequence number `i` in lexicographic order, the first step most significant.
fn digits(mut i: u64, base: usize, horizon: usize) -> Vec<i64> {
    let mut out = vec![0i64; horizon];
    for slot in out.iter_mut().rev() {
        *slot = (i % base as u64) as i64;
        i /= base as u64;
    }
    out
}

/// A key of one sequence for the distinctness check: its exact number in base `base` when
/// every sequence has one below 2^64 (`total` known), else a 128-bit hash of it (two distinct
/// sequences share one with probability about 2^-128 per pair).
fn sequence_key(seq: &[i64], base: usize, exact: bool) -> u128 {
    if exact {
        seq.iter().fold(0u128, |acc, &a| acc * base as u128 + a as u128)
    } else {
        use std::hash::{Hash, Hasher};
        let half = |salt: u64| {
            let mut h = std::collections::hash_map::DefaultHasher::new();
            salt.hash(&mut h);
            seq.hash(&mut h);
            h.finish() as u128
        };
        (half(0) << 64) | half(0x9e37_79b9_7f4a_7c15)
    }
}

/// `count` distinct sequences drawn uniformly (there are more than `count`), flattened.
fn sample_distinct(base: usize, horizon: usize, count: usize, total: Option<u64>, seed: u64, draw: u64) -> Vec<i64> {
    let mut stream = rng::stream(seed, draw);
    let exact = total.is_some();
    let mut seen = HashSet::with_capacity(count);
    let mut out = Vec::with_capacity(count * horizon);
    let mut seq = vec![0i64; horizon];
    while out.len() < count * horizon {
        for a in seq.iter_mut() {
            *a = stream.random_range(0..base) as i64;
        }
        if seen.insert(sequence_key(&seq, base, exact)) {
            out.extend_from_slice(&seq);
        }
    }
    out
}

/// `[count, horizon, D]` sequences of actions uniform in `[low, high]`.
pub fn box_sequences(low: &[f64], high: &[f64], horizon: usize, count: usize, seed: u64, draw: u64) -> CoreResult<Array3<f64>> {
    at_least_one("n", horizon, "force at least one step (n >= 1)")?;
    at_least_one("max_sequences", count, "try at least one sequence")?;
    if low.len() != high.len() || low.is_empty() {
        return Err(CoreError::shape("high", format!("{} bounds, as many as `low` (>= 1)", low.len()), format!("{}", high.len())));
    }
    if let Some(j) = (0..low.len()).find(|&j| !(low[j].is_finite() && high[j].is_finite() && low[j] <= high[j])) {
        return Err(CoreError::invalid(
            "low",
            format!("action bounds of dimension {j} are [{}, {}]: sampling needs finite bounds with low <= high", low[j], high[j]),
        ));
    }
    let d = low.len();
    check_sequences(count, horizon, d)?;
    let mut stream = rng::stream(seed, draw);
    let flat: Vec<f64> = (0..count * horizon * d)
        .map(|i| {
            let j = i % d;
            low[j] + (high[j] - low[j]) * rng::unit(&mut stream)
        })
        .collect();
    Array3::from_shape_vec((count, horizon, d), flat).map_err(|e| CoreError::internal(format!("shaping the sequences: {e}")))
}

/// The index of the first largest damage if it exceeds `delta`, else `None`.
pub fn critical_choice(damages: &[f64], delta: f64) -> CoreResult<Option<usize>> {
    if delta.is_nan() {
        return Err(CoreError::invalid("delta", "it is NaN: pass the damage threshold Δ as a number"));
    }
    if let Some(i) = damages.iter().position(|d| d.is_nan()) {
        return Err(CoreError::invalid("damages", format!("damage {i} is NaN: the damage metric must return numbers")));
    }
    let mut best: Option<(usize, f64)> = None;
    for (i, &d) in damages.iter().enumerate() {
        if best.is_none_or(|(_, b)| d > b) {
            best = Some((i, d));
        }
    }
    Ok(best.filter(|&(_, d)| d > delta).map(|(i, _)| i))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_action_sets_are_enumerated_in_order() {
        let s = discrete_sequences(2, 2, 16, 0, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(s, ndarray::array![[0, 0], [0, 1], [1, 0], [1, 1]]);
        let s = discrete_sequences(3, 3, 27, 0, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(s.nrows(), 27);
        let set: HashSet<Vec<i64>> = s.outer_iter().map(|r| r.to_vec()).collect();
        assert_eq!(set.len(), 27);
    }

    #[test]
    fn large_action_sets_are_sampled_distinct_and_seeded() {
        let a = discrete_sequences(5, 4, 40, 9, 2).unwrap_or_else(|e| unreachable!("{e}"));
        let b = discrete_sequences(5, 4, 40, 9, 2).unwrap_or_else(|e| unreachable!("{e}"));
        let c = discrete_sequences(5, 4, 40, 9, 3).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.dim(), (40, 4));
        let set: HashSet<Vec<i64>> = a.outer_iter().map(|r| r.to_vec()).collect();
        assert_eq!(set.len(), 40);
        assert!(a.iter().all(|&x| (0..5).contains(&x)));
        // A count beyond u64 still samples.
        let huge = discrete_sequences(18, 40, 8, 1, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(huge.dim(), (8, 40));
    }

    #[test]
    fn box_sequences_lie_in_the_box() {
        let s = box_sequences(&[-1.0, 0.0], &[1.0, 0.5], 3, 50, 4, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(s.dim(), (50, 3, 2));
        for row in s.outer_iter() {
            for a in row.outer_iter() {
                assert!((-1.0..=1.0).contains(&a[0]) && (0.0..=0.5).contains(&a[1]));
            }
        }
        assert_eq!(s, box_sequences(&[-1.0, 0.0], &[1.0, 0.5], 3, 50, 4, 0).unwrap_or_else(|e| unreachable!("{e}")));
        assert!(box_sequences(&[-1.0], &[f64::INFINITY], 1, 1, 0, 0).is_err());
        assert!(box_sequences(&[-1.0], &[1.0, 2.0], 1, 1, 0, 0).is_err());
    }

    #[test]
    fn choice_takes_the_first_largest_above_delta() {
        assert_eq!(critical_choice(&[0.0, 3.0, 1.0, 3.0], 1.0).ok(), Some(Some(1)));
        assert_eq!(critical_choice(&[0.0, 1.0], 1.0).ok(), Some(None));
        assert_eq!(critical_choice(&[], 0.0).ok(), Some(None));
        assert_eq!(critical_choice(&[-5.0, -2.0], f64::NEG_INFINITY).ok(), Some(Some(1)));
        assert!(critical_choice(&[f64::NAN], 0.0).is_err());
        assert!(critical_choice(&[1.0], f64::NAN).is_err());
    }

    #[test]
    fn rejects_empty_arguments() {
        assert!(matches!(discrete_sequences(0, 2, 4, 0, 0), Err(CoreError::InvalidValue { arg: "n_actions", .. })));
        assert!(matches!(discrete_sequences(2, 0, 4, 0, 0), Err(CoreError::InvalidValue { arg: "n", .. })));
        assert!(matches!(discrete_sequences(2, 2, 0, 0, 0), Err(CoreError::InvalidValue { arg: "max_sequences", .. })));
    }

    /// The case (m = 40, n = 40, max_sequences = 10^9) and a count past usize are refused
    /// on `max_sequences` before anything is allocated.
    #[test]
    fn refuses_sizes_past_the_limit() {
        for (a, n, s) in [(40, 40, 1_000_000_000), (2, 64, usize::MAX), (3, 1 << 40, 2)] {
            let r = discrete_sequences(a, n, s, 0, 0);
            assert!(matches!(r, Err(CoreError::InvalidValue { arg: "max_sequences", .. })), "{a} {n} {s}: {r:?}");
        }
        let r = box_sequences(&[0.0; 4], &[1.0; 4], 1 << 40, 1 << 30, 0, 0);
        assert!(matches!(r, Err(CoreError::InvalidValue { arg: "max_sequences", .. })), "{r:?}");
        // Enumerating all of a small set still works right at the cap.
        assert_eq!(discrete_sequences(2, 20, MAX_SEQUENCES, 0, 0).map(|s| s.nrows()).ok(), Some(MAX_SEQUENCES));
    }
}
