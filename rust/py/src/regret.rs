//! `_core.ccer_regret` and the fused `_core.ccer_step` (and `ccer_step_one`, the same call on a
//! batch of one).

use crate::args::{describe, f64_array, rows_of, ObsArray};
use crate::error::{guarded, lock, to_py};
use crate::neighbourhood::NeighbourhoodKernel;
use crate::oracles::{dmc::DmcRewardKernel, highway::HighwayRewardKernel, mujoco::LocomotionRewardKernel};
use crate::with_obs;
use ndarray::{ArrayView1, ArrayView2};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use rad_core::oracles::RewardModel;
use rad_core::regret::CcerStep;
use rad_core::{CoreError, ObsScalar};

type Array<'py> = Bound<'py, PyArray1<f64>>;
type Arrays<'py> = (Array<'py>, Array<'py>, Array<'py>);

/// `(regret [N], neighbour_min [N])` from the observed reward `[N]` and the neighbours' rewards
/// `[N, K]`; the minimum includes the observed reward itself (`z ∈ N(z)`), so regret >= 0.
#[pyfunction]
pub fn ccer_regret<'py>(py: Python<'py>, reward: &Bound<'py, PyAny>, neighbour_rewards: &Bound<'py, PyAny>) -> PyResult<(Array<'py>, Array<'py>)> {
    crate::error::guard_py(|| {
        let (r, m) = guarded(|| {
            let reward = f64_array::<ndarray::Ix1>(reward, "reward")?;
            let nb = f64_array::<ndarray::Ix2>(neighbour_rewards, "neighbour_rewards")?;
            rad_core::regret::ccer_regret(reward.as_array(), nb.as_array())
        })?;
        Ok((r.into_pyarray(py), m.into_pyarray(py)))
    })
}

/// The analytic oracle kernel behind `oracle`, borrowed for the call.
enum Model<'py> {
    Locomotion(PyRef<'py, LocomotionRewardKernel>),
    Highway(PyRef<'py, HighwayRewardKernel>),
    Dmc(PyRef<'py, DmcRewardKernel>),
}

impl<'py> Model<'py> {
    fn read(oracle: &Bound<'py, PyAny>) -> Result<Self, CoreError> {
        if let Ok(k) = oracle.cast::<LocomotionRewardKernel>() {
            return Ok(Model::Locomotion(k.borrow()));
        }
        if let Ok(k) = oracle.cast::<HighwayRewardKernel>() {
            return Ok(Model::Highway(k.borrow()));
        }
        if let Ok(k) = oracle.cast::<DmcRewardKernel>() {
            return Ok(Model::Dmc(k.borrow()));
        }
        Err(CoreError::invalid(
            "oracle",
            format!("got {}: pass an analytic oracle kernel (LocomotionRewardKernel, HighwayRewardKernel or DmcRewardKernel)", describe(oracle)),
        ))
    }

    fn get(&self) -> &dyn RewardModel {
        match self {
            Model::Locomotion(k) => &k.inner,
            Model::Highway(k) => &k.inner,
            Model::Dmc(k) => &k.inner,
        }
    }
}

/// The one fused step: `[N, D]` observations (any layout), `[N, A]` actions and optional `[N]`
/// env rewards through `rad_core::regret::ccer_step`. Both bindings end here.
fn step<T: ObsScalar>(
    py: Python<'_>,
    sampler: &NeighbourhoodKernel,
    model: &dyn RewardModel,
    obs: ArrayView2<'_, T>,
    actions: ArrayView2<'_, f64>,
    env_reward: Option<ArrayView1<'_, f64>>,
) -> PyResult<CcerStep> {
    let work = || guarded(|| rad_core::regret::ccer_step(&mut *lock(&sampler.inner, "sampler")?, model, obs, actions, env_reward));
    // Releasing the GIL costs more than a small batch takes: only large ones do.
    if obs.len() * sampler.k >= 1 << 14 {
        py.detach(work)
    } else {
        work()
    }
}

/// The fused per-step CCER computation: sample, score with an analytic oracle kernel, reduce.
///
/// Returns `(regret [N], neighbour_min [N], observed_reward [N])`.
#[pyfunction]
#[pyo3(signature = (sampler, oracle, obs, actions, env_reward=None))]
pub fn ccer_step<'py>(
    py: Python<'py>,
    sampler: &Bound<'py, PyAny>,
    oracle: &Bound<'py, PyAny>,
    obs: &Bound<'py, PyAny>,
    actions: &Bound<'py, PyAny>,
    env_reward: Option<&Bound<'py, PyAny>>,
) -> PyResult<Arrays<'py>> {
    crate::error::guard_py(|| {
        let (sampler, model, obs, actions, env_reward) = guarded(|| {
            let sampler = read_sampler(sampler)?;
            let model = Model::read(oracle)?;
            let obs = ObsArray::read(obs, "obs")?;
            let actions = f64_array::<ndarray::Ix2>(actions, "actions")?;
            let env_reward = env_reward.filter(|r| !r.is_none()).map(|r| f64_array::<ndarray::Ix1>(r, "env_reward")).transpose()?;
            Ok::<_, CoreError>((sampler, model, obs, actions, env_reward))
        })?;
        let env = env_reward.as_ref().map(|r| r.as_array());
        let out = with_obs!(obs, a => {
            let view = a.as_array();
            if view.ndim() != 2 {
                return Err(to_py(CoreError::shape("obs", "a 2-D array [N, D] (flattened observations)", format!("{:?}", view.shape()))));
            }
            let (n, d) = (view.shape()[0], view.shape()[1]);
            let rows = guarded(|| rows_of(view, n, d))?;
            step(py, &sampler, model.get(), rows.view(), actions.as_array(), env)?
        });
        Ok((out.regret.into_pyarray(py), out.neighbour_min.into_pyarray(py), out.observed.into_pyarray(py)))
    })
}

