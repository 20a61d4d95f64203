//! The Markdown report: every claim of the paper's section 5 that a study can
//! test, with the paper's sentence, the measured numbers (mean ± 95% CI over
//! trials) and a verdict from a statistical test on the per-trial values.
//!
//! Verdicts: a claim **holds** when every comparison it makes is significant
//! in the claimed direction, is **contradicted** when any is significant
//! against it, and is **not significant** otherwise. Orders use Welch's
//! t-test (paired when both values come from the same trials); "at least"
//! adds a non-inferiority test; "no difference" is an equivalence test
//! (TOST); trends test the slope fitted to every trial. Every p-value of a
//! report is one family, adjusted by Holm–Bonferroni, at α = 0.05. The margin
//! of equivalence and non-inferiority is 10% of the mean of the two groups
//! (10 points for a share).

pub use crate::claims::Claim;
use crate::stats::{estimate, holm, linear_fit, slope_test, Diff, Estimate};
use crate::study::{Point, StudyResult};
use std::fmt::Write;

/// The family-wise error rate of a report.
pub const ALPHA: f64 = 0.05;
/// Equivalence and non-inferiority margin, relative to the groups' mean.
pub const MARGIN: f64 = 0.10;
/// Equivalence margin of a share (absolute).
pub const SHARE_MARGIN: f64 = 0.10;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
/// What the data say about a claim.
pub enum Verdict {
    /// Significant in the claimed direction.
    Holds,
    /// Significant against it.
    Contradicted,
    /// Neither.
    NotSignificant,
}

impl Verdict {
    /// The verdict as the report writes it.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "**holds**",
            Verdict::Contradicted => "**contradicted**",
            Verdict::NotSignificant => "**not significant**",
        }
    }
    /// All of them: contradicted if any is, holds only if all do.
    pub fn all(vs: &[Verdict]) -> Verdict {
        if vs.contains(&Verdict::Contradicted) {
            Verdict::Contradicted
        } else if vs.is_empty() || vs.contains(&Verdict::NotSignificant) {
            Verdict::NotSignificant
        } else {
            Verdict::Holds
        }
    }
}

/// What one comparison asserts about a - b (or a slope).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Assert {
    /// a > b.
    Greater,
    /// a ≥ b: not below by the margin, and not significantly below.
    AtLeast,
    /// a = b within the margin.
    Same,
    /// The mean of a equals this value within `SHARE_MARGIN`.
    Near(f64),
    /// A positive slope.
    Rising,
    /// A positive slope, and the means on a line (R² ≥ 0.9).
    Linear,
}

/// One comparison of a claim, with its raw and adjusted p-values.
#[derive(Clone, Debug)]
pub struct Test {
    /// Where it was measured (the other grid keys).
    pub context: String,
    /// What is compared.
    pub label: String,
    /// What the claim says of it.
    pub assert: Assert,
    /// a - b (or the slope).
    pub diff: f64,
    /// The equivalence or non-inferiority margin.
    pub margin: f64,
    /// The p of a difference (two-sided), and for AtLeast/Same/Near the p of
    /// non-inferiority/equivalence.
    pub p: Vec<f64>,
    /// The p-values after Holm–Bonferroni, in `p`'s order.
    pub adj: Vec<f64>,
    /// R² of the means (Linear).
    pub r2: f64,
    /// Means shown beside the test.
    pub shown: String,
}

impl Test {
    fn new(context: String, label: String, assert: Assert, d: Option<Diff>, margin: f64, shown: String) -> Test {
        let (diff, p) = match d {
            None => (f64::NAN, vec![1.0]),
            Some(d) => {
                let mut p = vec![d.p_two_sided()];
                match assert {
                    Assert::AtLeast => p.push(d.p_not_below(margin)),
                    Assert::Same | Assert::Near(_) => p.push(d.p_equivalent(margin)),
                    _ => {}
                }
                (d.d, p)
            }
        };
        let adj = p.clone();
        Test { context, label, assert, diff, margin, p, adj, r2: f64::NAN, shown }
    }

