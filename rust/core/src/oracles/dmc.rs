//! dm-control suite rewards `R(s, a)` of walker, cheetah, hopper and cartpole, computed from the
//! flattened observation and the action.
//!
//! dm-control pays, per step, a product of `tolerance` functions of physics quantities of the
//! state *after* the step (the state its observation shows): torso height, uprightness, the
//! horizontal velocity of the centre of mass, the pole's angle, the control. Every quantity the
//! four domains' rewards read is a function of what their observations carry:
//!
//! - walker: `height` and the torso's uprightness are observed directly (`orientations` holds
//!   `xx, xz` of every body's frame; the torso's `zz` equals its `xx` in the plane); the speed is
//!   the torso subtree's centre-of-mass x-velocity, which [`PlanarModel`] computes from the body
//!   angles (`atan2(xz, xx)`) and `velocity` (= `qvel`) by planar forward kinematics;
//! - cheetah, hopper: `position` is `qpos[1:]` (all but the root x, which no reward term
//!   depends on), `velocity` is `qvel`: the centre-of-mass velocity and hopper's torso-over-foot
//!   height follow by the same kinematics;
//! - cartpole: `position` is `[cart x, cos θ, sin θ per pole]`, `velocity` is `qvel`.
//!
//! The kinematics replays MuJoCo's `mj_kinematics` for a model of slide and hinge joints whose
//! motion stays in the x–z plane (hinges about ±y, slides in x–z, bodies unrotated), which is
//! what these four models are.

use crate::error::{CoreError, CoreResult};
use ndarray::{Array1, ArrayView1, ArrayView2};
use std::str::FromStr;

/// `tolerance`'s sigmoid shapes that the four domains use (`dm_control.utils.rewards`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sigmoid {
    /// `exp(-(x·scale)²/2)`, `scale = sqrt(-2 ln v)`.
    Gaussian,
    /// `1 - x·scale` where `|x·scale| < 1`, else 0; `scale = 1 - v`.
    Linear,
    /// `1 - (x·scale)²` where `|x·scale| < 1`, else 0; `scale = sqrt(1 - v)`.
    Quadratic,
}

/// dm-control's `rewards.tolerance(x, bounds, margin, sigmoid, value_at_margin)`: 1 inside the
/// closed `bounds`, decaying with the distance to the nearest bound over `margin` (a step when
/// `margin` is 0).
pub fn tolerance(x: f64, bounds: (f64, f64), margin: f64, sigmoid: Sigmoid, value_at_margin: f64) -> f64 {
    let (lo, hi) = bounds;
    if lo <= x && x <= hi {
        return 1.0;
    }
    if margin == 0.0 {
        return 0.0;
    }
    let d = if x < lo { lo - x } else { x - hi } / margin;
    match sigmoid {
        Sigmoid::Gaussian => {
            let scale = (-2.0 * value_at_margin.ln()).sqrt();
            (-0.5 * (d * scale).powi(2)).exp()
        }
        Sigmoid::Linear => {
            let scaled = d * (1.0 - value_at_margin);
            if scaled.abs() < 1.0 {
                1.0 - scaled
            } else {
                0.0
            }
        }
        Sigmoid::Quadratic => {
            let scaled = d * (1.0 - value_at_margin).sqrt();
            if scaled.abs() < 1.0 {
                1.0 - scaled * scaled
            } else {
                0.0
            }
        }
    }
}

/// `tolerance`'s default `value_at_margin`.
const DEFAULT_MARGIN_VALUE: f64 = 0.1;

/// The suite tasks served, with dm-control 1.0's constants (`dm_control/suite/<domain>.py`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DmcTask {
    /// walker-stand: `(3·standing + upright) / 4`.
    WalkerStand,
    /// walker-walk: the stand reward times `(5·move + 1) / 6`, target speed 1.
    WalkerWalk,
    /// walker-run: as walk, target speed 8.
    WalkerRun,
    /// cheetah-run: `tolerance(speed, (10, ∞), margin 10, linear, 0)`.
    CheetahRun,
    /// hopper-stand: `standing · (mean small_control + 4) / 5`.
    HopperStand,
    /// hopper-hop: `standing · tolerance(speed, (2, ∞), margin 1, linear, 0.5)`.
    HopperHop,
    /// cartpole-balance and cartpole-swingup (the same smooth reward; they differ in the start state).
    CartpoleSmooth,
    /// cartpole-balance_sparse and cartpole-swingup_sparse.
    CartpoleSparse,
}

/// The task names `FromStr` accepts.
const TASK_NAMES: &str = "'walker-stand', 'walker-walk', 'walker-run', 'cheetah-run', 'hopper-stand', 'hopper-hop', \
'cartpole-balance', 'cartpole-swingup', 'cartpole-balance_sparse', 'cartpole-swingup_sparse', 'cartpole-two_poles', 'cartpole-three_poles'";

impl FromStr for DmcTask {
    type Err = CoreError;
    fn from_str(s: &str) -> CoreResult<Self> {
        let key = s.to_ascii_lowercase().replace('/', "-");
        Ok(match key.as_str() {
            "walker-stand" => DmcTask::WalkerStand,
            "walker-walk" => DmcTask::WalkerWalk,
            "walker-run" => DmcTask::WalkerRun,
            "cheetah-run" => DmcTask::CheetahRun,
            "hopper-stand" => DmcTask::HopperStand,
            "hopper-hop" => DmcTask::HopperHop,
            "cartpole-balance" | "cartpole-swingup" | "cartpole-two_poles" | "cartpole-three_poles" => DmcTask::CartpoleSmooth,
            "cartpole-balance_sparse" | "cartpole-swingup_sparse" => DmcTask::CartpoleSparse,
            _ => return Err(CoreError::UnknownChoice { arg: "task", got: s.to_string(), choices: TASK_NAMES }),
        })
    }
}