fn read_sampler<'py>(sampler: &Bound<'py, PyAny>) -> Result<PyRef<'py, NeighbourhoodKernel>, CoreError> {
    sampler
        .cast::<NeighbourhoodKernel>()
        .map(|s| s.borrow())
        .map_err(|_| CoreError::invalid("sampler", format!("got {}: pass a NeighbourhoodKernel (a sampler's `.kernel`)", describe(sampler))))
}

/// `action` as one row of floats: a number, or an array of float64, float32 or int64 (any shape).
fn action_row(action: &Bound<'_, PyAny>) -> Result<Vec<f64>, CoreError> {
    if let Ok(a) = action.extract::<f64>() {
        return Ok(vec![a]);
    }
    if let Ok(a) = action.extract::<numpy::PyReadonlyArrayDyn<'_, f64>>() {
        return Ok(a.as_array().iter().copied().collect());
    }
    if let Ok(a) = action.extract::<numpy::PyReadonlyArrayDyn<'_, f32>>() {
        return Ok(a.as_array().iter().map(|v| f64::from(*v)).collect());
    }
    if let Ok(a) = action.extract::<numpy::PyReadonlyArrayDyn<'_, i64>>() {
        return Ok(a.as_array().iter().map(|v| *v as f64).collect());
    }
    Err(CoreError::dtype("action", "a number or a float64, float32 or int64 array", describe(action)))
}

/// [`ccer_step`] for one observation (any shape and layout, flattened) and one action: the
/// same call on a batch of one, returning `(regret, neighbour_min, observed_reward)` as floats.
#[pyfunction]
#[pyo3(signature = (sampler, oracle, obs, action, env_reward=None))]
pub fn ccer_step_one<'py>(
    py: Python<'py>,
    sampler: &Bound<'py, PyAny>,
    oracle: &Bound<'py, PyAny>,
    obs: &Bound<'py, PyAny>,
    action: &Bound<'py, PyAny>,
    env_reward: Option<f64>,
) -> PyResult<(f64, f64, f64)> {
    crate::error::guard_py(|| {
        let (sampler, model, obs, action) = guarded(|| {
            let sampler = read_sampler(sampler)?;
            let model = Model::read(oracle)?;
            let obs = ObsArray::read(obs, "obs")?;
            Ok::<_, CoreError>((sampler, model, obs, action_row(action)?))
        })?;
        let actions = ndarray::Array2::from_shape_vec((1, action.len()), action).map_err(|e| to_py(CoreError::internal(e.to_string())))?;
        let reward = env_reward.map(|r| ndarray::arr1(&[r]));
        let out = with_obs!(obs, a => {
            let view = a.as_array();
            let d = view.len();
            let row = guarded(|| rows_of(view, 1, d))?;
            step(py, &sampler, model.get(), row.view(), actions.view(), reward.as_ref().map(|r| r.view()))?
        });
        Ok((out.regret[0], out.neighbour_min[0], out.observed[0]))
    })
}
