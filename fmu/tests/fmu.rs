//! The soccer FMU through its safe instance (the layer the C entry points call): a step is
//! `SoccerEnv::step` bit for bit, states round-trip and refuse tampering, bad input is refused
//! by name and value, two instances are independent.

use fmu::fmi3::{FmuError, Instance, Mode, Values, ValuesMut};
use fmu::soccer::{builtin_rng, Var};
use fmu::{BouncingBall, SoccerModel};
use soccer_world::scripted::builtin_commands;
use soccer_world::{BuiltIn, SoccerEnv, TeamAction, TeamId, WorldConfig, OBS_DIM, STATE_DIM};

const TOKEN: &str = "{5ec0c3e7-0001-4f4d-8a51-50cce7f30a00}";
const HALF: i32 = 100;

fn vr(v: Var) -> u32 {
    v.vr() as u32
}

/// A soccer instance of `seed` with short halves, initialised.
fn started(seed: u64) -> Instance<SoccerModel> {
    let mut i = Instance::<SoccerModel>::new("t", TOKEN, None).unwrap();
    i.set(&[vr(Var::Seed)], Values::U64(&[seed])).unwrap();
    i.set(&[vr(Var::HalfFrames)], Values::I32(&[HALF])).unwrap();
    i.enter_initialization(0.0).unwrap();
    i.exit_initialization().unwrap();
    i
}

fn actions(k: usize) -> [i32; 5] {
    std::array::from_fn(|r| ((k * 7 + r * 3 + k / 11) % 20) as i32)
}

fn obs_bits(i: &Instance<SoccerModel>) -> Vec<u32> {
    let mut o = vec![0f32; 5 * OBS_DIM];
    i.get(&[vr(Var::HomeObs)], ValuesMut::F32(&mut o)).unwrap();
    let mut s = vec![0f32; STATE_DIM];
    i.get(&[vr(Var::AwayState)], ValuesMut::F32(&mut s))
        .unwrap();
    let mut r = [0f32; 1];
    i.get(&[vr(Var::HomeTotalReward)], ValuesMut::F32(&mut r))
        .unwrap();
    o.iter().chain(&s).chain(&r).map(|x| x.to_bits()).collect()
}

#[test]
fn a_step_is_soccer_env_step_bit_for_bit_to_the_games_end() {
    let seed = 41;
    let mut inst = started(seed);
    let mut cfg = WorldConfig::default();
    cfg.timing.half_frames = HALF as u32;
    let mut env = SoccerEnv::new(cfg, seed).unwrap();
    let mut rng = builtin_rng(seed);
    let mut t = 0.0;
    let mut k = 0;
    loop {
        let a = actions(k);
        inst.set(&[vr(Var::HomeActions)], Values::I32(&a)).unwrap();
        let end = inst.do_step(t, 0.1).unwrap();
        t = inst.time();
        let home = TeamAction::Discrete(a.iter().map(|x| *x as u32).collect())
            .to_commands(TeamId::Home)
            .unwrap();
        let away = builtin_commands(BuiltIn::Scripted, env.world(), TeamId::Away, &mut rng);
        let step = env
            .step(&soccer_world::world_commands(&home, &away))
            .unwrap();
        let mut want: Vec<u32> = step.teams[0]
            .obs
            .iter()
            .flatten()
            .map(|x| x.to_bits())
            .collect();
        want.extend(step.teams[1].state.iter().map(|x| x.to_bits()));
        want.push(step.teams[0].rewards.total.to_bits());
        assert_eq!(obs_bits(&inst), want, "decision {k}");
        k += 1;
        if step.terminated {
            assert!(end.terminate, "the FMU ends with the game");
            break;
        }
        assert!(!end.terminate);
        assert!(k < 4 * HALF as usize, "the game did not end");
    }
    // two halves of HALF frames at 2 frames a decision, and the restarts between
    assert!(k >= HALF as usize, "the game ended after {k} decisions");
    let e = inst.do_step(t, 0.1).unwrap_err();
    assert!(e.to_string().contains("the game is over"), "{e}");
}

