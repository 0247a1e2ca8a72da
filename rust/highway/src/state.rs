//! The sim state as a [`Dict`] (the schema of `rad_wrappers.highway.state`): env time and steps,
//! the generator, the IDM class constants, every vehicle and object, and the observation's
//! resolved `features_range` (the extra key `observation_features_range`).

use crate::env::Env;
use crate::error::{HighwayError, Result};
use crate::network::{LaneIndex, RoadNetwork, RouteEntry};
use crate::rng::Pcg64State;
use crate::value::{dict, Dict, Value};
use crate::vehicle::{Action, Class, IdmParams, ObjectKind, RoadObject, Vehicle};

fn f(x: f64) -> Value {
    Value::Float(x)
}
fn b(x: bool) -> Value {
    Value::Bool(x)
}
fn v2(p: [f64; 2]) -> Value {
    Value::List(vec![f(p[0]), f(p[1])])
}
fn lane(net: &RoadNetwork, l: LaneIndex) -> Value {
    Value::List(vec![Value::s(net.node_name(l.from)), Value::s(net.node_name(l.to)), Value::Int(l.id as i64)])
}
fn big(x: u128) -> Value {
    if x <= i64::MAX as u128 {
        Value::Int(x as i64)
    } else {
        Value::Big(x)
    }
}

/// The IDM class constants as the state's `idm` dict.
pub fn idm_dict(p: &IdmParams) -> Dict {
    dict([
        ("ACC_MAX", f(p.acc_max)),
        ("COMFORT_ACC_MAX", f(p.comfort_acc_max)),
        ("COMFORT_ACC_MIN", f(p.comfort_acc_min)),
        ("DISTANCE_WANTED", f(p.distance_wanted)),
        ("TIME_WANTED", f(p.time_wanted)),
        ("DELTA", f(p.delta)),
        ("DELTA_RANGE", v2(p.delta_range)),
        ("POLITENESS", f(p.politeness)),
        ("LANE_CHANGE_MIN_ACC_GAIN", f(p.lane_change_min_acc_gain)),
        ("LANE_CHANGE_MAX_BRAKING_IMPOSED", f(p.lane_change_max_braking_imposed)),
        ("LANE_CHANGE_DELAY", f(p.lane_change_delay)),
    ])
}

fn vehicle_dict(net: &RoadNetwork, v: &Vehicle) -> Value {
    let none = Value::None;
    let (class, speed_index, target_speeds, timer, delta, lane_change) = match &v.class {
        Class::Mdp { speed_index, target_speeds } => (
            "MDPVehicle",
            Value::Int(*speed_index),
            Value::List(target_speeds.iter().map(|x| f(*x)).collect()),
            none.clone(),
            none.clone(),
            none.clone(),
        ),
        Class::Idm { timer, delta, enable_lane_change } => {
            ("IDMVehicle", none.clone(), none.clone(), f(*timer), f(*delta), b(*enable_lane_change))
        }
    };
    let route = match &v.route {
        None => Value::None,
        Some(r) => Value::List(
            r.iter()
                .map(|e| {
                    Value::List(vec![
                        Value::s(net.node_name(e.from)),
                        Value::s(net.node_name(e.to)),
                        e.id.map_or(Value::None, |i| Value::Int(i as i64)),
                    ])
                })
                .collect(),
        ),
    };
    Value::Dict(dict([
        ("class", Value::s(class)),
        ("position", v2(v.position)),
        ("heading", f(v.heading)),
        ("speed", f(v.speed)),
        ("lane_index", lane(net, v.lane_index)),
        ("target_lane_index", lane(net, v.target_lane_index)),
        ("target_speed", f(v.target_speed)),
        ("speed_index", speed_index),
        ("target_speeds", target_speeds),
        ("route", route),
        ("timer", timer),
        ("delta", delta),
        ("enable_lane_change", lane_change),
        ("action", Value::Dict(dict([("steering", f(v.action.steering)), ("acceleration", f(v.action.acceleration))]))),
        ("crashed", b(v.crashed)),
        ("hit", b(v.hit)),
        ("impact", v.impact.map_or(Value::None, v2)),
        ("check_collisions", b(v.check_collisions)),
        ("collidable", b(v.collidable)),
        ("solid", b(v.solid)),
    ]))
}

