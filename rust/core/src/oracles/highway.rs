//! highway-env rewards `R(s, a)` recovered from Kinematics observations.
//!
//! A Kinematics observation is `V` vehicle rows of `F` features (row 0 the ego,
//! always in absolute coordinates; the others relative to it unless the
//! observation is `absolute`), each feature normalised from its range to
//! `[-1, 1]`. The env pays the reward of the state *after* the step, so the
//! oracle looks one decision step ahead: the ego's speed relaxes to the target
//! speed the action picks, as the env's speed controller does frame by frame,
//! and the lane term follows the lane the action targets. A collision is an
//! overlap of the ego's and another vehicle's rectangles at any simulation frame
//! of the step, both moving at constant heading (the ego at its relaxing speed,
//! the others at their observed velocity).
//!
//! The combination of the terms is each env's own (`RewardForm`), with its
//! config weights and its normalisation to `[0, 1]`.

use crate::error::{CoreError, CoreResult};
use ndarray::{Array1, ArrayView1, ArrayView2};
use std::str::FromStr;

/// `Vehicle.LENGTH` of highway-env [m].
pub const VEHICLE_LENGTH: f64 = 5.0;
/// `Vehicle.WIDTH` of highway-env [m].
pub const VEHICLE_WIDTH: f64 = 2.0;
/// `ControlledVehicle.TAU_ACC` of highway-env [s]: the speed controller's time constant.
pub const TAU_ACC: f64 = 0.6;

/// Which env's formula combines the terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RewardForm {
    /// `HighwayEnv` / `HighwayEnvFast`: collision, right lane (target lane), forward speed (clipped); on-road factor.
    Highway,
    /// `MergeEnv`: collision, right lane (current lane), speed (unclipped), lane change, merging-speed penalty.
    Merge,
    /// `RoundaboutEnv`: collision, speed index, lane change; on-road factor.
    Roundabout,
    /// `IntersectionEnv`: collision, speed (clipped), arrival (replaces the sum); on-road factor.
    Intersection,
}

impl FromStr for RewardForm {
    type Err = CoreError;

    fn from_str(s: &str) -> CoreResult<Self> {
        match s {
            "highway" => Ok(RewardForm::Highway),
            "merge" => Ok(RewardForm::Merge),
            "roundabout" => Ok(RewardForm::Roundabout),
            "intersection" => Ok(RewardForm::Intersection),
            other => Err(CoreError::UnknownChoice {
                arg: "form",
                got: other.to_string(),
                choices: "\"highway\", \"merge\", \"roundabout\", \"intersection\"",
            }),
        }
    }
}

/// Where the features sit in a vehicle row and how each was normalised.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureLayout {
    /// Vehicle rows `V`.
    pub vehicles: usize,
    /// Features per row `F`.
    pub features: usize,
    /// Column of `presence`, if observed.
    pub presence: Option<usize>,
    /// Column of `x`.
    pub x: usize,
    /// Column of `y`.
    pub y: usize,
    /// Column of `vx`.
    pub vx: usize,
    /// Column of `vy`, if observed (0 otherwise).
    pub vy: Option<usize>,
    /// Columns of `cos_h` and `sin_h`, if both are observed.
    pub cos_sin_h: Option<(usize, usize)>,
    /// Column of `heading` [rad], if observed.
    pub heading: Option<usize>,
    /// Per column, the `[low, high]` range it was mapped from to `[-1, 1]`; `None` where the value is raw.
    pub ranges: Vec<Option<(f64, f64)>>,
    /// Whether the other vehicles' `x, y, vx, vy` are absolute (else relative to the ego).
    pub absolute: bool,
}

impl FeatureLayout {
    /// The layout of an observation with these feature names, in order, and
    /// `(name, low, high)` normalisation ranges (the env's `features_range`;
    /// pass none when `normalize` is off).
    pub fn from_names(names: &[String], ranges: &[(String, f64, f64)], vehicles: usize, absolute: bool) -> CoreResult<Self> {
        let find = |n: &str| names.iter().position(|f| f == n);
        let need = |n: &'static str| {
            find(n).ok_or_else(|| {
                CoreError::invalid("features", format!("the observation has no `{n}` feature (features {names:?}): add \"{n}\" to the observation config's features"))
            })
        };
        if vehicles == 0 {
            return Err(CoreError::invalid("vehicles", "must be at least 1 (the ego row)"));
        }
        let mut per_column = vec![None; names.len()];
        for (name, lo, hi) in ranges {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(CoreError::invalid("ranges", format!("range of `{name}` is [{lo}, {hi}]: pass finite bounds with low < high")));
            }
            if let Some(c) = find(name) {
                per_column[c] = Some((*lo, *hi));
            }
        }
        let cos_sin_h = match (find("cos_h"), find("sin_h")) {
            (Some(c), Some(s)) => Some((c, s)),
            _ => None,
        };
        Ok(FeatureLayout {
            vehicles,
            features: names.len(),
            presence: find("presence"),
            x: need("x")?,
            y: need("y")?,
            vx: need("vx")?,
            vy: find("vy"),
            cos_sin_h,
            heading: find("heading"),
            ranges: per_column,
            absolute,
        })
    }

    /// The value of column `c` of `row` in raw units.
    fn raw(&self, row: &[f64], c: usize) -> f64 {
        match self.ranges.get(c).copied().flatten() {
            Some((lo, hi)) => lo + (row[c] + 1.0) * (hi - lo) / 2.0,
            None => row[c],
        }
    }
}

