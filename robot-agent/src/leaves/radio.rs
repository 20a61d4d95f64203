//! Queries and answers on the radio. What each leaf means is written once in the registry
//! (`ikt_bt::tree`, `Cond::doc` / `Act::doc`); here is how the agent does it.

use super::*;

pub(super) fn condition(ctx: &mut Ctx<'_>, c: Cond) -> bool {
    let bb = &*ctx.bb;
    match c {
        Cond::Querying => bb.query.is_some(),
        Cond::QueryHeard => ctx.free() && bb.heard_queries.iter().any(|(_, q)| ctx.kn.knows(q)),
        Cond::AnswerReceived => bb.answer.is_some(),
        Cond::Overheard => !bb.overheard.is_empty(),
        _ => {
            debug_assert!(false, "{c:?} is not a radio condition");
            false
        }
    }
}

pub(super) fn action(ctx: &mut Ctx<'_>, a: Act) -> Status {
    let setup = ctx.setup;
    match a {
        Act::Query => match ctx.faced_unknown() {
            Some(c) => {
                let s_q = s_q_for(c);
                ctx.outgoing.push(RadioBody::Query { s_q: ikt_bt::knowledge::s_q_text(&s_q) });
                let (tick, target) = (ctx.bb.tick, ctx.bb.target.map(|t| t.id));
                ctx.bb.query = Some(PendingQuery { s_q, until: tick + setup.query_wait, target, sent: tick });
                ctx.bb.motion = Some(Motion::Stop);
                ctx.report.counters.queries += 1;
                Status::Success
            }
            None => Status::Failure,
        },
        Act::Respond => {
            if !ctx.free() {
                return Status::Failure;
            }
            let mut answered = Vec::new();
            for (querier, q) in &ctx.bb.heard_queries {
                if let Some(t_ka) = ctx.kn.subtree_for(q) {
                    ctx.outgoing.push(RadioBody::Response {
                        querier: *querier,
                        s_q: ikt_bt::knowledge::s_q_text(q),
                        subtree: stringbt::print(t_ka),
                    });
                    answered.push((*querier, q.clone()));
                }
            }
            if answered.is_empty() {
                return Status::Failure;
            }
            ctx.report.counters.responses += answered.len() as u64;
            let bb = &mut ctx.bb;
            if setup.model.responders == Responders::First {
                bb.provisional = Some(Provisional {
                    tick: bb.tick,
                    answered,
                    before: (bb.wait_until, bb.teach_until, bb.no_look_until),
                });
            }
            bb.responded = true;
            bb.wait_until = bb.wait_until.max(bb.tick + setup.delivery_wait);
            bb.teach_until = bb.wait_until;
            bb.no_look_until = bb.no_look_until.max(bb.wait_until + setup.no_look);
            bb.motion = Some(Motion::Stop);
            Status::Success
        }
        _ => {
            debug_assert!(false, "{a:?} is not a radio action");
            Status::Failure
        }
    }
}