    /// The verdict of this comparison, from its adjusted p-values.
    pub fn verdict(&self) -> Verdict {
        let sig = |i: usize| self.adj.get(i).is_some_and(|p| *p < ALPHA);
        match self.assert {
            Assert::Greater | Assert::Rising => match (sig(0), self.diff > 0.0) {
                (true, true) => Verdict::Holds,
                (true, false) => Verdict::Contradicted,
                _ => Verdict::NotSignificant,
            },
            Assert::Linear => {
                if sig(0) && self.diff < 0.0 || self.r2 < 0.7 {
                    Verdict::Contradicted
                } else if sig(0) && self.diff > 0.0 && self.r2 >= 0.9 {
                    Verdict::Holds
                } else {
                    Verdict::NotSignificant
                }
            }
            Assert::AtLeast => {
                if sig(0) && self.diff < 0.0 {
                    Verdict::Contradicted
                } else if sig(0) && self.diff > 0.0 || sig(1) {
                    Verdict::Holds
                } else {
                    Verdict::NotSignificant
                }
            }
            Assert::Same | Assert::Near(_) => {
                if sig(1) {
                    Verdict::Holds
                } else if sig(0) && self.diff.abs() > self.margin {
                    Verdict::Contradicted
                } else {
                    Verdict::NotSignificant
                }
            }
        }
    }

    fn p_text(&self) -> String {
        let f = |p: f64| if p < 1e-4 { "<0.0001".to_string() } else { format!("{p:.4}") };
        match self.assert {
            Assert::AtLeast => {
                format!("diff {} · non-inferior {}", f(self.adj[0]), f(*self.adj.get(1).unwrap_or(&1.0)))
            }
            Assert::Same | Assert::Near(_) => {
                format!("diff {} · equivalent {}", f(self.adj[0]), f(*self.adj.get(1).unwrap_or(&1.0)))
            }
            _ => f(self.adj[0]),
        }
    }
}

/// The comparisons of one claim in one study.
#[derive(Clone, Debug)]
pub struct Evaluated {
    /// Which claim.
    pub claim: Claim,
    /// The study it was tested in.
    pub study: String,
    /// How it was tested, in a sentence.
    pub intro: String,
    /// Its comparisons.
    pub tests: Vec<Test>,
}

impl Evaluated {
    /// Holds only if every comparison holds; contradicted if any is contradicted.
    pub fn verdict(&self) -> Verdict {
        Verdict::all(&self.tests.iter().map(Test::verdict).collect::<Vec<_>>())
    }
}

/// Adjust every p-value of these claims as one family (Holm–Bonferroni).
pub fn adjust(all: &mut [Evaluated]) {
    let ps: Vec<f64> = all.iter().flat_map(|e| e.tests.iter().flat_map(|t| t.p.iter().copied())).collect();
    let adj = holm(&ps);
    let mut i = 0;
    for e in all.iter_mut() {
        for t in &mut e.tests {
            for a in &mut t.adj {
                *a = adj[i];
                i += 1;
            }
        }
    }
}

const SPEED: &str = "collected_over_time";
const SPEED_TEXT: &str =
    "Speed: targets collected averaged over the ticks of the run (the area under the collection curve; higher is faster).";

fn e(x: Estimate) -> String {
    if x.mean.abs() >= 100.0 {
        format!("{:.0} ± {:.0}", x.mean, x.ci)
    } else if x.mean.abs() >= 1.0 {
        format!("{:.1} ± {:.1}", x.mean, x.ci)
    } else {
        format!("{:.3} ± {:.3}", x.mean, x.ci)
    }
}

/// Grid points grouped by every key but `key`: the contexts a comparison runs in.
fn contexts(r: &StudyResult, key: &str) -> Vec<Point> {
    let mut v: Vec<Point> = vec![];
    for p in &r.points {
        let c = Point(p.0.iter().filter(|(k, _)| k != key).cloned().collect());
        if !v.contains(&c) {
            v.push(c);
        }
    }
    v
}

