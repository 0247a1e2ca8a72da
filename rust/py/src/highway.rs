//! Bindings of `rad_highway`: `HighwaySim` (one twin env), `HighwaySnapshot` (an opaque clone of
//! one), `HighwayScene` (the scenes a snapshot's observations describe, `rad_highway::scene`) and `HighwayVecSim` (N members stepped in one call, the GIL released, over `threads` OS
//! threads, with gymnasium's NEXT_STEP autoreset). Configs and states cross as plain Python
//! dicts; `rad_highway::HighwayError` becomes `rad_wrappers.error.UnsupportedConfigError` or
//! `InvalidArgumentError`, and a panic becomes `InternalError`.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use rad_highway::env::{Env, Info, StepOut};
use rad_highway::scene::Scene;
use rad_highway::{Dict, HighwayError, Value};
use crate::args::PyIndex;
use std::sync::{Mutex, MutexGuard};

type HResult<T> = Result<T, HighwayError>;

/// Runs `f` inside the extension's one guard: its error onto `rad_wrappers.error`, a panic onto
/// `InternalError`.
fn guarded<T>(f: impl FnOnce() -> HResult<T>) -> PyResult<T> {
    crate::error::guard(f)
}

/// Locks `m`; a lock poisoned by an earlier panic is an internal error, not a bad argument.
fn lock<T>(m: &Mutex<T>) -> HResult<MutexGuard<'_, T>> {
    m.lock().map_err(|_| HighwayError::internal("the sim's lock is poisoned by an earlier internal error; make a new sim"))
}

/// The most members a vector sim takes: each is a whole env, stepped in one call.
const MAX_MEMBERS: usize = 1 << 16;

/// `v` as an `usize`, or an `InvalidArgument` on `arg`.
fn index_arg(v: &PyIndex, arg: &'static str) -> HResult<usize> {
    v.get::<usize>(arg).map_err(|e| HighwayError::invalid(arg, e.to_string()))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an object".to_string())
}

/// A Python config / state value as a [`Value`] (`path` names it in errors).
fn to_value(obj: &Bound<'_, PyAny>, path: &str) -> HResult<Value> {
    let bad = |what: String| HighwayError::invalid(path.to_string(), what);
    if obj.is_none() {
        return Ok(Value::None);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.is_truthy().map_err(|e| bad(e.to_string()))?));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::Int(i));
        }
        return obj
            .extract::<u128>()
            .map(Value::Big)
            .map_err(|_| bad(format!("{path}: int out of range")));
    }
    if obj.is_instance_of::<PyFloat>() {
        return obj.extract::<f64>().map(Value::Float).map_err(|e| bad(e.to_string()));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::Str(s.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut out = Dict::new();
        for (k, v) in d.iter() {
            let key = k
                .cast::<PyString>()
                .map(|s| s.to_string())
                .map_err(|_| bad(format!("{path}: dict keys must be strings, got {}", type_name(&k))))?;
            let val = to_value(&v, &format!("{path}.{key}"))?;
            out.0.push((key, val));
        }
        return Ok(Value::Dict(out));
    }
    if let Ok(l) = obj.cast::<PyList>() {
        return l.iter().enumerate().map(|(i, v)| to_value(&v, &format!("{path}[{i}]"))).collect::<HResult<_>>().map(Value::List);
    }
    if let Ok(t) = obj.cast::<PyTuple>() {
        return t.iter().enumerate().map(|(i, v)| to_value(&v, &format!("{path}[{i}]"))).collect::<HResult<_>>().map(Value::List);
    }
    // numpy scalars and arrays: through .tolist() / .item()
    if obj.hasattr("tolist").unwrap_or(false) {
        if let Ok(v) = obj.call_method0("tolist") {
            if !v.is(obj) {
                return to_value(&v, path);
            }
        }
    }
    Err(bad(format!("{path}: cannot take a value of type {}", type_name(obj))))
}

