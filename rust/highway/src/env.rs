//! The env loop (`AbstractEnv`): config, reset, step with `simulation_frequency` /
//! `policy_frequency`, `DiscreteMetaAction`, the Kinematics observation, and the scenario hooks.

use crate::error::{HighwayError, Result};
use crate::observation::{self, ObsConfig};
use crate::rng::Generator;
use crate::road::Road;
use crate::scenario::Scenario;
use crate::value::{dict, Dict, Value};
use crate::vehicle::{IdmParams, MetaAction};

/// `DiscreteMetaAction`'s options.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionConfig {
    pub longitudinal: bool,
    pub lateral: bool,
    pub target_speeds: Vec<f64>,
    /// Index -> label (`ACTIONS_ALL`, `ACTIONS_LONGI` or `ACTIONS_LAT`).
    pub actions: Vec<MetaAction>,
}

/// `MDPVehicle.DEFAULT_TARGET_SPEEDS` = `np.linspace(20, 30, 3)`.
pub fn default_target_speeds() -> Vec<f64> {
    vec![20.0, 25.0, 30.0]
}

impl ActionConfig {
    /// Parses the `action` config dict (type `DiscreteMetaAction` only).
    pub fn parse(v: &Value) -> Result<Self> {
        let d = v.as_dict().ok_or_else(|| HighwayError::config("action", "action must be a dict"))?;
        const KNOWN: [&str; 4] = ["type", "longitudinal", "lateral", "target_speeds"];
        for k in d.keys() {
            if !KNOWN.contains(&k) {
                return Err(HighwayError::config(
                    format!("action.{k}"),
                    format!("action key {k:?} is not implemented by the Rust twin (DiscreteMetaAction takes {KNOWN:?})"),
                ));
            }
        }
        match d.get("type").and_then(|t| t.as_str()) {
            Some("DiscreteMetaAction") => {}
            other => {
                return Err(HighwayError::config(
                    "action.type",
                    format!("action type {other:?} is not implemented by the Rust twin (only \"DiscreteMetaAction\")"),
                ))
            }
        }
        let flag = |k: &str| -> Result<bool> {
            match d.get(k) {
                None => Ok(true),
                Some(Value::Bool(b)) => Ok(*b),
                Some(Value::Int(i)) => Ok(*i != 0),
                Some(_) => Err(HighwayError::config(format!("action.{k}"), format!("action.{k} must be a bool"))),
            }
        };
        let longitudinal = flag("longitudinal")?;
        let lateral = flag("lateral")?;
        let target_speeds = match d.get("target_speeds") {
            None | Some(Value::None) => default_target_speeds(),
            Some(Value::List(l)) => {
                let ts: Option<Vec<f64>> = l.iter().map(|x| x.as_f64()).collect();
                match ts {
                    Some(ts) if ts.len() >= 2 && ts.iter().all(|x| x.is_finite()) && ts[0] != ts[ts.len() - 1] => ts,
                    _ => {
                        return Err(HighwayError::config(
                            "action.target_speeds",
                            "action.target_speeds must be a list of at least 2 finite numbers with distinct ends",
                        ))
                    }
                }
            }
            Some(_) => return Err(HighwayError::config("action.target_speeds", "action.target_speeds must be a list")),
        };
        use MetaAction::*;
        let actions = match (longitudinal, lateral) {
            (true, true) => vec![LaneLeft, Idle, LaneRight, Faster, Slower],
            (true, false) => vec![Slower, Idle, Faster],
            (false, true) => vec![LaneLeft, Idle, LaneRight],
            (false, false) => {
                return Err(HighwayError::config("action.lateral", "at least longitudinal or lateral actions must be included"))
            }
        };
        Ok(Self { longitudinal, lateral, target_speeds, actions })
    }
}

/// `AbstractEnv.default_config()`.
pub fn abstract_default_config() -> Dict {
    dict([
        ("observation", Value::Dict(dict([("type", Value::s("Kinematics"))]))),
        ("action", Value::Dict(dict([("type", Value::s("DiscreteMetaAction"))]))),
        ("simulation_frequency", Value::Int(15)),
        ("policy_frequency", Value::Int(1)),
        ("other_vehicles_type", Value::s("highway_env.vehicle.behavior.IDMVehicle")),
        ("screen_width", Value::Int(600)),
        ("screen_height", Value::Int(150)),
        ("centering_position", Value::List(vec![Value::f(0.3), Value::f(0.5)])),
        ("scaling", Value::f(5.5)),
        ("show_trajectories", Value::Bool(false)),
        ("render_agent", Value::Bool(true)),
        ("offscreen_rendering", Value::None),
        ("manual_control", Value::Bool(false)),
        ("real_time_rendering", Value::Bool(false)),
        ("neighbour_vehicles_connected_lanes", Value::Bool(false)),
    ])
}

/// Keys of the abstract config that only affect rendering (accepted and kept).
pub const RENDER_KEYS: [&str; 8] = [
    "screen_width",
    "screen_height",
    "centering_position",
    "scaling",
    "show_trajectories",
    "render_agent",
    "offscreen_rendering",
    "real_time_rendering",
];