impl DmcTask {
    /// The domain: `"walker"`, `"cheetah"`, `"hopper"` or `"cartpole"`.
    pub fn domain(self) -> &'static str {
        match self {
            DmcTask::WalkerStand | DmcTask::WalkerWalk | DmcTask::WalkerRun => "walker",
            DmcTask::CheetahRun => "cheetah",
            DmcTask::HopperStand | DmcTask::HopperHop => "hopper",
            DmcTask::CartpoleSmooth | DmcTask::CartpoleSparse => "cartpole",
        }
    }

    /// The observation fields the reward reads, in the order [`DmcReward::new`] resolves them.
    fn fields(self) -> &'static [&'static str] {
        match self.domain() {
            "walker" => &["height", "orientations", "velocity"],
            _ => &["position", "velocity"],
        }
    }
}

/// One body of a planar model (MuJoCo's `body_*` arrays, x and z components).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarBody {
    /// `body_parentid` (0 is the world; a parent comes before its children).
    pub parent: usize,
    /// `body_pos`: the frame's offset in the parent's frame.
    pub pos: [f64; 2],
    /// `body_ipos`: the centre of mass in the body's frame.
    pub ipos: [f64; 2],
    /// `body_mass`.
    pub mass: f64,
}

/// A joint's kind: the two kinds these models have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// A slide along `axis` (x, z) of the body's frame.
    Slide {
        /// `jnt_axis` (x, z).
        axis: [f64; 2],
    },
    /// A hinge about `sign · y`.
    Hinge {
        /// `jnt_axis[1]`: +1 or -1.
        sign: f64,
    },
}

/// One joint of a planar model (MuJoCo's `jnt_*` arrays).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarJoint {
    /// `jnt_bodyid`.
    pub body: usize,
    /// Slide or hinge.
    pub kind: JointKind,
    /// `jnt_pos` (x, z): the anchor in the body's frame.
    pub anchor: [f64; 2],
    /// `qpos0` of the joint (its reference).
    pub qpos0: f64,
    /// `jnt_qposadr`.
    pub qposadr: usize,
    /// `jnt_dofadr`.
    pub dofadr: usize,
}

/// A MuJoCo model whose motion stays in the x–z plane, with named bodies the rewards read.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarModel {
    /// Every body, the world (index 0) included.
    pub bodies: Vec<PlanarBody>,
    /// Every joint, in MuJoCo's order (a body's joints in sequence).
    pub joints: Vec<PlanarJoint>,
    /// Index of the `torso` body (whose subtree's centre of mass is the speed).
    pub torso: usize,
    /// Index of the `foot` body (hopper's height is torso over foot), if the task needs it.
    pub foot: Option<usize>,
}

/// A field of the flattened observation: `(name, start, length)`.
pub type ObsField = (String, usize, usize);

/// Everything a kernel is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct DmcParams {
    /// The task.
    pub task: DmcTask,
    /// The fields of the flattened observation (`gymnasium.spaces.flatten` order of the Dict space).
    pub fields: Vec<ObsField>,
    /// Width of one action (`model.nu`).
    pub action_dim: usize,
    /// The planar model (walker, cheetah, hopper; ignored for cartpole).
    pub model: Option<PlanarModel>,
}

/// MuJoCo's `mjJNT_SLIDE` and `mjJNT_HINGE`.
pub const MJ_SLIDE: i64 = 2;
/// See [`MJ_SLIDE`].
pub const MJ_HINGE: i64 = 3;

impl PlanarBody {
    /// A body from MuJoCo's arrays (`body_parentid`, `body_pos`, `body_quat`, `body_ipos`,
    /// `body_mass`); refused unless its frame is unrotated (y offsets do not move anything in x–z).
    pub fn from_mujoco(index: usize, parent: usize, pos: [f64; 3], quat: [f64; 4], ipos: [f64; 3], mass: f64) -> CoreResult<Self> {
        if quat != [1.0, 0.0, 0.0, 0.0] {
            return Err(CoreError::invalid("body_quat", format!("body {index} is rotated ({quat:?}): only unrotated bodies are served; pass a stock suite model")));
        }
        Ok(PlanarBody { parent, pos: [pos[0], pos[2]], ipos: [ipos[0], ipos[2]], mass })
    }
}

impl PlanarJoint {
    /// A joint from MuJoCo's arrays (`jnt_bodyid`, `jnt_type`, `jnt_axis`, `jnt_pos`, `qpos0`,
    /// `jnt_qposadr`, `jnt_dofadr`); refused unless it moves its body in the x–z plane.
    #[allow(clippy::too_many_arguments)]
    pub fn from_mujoco(index: usize, body: usize, kind: i64, axis: [f64; 3], anchor: [f64; 3], qpos0: f64, qposadr: usize, dofadr: usize) -> CoreResult<Self> {
        let kind = match kind {
            MJ_SLIDE if axis[1] == 0.0 => JointKind::Slide { axis: [axis[0], axis[2]] },
            MJ_HINGE if axis[0] == 0.0 && axis[2] == 0.0 && axis[1].abs() == 1.0 => JointKind::Hinge { sign: axis[1] },
            MJ_SLIDE | MJ_HINGE => {
                return Err(CoreError::invalid("jnt_axis", format!("joint {index} has axis {axis:?}: only slides in x–z and hinges about ±y are planar")));
            }
            other => {
                return Err(CoreError::invalid("jnt_type", format!("joint {index} has type {other}: only slide ({MJ_SLIDE}) and hinge ({MJ_HINGE}) joints are served")));
            }
        };
        Ok(PlanarJoint { body, kind, anchor: [anchor[0], anchor[2]], qpos0, qposadr, dofadr })
    }
}

