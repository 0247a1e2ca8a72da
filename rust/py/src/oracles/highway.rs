//! `_core.HighwayRewardKernel`: the highway-env reward oracle over batches.

use crate::args::{describe, f64_array, PyIndex};
use crate::error::guarded;
use ndarray::{Array1, ArrayView1, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rad_core::oracles::highway::{
    EgoModel, ExitZone, FeatureLayout, HighwayReward, HighwayRewardParams, MetaAction, RampZone, RewardForm, RewardWeights, StraightLanes,
    TERM_NAMES,
};
use rad_core::CoreError;
use std::collections::HashMap;

/// The weight names the kernel takes (the env config's keys).
const WEIGHT_NAMES: &str = "collision_reward, right_lane_reward, high_speed_reward, lane_change_reward, merging_speed_reward, arrived_reward";

/// Holds the validated oracle; immutable, so shared freely across threads.
#[pyclass(module = "rad_wrappers._core", name = "HighwayRewardKernel", frozen)]
pub struct HighwayRewardKernel {
    pub(crate) inner: HighwayReward,
}

fn weights_from(w: &HashMap<String, f64>, speed_range: (f64, f64), normalize: bool) -> Result<RewardWeights, CoreError> {
    let mut out = RewardWeights {
        collision: 0.0,
        right_lane: 0.0,
        high_speed: 0.0,
        lane_change: 0.0,
        merging_speed: 0.0,
        arrived: 0.0,
        speed_range,
        normalize,
    };
    for (name, v) in w {
        let slot = match name.as_str() {
            "collision_reward" => &mut out.collision,
            "right_lane_reward" => &mut out.right_lane,
            "high_speed_reward" => &mut out.high_speed,
            "lane_change_reward" => &mut out.lane_change,
            "merging_speed_reward" => &mut out.merging_speed,
            "arrived_reward" => &mut out.arrived,
            other => return Err(CoreError::UnknownChoice { arg: "weights", got: other.to_string(), choices: WEIGHT_NAMES }),
        };
        *slot = *v;
    }
    Ok(out)
}

fn actions_from(actions: &Bound<'_, PyAny>) -> Result<Array1<f64>, CoreError> {
    if let Ok(a) = actions.extract::<PyReadonlyArray1<'_, i64>>() {
        return Ok(a.as_array().mapv(|v| v as f64));
    }
    if let Ok(a) = actions.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(a.as_array().to_owned());
    }
    Err(CoreError::dtype("actions", "a 1-D int64 or float64 array [M] of action codes", describe(actions)))
}

fn with_batch<'py, T: Send>(
    obs: &Bound<'py, PyAny>,
    actions: &Bound<'py, PyAny>,
    f: impl FnOnce(ArrayView2<'_, f64>, ArrayView1<'_, f64>) -> Result<T, CoreError> + Send,
) -> PyResult<T> {
    let (o, a) = guarded(|| Ok::<_, CoreError>((f64_array::<ndarray::Ix2>(obs, "obs")?, actions_from(actions)?)))?;
    let view = o.as_array();
    obs.py().detach(|| guarded(|| f(view, a.view())))
}

#[pymethods]
impl HighwayRewardKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (*, form, features, ranges, vehicles, absolute, weights, speed_range, normalize, target_speeds, frames, dt, tau_speed, tau_lateral, collision_frames, lanes, actions, exits, ramp, vehicle_size))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        form: &str,
        features: Vec<String>,
        ranges: Vec<(String, f64, f64)>,
        vehicles: PyIndex,
        absolute: bool,
        weights: HashMap<String, f64>,
        speed_range: (f64, f64),
        normalize: bool,
        target_speeds: Vec<f64>,
        frames: PyIndex,
        dt: f64,
        tau_speed: f64,
        tau_lateral: f64,
        collision_frames: PyIndex,
        lanes: Option<(usize, f64)>,
        actions: Vec<(i8, i8, bool)>,
        exits: Vec<(f64, f64, f64, f64, f64, f64)>,
        ramp: Option<(f64, f64, f64, f64, f64)>,
        vehicle_size: (f64, f64),
    ) -> PyResult<Self> {
        crate::error::guard_py(|| {
            let inner = guarded(|| {
                let params = HighwayRewardParams {
                    form: form.parse::<RewardForm>()?,
                    layout: FeatureLayout::from_names(&features, &ranges, vehicles.get("vehicles")?, absolute)?,
                    weights: weights_from(&weights, speed_range, normalize)?,
                    ego: EgoModel {
                        target_speeds,
                        frames: frames.get("frames")?,
                        dt,
                        tau_speed,
                        tau_lateral,
                        collision_frames: collision_frames.get("collision_frames")?,
                    },
                    lanes: lanes.map(|(count, width)| StraightLanes { count, width }),
                    actions: actions.into_iter().map(|(lane_shift, speed_shift, lane_change)| MetaAction { lane_shift, speed_shift, lane_change }).collect(),
                    exits: exits
                        .into_iter()
                        .map(|(x, y, dx, dy, min_longitudinal, half_width)| ExitZone { origin: (x, y), direction: (dx, dy), min_longitudinal, half_width })
                        .collect(),
                    ramp: ramp.map(|(x_min, x_max, y_centre, half_width, target_speed)| RampZone { x_range: (x_min, x_max), y_centre, half_width, target_speed }),
                    vehicle_size,
                };
                HighwayReward::new(params)
            })?;
            Ok(HighwayRewardKernel { inner })
        })
    }

    /// `[M]` rewards of `[M, V*F]` float64 observations and `[M]` action codes.
    fn rewards<'py>(&self, obs: &Bound<'py, PyAny>, actions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::error::guard_py(|| {
            let out = with_batch(obs, actions, |o, a| self.inner.rewards(o, a))?;
            Ok(out.into_pyarray(obs.py()))
        })
    }

    /// The unweighted terms, a dict of name to `[M]` float64.
    fn terms<'py>(&self, obs: &Bound<'py, PyAny>, actions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let py = obs.py();
            let terms = with_batch(obs, actions, |o, a| self.inner.terms(o, a))?;
            let out = PyDict::new(py);
            for (c, name) in TERM_NAMES.iter().enumerate() {
                let col: Array1<f64> = terms.iter().map(|t| t.values()[c]).collect();
                out.set_item(*name, col.into_pyarray(py))?;
            }
            Ok(out)
        })
    }

    /// Features per vehicle row.
    #[getter]
    fn features(&self) -> PyResult<usize> {
        guarded(|| Ok::<_, CoreError>(self.inner.params().layout.features))
    }

    /// Vehicle rows.
    #[getter]
    fn vehicles(&self) -> PyResult<usize> {
        guarded(|| Ok::<_, CoreError>(self.inner.params().layout.vehicles))
    }
}

/// Adds this oracle's classes and functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<HighwayRewardKernel>()?;
    Ok(())
}
