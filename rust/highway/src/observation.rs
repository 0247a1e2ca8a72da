//! `KinematicObservation` with every option, in the float operation order of highway-env's
//! pandas code, cast to `float32`.

use crate::error::{HighwayError, Result};
use crate::geom::{clip, lmap, norm, V2};
use crate::lane::DEFAULT_WIDTH;
use crate::network::RoadNetwork;
use crate::road::Road;
use crate::rng::Generator;
use crate::value::{Dict, Value};
use crate::vehicle::{Vehicle, LENGTH, MAX_SPEED};

/// A Kinematics feature (a column of the observation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    Presence,
    X,
    Y,
    Vx,
    Vy,
    Heading,
    CosH,
    SinH,
    CosD,
    SinD,
    LongOff,
    LatOff,
    AngOff,
}

impl Feature {
    pub const ALL: [Feature; 13] = [
        Feature::Presence,
        Feature::X,
        Feature::Y,
        Feature::Vx,
        Feature::Vy,
        Feature::Heading,
        Feature::CosH,
        Feature::SinH,
        Feature::CosD,
        Feature::SinD,
        Feature::LongOff,
        Feature::LatOff,
        Feature::AngOff,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Feature::Presence => "presence",
            Feature::X => "x",
            Feature::Y => "y",
            Feature::Vx => "vx",
            Feature::Vy => "vy",
            Feature::Heading => "heading",
            Feature::CosH => "cos_h",
            Feature::SinH => "sin_h",
            Feature::CosD => "cos_d",
            Feature::SinD => "sin_d",
            Feature::LongOff => "long_off",
            Feature::LatOff => "lat_off",
            Feature::AngOff => "ang_off",
        }
    }
    pub fn from_name(s: &str) -> Option<Feature> {
        Feature::ALL.iter().copied().find(|f| f.name() == s)
    }
}

/// `KinematicObservation`'s options (the `observation` config).
#[derive(Clone, Debug, PartialEq)]
pub struct ObsConfig {
    pub features: Vec<Feature>,
    pub vehicles_count: usize,
    /// `features_range` given in the config (`None`: defaults computed at the first observe).
    pub features_range: Option<Vec<(String, [f64; 2])>>,
    pub absolute: bool,
    /// `order == "sorted"`.
    pub sorted: bool,
    /// `order == "shuffled"`.
    pub shuffled: bool,
    pub normalize: bool,
    pub clip: bool,
    pub see_behind: bool,
    pub observe_intentions: bool,
    pub include_obstacles: bool,
}

/// `AbstractEnv.PERCEPTION_DISTANCE`.
pub const PERCEPTION_DISTANCE: f64 = 5.0 * MAX_SPEED;

fn flag(d: &Dict, key: &str, default: bool) -> Result<bool> {
    match d.get(key) {
        None => Ok(default),
        Some(Value::Bool(b)) => Ok(*b),
        Some(Value::Int(i)) => Ok(*i != 0),
        Some(Value::None) => Ok(false),
        Some(_) => Err(HighwayError::config(format!("observation.{key}"), format!("observation.{key} must be a bool"))),
    }
}

fn range_pair(v: &Value, key: &str) -> Result<[f64; 2]> {
    let bad = || HighwayError::config(key.to_string(), format!("{key} must be a [min, max] pair of numbers"));
    let l = v.as_list().ok_or_else(bad)?;
    if l.len() != 2 {
        return Err(bad());
    }
    Ok([l[0].as_f64().ok_or_else(bad)?, l[1].as_f64().ok_or_else(bad)?])
}

