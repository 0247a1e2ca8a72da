//! The per-step CCER regret reduction of section 4.1:
//! `regret = R(z, a) − min_{s ∈ N(z)} R(s, a)`.

use crate::error::{CoreError, CoreResult};
use crate::neighbourhood::{NeighbourhoodSampler, ObsScalar};
use crate::oracles::RewardModel;
use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

/// From the reward at the observed state `[N]` and the neighbours' rewards
/// `[N, K]`, the per-step regret `[N]` and the neighbours' minimum `[N]`.
pub fn ccer_regret(reward: ArrayView1<f64>, neighbour_rewards: ArrayView2<f64>) -> CoreResult<(Array1<f64>, Array1<f64>)> {
    if neighbour_rewards.nrows() != reward.len() || neighbour_rewards.ncols() == 0 {
        return Err(CoreError::shape(
            "neighbour_rewards",
            format!("[{}, K] with K >= 1", reward.len()),
            format!("{:?}", neighbour_rewards.shape()),
        ));
    }
    if let Some(i) = neighbour_rewards.iter().position(|r| r.is_nan()) {
        return Err(CoreError::invalid(
            "neighbour_rewards",
            format!("entry {i} is NaN: the reward oracle must return finite rewards"),
        ));
    }
    let min = neighbour_rewards.map_axis(ndarray::Axis(1), |row| row.iter().copied().fold(f64::INFINITY, f64::min));
    let regret = &reward - &min;
    Ok((regret, min))
}

/// One CCER step for a batch: the regret, the neighbourhood minimum and `R(z, a)`.
#[derive(Debug, Clone, PartialEq)]
pub struct CcerStep {
    /// `R(z, a) − min_{s ∈ N(z) ∪ {z}} R(s, a)`, `[N]`.
    pub regret: Array1<f64>,
    /// The minimum reward over the neighbours and `z` itself, `[N]`.
    pub neighbour_min: Array1<f64>,
    /// `R(z, a)`: the env's reward when given, else the model's, `[N]`.
    pub observed: Array1<f64>,
}

/// The whole per-step CCER computation in one call: draw `K` neighbours of each
/// observation `[N, D]`, score them with `model` under the taken actions `[N, A]`,
/// and reduce. `R(z, a)` is `env_reward` when given, else `model`'s own; `z ∈ N(z)`
/// joins the minimum, so the regret is never negative.
pub fn ccer_step<T: ObsScalar, M: RewardModel + ?Sized>(
    sampler: &mut NeighbourhoodSampler,
    model: &M,
    obs: ArrayView2<T>,
    actions: ArrayView2<f64>,
    env_reward: Option<ArrayView1<f64>>,
) -> CoreResult<CcerStep> {
    let (n, k) = (obs.nrows(), sampler.k());
    if actions.nrows() != n {
        return Err(CoreError::shape("actions", format!("[{n}, A] (one action per observation)"), format!("{:?}", actions.shape())));
    }
    let samples = sampler.sample(obs)?;
    let d = sampler.dim();
    let flat = Array2::from_shape_vec((n * k, d), samples.iter().map(|v| v.to_f64()).collect())
        .map_err(|e| CoreError::invalid("obs", e.to_string()))?;
    let mut repeated = Array2::zeros((n * k, actions.ncols()));
    for (i, mut row) in repeated.outer_iter_mut().enumerate() {
        row.assign(&actions.row(i / k));
    }
    let scores = model.rewards_batch(flat.view(), repeated.view())?;
    let observed = match env_reward {
        Some(r) if r.len() == n => r.to_owned(),
        Some(r) => return Err(CoreError::shape("env_reward", format!("[{n}]"), format!("[{}]", r.len()))),
        None => model.rewards_batch(obs.mapv(|v| v.to_f64()).view(), actions)?,
    };
    let scores = scores.into_shape_with_order((n, k)).map_err(|e| CoreError::invalid("obs", e.to_string()))?;
    let mut with_centre = Array2::zeros((n, k + 1));
    with_centre.slice_mut(ndarray::s![.., ..k]).assign(&scores);
    with_centre.index_axis_mut(Axis(1), k).assign(&observed);
    let (regret, neighbour_min) = ccer_regret(observed.view(), with_centre.view())?;
    Ok(CcerStep { regret, neighbour_min, observed })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ball::{Ball, Mode, Norm};
    use ndarray::array;

    /// `R(s, a) = w·s + a`: linear, so the L∞ minimum sits at a corner.
    struct Linear(Vec<f64>);

    impl RewardModel for Linear {
        fn rewards_batch(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
            Ok(obs.outer_iter().zip(actions.outer_iter()).map(|(o, a)| o.iter().zip(&self.0).map(|(x, w)| x * w).sum::<f64>() + a[0]).collect())
        }
    }

    #[test]
    fn fused_step_matches_the_closed_form() {
        let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
        let mut s = NeighbourhoodSampler::new(ball, 16, Mode::Sign, false, vec![-5.0; 2], vec![5.0; 2], 3)
            .unwrap_or_else(|e| unreachable!("{e}"));
        let model = Linear(vec![1.0, -2.0]);
        let obs = array![[0.5f32, 0.25], [0.0, 0.0]];
        let step = ccer_step(&mut s, &model, obs.view(), array![[1.0], [0.0]].view(), None).unwrap_or_else(|e| unreachable!("{e}"));
        // Worst corner: w·z − eps·‖w‖₁ = w·z − 0.3.
        for (r, o) in step.regret.iter().zip(step.observed.iter()) {
            assert!((r - 0.3).abs() < 1e-6, "{r}");
            assert!(o.is_finite());
        }
        assert!((step.observed[0] - (0.5 - 0.5 + 1.0)).abs() < 1e-12);
        let with_env = ccer_step(&mut s, &model, obs.view(), array![[1.0], [0.0]].view(), Some(array![10.0, 10.0].view()))
            .unwrap_or_else(|e| unreachable!("{e}"));
        assert!(with_env.regret.iter().all(|r| *r > 9.0));
        assert!(matches!(
            ccer_step(&mut s, &model, obs.view(), array![[1.0]].view(), None),
            Err(CoreError::Shape { arg: "actions", .. })
        ));
    }

    #[test]
    fn regret_is_reward_minus_neighbour_minimum() {
        let (regret, min) = ccer_regret(array![1.0, 0.5].view(), array![[0.9, 0.2, 1.1], [0.5, 0.6, 0.7]].view())
            .unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(min, array![0.2, 0.5]);
        assert!((regret[0] - 0.8).abs() < 1e-12 && regret[1].abs() < 1e-12);
        assert!(ccer_regret(array![1.0].view(), array![[f64::NAN]].view()).is_err());
        assert!(ccer_regret(array![1.0, 2.0].view(), array![[1.0]].view()).is_err());
    }
}