fn to_dict(obj: &Bound<'_, PyAny>, path: &str) -> HResult<Dict> {
    match to_value(obj, path)? {
        Value::Dict(d) => Ok(d),
        _ => Err(HighwayError::invalid(path.to_string(), format!("{path} must be a dict, got {}", type_name(obj)))),
    }
}

fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::None => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Int(i) => i.into_pyobject(py)?.into_any(),
        Value::Big(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(f) => PyFloat::new(py, *f).into_any(),
        Value::Str(s) => PyString::new(py, s).into_any(),
        Value::List(l) => {
            let items = l.iter().map(|x| from_value(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Dict(d) => from_dict(py, d)?.into_any(),
    })
}

fn from_dict<'py>(py: Python<'py>, d: &Dict) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (k, v) in d.iter() {
        out.set_item(k, from_value(py, v)?)?;
    }
    Ok(out)
}

/// The little-endian 32-bit words of a non-negative Python int (numpy's SeedSequence entropy).
fn seed_words(seed: &Bound<'_, PyAny>) -> HResult<Vec<u32>> {
    let py = seed.py();
    let bad = |m: String| HighwayError::invalid("seed", m);
    if seed.is_instance_of::<PyBool>() || seed.is_instance_of::<PyFloat>() {
        return Err(bad(format!("seed must be a non-negative int, got {}", type_name(seed))));
    }
    let index = py.import("operator").and_then(|m| m.getattr("index")).map_err(|e| bad(e.to_string()))?;
    let mut n = index
        .call1((seed,))
        .map_err(|_| bad(format!("seed must be a non-negative int, got {}", type_name(seed))))?;
    if n.lt(0).map_err(|e| bad(e.to_string()))? {
        return Err(bad("seed must be a non-negative int".to_string()));
    }
    let mut words = Vec::new();
    loop {
        words.push(n.bitand(0xffff_ffffu32).and_then(|w| w.extract::<u32>()).map_err(|e| bad(e.to_string()))?);
        n = n.rshift(32).map_err(|e| bad(e.to_string()))?;
        if !n.is_truthy().map_err(|e| bad(e.to_string()))? {
            return Ok(words);
        }
    }
}

fn opt_seed(seed: Option<&Bound<'_, PyAny>>) -> HResult<Option<Vec<u32>>> {
    match seed {
        None => Ok(None),
        Some(s) if s.is_none() => Ok(None),
        Some(s) => seed_words(s).map(Some),
    }
}

fn action_index(a: &Bound<'_, PyAny>) -> HResult<i64> {
    if let Ok(i) = a.extract::<i64>() {
        return Ok(i);
    }
    let py = a.py();
    py.import("builtins")
        .and_then(|b| b.getattr("int"))
        .and_then(|int| int.call1((a,)))
        .and_then(|i| i.extract::<i64>())
        .map_err(|_| HighwayError::invalid("action", format!("action must be an int, got {}", type_name(a))))
}

fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("speed", info.speed)?;
    d.set_item("crashed", info.crashed)?;
    d.set_item("action", info.action.unwrap_or(-1))?;
    let r = PyDict::new(py);
    for (k, v) in &info.rewards {
        r.set_item(*k, *v)?;
    }
    d.set_item("rewards", r)?;
    for (k, v) in &info.extra {
        d.set_item(*k, from_value(py, v)?)?;
    }
    Ok(d)
}

fn obs_array<'py>(py: Python<'py>, buf: &[f32], shape: (usize, usize)) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_slice(py, buf).reshape([shape.0, shape.1])?.into_any())
}

struct Sim {
    env: Env,
    obs: Vec<f32>,
    /// Whether `obs` is the observation the env last returned (not after `set_state`).
    fresh: bool,
}

impl Sim {
    fn new(env_id: &str, config: Option<&Dict>) -> HResult<Self> {
        let mut env = Env::new(env_id, config)?;
        let mut obs = vec![0.0f32; env.obs_len()];
        env.reset(None, &mut obs);
        Ok(Self { env, obs, fresh: true })
    }
}

