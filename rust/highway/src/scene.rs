//! Scenes from observations: the twin scene a Kinematics observation describes, for the
//! simulation reward oracle (`rad_wrappers.oracles.HighwaySimulationReward`).
//!
//! A [`Scene`] holds a copy of an env and the observation that env showed the agent (the
//! reference: by default the one it shows now; intersection-v0 removes arrived vehicles and
//! spawns new ones *after* its step's observation, so the observation it returned is passed in
//! and its rows are matched to the scene's entities bit for bit, a row whose vehicle has left
//! showing nothing). [`Scene::build`]
//! turns another observation `s` of the same shape into an env whose ego and observed road
//! entities sit where `s` puts them: every feature of every row is decoded (the observation's
//! normalisation undone) and the difference from the current observation's decoded value is
//! applied to the entity that row shows. Relative rows (`absolute: false`) move with the ego.
//! Where `s` equals the current observation bit for bit nothing moves, so the scene of the true
//! observation is the env itself and its reward is the env's, exactly.
//!
//! What the observation does not carry is the env's own: the vehicles no row shows, every
//! vehicle's IDM/MOBIL parameters, target speed, route, decision timer and crash flags, the road,
//! the generator, the time and the regulation state.
//!
//! - Position (`x`, `y`): moved by the decoded difference.
//! - Heading: from `heading`, else `cos_h`/`sin_h`, where the observation has them and they differ;
//!   otherwise from the velocity (below).
//! - Speed (`vx`, `vy`): the new velocity `v' = v + Δv` gives the speed along the direction of `v'`
//!   nearest the vehicle's heading (a reversing vehicle keeps reversing); when no heading feature
//!   changed, the heading turns to that direction. Slower than [`MIN_TURN_SPEED`], the heading stays
//!   and the speed is `v'` projected on it (a near-stopped car is not spun around by a small `Δv`).
//! - Lanes: a vehicle or object that moved takes the lane `get_closest_lane_index` gives; a
//!   vehicle that was not changing lanes (target lane = lane) targets its new lane.
//! - `presence` and the route/offset features (`cos_d`, `sin_d`, `long_off`, `lat_off`, `ang_off`)
//!   are not read: a row keeps its entity, and an empty row stays empty.
//! - A clipped feature moves its entity by the difference of the clipped values.

use crate::env::Env;
use crate::error::{HighwayError, Result};
use crate::geom::{clip, dot, lmap, norm, wrap_to_pi, V2};
use crate::observation::{entity_row, with_observed, Feature};
use crate::vehicle::Vehicle;

/// Below this speed (m/s) a velocity difference does not turn a vehicle (see the module docs).
pub const MIN_TURN_SPEED: f64 = 1.0;

/// What one observation row shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Row {
    Vehicle(usize),
    Object(usize),
    Empty,
}

/// The decoded differences of one row, by feature.
#[derive(Clone, Copy, Debug, Default)]
struct Delta {
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    heading: f64,
    cos_h: f64,
    sin_h: f64,
}

/// An env and the observation it shows now; see the module docs.
#[derive(Clone, Debug)]
pub struct Scene {
    base: Env,
    current: Vec<f32>,
    rows: Vec<Row>,
    /// Per feature column, the `features_range` that normalised it (`None`: not normalised).
    ranges: Vec<Option<[f64; 2]>>,
}

impl Scene {
    /// The scene of `env` as it stands (a reset env, not shuffling its observation rows), against
    /// `reference`, the observation the env last returned (`None`: the one it shows now).
    pub fn new(env: &Env, reference: Option<&[f32]>) -> Result<Self> {
        let core = &env.core;
        if core.controlled.is_empty() {
            return Err(HighwayError::invalid("env", "the env has no controlled vehicle: reset it first"));
        }
        if core.obs.shuffled {
            return Err(HighwayError::invalid(
                "env",
                "observation order \"shuffled\" hides which vehicle each row shows: configure order \"sorted\" (the default)",
            ));
        }
        if core.obs.normalize && core.obs_range.is_none() {
            return Err(HighwayError::invalid("env", "the env has not observed yet (features_range unresolved): reset it first"));
        }
        let mut base = env.clone();
        let mut current = vec![0.0f32; base.obs_len()];
        base.observe(&mut current);
        let observer = base.core.controlled[0];
        let mut rows = vec![Row::Empty; base.core.obs.vehicles_count];
        rows[0] = Row::Vehicle(observer);
        with_observed(&base.core.obs, &base.core.road, observer, |list| {
            for (r, &(_, j, is_vehicle)) in list.iter().enumerate() {
                rows[r + 1] = if is_vehicle { Row::Vehicle(j as usize) } else { Row::Object(j as usize) };
            }
        });
        let ranges = base
            .core
            .obs
            .features
            .iter()
            .map(|f| {
                if !base.core.obs.normalize {
                    return None;
                }
                base.core.obs_range.as_ref().and_then(|rg| rg.iter().find(|(name, _)| name == f.name()).map(|(_, r)| *r))
            })
            .collect();
        let mut scene = Self { base, current, rows, ranges };
        if let Some(given) = reference {
            if given.len() != scene.current.len() {
                return Err(HighwayError::invalid(
                    "reference",
                    format!("the reference observation has {} values, the env's has {}", given.len(), scene.current.len()),
                ));
            }
            if !same_bits(given, &scene.current) {
                scene.rows = scene.match_rows(given);
                scene.current = given.to_vec();
            }
        }
        Ok(scene)
    }

