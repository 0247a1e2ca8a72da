//! `_core.LocomotionRewardKernel`: the MuJoCo locomotion reward oracle.

use crate::args::{f64_array, PyIndex};
use crate::error::guarded;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rad_core::oracles::mujoco::{Body, LocomotionParams, LocomotionReward, ObservationLayout};
use rad_core::CoreError;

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
        skipped_qpos: PyIndex,
        nq: PyIndex,
        nv: PyIndex,
        contact_forces: PyIndex,
        action_dim: PyIndex,
        forward_reward_weight: f64,
        ctrl_cost_weight: f64,
        healthy_reward: f64,
        healthy_z_range: (f64, f64),
        healthy_angle_range: (f64, f64),
        healthy_state_range: (f64, f64),
        contact_cost_weight: f64,
        contact_force_range: (f64, f64),
    ) -> PyResult<Self> {
        crate::error::guard_py(|| {
            let inner = guarded(|| {
                let body: Body = body.parse()?;
                let layout = ObservationLayout {
                    skipped_qpos: skipped_qpos.get("skipped_qpos")?,
                    nq: nq.get("nq")?,
                    nv: nv.get("nv")?,
                    contact_forces: contact_forces.get("contact_forces")?,
                };
                LocomotionReward::new(LocomotionParams {
                    body,
                    layout,
                    action_dim: action_dim.get("action_dim")?,
                    forward_reward_weight,
                    ctrl_cost_weight,
                    healthy_reward,
                    healthy_z_range,
                    healthy_angle_range,
                    healthy_state_range,
                    contact_cost_weight,
                    contact_force_range,
                })
            })?;
            Ok(LocomotionRewardKernel { inner })
        })
    }

    /// Rewards `[M]` of `obs [M, obs_dim]` and `actions [M, action_dim]` (float64, any layout).
    fn rewards<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>, actions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::error::guard_py(|| {
            let (o, a) = guarded(|| Ok::<_, CoreError>((f64_array::<ndarray::Ix2>(obs, "obs")?, f64_array::<ndarray::Ix2>(actions, "actions")?)))?;
            let (o, a) = (o.as_array(), a.as_array());
            let out = py.detach(|| guarded(|| self.inner.rewards(o, a)))?;
            Ok(out.into_pyarray(py))
        })
    }

    /// The terms named by `rad_core::oracles::mujoco::TERM_NAMES`, each `[M]`.
    fn terms<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>, actions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let (o, a) = guarded(|| Ok::<_, CoreError>((f64_array::<ndarray::Ix2>(obs, "obs")?, f64_array::<ndarray::Ix2>(actions, "actions")?)))?;
            let (o, a) = (o.as_array(), a.as_array());
            let t = py.detach(|| guarded(|| self.inner.terms(o, a)))?;
            let d = PyDict::new(py);
            for (name, column) in t.columns() {
                d.set_item(name, column.into_pyarray(py))?;
            }
            Ok(d)
        })
    }

    /// The body model: `"hopper"`, `"walker2d"`, `"halfcheetah"` or `"ant"`.
    #[getter]
    fn body(&self) -> PyResult<&'static str> {
        guarded(|| Ok::<_, CoreError>(self.inner.params().body.name()))
    }

    /// Width of one observation.
    #[getter]
    fn obs_dim(&self) -> PyResult<usize> {
        guarded(|| Ok::<_, CoreError>(self.inner.obs_dim()))
    }

    /// Width of one action.
    #[getter]
    fn action_dim(&self) -> PyResult<usize> {
        guarded(|| Ok::<_, CoreError>(self.inner.action_dim()))
    }
}

/// Adds this oracle's classes and functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LocomotionRewardKernel>()?;
    Ok(())
}
