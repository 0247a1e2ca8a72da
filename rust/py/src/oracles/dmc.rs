//! `_core.DmcRewardKernel`: the dm-control suite reward oracle (walker, cheetah, hopper, cartpole).

use crate::args::{f64_array, PyIndex};
use crate::error::guarded;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rad_core::oracles::dmc::{DmcParams, DmcReward, DmcTask, PlanarBody, PlanarJoint, PlanarModel, QUANTITY_NAMES};
use rad_core::CoreError;

/// `(parent, pos, quat, ipos, mass)` of one body, as MuJoCo's `body_*` arrays hold it.
type BodyRow = (PyIndex, [f64; 3], [f64; 4], [f64; 3], f64);
/// `(body, type, axis, pos, qpos0, qposadr, dofadr)` of one joint, as MuJoCo's `jnt_*` arrays hold it.
type JointRow = (PyIndex, PyIndex, [f64; 3], [f64; 3], f64, PyIndex, PyIndex);

/// The analytic reward of one dm-control suite task.
#[pyclass(module = "rad_wrappers._core", name = "DmcRewardKernel", frozen)]
pub struct DmcRewardKernel {
    pub(crate) inner: DmcReward,
}

fn model_from(bodies: Vec<BodyRow>, joints: Vec<JointRow>, torso: &PyIndex, foot: Option<&PyIndex>) -> Result<PlanarModel, CoreError> {
    let bodies = bodies
        .into_iter()
        .enumerate()
        .map(|(i, (parent, pos, quat, ipos, mass))| {
            if i == 0 {
                Ok(PlanarBody { parent: 0, pos: [0.0; 2], ipos: [0.0; 2], mass })
            } else {
                PlanarBody::from_mujoco(i, parent.get("bodies")?, pos, quat, ipos, mass)
            }
        })
        .collect::<Result<_, _>>()?;
    let joints = joints
        .into_iter()
        .enumerate()
        .map(|(i, (body, kind, axis, pos, qpos0, qposadr, dofadr))| {
            PlanarJoint::from_mujoco(i, body.get("joints")?, kind.get("joints")?, axis, pos, qpos0, qposadr.get("joints")?, dofadr.get("joints")?)
        })
        .collect::<Result<_, _>>()?;
    let foot = foot.map(|f| f.get("foot")).transpose()?;
    Ok(PlanarModel { bodies, joints, torso: torso.get("torso")?, foot })
}

#[pymethods]
impl DmcRewardKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (task, *, fields, action_dim, bodies=None, joints=None, torso=None, foot=None))]
    fn new(
        task: &str,
        fields: Vec<(String, PyIndex, PyIndex)>,
        action_dim: PyIndex,
        bodies: Option<Vec<BodyRow>>,
        joints: Option<Vec<JointRow>>,
        torso: Option<PyIndex>,
        foot: Option<PyIndex>,
    ) -> PyResult<Self> {
        crate::error::guard_py(|| {
            let inner = guarded(|| {
                let task: DmcTask = task.parse()?;
                let model = match (bodies, joints, &torso) {
                    (Some(b), Some(j), Some(t)) => Some(model_from(b, j, t, foot.as_ref())?),
                    (None, None, None) => None,
                    _ => return Err(CoreError::invalid("bodies", "pass all of bodies, joints and torso, or none")),
                };
                let fields = fields
                    .into_iter()
                    .map(|(name, start, len)| Ok((name, start.get("fields")?, len.get("fields")?)))
                    .collect::<Result<Vec<_>, CoreError>>()?;
                DmcReward::new(DmcParams { task, fields, action_dim: action_dim.get("action_dim")?, model })
            })?;
            Ok(DmcRewardKernel { inner })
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

    /// The physics quantities named by `QUANTITY_NAMES`, each `[M]` (NaN where the task reads none).
    fn quantities<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let o = guarded(|| f64_array::<ndarray::Ix2>(obs, "obs"))?;
            let o = o.as_array();
            let rows = py.detach(|| guarded(|| self.inner.quantities(o)))?;
            let d = PyDict::new(py);
            let columns: [fn(&rad_core::oracles::dmc::Quantities) -> f64; 3] = [|q| q.speed, |q| q.height, |q| q.upright];
            for (name, column) in QUANTITY_NAMES.iter().zip(columns) {
                let values: ndarray::Array1<f64> = rows.iter().map(column).collect();
                d.set_item(*name, values.into_pyarray(py))?;
            }
            Ok(d)
        })
    }

    /// The domain: `"walker"`, `"cheetah"`, `"hopper"` or `"cartpole"`.
    #[getter]
    fn domain(&self) -> PyResult<&'static str> {
        guarded(|| Ok::<_, CoreError>(self.inner.params().task.domain()))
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
    m.add_class::<DmcRewardKernel>()?;
    Ok(())
}
