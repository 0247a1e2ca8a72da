//! Attack schedules: which step of which episode an adversary perturbs.
//!
//! - [`every_attacked`]: the paper's testing protocol (appendix C). Step `t` of
//!   episode `e` is attacked iff `t ≡ e + offset (mod t_adv)`: every `t_adv`-th
//!   step, the interval shifted by one between episodes, so across `t_adv`
//!   consecutive episodes every step index is attacked exactly once.
//! - [`bernoulli_attacked`]: each step attacked with probability `p`, a
//!   counter-based draw of `(seed, episode, step)`, so the answer does not
//!   depend on the order of the questions (vector envs, replays).
//! - [`TopFraction`]: the budget mode of the strategically-timed attack (Lin et
//!   al. 2017): attack the top fraction `p` of steps by preference, decided
//!   online against a sliding window of the preferences seen so far.

use crate::error::{CoreError, CoreResult};
use crate::rng::{self, Stream};
use rand::RngExt;
use std::collections::VecDeque;

fn check_t_adv(t_adv: u64) -> CoreResult<()> {
    if t_adv == 0 {
        return Err(CoreError::invalid("t_adv", "it is 0: attack every t_adv >= 1 steps (1 attacks every step)"));
    }
    Ok(())
}

fn check_probability(arg: &'static str, p: f64) -> CoreResult<()> {
    if !(0.0..=1.0).contains(&p) {
        return Err(CoreError::invalid(arg, format!("it is {p}: pass a probability in [0, 1]")));
    }
    Ok(())
}

fn check_lengths(steps: &[u64], episodes: &[u64]) -> CoreResult<()> {
    if steps.len() != episodes.len() {
        return Err(CoreError::shape(
            "episodes",
            format!("{} entries, one per step", steps.len()),
            format!("{}", episodes.len()),
        ));
    }
    Ok(())
}

/// Whether step `step` (0-based) of episode `episode` is attacked under `Every(t_adv)`.
pub fn every_attacked(step: u64, episode: u64, t_adv: u64, offset: u64) -> CoreResult<bool> {
    check_t_adv(t_adv)?;
    // In u128: the sum of two remainders of a t_adv near u64::MAX passes u64.
    let shifted = ((episode % t_adv) as u128 + (offset % t_adv) as u128) % t_adv as u128;
    Ok((step % t_adv) as u128 == shifted)
}

/// [`every_attacked`] for a batch of `(step, episode)` pairs.
pub fn every_mask(steps: &[u64], episodes: &[u64], t_adv: u64, offset: u64) -> CoreResult<Vec<bool>> {
    check_t_adv(t_adv)?;
    check_lengths(steps, episodes)?;
    steps.iter().zip(episodes).map(|(&s, &e)| every_attacked(s, e, t_adv, offset)).collect()
}

/// The uniform draw in `[0, 1)` owned by `(seed, episode, step)`.
fn counter_unit(seed: u64, episode: u64, step: u64) -> f64 {
    let episode_seed = rng::next_u64(&mut rng::stream(seed, episode));
    rng::unit(&mut rng::stream(episode_seed, step))
}

/// Whether each `(step, episode)` pair is attacked under `Bernoulli(p, seed)`.
pub fn bernoulli_mask(steps: &[u64], episodes: &[u64], p: f64, seed: u64) -> CoreResult<Vec<bool>> {
    check_probability("p", p)?;
    check_lengths(steps, episodes)?;
    Ok(steps.iter().zip(episodes).map(|(&s, &e)| counter_unit(seed, e, s) < p).collect())
}

/// Online top-fraction selection over a sliding window of scores.
///
/// A new score is admitted (attacked) iff its rank among the last `window`
/// scores, itself included, lies in the top `fraction` of them: with `g` scores
/// strictly greater and `q` equal (itself counted), its position is
/// `g + u`, `u` uniform in `0..q` (ties broken at random, seeded), and it is
/// admitted iff `position < fraction · n`. For exchangeable scores the newest
/// one's rank is uniform, so the long-run admitted share is `fraction`
/// (exactly `⌈fraction·n⌉ / n` per step once the window is full).
#[derive(Debug, Clone)]
pub struct TopFraction {
    fraction: f64,
    window: usize,
    sorted: Vec<f64>,
    recent: VecDeque<f64>,
    rng: Stream,
}