/// One twin env; see `_core.pyi`.
#[pyclass(module = "rad_wrappers._core", name = "HighwaySim")]
pub struct HighwaySim {
    inner: Mutex<Sim>,
}

/// An opaque copy of a whole `HighwaySim` (its generator included).
#[pyclass(module = "rad_wrappers._core", name = "HighwaySnapshot", frozen)]
pub struct HighwaySnapshot {
    env: Env,
    /// The observation the sim last returned, where known.
    obs: Option<Vec<f32>>,
}

#[pymethods]
impl HighwaySnapshot {
    /// The env id of the snapshotted sim.
    #[getter]
    fn env_id(&self) -> PyResult<String> {
        crate::error::guard_py(|| Ok(self.env.env_id().to_string()))
    }
}

/// The scenes the observations of one snapshot describe; see `_core.pyi`.
#[pyclass(module = "rad_wrappers._core", name = "HighwayScene", frozen)]
pub struct HighwayScene {
    scene: Scene,
    shape: (usize, usize),
}

/// The most OS threads `HighwayScene.step_batch` takes.
const MAX_SCENE_THREADS: usize = 256;

#[pymethods]
impl HighwayScene {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (snapshot, reference=None))]
    fn new(snapshot: &HighwaySnapshot, reference: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        crate::error::guard_py(|| {
            let given: Option<Vec<f32>> = match reference {
                Some(r) if !r.is_none() => Some(guarded(|| {
                    let a: PyReadonlyArray1<'_, f32> = r.extract().map_err(|_| {
                        HighwayError::invalid("reference", "reference must be a flat float32 array of one observation")
                    })?;
                    Ok(a.as_array().iter().copied().collect())
                })?),
                _ => None,
            };
            guarded(|| {
                let scene = Scene::new(&snapshot.env, given.as_deref().or(snapshot.obs.as_deref()))?;
                let shape = scene.env().obs_shape();
                Ok(Self { scene, shape })
            })
        })
    }

    #[getter]
    fn env_id(&self) -> PyResult<String> {
        crate::error::guard_py(|| Ok(self.scene.env().env_id().to_string()))
    }

    #[getter]
    fn n_actions(&self) -> PyResult<usize> {
        crate::error::guard_py(|| Ok(self.scene.env().n_actions()))
    }

    /// The observation the snapshot's env shows.
    #[getter]
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::error::guard_py(|| obs_array(py, self.scene.current(), self.shape))
    }

    /// `(rewards [M] float64, terminated [M] bool)` of one policy step of each row's scene.
    #[pyo3(signature = (observations, actions, threads=PyIndex::of(1)), text_signature = "(self, observations, actions, threads=1)")]
    #[allow(clippy::type_complexity)]
    fn step_batch<'py>(
        &self,
        py: Python<'py>,
        observations: &Bound<'py, PyAny>,
        actions: &Bound<'py, PyAny>,
        threads: PyIndex,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        crate::error::guard_py(|| {
            let len = self.shape.0 * self.shape.1;
            let (obs, acts, threads) = guarded(|| {
                let obs: PyReadonlyArray2<'py, f32> = observations.extract().map_err(|_| {
                    HighwayError::invalid("observations", format!("observations must be a float32 array of shape (M, {len})"))
                })?;
                let acts: PyReadonlyArray1<'py, i64> = actions
                    .extract()
                    .map_err(|_| HighwayError::invalid("actions", "actions must be an int64 array of shape (M,)"))?;
                let threads = index_arg(&threads, "threads")?;
                if threads == 0 || threads > MAX_SCENE_THREADS {
                    return Err(HighwayError::invalid("threads", format!("threads must be in [1, {MAX_SCENE_THREADS}], got {threads}")));
                }
                let dims = obs.as_array().dim();
                if dims.1 != len {
                    return Err(HighwayError::invalid(
                        "observations",
                        format!("observations must have {len} columns ({} rows x {} features), got {}", self.shape.0, self.shape.1, dims.1),
                    ));
                }
                if acts.as_array().len() != dims.0 {
                    return Err(HighwayError::invalid(
                        "actions",
                        format!("actions has {} entries for {} observations: pass one per observation", acts.as_array().len(), dims.0),
                    ));
                }
                let flat: Vec<f32> = obs.as_array().iter().copied().collect();
                let acts: Vec<i64> = acts.as_array().iter().copied().collect();
                Ok((flat, acts, threads))
            })?;
            let scene = &self.scene;
            let results = py.detach(|| {
                guarded(|| {
                    let m = acts.len();
                    let run = |lo: usize, hi: usize| -> HResult<Vec<(f64, bool)>> {
                        (lo..hi).map(|i| scene.step(&obs[i * len..(i + 1) * len], acts[i])).collect()
                    };
                    let threads = threads.min(m.max(1));
                    if threads <= 1 {
                        return run(0, m);
                    }
                    let chunk = m.div_ceil(threads);
                    let parts: Vec<HResult<Vec<(f64, bool)>>> = std::thread::scope(|sc| {
                        let handles: Vec<_> =
                            (0..threads).map(|t| (t * chunk, ((t + 1) * chunk).min(m))).map(|(lo, hi)| sc.spawn(move || run(lo, hi))).collect();
                        handles
                            .into_iter()
                            .map(|h| h.join().unwrap_or_else(|_| Err(HighwayError::internal("a scene thread panicked"))))
                            .collect()
                    });
                    let mut out = Vec::with_capacity(m);
                    for p in parts {
                        out.extend(p?);
                    }
                    Ok(out)
                })
            })?;
            let rewards = PyArray1::from_vec(py, results.iter().map(|r| r.0).collect::<Vec<f64>>()).into_any();
            let term = PyArray1::from_vec(py, results.iter().map(|r| r.1).collect::<Vec<bool>>()).into_any();
            Ok((rewards, term))
        })
    }

    fn __repr__(&self) -> PyResult<String> {
        crate::error::guard_py(|| Ok(format!("HighwayScene({:?})", self.scene.env().env_id())))
    }
}

