//! Property tests of every entry point of the core (issue 10): shapes, NaN/inf, extreme sizes and
//! radii. Each property: no panic, `Ok` or a typed `Err` (never `Internal`), and every sample
//! inside its ball and the bounds.
//!
//! The case count comes from the `PROPTEST_CASES` env var (proptest reads it; 256 by default,
//! a few seconds in all). The long run:
//! `PROPTEST_CASES=100000 cargo test -p rad-core --release --test proptest_core`.

use ndarray::{Array2, ArrayView2};
use proptest::prelude::*;
use rad_core::attack::{self, AttackStepper};
use rad_core::oracles::highway::{
    EgoModel, FeatureLayout, HighwayReward, HighwayRewardParams, MetaAction, RewardForm, RewardWeights, StraightLanes,
};
use rad_core::oracles::mujoco::{Body, LocomotionParams, LocomotionReward};
use rad_core::oracles::RewardModel;
use rad_core::{cht, critical, regret, schedule, Ball, CoreError, CoreResult, Mode, NeighbourhoodSampler, Norm, ObsScalar};

/// A typed error of the core, never an internal one: the input was bad, the core said so.
fn typed<T>(r: &CoreResult<T>) -> bool {
    !matches!(r, Err(CoreError::Internal { .. }))
}

/// Floats as users pass them: ordinary values, zero, tiny and huge magnitudes, inf and NaN.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -2.0..2.0f64,
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(f64::MIN_POSITIVE), Just(f64::MAX), Just(5e-324)],
        1 => any::<f64>(),
    ]
}

/// Radii: ordinary, zero, huge, and invalid (negative, NaN, inf).
fn any_eps() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => 0.0..0.5f64,
        1 => Just(0.0),
        1 => prop_oneof![Just(1e300), Just(f64::MAX), Just(3.0), Just(1e-300)],
        1 => prop_oneof![Just(-0.1), Just(f64::NAN), Just(f64::INFINITY)],
    ]
}

fn norm() -> impl Strategy<Value = Norm> {
    prop_oneof![Just(Norm::Linf), Just(Norm::L2)]
}

fn mode() -> impl Strategy<Value = Mode> {
    prop_oneof![Just(Mode::Uniform), Just(Mode::Sign)]
}

/// Sizes: small ones, and ones whose products overflow or pass the size limit.
fn any_size() -> impl Strategy<Value = usize> {
    prop_oneof![8 => 0usize..6, 1 => Just(1usize << 31), 1 => Just(usize::MAX), 1 => Just(1usize << 62)]
}

/// The bounds of a space: `(low, high)` per feature, sometimes unbounded, sometimes invalid.
fn bounds(d: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    prop_oneof![
        4 => Just((vec![-1.0; d], vec![1.0; d])),
        2 => Just((vec![f64::NEG_INFINITY; d], vec![f64::INFINITY; d])),
        2 => Just((vec![0.0; d], vec![255.0; d])),
        2 => proptest::collection::vec((any_f64(), any_f64()), d).prop_map(|v| v.into_iter().unzip()),
    ]
}

/// Every sample of `out` `[N, K, D]` lies in the ball around its observation and in the bounds.
fn assert_inside<T: ObsScalar>(ball: &Ball, obs: ArrayView2<T>, out: &ndarray::Array3<T>, low: &[f64], high: &[f64]) {
    for (i, row) in obs.outer_iter().enumerate() {
        let c: Vec<f64> = row.iter().map(|v| v.to_f64()).collect();
        for s in out.index_axis(ndarray::Axis(0), i).outer_iter() {
            let p: Vec<f64> = s.iter().map(|v| v.to_f64()).collect();
            assert!(ball.contains(&c, &p, T::UNIT, 1e-9), "outside the ball: {c:?} -> {p:?}");
            for ((v, lo), hi) in p.iter().zip(low).zip(high) {
                assert!(v >= lo && v <= hi, "outside the bounds: {v} not in [{lo}, {hi}]");
            }
        }
    }
}

