//! Targets: seeing, picking, carrying, placing. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;

pub(super) fn carrying(ctx: &Ctx<'_>) -> bool {
    ctx.bb.carrying.is_some()
}

pub(super) fn at_destination(ctx: &Ctx<'_>) -> bool {
    let bb = &*ctx.bb;
    bb.carrying.is_some() && bb.dest.is_some() && bb.zone == bb.dest
}

pub(super) fn target_seen(ctx: &Ctx<'_>) -> bool {
    ctx.bb.faced().is_some()
}

pub(super) fn target_is(ctx: &Ctx<'_>, col: Colour) -> bool {
    ctx.bb.faced() == Some(col)
}

pub(super) fn pick(ctx: &mut Ctx<'_>) -> Status {
    match ctx.bb.target {
        Some(t) if ctx.bb.looking() => {
            ctx.bb.pick = Some(t.id);
            Status::Success
        }
        _ => Status::Failure,
    }
}

pub(super) fn set_destination(ctx: &mut Ctx<'_>, c: Colour) -> Status {
    ctx.bb.dest = Some(c);
    Status::Success
}

pub(super) fn place(ctx: &mut Ctx<'_>) -> Status {
    ctx.bb.place = true;
    ctx.bb.placed_last_tick = true;
    ctx.bb.motion = Some(Motion::Stop);
    Status::Success
}
