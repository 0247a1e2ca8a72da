//! `_core.LocomotionRewardKernel`: the MuJoCo locomotion reward oracle.

use crate::error::{guarded, to_py};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rad_core::oracles::mujoco::{Body, LocomotionParams, LocomotionReward, ObservationLayout};

/// The analytic reward of one Hopper/Walker2d/HalfCheetah/Ant v5 configuration.
#[pyclass(module = "rad_wrappers._core", name = "LocomotionRewardKernel", frozen)]
pub struct LocomotionRewardKernel {
    pub(crate) inner: LocomotionReward,
}

#[pymethods]
impl LocomotionRewardKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (
        body, *, skipped_qpos, nq, nv, contact_forces, action_dim,
        forward_reward_weight, ctrl_cost_weight, healthy_reward,
        healthy_z_range, healthy_angle_range, healthy_state_range,
        contact_cost_weight, contact_force_range,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        body: &str,
        skipped_qpos: usize,
        nq: usize,
        nv: usize,
        contact_forces: usize,
        action_dim: usize,
        forward_reward_weight: f64,
        ctrl_cost_weight: f64,
        healthy_reward: f64,
        healthy_z_range: (f64, f64),
        healthy_angle_range: (f64, f64),
        healthy_state_range: (f64, f64),
        contact_cost_weight: f64,
        contact_force_range: (f64, f64),
    ) -> PyResult<Self> {
        let body: Body = body.parse().map_err(to_py)?;
        let params = LocomotionParams {
            body,
            layout: ObservationLayout { skipped_qpos, nq, nv, contact_forces },
            action_dim,
            forward_reward_weight,
            ctrl_cost_weight,
            healthy_reward,
            healthy_z_range,
            healthy_angle_range,
            healthy_state_range,
            contact_cost_weight,
            contact_force_range,
        };
        let inner = guarded(|| LocomotionReward::new(params))?;
        Ok(LocomotionRewardKernel { inner })
    }

    /// Rewards `[M]` of `obs [M, obs_dim]` and `actions [M, action_dim]` (float64).
    fn rewards<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f64>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (o, a) = (obs.as_array(), actions.as_array());
        let out = py.detach(|| guarded(|| self.inner.rewards(o, a)))?;
        Ok(out.into_pyarray(py))
    }

    /// The terms `{"forward", "ctrl_cost", "healthy", "contact_cost"}`, each `[M]`.
    fn terms<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f64>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (o, a) = (obs.as_array(), actions.as_array());
        let t = py.detach(|| guarded(|| self.inner.terms(o, a)))?;
        let d = PyDict::new(py);
        d.set_item("forward", t.forward.into_pyarray(py))?;
        d.set_item("ctrl_cost", t.ctrl_cost.into_pyarray(py))?;
        d.set_item("healthy", t.healthy.into_pyarray(py))?;
        d.set_item("contact_cost", t.contact_cost.into_pyarray(py))?;
        Ok(d)
    }

    /// The body model: `"hopper"`, `"walker2d"`, `"halfcheetah"` or `"ant"`.
    #[getter]
    fn body(&self) -> &'static str {
        self.inner.params().body.name()
    }

    /// Width of one observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    /// Width of one action.
    #[getter]
    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }
}

/// Adds this oracle's classes and functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LocomotionRewardKernel>()?;
    Ok(())
}