/// Where a joint's coordinate is read from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Coordinate {
    /// Not observed; a root slide that moves every body alike, so no reward term depends on it.
    Unobserved,
    /// `obs[i]` is the joint's `qpos`.
    Qpos(usize),
    /// The joint is its body's last and only hinge: the body's world angle is `atan2(obs[sin], obs[cos])`.
    BodyAngle { cos: usize, sin: usize },
}

/// Per joint, its anchor and (slides) its axis in the world frame.
type JointFrames = Vec<([f64; 2], [f64; 2])>;

#[derive(Debug, Clone)]
struct Kinematics {
    model: PlanarModel,
    coordinate: Vec<Coordinate>,
    /// `obs` index of each joint's velocity.
    velocity: Vec<usize>,
    /// Per body, the joints that move it (its own and its ancestors').
    movers: Vec<Vec<usize>>,
    /// Which bodies are in the torso's subtree.
    in_torso_subtree: Vec<bool>,
    torso_mass: f64,
}

/// One row's derived physics: `(speed, height)` as the task reads them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantities {
    /// The torso subtree's centre-of-mass x-velocity (`torso_subtreelinvel[0]`), or NaN when unused.
    pub speed: f64,
    /// Walker: torso height; hopper: torso-over-foot centre-of-mass height; NaN for the others.
    pub height: f64,
    /// Walker: the torso's uprightness (its frame's `zz`, observed as `xx`); NaN for the others.
    pub upright: f64,
}

/// The names of [`Quantities`]' fields, the keys of the bindings' `quantities()` dict.
pub const QUANTITY_NAMES: [&str; 3] = ["speed", "height", "upright"];

fn rot(angle: f64, v: [f64; 2]) -> [f64; 2] {
    // Rotation about +y by `angle`, on (x, z): MuJoCo's R_y.
    let (s, c) = angle.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}

fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn scale(a: [f64; 2], k: f64) -> [f64; 2] {
    [a[0] * k, a[1] * k]
}

impl Kinematics {
    fn new(model: PlanarModel, coordinate: Vec<Coordinate>, velocity: Vec<usize>) -> CoreResult<Self> {
        let nb = model.bodies.len();
        let mut movers: Vec<Vec<usize>> = vec![Vec::new(); nb];
        let mut in_torso_subtree = vec![false; nb];
        for b in 1..nb {
            let parent = model.bodies[b].parent;
            let mut own: Vec<usize> = movers[parent].clone();
            own.extend(model.joints.iter().enumerate().filter(|(_, j)| j.body == b).map(|(i, _)| i));
            movers[b] = own;
            in_torso_subtree[b] = b == model.torso || in_torso_subtree[parent];
        }
        let torso_mass: f64 = (0..nb).filter(|&b| in_torso_subtree[b]).map(|b| model.bodies[b].mass).sum();
        if torso_mass.is_nan() || torso_mass <= 0.0 {
            return Err(CoreError::invalid("body_mass", "the torso's subtree has no mass: pass the model's body_mass"));
        }
        Ok(Kinematics { model, coordinate, velocity, movers, in_torso_subtree, torso_mass })
    }

    /// `(xipos per body, joint anchors and world axes)` of one observation row.
    fn positions(&self, obs: ArrayView1<f64>) -> (Vec<[f64; 2]>, JointFrames) {
        let m = &self.model;
        let nb = m.bodies.len();
        let mut frame: Vec<([f64; 2], f64)> = vec![([0.0, 0.0], 0.0); nb];
        let mut xipos = vec![[0.0, 0.0]; nb];
        // (anchor, slide axis in the world) of every joint; the axis is unused for hinges.
        let mut joint_frames = vec![([0.0, 0.0], [0.0, 0.0]); m.joints.len()];
        for b in 1..nb {
            let body = &m.bodies[b];
            let (pp, pa) = frame[body.parent];
            let (mut p, mut angle) = (add(pp, rot(pa, body.pos)), pa);
            for (ji, j) in m.joints.iter().enumerate().filter(|(_, j)| j.body == b) {
                let anchor = add(p, rot(angle, j.anchor));
                match j.kind {
                    JointKind::Slide { axis } => {
                        let world = rot(angle, axis);
                        let q = match self.coordinate[ji] {
                            Coordinate::Qpos(i) => obs[i] - j.qpos0,
                            _ => 0.0,
                        };
                        p = add(p, scale(world, q));
                        joint_frames[ji] = (anchor, world);
                    }
                    JointKind::Hinge { sign } => {
                        angle = match self.coordinate[ji] {
                            Coordinate::Qpos(i) => angle + sign * (obs[i] - j.qpos0),
                            Coordinate::BodyAngle { cos, sin } => obs[sin].atan2(obs[cos]),
                            Coordinate::Unobserved => angle,
                        };
                        p = sub(anchor, rot(angle, j.anchor));
                        joint_frames[ji] = (anchor, [0.0, 0.0]);
                    }
                }
            }
            frame[b] = (p, angle);
            xipos[b] = add(p, rot(angle, body.ipos));
        }
        (xipos, joint_frames)
    }

    /// `(speed, xipos)`: the torso subtree's centre-of-mass x-velocity and every body's centre of mass.
    fn speed_and_xipos(&self, obs: ArrayView1<f64>) -> (f64, Vec<[f64; 2]>) {
        let (xipos, joint_frames) = self.positions(obs);
        let m = &self.model;
        let mut momentum_x = 0.0;
        for (b, body) in m.bodies.iter().enumerate().filter(|(b, _)| self.in_torso_subtree[*b]) {
            let mut vx = 0.0;
            for &ji in &self.movers[b] {
                let qdot = obs[self.velocity[ji]];
                let (anchor, axis) = joint_frames[ji];
                vx += match m.joints[ji].kind {
                    JointKind::Slide { .. } => axis[0] * qdot,
                    // ω × r with ω = sign·q̇ about y: x component ω·r_z.
                    JointKind::Hinge { sign } => sign * qdot * (xipos[b][1] - anchor[1]),
                };
            }
            momentum_x += body.mass * vx;
        }
        (momentum_x / self.torso_mass, xipos)
    }
}