/// What a discrete meta-action does, by action code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetaAction {
    /// Lanes to the right (+1, `LANE_RIGHT`) or left (-1, `LANE_LEFT`).
    pub lane_shift: i8,
    /// Target-speed steps up (+1, `FASTER`) or down (-1, `SLOWER`).
    pub speed_shift: i8,
    /// Whether the env's `lane_change_reward` counts it (the env tests `action in [0, 2]`).
    pub lane_change: bool,
}

/// How the ego moves within one decision step.
#[derive(Debug, Clone, PartialEq)]
pub struct EgoModel {
    /// The MDP vehicle's target speeds, increasing and evenly spaced [m/s].
    pub target_speeds: Vec<f64>,
    /// Simulation frames per decision step (`simulation_frequency // policy_frequency`).
    pub frames: usize,
    /// Seconds per frame (`1 / simulation_frequency`).
    pub dt: f64,
    /// The speed controller's time constant [s] (`TAU_ACC`).
    pub tau_speed: f64,
    /// Time constant [s] of the lateral approach to the target lane centre (straight roads only).
    pub tau_lateral: f64,
    /// Frames of the step, from its start, at which the overlap test runs (`0..=collision_frames`, at most `frames`).
    pub collision_frames: usize,
}

impl EgoModel {
    /// `MDPVehicle.speed_to_index`: the nearest target speed's index.
    fn speed_index(&self, speed: f64) -> usize {
        let n = self.target_speeds.len();
        let (lo, hi) = (self.target_speeds[0], self.target_speeds[n - 1]);
        let x = (speed - lo) / (hi - lo);
        (x * (n - 1) as f64).round().clamp(0.0, (n - 1) as f64) as usize
    }

    /// The speed index after the action: from the current speed, shifted and clamped.
    fn next_speed_index(&self, speed: f64, shift: i8) -> usize {
        let top = self.target_speeds.len() as i64 - 1;
        (self.speed_index(speed) as i64 + shift as i64).clamp(0, top) as usize
    }

    /// Speed after `k` frames of `v += dt (target - v) / tau`.
    fn speed_after(&self, v0: f64, target: f64, k: usize) -> f64 {
        target + (v0 - target) * (1.0 - self.dt / self.tau_speed).powi(k as i32)
    }
}

/// Straight parallel lanes along `x`, lane `i` centred at `y = i * width` (highway, merge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StraightLanes {
    /// Lanes the ego may use.
    pub count: usize,
    /// Lane width [m] (`StraightLane.DEFAULT_WIDTH`).
    pub width: f64,
}

impl StraightLanes {
    /// The index of the lane nearest to `y`.
    fn nearest(&self, y: f64) -> usize {
        (y / self.width).round().clamp(0.0, (self.count - 1) as f64) as usize
    }

    /// Whether `y` lies on the road (within the outer lanes' edges).
    fn on_road(&self, y: f64) -> bool {
        y >= -self.width / 2.0 && y <= (self.count as f64 - 0.5) * self.width
    }
}

/// A straight exit lane; the ego has arrived when it is on it at least `min_longitudinal` from its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExitZone {
    /// Start of the lane [m].
    pub origin: (f64, f64),
    /// Unit direction of the lane.
    pub direction: (f64, f64),
    /// Distance along the lane from which the ego counts as arrived [m].
    pub min_longitudinal: f64,
    /// Half the lane width [m].
    pub half_width: f64,
}

impl ExitZone {
    fn contains(&self, p: (f64, f64)) -> bool {
        let (dx, dy) = (p.0 - self.origin.0, p.1 - self.origin.1);
        let long = dx * self.direction.0 + dy * self.direction.1;
        let lat = -dx * self.direction.1 + dy * self.direction.0;
        long >= self.min_longitudinal && lat.abs() <= self.half_width
    }
}

/// The merge's access lane: moving vehicles whose `y` is within `half_width` of `y_centre`
/// and `x` within `x_range` pay `(target_speed - speed) / target_speed` each into the
/// merging-speed term. Standing objects (speed under 0.1 m/s) are the lane-end obstacle.
/// The `x` test is skipped when the ego's `x` sits at its range's upper clip (unknown).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampZone {
    /// Longitudinal extent of the access lane [m].
    pub x_range: (f64, f64),
    /// Lateral position of the access lane [m].
    pub y_centre: f64,
    /// Half its width [m].
    pub half_width: f64,
    /// Target speed of the merging vehicles [m/s].
    pub target_speed: f64,
}

/// The env config's reward weights (a missing key weighs 0, as `config.get(name, 0)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardWeights {
    /// `collision_reward`.
    pub collision: f64,
    /// `right_lane_reward`.
    pub right_lane: f64,
    /// `high_speed_reward`.
    pub high_speed: f64,
    /// `lane_change_reward`.
    pub lane_change: f64,
    /// `merging_speed_reward`.
    pub merging_speed: f64,
    /// `arrived_reward`.
    pub arrived: f64,
    /// `reward_speed_range` [m/s].
    pub speed_range: (f64, f64),
    /// `normalize_reward` (the merge always normalises).
    pub normalize: bool,
}

