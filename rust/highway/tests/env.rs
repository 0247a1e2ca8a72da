//! The env loop of the twin: seeded resets, clones, state round trips and config errors.

use rad_highway::value::{dict, Value};
use rad_highway::{Env, HighwayError};

fn play(env: &mut Env, actions: &[i64]) -> Vec<(Vec<f32>, f64, bool, bool)> {
    let mut obs = vec![0.0; env.obs_len()];
    let mut out = Vec::new();
    for &a in actions {
        let s = env.step(a, &mut obs).unwrap_or_else(|e| unreachable!("{e}"));
        out.push((obs.clone(), s.reward, s.terminated, s.truncated));
        if s.terminated || s.truncated {
            break;
        }
    }
    out
}

fn new_env(id: &str) -> Env {
    Env::new(id, None).unwrap_or_else(|e| unreachable!("{e}"))
}

#[test]
fn seeded_reset_repeats_and_clones_continue_identically() {
    for id in ["highway-fast-v0", "highway-v0"] {
        let mut env = new_env(id);
        let mut o1 = vec![0.0; env.obs_len()];
        let mut o2 = o1.clone();
        env.reset(Some(&[3]), &mut o1);
        env.reset(Some(&[3]), &mut o2);
        assert_eq!(o1, o2);
        assert_eq!(env.obs_shape(), (5, 5));
        assert_eq!(o1[0], 1.0, "ego presence");
        let acts = [3, 3, 0, 1, 2, 4, 3, 1, 1, 0];
        play(&mut env, &acts[..2]);
        let mut copy = env.clone();
        assert_eq!(play(&mut env, &acts), play(&mut copy, &acts));
    }
}

#[test]
fn state_round_trip() {
    let mut a = new_env("highway-fast-v0");
    let mut obs = vec![0.0; a.obs_len()];
    a.reset(Some(&[9]), &mut obs);
    play(&mut a, &[3, 1, 2]);
    let st = rad_highway::state::export(&a);
    let mut b = new_env("highway-fast-v0");
    b.reset(Some(&[1]), &mut obs);
    rad_highway::state::import(&mut b, &st).unwrap_or_else(|e| unreachable!("{e}"));
    assert_eq!(rad_highway::state::export(&b), st);
    let acts = [3, 3, 0, 4, 1, 2, 3, 3];
    assert_eq!(play(&mut a, &acts), play(&mut b, &acts));
}

#[test]
fn the_episode_truncates_at_duration() {
    let cfg = dict([("duration", Value::Int(3))]);
    let mut env = Env::new("highway-fast-v0", Some(&cfg)).unwrap_or_else(|e| unreachable!("{e}"));
    let mut obs = vec![0.0; env.obs_len()];
    env.reset(Some(&[0]), &mut obs);
    let out = play(&mut env, &[1; 10]);
    let last = out.last().cloned().unwrap_or_default();
    assert!(last.2 || (last.3 && out.len() == 3), "{:?}", (out.len(), last.2, last.3));
}

#[test]
fn unsupported_configs_name_their_key() {
    let cases = [
        (dict([("nope", Value::Int(1))]), "nope"),
        (dict([("observation", Value::Dict(dict([("type", Value::s("GrayscaleObservation"))])))]), "observation.type"),
        (dict([("action", Value::Dict(dict([("type", Value::s("ContinuousAction"))])))]), "action.type"),
        (dict([("simulation_frequency", Value::f(2.5))]), "simulation_frequency"),
    ];
    for (cfg, key) in cases {
        match Env::new("highway-v0", Some(&cfg)) {
            Err(HighwayError::UnsupportedConfig { key: k, .. }) => assert_eq!(k, key),
            other => unreachable!("{key}: {:?}", other.map(|_| ())),
        }
    }
    assert!(matches!(Env::new("parking-v0", None), Err(HighwayError::UnsupportedConfig { .. })));
    let mut env = new_env("highway-fast-v0");
    let mut obs = vec![0.0; env.obs_len()];
    env.reset(Some(&[0]), &mut obs);
    assert!(matches!(env.step(7, &mut obs), Err(HighwayError::InvalidArgument { .. })));
}