/// The analytic reward of one dm-control suite task.
#[derive(Debug, Clone)]
pub struct DmcReward {
    params: DmcParams,
    obs_dim: usize,
    kinematics: Option<Kinematics>,
    /// Walker: (height, torso xx); cartpole: (cart x, first pole's cos) and the pole count.
    height: usize,
    upright: usize,
    poles: usize,
    position: usize,
    velocity: usize,
}

fn field(fields: &[ObsField], name: &'static str) -> CoreResult<(usize, usize)> {
    fields.iter().find(|(n, _, _)| n == name).map(|(_, s, l)| (*s, *l)).ok_or_else(|| {
        CoreError::invalid("fields", format!("the observation has no `{name}` field: pass the flattened layout of the env's Dict observation space"))
    })
}

fn check_model(model: &PlanarModel) -> CoreResult<()> {
    let nb = model.bodies.len();
    if nb < 2 || model.torso == 0 || model.torso >= nb || model.foot.is_some_and(|f| f == 0 || f >= nb) {
        return Err(CoreError::invalid("torso", format!("body indices must lie in [1, {nb}): pass the model's torso (and foot) body ids")));
    }
    for (b, body) in model.bodies.iter().enumerate().skip(1) {
        if body.parent >= b {
            return Err(CoreError::invalid("body_parentid", format!("body {b} has parent {}: MuJoCo orders parents first; pass model.body_parentid", body.parent)));
        }
        if !body.mass.is_finite() || body.mass < 0.0 || body.pos.iter().chain(&body.ipos).any(|v| !v.is_finite()) {
            return Err(CoreError::invalid("body_mass", format!("body {b} has a negative or non-finite mass or offset: pass the model's arrays")));
        }
    }
    for (i, j) in model.joints.iter().enumerate() {
        if j.qposadr >= crate::MAX_ELEMENTS || j.dofadr >= crate::MAX_ELEMENTS {
            return Err(CoreError::invalid("jnt_qposadr", format!("joint {i} has addresses {} / {}: pass the model's jnt_qposadr and jnt_dofadr", j.qposadr, j.dofadr)));
        }
        if j.body == 0 || j.body >= nb || !j.qpos0.is_finite() || j.anchor.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::invalid("jnt_bodyid", format!("joint {i} is on body {} or has non-finite values: pass the model's arrays", j.body)));
        }
        if let JointKind::Hinge { sign } = j.kind {
            if sign != 1.0 && sign != -1.0 {
                return Err(CoreError::invalid("jnt_axis", format!("hinge {i} has axis y = {sign}: only hinges about ±y are planar")));
            }
        }
    }
    Ok(())
}

impl DmcReward {
    /// The oracle of a task observed through `params.fields`.
    pub fn new(params: DmcParams) -> CoreResult<Self> {
        if params.action_dim == 0 || params.action_dim > crate::MAX_ELEMENTS {
            return Err(CoreError::invalid("action_dim", format!("it is {}: pass the env's action width (model.nu)", params.action_dim)));
        }
        let obs_dim = params.fields.iter().try_fold(0usize, |acc, (_, _, l)| acc.checked_add(*l)).filter(|&d| d <= crate::MAX_ELEMENTS);
        let Some(obs_dim) = obs_dim else {
            return Err(CoreError::invalid("fields", format!("the fields add up to more than {} values", crate::MAX_ELEMENTS)));
        };
        let mut end = 0;
        for (name, start, len) in &params.fields {
            if *start != end {
                return Err(CoreError::invalid("fields", format!("`{name}` starts at {start}, not {end}: pass the fields in flattened order, back to back")));
            }
            end += len;
        }
        for name in params.task.fields() {
            field(&params.fields, name)?;
        }
        let mut out = DmcReward { obs_dim, kinematics: None, height: 0, upright: 0, poles: 0, position: 0, velocity: 0, params: params.clone() };
        let task = params.task;
        match task.domain() {
            "cartpole" => {
                let (p, pl) = field(&params.fields, "position")?;
                let (v, vl) = field(&params.fields, "velocity")?;
                if pl < 3 || (pl - 1) % 2 != 0 || vl != 1 + (pl - 1) / 2 {
                    return Err(CoreError::invalid(
                        "fields",
                        format!("cartpole's position has {pl} values and velocity {vl}: a cart with n poles observes 1 + 2n and 1 + n"),
                    ));
                }
                out.poles = (pl - 1) / 2;
                out.position = p;
                out.velocity = v;
            }
            domain => {
                let model = params.model.clone().ok_or_else(|| CoreError::invalid("model", format!("{domain} needs its planar model: pass the model arrays")))?;
                check_model(&model)?;
                if task.domain() == "hopper" && model.foot.is_none() {
                    return Err(CoreError::invalid("foot", "hopper's height is torso over foot: pass the foot body id"));
                }
                let (v, vl) = field(&params.fields, "velocity")?;
                let nv = model.joints.iter().map(|j| j.dofadr + 1).max().unwrap_or(0);
                if vl != nv || model.joints.iter().any(|j| j.dofadr >= vl) {
                    return Err(CoreError::invalid("fields", format!("`velocity` has {vl} values but the model has {nv} degrees of freedom: pass the env's own model")));
                }
                let velocity: Vec<usize> = model.joints.iter().map(|j| v + j.dofadr).collect();
                let coordinate = if domain == "walker" {
                    out.height = field(&params.fields, "height")?.0;
                    let (o, ol) = field(&params.fields, "orientations")?;
                    if ol != 2 * (model.bodies.len() - 1) {
                        return Err(CoreError::invalid("fields", format!("`orientations` has {ol} values: walker observes (xx, xz) of each of its {} bodies", model.bodies.len() - 1)));
                    }
                    out.upright = o + 2 * (model.torso - 1);
                    walker_coordinates(&model, o)?
                } else {
                    let (p, pl) = field(&params.fields, "position")?;
                    qpos_coordinates(&model, p, pl)?
                };
                out.kinematics = Some(Kinematics::new(model, coordinate, velocity)?);
            }
        }
        Ok(out)
    }

