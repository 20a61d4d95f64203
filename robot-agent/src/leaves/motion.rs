//! Where the robot goes: random walk, the way to a zone. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;

pub(super) fn random_walk(ctx: &mut Ctx<'_>) -> Status {
    let setup = ctx.setup;

    let p = ctx.bb.pose;
    let tick = ctx.bb.tick;
    let renew = match ctx.bb.walk {
        None => true,
        Some((x, y, until)) => tick >= until || (x - p.x).hypot(y - p.y) < 10.0,
    };
    if renew {
        let [w, h] = setup.arena;
        // Keep walk points clear of the walls' sensor range.
        let m = (3.0 * setup.collision_range).min(w / 4.0).min(h / 4.0);
        let x = ctx.rng.random_range(m..=(w - m));
        let y = ctx.rng.random_range(m..=(h - m));
        let [lo, hi] = setup.walk_hold;
        let hold = ctx.rng.random_range(lo..=hi.max(lo));
        ctx.bb.walk = Some((x, y, tick + hold));
    }
    if let Some((x, y, _)) = ctx.bb.walk {
        ctx.head_to(x, y);
    }
    Status::Running
}

pub(super) fn move_to_destination(ctx: &mut Ctx<'_>) -> Status {
    let setup = ctx.setup;
    match ctx.bb.dest.and_then(|d| setup.zones.iter().find(|z| z.colour == d)) {
        Some(z) => {
            let (x, y) = (z.cx, z.cy);
            ctx.head_to(x, y);
            Status::Running
        }
        None => Status::Failure,
    }
}