#[test]
fn a_step_of_several_decisions_sums_the_rewards_and_ends_at_the_same_world() {
    let (mut one, mut five) = (started(3), started(3));
    let a = actions(2);
    one.set(&[vr(Var::HomeActions)], Values::I32(&a)).unwrap();
    five.set(&[vr(Var::HomeActions)], Values::I32(&a)).unwrap();
    let mut sum = -0.0f32;
    for _ in 0..5 {
        one.do_step(one.time(), 0.1).unwrap();
        let mut r = [0f32];
        one.get(&[vr(Var::HomeTeamReward)], ValuesMut::F32(&mut r))
            .unwrap();
        sum += r[0];
    }
    five.do_step(0.0, 0.5).unwrap();
    let mut r = [0f32];
    five.get(&[vr(Var::HomeTeamReward)], ValuesMut::F32(&mut r))
        .unwrap();
    assert_eq!(r[0].to_bits(), sum.to_bits());
    let mut a1 = vec![0f32; 5 * OBS_DIM];
    let mut a5 = vec![0f32; 5 * OBS_DIM];
    one.get(&[vr(Var::HomeObs)], ValuesMut::F32(&mut a1))
        .unwrap();
    five.get(&[vr(Var::HomeObs)], ValuesMut::F32(&mut a5))
        .unwrap();
    assert_eq!(a1, a5);
    assert!((five.time() - 0.5).abs() < 1e-12);
}

#[test]
fn a_state_restores_bit_for_bit_and_a_tampered_one_is_refused() {
    let mut i = started(9);
    for k in 0..15 {
        i.set(&[vr(Var::HomeActions)], Values::I32(&actions(k)))
            .unwrap();
        i.do_step(i.time(), 0.1).unwrap();
    }
    let saved = i.get_state().unwrap();
    let bytes = saved.bytes().to_vec();
    let play = |i: &mut Instance<SoccerModel>| -> Vec<Vec<u32>> {
        (15..30)
            .map(|k| {
                i.set(&[vr(Var::HomeActions)], Values::I32(&actions(k)))
                    .unwrap();
                i.do_step(i.time(), 0.1).unwrap();
                obs_bits(i)
            })
            .collect()
    };
    let first = play(&mut i);
    i.set_state(&saved).unwrap();
    assert!((i.time() - 1.5).abs() < 1e-9);
    assert_eq!(play(&mut i), first, "set state replays the same bits");
    // serialized, then deserialized into another instance
    let mut other = started(1234);
    let s = other.deserialize_state(&bytes).unwrap();
    other.set_state(&s).unwrap();
    assert_eq!(
        play(&mut other),
        first,
        "a deserialized state replays the same bits"
    );
    // one flipped byte anywhere, a cut, another model's state: refused
    for at in [20, bytes.len() / 2, bytes.len() - 1] {
        let mut bad = bytes.clone();
        bad[at] ^= 0x40;
        let e = other.deserialize_state(&bad).unwrap_err();
        assert!(matches!(e, FmuError::Snapshot(_)), "{e}");
    }
    assert!(other.deserialize_state(&bytes[..bytes.len() - 7]).is_err());
    let ball =
        Instance::<BouncingBall>::new("b", "{5ec0c3e7-0002-4b0b-8a11-ba11ba11ba11}", None).unwrap();
    let e = other
        .deserialize_state(ball.get_state().unwrap().bytes())
        .unwrap_err();
    assert!(e.to_string().contains("another model"), "{e}");
}

fn message(e: FmuError) -> String {
    e.to_string()
}