#[pymethods]
impl HighwaySim {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (env_id, config=None))]
    fn new(env_id: &str, config: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        crate::error::guard_py(|| {
            let sim = guarded(|| {
                let cfg = match config {
                    Some(c) if !c.is_none() => Some(to_dict(c, "config")?),
                    _ => None,
                };
                Sim::new(env_id, cfg.as_ref())
            })?;
            Ok(Self { inner: Mutex::new(sim) })
        })
    }

    /// highway-env's `<EnvClass>.default_config()` for `env_id`.
    #[staticmethod]
    fn default_config<'py>(py: Python<'py>, env_id: &str) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let d = guarded(|| Env::default_config(env_id))?;
            from_dict(py, &d)
        })
    }

    /// The env ids the twin implements.
    #[staticmethod]
    fn env_ids() -> PyResult<Vec<String>> {
        crate::error::guard_py(|| Ok(Env::env_ids().iter().map(|s| s.to_string()).collect()))
    }

    #[getter]
    fn env_id(&self) -> PyResult<String> {
        guarded(|| Ok(lock(&self.inner)?.env.env_id().to_string()))
    }

    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let d = guarded(|| Ok(lock(&self.inner)?.env.config().clone()))?;
            from_dict(py, &d)
        })
    }

    #[getter]
    fn observation_shape(&self) -> PyResult<(usize, usize)> {
        guarded(|| Ok(lock(&self.inner)?.env.obs_shape()))
    }

    #[getter]
    fn n_actions(&self) -> PyResult<usize> {
        guarded(|| Ok(lock(&self.inner)?.env.n_actions()))
    }

    #[getter]
    fn seeded(&self) -> PyResult<bool> {
        guarded(|| Ok(lock(&self.inner)?.env.core.seeded))
    }

    /// `reset(seed)` -> `(obs, info)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<&Bound<'py, PyAny>>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        crate::error::guard_py(|| {
            let words = guarded(|| opt_seed(seed))?;
            let (obs, info, shape) = guarded(|| {
                let mut g = lock(&self.inner)?;
                let s = &mut *g;
                let info = s.env.reset(words.as_deref(), &mut s.obs);
                s.fresh = true;
                Ok((s.obs.clone(), info, s.env.obs_shape()))
            })?;
            Ok((obs_array(py, &obs, shape)?, info_dict(py, &info)?))
        })
    }

    /// `step(action)` -> `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool, Bound<'py, PyDict>)> {
        crate::error::guard_py(|| {
            let a = guarded(|| action_index(action))?;
            let (out, obs_a) = {
                let mut g = guarded(|| lock(&self.inner))?;
                let s = &mut *g;
                let out: StepOut = guarded(|| s.env.step(a, &mut s.obs))?;
                s.fresh = true;
                (out, obs_array(py, &s.obs, s.env.obs_shape())?)
            };
            Ok((obs_a, out.reward, out.terminated, out.truncated, info_dict(py, &out.info)?))
        })
    }

    /// The current observation (`observation_type.observe()`).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::error::guard_py(|| {
            let mut g = guarded(|| lock(&self.inner))?;
            let s = &mut *g;
            guarded(|| {
                s.env.observe(&mut s.obs);
                s.fresh = true;
                Ok(())
            })?;
            obs_array(py, &s.obs, s.env.obs_shape())
        })
    }

    /// The state dict (see `rad_wrappers.highway.state`).
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let d = guarded(|| Ok(rad_highway::state::export(&lock(&self.inner)?.env)))?;
            from_dict(py, &d)
        })
    }

    /// Loads a state dict.
    fn set_state(&self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let d = to_dict(state, "state")?;
                let mut g = lock(&self.inner)?;
                rad_highway::state::import(&mut g.env, &d)?;
                let len = g.env.obs_len();
                g.obs.resize(len, 0.0);
                g.fresh = false;
                Ok(())
            })
        })
    }

    /// An opaque clone of the whole sim.
    fn snapshot(&self) -> PyResult<HighwaySnapshot> {
        guarded(|| {
            let g = lock(&self.inner)?;
            Ok(HighwaySnapshot { env: g.env.clone(), obs: g.fresh.then(|| g.obs.clone()) })
        })
    }

    /// Restores a snapshot taken from a sim of the same env id.
    fn restore(&self, snapshot: &HighwaySnapshot) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let mut g = lock(&self.inner)?;
                if snapshot.env.env_id() != g.env.env_id() {
                    return Err(HighwayError::invalid(
                        "snapshot",
                        format!("snapshot of {:?} cannot restore a {:?} sim", snapshot.env.env_id(), g.env.env_id()),
                    ));
                }
                g.env = snapshot.env.clone();
                let len = g.env.obs_len();
                match &snapshot.obs {
                    Some(o) => {
                        g.obs.clone_from(o);
                        g.fresh = true;
                    }
                    None => {
                        g.obs.resize(len, 0.0);
                        g.fresh = false;
                    }
                }
                Ok(())
            })
        })
    }

    fn __repr__(&self) -> PyResult<String> {
        guarded(|| Ok(format!("HighwaySim({:?})", lock(&self.inner)?.env.env_id())))
    }
}