fn at(r: &StudyResult, ctx: &Point, key: &str, val: &str) -> Option<usize> {
    let mut want: Vec<(&str, &str)> = ctx.0.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    want.push((key, val));
    r.find(&want)
}

fn ctx_name(c: &Point) -> String {
    let parts: Vec<String> = c.0.iter().filter(|(k, _)| k != "model").map(|(k, v)| format!("{k}={v}")).collect();
    if parts.is_empty() {
        "all".into()
    } else {
        parts.join(", ")
    }
}

fn num(p: &Point, k: &str) -> Option<f64> {
    p.get(k).and_then(|v| v.parse().ok())
}

fn margin_of(a: &[f64], b: &[f64]) -> f64 {
    MARGIN * (estimate(a).mean.abs() + estimate(b).mean.abs()) / 2.0
}

/// Compare a metric between modalities (a vs b) in every context that `keep` accepts.
fn modalities(
    r: &StudyResult,
    m: &str,
    pairs: &[(&str, &str, Assert)],
    keep: impl Fn(&Point) -> bool,
    out: &mut Vec<Test>,
) {
    for c in contexts(r, "modality").into_iter().filter(|c| keep(c)) {
        for (a, b, assert) in pairs {
            let (Some(pa), Some(pb)) = (at(r, &c, "modality", a), at(r, &c, "modality", b)) else { continue };
            let (xa, xb) = (r.values(pa, m), r.values(pb, m));
            let shown = format!("{a} {} · {b} {}", e(estimate(&xa)), e(estimate(&xb)));
            let op = match assert {
                Assert::Greater => ">",
                Assert::AtLeast => "≥",
                _ => "≈",
            };
            let margin = margin_of(&xa, &xb);
            out.push(Test::new(
                ctx_name(&c),
                format!("{m}: {a} {op} {b}"),
                *assert,
                Diff::welch(&xa, &xb),
                margin,
                shown,
            ));
        }
    }
}

/// Two metrics of the same trials (paired), per context.
fn within(r: &StudyResult, a: &str, b: &str, keep: impl Fn(&Point) -> bool, out: &mut Vec<Test>) {
    for (i, p) in r.points.iter().enumerate().filter(|(_, p)| keep(p)) {
        let (xa, xb) = (r.values(i, a), r.values(i, b));
        let shown = format!("{a} {} · {b} {}", e(estimate(&xa)), e(estimate(&xb)));
        out.push(Test::new(ctx_name(p), format!("{a} > {b}"), Assert::Greater, Diff::paired(&xa, &xb), 0.0, shown));
    }
}

/// The points of context `c` along a numeric grid key: (value, point), by value.
fn along(r: &StudyResult, c: &Point, key: &str) -> Vec<(f64, usize)> {
    let mut pts: Vec<(f64, usize)> = r
        .points
        .iter()
        .enumerate()
        .filter(|(_, p)| c.0.iter().all(|(k, v)| p.get(k) == Some(v)))
        .filter_map(|(i, p)| num(p, key).map(|x| (x, i)))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts
}

/// The slope of a metric against a numeric grid key, fitted to every trial, per context.
fn trend(r: &StudyResult, key: &str, m: &str, assert: Assert, keep: impl Fn(&Point) -> bool, out: &mut Vec<Test>) {
    for c in contexts(r, key).into_iter().filter(|c| keep(c)) {
        let pts = along(r, &c, key);
        if pts.len() < 2 {
            continue;
        }
        let (mut xs, mut ys) = (vec![], vec![]);
        let mut means = vec![];
        let mut series = vec![];
        for (x, i) in &pts {
            let v = r.values(*i, m);
            let est = estimate(&v);
            means.push(est.mean);
            series.push(format!("{x}: {}", e(est)));
            xs.extend(std::iter::repeat_n(*x, v.len()));
            ys.extend(v);
        }
        let (_, _, r2) = linear_fit(&pts.iter().map(|p| p.0).collect::<Vec<_>>(), &means);
        let s = slope_test(&xs, &ys);
        let mut t = Test::new(
            ctx_name(&c),
            format!("{m} against {key}: slope {:.4}", s.map_or(f64::NAN, |s| s.0)),
            assert,
            None,
            0.0,
            series.join("; "),
        );
        if let Some((slope, p)) = s {
            t.diff = slope;
            t.p = vec![p];
            t.adj = vec![p];
        }
        t.r2 = r2;
        if assert == Assert::Linear {
            t.label.push_str(&format!(", R² of the means {r2:.3}"));
        }
        out.push(t);
    }
}