fn sample_case<T: ObsScalar>(ball: Ball, k: usize, mode: Mode, centre: bool, low: &[f64], high: &[f64], obs: Array2<T>) {
    let built = NeighbourhoodSampler::new(ball.clone(), k, mode, centre, low.to_vec(), high.to_vec(), 3);
    assert!(typed(&built));
    let Ok(mut s) = built else { return };
    // A batch within the size limit but of gigabytes is valid, and too big to sample here
    // (`huge_batches_are_refused_before_allocating` covers the sizes).
    if s.sample_len::<T>(obs.nrows()).is_ok_and(|len| len > 1 << 16) {
        return;
    }
    let r = s.sample(obs.view());
    assert!(typed(&r), "{:?}", r.as_ref().err());
    if let Ok(out) = r {
        assert_eq!(out.dim(), (obs.nrows(), k, low.len()));
        assert_inside(&ball, obs.view(), &out, low, high);
    }
    // Any layout gives the same answer as its standard copy: a reversed view of a reversed copy.
    let flipped = obs.slice(ndarray::s![..;-1, ..]).to_owned();
    let a = s.clone().sample(obs.view());
    let b = s.clone().sample(flipped.slice(ndarray::s![..;-1, ..]));
    assert_eq!(a.is_ok(), b.is_ok());
    if let (Ok(a), Ok(b)) = (a, b) {
        assert!(a.iter().zip(b.iter()).all(|(x, y)| x.to_f64().to_bits() == y.to_f64().to_bits()));
    }
}