impl ObsConfig {
    /// Parses the `observation` config dict (type `Kinematics` only).
    pub fn parse(v: &Value) -> Result<Self> {
        let d = v.as_dict().ok_or_else(|| HighwayError::config("observation", "observation must be a dict"))?;
        const KNOWN: [&str; 13] = [
            "type",
            "features",
            "vehicles_count",
            "features_range",
            "absolute",
            "order",
            "normalize",
            "clip",
            "see_behind",
            "observe_intentions",
            "include_obstacles",
            "flatten",
            "observation_config",
        ];
        for k in d.keys() {
            if !KNOWN.contains(&k) || k == "observation_config" {
                return Err(HighwayError::config(
                    format!("observation.{k}"),
                    format!("observation key {k:?} is not implemented by the Rust twin (Kinematics takes {:?})", &KNOWN[..12]),
                ));
            }
        }
        match d.get("type").and_then(|t| t.as_str()) {
            Some("Kinematics") => {}
            other => {
                return Err(HighwayError::config(
                    "observation.type",
                    format!("observation type {other:?} is not implemented by the Rust twin (only \"Kinematics\")"),
                ))
            }
        }
        let features = match d.get("features") {
            None | Some(Value::None) => default_features(),
            Some(Value::List(l)) if l.is_empty() => default_features(),
            Some(Value::List(l)) => {
                let mut out = Vec::new();
                for f in l {
                    let name = f.as_str().unwrap_or("");
                    let feat = Feature::from_name(name).ok_or_else(|| {
                        HighwayError::config("observation.features", format!("unknown Kinematics feature {f:?}"))
                    })?;
                    if out.contains(&feat) {
                        return Err(HighwayError::config("observation.features", format!("feature {name:?} listed twice")));
                    }
                    out.push(feat);
                }
                out
            }
            Some(_) => return Err(HighwayError::config("observation.features", "observation.features must be a list of names")),
        };
        let vehicles_count = match d.get("vehicles_count") {
            None => 5,
            Some(Value::Int(n)) if *n >= 1 && *n <= crate::env::MAX_CONFIG_INT => *n as usize,
            Some(_) => {
                return Err(HighwayError::config(
                    "observation.vehicles_count",
                    format!("observation.vehicles_count must be an int in [1, {}]", crate::env::MAX_CONFIG_INT),
                ))
            }
        };
        let features_range = match d.get("features_range") {
            None | Some(Value::None) => None,
            Some(Value::Dict(r)) if r.0.is_empty() => None,
            Some(Value::Dict(r)) => {
                let mut out = Vec::new();
                for (k, v) in r.iter() {
                    out.push((k.to_string(), range_pair(v, &format!("observation.features_range.{k}"))?));
                }
                Some(out)
            }
            Some(_) => return Err(HighwayError::config("observation.features_range", "observation.features_range must be a dict")),
        };
        let order = match d.get("order") {
            None => "sorted".to_string(),
            Some(Value::Str(s)) => s.clone(),
            Some(_) => return Err(HighwayError::config("observation.order", "observation.order must be a string")),
        };
        Ok(Self {
            features,
            vehicles_count,
            features_range,
            absolute: flag(d, "absolute", false)?,
            sorted: order == "sorted",
            shuffled: order == "shuffled",
            normalize: flag(d, "normalize", true)?,
            clip: flag(d, "clip", true)?,
            see_behind: flag(d, "see_behind", false)?,
            observe_intentions: flag(d, "observe_intentions", false)?,
            include_obstacles: flag(d, "include_obstacles", true)?,
        })
    }

    /// `(vehicles_count, len(features))`.
    pub fn shape(&self) -> (usize, usize) {
        (self.vehicles_count, self.features.len())
    }
}

fn default_features() -> Vec<Feature> {
    vec![Feature::Presence, Feature::X, Feature::Y, Feature::Vx, Feature::Vy]
}

/// The default `features_range` (`normalize_obs` with none configured), from the observer's road.
pub fn default_features_range(net: &RoadNetwork, observer: &Vehicle) -> Vec<(String, [f64; 2])> {
    let side = net.road_len(observer.lane_index.from, observer.lane_index.to) as f64;
    vec![
        ("x".to_string(), [-5.0 * MAX_SPEED, 5.0 * MAX_SPEED]),
        ("y".to_string(), [-DEFAULT_WIDTH * side, DEFAULT_WIDTH * side]),
        ("vx".to_string(), [-2.0 * MAX_SPEED, 2.0 * MAX_SPEED]),
        ("vy".to_string(), [-2.0 * MAX_SPEED, 2.0 * MAX_SPEED]),
    ]
}