/// The lowest against the highest value of a numeric grid key, per context.
fn ends(r: &StudyResult, key: &str, m: &str, assert: Assert, high_first: bool, out: &mut Vec<Test>) {
    for c in contexts(r, key) {
        let pts = along(r, &c, key);
        let (Some(lo), Some(hi)) = (pts.first(), pts.last()) else { continue };
        if lo.1 == hi.1 {
            continue;
        }
        let (xl, xh) = (r.values(lo.1, m), r.values(hi.1, m));
        let shown = format!("{key}={}: {} · {key}={}: {}", lo.0, e(estimate(&xl)), hi.0, e(estimate(&xh)));
        let ((a, b), (na, nb)) = if high_first { ((&xh, &xl), (hi.0, lo.0)) } else { ((&xl, &xh), (lo.0, hi.0)) };
        let op = match assert {
            Assert::Same => "≈",
            _ => ">",
        };
        let label = format!("{m}: {key}={na} {op} {key}={nb}");
        out.push(Test::new(ctx_name(&c), label, assert, Diff::welch(a, b), margin_of(a, b), shown));
    }
}

fn range_le(p: &Point, v: f64) -> bool {
    num(p, "comm_range").is_some_and(|r| r <= v)
}

fn range_ge(p: &Point, v: f64) -> bool {
    num(p, "comm_range").is_some_and(|r| r >= v)
}

fn is(p: &Point, k: &str, v: &str) -> bool {
    p.get(k).is_none_or(|x| x == v)
}