/// Everything the oracle needs to know about the env.
#[derive(Debug, Clone, PartialEq)]
pub struct HighwayRewardParams {
    /// Which env's formula.
    pub form: RewardForm,
    /// Observation layout and normalisation.
    pub layout: FeatureLayout,
    /// Config weights.
    pub weights: RewardWeights,
    /// Ego dynamics within a step.
    pub ego: EgoModel,
    /// Lane geometry of straight roads (required by `Highway` and `Merge`).
    pub lanes: Option<StraightLanes>,
    /// The meta-action of each action code.
    pub actions: Vec<MetaAction>,
    /// Exit lanes (the `Intersection` arrival term).
    pub exits: Vec<ExitZone>,
    /// The access lane (the `Merge` merging-speed term).
    pub ramp: Option<RampZone>,
    /// Vehicle length and width [m] used in the overlap test.
    pub vehicle_size: (f64, f64),
}

/// The most simulation frames per decision step the oracle follows (highway-env uses 15 at most
/// by default; the ego path holds one point per frame).
pub const MAX_FRAMES: usize = 1 << 16;

/// The names of the terms, in the order [`HighwayTerms::values`] gives them: the keys of the
/// bindings' `terms()` dict (highway-env's `info["rewards"]` names, and `on_road`).
pub const TERM_NAMES: [&str; 7] = ["collision", "right_lane", "high_speed", "lane_change", "merging_speed", "arrived", "on_road"];

/// The reward terms of one observation-action pair, before weighting.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HighwayTerms {
    /// 1 if the ego overlaps another vehicle at some frame of the step.
    pub collision: f64,
    /// The env's right-lane term (0 where the env has none).
    pub right_lane: f64,
    /// The env's speed term.
    pub high_speed: f64,
    /// 1 for a lane-change action code.
    pub lane_change: f64,
    /// Sum over access-lane vehicles of their relative speed deficit.
    pub merging_speed: f64,
    /// 1 if the ego ends the step on an exit lane past the exit distance.
    pub arrived: f64,
    /// 1 on the road, 0 off it.
    pub on_road: f64,
}

impl HighwayTerms {
    /// The terms in the order of [`TERM_NAMES`].
    pub fn values(&self) -> [f64; 7] {
        [self.collision, self.right_lane, self.high_speed, self.lane_change, self.merging_speed, self.arrived, self.on_road]
    }
}

/// A vehicle in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Body {
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    cos: f64,
    sin: f64,
}

impl Body {
    fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }
}

/// The analytic highway-env reward oracle.
#[derive(Debug, Clone)]
pub struct HighwayReward {
    params: HighwayRewardParams,
}

fn lmap(v: f64, from: (f64, f64)) -> f64 {
    (v - from.0) / (from.1 - from.0)
}

fn check_range(arg: &'static str, what: &str, lo: f64, hi: f64) -> CoreResult<()> {
    if lo.is_finite() && hi.is_finite() && hi != lo {
        Ok(())
    } else {
        Err(CoreError::invalid(arg, format!("{what} is [{lo}, {hi}]: it must be finite and not empty, so the normalisation is defined")))
    }
}

impl HighwayReward {
    /// An oracle for these params, validated.
    pub fn new(params: HighwayRewardParams) -> CoreResult<Self> {
        Self::validate(&params)?;
        Ok(HighwayReward { params })
    }

    /// The params it was built from.
    pub fn params(&self) -> &HighwayRewardParams {
        &self.params
    }

