//! Where the robot goes: random walk, the way to a zone. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;

pub(super) fn condition(_ctx: &mut Ctx<'_>, c: Cond) -> bool {
    debug_assert!(false, "{c:?}: no motion conditions");
    false
}

pub(super) fn action(ctx: &mut Ctx<'_>, a: Act) -> Status {
    let setup = ctx.setup;
    match a {
        Act::RandomWalk => {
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
        Act::MoveToDestination => match ctx.bb.dest.and_then(|d| setup.zones.iter().find(|z| z.colour == d)) {
            Some(z) => {
                let (x, y) = (z.cx, z.cy);
                ctx.head_to(x, y);
                Status::Running
            }
            None => Status::Failure,
        },
        _ => {
            debug_assert!(false, "{a:?} is not a motion action");
            Status::Failure
        }
    }
}