    /// The configuration.
    pub fn params(&self) -> &DmcParams {
        &self.params
    }

    /// Width of one observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Width of one action.
    pub fn action_dim(&self) -> usize {
        self.params.action_dim
    }

    /// Rewards `[M]` of `obs [M, obs_dim]` and `actions [M, action_dim]`.
    pub fn rewards(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
        self.check(obs, actions)?;
        Ok((0..obs.nrows()).map(|i| self.row_reward(obs.row(i), actions.row(i))).collect())
    }

    /// The physics quantities the reward reads, per row (see [`Quantities`]).
    pub fn quantities(&self, obs: ArrayView2<f64>) -> CoreResult<Vec<Quantities>> {
        let actions = Array1::<f64>::zeros(obs.nrows() * self.action_dim());
        let actions = actions.into_shape_with_order((obs.nrows(), self.action_dim())).map_err(|e| CoreError::Internal { what: e.to_string() })?;
        self.check(obs, actions.view())?;
        Ok((0..obs.nrows()).map(|i| self.row_quantities(obs.row(i))).collect())
    }

    fn check(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<()> {
        let (d, a) = (self.obs_dim, self.action_dim());
        let name = self.params.task.domain();
        if obs.ncols() != d {
            return Err(CoreError::shape("obs", format!("[M, {d}] (the flattened {name} observation)"), format!("[{}, {}]", obs.nrows(), obs.ncols())));
        }
        if actions.ncols() != a || actions.nrows() != obs.nrows() {
            return Err(CoreError::shape("actions", format!("[{}, {a}] (one {name} action per observation row)", obs.nrows()), format!("[{}, {}]", actions.nrows(), actions.ncols())));
        }
        for (arg, x) in [("obs", obs), ("actions", actions)] {
            if let Some(((row, feature), v)) = x.indexed_iter().find(|(_, v)| !v.is_finite()) {
                return Err(CoreError::invalid(arg, format!("row {row}, feature {feature} is {v}: pass finite values")));
            }
        }
        Ok(())
    }

    fn row_quantities(&self, obs: ArrayView1<f64>) -> Quantities {
        let mut q = Quantities { speed: f64::NAN, height: f64::NAN, upright: f64::NAN };
        if let Some(k) = &self.kinematics {
            let (speed, xipos) = k.speed_and_xipos(obs);
            q.speed = speed;
            match self.params.task.domain() {
                "walker" => {
                    q.height = obs[self.height];
                    q.upright = obs[self.upright];
                }
                "hopper" => {
                    let foot = k.model.foot.unwrap_or(k.model.torso);
                    q.height = xipos[k.model.torso][1] - xipos[foot][1];
                }
                _ => {}
            }
        }
        q
    }

    fn row_reward(&self, obs: ArrayView1<f64>, action: ArrayView1<f64>) -> f64 {
        use Sigmoid::{Gaussian, Linear, Quadratic};
        let inf = f64::INFINITY;
        let small_control = |a: f64| tolerance(a, (0.0, 0.0), 1.0, Quadratic, 0.0);
        match self.params.task {
            DmcTask::WalkerStand | DmcTask::WalkerWalk | DmcTask::WalkerRun => {
                // walker.py: _STAND_HEIGHT = 1.2, _WALK_SPEED = 1, _RUN_SPEED = 8.
                let q = self.row_quantities(obs);
                let standing = tolerance(q.height, (1.2, inf), 0.6, Gaussian, DEFAULT_MARGIN_VALUE);
                let stand = (3.0 * standing + (1.0 + q.upright) / 2.0) / 4.0;
                let speed = match self.params.task {
                    DmcTask::WalkerWalk => 1.0,
                    DmcTask::WalkerRun => 8.0,
                    _ => return stand,
                };
                let moving = tolerance(q.speed, (speed, inf), speed / 2.0, Linear, 0.5);
                stand * (5.0 * moving + 1.0) / 6.0
            }
            // cheetah.py: _RUN_SPEED = 10.
            DmcTask::CheetahRun => tolerance(self.row_quantities(obs).speed, (10.0, inf), 10.0, Linear, 0.0),
            DmcTask::HopperStand | DmcTask::HopperHop => {
                // hopper.py: _STAND_HEIGHT = 0.6 (bounds (0.6, 2)), _HOP_SPEED = 2.
                let q = self.row_quantities(obs);
                let standing = tolerance(q.height, (0.6, 2.0), 0.0, Gaussian, DEFAULT_MARGIN_VALUE);
                if self.params.task == DmcTask::HopperHop {
                    standing * tolerance(q.speed, (2.0, inf), 1.0, Linear, 0.5)
                } else {
                    let mean = action.iter().map(|&a| small_control(a)).sum::<f64>() / action.len() as f64;
                    standing * (mean + 4.0) / 5.0
                }
            }
            DmcTask::CartpoleSmooth | DmcTask::CartpoleSparse => self.cartpole(obs, action, small_control),
        }
    }

    fn cartpole(&self, obs: ArrayView1<f64>, action: ArrayView1<f64>, small_control: impl Fn(f64) -> f64) -> f64 {
        use Sigmoid::Gaussian;
        let cart = obs[self.position];
        let cosines = (0..self.poles).map(|i| obs[self.position + 1 + 2 * i]);
        if self.params.task == DmcTask::CartpoleSparse {
            // cartpole.py: _CART_RANGE = (-.25, .25), _ANGLE_COSINE_RANGE = (.995, 1).
            let cart_ok = tolerance(cart, (-0.25, 0.25), 0.0, Gaussian, DEFAULT_MARGIN_VALUE);
            return cart_ok * cosines.map(|c| tolerance(c, (0.995, 1.0), 0.0, Gaussian, DEFAULT_MARGIN_VALUE)).product::<f64>();
        }
        let upright = cosines.map(|c| (c + 1.0) / 2.0).sum::<f64>() / self.poles as f64;
        let centered = (1.0 + tolerance(cart, (0.0, 0.0), 2.0, Gaussian, DEFAULT_MARGIN_VALUE)) / 2.0;
        let control = (4.0 + small_control(action[0])) / 5.0;
        let slowest = (0..self.poles)
            .map(|i| tolerance(obs[self.velocity + 1 + i], (0.0, 0.0), 5.0, Gaussian, DEFAULT_MARGIN_VALUE))
            .fold(f64::INFINITY, f64::min);
        upright * control * ((1.0 + slowest) / 2.0) * centered
    }
}

/// Walker's coordinates: every hinge is its body's last joint and takes the body's observed angle.
fn walker_coordinates(model: &PlanarModel, orientations: usize) -> CoreResult<Vec<Coordinate>> {
    model
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| match j.kind {
            JointKind::Hinge { .. } => {
                let last = model.joints.iter().enumerate().filter(|(_, k)| k.body == j.body).map(|(k, _)| k).max();
                if last != Some(i) {
                    return Err(CoreError::invalid("jnt_bodyid", format!("hinge {i} is not its body's last joint: walker's body angles cannot give its coordinate")));
                }
                let cos = orientations + 2 * (j.body - 1);
                Ok(Coordinate::BodyAngle { cos, sin: cos + 1 })
            }
            JointKind::Slide { .. } => root_slide(model, i),
        })
        .collect()
}

