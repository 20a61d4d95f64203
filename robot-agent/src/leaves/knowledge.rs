//! Knowledge: T_NK merges, L_buffer, QRA's held answer. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;
use ikt_bt::knowledge::Buffered;
use ikt_wire::counters::Source;

pub(super) fn target_unknown(ctx: &Ctx<'_>) -> bool {
    !ctx.bb.waiting() && ctx.faced_unknown().is_some()
}

pub(super) fn buffer_not_empty(ctx: &Ctx<'_>) -> bool {
    !ctx.buffer.is_empty()
}

pub(super) fn answer_held(ctx: &Ctx<'_>) -> bool {
    ctx.bb.held.is_some()
}

pub(super) fn update(ctx: &mut Ctx<'_>) -> Status {
    match ctx.bb.answer.take() {
        Some(item) => {
            if ctx.merge(&item) {
                ctx.report.learned(Source::Query, 1);
                ctx.learned_from(ctx.bb.answer_from, &item);
            }
            Status::Success
        }
        None => Status::Failure,
    }
}

pub(super) fn use_answer(ctx: &mut Ctx<'_>) -> Status {
    // Taken out while it ticks (control leaves never touch it), put back
    // unless it was used up.
    let Some(h) = ctx.bb.held.take() else { return Status::Failure };
    let st = h.flat.tick(&mut super::ControlOnly(ctx));
    if !(st == Status::Success && h.until.is_none()) && ctx.bb.held.is_none() {
        ctx.bb.held = Some(h);
    }
    st
}

pub(super) fn eavesdrop(ctx: &mut Ctx<'_>) -> Status {
    let setup = ctx.setup;
    let items = std::mem::take(&mut ctx.bb.overheard);
    for (from, item) in items {
        // Only what is news to this robot is worth remembering.
        if !ctx.kn.knows(&item.s_q) {
            if ctx.buffer.add_from(item, Some(from), ctx.bb.tick, setup.buffer_ttl) {
                ctx.bb.eavesdropped = true;
            } else {
                ctx.report.add(1, |c| &mut c.rejected_knowledge); // the buffer is full
            }
        }
    }
    if ctx.bb.eavesdropped {
        Status::Success
    } else {
        Status::Failure
    }
}

pub(super) fn eavesdrop_update(ctx: &mut Ctx<'_>) -> Status {
    let (model, trust) = (&ctx.setup.model, &*ctx.trust);
    let believe = |b: &Buffered| b.from.is_none_or(|f| trust.believes(model, f));
    let mut merged = Vec::new();
    let o = ikt_bt::knowledge::eavesdrop_update_judged(ctx.kn, ctx.buffer, believe, |b| {
        merged.push((b.from, b.item.clone()))
    });
    ctx.report.learned(Source::Eavesdrop, o.merged as u64);
    ctx.report.add(o.refused as u64, |c| &mut c.rejected_knowledge);
    for (from, item) in merged {
        ctx.learned_from(from, &item);
    }
    o.status
}

pub(super) fn buffer_update(ctx: &mut Ctx<'_>) -> Status {
    match ctx.faced_unknown() {
        Some(c) => {
            let (model, trust) = (&ctx.setup.model, &*ctx.trust);
            let believe = |b: &Buffered| b.from.is_none_or(|f| trust.believes(model, f));
            let mut merged = None;
            let o = ikt_bt::knowledge::buffer_update_judged(ctx.kn, ctx.buffer, &s_q_for(c), believe, |b| {
                merged = Some((b.from, b.item.clone()))
            });
            ctx.report.learned(Source::Buffer, o.merged as u64);
            ctx.report.add(o.refused as u64, |c| &mut c.rejected_knowledge);
            if let Some((from, item)) = merged {
                ctx.learned_from(from, &item);
            }
            o.status
        }
        None => Status::Failure,
    }
}