/// The comparisons one claim makes on one study's results.
pub fn evaluate(r: &StudyResult, c: Claim) -> Evaluated {
    use Assert::*;
    let mut t = vec![];
    let all = |_: &Point| true;
    let intro = match c {
        Claim::QraSlowest => {
            modalities(
                r,
                SPEED,
                &[("QRU", "QRA", Greater), ("EU", "QRA", Greater), ("EBU", "QRA", Greater)],
                all,
                &mut t,
            );
            SPEED_TEXT
        }
        Claim::IndirectFasterThanQru => {
            modalities(r, SPEED, &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], all, &mut t);
            SPEED_TEXT
        }
        Claim::EuAheadOfEbu => {
            modalities(r, SPEED, &[("EU", "EBU", Greater)], all, &mut t);
            SPEED_TEXT
        }
        Claim::EqLowestForQra => {
            let pairs = [("QRU", "QRA", Greater), ("EU", "QRA", Greater), ("EBU", "QRA", Greater)];
            modalities(r, "eq_percent", &pairs, all, &mut t);
            "EQ%: queries that got at least one response, in %."
        }
        Claim::EqOrderEbuQruEu => {
            modalities(r, "eq_percent", &[("QRU", "EBU", Greater), ("EU", "QRU", Greater)], all, &mut t);
            "EQ% at every range."
        }
        Claim::IndirectUpdatesAboveQru => {
            modalities(r, "updates_total", &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], all, &mut t);
            "All updates (query, eavesdrop and buffer), at every range."
        }
        Claim::EuAheadAtLowRangeSimilarAtHigh => {
            modalities(r, SPEED, &[("EU", "EBU", Greater)], |p| range_le(p, 200.0), &mut t);
            modalities(r, SPEED, &[("EU", "EBU", Same)], |p| range_ge(p, 800.0), &mut t);
            "Speed, EU > EBU at ranges ≤ 200 and EU ≈ EBU at ranges ≥ 800."
        }
        Claim::EbuQueryUpdatesAboveBufferAtLowRange => {
            within(r, "updates_query", "updates_buffer", |p| is(p, "modality", "EBU") && range_le(p, 200.0), &mut t);
            "EBU, same trials (paired): updates from queries against updates from the buffer, at ranges ≤ 200."
        }
        Claim::BufferUpdatesGrowWithRange => {
            trend(r, "comm_range", "updates_buffer", Rising, |p| is(p, "modality", "EBU"), &mut t);
            "EBU's buffer updates against the range, a line fitted to every trial."
        }
        Claim::UpdatesLinearInOpportunities => {
            trend(r, "targets.each", "updates_total", Linear, all, &mut t);
            "All updates against targets per colour. Holds: slope significantly positive and the means on a line (R² ≥ 0.9); contradicted: slope significantly negative or R² < 0.7. Updates cannot exceed (robots without prior knowledge) × 4 colours, so saturation bends the line."
        }
        Claim::EuQueryShareHalf => {
            for (i, p) in r.points.iter().enumerate() {
                if !is(p, "modality", "EU") || num(p, "targets.each").is_none_or(|n| n < 50.0) {
                    continue;
                }
                let xs = r.values(i, "share_query");
                let shown = format!("EU(Q) share {}", e(estimate(&xs)));
                let d = Diff::one_sample(&xs, 0.5);
                t.push(Test::new(ctx_name(p), "share_query ≈ 0.5".into(), Near(0.5), d, SHARE_MARGIN, shown));
            }
            "EU: updates from queries over all updates, at 50 and more targets per colour; equivalent to 0.5 within ±0.1."
        }
        Claim::IndirectMoreUpdatesAtFewOpportunities => {
            let few = |p: &Point| num(p, "targets.each").is_some_and(|n| n <= 10.0);
            modalities(r, "updates_total", &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], few, &mut t);
            "All updates at the fewest targets (10 per colour)."
        }
        Claim::LevelsGrowWithOpportunities => {
            trend(r, "targets.each", "mean_level", Rising, all, &mut t);
            "Mean knowledge level of the robots (colours known, 0..4) against targets per colour."
        }
        Claim::IndirectHigherKnowledgeLevels => {
            modalities(r, "mean_level", &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], all, &mut t);
            "Mean knowledge level of the robots (colours known, 0..4) at the end."
        }
        Claim::LongerTmMovesUpdatesToBuffer => {
            ends(r, "buffer_ttl", "updates_buffer", Greater, true, &mut t);
            ends(r, "buffer_ttl", "updates_query", Greater, false, &mut t);
            "Shortest against longest t_m: buffer updates rise, query updates fall."
        }
        Claim::BufferTotalUpdatesConstant => {
            ends(r, "buffer_ttl", "updates_total", Same, false, &mut t);
            "All updates, shortest against longest t_m, equivalent within 10%."
        }
        Claim::LongerTmSpeedsEbu => {
            ends(r, "buffer_ttl", SPEED, Greater, true, &mut t);
            SPEED_TEXT
        }
        Claim::BufferLevelsUnchanged => {
            ends(r, "buffer_ttl", "mean_level", Same, false, &mut t);
            "Mean knowledge level, shortest against longest t_m, equivalent within 10%."
        }
        Claim::Proposition1 => {
            let pairs = [
                ("QRA", "QRU", Greater),
                ("QRU", "EU", AtLeast),
                ("QRU", "EBU", AtLeast),
                ("QRA", "EU", AtLeast),
                ("QRA", "EBU", AtLeast),
            ];
            modalities(r, "queries", &pairs, all, &mut t);
            "Cumulative queries."
        }
        Claim::Proposition2 => {
            modalities(r, "updates_total", &[("EU", "EBU", AtLeast)], all, &mut t);
            // Eavesdrop-derived updates: EU merges at once, EBU from its buffer.
            for ctx in contexts(r, "modality") {
                let (Some(eu), Some(ebu)) = (at(r, &ctx, "modality", "EU"), at(r, &ctx, "modality", "EBU")) else {
                    continue;
                };
                let (a, b) = (r.values(eu, "updates_eavesdrop"), r.values(ebu, "updates_buffer"));
                let shown = format!("EU eavesdrop {} · EBU buffer {}", e(estimate(&a)), e(estimate(&b)));
                let label = "eavesdrop-derived updates: EU ≥ EBU".to_string();
                t.push(Test::new(ctx_name(&ctx), label, AtLeast, Diff::welch(&a, &b), margin_of(&a, &b), shown));
            }
            "All updates, and updates derived from eavesdropping (EU's eavesdrop updates, EBU's buffer updates)."
        }
    };
    Evaluated { claim: c, study: r.study.name.clone(), intro: intro.to_string(), tests: t }
}