    fn validate(p: &HighwayRewardParams) -> CoreResult<()> {
        let w = &p.weights;
        let all = [w.collision, w.right_lane, w.high_speed, w.lane_change, w.merging_speed, w.arrived];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::invalid("weights", format!("got {all:?}: pass finite reward weights")));
        }
        check_range("reward_speed_range", "reward_speed_range", w.speed_range.0, w.speed_range.1)?;
        let normalised = w.normalize || p.form == RewardForm::Merge;
        if normalised {
            match p.form {
                RewardForm::Highway => check_range("weights", "[collision_reward, high_speed_reward + right_lane_reward]", w.collision, w.high_speed + w.right_lane)?,
                RewardForm::Merge => check_range("weights", "[collision_reward + merging_speed_reward, high_speed_reward + right_lane_reward]", w.collision + w.merging_speed, w.high_speed + w.right_lane)?,
                RewardForm::Roundabout => check_range("weights", "[collision_reward, high_speed_reward]", w.collision, w.high_speed)?,
                RewardForm::Intersection => check_range("weights", "[collision_reward, arrived_reward]", w.collision, w.arrived)?,
            }
        }
        let e = &p.ego;
        let ts = &e.target_speeds;
        if ts.len() < 2 || ts.iter().any(|v| !v.is_finite()) || ts.windows(2).any(|w| w[1] <= w[0]) {
            return Err(CoreError::invalid("target_speeds", format!("got {ts:?}: pass at least two finite, increasing target speeds")));
        }
        if e.frames == 0 {
            return Err(CoreError::invalid("frames", "must be at least 1 (simulation_frequency // policy_frequency)"));
        }
        if e.frames > MAX_FRAMES {
            return Err(CoreError::invalid("frames", format!("it is {}: pass at most {MAX_FRAMES} frames per decision step", e.frames)));
        }
        crate::checked_size("vehicles", "vehicles * features (observation width)", &[p.layout.vehicles, p.layout.features], 8)?;
        if e.collision_frames > e.frames {
            return Err(CoreError::invalid("collision_frames", format!("got {} for {} frames per step: pass at most frames", e.collision_frames, e.frames)));
        }
        for (arg, v) in [("dt", e.dt), ("tau_speed", e.tau_speed), ("tau_lateral", e.tau_lateral)] {
            if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
                return Err(CoreError::invalid(arg, format!("got {v}: pass a positive number of seconds, at most 3600")));
            }
        }
        match p.lanes {
            Some(l) if l.count == 0 || !(l.width.is_finite() && l.width > 0.0) => {
                return Err(CoreError::invalid("lanes", format!("got {} lanes of width {}: pass at least one lane of positive width", l.count, l.width)));
            }
            None if matches!(p.form, RewardForm::Highway | RewardForm::Merge) => {
                return Err(CoreError::invalid("lanes", "the highway and merge forms need the straight-lane geometry: pass lanes"));
            }
            _ => {}
        }
        if p.actions.is_empty() {
            return Err(CoreError::invalid("actions", "pass the meta-action of every action code (at least one)"));
        }
        let (len, wid) = p.vehicle_size;
        if !(len.is_finite() && wid.is_finite() && len > 0.0 && wid > 0.0) {
            return Err(CoreError::invalid("vehicle_size", format!("got ({len}, {wid}): pass a positive length and width")));
        }
        if p.form == RewardForm::Merge && p.ramp.is_none() {
            return Err(CoreError::invalid("ramp", "the merge form needs the access lane: pass ramp"));
        }
        Ok(())
    }

    fn check_batch(&self, obs: &ArrayView2<f64>, actions: &ArrayView1<f64>) -> CoreResult<()> {
        let l = &self.params.layout;
        let d = l.vehicles * l.features;
        if obs.ncols() != d {
            return Err(CoreError::shape("obs", format!("[M, {d}] ({} vehicles x {} features, flattened)", l.vehicles, l.features), format!("{:?}", obs.shape())));
        }
        if actions.len() != obs.nrows() {
            return Err(CoreError::shape("actions", format!("[{}] (one action per observation)", obs.nrows()), format!("[{}]", actions.len())));
        }
        if let Some((i, v)) = obs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CoreError::invalid("obs", format!("non-finite value {v} at row {}, column {}: pass finite observations", i / d.max(1), i % d.max(1))));
        }
        Ok(())
    }

    fn meta_action(&self, a: f64, row: usize) -> CoreResult<MetaAction> {
        let n = self.params.actions.len();
        if a.fract() != 0.0 || a < 0.0 || a >= n as f64 {
            return Err(CoreError::invalid("actions", format!("action {a} at row {row} is not a discrete meta-action code: pass integers in [0, {n})")));
        }
        Ok(self.params.actions[a as usize])
    }

    /// The terms of each observation-action pair.
    pub fn terms(&self, obs: ArrayView2<f64>, actions: ArrayView1<f64>) -> CoreResult<Vec<HighwayTerms>> {
        self.check_batch(&obs, &actions)?;
        let mut out = Vec::with_capacity(obs.nrows());
        let mut row = vec![0.0; obs.ncols()];
        for (i, r) in obs.rows().into_iter().enumerate() {
            for (dst, src) in row.iter_mut().zip(r.iter()) {
                *dst = *src;
            }
            let a = self.meta_action(actions[i], i)?;
            out.push(self.row_terms(&row, a));
        }
        Ok(out)
    }

    /// The reward of each observation-action pair, `[M]`.
    pub fn rewards(&self, obs: ArrayView2<f64>, actions: ArrayView1<f64>) -> CoreResult<Array1<f64>> {
        let terms = self.terms(obs, actions)?;
        Ok(terms.iter().map(|t| self.combine(t)).collect())
    }

    /// The env's combination of the terms into its reward.
    pub fn combine(&self, t: &HighwayTerms) -> f64 {
        let w = &self.params.weights;
        match self.params.form {
            RewardForm::Highway => {
                let mut r = w.collision * t.collision + w.right_lane * t.right_lane + w.high_speed * t.high_speed;
                if w.normalize {
                    r = lmap(r, (w.collision, w.high_speed + w.right_lane));
                }
                r * t.on_road
            }
            RewardForm::Merge => {
                let r = w.collision * t.collision
                    + w.right_lane * t.right_lane
                    + w.high_speed * t.high_speed
                    + w.lane_change * t.lane_change
                    + w.merging_speed * t.merging_speed;
                lmap(r, (w.collision + w.merging_speed, w.high_speed + w.right_lane))
            }
            RewardForm::Roundabout => {
                let mut r = w.collision * t.collision + w.high_speed * t.high_speed + w.lane_change * t.lane_change;
                if w.normalize {
                    r = lmap(r, (w.collision, w.high_speed));
                }
                r * t.on_road
            }
            RewardForm::Intersection => {
                let mut r = if t.arrived > 0.5 { w.arrived } else { w.collision * t.collision + w.high_speed * t.high_speed + w.arrived * t.arrived };
                r *= t.on_road;
                if w.normalize {
                    r = lmap(r, (w.collision, w.arrived));
                }
                r
            }
        }
    }

    /// Vehicle `v` of `row` in world coordinates (`ego` given for the relative rows).
    fn body(&self, row: &[f64], v: usize, ego: Option<&Body>) -> Body {
        let l = &self.params.layout;
        let f = &row[v * l.features..(v + 1) * l.features];
        let mut b = Body {
            x: l.raw(f, l.x),
            y: l.raw(f, l.y),
            vx: l.raw(f, l.vx),
            vy: l.vy.map_or(0.0, |c| l.raw(f, c)),
            cos: 1.0,
            sin: 0.0,
        };
        if let (Some(e), false) = (ego, l.absolute) {
            b.x += e.x;
            b.y += e.y;
            b.vx += e.vx;
            b.vy += e.vy;
        }
        let (c, s) = if let Some((ci, si)) = l.cos_sin_h {
            (l.raw(f, ci), l.raw(f, si))
        } else if let Some(h) = l.heading {
            let h = l.raw(f, h);
            (h.cos(), h.sin())
        } else {
            (b.vx, b.vy)
        };
        let n = c.hypot(s);
        if n > 1e-9 {
            b.cos = c / n;
            b.sin = s / n;
        }
        b
    }

    /// Whether vehicle `v` of `row` is present (presence > 0.5, or a non-zero row without a presence feature).
    fn present(&self, row: &[f64], v: usize) -> bool {
        let l = &self.params.layout;
        let f = &row[v * l.features..(v + 1) * l.features];
        match l.presence {
            Some(c) => f[c] > 0.5,
            None => f.iter().any(|x| *x != 0.0),
        }
    }

    fn row_terms(&self, row: &[f64], a: MetaAction) -> HighwayTerms {
        let p = &self.params;
        let ego = self.body(row, 0, None);
        let others: Vec<Body> = (1..p.layout.vehicles).filter(|v| self.present(row, *v)).map(|v| self.body(row, v, Some(&ego))).collect();
        let speed0 = ego.speed();
        let idx = p.ego.next_speed_index(speed0, a.speed_shift);
        let target = p.ego.target_speeds[idx];
        let speed1 = p.ego.speed_after(speed0, target, p.ego.frames);
        let target_lane = p.lanes.map(|l| {
            let cur = l.nearest(ego.y) as i64 + a.lane_shift as i64;
            cur.clamp(0, l.count as i64 - 1) as usize
        });
        let path = self.ego_path(&ego, target, target_lane);
        let end = path[path.len() - 1];
        let collision = self.collides(&path, (ego.cos, ego.sin), &others);
        let mut t = HighwayTerms {
            collision: f64::from(u8::from(collision)),
            lane_change: f64::from(u8::from(a.lane_change)),
            on_road: 1.0,
            ..HighwayTerms::default()
        };
        let (lo, hi) = p.weights.speed_range;
        match p.form {
            RewardForm::Highway => {
                if let (Some(l), Some(lane)) = (p.lanes, target_lane) {
                    t.right_lane = lane as f64 / (l.count.max(2) - 1) as f64;
                    t.on_road = f64::from(u8::from(l.on_road(end.1)));
                }
                t.high_speed = lmap(speed1 * ego.cos, (lo, hi)).clamp(0.0, 1.0);
            }
            RewardForm::Merge => {
                if let Some(l) = p.lanes {
                    t.right_lane = l.nearest(end.1) as f64;
                }
                t.high_speed = lmap(speed1, (lo, hi));
                t.merging_speed = self.merging_deficit(row, &others);
            }
            RewardForm::Roundabout => {
                t.high_speed = idx as f64 / 2.0;
            }
            RewardForm::Intersection => {
                t.high_speed = lmap(speed1, (lo, hi)).clamp(0.0, 1.0);
                t.arrived = f64::from(u8::from(p.exits.iter().any(|z| z.contains(end))));
            }
        }
        t
    }

    /// The ego's centre at frames `0..=frames` of the step: along its heading at the
    /// relaxing speed, and on straight roads approaching the target lane's centre.
    fn ego_path(&self, ego: &Body, target_speed: f64, target_lane: Option<usize>) -> Vec<(f64, f64)> {
        let e = &self.params.ego;
        let lateral = match (self.params.lanes, target_lane) {
            (Some(l), Some(lane)) => Some((lane as f64 * l.width, 1.0 - e.dt / e.tau_lateral)),
            _ => None,
        };
        let (mut x, mut y) = (ego.x, ego.y);
        let mut path = Vec::with_capacity(e.frames + 1);
        path.push((x, y));
        let y0 = ego.y;
        for k in 0..e.frames {
            let v = e.speed_after(ego.speed(), target_speed, k) * e.dt;
            x += v * ego.cos;
            y = match lateral {
                Some((yt, decay)) => yt + (y0 - yt) * decay.powi(k as i32 + 1),
                None => y + v * ego.sin,
            };
            path.push((x, y));
        }
        path
    }

    /// Whether the ego, along `path` at heading `ego_axes`, overlaps any of `others` moving at constant velocity.
    fn collides(&self, path: &[(f64, f64)], ego_axes: (f64, f64), others: &[Body]) -> bool {
        let dt = self.params.ego.dt;
        others.iter().any(|o| {
            path.iter().take(self.params.ego.collision_frames + 1).enumerate().any(|(k, e)| {
                let t = k as f64 * dt;
                let c = (o.x + o.vx * t - e.0, o.y + o.vy * t - e.1);
                rectangles_overlap(c, ego_axes, (o.cos, o.sin), self.params.vehicle_size)
            })
        })
    }

    /// The merging-speed term: `sum (target - speed) / target` over vehicles on the access lane.
    fn merging_deficit(&self, row: &[f64], others: &[Body]) -> f64 {
        let l = &self.params.layout;
        let ego_x_known = l.ranges.get(l.x).copied().flatten().is_none_or(|_| row[l.x] < 1.0 - 1e-6);
        match self.params.ramp {
            Some(z) => others
                .iter()
                .filter(|o| (o.y - z.y_centre).abs() <= z.half_width && o.speed() >= 0.1)
                .filter(|o| !ego_x_known || (o.x >= z.x_range.0 && o.x <= z.x_range.1))
                .map(|o| (z.target_speed - o.speed()) / z.target_speed)
                .sum(),
            None => 0.0,
        }
    }
}