/// One member's outcome in a vector step.
struct Slot {
    reward: f64,
    terminated: bool,
    truncated: bool,
    info: Info,
}

struct Vec_ {
    envs: Vec<Env>,
    done: Vec<bool>,
    obs: Vec<f32>,
    /// Per member, whether its slice of `obs` is the observation it last returned.
    fresh: Vec<bool>,
    threads: usize,
}

/// N twin envs stepped together; see `_core.pyi`.
#[pyclass(module = "rad_wrappers._core", name = "HighwayVecSim")]
pub struct HighwayVecSim {
    inner: Mutex<Vec_>,
    env_id: String,
    shape: (usize, usize),
    n_actions: usize,
    num_envs: usize,
    threads: usize,
}

/// One member's work in a batched call: (index, env, done flag, its observation slice).
type MemberWork<'a> = dyn Fn(usize, &mut Env, &mut bool, &mut [f32]) -> HResult<Slot> + Sync + 'a;

fn run_members(
    envs: &mut [Env],
    done: &mut [bool],
    obs: &mut [f32],
    len: usize,
    threads: usize,
    work: &MemberWork<'_>,
) -> HResult<Vec<Slot>> {
    let n = envs.len();
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return envs
            .iter_mut()
            .zip(done.iter_mut())
            .zip(obs.chunks_mut(len))
            .enumerate()
            .map(|(i, ((e, d), o))| work(i, e, d, o))
            .collect();
    }
    let per = n.div_ceil(threads);
    let results: Vec<HResult<Vec<Slot>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = envs
            .chunks_mut(per)
            .zip(done.chunks_mut(per))
            .zip(obs.chunks_mut(per * len))
            .enumerate()
            .map(|(c, ((es, ds), os))| {
                scope.spawn(move || {
                    es.iter_mut()
                        .zip(ds.iter_mut())
                        .zip(os.chunks_mut(len))
                        .enumerate()
                        .map(|(k, ((e, d), o))| work(c * per + k, e, d, o))
                        .collect::<HResult<Vec<Slot>>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(HighwayError::internal("a member's thread panicked"))))
            .collect()
    });
    let mut out = Vec::with_capacity(n);
    for r in results {
        out.extend(r?);
    }
    Ok(out)
}

