//! Field geometry of AIWC 2020 (docs/world.md, field and robots): dimensions, areas, formation positions, and the
//! static rapier colliders (floor, walls, corner fillets, goals).
//!
//! Coordinates: x along the field, y across, z up, origin at the centre spot. Functions that
//! take a `side` use the view of a team that attacks +x (its own goal at -x); world code
//! multiplies by the team's attack sign.

use rapier3d::prelude::*;

/// Field length (goal line to goal line).
pub const LENGTH: f32 = 7.8;
/// Field width.
pub const WIDTH: f32 = 4.65;
/// Half length, the x of the goal lines.
pub const HALF_LENGTH: f32 = LENGTH / 2.0;
/// Half width.
pub const HALF_WIDTH: f32 = WIDTH / 2.0;
/// Field diagonal: distances in observations are divided by it.
pub const DIAGONAL: f32 = 9.080_886; // sqrt(7.8² + 4.65²)
/// Wall height and thickness.
pub const WALL_HEIGHT: f32 = 0.075;
pub const WALL_THICKNESS: f32 = 0.025;
/// Leg of the triangular corner fillets.
pub const FILLET: f32 = 0.1;
/// Goal mouth width and depth.
pub const GOAL_WIDTH: f32 = 1.0;
pub const GOAL_DEPTH: f32 = 0.45;
/// Height under which a ball in the goal counts (docs/world.md, rules).
pub const GOAL_HEIGHT: f32 = 0.33;
/// Penalty area depth (x) and width (y).
pub const PENALTY_DEPTH: f32 = 0.9;
pub const PENALTY_WIDTH: f32 = 1.8;
/// Goal area depth and width.
pub const GOAL_AREA_DEPTH: f32 = 0.4;
pub const GOAL_AREA_WIDTH: f32 = 1.3;
/// Centre circle radius used by the kickoff rule.
pub const CENTRE_CIRCLE: f32 = 0.5;

/// Is `(x, y)` inside the penalty area of the team whose goal is at `goal_x_sign * HALF_LENGTH`?
pub fn in_penalty_area(x: f32, y: f32, goal_x_sign: f32) -> bool {
    let gx = goal_x_sign * x;
    gx > HALF_LENGTH - PENALTY_DEPTH
        && gx <= HALF_LENGTH + GOAL_DEPTH
        && y.abs() < PENALTY_WIDTH / 2.0
}

/// Is `(x, y)` inside the goal (behind the line) at `goal_x_sign`?
pub fn in_goal(x: f32, y: f32, goal_x_sign: f32) -> bool {
    goal_x_sign * x > HALF_LENGTH && y.abs() < GOAL_WIDTH / 2.0
}

/// Is `(x, y)` on the field or in a goal (inside the walls)?
pub fn inside(x: f32, y: f32) -> bool {
    (x.abs() <= HALF_LENGTH && y.abs() <= HALF_WIDTH)
        || (x.abs() <= HALF_LENGTH + GOAL_DEPTH && y.abs() < GOAL_WIDTH / 2.0)
}

/// Is `(x, y)` in a corner zone near the goal line at `goal_x_sign` (for deadlock restarts)?
pub fn in_corner(x: f32, y: f32, goal_x_sign: f32) -> bool {
    goal_x_sign * x > HALF_LENGTH - PENALTY_DEPTH && y.abs() >= PENALTY_WIDTH / 2.0
}

/// Kickoff formation of one team in its own view (attacking +x): `(x, y, heading)` per slot.
/// `kicking` puts F2 at the ball.
pub fn kickoff_formation(kicking: bool) -> [(f32, f32, f32); 5] {
    let f2 = if kicking {
        (-0.16, 0.0, 0.0)
    } else {
        (-0.9, -0.6, 0.0)
    };
    let f1 = if kicking {
        (-0.6, 0.5, 0.0)
    } else {
        (-0.9, 0.6, 0.0)
    };
    [
        (-HALF_LENGTH + 0.1, 0.0, 0.0),
        (-2.25, 1.0, 0.0),
        (-2.25, -1.0, 0.0),
        f1,
        f2,
    ]
}

/// The formation position a repositioned robot returns to (non-kicking kickoff formation).
pub fn formation_position(slot: usize) -> (f32, f32, f32) {
    kickoff_formation(false)[slot]
}