fn object_dict(net: &RoadNetwork, o: &RoadObject) -> Value {
    Value::Dict(dict([
        ("class", Value::s(if o.kind == ObjectKind::Obstacle { "Obstacle" } else { "Landmark" })),
        ("position", v2(o.position)),
        ("heading", f(o.heading)),
        ("speed", f(o.speed)),
        ("lane_index", lane(net, o.lane_index)),
        ("crashed", b(o.crashed)),
        ("hit", b(o.hit)),
        ("impact", v2(o.impact)),
        ("check_collisions", b(o.check_collisions)),
        ("collidable", b(o.collidable)),
        ("solid", b(o.solid)),
    ]))
}

/// The state of `env`.
pub fn export(env: &Env) -> Dict {
    let c = &env.core;
    let net = &*c.road.network;
    let st = c.rng.state();
    let range = match &c.obs_range {
        None => Value::None,
        Some(r) => Value::Dict(Dict(r.iter().map(|(k, p)| (k.clone(), v2(*p))).collect())),
    };
    let mut out = dict([
        ("env_id", Value::s(&c.env_id)),
        ("config", Value::Dict(c.config.clone())),
        ("time", f(c.time)),
        ("steps", Value::Int(c.steps)),
        (
            "rng",
            Value::Dict(dict([
                ("state", big(st.state)),
                ("inc", big(st.inc)),
                ("has_uint32", Value::Int(st.has_uint32 as i64)),
                ("uinteger", Value::Int(st.uinteger as i64)),
            ])),
        ),
        ("idm", Value::Dict(idm_dict(&c.idm))),
        ("controlled", Value::List(c.controlled.iter().map(|&i| Value::Int(i as i64)).collect())),
        ("vehicles", Value::List(c.road.vehicles.iter().map(|v| vehicle_dict(net, v)).collect())),
        ("objects", Value::List(c.road.objects.iter().map(|o| object_dict(net, o)).collect())),
        ("observation_features_range", range),
    ]);
    for (k, v) in env.scenario.export_state() {
        out.set(k, v);
    }
    out
}

struct Reader<'a> {
    d: &'a Dict,
    path: String,
}

impl<'a> Reader<'a> {
    fn err(&self, key: &str, what: &str) -> HighwayError {
        HighwayError::invalid(format!("state{}.{key}", self.path), format!("state{}.{key} must be {what}", self.path))
    }
    fn get(&self, key: &str) -> Result<&'a Value> {
        self.d.get(key).ok_or_else(|| self.err(key, "present"))
    }
    fn num(&self, key: &str) -> Result<f64> {
        self.get(key)?.as_f64().ok_or_else(|| self.err(key, "a number"))
    }
    fn int(&self, key: &str) -> Result<i64> {
        match self.get(key)? {
            Value::Int(i) => Ok(*i),
            Value::Bool(x) => Ok(*x as i64),
            _ => Err(self.err(key, "an int")),
        }
    }
    fn big(&self, key: &str) -> Result<u128> {
        match self.get(key)? {
            Value::Int(i) if *i >= 0 => Ok(*i as u128),
            Value::Big(i) => Ok(*i),
            _ => Err(self.err(key, "a non-negative int")),
        }
    }
    fn flag(&self, key: &str) -> Result<bool> {
        match self.get(key)? {
            Value::Bool(x) => Ok(*x),
            Value::Int(i) => Ok(*i != 0),
            _ => Err(self.err(key, "a bool")),
        }
    }
    fn v2(&self, key: &str) -> Result<[f64; 2]> {
        match self.get(key)?.as_list() {
            Some([a, b]) => match (a.as_f64(), b.as_f64()) {
                (Some(a), Some(b)) => Ok([a, b]),
                _ => Err(self.err(key, "[x, y]")),
            },
            _ => Err(self.err(key, "[x, y]")),
        }
    }
    fn opt_v2(&self, key: &str) -> Result<Option<[f64; 2]>> {
        match self.d.get(key) {
            None | Some(Value::None) => Ok(None),
            Some(_) => self.v2(key).map(Some),
        }
    }
    fn dict(&self, key: &str) -> Result<Reader<'a>> {
        let d = self.get(key)?.as_dict().ok_or_else(|| self.err(key, "a dict"))?;
        Ok(Reader { d, path: format!("{}.{key}", self.path) })
    }
    fn lane(&self, net: &RoadNetwork, key: &str) -> Result<LaneIndex> {
        let bad = || self.err(key, "[from, to, id] of a lane of the road network");
        match self.get(key)?.as_list() {
            Some([a, b, c]) => {
                let (a, b) = (a.as_str().ok_or_else(bad)?, b.as_str().ok_or_else(bad)?);
                let id = c.as_i64().filter(|i| *i >= 0).ok_or_else(bad)?;
                net.index_by_name(a, b, id as usize).ok_or_else(bad)
            }
            _ => Err(bad()),
        }
    }
}