fn section(ev: &Evaluated) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### {}\n\n> {}\n\n{}\n", ev.claim.title(), ev.claim.quote(), ev.intro);
    if ev.tests.is_empty() {
        let _ = writeln!(s, "This study has no grid point this claim can be tested on.\n");
    } else {
        let _ = writeln!(s, "| context | comparison | values | p (Holm) | verdict |\n|---|---|---|---|---|");
        for t in &ev.tests {
            let _ =
                writeln!(s, "| {} | {} | {} | {} | {} |", t.context, t.label, t.shown, t.p_text(), t.verdict().text());
        }
    }
    let _ = writeln!(s, "\nVerdict: {}.", ev.verdict().text());
    s
}

const METHOD: &str = "Verdicts: **holds** when every comparison of the claim is significant in the claimed direction, **contradicted** when any is significant against it, **not significant** otherwise. Orders: Welch's t-test on the per-trial values (paired t-test when both values come from the same trials); \"at least\": also a non-inferiority test; \"no difference\": two one-sided tests (TOST) for equivalence; trends: the slope of a line fitted to every trial. Margins: 10% of the mean of the two groups (±0.1 for a share). Every p-value of this report is one family, adjusted by Holm–Bonferroni, at α = 0.05.";

/// The table of modelling choices: what each `[model]` key does, its
/// default, and the default's source.
pub const DIFFERENCES: &str = "\
## Modelling choices, their sources, and where this implementation differs