/// Cheetah's and hopper's coordinates: `position` is `qpos[1:]`, the root x slide is not observed.
fn qpos_coordinates(model: &PlanarModel, position: usize, len: usize) -> CoreResult<Vec<Coordinate>> {
    let nq = model.joints.iter().map(|j| j.qposadr + 1).max().unwrap_or(0);
    if len + 1 != nq {
        return Err(CoreError::invalid("fields", format!("`position` has {len} values but the model has {nq} coordinates: the observation is qpos[1:]")));
    }
    model
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| if j.qposadr == 0 { root_slide(model, i) } else { Ok(Coordinate::Qpos(position + j.qposadr - 1)) })
        .collect()
}

/// An unobserved coordinate must be a slide of a body on the world: it then moves every body alike.
fn root_slide(model: &PlanarModel, i: usize) -> CoreResult<Coordinate> {
    let j = &model.joints[i];
    if matches!(j.kind, JointKind::Slide { .. }) && model.bodies[j.body].parent == 0 {
        Ok(Coordinate::Unobserved)
    } else {
        Err(CoreError::invalid("jnt_type", format!("joint {i} is not observed and is not a root slide: the reward would depend on it")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn fields(list: &[(&str, usize)]) -> Vec<ObsField> {
        let mut start = 0;
        list.iter()
            .map(|(n, l)| {
                let f = (n.to_string(), start, *l);
                start += l;
                f
            })
            .collect()
    }

    fn cartpole(task: &str, poles: usize) -> DmcReward {
        let task = task.parse().unwrap_or_else(|e| unreachable!("{e}"));
        let fields = fields(&[("position", 1 + 2 * poles), ("velocity", 1 + poles)]);
        DmcReward::new(DmcParams { task, fields, action_dim: 1, model: None }).unwrap_or_else(|e| unreachable!("{e}"))
    }

    fn one(o: &DmcReward, obs: Vec<f64>, act: Vec<f64>) -> f64 {
        let obs = Array2::from_shape_vec((1, obs.len()), obs).unwrap_or_else(|e| unreachable!("{e}"));
        let act = Array2::from_shape_vec((1, act.len()), act).unwrap_or_else(|e| unreachable!("{e}"));
        o.rewards(obs.view(), act.view()).unwrap_or_else(|e| unreachable!("{e}"))[0]
    }

    /// A two-link planar arm on a root x–z slide pair, as walker/cheetah/hopper are built:
    /// torso (mass 2, COM at its origin) on slides x and z and a hinge about +y; a link (mass 1,
    /// COM 0.5 below its origin) on a hinge about -y at the torso's origin.
    fn arm(task: &str) -> DmcReward {
        let model = PlanarModel {
            bodies: vec![
                PlanarBody { parent: 0, pos: [0.0, 0.0], ipos: [0.0, 0.0], mass: 0.0 },
                PlanarBody { parent: 0, pos: [0.0, 1.0], ipos: [0.0, 0.0], mass: 2.0 },
                PlanarBody { parent: 1, pos: [0.0, 0.0], ipos: [0.0, -0.5], mass: 1.0 },
            ],
            joints: vec![
                PlanarJoint { body: 1, kind: JointKind::Slide { axis: [1.0, 0.0] }, anchor: [0.0, 0.0], qpos0: 0.0, qposadr: 0, dofadr: 0 },
                PlanarJoint { body: 1, kind: JointKind::Slide { axis: [0.0, 1.0] }, anchor: [0.0, 0.0], qpos0: 0.0, qposadr: 1, dofadr: 1 },
                PlanarJoint { body: 1, kind: JointKind::Hinge { sign: 1.0 }, anchor: [0.0, 0.0], qpos0: 0.0, qposadr: 2, dofadr: 2 },
                PlanarJoint { body: 2, kind: JointKind::Hinge { sign: -1.0 }, anchor: [0.0, 0.0], qpos0: 0.0, qposadr: 3, dofadr: 3 },
            ],
            torso: 1,
            foot: Some(2),
        };
        let task: DmcTask = task.parse().unwrap_or_else(|e| unreachable!("{e}"));
        let fields = if task.domain() == "walker" {
            fields(&[("height", 1), ("orientations", 4), ("velocity", 4)])
        } else {
            fields(&[("position", 3), ("velocity", 4)])
        };
        DmcReward::new(DmcParams { task, fields, action_dim: 2, model: Some(model) }).unwrap_or_else(|e| unreachable!("{e}"))
    }

    #[test]
    fn tolerance_matches_dm_control_by_hand() {
        assert_eq!(tolerance(1.5, (1.2, f64::INFINITY), 0.6, Sigmoid::Gaussian, 0.1), 1.0);
        // At one margin below the bound a gaussian gives value_at_margin.
        assert!((tolerance(0.6, (1.2, f64::INFINITY), 0.6, Sigmoid::Gaussian, 0.1) - 0.1).abs() < 1e-15);
        assert!((tolerance(0.5, (1.0, f64::INFINITY), 0.5, Sigmoid::Linear, 0.5) - 0.5).abs() < 1e-15);
        assert!((tolerance(5.0, (10.0, f64::INFINITY), 10.0, Sigmoid::Linear, 0.0) - 0.5).abs() < 1e-15);
        assert_eq!(tolerance(-3.0, (10.0, f64::INFINITY), 10.0, Sigmoid::Linear, 0.0), 0.0);
        assert!((tolerance(0.5, (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0) - 0.75).abs() < 1e-15);
        assert_eq!(tolerance(-1.0, (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0), 0.0);
        assert_eq!(tolerance(2.0, (0.6, 2.0), 0.0, Sigmoid::Gaussian, 0.1), 1.0);
        assert_eq!(tolerance(2.0 + 1e-12, (0.6, 2.0), 0.0, Sigmoid::Gaussian, 0.1), 0.0);
    }

    #[test]
    fn cartpole_smooth_by_hand() {
        let o = cartpole("cartpole-swingup", 1);
        assert_eq!(o.obs_dim(), 5);
        // Upright, centred, still, no control: every factor 1.
        assert!((one(&o, vec![0.0, 1.0, 0.0, 0.0, 0.0], vec![0.0]) - 1.0).abs() < 1e-15);
        // Hanging (cos = -1): upright 0.
        assert_eq!(one(&o, vec![0.0, -1.0, 0.0, 0.0, 0.0], vec![0.0]), 0.0);
        // cos 0 -> 0.5; control 0.5 -> (4 + 0.75) / 5 = 0.95; pole speed 5 -> (1 + 0.1) / 2 = 0.55;
        // cart at 2 -> (1 + 0.1) / 2 = 0.55.
        let r = one(&o, vec![2.0, 0.0, 1.0, 3.0, 5.0], vec![0.5]);
        let want = 0.5 * 0.95 * 0.55 * 0.55;
        assert!((r - want).abs() < 1e-12, "{r} vs {want}");
    }

    #[test]
    fn cartpole_sparse_and_poles() {
        let o = cartpole("cartpole-balance_sparse", 1);
        assert_eq!(one(&o, vec![0.25, 0.995, 0.1, 9.0, 9.0], vec![1.0]), 1.0);
        assert_eq!(one(&o, vec![0.26, 0.999, 0.0, 0.0, 0.0], vec![0.0]), 0.0);
        assert_eq!(one(&o, vec![0.0, 0.99, 0.14, 0.0, 0.0], vec![0.0]), 0.0);
        let two = cartpole("cartpole-two_poles", 2);
        assert_eq!(two.obs_dim(), 8);
        // Mean upright of cos 1 and cos 0 = 0.75; the slower pole's term is the minimum (pole 2 at 5).
        let r = one(&two, vec![0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 5.0], vec![0.0]);
        assert!((r - 0.75 * 0.55).abs() < 1e-12, "{r}");
    }

    #[test]
    fn planar_kinematics_by_hand() {
        // Hopper-style observation: position = [z, torso angle, link angle], velocity = [vx, vz, w1, w2].
        let o = arm("hopper-hop");
        let obs = Array2::from_shape_vec((1, 7), vec![0.3, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0]).unwrap_or_else(|e| unreachable!("{e}"));
        let q = o.quantities(obs.view()).unwrap_or_else(|e| unreachable!("{e}"))[0];
        // Only the root slides: everything moves at 1.5; the link's COM is 0.5 below the torso's.
        assert!((q.speed - 1.5).abs() < 1e-15 && (q.height - 0.5).abs() < 1e-15, "{q:?}");
        // The torso turning at w about +y moves the link COM (0.5 below) at x-velocity w·r_z = -0.5w:
        // (2·0 + 1·(-0.5·2)) / 3 = -1/3.
        let obs = Array2::from_shape_vec((1, 7), vec![0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0]).unwrap_or_else(|e| unreachable!("{e}"));
        let q = o.quantities(obs.view()).unwrap_or_else(|e| unreachable!("{e}"))[0];
        assert!((q.speed + 1.0 / 3.0).abs() < 1e-15, "{q:?}");
        // The -y link hinge turning at 2: ω = -2 about y, r_z = -0.5 -> +1 for the link: 1/3.
        let obs = Array2::from_shape_vec((1, 7), vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]).unwrap_or_else(|e| unreachable!("{e}"));
        let q = o.quantities(obs.view()).unwrap_or_else(|e| unreachable!("{e}"))[0];
        assert!((q.speed - 1.0 / 3.0).abs() < 1e-15, "{q:?}");
        // Link swung a quarter turn (q = -π/2 about -y = +π/2 about y): its COM is level with the
        // torso at x = -0.5 (R_y(π/2)·(0, -0.5) = (-0.5, 0)), so the height is 0 and hopper is not standing.
        let obs = Array2::from_shape_vec((1, 7), vec![0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]).unwrap_or_else(|e| unreachable!("{e}"));
        let q = o.quantities(obs.view()).unwrap_or_else(|e| unreachable!("{e}"))[0];
        assert!(q.height.abs() < 1e-15, "{q:?}");
        assert_eq!(one(&o, obs.row(0).to_vec(), vec![0.0, 0.0]), 0.0);
    }

    #[test]
    fn walker_reads_body_angles() {
        let o = arm("walker-walk");
        assert_eq!(o.obs_dim(), 9);
        // height 1.3, torso upright (xx 1, xz 0), link straight (xx 1, xz 0), moving at 1.5.
        let obs = vec![1.3, 1.0, 0.0, 1.0, 0.0, 1.5, 0.0, 0.0, 0.0];
        // standing 1, upright 1, moving 1: 1.
        assert!((one(&o, obs.clone(), vec![0.0, 0.0]) - 1.0).abs() < 1e-15);
        // Half the target speed (0.5 = one margin below 1): move 0.5 -> (5·0.5 + 1) / 6.
        let mut slow = obs.clone();
        slow[5] = 0.5;
        assert!((one(&o, slow, vec![0.0, 0.0]) - 3.5 / 6.0).abs() < 1e-12);
        // Tilted torso (xx = 0): upright 0.5 -> stand (3 + 0.5) / 4.
        let mut tilted = obs;
        tilted[1] = 0.0;
        tilted[2] = 1.0;
        let stand = o.params().clone();
        let stand = DmcReward::new(DmcParams { task: DmcTask::WalkerStand, ..stand }).unwrap_or_else(|e| unreachable!("{e}"));
        assert!((one(&stand, tilted, vec![0.0, 0.0]) - 3.5 / 4.0).abs() < 1e-15);
    }

    #[test]
    fn cheetah_speed_term() {
        let o = arm("cheetah-run");
        let mut obs = vec![0.0; 7];
        obs[3] = 5.0;
        assert!((one(&o, obs.clone(), vec![0.0, 0.0]) - 0.5).abs() < 1e-15);
        obs[3] = 12.0;
        assert_eq!(one(&o, obs, vec![0.0, 0.0]), 1.0);
    }

    #[test]
    fn bad_inputs_are_refused() {
        let o = cartpole("cartpole-swingup", 1);
        let obs = Array2::<f64>::zeros((2, 5));
        assert!(matches!(o.rewards(Array2::<f64>::zeros((2, 4)).view(), Array2::<f64>::zeros((2, 1)).view()), Err(CoreError::Shape { arg: "obs", .. })));
        assert!(matches!(o.rewards(obs.view(), Array2::<f64>::zeros((1, 1)).view()), Err(CoreError::Shape { arg: "actions", .. })));
        let mut nan = obs.clone();
        nan[[1, 2]] = f64::NAN;
        assert!(matches!(o.rewards(nan.view(), Array2::<f64>::zeros((2, 1)).view()), Err(CoreError::InvalidValue { arg: "obs", .. })));
        assert!(matches!("walker-fly".parse::<DmcTask>(), Err(CoreError::UnknownChoice { arg: "task", .. })));
        let bad = DmcParams { task: DmcTask::CartpoleSmooth, fields: fields(&[("position", 4), ("velocity", 2)]), action_dim: 1, model: None };
        assert!(matches!(DmcReward::new(bad), Err(CoreError::InvalidValue { arg: "fields", .. })));
        let gap = DmcParams { task: DmcTask::CartpoleSmooth, fields: vec![("position".into(), 0, 3), ("velocity".into(), 4, 2)], action_dim: 1, model: None };
        assert!(matches!(DmcReward::new(gap), Err(CoreError::InvalidValue { arg: "fields", .. })));
        let no_model = DmcParams { task: DmcTask::CheetahRun, fields: fields(&[("position", 8), ("velocity", 9)]), action_dim: 6, model: None };
        assert!(matches!(DmcReward::new(no_model), Err(CoreError::InvalidValue { arg: "model", .. })));
        let mut p = arm("hopper-hop").params().clone();
        if let Some(m) = p.model.as_mut() {
            m.joints[3].kind = JointKind::Hinge { sign: 0.5 };
        }
        assert!(matches!(DmcReward::new(p), Err(CoreError::InvalidValue { arg: "jnt_axis", .. })));
        assert!(matches!(PlanarJoint::from_mujoco(0, 1, MJ_HINGE, [1.0, 0.0, 0.0], [0.0; 3], 0.0, 0, 0), Err(CoreError::InvalidValue { arg: "jnt_axis", .. })));
        assert!(matches!(PlanarJoint::from_mujoco(0, 1, 0, [0.0, 1.0, 0.0], [0.0; 3], 0.0, 0, 0), Err(CoreError::InvalidValue { arg: "jnt_type", .. })));
        let j = PlanarJoint::from_mujoco(0, 1, MJ_HINGE, [0.0, -1.0, 0.0], [0.1, 0.2, 0.3], 0.0, 0, 0);
        assert_eq!(j.map(|j| (j.kind, j.anchor)), Ok((JointKind::Hinge { sign: -1.0 }, [0.1, 0.3])));
        assert!(matches!(PlanarBody::from_mujoco(1, 0, [0.0; 3], [0.0, 1.0, 0.0, 0.0], [0.0; 3], 1.0), Err(CoreError::InvalidValue { arg: "body_quat", .. })));
    }
}