#[test]
fn bad_input_is_refused_by_name_and_value_and_nothing_changes() {
    let mut i = started(5);
    let before = obs_bits(&i);
    let m = message(
        i.set(&[vr(Var::HomeActions)], Values::I32(&[0, 1, 2, 20, 0]))
            .unwrap_err(),
    );
    assert!(
        m.contains("\"home_actions\"[3] = 20") && m.contains("0..=19"),
        "{m}"
    );
    let m = message(
        i.set(
            &[vr(Var::HomeWheels)],
            Values::F64(&[0.0, f64::NAN, 0., 0., 0., 0., 0., 0., 0., 0.]),
        )
        .unwrap_err(),
    );
    assert!(m.contains("\"home_wheels\"[1] = NaN"), "{m}");
    let m = message(
        i.set(&[vr(Var::HomeActions)], Values::I32(&[1, 2, 3]))
            .unwrap_err(),
    );
    assert!(m.contains("3 values") && m.contains("home_actions"), "{m}");
    let m = message(
        i.set(&[vr(Var::HomeActions)], Values::F64(&[1.0; 5]))
            .unwrap_err(),
    );
    assert!(m.contains("is Int32, set as Float64"), "{m}");
    let m = message(i.set(&[vr(Var::Seed)], Values::U64(&[1])).unwrap_err());
    assert!(
        m.contains("\"seed\" (parameter) cannot be set in Step mode"),
        "{m}"
    );
    let m = message(
        i.set(&[vr(Var::HomeObs)], Values::F32(&[0.0; 230]))
            .unwrap_err(),
    );
    assert!(m.contains("home_obs"), "{m}");
    let m = message(i.set(&[9999], Values::I32(&[1])).unwrap_err());
    assert!(m.contains("value reference 9999"), "{m}");
    let m = message(i.do_step(0.0, 0.05).unwrap_err());
    assert!(
        m.contains("0.05") && m.contains("multiple of the decision"),
        "{m}"
    );
    let m = message(i.do_step(0.3, 0.1).unwrap_err());
    assert!(m.contains("currentCommunicationPoint 0.3"), "{m}");
    let m = message(i.do_step(0.0, f64::NAN).unwrap_err());
    assert!(m.contains("NaN"), "{m}");
    assert_eq!(obs_bits(&i), before, "refusals change nothing");
    i.do_step(0.0, 0.1).unwrap();
    // calls in the wrong state
    let mut fresh = Instance::<SoccerModel>::new("t", TOKEN, None).unwrap();
    assert!(matches!(fresh.do_step(0.0, 0.1), Err(FmuError::State(_))));
    assert!(matches!(
        fresh.exit_initialization(),
        Err(FmuError::State(_))
    ));
    let m = message(
        fresh
            .set(&[vr(Var::HalfFrames)], Values::I32(&[0]))
            .unwrap_err(),
    );
    assert!(m.contains("\"half_frames\" = 0"), "{m}");
    assert!(Instance::<SoccerModel>::new("t", "{wrong}", None).is_err());
    fresh.terminate().unwrap_err();
    assert_eq!(fresh.mode(), Mode::Instantiated);
}

#[test]
fn two_instances_are_independent() {
    let (mut a, mut b) = (started(77), started(78));
    let mut alone = started(77);
    for k in 0..20 {
        a.set(&[vr(Var::HomeActions)], Values::I32(&actions(k)))
            .unwrap();
        b.set(&[vr(Var::HomeActions)], Values::I32(&actions(k + 5)))
            .unwrap();
        alone
            .set(&[vr(Var::HomeActions)], Values::I32(&actions(k)))
            .unwrap();
        a.do_step(a.time(), 0.1).unwrap();
        b.do_step(b.time(), 0.1).unwrap();
        alone.do_step(alone.time(), 0.1).unwrap();
        assert_eq!(obs_bits(&a), obs_bits(&alone), "decision {k}");
    }
    assert_ne!(obs_bits(&a), obs_bits(&b));
}

#[test]
fn the_model_description_declares_every_variable_with_its_shape() {
    let xml = fmu::fmi3::model_description::<SoccerModel>();
    assert!(xml.contains("fmiVersion=\"3.0\""));
    assert!(xml.contains("canSerializeFMUState=\"true\""));
    assert!(
        xml.contains("<Float32 name=\"home_obs\" valueReference=\"27\""),
        "{xml}"
    );
    assert!(xml.contains(&format!("<Dimension start=\"{OBS_DIM}\"/>")));
    assert_eq!(xml.matches("<Output ").count(), 20);
    let ball = fmu::fmi3::model_description::<BouncingBall>();
    assert!(ball.contains("name=\"thrust\""));
}

#[test]
fn the_ball_bounces_and_loses_height() {
    let mut b =
        Instance::<BouncingBall>::new("b", "{5ec0c3e7-0002-4b0b-8a11-ba11ba11ba11}", None).unwrap();
    b.enter_initialization(0.0).unwrap();
    b.exit_initialization().unwrap();
    let mut peak_after = 0.0f64;
    for _ in 0..300 {
        b.do_step(b.time(), 0.01).unwrap();
        let mut h = [0.0];
        b.get(&[5], ValuesMut::F64(&mut h)).unwrap();
        assert!(h[0] >= 0.0 && h[0] <= 1.0 + 1e-9);
        let mut n = [0];
        b.get(&[7], ValuesMut::I32(&mut n)).unwrap();
        if n[0] >= 1 {
            peak_after = peak_after.max(h[0]);
        }
    }
    // after the first bounce the ball rises to about e^2 = 0.49 of the drop
    assert!(peak_after > 0.4 && peak_after < 0.55, "peak {peak_after}");
}