    /// Row `j`'s encoding (`is_vehicle`: a vehicle, else an object) as the observation encodes it.
    fn encode(&self, j: usize, is_vehicle: bool, out: &mut [f32]) {
        let core = &self.base.core;
        let ego = core.ego();
        let mut raw = vec![0.0f64; out.len()];
        entity_row(&core.obs, &core.road, ego, ego.velocity(), j, is_vehicle, &mut raw);
        for (c, (o, x)) in out.iter_mut().zip(raw).enumerate() {
            let mut x = x;
            if let Some([lo, hi]) = self.ranges[c] {
                x = lmap(x, [lo, hi], [-1.0, 1.0]);
                if core.obs.clip {
                    x = clip(x, -1.0, 1.0);
                }
            }
            *o = x as f32;
        }
    }

    /// What each row of `reference` shows: the first entity not yet taken whose encoding equals the row bit for bit.
    fn match_rows(&self, reference: &[f32]) -> Vec<Row> {
        let core = &self.base.core;
        let nf = core.obs.features.len();
        let observer = core.controlled[0];
        let presence = core.obs.features.iter().position(|f| *f == Feature::Presence);
        let mut candidates: Vec<(Row, Vec<f32>)> = Vec::new();
        for j in (0..core.road.vehicles.len()).filter(|&j| j != observer) {
            let mut row = vec![0.0f32; nf];
            self.encode(j, true, &mut row);
            candidates.push((Row::Vehicle(j), row));
        }
        if core.obs.include_obstacles {
            for j in 0..core.road.objects.len() {
                let mut row = vec![0.0f32; nf];
                self.encode(j, false, &mut row);
                candidates.push((Row::Object(j), row));
            }
        }
        let mut taken = vec![false; candidates.len()];
        let mut rows = vec![Row::Empty; core.obs.vehicles_count];
        rows[0] = Row::Vehicle(observer);
        for (r, slot) in rows.iter_mut().enumerate().skip(1) {
            let target = &reference[r * nf..(r + 1) * nf];
            if presence.is_some_and(|c| target[c] == 0.0) {
                continue;
            }
            if let Some(k) = (0..candidates.len()).find(|&k| !taken[k] && same_bits(&candidates[k].1, target)) {
                taken[k] = true;
                *slot = candidates[k].0;
            }
        }
        rows
    }

    /// The observation the env shows now (row-major `vehicles_count × len(features)`).
    pub fn current(&self) -> &[f32] {
        &self.current
    }

    /// The env the scene was taken from.
    pub fn env(&self) -> &Env {
        &self.base
    }

    fn decode(&self, c: usize, x: f32) -> f64 {
        match self.ranges[c] {
            Some([lo, hi]) => lmap(x as f64, [-1.0, 1.0], [lo, hi]),
            None => x as f64,
        }
    }

    fn row_delta(&self, obs: &[f32], r: usize) -> Delta {
        if self.rows[r] == Row::Empty {
            return Delta::default();
        }
        let feats = &self.base.core.obs.features;
        let nf = feats.len();
        let mut d = Delta::default();
        for (c, &f) in feats.iter().enumerate() {
            let (new, old) = (obs[r * nf + c], self.current[r * nf + c]);
            if same_bits(&[new], &[old]) {
                continue;
            }
            let diff = self.decode(c, new) - self.decode(c, old);
            match f {
                Feature::X => d.x = diff,
                Feature::Y => d.y = diff,
                Feature::Vx => d.vx = diff,
                Feature::Vy => d.vy = diff,
                Feature::Heading => d.heading = diff,
                Feature::CosH => d.cos_h = diff,
                Feature::SinH => d.sin_h = diff,
                _ => {}
            }
        }
        d
    }