fn batch_infos<'py>(py: Python<'py>, slots: &[Slot]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&Slot) -> f64| slots.iter().map(f).collect::<Vec<f64>>();
    d.set_item("speed", PyArray1::from_vec(py, col(&|s| s.info.speed)))?;
    d.set_item("crashed", PyArray1::from_vec(py, slots.iter().map(|s| s.info.crashed).collect::<Vec<bool>>()))?;
    d.set_item("action", PyArray1::from_vec(py, slots.iter().map(|s| s.info.action.unwrap_or(-1)).collect::<Vec<i64>>()))?;
    let r = PyDict::new(py);
    if let Some(first) = slots.first() {
        for (k, (name, _)) in first.info.rewards.iter().enumerate() {
            let v: Vec<f64> = slots.iter().map(|s| s.info.rewards.get(k).map_or(f64::NAN, |x| x.1)).collect();
            r.set_item(*name, PyArray1::from_vec(py, v))?;
        }
        for (k, (name, _)) in first.info.extra.iter().enumerate() {
            let vals: Vec<&Value> = slots.iter().filter_map(|s| s.info.extra.get(k).map(|x| &x.1)).collect();
            if vals.iter().all(|v| matches!(v, Value::Float(_))) {
                let v: Vec<f64> = vals.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect();
                d.set_item(*name, PyArray1::from_vec(py, v))?;
            } else if vals.iter().all(|v| matches!(v, Value::Bool(_))) {
                let v: Vec<bool> = vals.iter().map(|v| v.as_bool().unwrap_or(false)).collect();
                d.set_item(*name, PyArray1::from_vec(py, v))?;
            } else {
                let items = vals.iter().map(|v| from_value(py, v)).collect::<PyResult<Vec<_>>>()?;
                d.set_item(*name, PyList::new(py, items)?)?;
            }
        }
    }
    d.set_item("rewards", r)?;
    Ok(d)
}

impl HighwayVecSim {
    fn batch_obs<'py>(&self, py: Python<'py>, buf: &[f32]) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_slice(py, buf).reshape([self.num_envs, self.shape.0, self.shape.1])?.into_any())
    }
}

