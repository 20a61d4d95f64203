//! The claims of the paper's section 5 that a study can name, with their
//! titles and the paper's own words. How each is tested is in `report`.

use serde::Deserialize;

use crate::grid::GridKey;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
/// A claim of the paper's section 5 that a study tests (titles and quotes below).
pub enum Claim {
    /// QRA collects slowest.
    QraSlowest,
    /// EU and EBU collect faster than QRU.
    IndirectFasterThanQru,
    /// EU is slightly ahead of EBU.
    EuAheadOfEbu,
    /// EQ% is lowest for QRA.
    EqLowestForQra,
    /// EQ% in the order EBU < QRU < EU.
    EqOrderEbuQruEu,
    /// EU and EBU update more than QRU.
    IndirectUpdatesAboveQru,
    /// EU ahead at low range, similar at high range.
    EuAheadAtLowRangeSimilarAtHigh,
    /// EBU: more query updates than buffer updates at low range.
    EbuQueryUpdatesAboveBufferAtLowRange,
    /// Buffer updates grow with range.
    BufferUpdatesGrowWithRange,
    /// Updates grow linearly with opportunities.
    UpdatesLinearInOpportunities,
    /// About half of EU's (and EBU's) updates come from queries.
    EuQueryShareHalf,
    /// With few opportunities EU and EBU update more than QRU.
    IndirectMoreUpdatesAtFewOpportunities,
    /// Knowledge levels grow with opportunities.
    LevelsGrowWithOpportunities,
    /// EU and EBU reach higher knowledge levels than QRU.
    IndirectHigherKnowledgeLevels,
    /// A longer t_m moves updates from queries to the buffer.
    LongerTmMovesUpdatesToBuffer,
    /// t_m leaves the total of updates unchanged.
    BufferTotalUpdatesConstant,
    /// A longer t_m speeds EBU up.
    LongerTmSpeedsEbu,
    /// A longer t_m means fewer direct queries.
    LongerTmFewerQueries,
    /// t_m leaves knowledge levels unchanged.
    BufferLevelsUnchanged,
    /// EBU queries more than EU (its discarded messages are asked for again).
    EbuQueriesAboveEu,
    /// Speed grows with the range under every modality that updates.
    SpeedGrowsWithRange,
    /// QRA's effective queries and QRU's EQ% grow with the range.
    ResponsesGrowWithRange,
    /// EU's robots end at higher knowledge levels than EBU's.
    EuHigherLevelsThanEbu,
    /// n_q(QRA) > n_q(QRU) ≥ n_q(EU or EBU).
    Proposition1,
    /// n_u(EBU) ≤ n_u(EU).
    Proposition2,
    // Beyond the paper: the trust study's own claims, written before its run.
    /// Without trust, liars slow every modality.
    LiarsSlowTheSwarm,
    /// Without trust, eavesdropping spreads wrong knowledge further than querying.
    EavesdroppingSpreadsWrongKnowledge,
    /// Every trust model cuts the wrong updates at 10 % liars.
    TrustCutsWrongUpdates,
    /// Outcome verification keeps ≥ 90 % of the honest swarm's speed at 10 % liars.
    OutcomeKeepsSpeedAtTenPercent,
    /// With no liars, every trust model keeps ≥ 90 % of the speed without trust.
    TrustFreeWithoutLiars,
    /// Corroboration costs EU its speed advantage over QRU.
    CorroborationCostsEuItsLead,
}