fn route(net: &RoadNetwork, r: &Reader<'_>) -> Result<Option<Vec<RouteEntry>>> {
    let bad = || r.err("route", "None or a list of [from, to, id | None] over the network's nodes");
    match r.d.get("route") {
        None | Some(Value::None) => Ok(None),
        Some(Value::List(l)) => {
            let mut out = Vec::with_capacity(l.len());
            for e in l {
                match e.as_list() {
                    Some([a, b, c]) => {
                        let from = a.as_str().and_then(|s| net.node(s)).ok_or_else(bad)?;
                        let to = b.as_str().and_then(|s| net.node(s)).ok_or_else(bad)?;
                        let id = match c {
                            Value::None => None,
                            Value::Int(i) if *i >= 0 => Some(*i as u16),
                            _ => return Err(bad()),
                        };
                        out.push(RouteEntry { from, to, id });
                    }
                    _ => return Err(bad()),
                }
            }
            Ok(Some(out))
        }
        Some(_) => Err(bad()),
    }
}

/// Loads `state` into `env` (rebuilding it first when the state's config differs).
pub fn import(env: &mut Env, state: &Dict) -> Result<()> {
    let r = Reader { d: state, path: String::new() };
    let env_id = r.get("env_id")?.as_str().ok_or_else(|| r.err("env_id", "a string"))?;
    if env_id != env.core.env_id {
        return Err(HighwayError::invalid(
            "state.env_id",
            format!("state of {env_id:?} cannot be loaded into a {:?} sim", env.core.env_id),
        ));
    }
    if let Some(Value::Dict(cfg)) = state.get("config") {
        if *cfg != env.core.config {
            let fresh = Env::new(env_id, Some(cfg))?;
            let (rng, seeded) = (env.core.rng.clone(), env.core.seeded);
            *env = fresh;
            env.core.rng = rng;
            env.core.seeded = seeded;
        }
    }
    let idm = r.dict("idm")?;
    let p = IdmParams {
        acc_max: idm.num("ACC_MAX")?,
        comfort_acc_max: idm.num("COMFORT_ACC_MAX")?,
        comfort_acc_min: idm.num("COMFORT_ACC_MIN")?,
        distance_wanted: idm.num("DISTANCE_WANTED")?,
        time_wanted: idm.num("TIME_WANTED")?,
        delta: idm.num("DELTA")?,
        delta_range: idm.v2("DELTA_RANGE")?,
        politeness: idm.num("POLITENESS")?,
        lane_change_min_acc_gain: idm.num("LANE_CHANGE_MIN_ACC_GAIN")?,
        lane_change_max_braking_imposed: idm.num("LANE_CHANGE_MAX_BRAKING_IMPOSED")?,
        lane_change_delay: idm.num("LANE_CHANGE_DELAY")?,
    };
    let rng = r.dict("rng")?;
    let st = Pcg64State {
        state: rng.big("state")?,
        inc: rng.big("inc")?,
        has_uint32: rng.int("has_uint32")? != 0,
        uinteger: rng.int("uinteger")? as u32,
    };
    let mut road = env.scenario.empty_road(env.core.connected_lanes);
    let net = road.network.clone();
    let vehicles = r.get("vehicles")?.as_list().ok_or_else(|| r.err("vehicles", "a list"))?;
    for (k, v) in vehicles.iter().enumerate() {
        let d = v.as_dict().ok_or_else(|| r.err(&format!("vehicles[{k}]"), "a dict"))?;
        let vr = Reader { d, path: format!(".vehicles[{k}]") };
        let class = match vr.get("class")?.as_str() {
            Some("MDPVehicle") => {
                let ts = vr.get("target_speeds")?.as_list().ok_or_else(|| vr.err("target_speeds", "a list"))?;
                let ts: Option<Vec<f64>> = ts.iter().map(|x| x.as_f64()).collect();
                let ts = ts.filter(|t| t.len() >= 2).ok_or_else(|| vr.err("target_speeds", "a list of >= 2 numbers"))?;
                Class::Mdp { speed_index: vr.int("speed_index")?, target_speeds: ts }
            }
            Some("IDMVehicle") => Class::Idm {
                timer: vr.num("timer")?,
                delta: vr.num("delta")?,
                enable_lane_change: vr.flag("enable_lane_change")?,
            },
            _ => return Err(vr.err("class", "\"MDPVehicle\" or \"IDMVehicle\"")),
        };
        let act = vr.dict("action")?;
        road.vehicles.push(Vehicle {
            class,
            position: vr.v2("position")?,
            heading: vr.num("heading")?,
            speed: vr.num("speed")?,
            lane_index: vr.lane(&net, "lane_index")?,
            target_lane_index: vr.lane(&net, "target_lane_index")?,
            target_speed: vr.num("target_speed")?,
            route: route(&net, &vr)?,
            action: Action { steering: act.num("steering")?, acceleration: act.num("acceleration")? },
            crashed: vr.flag("crashed")?,
            hit: vr.flag("hit")?,
            impact: vr.opt_v2("impact")?,
            check_collisions: vr.flag("check_collisions")?,
            collidable: vr.flag("collidable")?,
            solid: vr.flag("solid")?,
        });
    }
    let objects = match state.get("objects") {
        None | Some(Value::None) => &[][..],
        Some(o) => o.as_list().ok_or_else(|| r.err("objects", "a list"))?,
    };
    for (k, o) in objects.iter().enumerate() {
        let d = o.as_dict().ok_or_else(|| r.err(&format!("objects[{k}]"), "a dict"))?;
        let orr = Reader { d, path: format!(".objects[{k}]") };
        let kind = match orr.get("class")?.as_str() {
            Some("Obstacle") => ObjectKind::Obstacle,
            Some("Landmark") => ObjectKind::Landmark,
            _ => return Err(orr.err("class", "\"Obstacle\" or \"Landmark\"")),
        };
        road.objects.push(RoadObject {
            kind,
            position: orr.v2("position")?,
            heading: orr.num("heading")?,
            speed: orr.num("speed")?,
            lane_index: orr.lane(&net, "lane_index")?,
            crashed: orr.flag("crashed")?,
            hit: orr.flag("hit")?,
            impact: orr.opt_v2("impact")?.unwrap_or([0.0, 0.0]),
            check_collisions: orr.flag("check_collisions")?,
            collidable: orr.flag("collidable")?,
            solid: orr.flag("solid")?,
        });
    }
    let controlled_list = r.get("controlled")?.as_list().ok_or_else(|| r.err("controlled", "a list"))?;
    let mut controlled = Vec::new();
    for c in controlled_list {
        match c.as_i64() {
            Some(i) if i >= 0 && (i as usize) < road.vehicles.len() => controlled.push(i as usize),
            _ => return Err(r.err("controlled", "a list of indices into vehicles")),
        }
    }
    if controlled.is_empty() || !matches!(road.vehicles[controlled[0]].class, Class::Mdp { .. }) {
        return Err(r.err("controlled", "a non-empty list whose first entry is an MDPVehicle"));
    }
    let obs_range = match state.get("observation_features_range") {
        None | Some(Value::None) => None,
        Some(Value::Dict(d)) => {
            let rr = Reader { d, path: ".observation_features_range".into() };
            let mut out = Vec::new();
            for k in d.keys() {
                out.push((k.to_string(), rr.v2(k)?));
            }
            Some(out)
        }
        Some(_) => return Err(r.err("observation_features_range", "None or a dict")),
    };
    let c = &mut env.core;
    c.time = r.num("time")?;
    c.steps = r.int("steps")?;
    c.idm = p;
    c.rng = crate::rng::Generator::from_state(st);
    c.road = road;
    c.controlled = controlled;
    c.obs_range = obs_range;
    env.scenario.import_state(&env.core, state)
}