/// Whether two `size = (length, width)` rectangles overlap (separating-axis test):
/// the first centred at the origin with heading `(cos, sin)` `a`, the second at `c` with heading `b`.
pub fn rectangles_overlap(c: (f64, f64), a: (f64, f64), b: (f64, f64), size: (f64, f64)) -> bool {
    let (hl, hw) = (size.0 / 2.0, size.1 / 2.0);
    let axes = [a, (-a.1, a.0), b, (-b.1, b.0)];
    axes.iter().all(|u| {
        let radius = |h: (f64, f64)| hl * (u.0 * h.0 + u.1 * h.1).abs() + hw * (-u.0 * h.1 + u.1 * h.0).abs();
        (u.0 * c.0 + u.1 * c.1).abs() < radius(a) + radius(b)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{arr1, Array2};

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    /// highway-fast-v0's defaults: 5 vehicles x [presence, x, y, vx, vy], relative, 3 lanes.
    fn highway_params() -> HighwayRewardParams {
        let ranges = vec![("x".to_string(), -200.0, 200.0), ("y".to_string(), -12.0, 12.0), ("vx".to_string(), -80.0, 80.0), ("vy".to_string(), -80.0, 80.0)];
        let layout = FeatureLayout::from_names(&names(&["presence", "x", "y", "vx", "vy"]), &ranges, 5, false).unwrap_or_else(|e| unreachable!("{e}"));
        let act = |lane_shift, speed_shift, lane_change| MetaAction { lane_shift, speed_shift, lane_change };
        HighwayRewardParams {
            form: RewardForm::Highway,
            layout,
            weights: RewardWeights { collision: -1.0, right_lane: 0.1, high_speed: 0.4, lane_change: 0.0, merging_speed: 0.0, arrived: 0.0, speed_range: (20.0, 30.0), normalize: true },
            ego: EgoModel { target_speeds: vec![20.0, 25.0, 30.0], frames: 5, dt: 0.2, tau_speed: TAU_ACC, tau_lateral: 0.6, collision_frames: 5 },
            lanes: Some(StraightLanes { count: 3, width: 4.0 }),
            actions: vec![act(-1, 0, true), act(0, 0, false), act(1, 0, true), act(0, 1, false), act(0, -1, false)],
            exits: vec![],
            ramp: None,
            vehicle_size: (VEHICLE_LENGTH, VEHICLE_WIDTH),
        }
    }

    fn oracle(p: HighwayRewardParams) -> HighwayReward {
        HighwayReward::new(p).unwrap_or_else(|e| unreachable!("{e}"))
    }

    /// One normalised highway observation: the ego at (x, y) with speed vx, plus relative vehicles (dx, dy, dvx).
    fn highway_obs(ego: (f64, f64, f64), others: &[(f64, f64, f64)]) -> Vec<f64> {
        let mut row = vec![0.0; 25];
        let put = |row: &mut Vec<f64>, v: usize, x: f64, y: f64, vx: f64| {
            row[v * 5] = 1.0;
            row[v * 5 + 1] = x / 200.0;
            row[v * 5 + 2] = y / 12.0;
            row[v * 5 + 3] = vx / 80.0;
        };
        put(&mut row, 0, ego.0, ego.1, ego.2);
        for (i, o) in others.iter().enumerate() {
            put(&mut row, i + 1, o.0, o.1, o.2);
        }
        row
    }

    fn batch(rows: &[Vec<f64>]) -> Array2<f64> {
        let d = rows[0].len();
        Array2::from_shape_vec((rows.len(), d), rows.concat()).unwrap_or_else(|e| unreachable!("{e}"))
    }

    #[test]
    fn speed_and_lane_terms_by_hand() {
        let o = oracle(highway_params());
        // Ego at 25 m/s on lane 1 (y = 4), alone. IDLE keeps target 25: speed term (25-20)/10 = 0.5,
        // lane term 1/2; reward lmap(0.4*0.5 + 0.1*0.5, [-1, 0.5]) = 1.25/1.5.
        let obs = batch(&vec![highway_obs((100.0, 4.0, 25.0), &[]); 4]);
        let terms = o.terms(obs.view(), arr1(&[1.0, 3.0, 2.0, 0.0]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert!((terms[0].high_speed - 0.5).abs() < 1e-12);
        assert!((terms[0].right_lane - 0.5).abs() < 1e-12);
        assert_eq!(terms[0].collision, 0.0);
        // FASTER: target 30; after 5 frames v = 30 - 5 (2/3)^5.
        let v = 30.0 - 5.0 * (2.0f64 / 3.0).powi(5);
        assert!((terms[1].high_speed - (v - 20.0) / 10.0).abs() < 1e-12);
        // LANE_RIGHT targets lane 2 (the rightmost): lane term 1; LANE_LEFT lane 0: term 0.
        assert!((terms[2].right_lane - 1.0).abs() < 1e-12);
        assert!(terms[3].right_lane.abs() < 1e-12);
        let r = o.rewards(obs.view(), arr1(&[1.0, 3.0, 2.0, 0.0]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert!((r[0] - 1.25 / 1.5).abs() < 1e-12);
    }

    #[test]
    fn collision_by_overlap() {
        let o = oracle(highway_params());
        // Same lane, 4 m ahead, same speed: the rectangles (5 m long) overlap at frame 0.
        let close = highway_obs((100.0, 4.0, 25.0), &[(4.0, 0.0, 0.0)]);
        // 4 m ahead but one lane over (4 m > 2 m width): no overlap.
        let beside = highway_obs((100.0, 4.0, 25.0), &[(4.0, 4.0, 0.0)]);
        // 20 m ahead, closing at 25 m/s: overlaps within the 1 s step.
        let closing = highway_obs((100.0, 4.0, 25.0), &[(20.0, 0.0, -25.0)]);
        // 20 m ahead, closing at 5 m/s: still 15 m apart after the step.
        let slow = highway_obs((100.0, 4.0, 25.0), &[(20.0, 0.0, -5.0)]);
        let obs = batch(&[close, beside, closing, slow]);
        let t = o.terms(obs.view(), arr1(&[1.0; 4]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        let c: Vec<f64> = t.iter().map(|t| t.collision).collect();
        assert_eq!(c, vec![1.0, 0.0, 1.0, 0.0]);
        let r = o.rewards(obs.view(), arr1(&[1.0; 4]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        // Collision: lmap(-1 + 0.05 + 0.2, [-1, 0.5]) = 0.25 / 1.5.
        assert!((r[0] - 0.25 / 1.5).abs() < 1e-12);
    }

    #[test]
    fn absent_rows_do_not_collide() {
        let o = oracle(highway_params());
        let mut row = highway_obs((100.0, 4.0, 25.0), &[(0.0, 0.0, 0.0)]);
        row[5] = 0.0; // presence off: a padding row at the ego's own position
        let t = o.terms(batch(&[row]).view(), arr1(&[1.0]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(t[0].collision, 0.0);
    }

    #[test]
    fn rotated_rectangles() {
        let size = (5.0, 2.0);
        let ahead = (1.0, 0.0);
        let across = (0.0, 1.0);
        // A crossing car 3 m ahead: its 5 m length spans y in [-2.5, 2.5], the ego's front is at 2.5.
        assert!(rectangles_overlap((3.0, 0.0), ahead, across, size));
        assert!(!rectangles_overlap((3.6, 0.0), ahead, across, size));
        // Side by side, 1.9 m apart laterally: overlap; 2.1 m: none.
        assert!(rectangles_overlap((0.0, 1.9), ahead, ahead, size));
        assert!(!rectangles_overlap((0.0, 2.1), ahead, ahead, size));
    }

    #[test]
    fn merge_terms() {
        let mut p = highway_params();
        p.form = RewardForm::Merge;
        p.weights = RewardWeights { collision: -1.0, right_lane: 0.1, high_speed: 0.2, lane_change: -0.05, merging_speed: -0.5, arrived: 0.0, speed_range: (20.0, 30.0), normalize: true };
        p.ego.frames = 15;
        p.ego.dt = 1.0 / 15.0;
        p.lanes = Some(StraightLanes { count: 2, width: 4.0 });
        p.ramp = Some(RampZone { x_range: (230.0, 310.0), y_centre: 8.0, half_width: 2.0, target_speed: 30.0 });
        let o = oracle(p);
        // Ego on lane 1 at 30 m/s, x = 190; a vehicle on the ramp (x = 240, y = 8) at 15 m/s;
        // one on the approach (x = 140) and the lane-end obstacle (x = 300, standing) do not count.
        let row = highway_obs((190.0, 4.0, 30.0), &[(50.0, 4.0, -15.0), (-50.0, 4.0, -10.0), (110.0, 4.0, -30.0)]);
        // With the ego's x at its clip (200), the approach vehicle's x is unknown and it counts too.
        let clipped = highway_obs((200.0, 4.0, 30.0), &[(50.0, 4.0, -15.0), (-50.0, 4.0, -10.0)]);
        let t = o.terms(batch(&[row.clone(), row, clipped]).view(), arr1(&[1.0, 0.0, 1.0]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert!((t[2].merging_speed - (0.5 + 10.0 / 30.0)).abs() < 1e-12);
        assert!((t[0].merging_speed - 0.5).abs() < 1e-12);
        assert!((t[0].right_lane - 1.0).abs() < 1e-12);
        assert!((t[0].high_speed - 1.0).abs() < 1e-12);
        assert_eq!(t[1].lane_change, 1.0);
        // IDLE: 0.1 + 0.2 - 0.25 = 0.05 over [-1.5, 0.3].
        assert!((o.combine(&t[0]) - 1.55 / 1.8).abs() < 1e-12);
    }

    #[test]
    fn intersection_arrival_replaces_the_sum() {
        let ranges = vec![("x".to_string(), -100.0, 100.0), ("y".to_string(), -100.0, 100.0), ("vx".to_string(), -20.0, 20.0), ("vy".to_string(), -20.0, 20.0)];
        let layout = FeatureLayout::from_names(&names(&["presence", "x", "y", "vx", "vy", "cos_h", "sin_h"]), &ranges, 2, true).unwrap_or_else(|e| unreachable!("{e}"));
        let act = |speed_shift| MetaAction { lane_shift: 0, speed_shift, lane_change: false };
        let p = HighwayRewardParams {
            form: RewardForm::Intersection,
            layout,
            weights: RewardWeights { collision: -5.0, right_lane: 0.0, high_speed: 1.0, lane_change: 0.0, merging_speed: 0.0, arrived: 1.0, speed_range: (7.0, 9.0), normalize: false },
            ego: EgoModel { target_speeds: vec![0.0, 4.5, 9.0], frames: 15, dt: 1.0 / 15.0, tau_speed: TAU_ACC, tau_lateral: 0.6, collision_frames: 15 },
            lanes: None,
            actions: vec![act(-1), act(0), act(1)],
            exits: vec![ExitZone { origin: (-11.0, -2.0), direction: (-1.0, 0.0), min_longitudinal: 25.0, half_width: 2.0 }],
            ramp: None,
            vehicle_size: (VEHICLE_LENGTH, VEHICLE_WIDTH),
        };
        let o = oracle(p);
        // Ego heading west at 9 m/s: at x = -20 it is 9 m along the exit, ends the step at about -29: not arrived.
        // At x = -40 it has arrived: the reward is arrived_reward = 1.
        let mk = |x: f64| vec![1.0, x / 100.0, -0.02, -9.0 / 20.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let obs = batch(&[mk(-20.0), mk(-40.0)]);
        let t = o.terms(obs.view(), arr1(&[1.0, 1.0]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(t[0].arrived, 0.0);
        assert!((t[0].high_speed - 1.0).abs() < 1e-12);
        assert_eq!(t[1].arrived, 1.0);
        let r = o.rewards(obs.view(), arr1(&[0.0, 1.0]).view()).unwrap_or_else(|e| unreachable!("{e}"));
        // SLOWER from 9: target 4.5, v = 4.5 + 4.5 (1 - 1/9)^15; speed term clipped lmap over [7, 9].
        let v = 4.5 + 4.5 * (8.0f64 / 9.0).powi(15);
        assert!((r[0] - ((v - 7.0) / 2.0).clamp(0.0, 1.0)).abs() < 1e-12);
        assert!((r[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let o = oracle(highway_params());
        let good = batch(&[highway_obs((0.0, 0.0, 25.0), &[])]);
        let wrong = Array2::<f64>::zeros((1, 24));
        assert!(matches!(o.rewards(wrong.view(), arr1(&[1.0]).view()), Err(CoreError::Shape { arg: "obs", .. })));
        assert!(matches!(o.rewards(good.view(), arr1(&[1.0, 1.0]).view()), Err(CoreError::Shape { arg: "actions", .. })));
        for a in [5.0, -1.0, 1.5, f64::NAN] {
            assert!(matches!(o.rewards(good.view(), arr1(&[a]).view()), Err(CoreError::InvalidValue { arg: "actions", .. })));
        }
        let mut nan = good.clone();
        nan[[0, 3]] = f64::NAN;
        assert!(matches!(o.rewards(nan.view(), arr1(&[1.0]).view()), Err(CoreError::InvalidValue { arg: "obs", .. })));
        assert!(matches!("parking".parse::<RewardForm>(), Err(CoreError::UnknownChoice { arg: "form", .. })));
        let mut p = highway_params();
        p.weights.high_speed = -0.1;
        p.weights.right_lane = -0.9; // [collision, high + right] = [-1, -1]: empty
        assert!(matches!(HighwayReward::new(p), Err(CoreError::InvalidValue { arg: "weights", .. })));
        let mut p = highway_params();
        p.ego.target_speeds = vec![25.0];
        assert!(matches!(HighwayReward::new(p), Err(CoreError::InvalidValue { arg: "target_speeds", .. })));
        assert!(matches!(
            FeatureLayout::from_names(&names(&["presence", "y", "vx"]), &[], 5, false),
            Err(CoreError::InvalidValue { arg: "features", .. })
        ));
    }
}