/// The dict row of a vehicle (`Vehicle.to_dict`) for one feature, absolute.
#[inline]
fn vehicle_feature(net: &RoadNetwork, v: &Vehicle, f: Feature, intentions: bool) -> f64 {
    match f {
        Feature::Presence => 1.0,
        Feature::X => v.position[0],
        Feature::Y => v.position[1],
        Feature::Vx => v.speed * v.heading.cos(),
        Feature::Vy => v.speed * v.heading.sin(),
        Feature::Heading => v.heading,
        Feature::CosH => v.heading.cos(),
        Feature::SinH => v.heading.sin(),
        Feature::CosD => {
            if intentions {
                v.destination_direction(net)[0]
            } else {
                0.0
            }
        }
        Feature::SinD => {
            if intentions {
                v.destination_direction(net)[1]
            } else {
                0.0
            }
        }
        Feature::LongOff => v.lane_offset(net)[0],
        Feature::LatOff => v.lane_offset(net)[1],
        Feature::AngOff => v.lane_offset(net)[2],
    }
}

/// The dict row of a road object (`RoadObject.to_dict`); keys it lacks are NaN in pandas.
#[inline]
fn object_feature(pos: V2, heading: f64, f: Feature) -> f64 {
    match f {
        Feature::Presence => 1.0,
        Feature::X => pos[0],
        Feature::Y => pos[1],
        Feature::Vx | Feature::Vy | Feature::CosD | Feature::SinD => 0.0,
        Feature::CosH => heading.cos(),
        Feature::SinH => heading.sin(),
        Feature::Heading | Feature::LongOff | Feature::LatOff | Feature::AngOff => f64::NAN,
    }
}

/// The road entities `KinematicObservation.observe()` of `road.vehicles[observer]` shows in rows
/// 1.. (before any shuffle): `close_objects_to(ego, PERCEPTION_DISTANCE, count=vehicles_count - 1,
/// see_behind, sort, vehicles_only)`, as `(|lane distance|, index, is_vehicle)` (an index into
/// `road.vehicles` or `road.objects`), handed to `visit`.
pub fn with_observed<R>(cfg: &ObsConfig, road: &Road, observer: usize, visit: impl FnOnce(&[(f64, u32, bool)]) -> R) -> R {
    let net = &*road.network;
    let ego = &road.vehicles[observer];
    let lane = net.lane(ego.lane_index);
    let ego_s = lane.local_coordinates(ego.position).0;
    let mut close: [(f64, u32, bool); 64] = [(0.0, 0, false); 64];
    let mut heap: Vec<(f64, u32, bool)> = Vec::new();
    let total = road.vehicles.len() + if cfg.include_obstacles { road.objects.len() } else { 0 };
    let use_heap = total > close.len();
    let mut n = 0usize;
    let mut push = |item: (f64, u32, bool)| {
        if use_heap {
            heap.push(item);
        } else {
            close[n] = item;
        }
        n += 1;
    };
    for (j, v) in road.vehicles.iter().enumerate() {
        if j == observer {
            continue;
        }
        if norm([v.position[0] - ego.position[0], v.position[1] - ego.position[1]]) < PERCEPTION_DISTANCE {
            let d = lane.local_coordinates(v.position).0 - ego_s;
            if cfg.see_behind || -2.0 * LENGTH < d {
                push((d.abs(), j as u32, true));
            }
        }
    }
    if cfg.include_obstacles {
        for (j, o) in road.objects.iter().enumerate() {
            if norm([o.position[0] - ego.position[0], o.position[1] - ego.position[1]]) < PERCEPTION_DISTANCE {
                let d = lane.local_coordinates(o.position).0 - ego_s;
                if -2.0 * LENGTH < d {
                    push((d.abs(), j as u32, false));
                }
            }
        }
    }
    let list: &mut [(f64, u32, bool)] = if use_heap { &mut heap[..] } else { &mut close[..n] };
    if cfg.sorted {
        // sorted(key=abs(lane distance)): stable
        list.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal));
    }
    let count = list.len().min(cfg.vehicles_count.saturating_sub(1));
    visit(&list[..count])
}