#[pymethods]
impl HighwayVecSim {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (env_id, config, num_envs, threads=PyIndex::of(1)), text_signature = "(env_id, config, num_envs, threads=1)")]
    fn new(env_id: &str, config: Option<&Bound<'_, PyAny>>, num_envs: PyIndex, threads: PyIndex) -> PyResult<Self> {
        crate::error::guard_py(|| {
            guarded(|| {
                let (num_envs, threads) = (index_arg(&num_envs, "num_envs")?, index_arg(&threads, "threads")?);
                if num_envs == 0 {
                    return Err(HighwayError::invalid("num_envs", "num_envs must be >= 1"));
                }
                if num_envs > MAX_MEMBERS {
                    return Err(HighwayError::invalid("num_envs", format!("num_envs is {num_envs}: pass at most {MAX_MEMBERS} members")));
                }
                if threads == 0 {
                    return Err(HighwayError::invalid("threads", "threads must be >= 1"));
                }
                let cfg = match config {
                    Some(c) if !c.is_none() => Some(to_dict(c, "config")?),
                    _ => None,
                };
                let first = Sim::new(env_id, cfg.as_ref())?;
                let shape = first.env.obs_shape();
                let n_actions = first.env.n_actions();
                let len = first.env.obs_len();
                let envs = vec![first.env; num_envs];
                let inner = Vec_ { envs, done: vec![false; num_envs], obs: vec![0.0; num_envs * len], fresh: vec![false; num_envs], threads };
                Ok(Self { inner: Mutex::new(inner), env_id: env_id.to_string(), shape, n_actions, num_envs, threads })
            })
        })
    }

    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        crate::error::guard_py(|| Ok(self.num_envs))
    }
    #[getter]
    fn threads(&self) -> PyResult<usize> {
        crate::error::guard_py(|| Ok(self.threads))
    }
    #[getter]
    fn env_id(&self) -> PyResult<String> {
        crate::error::guard_py(|| Ok(self.env_id.clone()))
    }
    #[getter]
    fn observation_shape(&self) -> PyResult<(usize, usize)> {
        crate::error::guard_py(|| Ok(self.shape))
    }
    #[getter]
    fn n_actions(&self) -> PyResult<usize> {
        crate::error::guard_py(|| Ok(self.n_actions))
    }

    /// `reset(seeds)` -> `(obs[N, ...], infos)`.
    fn reset<'py>(&self, py: Python<'py>, seeds: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        crate::error::guard_py(|| {
            let words: Vec<Option<Vec<u32>>> = guarded(|| {
                let list: Vec<Bound<'py, PyAny>> = seeds
                    .try_iter()
                    .and_then(|it| it.collect::<PyResult<Vec<_>>>())
                    .map_err(|_| HighwayError::invalid("seeds", "seeds must be a list of num_envs ints or None"))?;
                if list.len() != self.num_envs {
                    return Err(HighwayError::invalid(
                        "seeds",
                        format!("seeds must have num_envs = {} entries, got {}", self.num_envs, list.len()),
                    ));
                }
                list.iter().map(|s| opt_seed(Some(s))).collect()
            })?;
            let len = self.shape.0 * self.shape.1;
            let (slots, obs) = py.detach(|| {
                guarded(|| {
                    let mut g = lock(&self.inner)?;
                    let s = &mut *g;
                    let work = |i: usize, e: &mut Env, d: &mut bool, o: &mut [f32]| -> HResult<Slot> {
                        *d = false;
                        let info = e.reset(words[i].as_deref(), o);
                        Ok(Slot { reward: 0.0, terminated: false, truncated: false, info })
                    };
                    let slots = run_members(&mut s.envs, &mut s.done, &mut s.obs, len, s.threads, &work)?;
                    s.fresh.iter_mut().for_each(|f| *f = true);
                    Ok((slots, s.obs.clone()))
                })
            })?;
            Ok((self.batch_obs(py, &obs)?, batch_infos(py, &slots)?))
        })
    }

    /// `step(actions)` -> `(obs[N, ...], rewards[N], terminated[N], truncated[N], infos)`, with
    /// NEXT_STEP autoreset.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        crate::error::guard_py(|| {
            let acts: Vec<i64> = guarded(|| {
                let np = py.import("numpy").map_err(|e| HighwayError::invalid("actions", e.to_string()))?;
                let arr = np
                    .call_method1("asarray", (actions,))
                    .and_then(|a| a.call_method1("reshape", (-1,)))
                    .and_then(|a| a.call_method1("astype", ("int64",)))
                    .and_then(|a| a.call_method0("tolist"))
                    .and_then(|l| l.extract::<Vec<i64>>())
                    .map_err(|_| HighwayError::invalid("actions", "actions must be an int array of shape (num_envs,)"))?;
                if arr.len() != self.num_envs {
                    return Err(HighwayError::invalid(
                        "actions",
                        format!("actions must have num_envs = {} entries, got {}", self.num_envs, arr.len()),
                    ));
                }
                Ok(arr)
            })?;
            let len = self.shape.0 * self.shape.1;
            let (slots, obs) = py.detach(|| {
                guarded(|| {
                    let mut g = lock(&self.inner)?;
                    let s = &mut *g;
                    let work = |i: usize, e: &mut Env, d: &mut bool, o: &mut [f32]| -> HResult<Slot> {
                        if *d {
                            *d = false;
                            let info = e.reset(None, o);
                            return Ok(Slot { reward: 0.0, terminated: false, truncated: false, info });
                        }
                        let out = e.step(acts[i], o)?;
                        *d = out.terminated || out.truncated;
                        Ok(Slot { reward: out.reward, terminated: out.terminated, truncated: out.truncated, info: out.info })
                    };
                    let slots = run_members(&mut s.envs, &mut s.done, &mut s.obs, len, s.threads, &work)?;
                    s.fresh.iter_mut().for_each(|f| *f = true);
                    Ok((slots, s.obs.clone()))
                })
            })?;
            let rewards = PyArray1::from_vec(py, slots.iter().map(|s| s.reward).collect::<Vec<f64>>()).into_any();
            let term = PyArray1::from_vec(py, slots.iter().map(|s| s.terminated).collect::<Vec<bool>>()).into_any();
            let trunc = PyArray1::from_vec(py, slots.iter().map(|s| s.truncated).collect::<Vec<bool>>()).into_any();
            Ok((self.batch_obs(py, &obs)?, rewards, term, trunc, batch_infos(py, &slots)?))
        })
    }

    /// The state dict of member `i`.
    fn get_state<'py>(&self, py: Python<'py>, i: PyIndex) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let d = guarded(|| {
                let i = index_arg(&i, "i")?;
                let g = lock(&self.inner)?;
                let e = g.envs.get(i).ok_or_else(|| HighwayError::invalid("i", format!("member index {i} out of range")))?;
                Ok(rad_highway::state::export(e))
            })?;
            from_dict(py, &d)
        })
    }

    /// An opaque copy of member `i`.
    fn snapshot(&self, i: PyIndex) -> PyResult<HighwaySnapshot> {
        guarded(|| {
            let i = index_arg(&i, "i")?;
            let g = lock(&self.inner)?;
            let e = g.envs.get(i).ok_or_else(|| HighwayError::invalid("i", format!("member index {i} out of range")))?;
            let len = self.shape.0 * self.shape.1;
            Ok(HighwaySnapshot { env: e.clone(), obs: g.fresh[i].then(|| g.obs[i * len..(i + 1) * len].to_vec()) })
        })
    }

    /// Loads a state dict into member `i` (its episode continues from there).
    fn set_state(&self, i: PyIndex, state: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let i = index_arg(&i, "i")?;
                let d = to_dict(state, "state")?;
                let mut g = lock(&self.inner)?;
                if i >= g.envs.len() {
                    return Err(HighwayError::invalid("i", format!("member index {i} out of range")));
                }
                let mut e = g.envs[i].clone();
                rad_highway::state::import(&mut e, &d)?;
                if e.obs_len() != self.shape.0 * self.shape.1 {
                    return Err(HighwayError::invalid("state", "the state's config changes the observation shape"));
                }
                g.envs[i] = e;
                g.done[i] = false;
                g.fresh[i] = false;
                Ok(())
            })
        })
    }
}

/// Adds this module's classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<HighwaySim>()?;
    m.add_class::<HighwaySnapshot>()?;
    m.add_class::<HighwayScene>()?;
    m.add_class::<HighwayVecSim>()?;
    Ok(())
}
