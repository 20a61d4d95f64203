//! The claims of the paper's section 5 that a study can name, with their
//! titles and the paper's own words. How each is tested is in `report`.

use serde::Deserialize;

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
    /// About half of EU's updates come from queries.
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
    /// t_m leaves knowledge levels unchanged.
    BufferLevelsUnchanged,
    /// n_q(QRA) > n_q(QRU) ≥ n_q(EU or EBU).
    Proposition1,
    /// n_u(EBU) ≤ n_u(EU).
    Proposition2,
}

impl Claim {
    /// Every claim, in report order.
    pub const ALL: [Claim; 20] = [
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
        Claim::BufferLevelsUnchanged,
        Claim::Proposition1,
        Claim::Proposition2,
    ];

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
            Claim::EuQueryShareHalf => "EU(Q) is about 50% of EU's updates at high opportunities",
            Claim::IndirectMoreUpdatesAtFewOpportunities => "With few opportunities EU and EBU update more than QRU",
            Claim::LevelsGrowWithOpportunities => "Knowledge levels grow with opportunities",
            Claim::IndirectHigherKnowledgeLevels => "EU and EBU reach higher knowledge levels than QRU",
            Claim::LongerTmMovesUpdatesToBuffer => "Longer t_m moves updates from queries to the buffer",
            Claim::BufferTotalUpdatesConstant => "t_m does not change the total updates",
            Claim::LongerTmSpeedsEbu => "Longer t_m speeds EBU up",
            Claim::BufferLevelsUnchanged => "t_m does not change the knowledge levels",
            Claim::Proposition1 => "Proposition 1: n_q(QRA) > n_q(QRU) ≥ n_q(EU), n_q(EBU)",
            Claim::Proposition2 => "Proposition 2: n_u(EBU) ≤ n_u(EU)",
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
            Claim::BufferLevelsUnchanged => "the counts of robots at different knowledge levels at the end of trials (averaged) remained unchanged with increasing memory duration",
            Claim::Proposition1 => "In an MRS group of size P, the number of cumulative queries is greater in direct transfer modalities than in indirect transfer modalities. (n_q(G_QRA/QRU) ≥ n_q(G_EU/EBU); tested here also: n_q(QRA) > n_q(QRU))",
            Claim::Proposition2 => "In an indirect knowledge transfer, the number of updates in eavesdrop-buffer-update is never greater than that of the eavesdrop-update modality.",
        }
    }
}