/// A config number (`int` or `float`) at `key`.
pub fn num(cfg: &Dict, key: &str) -> Result<f64> {
    cfg.get(key)
        .and_then(|v| v.as_f64())
        .ok_or_else(|| HighwayError::config(key, format!("{key} must be a number")))
}

/// The largest config count (lanes, vehicles, frequencies) the twin takes: far past any
/// highway-env scenario, and small enough that the memory and time it sizes stay bounded.
pub const MAX_CONFIG_INT: i64 = 1 << 16;

/// A config int at `key`, in `[min, MAX_CONFIG_INT]`.
pub fn int(cfg: &Dict, key: &str, min: i64) -> Result<i64> {
    match cfg.get(key) {
        Some(Value::Int(i)) if *i >= min && *i <= MAX_CONFIG_INT => Ok(*i),
        _ => Err(HighwayError::config(key, format!("{key} must be an int in [{min}, {MAX_CONFIG_INT}]"))),
    }
}

/// A config bool at `key` (Python truthiness of a bool or int).
pub fn boolean(cfg: &Dict, key: &str) -> Result<bool> {
    match cfg.get(key) {
        Some(Value::Bool(b)) => Ok(*b),
        Some(Value::Int(i)) => Ok(*i != 0),
        _ => Err(HighwayError::config(key, format!("{key} must be a bool"))),
    }
}