    /// The env `obs` describes (see the module docs).
    ///
    /// Errors: `obs` of the wrong length, or holding a non-finite value where the current observation holds a finite one.
    pub fn build(&self, obs: &[f32]) -> Result<Env> {
        if obs.len() != self.current.len() {
            let (r, c) = self.base.obs_shape();
            return Err(HighwayError::invalid(
                "observations",
                format!("an observation has {} values, the env's has {} ({r} rows x {c} features)", obs.len(), self.current.len()),
            ));
        }
        if let Some(i) = (0..obs.len()).find(|&i| !obs[i].is_finite() && self.current[i].is_finite()) {
            return Err(HighwayError::invalid("observations", format!("an observation holds {} at flat index {i}: pass finite values", obs[i])));
        }
        let mut env = self.base.clone();
        let relative = !env.core.obs.absolute;
        let ego = self.row_delta(obs, 0);
        for (r, &row) in self.rows.iter().enumerate() {
            let mut d = if r == 0 { ego } else { self.row_delta(obs, r) };
            if r > 0 && relative {
                d.x += ego.x;
                d.y += ego.y;
                d.vx += ego.vx;
                d.vy += ego.vy;
            }
            let net = env.core.road.network.clone();
            match row {
                Row::Vehicle(j) => move_vehicle(&net, &mut env.core.road.vehicles[j], &d),
                Row::Object(j) => {
                    let o = &mut env.core.road.objects[j];
                    let heading = new_heading(o.heading, &d);
                    if d.x != 0.0 || d.y != 0.0 || heading.is_some() {
                        o.position = [o.position[0] + d.x, o.position[1] + d.y];
                        o.heading = heading.unwrap_or(o.heading);
                        o.lane_index = net.closest_lane_index(o.position, o.heading);
                    }
                }
                Row::Empty => {}
            }
        }
        Ok(env)
    }

    /// One policy step of the scene `obs` describes with `action`: `(reward, terminated)`.
    pub fn step(&self, obs: &[f32], action: i64) -> Result<(f64, bool)> {
        let mut env = self.build(obs)?;
        let mut scratch = vec![0.0f32; env.obs_len()];
        let out = env.step(action, &mut scratch)?;
        Ok((out.reward, out.terminated))
    }
}

/// Equal bit for bit (any NaN equals any NaN).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

/// The heading the heading features give, where they changed.
fn new_heading(heading: f64, d: &Delta) -> Option<f64> {
    if d.heading != 0.0 {
        Some(heading + d.heading)
    } else if d.cos_h != 0.0 || d.sin_h != 0.0 {
        Some((heading.sin() + d.sin_h).atan2(heading.cos() + d.cos_h))
    } else {
        None
    }
}

