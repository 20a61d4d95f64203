//! Waiting and collision avoidance (T_C). What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;

pub(super) fn obstacle_near(ctx: &Ctx<'_>) -> bool {
    // Only what lies ahead (within 90 degrees of the heading) is in the way;
    // reacting to what is behind kept robots in avoidance along walls.
    let bb = &*ctx.bb;
    bb.avoid.is_some() || FRONT_SENSORS.iter().any(|i| bb.collision[*i].is_finite())
}

pub(super) fn waiting(ctx: &Ctx<'_>) -> bool {
    ctx.bb.waiting()
}

pub(super) fn wait(ctx: &mut Ctx<'_>) -> Status {
    ctx.bb.motion = Some(Motion::Stop);
    Status::Running
}

pub(super) fn avoid(ctx: &mut Ctx<'_>) -> Status {
    let setup = ctx.setup;

    // An avoidance episode keeps one heading until the robot has
    // moved clear; re-deciding every tick livelocked robots at the
    // edge of the front sensors.
    let p = ctx.bb.pose;
    let tick = ctx.bb.tick;
    let moved = p.x != ctx.bb.prev_pose.x || p.y != ctx.bb.prev_pose.y;
    let repulsion = ctx.repulsion();
    let ep = match ctx.bb.avoid.take() {
        Some(mut ep) => {
            if moved {
                ep.moved += 1;
            } else if wrap(ep.heading - p.heading).abs() < 10f64.to_radians() {
                // Blocked while aligned (a corner, where every rotated
                // direction hits a wall): follow the plain repulsion.
                if let Some(r) = repulsion {
                    ep.heading = r;
                }
            }
            ep
        }
        None => {
            let [lo, hi] = setup.avoid_turn_deg;
            let turn = ctx.rng.random_range(lo..=hi).to_radians();
            AvoidEpisode { heading: repulsion.map_or(p.heading, |r| r + turn), moved: 0, started: tick }
        }
    };
    ctx.bb.motion = Some(Motion::Heading(ep.heading));
    ctx.bb.avoiding = true;
    if ep.moved < AVOID_STEPS && tick - ep.started < AVOID_MAX_TICKS {
        ctx.bb.avoid = Some(ep);
    }
    Status::Running
}