proptest! {
    // Cases from PROPTEST_CASES (ProptestConfig::default reads it); no regression files, which
    // proptest cannot place for an integration test.
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn ball_projection_lands_inside(norm in norm(), eps in proptest::collection::vec(any_eps(), 1..4), d in 1usize..5,
                                    centre in proptest::collection::vec(-1.0..1.0f64, 4), point in proptest::collection::vec(any_f64(), 4),
                                    unit in prop_oneof![Just(1.0), Just(255.0)]) {
        let ball = Ball::new(norm, eps);
        prop_assert!(typed(&ball));
        let Ok(ball) = ball else { return Ok(()) };
        if ball.check_dim(d).is_err() { return Ok(()) }
        let (c, mut p) = (centre[..d].to_vec(), point[..d].to_vec());
        if p.iter().any(|v| v.is_nan()) { return Ok(()) } // the attack stepper refuses NaN points first
        ball.project(&c, &mut p, &vec![-1.0; d], &vec![1.0; d], unit);
        prop_assert!(p.iter().all(|v| (-1.0..=1.0).contains(v)), "{p:?}");
        prop_assert!(ball.contains(&c, &p, unit, 1e-9), "{c:?} -> {p:?}");
    }

    #[test]
    fn neighbourhood_samples_stay_in_the_ball_and_bounds(
        norm in norm(), mode in mode(), centre in any::<bool>(), eps in proptest::collection::vec(any_eps(), 1..3),
        k in prop_oneof![8 => 1usize..6, 1 => Just(0usize), 1 => any_size()], d in 1usize..4, n in 0usize..4,
        b in bounds(3), values in proptest::collection::vec(any_f64(), 12), dtype in 0u8..3,
    ) {
        let (low, high) = (b.0[..d].to_vec(), b.1[..d].to_vec());
        let Ok(ball) = Ball::new(norm, eps) else { return Ok(()) };
        match dtype {
            0 => sample_case(ball, k, mode, centre, &low, &high, Array2::from_shape_fn((n, d), |(i, j)| values[i * d + j])),
            1 => sample_case(ball, k, mode, centre, &low, &high, Array2::from_shape_fn((n, d), |(i, j)| values[i * d + j] as f32)),
            _ => {
                let px = Array2::from_shape_fn((n, d), |(i, j)| (values[i * d + j].abs() * 100.0).min(255.0) as u8);
                sample_case(Ball::new(norm, ball.eps().iter().map(|e| e.min(1.0)).collect()).unwrap_or(ball), k, mode, centre, &low, &high, px)
            }
        }
    }

    #[test]
    fn huge_batches_are_refused_before_allocating(k in any_size(), n in any_size(), d in 1usize..4) {
        let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
        let built = NeighbourhoodSampler::new(ball, k, Mode::Uniform, false, vec![-1.0; d], vec![1.0; d], 0);
        prop_assert!(typed(&built));
        if let Ok(s) = built {
            let len = s.sample_len::<f32>(n);
            prop_assert!(typed(&len));
            if let Ok(len) = len {
                prop_assert!(len <= rad_core::MAX_ELEMENTS && len == n * k * d);
            }
        }
    }

    #[test]
    fn regret_is_never_negative(rows in proptest::collection::vec((any_f64(), proptest::collection::vec(any_f64(), 0..4)), 0..5)) {
        let k = rows.first().map_or(1, |r| r.1.len());
        let rows: Vec<_> = rows.into_iter().filter(|r| r.1.len() == k).collect();
        let reward = ndarray::Array1::from_iter(rows.iter().map(|r| r.0));
        let nb = Array2::from_shape_fn((rows.len(), k), |(i, j)| rows[i].1[j]);
        let r = regret::ccer_regret(reward.view(), nb.view());
        prop_assert!(typed(&r));
        if let Ok((regret, min)) = r {
            for i in 0..rows.len() {
                prop_assert!(regret[i] >= 0.0, "regret {} from {:?}", regret[i], rows[i]);
                prop_assert!(min[i] <= reward[i]);
            }
        }
    }

    #[test]
    fn fused_step_is_typed_and_never_negative(values in proptest::collection::vec(any_f64(), 22), act in proptest::collection::vec(any_f64(), 6),
                                              k in 1usize..5, n in 0usize..3, env in proptest::option::of(any_f64())) {
        let model = LocomotionReward::new(LocomotionParams::v5_default(Body::Hopper)).unwrap_or_else(|e| unreachable!("{e}"));
        let ball = Ball::new(Norm::Linf, vec![0.05]).unwrap_or_else(|e| unreachable!("{e}"));
        let mut s = NeighbourhoodSampler::new(ball, k, Mode::Uniform, false, vec![-10.0; 11], vec![10.0; 11], 1).unwrap_or_else(|e| unreachable!("{e}"));
        let obs = Array2::from_shape_fn((n, 11), |(i, j)| values[i * 11 + j]);
        let actions = Array2::from_shape_fn((n, 3), |(i, j)| act[i * 3 + j]);
        let env_reward = env.map(|r| ndarray::Array1::from_elem(n, r));
        let r = regret::ccer_step(&mut s, &model, obs.view(), actions.view(), env_reward.as_ref().map(|r| r.view()));
        prop_assert!(typed(&r));
        if let Ok(step) = r {
            prop_assert!(step.regret.iter().all(|r| *r >= 0.0), "{:?}", step.regret);
        }
        prop_assert!(typed(&model.rewards_batch(obs.view(), actions.view())));
    }

    #[test]
    fn attack_steps_stay_in_the_ball_and_bounds(norm in norm(), eps in proptest::collection::vec(any_eps(), 1..3), d in 1usize..4, n in 0usize..3,
                                                b in bounds(3), values in proptest::collection::vec(any_f64(), 27),
                                                alpha in proptest::collection::vec(any_eps(), 1..3), noise in any_eps(),
                                                unit in prop_oneof![Just(1.0), Just(255.0), Just(0.0), Just(f64::NAN)]) {
        let (low, high) = (b.0[..d].to_vec(), b.1[..d].to_vec());
        let Ok(ball) = Ball::new(norm, eps) else { return Ok(()) };
        let built = AttackStepper::new(ball.clone(), low.clone(), high.clone(), unit, 2);
        prop_assert!(typed(&built));
        let Ok(mut s) = built else { return Ok(()) };
        let arr = |o: usize| Array2::from_shape_fn((n, d), |(i, j)| values[o + i * d + j]);
        let (c, p, g) = (arr(0), arr(9), arr(18));
        for r in [s.project(c.view(), p.view()), s.step(c.view(), p.view(), g.view(), &alpha, noise)] {
            prop_assert!(typed(&r));
            if let Ok(out) = r {
                for (ci, pi) in c.outer_iter().zip(out.outer_iter()) {
                    let (ci, pi) = (ci.to_vec(), pi.to_vec());
                    prop_assert!(ball.contains(&ci, &pi, unit, 1e-9), "{ci:?} -> {pi:?}");
                    prop_assert!(pi.iter().zip(&low).zip(&high).all(|((v, l), h)| v >= l && v <= h), "{pi:?}");
                }
            }
        }
        let rounded = attack::round_toward(c.mapv(|v| v as f32).view(), p.view(), &low, &high);
        prop_assert!(typed(&rounded));
        let rounded8 = attack::round_toward(c.mapv(|v| (v.abs() * 100.0).min(255.0) as u8).view(), p.view(), &low, &high);
        prop_assert!(typed(&rounded8));
    }

    #[test]
    fn schedules_answer_or_refuse(steps in proptest::collection::vec(any::<u64>(), 0..6), episodes in proptest::collection::vec(any::<u64>(), 0..6),
                                  t_adv in prop_oneof![Just(0u64), Just(1u64), Just(u64::MAX), 1u64..10], offset in any::<u64>(),
                                  p in any_f64(), fraction in any_f64(), window in any_size(), scores in proptest::collection::vec(any_f64(), 0..20)) {
        prop_assert!(typed(&schedule::every_mask(&steps, &episodes, t_adv, offset)));
        let b = schedule::bernoulli_mask(&steps, &episodes, p, 7);
        prop_assert!(typed(&b));
        if p == 0.0 { if let Ok(m) = &b { prop_assert!(m.iter().all(|a| !a)); } }
        let sel = schedule::TopFraction::new(fraction, window, 1);
        prop_assert!(typed(&sel));
        if let Ok(mut sel) = sel {
            let admitted = sel.admit_all(&scores);
            prop_assert!(typed(&admitted));
            prop_assert!(sel.seen() <= window);
        }
    }

    #[test]
    fn critical_sequences_answer_or_refuse(n_actions in any_size(), n in any_size(), max_sequences in any_size(),
                                           low in proptest::collection::vec(any_f64(), 0..3), width in 0.0..2.0f64,
                                           damages in proptest::collection::vec(any_f64(), 0..6), delta in any_f64()) {
        // Requests that pass the size limit but would take gigabytes are valid, and too big to
        // run here: the refusals around them are what this tests.
        let rows = critical::sequence_count(n_actions, n).map_or(max_sequences, |t| t.min(max_sequences as u64) as usize);
        let fits = |cells: Option<usize>| cells.is_some_and(|c| c <= 1 << 20);
        let huge_but_valid = |cells: Option<usize>, rows: usize| !fits(cells) && cells.is_some_and(|c| c <= rad_core::MAX_ELEMENTS) && rows <= critical::MAX_SEQUENCES;
        if huge_but_valid(rows.checked_mul(n), rows) || huge_but_valid(max_sequences.checked_mul(n).and_then(|c| c.checked_mul(low.len().max(1))), max_sequences) {
            return Ok(());
        }
        let s = critical::discrete_sequences(n_actions, n, max_sequences, 1, 2);
        prop_assert!(typed(&s));
        if let Ok(s) = s {
            prop_assert!(s.nrows() <= max_sequences && s.ncols() == n);
            prop_assert!(s.iter().all(|&a| a >= 0 && (a as u64) < n_actions as u64));
            let distinct: std::collections::HashSet<Vec<i64>> = s.outer_iter().map(|r| r.to_vec()).collect();
            prop_assert_eq!(distinct.len(), s.nrows());
        }
        let high: Vec<f64> = low.iter().map(|l| l + width).collect();
        let b = critical::box_sequences(&low, &high, n, max_sequences, 1, 2);
        prop_assert!(typed(&b));
        if let Ok(b) = b {
            for a in b.outer_iter().flat_map(|x| x.outer_iter().map(|r| r.to_vec()).collect::<Vec<_>>()) {
                prop_assert!(a.iter().zip(&low).zip(&high).all(|((v, l), h)| v >= l && v <= h));
            }
        }
        let c = critical::critical_choice(&damages, delta);
        prop_assert!(typed(&c));
        if let Ok(Some(i)) = c { prop_assert!(damages[i] > delta); }
    }

    #[test]
    fn level_weights_answer_or_refuse(k in prop_oneof![any::<i64>(), -3i64..1200]) {
        let w = cht::poisson_level_weights(k);
        prop_assert!(typed(&w));
        if let Ok(w) = w {
            prop_assert_eq!(w.len() as i64, k);
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9 && w.iter().all(|x| x.is_finite() && *x >= 0.0));
        }
    }

    #[test]
    fn locomotion_oracle_answers_or_refuses(body in prop_oneof![Just(Body::Hopper), Just(Body::Walker2d), Just(Body::HalfCheetah), Just(Body::Ant)],
                                            nq in any_size(), nv in any_size(), cf in any_size(), skipped in 0usize..3, action_dim in any_size(),
                                            weight in any_f64(), rows in 0usize..3, values in proptest::collection::vec(any_f64(), 8)) {
        let mut p = LocomotionParams::v5_default(body);
        let defaults = LocomotionReward::new(p.clone()).unwrap_or_else(|e| unreachable!("{e}"));
        p.layout.nq = nq.max(1);
        p.layout.nv = nv;
        p.layout.contact_forces = cf;
        p.layout.skipped_qpos = skipped;
        p.action_dim = action_dim;
        p.ctrl_cost_weight = weight;
        prop_assert!(typed(&LocomotionReward::new(p)));
        let (d, a) = (defaults.obs_dim(), defaults.action_dim());
        let obs = Array2::from_shape_fn((rows, d), |(i, j)| values[(i * d + j) % 8]);
        let act = Array2::from_shape_fn((rows, a), |(i, j)| values[(i + j) % 8]);
        prop_assert!(typed(&defaults.rewards(obs.view(), act.view())));
        prop_assert!(typed(&defaults.terms(obs.view(), act.view())));
        let wrong = Array2::<f64>::zeros((rows, d + 1));
        prop_assert!(defaults.rewards(wrong.view(), act.view()).is_err());
    }

    #[test]
    fn highway_oracle_answers_or_refuses(vehicles in any_size(), frames in any_size(), dt in any_f64(), actions in proptest::collection::vec(any_f64(), 0..4),
                                         values in proptest::collection::vec(any_f64(), 10)) {
        let names: Vec<String> = ["presence", "x", "y", "vx", "vy"].iter().map(|s| s.to_string()).collect();
        let ranges = vec![("x".to_string(), -100.0, 100.0), ("y".to_string(), -100.0, 100.0), ("vx".to_string(), -20.0, 20.0), ("vy".to_string(), -20.0, 20.0)];
        let layout = FeatureLayout::from_names(&names, &ranges, vehicles, false);
        prop_assert!(typed(&layout));
        let Ok(layout) = layout else { return Ok(()) };
        let act = |l: i8, s: i8, c: bool| MetaAction { lane_shift: l, speed_shift: s, lane_change: c };
        let params = HighwayRewardParams {
            form: RewardForm::Highway,
            layout,
            weights: RewardWeights { collision: -1.0, right_lane: 0.1, high_speed: 0.4, lane_change: 0.0, merging_speed: 0.0, arrived: 0.0, speed_range: (20.0, 30.0), normalize: true },
            ego: EgoModel { target_speeds: vec![20.0, 25.0, 30.0], frames, dt, tau_speed: 0.6, tau_lateral: 0.6, collision_frames: frames.min(5) },
            lanes: Some(StraightLanes { count: 3, width: 4.0 }),
            actions: vec![act(-1, 0, true), act(0, 0, false), act(1, 0, true), act(0, 1, false), act(0, -1, false)],
            exits: vec![],
            ramp: None,
            vehicle_size: (5.0, 2.0),
        };
        let oracle = HighwayReward::new(params);
        prop_assert!(typed(&oracle));
        let Ok(oracle) = oracle else { return Ok(()) };
        let d = vehicles * 5;
        if d > 64 { return Ok(()) }
        let m = actions.len();
        let obs = Array2::from_shape_fn((m, d), |(i, j)| values[(i * d + j) % 10].clamp(-1.0, 1.0));
        let r = oracle.rewards(obs.view(), ndarray::Array1::from(actions.clone()).view());
        prop_assert!(typed(&r));
        if let Ok(r) = r { prop_assert!(r.iter().all(|x| x.is_finite())); }
    }
}