fn move_vehicle(net: &crate::network::RoadNetwork, v: &mut Vehicle, d: &Delta) {
    let heading = new_heading(v.heading, d);
    let moved = d.x != 0.0 || d.y != 0.0;
    let sped = d.vx != 0.0 || d.vy != 0.0;
    if !moved && !sped && heading.is_none() {
        return;
    }
    if moved {
        v.position = [v.position[0] + d.x, v.position[1] + d.y];
    }
    if let Some(h) = heading {
        v.heading = h;
    }
    if sped {
        let old = v.velocity();
        let vel: V2 = [old[0] + d.vx, old[1] + d.vy];
        let along = [v.heading.cos(), v.heading.sin()];
        let speed = norm(vel);
        if heading.is_none() && speed >= MIN_TURN_SPEED {
            // the direction of vel nearest the heading: forwards, or backwards for a reversing car
            let forwards = dot(vel, along) >= 0.0;
            let h = vel[1].atan2(vel[0]);
            v.heading = if forwards { h } else { wrap_to_pi(h + std::f64::consts::PI) };
            v.speed = if forwards { speed } else { -speed };
        } else {
            v.speed = dot(vel, along);
        }
    }
    let lane = net.closest_lane_index(v.position, v.heading);
    if lane != v.lane_index {
        if v.target_lane_index == v.lane_index {
            v.target_lane_index = lane;
        }
        v.lane_index = lane;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(id: &str) -> Result<Env> {
        let mut e = Env::new(id, None)?;
        let mut obs = vec![0.0f32; e.obs_len()];
        e.reset(Some(&[7]), &mut obs);
        Ok(e)
    }

    fn vehicle_row(scene: &Scene, r: usize) -> Result<usize> {
        match scene.rows[r] {
            Row::Vehicle(j) => Ok(j),
            other => Err(HighwayError::internal(format!("row {r} shows {other:?}, not a vehicle"))),
        }
    }

    #[test]
    fn the_current_observation_gives_the_env_itself() -> Result<()> {
        for id in ["highway-fast-v0", "merge-v0", "roundabout-v0", "intersection-v0"] {
            let e = env(id)?;
            let scene = Scene::new(&e, None)?;
            for a in 0..e.n_actions() as i64 {
                let mut direct = e.clone();
                let mut obs = vec![0.0f32; e.obs_len()];
                let out = direct.step(a, &mut obs)?;
                let (r, t) = scene.step(scene.current(), a)?;
                assert_eq!((r.to_bits(), t), (out.reward.to_bits(), out.terminated), "{id} action {a}");
            }
        }
        Ok(())
    }

    #[test]
    fn a_moved_row_moves_its_vehicle_and_its_lane() -> Result<()> {
        let e = env("highway-fast-v0")?;
        let scene = Scene::new(&e, None)?;
        let (_, nf) = e.obs_shape();
        let mut obs = scene.current().to_vec();
        let j = vehicle_row(&scene, 1)?;
        let before = &e.core.road.vehicles[j];
        // row 1's y (relative, normalised by [-4 * 4, 4 * 4] for 4 lanes): one lane width towards the middle
        let up = if before.lane_index.id < 2 { 1.0 } else { -1.0 };
        let rg = scene.ranges[2].ok_or_else(|| HighwayError::internal("y is not normalised"))?;
        obs[nf + 2] += (up * 2.0 * 4.0 / (rg[1] - rg[0])) as f32;
        let built = scene.build(&obs)?;
        let after = &built.core.road.vehicles[j];
        assert!((after.position[1] - before.position[1] - up * 4.0).abs() < 1e-5);
        assert_eq!(after.position[0], before.position[0]);
        assert_eq!(after.lane_index.id as f64, before.lane_index.id as f64 + up);
        // every other vehicle is untouched
        for (k, (a, b)) in e.core.road.vehicles.iter().zip(&built.core.road.vehicles).enumerate() {
            if k != j {
                assert_eq!(a, b);
            }
        }
        Ok(())
    }

    #[test]
    fn an_ego_difference_moves_the_relative_rows_with_it() -> Result<()> {
        let e = env("highway-fast-v0")?;
        let scene = Scene::new(&e, None)?;
        let mut obs = scene.current().to_vec();
        obs[3] += 0.01; // ego vx: +0.01 of [-80, 80] / 2 = 0.8 m/s
        let built = scene.build(&obs)?;
        let observed: Vec<usize> = scene.rows.iter().filter_map(|r| if let Row::Vehicle(j) = r { Some(*j) } else { None }).collect();
        for &j in &observed {
            let (b, a) = (&e.core.road.vehicles[j], &built.core.road.vehicles[j]);
            assert!((a.velocity()[0] - b.velocity()[0] - 0.8).abs() < 1e-4, "vehicle {j}");
        }
        let unobserved = (0..e.core.road.vehicles.len()).find(|j| !observed.contains(j)).ok_or_else(|| HighwayError::internal("no unobserved vehicle"))?;
        assert_eq!(e.core.road.vehicles[unobserved], built.core.road.vehicles[unobserved]);
        Ok(())
    }

    #[test]
    fn the_returned_observation_is_the_reference_after_intersection_clears_and_spawns() -> Result<()> {
        // intersection-v0 removes and spawns vehicles after the observation it returns: stepping
        // the scene of that observation must still reproduce the env's next step exactly.
        let mut e = env("intersection-v0")?;
        let mut obs = vec![0.0f32; e.obs_len()];
        e.reset(Some(&[0]), &mut obs);
        let mut differed = 0;
        for t in 0..200i64 {
            let a = t % e.n_actions() as i64;
            let scene = Scene::new(&e, Some(&obs))?;
            let mut now = vec![0.0f32; e.obs_len()];
            e.clone().observe(&mut now);
            differed += usize::from(!same_bits(&now, &obs));
            let (r, term) = scene.step(&obs, a)?;
            let out = e.step(a, &mut obs)?;
            assert_eq!((r.to_bits(), term), (out.reward.to_bits(), out.terminated), "step {t}");
            if out.terminated || out.truncated {
                e.reset(None, &mut obs);
            }
        }
        assert!(differed > 0, "no step changed the scene after its observation: the test does not test the reference");
        Ok(())
    }

    #[test]
    fn bad_observations_are_refused() -> Result<()> {
        let e = env("highway-fast-v0")?;
        let scene = Scene::new(&e, None)?;
        assert_eq!(scene.build(&[0.0; 3]).err().and_then(|x| x.arg().map(str::to_string)).as_deref(), Some("observations"));
        let mut obs = scene.current().to_vec();
        obs[1] = f32::NAN;
        assert!(scene.build(&obs).is_err());
        let mut bare = Env::new("highway-fast-v0", None)?;
        bare.core.controlled.clear();
        assert!(Scene::new(&bare, None).is_err());
        Ok(())
    }
}
