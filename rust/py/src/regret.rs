//! `_core.ccer_regret` and the fused `_core.ccer_step`.

use crate::error::{guarded, lock, to_py};
use crate::neighbourhood::NeighbourhoodKernel;
use crate::oracles::{highway::HighwayRewardKernel, mujoco::LocomotionRewardKernel};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use rad_core::oracles::RewardModel;
use rad_core::regret::CcerStep;
use rad_core::{CoreError, ObsScalar};

type Array<'py> = Bound<'py, PyArray1<f64>>;
type Arrays<'py> = (Array<'py>, Array<'py>, Array<'py>);

/// `(regret [N], neighbour_min [N])` from the observed reward `[N]` and the neighbours' rewards `[N, K]`.
#[pyfunction]
pub fn ccer_regret<'py>(
    py: Python<'py>,
    reward: PyReadonlyArray1<'py, f64>,
    neighbour_rewards: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Array<'py>, Array<'py>)> {
    let (r, m) = guarded(|| rad_core::regret::ccer_regret(reward.as_array(), neighbour_rewards.as_array()))?;
    Ok((r.into_pyarray(py), m.into_pyarray(py)))
}

fn step_typed<'py, T: ObsScalar + numpy::Element>(
    sampler: &NeighbourhoodKernel,
    model: &dyn RewardModel,
    obs: PyReadonlyArray2<'py, T>,
    actions: &PyReadonlyArray2<'py, f64>,
    env_reward: &Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<CcerStep> {
    guarded(|| {
        let mut s = lock(&sampler.inner, "sampler", "sampler")?;
        rad_core::regret::ccer_step(&mut s, model, obs.as_array(), actions.as_array(), env_reward.as_ref().map(|r| r.as_array()))
    })
}

/// The fused per-step CCER computation: sample, score with an analytic oracle kernel, reduce.
///
/// Returns `(regret [N], neighbour_min [N], observed_reward [N])`.
#[pyfunction]
#[pyo3(signature = (sampler, oracle, obs, actions, env_reward=None))]
pub fn ccer_step<'py>(
    py: Python<'py>,
    sampler: PyRef<'py, NeighbourhoodKernel>,
    oracle: &Bound<'py, PyAny>,
    obs: &Bound<'py, PyAny>,
    actions: PyReadonlyArray2<'py, f64>,
    env_reward: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Arrays<'py>> {
    let loco = oracle.cast::<LocomotionRewardKernel>().ok().map(|k| k.borrow());
    let high = oracle.cast::<HighwayRewardKernel>().ok().map(|k| k.borrow());
    let model: &dyn RewardModel = match (&loco, &high) {
        (Some(k), _) => &k.inner,
        (_, Some(k)) => &k.inner,
        _ => {
            return Err(to_py(CoreError::invalid(
                "oracle",
                format!("got a {}: pass an analytic oracle kernel (LocomotionRewardKernel or HighwayRewardKernel)", oracle.get_type().name()?),
            )))
        }
    };
    let step = if let Ok(a) = obs.extract::<PyReadonlyArray2<'py, f32>>() {
        step_typed(&sampler, model, a, &actions, &env_reward)?
    } else if let Ok(a) = obs.extract::<PyReadonlyArray2<'py, f64>>() {
        step_typed(&sampler, model, a, &actions, &env_reward)?
    } else if let Ok(a) = obs.extract::<PyReadonlyArray2<'py, u8>>() {
        step_typed(&sampler, model, a, &actions, &env_reward)?
    } else {
        return Err(to_py(CoreError::invalid("obs", "pass a 2-D float32, float64 or uint8 array [N, D]")));
    };
    Ok((step.regret.into_pyarray(py), step.neighbour_min.into_pyarray(py), step.observed.into_pyarray(py)))
}

fn one_typed<'py, T: ObsScalar + numpy::Element>(
    sampler: &NeighbourhoodKernel,
    model: &dyn RewardModel,
    obs: numpy::PyReadonlyArrayDyn<'py, T>,
    action: &[f64],
    env_reward: Option<f64>,
) -> PyResult<CcerStep> {
    let view = obs.as_array();
    let flat = view.as_slice().map(|s| ndarray::ArrayView2::from_shape((1, s.len()), s));
    let owned;
    let row = match flat {
        Some(Ok(v)) => v,
        _ => {
            owned = ndarray::Array2::from_shape_vec((1, view.len()), view.iter().copied().collect())
                .map_err(|e| to_py(CoreError::invalid("obs", e.to_string())))?;
            owned.view()
        }
    };
    let actions = ndarray::ArrayView2::from_shape((1, action.len()), action).map_err(|e| to_py(CoreError::invalid("action", e.to_string())))?;
    let reward = env_reward.map(|r| ndarray::arr1(&[r]));
    guarded(|| {
        let mut s = lock(&sampler.inner, "sampler", "sampler")?;
        rad_core::regret::ccer_step(&mut s, model, row, actions, reward.as_ref().map(|r| r.view()))
    })
}

/// [`ccer_step`] for one observation (any shape, flattened) and one action:
/// `(regret, neighbour_min, observed_reward)` as floats, no arrays made.
#[pyfunction]
#[pyo3(signature = (sampler, oracle, obs, action, env_reward=None))]
pub fn ccer_step_one<'py>(
    sampler: PyRef<'py, NeighbourhoodKernel>,
    oracle: &Bound<'py, PyAny>,
    obs: &Bound<'py, PyAny>,
    action: &Bound<'py, PyAny>,
    env_reward: Option<f64>,
) -> PyResult<(f64, f64, f64)> {
    let loco = oracle.cast::<LocomotionRewardKernel>().ok().map(|k| k.borrow());
    let high = oracle.cast::<HighwayRewardKernel>().ok().map(|k| k.borrow());
    let model: &dyn RewardModel = match (&loco, &high) {
        (Some(k), _) => &k.inner,
        (_, Some(k)) => &k.inner,
        _ => return Err(to_py(CoreError::invalid("oracle", "pass an analytic oracle kernel (LocomotionRewardKernel or HighwayRewardKernel)"))),
    };
    let action: Vec<f64> = if let Ok(a) = action.extract::<f64>() {
        vec![a]
    } else if let Ok(a) = action.extract::<numpy::PyReadonlyArrayDyn<'py, f64>>() {
        a.as_array().iter().copied().collect()
    } else if let Ok(a) = action.extract::<numpy::PyReadonlyArrayDyn<'py, f32>>() {
        a.as_array().iter().map(|v| *v as f64).collect()
    } else if let Ok(a) = action.extract::<numpy::PyReadonlyArrayDyn<'py, i64>>() {
        a.as_array().iter().map(|v| *v as f64).collect()
    } else {
        return Err(to_py(CoreError::invalid("action", "pass a number or a float32/float64/int64 array")));
    };
    let step = if let Ok(a) = obs.extract::<numpy::PyReadonlyArrayDyn<'py, f32>>() {
        one_typed(&sampler, model, a, &action, env_reward)?
    } else if let Ok(a) = obs.extract::<numpy::PyReadonlyArrayDyn<'py, f64>>() {
        one_typed(&sampler, model, a, &action, env_reward)?
    } else if let Ok(a) = obs.extract::<numpy::PyReadonlyArrayDyn<'py, u8>>() {
        one_typed(&sampler, model, a, &action, env_reward)?
    } else {
        return Err(to_py(CoreError::invalid("obs", "pass a float32, float64 or uint8 array")));
    };
    Ok((step.regret[0], step.neighbour_min[0], step.observed[0]))
}
