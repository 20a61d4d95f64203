//! Queries and answers on the radio. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;
use ikt_wire::trust::Conduct;

pub(super) fn querying(ctx: &Ctx<'_>) -> bool {
    ctx.bb.query.is_some()
}

pub(super) fn query_heard(ctx: &Ctx<'_>) -> bool {
    match ctx.setup.conduct {
        Conduct::Honest | Conduct::Liar => ctx.free() && ctx.bb.heard_queries.iter().any(|(_, q)| ctx.kn.knows(q)),
        Conduct::Spammer => !ctx.bb.heard_queries.is_empty(),
        Conduct::Silent => false,
    }
}

pub(super) fn answer_received(ctx: &Ctx<'_>) -> bool {
    ctx.bb.answer.is_some()
}

pub(super) fn overheard(ctx: &Ctx<'_>) -> bool {
    !ctx.bb.overheard.is_empty()
}

pub(super) fn query(ctx: &mut Ctx<'_>) -> Status {
    let setup = ctx.setup;
    match ctx.faced_unknown() {
        Some(c) => {
            let s_q = s_q_for(c);
            ctx.outgoing.push(RadioBody::Query { s_q: ikt_bt::knowledge::s_q_text(&s_q) });
            let (tick, target) = (ctx.bb.tick, ctx.bb.target.map(|t| t.id));
            ctx.bb.query = Some(PendingQuery { s_q, until: tick + setup.query_wait, target, sent: tick });
            ctx.bb.motion = Some(Motion::Stop);
            ctx.report.add(1, |c| &mut c.queries);
            Status::Success
        }
        None => Status::Failure,
    }
}

pub(super) fn respond(ctx: &mut Ctx<'_>) -> Status {
    let setup = ctx.setup;
    let conduct = setup.conduct;
    if conduct == Conduct::Spammer {
        return spam(ctx);
    }
    if !ctx.free() || conduct == Conduct::Silent {
        return Status::Failure;
    }
    let mut answered = Vec::new();
    for (querier, q) in &ctx.bb.heard_queries {
        if let Some(t_ka) = ctx.kn.subtree_for(q) {
            let subtree = match conduct {
                Conduct::Liar => crate::trust::wrong_subtree(setup.seed, ctx.id, q),
                _ => stringbt::print(t_ka),
            };
            ctx.outgoing.push(RadioBody::Response { querier: *querier, s_q: ikt_bt::knowledge::s_q_text(q), subtree });
            answered.push((*querier, q.clone()));
        }
    }
    if answered.is_empty() {
        return Status::Failure;
    }
    ctx.report.add(answered.len() as u64, |c| &mut c.responses);
    let bb = &mut ctx.bb;
    if setup.model.responders == Responders::First {
        bb.provisional = Some(Box::new(Provisional {
            tick: bb.tick,
            answered,
            before: (bb.wait_until, bb.teach_until, bb.no_look_until),
        }));
    }
    bb.responded = true;
    bb.wait_until = bb.wait_until.max(bb.tick + setup.delivery_wait);
    bb.teach_until = bb.wait_until;
    bb.no_look_until = bb.no_look_until.max(bb.wait_until + setup.no_look);
    bb.motion = Some(Motion::Stop);
    Status::Success
}

/// A spammer answers every query it hears, known or not, with a wrong
/// subtree, and does not stop for it.
fn spam(ctx: &mut Ctx<'_>) -> Status {
    let (seed, id) = (ctx.setup.seed, ctx.id);
    for (querier, q) in &ctx.bb.heard_queries {
        let subtree = crate::trust::wrong_subtree(seed, id, q);
        ctx.outgoing.push(RadioBody::Response { querier: *querier, s_q: ikt_bt::knowledge::s_q_text(q), subtree });
    }
    let n = ctx.bb.heard_queries.len() as u64;
    ctx.report.add(n, |c| &mut c.responses);
    if n > 0 {
        Status::Success
    } else {
        Status::Failure
    }
}