/// The unnormalised row of `road.vehicles[j]` (`is_vehicle`) or `road.objects[j]` as seen from
/// `ego` (whose velocity is `ego_vel`): `to_dict(origin=ego)` (absolute with `absolute: true`).
pub fn entity_row(cfg: &ObsConfig, road: &Road, ego: &Vehicle, ego_vel: V2, j: usize, is_vehicle: bool, row: &mut [f64]) {
    let net = &*road.network;
    for (c, &f) in cfg.features.iter().enumerate() {
        let mut x = if is_vehicle {
            vehicle_feature(net, &road.vehicles[j], f, cfg.observe_intentions)
        } else {
            let o = &road.objects[j];
            object_feature(o.position, o.heading, f)
        };
        if !cfg.absolute {
            x = match f {
                Feature::X => x - ego.position[0],
                Feature::Y => x - ego.position[1],
                Feature::Vx => x - ego_vel[0],
                Feature::Vy => x - ego_vel[1],
                _ => x,
            };
        }
        row[c] = x;
    }
}

/// `KinematicObservation.observe()` of `road.vehicles[observer]` into `out`
/// (`vehicles_count * len(features)` floats, row-major). `range` is the resolved
/// `features_range` (filled with the defaults on first use, as highway-env does).
pub fn observe(
    cfg: &ObsConfig,
    range: &mut Option<Vec<(String, [f64; 2])>>,
    road: &Road,
    observer: usize,
    rng: &mut Generator,
    out: &mut [f32],
) {
    let net = &*road.network;
    let ego = &road.vehicles[observer];
    let nf = cfg.features.len();
    let rows = cfg.vehicles_count;
    // values, float64
    let mut vals: Vec<f64> = vec![0.0; rows * nf];
    let ego_vel = ego.velocity();
    for (c, &f) in cfg.features.iter().enumerate() {
        vals[c] = vehicle_feature(net, ego, f, true);
    }
    let count = with_observed(cfg, road, observer, |list| {
        for (r, &(_, j, is_vehicle)) in list.iter().enumerate() {
            entity_row(cfg, road, ego, ego_vel, j as usize, is_vehicle, &mut vals[(r + 1) * nf..(r + 2) * nf]);
        }
        list.len()
    });
    let filled = count + 1;
    if cfg.normalize {
        if range.is_none() {
            *range = Some(cfg.features_range.clone().unwrap_or_else(|| default_features_range(net, ego)));
        }
        if let Some(rg) = range.as_ref() {
            for (name, [lo, hi]) in rg {
                if let Some(c) = cfg.features.iter().position(|f| f.name() == name) {
                    for r in 0..filled {
                        let x = &mut vals[r * nf + c];
                        *x = lmap(*x, [*lo, *hi], [-1.0, 1.0]);
                        if cfg.clip {
                            *x = clip(*x, -1.0, 1.0);
                        }
                    }
                }
            }
        }
    }
    if cfg.shuffled && rows > 1 {
        let mut order: Vec<usize> = (1..rows).collect();
        rng.shuffle(&mut order[..]);
        let src = vals.clone();
        for (k, &from) in order.iter().enumerate() {
            vals[(k + 1) * nf..(k + 2) * nf].copy_from_slice(&src[from * nf..(from + 1) * nf]);
        }
    }
    for (o, v) in out.iter_mut().zip(vals.iter()) {
        *o = *v as f32;
    }
}
