//! Targets: seeing, picking, carrying, placing. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;

pub(super) fn condition(ctx: &mut Ctx<'_>, c: Cond) -> bool {
    let bb = &*ctx.bb;
    match c {
        Cond::Carrying => bb.carrying.is_some(),
        Cond::AtDestination => bb.carrying.is_some() && bb.dest.is_some() && bb.zone == bb.dest,
        Cond::TargetSeen => bb.faced().is_some(),
        Cond::TargetIs(col) => bb.faced() == Some(col),
        _ => {
            debug_assert!(false, "{c:?} is not a targets condition");
            false
        }
    }
}

pub(super) fn action(ctx: &mut Ctx<'_>, a: Act) -> Status {
    match a {
        Act::Pick => match ctx.bb.target {
            Some(t) if ctx.bb.looking() => {
                ctx.bb.pick = Some(t.id);
                Status::Success
            }
            _ => Status::Failure,
        },
        Act::SetDestination(c) => {
            ctx.bb.dest = Some(c);
            Status::Success
        }
        Act::Place => {
            ctx.bb.place = true;
            ctx.bb.placed_last_tick = true;
            ctx.bb.motion = Some(Motion::Stop);
            Status::Success
        }
        _ => {
            debug_assert!(false, "{a:?} is not a targets action");
            Status::Failure
        }
    }
}
