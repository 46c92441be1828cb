//! Rewards of docs/world.md, rewards: per-robot role rewards, the team reward and the total, each team from
//! its own view. The terms are plain functions so that tests can check them by hand.

use serde::{Deserialize, Serialize};

use super::config::RewardConfig;
use super::ids::{RobotId, TeamId, ROBOTS_PER_TEAM};
use super::observation::{
    ball_bearing_and_approach, ball_to_goal, closest_to_ball, expected_position, TeamView,
};
use super::world::World;

/// One team's rewards for one decision.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Rewards {
    /// Role reward of each robot (slot order).
    pub robot: [f32; ROBOTS_PER_TEAM],
    /// Role reward of each role (GK, D12 = D1 + D2, F12 = F1 + F2).
    pub role: [f32; 3],
    /// Team reward.
    pub team: f32,
    /// Team reward plus the three role rewards.
    pub total: f32,
}

/// `clip(1 - exp(-v), 0, 1)`.
fn speed_term(v: f32) -> f32 {
    (1.0 - (-v).exp()).clamp(0.0, 1.0)
}

/// Role reward of one robot from its terms: distance to its target (m), |bearing error| to the
/// ball (rad), approach speed toward the ball (m/s), and the ball's progress toward the
/// opponent goal over the decision (`delta` < 0 is progress), paid if it touched the ball
/// recently.
pub fn role_reward(
    cfg: &RewardConfig,
    d_target: f32,
    bearing: f32,
    approach: f32,
    touched: bool,
    delta: f32,
) -> f32 {
    let bonus = if touched && delta < 0.0 {
        -cfg.bonus * delta
    } else {
        0.0
    };
    cfg.target * (-d_target).exp()
        + cfg.bearing * (-bearing.abs()).exp()
        + cfg.approach * speed_term(approach)
        + bonus
}

/// Team reward from the ball's distance to the opponent goal (m), its speed toward it (m/s),
/// and whether the team scored or conceded in the decision.
pub fn team_reward(
    cfg: &RewardConfig,
    d_ball_goal: f32,
    v_ball_goal: f32,
    scored: bool,
    conceded: bool,
) -> f32 {
    let mut r =
        cfg.team_ball_goal * (-d_ball_goal).exp() + cfg.team_ball_speed * speed_term(v_ball_goal);
    if scored {
        r += cfg.score;
    }
    if conceded {
        r -= cfg.concede;
    }
    r
}

/// Ball-to-opponent-goal distance for `team` as the ball stood at the end of the last frame.
pub fn ball_goal_distance(world: &World, team: TeamId) -> f32 {
    let view = TeamView::of(world, team);
    let (p, v) = world.ball_at_frame_end();
    ball_to_goal(view.point(p), view.point(v)).0
}

/// `team`'s rewards for the decision that just ended. `prev_ball_goal` is the ball-to-goal
/// distance when the decision began.
pub fn compute(
    world: &World,
    team: TeamId,
    cfg: &RewardConfig,
    prev_ball_goal: f32,
    scored: bool,
    conceded: bool,
) -> Rewards {
    let view = TeamView::of(world, team);
    let (bp, bv) = world.ball_at_frame_end();
    let (ball_goal, closing) = ball_to_goal(view.point(bp), view.point(bv));
    // A restart moves the ball to its spot: progress over a goal decision is not the robots'.
    let delta = if scored || conceded {
        0.0
    } else {
        ball_goal - prev_ball_goal
    };
    let ball = view.point(world.ball_body().translation());
    let closest = closest_to_ball(world, team);
    let frame = world.referee().frame;
    let mut out = Rewards::default();
    for slot in 0..ROBOTS_PER_TEAM {
        let id = RobotId { team, slot };
        let body = world.robot_body(id.index());
        let me = view.point(body.translation());
        let target = expected_position(slot, ball, closest == slot);
        let d_target = (target.0 - me.0).hypot(target.1 - me.1);
        let (bearing, approach) = ball_bearing_and_approach(world, id);
        let touched = world
            .last_touch_frame(id.index())
            .is_some_and(|f| frame.saturating_sub(f) < cfg.bonus_touch_frames);
        let r = role_reward(cfg, d_target, bearing, approach, touched, delta);
        out.robot[slot] = r;
        out.role[id.role().index()] += r;
    }
    out.team = team_reward(cfg, ball_goal, closing, scored, conceded);
    out.total = out.team + out.role.iter().sum::<f32>();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    // Hand-computed: 1·e^-1 + 0.5·e^-0.5 + 0.5·(1 - e^-1) + 50·0.1
    //   = 0.367879 + 0.303265 + 0.316060 + 5 = 5.987204
    #[test]
    fn role_reward_by_hand() {
        let cfg = RewardConfig::default();
        let r = role_reward(&cfg, 1.0, -0.5, 1.0, true, -0.1);
        assert!((r - 5.987_204).abs() < 1e-5, "{r}");
        // no bonus without a touch, nor when the ball went away
        let r = role_reward(&cfg, 1.0, 0.5, 1.0, false, -0.1);
        assert!((r - 0.987_204).abs() < 1e-5, "{r}");
        let r = role_reward(&cfg, 1.0, 0.5, 1.0, true, 0.1);
        assert!((r - 0.987_204).abs() < 1e-5, "{r}");
        // moving away from the ball earns no approach term
        let r = role_reward(&cfg, 0.0, 0.0, -2.0, false, 0.0);
        assert!((r - 1.5).abs() < 1e-6, "{r}");
    }

    // Hand-computed: 5·e^-2 + 5·(1 - e^-0.5) + 100 = 0.676676 + 1.967347 + 100
    #[test]
    fn team_reward_by_hand() {
        let mut cfg = RewardConfig::default();
        let r = team_reward(&cfg, 2.0, 0.5, true, false);
        assert!((r - 102.644_02).abs() < 1e-4, "{r}");
        cfg.concede = 30.0;
        let r = team_reward(&cfg, 2.0, -1.0, false, true);
        assert!((r - (0.676_676 - 30.0)).abs() < 1e-4, "{r}");
    }
}