/// Where a robot in the foul zone waits: off the field beyond the side wall, one spot each.
pub fn foul_zone_spot(world_index: usize) -> (f32, f32) {
    (-3.0 + 0.6 * world_index as f32, -(HALF_WIDTH + 0.6))
}

/// Adds the floor, walls, corner fillets and goals to `world`.
pub fn build_static(world: &mut PhysicsWorld) {
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    let t = 0.5; // physical thickness of walls outward: thin walls let a fast ball tunnel
    let h = WALL_HEIGHT;
    let floor_friction = 0.1;
    // the floor and the walls in their collision groups (super::jointed: wheels and jump
    // plates touch the floor alone)
    let groups = |g: Group| InteractionGroups::new(g, Group::ALL, InteractionTestMode::And);
    let mut first = true;
    let mut add = |world: &mut PhysicsWorld, builder: ColliderBuilder| {
        let g = if first {
            super::jointed::FLOOR
        } else {
            super::jointed::WALLS
        };
        first = false;
        world.insert_collider(
            builder
                .friction(floor_friction)
                .restitution(0.3)
                .collision_groups(groups(g)),
            Some(ground),
        );
    };
    // Floor: the half-space z <= 0 (contacts with a plane are far cheaper than with a slab).
    add(
        world,
        ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vector::Z)),
    );
    // Side walls (along x), the inner face at |y| = HALF_WIDTH.
    for s in [-1.0f32, 1.0] {
        add(
            world,
            ColliderBuilder::cuboid(HALF_LENGTH + GOAL_DEPTH + t, t / 2.0, h / 2.0)
                .translation(Vector::new(0.0, s * (HALF_WIDTH + t / 2.0), h / 2.0)),
        );
    }
    // End walls beside each goal mouth, the goal's side and back walls.
    let end_half = (HALF_WIDTH - GOAL_WIDTH / 2.0) / 2.0;
    let goal_h = GOAL_HEIGHT;
    for sx in [-1.0f32, 1.0] {
        for sy in [-1.0f32, 1.0] {
            add(
                world,
                ColliderBuilder::cuboid(t / 2.0, end_half, h / 2.0).translation(Vector::new(
                    sx * (HALF_LENGTH + t / 2.0),
                    sy * (GOAL_WIDTH / 2.0 + end_half),
                    h / 2.0,
                )),
            );
            // goal side wall
            add(
                world,
                ColliderBuilder::cuboid(GOAL_DEPTH / 2.0, t / 2.0, goal_h / 2.0).translation(
                    Vector::new(
                        sx * (HALF_LENGTH + GOAL_DEPTH / 2.0),
                        sy * (GOAL_WIDTH / 2.0 + t / 2.0),
                        goal_h / 2.0,
                    ),
                ),
            );
            // corner fillet: a triangular prism in the corner
            let cx = sx * HALF_LENGTH;
            let cy = sy * HALF_WIDTH;
            let pts = [
                Vector::new(cx, cy, 0.0),
                Vector::new(cx - sx * FILLET, cy, 0.0),
                Vector::new(cx, cy - sy * FILLET, 0.0),
                Vector::new(cx, cy, h),
                Vector::new(cx - sx * FILLET, cy, h),
                Vector::new(cx, cy - sy * FILLET, h),
            ];
            if let Some(hull) = ColliderBuilder::convex_hull(&pts) {
                add(world, hull);
            }
        }
        // goal back wall
        add(
            world,
            ColliderBuilder::cuboid(t / 2.0, GOAL_WIDTH / 2.0 + t, goal_h / 2.0).translation(
                Vector::new(sx * (HALF_LENGTH + GOAL_DEPTH + t / 2.0), 0.0, goal_h / 2.0),
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn areas() {
        assert!(in_penalty_area(-3.5, 0.3, -1.0));
        assert!(!in_penalty_area(-3.5, 0.3, 1.0));
        assert!(!in_penalty_area(-2.9, 0.3, -1.0));
        assert!(in_goal(4.0, 0.2, 1.0));
        assert!(!in_goal(4.0, 0.6, 1.0));
        assert!(inside(4.2, 0.1));
        assert!(!inside(4.2, 0.8));
        assert!((DIAGONAL - (LENGTH * LENGTH + WIDTH * WIDTH).sqrt()).abs() < 1e-4);
    }
}