| choice | `[model]` key | default | alternative | source of the default |
|---|---|---|---|---|
| who pays for answering | `responders` | `all`: every free knower in range answers and pauses | `first`: only the answer taken (lowest id) keeps its pause | the original release (the paper is silent) |
| how long a query can be answered | `query` | `once`: only in the tick after it is sent | `open`: repeated every tick for `query_wait` | the original release (the paper is silent) |
| a pending query when its answer arrives otherwise | `cancel_on_learn` | `false`: the querier waits it out | `true`: dropped at once | this implementation (the paper and the original are silent) |
| what QRA keeps of an answer | `qra` | `per_target`: the target asked about, then forgotten | `use_once`: kept until used once on any target of its colour | the paper (definition 5: \"immediately executed\") |
| who can eavesdrop | `eavesdrop` | `responder`: anyone in range of the responder | `both`: only robots that also heard the query | the original release; the proof of Proposition 1 assumes `both` |

Other differences:
- EBU has a real per-message timer t_m (definition 3); the original release had no EBU message timer.
- Received knowledge is parsed as data against the agent's registry (stringBT); the original compiled received text as C# at run time.
- After an unanswered query a robot leaves targets alone for the no-look window (otherwise it would re-query the same target at once, forever).
- An EBU robot buffers only knowledge it does not have; an identical s_q replaces the older message (its timer restarts).
- Collision avoidance holds one heading per episode (until the robot has moved clear); re-deciding every tick livelocked robots at the edge of the front sensors.
- Loss (0 in the paper's studies) drops all of one sender's messages of a tick for one hearer.
- Each study has its own seeds (`first_seed`), so a claim tested in several studies is tested on independent trials.
";

/// Every claim of these studies, adjusted as one family.
pub fn evaluate_all(rs: &[&StudyResult]) -> Vec<Evaluated> {
    let mut all: Vec<Evaluated> = rs.iter().flat_map(|r| r.study.claims.iter().map(|c| evaluate(r, *c))).collect();
    adjust(&mut all);
    all
}

fn header(rs: &[&StudyResult]) -> String {
    let mut s = String::new();
    let trials: usize = rs.iter().map(|r| r.trials.len()).sum();
    let failed: usize = rs.iter().map(|r| r.failures.len()).sum();
    let reused: usize = rs.iter().map(|r| r.reused).sum();
    let _ = writeln!(
        s,
        "{trials} trials ({failed} failed or missing; {} run now, {reused} reused from an earlier invocation).\n",
        trials - reused
    );
    for r in rs {
        for f in &r.failures {
            let _ = writeln!(s, "- {}: {f}", r.study.name);
        }
    }
    s
}

/// `report.md` of one study.
pub fn study_report(r: &StudyResult) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Study: {} — {}\n", r.study.name, r.study.title);
    s.push_str(&header(&[r]));
    let _ = writeln!(s, "{METHOD}\n");
    for ev in evaluate_all(&[r]) {
        s.push_str(&section(&ev));
        s.push('\n');
    }
    for p in &r.study.plot {
        let _ = writeln!(s, "![{}]({})\n", p.title, p.file);
    }
    s
}

/// `REPORT.md` of several studies: every claim, one Holm family, the command that made it.
pub fn combined(rs: &[StudyResult], command: &str) -> String {
    // A study of model variants has its own table (its report.md).
    let refs: Vec<&StudyResult> = rs.iter().filter(|r| r.study.variants.is_empty()).collect();
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction of the IKT-BT paper's section 5\n");
    let _ = writeln!(s, "Command: `{command}`\n");
    s.push_str(&header(&refs));
    let _ = writeln!(s, "{METHOD}\n");
    let all = evaluate_all(&refs);
    let _ = writeln!(s, "| study | claim | verdict |\n|---|---|---|");
    for ev in &all {
        let _ = writeln!(s, "| {} | {} | {} |", ev.study, ev.claim.title(), ev.verdict().text());
    }
    s.push('\n');
    for r in rs.iter().filter(|r| !r.study.variants.is_empty()) {
        let _ = writeln!(s, "Study {} compares model variants: see {}/report.md.\n", r.study.name, r.study.name);
    }
    for r in &refs {
        let _ = writeln!(s, "## {} — {}\n", r.study.name, r.study.title);
        for ev in all.iter().filter(|e| e.study == r.study.name) {
            s.push_str(&section(ev));
            s.push('\n');
        }
        for p in &r.study.plot {
            let _ = writeln!(s, "![{}]({}/{})\n", p.title, r.study.name, p.file);
        }
    }
    s.push_str(DIFFERENCES);
    s
}

/// The sensitivity table: every claim of the study under every model variant
/// (grid key `model`), one family of p-values for the whole table.
pub fn sensitivity(r: &StudyResult) -> String {
    let variants: Vec<String> = {
        let mut v: Vec<String> = vec![];
        for p in &r.points {
            if let Some(m) = p.get("model") {
                if !v.iter().any(|x| x == m) {
                    v.push(m.to_string());
                }
            }
        }
        v
    };
    let mut s = String::new();
    let _ = writeln!(s, "# Sensitivity: which claims depend on which modelling choice\n");
    s.push_str(&header(&[r]));
    let _ = writeln!(s, "Each column changes one `[model]` key from the defaults (first column). {METHOD}\n");
    let mut all = vec![];
    for v in &variants {
        let sub = r.only(&[("model", v.as_str())]);
        for c in &r.study.claims {
            let mut ev = evaluate(&sub, *c);
            ev.study = v.clone();
            all.push(ev);
        }
    }
    adjust(&mut all);
    let _ = writeln!(s, "| claim | {} |\n|---|{}", variants.join(" | "), "---|".repeat(variants.len()));
    for c in &r.study.claims {
        let cells: Vec<&str> = variants
            .iter()
            .map(|v| all.iter().find(|e| e.claim == *c && e.study == *v).map_or("", |e| e.verdict().text()))
            .collect();
        let _ = writeln!(s, "| {} | {} |", c.title(), cells.join(" | "));
    }
    s.push('\n');
    for v in &variants {
        let _ = writeln!(s, "## model: {v}\n");
        for ev in all.iter().filter(|e| e.study == *v) {
            s.push_str(&section(ev));
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_of(assert: Assert, a: &[f64], b: &[f64]) -> Test {
        let mut t = Test::new("c".into(), "l".into(), assert, Diff::welch(a, b), margin_of(a, b), String::new());
        t.adj = t.p.clone();
        t
    }

    const LOW: [f64; 8] = [10.0, 11.0, 9.0, 10.5, 9.5, 10.2, 9.8, 10.0];
    const HIGH: [f64; 8] = [20.0, 21.0, 19.0, 20.5, 19.5, 20.2, 19.8, 20.0];

    #[test]
    fn orders_hold_only_when_significant_in_their_direction() {
        assert_eq!(test_of(Assert::Greater, &HIGH, &LOW).verdict(), Verdict::Holds);
        assert_eq!(test_of(Assert::Greater, &LOW, &HIGH).verdict(), Verdict::Contradicted);
        let close: Vec<f64> = LOW.iter().rev().map(|x| x + 0.05).collect();
        assert_eq!(test_of(Assert::Greater, &close, &LOW).verdict(), Verdict::NotSignificant);
    }

    #[test]
    fn at_least_needs_non_inferiority_or_a_significant_excess() {
        assert_eq!(test_of(Assert::AtLeast, &HIGH, &LOW).verdict(), Verdict::Holds);
        assert_eq!(test_of(Assert::AtLeast, &LOW, &HIGH).verdict(), Verdict::Contradicted);
        // Equal means with little spread: non-inferior within 10%.
        assert_eq!(test_of(Assert::AtLeast, &LOW, &LOW).verdict(), Verdict::Holds);
        // Two trials of wild spread: nothing can be said (the old rule said "holds").
        assert_eq!(test_of(Assert::AtLeast, &[1.0, 30.0], &[10.0, 20.0]).verdict(), Verdict::NotSignificant);
    }

    #[test]
    fn no_difference_is_an_equivalence_test() {
        assert_eq!(test_of(Assert::Same, &LOW, &LOW).verdict(), Verdict::Holds);
        assert_eq!(test_of(Assert::Same, &LOW, &HIGH).verdict(), Verdict::Contradicted);
        assert_eq!(test_of(Assert::Same, &[1.0, 30.0], &[10.0, 20.0]).verdict(), Verdict::NotSignificant);
    }

    #[test]
    fn holm_can_turn_a_holding_comparison_into_not_significant() {
        // p about 0.02 alone; among ten comparisons it no longer passes.
        let a = [10.0, 12.0, 11.0, 13.0, 12.5, 11.5];
        let b = [9.0, 11.0, 10.0, 11.5, 10.5, 10.0];
        let t = test_of(Assert::Greater, &a, &b);
        assert!(t.p[0] < ALPHA && t.p[0] > ALPHA / 10.0, "p {}", t.p[0]);
        let mut evs =
            vec![Evaluated { claim: Claim::EuAheadOfEbu, study: "s".into(), intro: String::new(), tests: vec![t; 10] }];
        assert_eq!(evs[0].tests[0].verdict(), Verdict::Holds);
        adjust(&mut evs);
        assert_eq!(evs[0].verdict(), Verdict::NotSignificant);
    }

    #[test]
    fn a_claim_holds_only_if_every_comparison_does() {
        assert_eq!(Verdict::all(&[Verdict::Holds, Verdict::Holds]), Verdict::Holds);
        assert_eq!(Verdict::all(&[Verdict::Holds, Verdict::NotSignificant]), Verdict::NotSignificant);
        assert_eq!(Verdict::all(&[Verdict::NotSignificant, Verdict::Contradicted]), Verdict::Contradicted);
        assert_eq!(Verdict::all(&[]), Verdict::NotSignificant);
    }
}