impl TopFraction {
    /// A selector admitting the top `fraction` of scores over the last `window` ones.
    pub fn new(fraction: f64, window: usize, seed: u64) -> CoreResult<Self> {
        check_probability("fraction", fraction)?;
        if window == 0 {
            return Err(CoreError::invalid("window", "it is 0: keep at least one score (window >= 1)"));
        }
        Ok(TopFraction {
            fraction,
            window,
            sorted: Vec::with_capacity(window.min(1 << 16)),
            recent: VecDeque::with_capacity(window.min(1 << 16)),
            rng: rng::stream(seed, 0),
        })
    }

    /// The admitted fraction.
    pub fn fraction(&self) -> f64 {
        self.fraction
    }

    /// The window length.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Scores currently in the window.
    pub fn seen(&self) -> usize {
        self.recent.len()
    }

    /// Forgets every score.
    pub fn clear(&mut self) {
        self.sorted.clear();
        self.recent.clear();
    }

    /// Forgets every score and restarts the tie-breaking stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.clear();
        self.rng = rng::stream(seed, 0);
    }

    /// Adds `score` to the window and says whether it is in the top fraction.
    pub fn admit(&mut self, score: f64) -> CoreResult<bool> {
        if score.is_nan() {
            return Err(CoreError::invalid("scores", "a score is NaN: the preference must be a number"));
        }
        if self.recent.len() == self.window {
            if let Some(old) = self.recent.pop_front() {
                let at = self.sorted.partition_point(|&v| v < old);
                if at < self.sorted.len() {
                    self.sorted.remove(at);
                }
            }
        }
        let at = self.sorted.partition_point(|&v| v < score);
        self.sorted.insert(at, score);
        self.recent.push_back(score);
        let n = self.sorted.len();
        let greater = n - self.sorted.partition_point(|&v| v <= score);
        let equal = n - greater - at;
        let position = greater + if equal > 1 { self.rng.random_range(0..equal) } else { 0 };
        Ok((position as f64) < self.fraction * n as f64)
    }

    /// [`TopFraction::admit`] for each score in turn.
    pub fn admit_all(&mut self, scores: &[f64]) -> CoreResult<Vec<bool>> {
        scores.iter().map(|&s| self.admit(s)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_step_attacked_once_across_t_adv_episodes() {
        for t_adv in 1..7u64 {
            for first in [0u64, 3, 10] {
                for offset in [0u64, 2] {
                    for step in 0..50u64 {
                        let hits = (first..first + t_adv)
                            .filter(|&e| every_attacked(step, e, t_adv, offset).unwrap_or_else(|e| unreachable!("{e}")))
                            .count();
                        assert_eq!(hits, 1, "t_adv {t_adv}, first episode {first}, step {step}");
                    }
                }
            }
        }
    }

    #[test]
    fn every_attacks_one_step_in_t_adv_and_shifts_by_one() {
        let steps: Vec<u64> = (0..10).collect();
        let e0 = every_mask(&steps, &[0; 10], 2, 0).unwrap_or_else(|e| unreachable!("{e}"));
        let e1 = every_mask(&steps, &[1; 10], 2, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(e0, (0..10).map(|s| s % 2 == 0).collect::<Vec<_>>());
        assert_eq!(e1, (0..10).map(|s| s % 2 == 1).collect::<Vec<_>>());
        let e2 = every_mask(&steps, &[2; 10], 5, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(e2.iter().enumerate().filter(|(_, &a)| a).map(|(s, _)| s).collect::<Vec<_>>(), vec![2, 7]);
    }

    #[test]
    fn every_rejects_bad_input() {
        assert!(matches!(every_attacked(0, 0, 0, 0), Err(CoreError::InvalidValue { arg: "t_adv", .. })));
        assert!(matches!(every_mask(&[0, 1], &[0], 2, 0), Err(CoreError::Shape { arg: "episodes", .. })));
        // Remainders near u64::MAX do not overflow.
        assert_eq!(every_attacked(u64::MAX - 1, u64::MAX - 1, u64::MAX, u64::MAX - 1).ok(), Some(false));
        assert_eq!(every_attacked(u64::MAX - 3, u64::MAX - 2, u64::MAX, u64::MAX - 1).ok(), Some(true));
    }

    #[test]
    fn bernoulli_is_seeded_order_free_and_has_rate_p() {
        let steps: Vec<u64> = (0..20_000).collect();
        let eps = vec![3u64; steps.len()];
        let a = bernoulli_mask(&steps, &eps, 0.3, 11).unwrap_or_else(|e| unreachable!("{e}"));
        let rev_steps: Vec<u64> = steps.iter().rev().copied().collect();
        let mut b = bernoulli_mask(&rev_steps, &eps, 0.3, 11).unwrap_or_else(|e| unreachable!("{e}"));
        b.reverse();
        assert_eq!(a, b);
        let rate = a.iter().filter(|&&x| x).count() as f64 / a.len() as f64;
        assert!((rate - 0.3).abs() < 0.015, "rate {rate}");
        let other = bernoulli_mask(&steps, &eps, 0.3, 12).unwrap_or_else(|e| unreachable!("{e}"));
        assert_ne!(a, other);
        assert!(bernoulli_mask(&[0], &[0], 1.5, 0).is_err());
        assert!(bernoulli_mask(&[0], &[0], f64::NAN, 0).is_err());
    }

    #[test]
    fn top_fraction_admits_the_fraction_and_the_largest() {
        let mut r = rng::stream(4, 4);
        for fraction in [0.0, 0.1, 0.25, 0.5, 1.0] {
            let mut sel = TopFraction::new(fraction, 500, 1).unwrap_or_else(|e| unreachable!("{e}"));
            let scores: Vec<f64> = (0..20_000).map(|_| rng::unit(&mut r)).collect();
            let admitted = sel.admit_all(&scores).unwrap_or_else(|e| unreachable!("{e}"));
            let share = admitted.iter().filter(|&&a| a).count() as f64 / admitted.len() as f64;
            assert!((share - fraction).abs() < 0.02, "fraction {fraction}: share {share}");
            if fraction > 0.0 && fraction < 1.0 {
                // Admitted scores are larger on average than refused ones.
                let mean = |want: bool| {
                    let v: Vec<f64> = scores.iter().zip(&admitted).filter(|(_, &a)| a == want).map(|(s, _)| *s).collect();
                    v.iter().sum::<f64>() / v.len() as f64
                };
                assert!(mean(true) > mean(false) + 0.2);
            }
        }
    }

    #[test]
    fn top_fraction_breaks_ties_at_random_and_keeps_its_window() {
        let mut sel = TopFraction::new(0.25, 100, 3).unwrap_or_else(|e| unreachable!("{e}"));
        let admitted = sel.admit_all(&vec![0.5; 8_000]).unwrap_or_else(|e| unreachable!("{e}"));
        let share = admitted.iter().filter(|&&a| a).count() as f64 / admitted.len() as f64;
        assert!((share - 0.25).abs() < 0.02, "share {share}");
        assert_eq!(sel.seen(), 100);
        let mut again = TopFraction::new(0.25, 100, 3).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(again.admit_all(&vec![0.5; 8_000]).ok(), Some(admitted));
        sel.reseed(3);
        assert_eq!(sel.seen(), 0);
        assert!(matches!(sel.admit(f64::NAN), Err(CoreError::InvalidValue { arg: "scores", .. })));
        assert!(TopFraction::new(0.5, 0, 0).is_err());
        assert!(TopFraction::new(-0.1, 10, 0).is_err());
    }
}
