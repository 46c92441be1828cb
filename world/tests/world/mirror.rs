//! Mirroring: mirror twice is the identity; the away team's view of a world is the home team's
//! view of the mirrored world.

use proptest::prelude::*;
use rapier3d::prelude::{Rotation, Vector};
use soccer_world::observation::{global_state, observe};
use soccer_world::*;

use crate::support::*;

fn arb_body() -> impl Strategy<Value = BodyState> {
    (
        -3.8f32..3.8,
        -2.2f32..2.2,
        -std::f32::consts::PI..std::f32::consts::PI,
        -2.0f32..2.0,
        -2.0f32..2.0,
        -5.0f32..5.0,
    )
        .prop_map(|(x, y, h, vx, vy, w)| {
            let q = Rotation::from_rotation_z(h);
            BodyState {
                pos: Vector::new(x, y, 0.045),
                rot: if q.w < 0.0 { -q } else { q },
                linvel: Vector::new(vx, vy, 0.0),
                angvel: Vector::new(0.0, 0.0, w),
            }
        })
}

fn arb_field() -> impl Strategy<Value = FieldState> {
    (prop::array::uniform10(arb_body()), arb_body()).prop_map(|(robots, mut ball)| {
        ball.pos.z = 0.05;
        FieldState { robots, ball }
    })
}

fn bits(s: &FieldState) -> Vec<u32> {
    let mut out = Vec::new();
    for b in s.robots.iter().chain(std::iter::once(&s.ball)) {
        for v in [b.pos, b.linvel, b.angvel] {
            out.extend([v.x, v.y, v.z].map(f32::to_bits));
        }
        out.extend([b.rot.x, b.rot.y, b.rot.z, b.rot.w].map(f32::to_bits));
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn mirror_twice_is_identity(s in arb_field()) {
        prop_assert_eq!(bits(&s.mirrored().mirrored()), bits(&s));
    }

    #[test]
    fn away_view_equals_home_view_of_mirrored_world(s in arb_field()) {
        let mut w1 = world_with(no_rules());
        let mut w2 = world_with(no_rules());
        w1.set_field_state(&s);
        w2.set_field_state(&s.mirrored());
        for slot in 0..ROBOTS_PER_TEAM {
            let mut a = [0.0; OBS_DIM];
            let mut b = [0.0; OBS_DIM];
            observe(&w1, RobotId { team: TeamId::Away, slot }, &mut a);
            observe(&w2, RobotId { team: TeamId::Home, slot }, &mut b);
            for k in 0..OBS_DIM {
                prop_assert!((a[k] - b[k]).abs() < 1e-4, "slot {} index {}: {} vs {}", slot, k, a[k], b[k]);
            }
        }
        let mut a = [0.0; STATE_DIM];
        let mut b = [0.0; STATE_DIM];
        global_state(&w1, TeamId::Away, &mut a);
        global_state(&w2, TeamId::Home, &mut b);
        for k in 0..STATE_DIM {
            prop_assert!((a[k] - b[k]).abs() < 1e-4, "state index {}: {} vs {}", k, a[k], b[k]);
        }
    }
}

#[test]
fn observation_sees_only_within_two_metres() {
    let mut w = world_with(no_rules());
    // home F1 at the centre, away D1 1.5 m ahead, away F2 3 m ahead
    scene(
        &mut w,
        &[(3, 0.0, 0.0, 0.0), (6, 1.5, 0.0, 0.0), (9, 3.0, 0.0, 0.0)],
        (0.5, 0.0),
    );
    let layout = observation::observation_layout();
    let idx = |name: &str| {
        layout
            .iter()
            .position(|f| f.name == name)
            .expect("field exists")
    };
    let mut o = [0.0; OBS_DIM];
    observe(
        &w,
        RobotId {
            team: TeamId::Home,
            slot: 3,
        },
        &mut o,
    );
    assert_eq!(o[idx("opp.D1.visible")], 1.0);
    assert!((o[idx("opp.D1.distance")] - 1.5 / field::DIAGONAL).abs() < 1e-3);
    assert!(o[idx("opp.D1.bearing")].abs() < 1e-3);
    assert_eq!(o[idx("opp.F2.visible")], 0.0);
    assert_eq!(o[idx("opp.F2.distance")], 0.0);
}

#[test]
fn layout_doc_is_current() {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/observation_layout.md"
    ))
    .expect("docs/observation_layout.md exists");
    assert_eq!(
        doc,
        observation::layout_markdown(),
        "regenerate: cargo run -p soccer-world --bin layout_doc"
    );
}