impl Claim {
    /// Every claim, in report order.
    pub const ALL: [Claim; 31] = [
        Claim::QraSlowest,
        Claim::IndirectFasterThanQru,
        Claim::EuAheadOfEbu,
        Claim::EqLowestForQra,
        Claim::EqOrderEbuQruEu,
        Claim::IndirectUpdatesAboveQru,
        Claim::EuAheadAtLowRangeSimilarAtHigh,
        Claim::EbuQueryUpdatesAboveBufferAtLowRange,
        Claim::BufferUpdatesGrowWithRange,
        Claim::UpdatesLinearInOpportunities,
        Claim::EuQueryShareHalf,
        Claim::IndirectMoreUpdatesAtFewOpportunities,
        Claim::LevelsGrowWithOpportunities,
        Claim::IndirectHigherKnowledgeLevels,
        Claim::LongerTmMovesUpdatesToBuffer,
        Claim::BufferTotalUpdatesConstant,
        Claim::LongerTmSpeedsEbu,
        Claim::LongerTmFewerQueries,
        Claim::BufferLevelsUnchanged,
        Claim::EbuQueriesAboveEu,
        Claim::SpeedGrowsWithRange,
        Claim::ResponsesGrowWithRange,
        Claim::EuHigherLevelsThanEbu,
        Claim::Proposition1,
        Claim::Proposition2,
        Claim::LiarsSlowTheSwarm,
        Claim::EavesdroppingSpreadsWrongKnowledge,
        Claim::TrustCutsWrongUpdates,
        Claim::OutcomeKeepsSpeedAtTenPercent,
        Claim::TrustFreeWithoutLiars,
        Claim::CorroborationCostsEuItsLead,
    ];

    /// A claim of this implementation's own studies, not of the paper.
    pub fn beyond_the_paper(self) -> bool {
        matches!(
            self,
            Claim::LiarsSlowTheSwarm
                | Claim::EavesdroppingSpreadsWrongKnowledge
                | Claim::TrustCutsWrongUpdates
                | Claim::OutcomeKeepsSpeedAtTenPercent
                | Claim::TrustFreeWithoutLiars
                | Claim::CorroborationCostsEuItsLead
        )
    }