/// Info of a reset or step.
#[derive(Clone, Debug, PartialEq)]
pub struct Info {
    pub speed: f64,
    pub crashed: bool,
    /// The action of the step (`None` on reset, where highway-env samples a random one).
    pub action: Option<i64>,
    pub rewards: Vec<(&'static str, f64)>,
    /// Env-specific keys.
    pub extra: Vec<(&'static str, Value)>,
}

/// The result of a step (the observation is written into the caller's buffer).
#[derive(Clone, Debug, PartialEq)]
pub struct StepOut {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: Info,
}

/// Everything of an env except the scenario's own parameters.
#[derive(Clone, Debug)]
pub struct Core {
    pub env_id: String,
    /// The effective config.
    pub config: Dict,
    pub simulation_frequency: i64,
    pub policy_frequency: i64,
    pub connected_lanes: bool,
    pub action: ActionConfig,
    pub obs: ObsConfig,
    /// The observation's resolved `features_range` (`None` until the first normalised observe).
    pub obs_range: Option<Vec<(String, [f64; 2])>>,
    pub idm: IdmParams,
    pub road: Road,
    /// Indices into `road.vehicles` of `controlled_vehicles`.
    pub controlled: Vec<usize>,
    pub rng: Generator,
    pub time: f64,
    pub steps: i64,
    pub seeded: bool,
}

impl Core {
    /// `env.vehicle`: the first controlled vehicle.
    pub fn ego(&self) -> &crate::vehicle::Vehicle {
        &self.road.vehicles[self.controlled[0]]
    }
}

/// A twin env: highway-env's `AbstractEnv` subclass for `env_id`.
#[derive(Clone, Debug)]
pub struct Env {
    pub core: Core,
    pub scenario: Scenario,
}

impl Env {
    /// The env ids the twin implements.
    pub fn env_ids() -> &'static [&'static str] {
        Scenario::IDS
    }

    /// highway-env's `<EnvClass>.default_config()` for `env_id`.
    pub fn default_config(env_id: &str) -> Result<Dict> {
        Scenario::default_config(env_id)
    }

    /// `gym.make(env_id, config=config)`: the id's defaults updated (shallow) with `config`.
    /// Not reset: call [`Env::reset`] before stepping.
    pub fn new(env_id: &str, config: Option<&Dict>) -> Result<Self> {
        let mut cfg = Self::default_config(env_id)?;
        if let Some(c) = config {
            cfg.update(c);
        }
        if matches!(cfg.get("offscreen_rendering"), Some(Value::None) | None) {
            cfg.set("offscreen_rendering", Value::Bool(true));
        }
        let (core_parts, scenario) = Self::parse(env_id, &cfg)?;
        let (simulation_frequency, policy_frequency, connected_lanes, action, obs) = core_parts;
        let idm = scenario.idm_params();
        let road = scenario.empty_road(connected_lanes);
        let core = Core {
            env_id: env_id.to_string(),
            config: cfg,
            simulation_frequency,
            policy_frequency,
            connected_lanes,
            action,
            obs,
            obs_range: None,
            idm,
            road,
            controlled: Vec::new(),
            rng: Generator::from_state(crate::rng::Pcg64State { state: 0, inc: 1, has_uint32: false, uinteger: 0 }),
            time: 0.0,
            steps: 0,
            seeded: false,
        };
        Ok(Self { core, scenario })
    }

    #[allow(clippy::type_complexity)]
    fn parse(env_id: &str, cfg: &Dict) -> Result<((i64, i64, bool, ActionConfig, ObsConfig), Scenario)> {
        let scenario = Scenario::new(env_id, cfg)?;
        for k in cfg.keys() {
            let common = abstract_default_config().contains(k);
            if !common && !scenario.knows_key(k) {
                return Err(HighwayError::config(k, format!("config key {k:?} is not implemented by the Rust twin of {env_id}")));
            }
        }
        let sim = int(cfg, "simulation_frequency", 1)?;
        let pol = int(cfg, "policy_frequency", 1)?;
        match cfg.get("other_vehicles_type").and_then(|v| v.as_str()) {
            Some("highway_env.vehicle.behavior.IDMVehicle") => {}
            other => {
                return Err(HighwayError::config(
                    "other_vehicles_type",
                    format!("other_vehicles_type {other:?} is not implemented by the Rust twin (only IDMVehicle)"),
                ))
            }
        }
        if boolean(cfg, "manual_control")? {
            return Err(HighwayError::config("manual_control", "manual_control=True is not implemented by the Rust twin"));
        }
        let connected = boolean(cfg, "neighbour_vehicles_connected_lanes")?;
        let action = ActionConfig::parse(cfg.get("action").unwrap_or(&Value::None))?;
        let obs = ObsConfig::parse(cfg.get("observation").unwrap_or(&Value::None))?;
        Ok(((sim, pol, connected, action, obs), scenario))
    }

    pub fn env_id(&self) -> &str {
        &self.core.env_id
    }
    pub fn config(&self) -> &Dict {
        &self.core.config
    }
    /// The Kinematics observation's shape.
    pub fn obs_shape(&self) -> (usize, usize) {
        self.core.obs.shape()
    }
    /// Number of floats of one observation.
    pub fn obs_len(&self) -> usize {
        let (r, c) = self.obs_shape();
        r * c
    }
    pub fn n_actions(&self) -> usize {
        self.core.action.actions.len()
    }

    /// `reset(seed=seed)`: `seed` as numpy's little-endian 32-bit words of a non-negative int;
    /// `None` keeps the current generator. Writes the observation into `obs`.
    pub fn reset(&mut self, seed: Option<&[u32]>, obs: &mut [f32]) -> Info {
        if let Some(words) = seed {
            self.core.rng = Generator::from_seed_words(words);
            self.core.seeded = true;
        }
        self.core.time = 0.0;
        self.core.steps = 0;
        self.core.obs_range = None;
        self.scenario.reset(&mut self.core);
        self.core.road.connected_lanes = self.core.connected_lanes;
        self.observe(obs);
        self.info(None)
    }

    /// `observation_type.observe()` into `obs`.
    pub fn observe(&mut self, obs: &mut [f32]) {
        let c = &mut self.core;
        let observer = c.controlled[0];
        observation::observe(&c.obs, &mut c.obs_range, &c.road, observer, &mut c.rng, obs);
    }

    fn info(&self, action: Option<i64>) -> Info {
        self.info_with(action, self.scenario.rewards(&self.core, action))
    }

    /// `_info(obs, action)` with its `_rewards(action)` already computed.
    fn info_with(&self, action: Option<i64>, rewards: Vec<(&'static str, f64)>) -> Info {
        let ego = self.core.ego();
        Info { speed: ego.speed, crashed: ego.crashed, action, rewards, extra: self.scenario.info_extra(&self.core) }
    }

    /// `step(action)`: writes the observation into `obs`.
    pub fn step(&mut self, action: i64, obs: &mut [f32]) -> Result<StepOut> {
        if action < 0 || action as usize >= self.n_actions() {
            return Err(HighwayError::invalid(
                "action",
                format!("action must be an int in [0, {}), got {action}", self.n_actions()),
            ));
        }
        if self.core.controlled.is_empty() {
            return Err(HighwayError::invalid("action", "the env has no controlled vehicle: call reset() first"));
        }
        self.core.time += 1.0 / self.core.policy_frequency as f64;
        self.simulate(Some(action as usize));
        self.observe(obs);
        let rewards = self.scenario.rewards(&self.core, Some(action));
        let reward = self.scenario.reward(&self.core, &rewards);
        let terminated = self.scenario.terminated(&self.core);
        let truncated = self.scenario.truncated(&self.core);
        let info = self.info_with(Some(action), rewards);
        self.scenario.after_step(&mut self.core);
        Ok(StepOut { reward, terminated, truncated, info })
    }

    /// `_simulate(action)`.
    fn simulate(&mut self, action: Option<usize>) {
        let frames = self.core.simulation_frequency.div_euclid(self.core.policy_frequency);
        let dt = 1.0 / self.core.simulation_frequency as f64;
        for _ in 0..frames {
            if let Some(a) = action {
                if self.core.steps.rem_euclid(frames) == 0 {
                    let label = self.core.action.actions[a];
                    let ego = self.core.controlled[0];
                    self.core.road.act_controlled(ego, label);
                }
            }
            self.scenario.before_frame(&mut self.core);
            self.core.road.act(&self.core.idm);
            self.scenario.before_road_step(&mut self.core, dt);
            self.core.road.step(dt);
            self.core.steps += 1;
            self.scenario.after_frame(&mut self.core);
        }
    }
}