    /// The grid keys its test reads (a study that lists it must vary them).
    pub fn needs(self) -> &'static [GridKey] {
        use crate::grid::key::*;
        match self {
            Claim::QraSlowest
            | Claim::IndirectFasterThanQru
            | Claim::EuAheadOfEbu
            | Claim::EqLowestForQra
            | Claim::EqOrderEbuQruEu
            | Claim::IndirectUpdatesAboveQru
            | Claim::IndirectHigherKnowledgeLevels
            | Claim::EbuQueriesAboveEu
            | Claim::EuHigherLevelsThanEbu
            | Claim::Proposition1
            | Claim::Proposition2 => &[MODALITY],
            Claim::EuAheadAtLowRangeSimilarAtHigh
            | Claim::EbuQueryUpdatesAboveBufferAtLowRange
            | Claim::BufferUpdatesGrowWithRange
            | Claim::SpeedGrowsWithRange
            | Claim::ResponsesGrowWithRange => &[MODALITY, COMM_RANGE],
            Claim::UpdatesLinearInOpportunities | Claim::LevelsGrowWithOpportunities => &[TARGETS_EACH],
            Claim::EuQueryShareHalf | Claim::IndirectMoreUpdatesAtFewOpportunities => &[MODALITY, TARGETS_EACH],
            Claim::LongerTmMovesUpdatesToBuffer
            | Claim::BufferTotalUpdatesConstant
            | Claim::LongerTmSpeedsEbu
            | Claim::LongerTmFewerQueries
            | Claim::BufferLevelsUnchanged => &[BUFFER_TTL],
            Claim::LiarsSlowTheSwarm
            | Claim::EavesdroppingSpreadsWrongKnowledge
            | Claim::TrustCutsWrongUpdates
            | Claim::OutcomeKeepsSpeedAtTenPercent
            | Claim::TrustFreeWithoutLiars
            | Claim::CorroborationCostsEuItsLead => &[MODALITY, TRUST, LIARS],
        }
    }

    /// A short title.
    pub fn title(self) -> &'static str {
        match self {
            Claim::QraSlowest => "QRA is the slowest to collect the targets",
            Claim::IndirectFasterThanQru => "EU and EBU collect faster than QRU",
            Claim::EuAheadOfEbu => "EU is slightly ahead of EBU",
            Claim::EqLowestForQra => "EQ% is lowest for QRA",
            Claim::EqOrderEbuQruEu => "EQ% increases in the order EBU, QRU, EU",
            Claim::IndirectUpdatesAboveQru => "EU and EBU make more updates than QRU",
            Claim::EuAheadAtLowRangeSimilarAtHigh => "EU ahead of EBU at low range, similar at large range",
            Claim::EbuQueryUpdatesAboveBufferAtLowRange => "EBU(Q) above EBU's buffer updates at low range",
            Claim::BufferUpdatesGrowWithRange => "EBU's buffer updates grow with the range",
            Claim::UpdatesLinearInOpportunities => "Updates grow linearly with opportunities",
            Claim::EuQueryShareHalf => "EU(Q) and EBU(Q) are about 50% of their updates at high opportunities",
            Claim::IndirectMoreUpdatesAtFewOpportunities => "With few opportunities EU and EBU update more than QRU",
            Claim::LevelsGrowWithOpportunities => "Knowledge levels grow with opportunities",
            Claim::IndirectHigherKnowledgeLevels => "EU and EBU reach higher knowledge levels than QRU",
            Claim::LongerTmMovesUpdatesToBuffer => "Longer t_m moves updates from queries to the buffer",
            Claim::BufferTotalUpdatesConstant => "t_m does not change the total updates",
            Claim::LongerTmSpeedsEbu => "Longer t_m speeds EBU up",
            Claim::LongerTmFewerQueries => "Longer t_m means fewer direct queries",
            Claim::BufferLevelsUnchanged => "t_m does not change the knowledge levels",
            Claim::EbuQueriesAboveEu => "EBU queries more than EU",
            Claim::SpeedGrowsWithRange => "Every modality that updates collects faster with a longer range",
            Claim::ResponsesGrowWithRange => "QRA's effective queries and QRU's EQ% grow with the range",
            Claim::EuHigherLevelsThanEbu => "EU's robots reach higher knowledge levels than EBU's",
            Claim::Proposition1 => "Proposition 1: n_q(QRA) > n_q(QRU) ≥ n_q(EU), n_q(EBU)",
            Claim::Proposition2 => "Proposition 2: n_u(EBU) ≤ n_u(EU)",
            Claim::LiarsSlowTheSwarm => "Without trust, liars slow every modality",
            Claim::EavesdroppingSpreadsWrongKnowledge => {
                "Without trust, eavesdropping spreads wrong knowledge further than querying"
            }
            Claim::TrustCutsWrongUpdates => "Every trust model cuts the wrong updates at 10% liars",
            Claim::OutcomeKeepsSpeedAtTenPercent => {
                "Outcome verification keeps 90% of the honest swarm's speed at 10% liars"
            }
            Claim::TrustFreeWithoutLiars => "Without liars, every trust model keeps 90% of the speed of no trust",
            Claim::CorroborationCostsEuItsLead => "Corroboration costs EU its speed advantage over QRU",
        }
    }

    /// The paper's own words.
    pub fn quote(self) -> &'static str {
        match self {
            Claim::QraSlowest => "among all modalities, the query-response-action (QRA) strategy takes the most time to collect targets compared to other modalities",
            Claim::IndirectFasterThanQru => "the indirect transfer modalities EU and EBU outperformed the direct transfer modality QRU significantly",
            Claim::EuAheadOfEbu => "Within the indirect transfer modalities, the EU group demonstrated a marginally faster collection rate since knowledge updates occur immediately, unlike the EBU group.",
            Claim::EqLowestForQra => "Across all communication ranges, the groups employing the QRA modality exhibited the lowest EQ%",
            Claim::EqOrderEbuQruEu => "Subsequently, the effectiveness of queries increased in the order EBU, QRU, and EU, respectively.",
            Claim::IndirectUpdatesAboveQru => "in both types of updates in EU (EU(Q) and EU) and EBU (EBU(Q) and EBU), while the percentage of effective queries dropped, the updates remained significantly higher compared to the QRU alone",
            Claim::EuAheadAtLowRangeSimilarAtHigh => "the EU outperformed EBU slightly at lower communication ranges; however, both modalities displayed similar trends at larger range values",
            Claim::EbuQueryUpdatesAboveBufferAtLowRange => "the number of updates for EBU groups through the querying process (EBU(Q)) was higher at lower communication ranges",
            Claim::BufferUpdatesGrowWithRange => "updates utilizing knowledge from message buffers (EBU) increased as the communication range expanded",
            Claim::UpdatesLinearInOpportunities => "Across all modalities, the cumulative number of updates shows a linear increase with growing opportunities.",
            Claim::EuQueryShareHalf => "In situations with higher opportunities, updates through the query process EU(Q) and EBU(Q) closely paralleled the number of updates achieved through eavesdropping [...] updates through direct queries, i.e., EU(Q) process, account for 50% of the total number.",
            Claim::IndirectMoreUpdatesAtFewOpportunities => "when presented with fewer opportunities, indirect modalities demonstrated more cumulative updates than groups relying solely on the query process",
            Claim::LevelsGrowWithOpportunities => "In all three modalities compared, the number of robots with higher levels of knowledge increased with the number of opportunities",
            Claim::IndirectHigherKnowledgeLevels => "the indirect transfer modalities showed more number transitioning compared to the QRU (direct transfer) modality",
            Claim::LongerTmMovesUpdatesToBuffer => "As the memory duration increased, the number of knowledge updates through buffer transfer (EBU Only) increased while the direct transfer (QRU) dropped.",
            Claim::BufferTotalUpdatesConstant => "However, there was no significant variation in the total number of updates observed",
            Claim::LongerTmSpeedsEbu => "Hence, a higher memory duration improves the performance of the EBU group.",
            Claim::LongerTmFewerQueries => "The increase in EBU updates and reduction in direct queries proportionally enhanced the target collection performance in the EBU modality.",
            Claim::BufferLevelsUnchanged => "the counts of robots at different knowledge levels at the end of trials (averaged) remained unchanged with increasing memory duration",
            Claim::EbuQueriesAboveEu => "This process results in repeated queries for conditions beyond t_m for messages that were initially acquired through eavesdropping, as opposed to the EU modality, where updates are instantaneous.",
            Claim::SpeedGrowsWithRange => "The target retrieval rate analysis depicted in Fig. 6 clearly demonstrates a significant improvement in performance for all modalities incorporating the update process.",
            Claim::ResponsesGrowWithRange => "As the communication range expanded, the number of effective queries (those that received a response) also increased [...] In contrast, the response rate in QRU groups improved as the communication range increased.",
            Claim::EuHigherLevelsThanEbu => "Also, the relatively higher knowledge levels in EU are due to the frequent and immediate knowledge updates obtained through eavesdropping compared to EBU.",
            Claim::Proposition1 => "In an MRS group of size P, the number of cumulative queries is greater in direct transfer modalities than in indirect transfer modalities. (n_q(G_QRA/QRU) ≥ n_q(G_EU/EBU); tested here also: n_q(QRA) > n_q(QRU))",
            Claim::Proposition2 => "In an indirect knowledge transfer, the number of updates in eavesdrop-buffer-update is never greater than that of the eavesdrop-update modality.",
            Claim::LiarsSlowTheSwarm => "Beyond the paper, written before the run: with no trust model, a swarm with 20% liars collects more slowly than one with none, under QRU, EU and EBU.",
            Claim::EavesdroppingSpreadsWrongKnowledge => "Beyond the paper, written before the run: with no trust model and liars present, EU and EBU robots merge more wrong subtrees than QRU robots (a robot that learns every answer in range also learns every wrong one).",
            Claim::TrustCutsWrongUpdates => "Beyond the paper, written before the run: at 10% liars, each of outcome, reputation and corroborate makes fewer wrong updates than no trust model, under every modality.",
            Claim::OutcomeKeepsSpeedAtTenPercent => "Beyond the paper, written before the run: with outcome verification, a swarm with 10% liars keeps at least 90% of the speed of a swarm with no liars and no trust model.",
            Claim::TrustFreeWithoutLiars => "Beyond the paper, written before the run: with no liars, each trust model keeps at least 90% of the speed of no trust model (a trust model costs little when no one lies).",
            Claim::CorroborationCostsEuItsLead => "Beyond the paper, written before the run: with no liars, EU collects faster than QRU without trust, and no faster than QRU under corroboration (waiting for a second sender takes away what eavesdropping gains).",
        }
    }

    /// Where the paper says it: section and paragraph of the results (§5,
    /// counting the paragraphs of each subsection's text from 1), or the
    /// proposition of §3 that §5 validates.
    pub fn place(self) -> &'static str {
        match self {
            Claim::QraSlowest => "§5.1 ¶2",
            Claim::IndirectFasterThanQru => "§5.1 ¶2",
            Claim::EuAheadOfEbu => "§5.1 ¶2",
            Claim::EbuQueriesAboveEu => "§5.1 ¶3",
            Claim::SpeedGrowsWithRange => "§5.2 ¶2",
            Claim::EuAheadAtLowRangeSimilarAtHigh => "§5.2 ¶2",
            Claim::EqLowestForQra => "§5.2 ¶3",
            Claim::EqOrderEbuQruEu => "§5.2 ¶3",
            Claim::ResponsesGrowWithRange => "§5.2 ¶4",
            Claim::EbuQueryUpdatesAboveBufferAtLowRange => "§5.2 ¶5",
            Claim::BufferUpdatesGrowWithRange => "§5.2 ¶5",
            Claim::IndirectUpdatesAboveQru => "§5.2 ¶6",
            Claim::UpdatesLinearInOpportunities => "§5.3 ¶3",
            Claim::EuQueryShareHalf => "§5.3 ¶3",
            Claim::IndirectMoreUpdatesAtFewOpportunities => "§5.3 ¶3",
            Claim::LevelsGrowWithOpportunities => "§5.3 ¶4",
            Claim::IndirectHigherKnowledgeLevels => "§5.3 ¶4; §6 ¶2",
            Claim::EuHigherLevelsThanEbu => "§5.3 ¶4",
            Claim::LongerTmMovesUpdatesToBuffer => "§5.4 ¶2",
            Claim::BufferTotalUpdatesConstant => "§5.4 ¶2",
            Claim::LongerTmSpeedsEbu => "§5.4 ¶3",
            Claim::LongerTmFewerQueries => "§5.4 ¶3",
            Claim::BufferLevelsUnchanged => "§5.4 ¶4",
            Claim::Proposition1 => "Proposition 1 (§3), validated in §5.1 ¶2",
            Claim::Proposition2 => "Proposition 2 (§3), validated in §5.2 ¶6; §6 ¶1-2",
            Claim::LiarsSlowTheSwarm
            | Claim::EavesdroppingSpreadsWrongKnowledge
            | Claim::TrustCutsWrongUpdates
            | Claim::OutcomeKeepsSpeedAtTenPercent
            | Claim::TrustFreeWithoutLiars
            | Claim::CorroborationCostsEuItsLead => {
                "beyond the paper (§6: \"we plan to investigate the effect of trust\")"
            }
        }
    }
}

/// The sentences of sections 5 and 6 that say something about the results
/// and are not a claim above: where, the words, and why they are not tested.
pub const UNTESTED: &[(&str, &str, &str)] = &[
    ("§5 ¶1", "we did not introduce obstacles, as their presence did not significantly impact the relative performance of different modalities", "testable (scenarios take obstacles), but no study of the paper has obstacles, so none here does; a study of its own would be needed"),
    ("§5.1 ¶2", "This increased duration primarily stems from the repetition of queries when encountering identical condition sequences", "a cause; its measurable part, QRA querying more than QRU, is the first part of Proposition 1"),
    ("§5.1 ¶2", "This can be attributed to the fact that robot groups following the QRU process often pause when querying about unknown targets", "a cause; pausing is not measured apart from its effect on speed"),
    ("§5.2 ¶2", "This can be explained by the delays caused by repeated queries at lower communication ranges following the message discard in the EBU modality", "a cause; its measurable part is \"EBU queries more than EU\""),
    ("§5.2 ¶4", "With the addition of updates to the query-response strategy, the number of effective queries increased since more robots had access to the information being requested", "QRU's EQ% above QRA's is \"EQ% is lowest for QRA\"; the reason is not separable"),
    ("§5.2 ¶5", "A lower EQ% observed in EBU groups can be attributed to the fact that eavesdropped messages stored in the buffer are not immediately used", "a cause; the fact is tested by the EQ% order claim"),
    ("§5.2 ¶5", "Nevertheless, updates remained relatively stable at higher communication ranges, as the majority of the configuration space and the robots are covered in this range (around 700 units).", "\"relatively stable\" names no margin; what a range covers is measured instead: the comm_range study's `coverage` (the share of robot pairs within range, from the positions the world knows) per range, and comm_range_half reruns the study in an arena of half the size"),
    ("§5.2 ¶6", "On the contrary, the EU modality groups, compared to EBU groups, update the knowledge base faster in response to any immediate requests by other agents.", "\"faster\" is a rate over time; its measurable part, EU updating more than EBU at every range, is Proposition 2"),
    ("§5.2 ¶6", "while the percentage of effective queries dropped, the updates remained significantly higher compared to the QRU alone", "ambiguous: EQ% dropping with the range, or EU's and EBU's EQ% below QRU's; the second is the opposite of the EQ% order claim (§5.2 ¶3), whose parts test it (QRU above EU from range 500 up); the updates are \"EU and EBU make more updates than QRU\""),
    ("§5.2 ¶6", "The number of effective queries increased till they saturated, similar to the number of knowledge updates by the exclusive EU process", "saturation is not defined; the rise with range is tested for QRA and QRU"),
    ("§5.3 ¶3", "Although the EU outperformed EBU, when memory constraints are imposed, EBU groups effectively convert information from messages into knowledge based on necessity", "no study imposes memory constraints; EBU's fewer updates are Proposition 2"),
    ("§5.4 ¶1", "it demonstrates advantages in the scenarios when the robots are imposed with memory constraints and dynamic environments", "no study has either"),
    ("§5.4 ¶2", "which also validates the previous study on opportunities affecting the updates or the average number of cumulative updates being constant for a fixed number of opportunities", "a restatement of \"t_m does not change the total updates\", tested"),
    ("§5.4 ¶3", "The increase in EBU updates and reduction in direct queries proportionally enhanced the target collection performance", "a cause (\"proportionally enhanced\"); its measurable parts are tested: fewer queries (\"Longer t_m means fewer direct queries\"), more buffer updates and a faster EBU"),
    ("§5.4 ¶3", "However, this may be significantly affected in dynamic environments with changing opportunities, target ratios, and compositions.", "a conjecture about environments no study has"),
    ("§5.4 ¶4", "This contrasts the knowledge level changes observed in the EU groups [...] This also supports the argument that the EBU groups adapt to the need for knowledge updates", "a comparison across two studies of different designs (t_m against opportunities) and an interpretation"),
    ("§6 ¶2", "This is primarily due to the fewer updates made to the knowledge represented in behavior trees.", "a cause, and ambiguous: against QRU it reverses \"EU and EBU make more updates than QRU\" (§5.2), against EU it is Proposition 2"),
];
