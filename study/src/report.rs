//! The Markdown report: every claim of the paper's section 5 that a study can
//! test, with the paper's sentence, the measured numbers (mean ± 95% CI over
//! trials) and a verdict from one statistical test per claim.
//!
//! **A claim is one test.** Each comparison a claim makes gives a one-sided
//! p for the claimed direction and one against it. A claim of several parts
//! holds only if every part does, so its p is the largest of its parts'
//! (an intersection-union test); it is contradicted if any part is
//! significantly against it, so its p against is the smallest of its parts'
//! times their number (Bonferroni within the claim). Holm–Bonferroni then
//! runs over the claims of a study, at α = 0.05: one family per study, the
//! same in the study's own report and in REPORT.md, so both give a claim the
//! same verdict.
//!
//! **Verdicts**: *holds* (the claim's adjusted p < α), *contradicted* (its
//! adjusted p against < α: an effect significantly in the opposite
//! direction, or for "no difference" a difference significantly beyond the
//! margin), *not shown* otherwise.
//!
//! **Tests**: grid points of a study share their seeds (trial i of every
//! point has the same seed), so two points are compared by a paired t-test
//! over the seeds both have (Welch when they share fewer than two); two
//! metrics of the same trials, paired; "at least" by non-inferiority; "no
//! difference" by two one-sided tests (TOST); "grows" by Spearman's rank
//! correlation over every trial; "linear" by the slope fitted to every trial
//! and a lack-of-fit F test against the grid's x values. The margin of
//! equivalence and non-inferiority is 10% of the two groups' mean (an
//! absolute ±0.1 for a share).

pub use crate::claims::Claim;
use crate::grid::key::{BUFFER_TTL, COMM_RANGE, LIARS, MODALITY, MODEL, TARGETS_EACH, TRUST};
use crate::grid::GridKey;
use crate::stats::{estimate, holm, lack_of_fit, slope_test, spearman, Diff, Estimate};
use crate::study::metric::*;
use crate::study::Metric;
use crate::study::{Point, StudyResult};
use std::fmt::Write;

/// The family-wise error rate of a report.
pub const ALPHA: f64 = 0.05;
/// Equivalence and non-inferiority margin, relative to the groups' mean.
pub const MARGIN: f64 = 0.10;
/// Equivalence margin of a share (absolute).
pub const SHARE_MARGIN: f64 = 0.10;
/// "The same knowledge levels": the probability that a robot of one point
/// ends above one of the other, less 0.5, within ±0.1.
pub const LEVEL_MARGIN: f64 = 0.10;
/// "The same speed": within 2% of the targets (2 of the paper's 100).
pub const SPEED_SAME_MARGIN: f64 = 0.02;

const LEVELS_TEXT: &str =
    "Knowledge levels at the end as distributions: the robots at each level 0-4 (colours known). The effect is \
the probability that a robot of the first point ends at a higher level than one of the second, less 0.5 (ties count \
half; the Mann–Whitney statistic), and \"the same\" means within ±0.1. Robots of one trial are not independent \
draws, so the trial is the unit: the effect is computed for each seed both points ran, and those effects are tested \
by a one-sample t-test (paired by seed). The level shares printed are pooled over the trials. (In this model a robot's level is its prior knowledge plus its \
updates, so the mean level repeats the update claims; the distribution says how the updates are spread.)";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
/// What the data say about a claim.
pub enum Verdict {
    /// Significant in the claimed direction (every part of it).
    Holds,
    /// Significant against it: an opposite effect, or a difference beyond the margin.
    Contradicted,
    /// Neither.
    NotShown,
}

impl Verdict {
    /// The verdict as the report writes it.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "**holds**",
            Verdict::Contradicted => "**contradicted**",
            Verdict::NotShown => "**not shown**",
        }
    }
}

/// What one comparison asserts about a - b (or a trend).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Assert {
    /// a > b.
    Greater,
    /// a ≥ b: not below by the margin.
    AtLeast,
    /// a = b within the margin.
    Same,
    /// The mean of a equals this value within `SHARE_MARGIN`.
    Near(f64),
    /// Grows with x (a rank correlation).
    Rising,
    /// Grows with x along a line (a positive slope, and no lack of fit).
    Linear,
}

/// Which test a comparison used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Paired t-test over the seeds both points share.
    Paired,
    /// Welch's t-test (the points share fewer than two seeds).
    Welch,
    /// One-sample t-test against a value.
    OneSample,
    /// Spearman's rank correlation over every trial.
    Spearman,
    /// Slope of a line fitted to every trial, and a lack-of-fit F test.
    SlopeAndLackOfFit,
    /// The Mann–Whitney effect on the robots' knowledge levels at the end,
    /// computed per seed (the trial is the unit), then a one-sample t-test
    /// of those effects.
    RankSumPerSeed,
}

impl Method {
    fn text(self) -> &'static str {
        match self {
            Method::Paired => "paired t (same seeds)",
            Method::Welch => "Welch t",
            Method::OneSample => "one-sample t",
            Method::Spearman => "Spearman rank",
            Method::SlopeAndLackOfFit => "slope t, lack-of-fit F",
            Method::RankSumPerSeed => "rank-sum effect per seed, t",
        }
    }
}

/// One comparison of a claim: its one-sided p-values for and against.
#[derive(Clone, Debug)]
pub struct Test {
    /// Where it was measured (the other grid keys).
    pub context: String,
    /// What is compared.
    pub label: String,
    /// What the claim says of it.
    pub assert: Assert,
    /// The test used.
    pub method: Method,
    /// a - b (or the slope, or rho).
    pub diff: f64,
    /// The equivalence or non-inferiority margin.
    pub margin: f64,
    /// p of the claimed direction (one-sided; TOST's for "no difference").
    pub p_for: f64,
    /// p of the opposite (one-sided; beyond the margin for "no difference";
    /// for "linear", the smaller of a falling slope's and the lack of fit's, doubled).
    pub p_against: f64,
    /// Means shown beside the test.
    pub shown: String,
    /// For a test with a margin ("at least", "no difference"): the margin
    /// from which its p for falls below α, and the one below which its p
    /// against does (raw, before Holm): where its verdict would change.
    pub flip: Option<(Option<f64>, Option<f64>)>,
    /// The difference's standard error and the trials behind it (for power).
    pub se: f64,
    /// Trials (pairs, or trials a point for Welch) the test had.
    pub n: f64,
    /// a - b on each seed both points share (for a comparison of two grid
    /// points; empty otherwise): what an explanation test differences.
    pub seeds: Vec<(u64, f64)>,
}

impl Test {
    /// A comparison of two means (or a mean and a value) by `d`.
    pub fn of_diff(
        context: String,
        label: String,
        assert: Assert,
        d: Option<(Diff, Method)>,
        margin: f64,
        shown: String,
    ) -> Test {
        // Trials a point: Welch's degrees of freedom count both groups.
        let (se, n) = d.as_ref().map_or((f64::NAN, 0.0), |(d, m)| match m {
            Method::Welch => (d.se, (d.df + 2.0) / 2.0),
            _ => (d.se, d.df + 1.0),
        });
        let (diff, method, p_for, p_against, flip) = match d {
            None => (f64::NAN, Method::Welch, 1.0, 1.0, None),
            Some((d, m)) => {
                let (f, a) = match assert {
                    Assert::Greater | Assert::Rising | Assert::Linear => (d.p_greater(), d.p_less()),
                    Assert::AtLeast => (d.p_not_below(margin), d.p_inferior(margin)),
                    Assert::Same | Assert::Near(_) => (d.p_equivalent(margin), d.p_beyond(margin)),
                };
                let flip = match assert {
                    Assert::AtLeast => Some((
                        crossing(|m| d.p_not_below(m), d.d.abs() + 20.0 * d.se),
                        against_below(|m| d.p_inferior(m), d.d.abs() + 20.0 * d.se),
                    )),
                    Assert::Same | Assert::Near(_) => Some((
                        crossing(|m| d.p_equivalent(m), d.d.abs() + 20.0 * d.se),
                        against_below(|m| d.p_beyond(m), d.d.abs() + 20.0 * d.se),
                    )),
                    _ => None,
                };
                (d.d, m, f, a, flip)
            }
        };
        Test { context, label, assert, method, diff, margin, p_for, p_against, shown, flip, se, n, seeds: vec![] }
    }

    /// This comparison's per-seed differences (see [`Test::seeds`]).
    fn seeded(mut self, seeds: Vec<(u64, f64)>) -> Test {
        self.seeds = seeds;
        self
    }

    /// Trials a point would need for this part to pass at `alpha` with
    /// power 0.8 if the effect were what was observed; None when the
    /// observed effect is against it (more trials would not help) or the
    /// test is not a t-test.
    pub fn trials_needed(&self, alpha: f64) -> Option<u64> {
        if !matches!(self.method, Method::Paired | Method::Welch | Method::OneSample | Method::RankSumPerSeed) {
            return None;
        }
        let effect = match self.assert {
            Assert::Greater => self.diff,
            Assert::AtLeast => self.diff + self.margin,
            Assert::Same | Assert::Near(_) => self.margin - self.diff.abs(),
            Assert::Rising | Assert::Linear => return None,
        };
        crate::stats::trials_for_power(effect, self.se, self.n, alpha, 0.8)
    }

    fn p_text(&self) -> String {
        format!("{} · {}", p_fmt(self.p_for), p_fmt(self.p_against))
    }

    fn flip_text(&self) -> String {
        match self.flip {
            None => "-".into(),
            Some((holds, against)) => format!(
                "{} · {} · {}",
                num_fmt(self.margin),
                holds.map_or("never".into(), num_fmt),
                against.map_or("never".into(), num_fmt)
            ),
        }
    }
}

/// The least margin in [0, hi] from which `p_for` (falling with the
/// margin) is below α; None when not even `hi` passes.
fn crossing(f: impl Fn(f64) -> f64, hi: f64) -> Option<f64> {
    let pass = |m: f64| f(m) < ALPHA;
    if !hi.is_finite() || !pass(hi) {
        return None;
    }
    if pass(0.0) {
        return Some(0.0);
    }
    let (mut lo, mut up) = (0.0, hi);
    for _ in 0..60 {
        let mid = 0.5 * (lo + up);
        if pass(mid) {
            up = mid;
        } else {
            lo = mid;
        }
    }
    Some(up)
}

/// The margin below which `p_against` (rising with the margin) is below
/// α: the test says "against" for every smaller margin; None when it does
/// not even at 0.
fn against_below(g: impl Fn(f64) -> f64, hi: f64) -> Option<f64> {
    if !hi.is_finite() || g(0.0) >= ALPHA {
        return None;
    }
    if g(hi) < ALPHA {
        return Some(hi);
    }
    let (mut lo, mut up) = (0.0, hi);
    for _ in 0..60 {
        let mid = 0.5 * (lo + up);
        if g(mid) < ALPHA {
            lo = mid;
        } else {
            up = mid;
        }
    }
    Some(lo)
}

fn p_fmt(p: f64) -> String {
    if p < 1e-4 {
        "<0.0001".to_string()
    } else {
        format!("{p:.4}")
    }
}

/// One claim tested in one study: its parts, and the claim's own p-values.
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
    /// The claim's p for, after Holm over the family.
    pub adj_for: f64,
    /// The claim's p against, after Holm over the family.
    pub adj_against: f64,
    /// Claims in its Holm family.
    pub family: usize,
}

impl Evaluated {
    /// A claim with these parts, not yet adjusted.
    pub fn new(claim: Claim, study: String, intro: String, tests: Vec<Test>) -> Evaluated {
        let mut e = Evaluated { claim, study, intro, tests, adj_for: 1.0, adj_against: 1.0, family: 1 };
        e.adj_for = e.p_for();
        e.adj_against = e.p_against();
        e
    }

    /// Intersection-union: the claim holds only if every part does, so its p
    /// is the largest (1 with no part).
    pub fn p_for(&self) -> f64 {
        if self.tests.is_empty() {
            return 1.0;
        }
        self.tests.iter().map(|t| t.p_for).fold(0.0, f64::max)
    }

    /// Any part against it contradicts it: the smallest p against, times the parts.
    pub fn p_against(&self) -> f64 {
        let k = self.tests.len() as f64;
        (self.tests.iter().map(|t| t.p_against).fold(1.0, f64::min) * k).min(1.0)
    }

    /// For a claim whose every part has a margin: the least margin from
    /// which every part passes on its own (raw); None otherwise.
    pub fn holds_from(&self) -> Option<f64> {
        if self.tests.is_empty() || self.tests.iter().any(|t| t.flip.is_none()) {
            return None;
        }
        self.tests.iter().map(|t| t.flip.and_then(|f| f.0)).try_fold(0.0f64, |m, x| x.map(|x| m.max(x)))
    }

    /// Contradicted if significantly against (after Holm), holds if significantly for, else not shown.
    pub fn verdict(&self) -> Verdict {
        if self.tests.is_empty() {
            Verdict::NotShown
        } else if self.adj_against < ALPHA {
            Verdict::Contradicted
        } else if self.adj_for < ALPHA {
            Verdict::Holds
        } else {
            Verdict::NotShown
        }
    }
}

/// Adjust these claims as one family (Holm–Bonferroni over claims, the p
/// for and the p against each as their own family).
pub fn adjust(family: &mut [Evaluated]) {
    let fors = holm(&family.iter().map(Evaluated::p_for).collect::<Vec<_>>());
    let againsts = holm(&family.iter().map(Evaluated::p_against).collect::<Vec<_>>());
    let k = family.len();
    for ((e, f), a) in family.iter_mut().zip(fors).zip(againsts) {
        e.adj_for = f;
        e.adj_against = a;
        e.family = k;
    }
}

const SPEED_TEXT: &str =
    "Speed: targets collected averaged over the ticks of the run (the area under the collection curve; higher is faster).";

fn num_fmt(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.0}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.3}")
    }
}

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
fn contexts(r: &StudyResult, key: GridKey) -> Vec<Point> {
    let key = key.name();
    let mut v: Vec<Point> = vec![];
    for p in &r.points {
        let c = Point(p.0.iter().filter(|(k, _)| k != key).cloned().collect());
        if !v.contains(&c) {
            v.push(c);
        }
    }
    v
}

fn at(r: &StudyResult, ctx: &Point, key: GridKey, val: &str) -> Option<usize> {
    let key = key.name();
    let mut want: Vec<(&str, &str)> = ctx.0.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    want.push((key, val));
    r.find(&want)
}

fn ctx_name(c: &Point) -> String {
    let parts: Vec<String> = c.0.iter().filter(|(k, _)| k != MODEL.name()).map(|(k, v)| format!("{k}={v}")).collect();
    if parts.is_empty() {
        "all".into()
    } else {
        parts.join(", ")
    }
}

fn num(p: &Point, k: GridKey) -> Option<f64> {
    let k = k.name();
    p.get(k).and_then(|v| v.parse().ok())
}

fn margin_of(a: &[f64], b: &[f64]) -> f64 {
    MARGIN * (estimate(a).mean.abs() + estimate(b).mean.abs()) / 2.0
}

/// The margin of "about the same" for metric `m` at point `p`: 10% of the
/// mean, except for speed, which lives under a ceiling (the targets): there
/// 10% of a mean of 93 would pass any difference the headroom allows, so the
/// margin is absolute, [`SPEED_SAME_MARGIN`] of the targets.
fn same_margin(r: &StudyResult, p: usize, m: Metric, a: &[f64], b: &[f64]) -> f64 {
    match (m, r.of_point(p).next()) {
        (SPEED, Some(t)) => SPEED_SAME_MARGIN * t.metrics.targets as f64,
        _ => margin_of(a, b),
    }
}

/// Metric `ma` at point `pa` against `mb` at `pb`: paired over the seeds both
/// have when there are at least two, Welch otherwise. Returns the test and
/// the two samples (every trial, for the shown means).
pub fn compare(
    r: &StudyResult,
    pa: usize,
    ma: Metric,
    pb: usize,
    mb: Metric,
) -> (Option<(Diff, Method)>, Vec<f64>, Vec<f64>) {
    let (ma, mb) = (ma.name(), mb.name());
    let (sa, sb) = (r.seeded(pa, ma), r.seeded(pb, mb));
    let (xa, xb): (Vec<f64>, Vec<f64>) = (sa.iter().map(|x| x.1).collect(), sb.iter().map(|x| x.1).collect());
    let (mut ya, mut yb) = (Vec::new(), Vec::new());
    for (s, v) in &sa {
        if let Some((_, w)) = sb.iter().find(|(t, _)| t == s) {
            ya.push(*v);
            yb.push(*w);
        }
    }
    let d = if ya.len() >= 2 {
        Diff::paired(&ya, &yb).map(|d| (d, Method::Paired))
    } else {
        Diff::welch(&xa, &xb).map(|d| (d, Method::Welch))
    };
    (d, xa, xb)
}

/// Metric `ma` at `pa` less `mb` at `pb`, on each seed both points have.
fn per_seed(r: &StudyResult, pa: usize, ma: Metric, pb: usize, mb: Metric) -> Vec<(u64, f64)> {
    let b = r.seeded(pb, mb.name());
    r.seeded(pa, ma.name())
        .into_iter()
        .filter_map(|(s, x)| b.iter().find(|(t, _)| *t == s).map(|(_, y)| (s, x - y)))
        .collect()
}

/// How a comparison's label writes what the claim asserts of a against b.
fn op_of(assert: Assert) -> &'static str {
    match assert {
        Assert::Greater => ">",
        Assert::AtLeast => "≥",
        _ => "≈",
    }
}

/// Compare a metric between modalities (a vs b) in every context that `keep` accepts.
fn modalities(
    r: &StudyResult,
    m: Metric,
    pairs: &[(&str, &str, Assert)],
    keep: impl Fn(&Point) -> bool,
    out: &mut Vec<Test>,
) {
    for c in contexts(r, MODALITY).into_iter().filter(|c| keep(c)) {
        for (a, b, assert) in pairs {
            let (Some(pa), Some(pb)) = (at(r, &c, MODALITY, a), at(r, &c, MODALITY, b)) else { continue };
            let (d, xa, xb) = compare(r, pa, m, pb, m);
            let shown = format!("{a} {} · {b} {}", e(estimate(&xa)), e(estimate(&xb)));
            let op = op_of(*assert);
            let margin = if *assert == Assert::Same { same_margin(r, pa, m, &xa, &xb) } else { margin_of(&xa, &xb) };
            let t = Test::of_diff(ctx_name(&c), format!("{m}: {a} {op} {b}"), *assert, d, margin, shown);
            out.push(t.seeded(per_seed(r, pa, m, pb, m)));
        }
    }
}

/// Two metrics of the same trials (paired), per context.
fn within(r: &StudyResult, a: Metric, b: Metric, keep: impl Fn(&Point) -> bool, out: &mut Vec<Test>) {
    for (i, p) in r.points.iter().enumerate().filter(|(_, p)| keep(p)) {
        let (d, xa, xb) = compare(r, i, a, i, b);
        let shown = format!("{a} {} · {b} {}", e(estimate(&xa)), e(estimate(&xb)));
        let t = Test::of_diff(ctx_name(p), format!("{a} > {b}"), Assert::Greater, d, 0.0, shown);
        out.push(t.seeded(per_seed(r, i, a, i, b)));
    }
}

/// The points of context `c` along a numeric grid key: (value, point), by value.
fn along(r: &StudyResult, c: &Point, key: GridKey) -> Vec<(f64, usize)> {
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

/// A metric against a numeric grid key over every trial, per context:
/// `Rising` by Spearman's rank correlation, `Linear` by the slope and a
/// lack-of-fit F test.
fn trend(r: &StudyResult, key: GridKey, m: Metric, assert: Assert, keep: impl Fn(&Point) -> bool, out: &mut Vec<Test>) {
    for c in contexts(r, key).into_iter().filter(|c| keep(c)) {
        let pts = along(r, &c, key);
        if pts.len() < 2 {
            continue;
        }
        let (mut xs, mut ys) = (vec![], vec![]);
        let mut series = vec![];
        for (x, i) in &pts {
            let v = r.values(*i, m.name());
            series.push(format!("{x}: {}", e(estimate(&v))));
            xs.extend(std::iter::repeat_n(*x, v.len()));
            ys.extend(v);
        }
        let mut t = Test::of_diff(ctx_name(&c), String::new(), assert, None, 0.0, series.join("; "));
        if assert == Assert::Linear {
            t.method = Method::SlopeAndLackOfFit;
            let lof = lack_of_fit(&xs, &ys);
            if let Some((slope, p2)) = slope_test(&xs, &ys) {
                // One-sided from the two-sided p of the slope.
                let (up, down) = if slope > 0.0 { (p2 / 2.0, 1.0 - p2 / 2.0) } else { (1.0 - p2 / 2.0, p2 / 2.0) };
                let lof_p = lof.map_or(1.0, |l| l.1);
                t.diff = slope;
                t.p_for = up;
                t.p_against = (2.0 * down.min(lof_p)).min(1.0);
            }
            t.label = format!(
                "{m} against {key}: slope {:.4}, lack of fit F {}",
                t.diff,
                lof.map_or("-".into(), |l| format!("{:.2} (p {})", l.0, p_fmt(l.1)))
            );
        } else {
            t.method = Method::Spearman;
            if let Some((rho, up, down)) = spearman(&xs, &ys) {
                t.diff = rho;
                t.p_for = up;
                t.p_against = down;
            }
            t.label = format!("{m} against {key}: Spearman rho {:.3}", t.diff);
        }
        out.push(t);
    }
}

/// A grid key's value and the point that has it.
type At = (f64, usize);

/// Per context, the points at the lowest and the highest value of a numeric
/// grid key, where they differ.
fn end_points(r: &StudyResult, key: GridKey) -> Vec<(Point, At, At)> {
    let mut v = vec![];
    for c in contexts(r, key) {
        let pts = along(r, &c, key);
        if let (Some(&lo), Some(&hi)) = (pts.first(), pts.last()) {
            if lo.1 != hi.1 {
                v.push((c, lo, hi));
            }
        }
    }
    v
}

/// The lowest against the highest value of a numeric grid key, per context.
fn ends(r: &StudyResult, key: GridKey, m: Metric, assert: Assert, high_first: bool, out: &mut Vec<Test>) {
    for (c, lo, hi) in end_points(r, key) {
        let (xl, xh) = (r.values(lo.1, m.name()), r.values(hi.1, m.name()));
        let shown = format!("{key}={}: {} · {key}={}: {}", lo.0, e(estimate(&xl)), hi.0, e(estimate(&xh)));
        let ((a, b), (na, nb)) = if high_first { ((hi.1, lo.1), (hi.0, lo.0)) } else { ((lo.1, hi.1), (lo.0, hi.0)) };
        let (d, xa, xb) = compare(r, a, m, b, m);
        let op = match assert {
            Assert::Same => "≈",
            _ => ">",
        };
        let label = format!("{m}: {key}={na} {op} {key}={nb}");
        let t = Test::of_diff(ctx_name(&c), label, assert, d, margin_of(&xa, &xb), shown);
        out.push(t.seeded(per_seed(r, a, m, b, m)));
    }
}

/// Knowledge levels at the end: the robots at each level 0..=4, summed over
/// the trials of a point.
fn level_counts(r: &StudyResult, p: usize) -> Vec<f64> {
    (0..=4).map(|l| r.values(p, &format!("level{l}")).iter().sum()).collect()
}

fn shares(c: &[f64]) -> String {
    let n: f64 = c.iter().sum();
    let s: Vec<String> = c.iter().map(|x| format!("{:.0}", 100.0 * x / n.max(1.0))).collect();
    format!("[{}]%", s.join(" "))
}

/// The claim "b's robots end at higher (or the same) levels than a's" as a
/// test on the counts at each level: the difference is the probability that
/// a robot of `pa` is above one of `pb`, less 0.5 (0: the same distribution).
fn level_test(r: &StudyResult, ctx: String, label: String, pa: usize, pb: usize, assert: Assert) -> Test {
    let (ca, cb) = (level_counts(r, pa), level_counts(r, pb));
    let d = level_effects(r, pa, pb).and_then(|e| Diff::one_sample(&e, 0.0)).map(|d| (d, Method::RankSumPerSeed));
    let shown = format!("levels 0-4 {} · {}", shares(&ca), shares(&cb));
    Test::of_diff(ctx, label, assert, d, LEVEL_MARGIN, shown)
}

/// The robots of one trial are not independent draws: the unit is the
/// trial. For each seed both points ran, the probability that a robot of
/// `pa`'s trial ends above one of `pb`'s, less 0.5 (ties half); None with
/// fewer than two such seeds.
fn level_effects(r: &StudyResult, pa: usize, pb: usize) -> Option<Vec<f64>> {
    let counts = |p: usize| -> Vec<(u64, Vec<f64>)> {
        r.of_point(p)
            .filter_map(|t| {
                let c: Option<Vec<f64>> = (0..=4).map(|l| t.metrics.get(&format!("level{l}"))).collect();
                c.map(|c| (t.seed, c))
            })
            .collect()
    };
    let b = counts(pb);
    let e: Vec<f64> = counts(pa)
        .into_iter()
        .filter_map(|(seed, ca)| {
            let (_, cb) = b.iter().find(|(s, _)| *s == seed)?;
            Diff::rank_sum_counts(&ca, cb).map(|d| d.d)
        })
        .collect();
    (e.len() >= 2).then_some(e)
}

/// Robots at each level, modality a against b, per context.
fn level_modalities(r: &StudyResult, pairs: &[(&str, &str)], out: &mut Vec<Test>) {
    for c in contexts(r, MODALITY) {
        for (a, b) in pairs {
            let (Some(pa), Some(pb)) = (at(r, &c, MODALITY, a), at(r, &c, MODALITY, b)) else { continue };
            out.push(level_test(r, ctx_name(&c), format!("levels: {a} > {b}"), pa, pb, Assert::Greater));
        }
    }
}

/// Robots at each level, the highest against the lowest value of a grid key
/// (or the same, for `Same`), per context.
fn level_ends(r: &StudyResult, key: GridKey, assert: Assert, out: &mut Vec<Test>) {
    for (c, lo, hi) in end_points(r, key) {
        let op = if assert == Assert::Same { "≈" } else { ">" };
        let label = format!("levels: {key}={} {op} {key}={}", hi.0, lo.0);
        out.push(level_test(r, ctx_name(&c), label, hi.1, lo.1, assert));
    }
}

fn range_le(p: &Point, v: f64) -> bool {
    num(p, COMM_RANGE).is_some_and(|r| r <= v)
}

fn range_ge(p: &Point, v: f64) -> bool {
    num(p, COMM_RANGE).is_some_and(|r| r >= v)
}

fn is(p: &Point, k: GridKey, v: &str) -> bool {
    let k = k.name();
    p.get(k).is_none_or(|x| x == v)
}

/// The point with these grid values (`a`) against the one with `b`, for
/// metric `m`, under each modality the study has (the other keys as given).
fn versus(
    r: &StudyResult,
    m: Metric,
    a: &[(GridKey, &str)],
    b: &[(GridKey, &str)],
    assert: Assert,
    out: &mut Vec<Test>,
) {
    let mut mods: Vec<&str> = r.points.iter().filter_map(|p| p.get(MODALITY.name())).collect();
    mods.sort_unstable();
    mods.dedup();
    let short = |k: GridKey| match k {
        LIARS => "liars",
        TRUST => "trust",
        _ => k.name(),
    };
    let desc =
        |v: &[(GridKey, &str)]| v.iter().map(|(k, x)| format!("{}={x}", short(*k))).collect::<Vec<_>>().join(" ");
    for mo in mods {
        let find = |v: &[(GridKey, &str)]| {
            let mut want: Vec<(&str, &str)> = v.iter().map(|(k, x)| (k.name(), *x)).collect();
            want.push((MODALITY.name(), mo));
            r.find(&want)
        };
        let (Some(pa), Some(pb)) = (find(a), find(b)) else { continue };
        let (d, xa, xb) = compare(r, pa, m, pb, m);
        let shown = format!("{} · {}", e(estimate(&xa)), e(estimate(&xb)));
        let op = op_of(assert);
        let margin = if assert == Assert::Same { same_margin(r, pa, m, &xa, &xb) } else { margin_of(&xa, &xb) };
        let label = format!("{m}: {} {op} {}", desc(a), desc(b));
        let t = Test::of_diff(format!("modality={mo}"), label, assert, d, margin, shown);
        out.push(t.seeded(per_seed(r, pa, m, pb, m)));
    }
}

/// The liar counts a study has above 0.
fn liar_counts(r: &StudyResult) -> Vec<String> {
    let mut v: Vec<String> =
        r.points.iter().filter_map(|p| p.get(LIARS.name())).filter(|x| *x != "0").map(String::from).collect();
    v.sort_by_key(|x| x.parse::<u32>().unwrap_or(0));
    v.dedup();
    v
}

const TRUST_TEXT: &str = "Beyond the paper: a claim of this implementation's trust study, written before its run. \
Wrong updates: merged subtrees that take their colour to another colour's zone, whoever sent them. \
Speed: targets collected averaged over the ticks of the run. Liars are 0, 2, 4 or 8 of the 40 robots (0, 5, 10, 20%), \
ignorant at the start like the robots they replace.";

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
            modalities(r, EQ_PERCENT, &pairs, all, &mut t);
            "EQ%: queries that got at least one response, in %."
        }
        Claim::EqOrderEbuQruEu => {
            modalities(r, EQ_PERCENT, &[("QRU", "EBU", Greater), ("EU", "QRU", Greater)], all, &mut t);
            "EQ% at every range."
        }
        Claim::IndirectUpdatesAboveQru => {
            modalities(r, UPDATES_TOTAL, &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], all, &mut t);
            "All updates (query, eavesdrop and buffer), at every range."
        }
        Claim::EuAheadAtLowRangeSimilarAtHigh => {
            modalities(r, SPEED, &[("EU", "EBU", Greater)], |p| range_le(p, 200.0), &mut t);
            modalities(r, SPEED, &[("EU", "EBU", Same)], |p| range_ge(p, 800.0), &mut t);
            "Speed, EU > EBU at ranges ≤ 200 and EU ≈ EBU at ranges ≥ 800. Speed is near its ceiling (the targets) at large ranges, so \"similar\" is an absolute margin there: within 2% of the targets (2 of 100), not 10% of the mean."
        }
        Claim::EbuQueryUpdatesAboveBufferAtLowRange => {
            within(r, UPDATES_QUERY, UPDATES_BUFFER, |p| is(p, MODALITY, "EBU") && range_le(p, 200.0), &mut t);
            "EBU, same trials (paired): updates from queries against updates from the buffer, at ranges ≤ 200."
        }
        Claim::BufferUpdatesGrowWithRange => {
            trend(r, COMM_RANGE, UPDATES_BUFFER, Rising, |p| is(p, MODALITY, "EBU"), &mut t);
            "EBU's buffer updates against the range: a rank correlation over every trial (the paper says it grows, not that it is a line)."
        }
        Claim::UpdatesLinearInOpportunities => {
            trend(r, TARGETS_EACH, UPDATES_TOTAL, Linear, all, &mut t);
            "All updates against targets per colour. Holds: the slope over every trial significantly positive and no significant lack of fit; contradicted: a falling slope or a significant lack of fit (an F test of the means about the line against the spread at each x). Updates cannot exceed (robots without prior knowledge) × 4 colours, so saturation bends the line."
        }
        Claim::EuQueryShareHalf => {
            // The sentence names EU(Q) and EBU(Q): both are tested.
            for (i, p) in r.points.iter().enumerate() {
                let m = p.get(MODALITY.name()).unwrap_or("");
                if !(m == "EU" || m == "EBU") || num(p, TARGETS_EACH).is_none_or(|n| n < 50.0) {
                    continue;
                }
                let xs = r.values(i, SHARE_QUERY.name());
                let shown = format!("{m}(Q) share {}", e(estimate(&xs)));
                let d = Diff::one_sample(&xs, 0.5).map(|d| (d, Method::OneSample));
                t.push(Test::of_diff(ctx_name(p), "share_query ≈ 0.5".into(), Near(0.5), d, SHARE_MARGIN, shown));
            }
            "EU and EBU: updates from queries over all updates, at 50 and more targets per colour; equivalent to 0.5 within ±0.1 (the sentence speaks of EU(Q) and EBU(Q))."
        }
        Claim::IndirectMoreUpdatesAtFewOpportunities => {
            let few = |p: &Point| num(p, TARGETS_EACH).is_some_and(|n| n <= 10.0);
            modalities(r, UPDATES_TOTAL, &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], few, &mut t);
            "All updates at the fewest targets (10 per colour)."
        }
        Claim::LevelsGrowWithOpportunities => {
            level_ends(r, TARGETS_EACH, Greater, &mut t);
            LEVELS_TEXT
        }
        Claim::IndirectHigherKnowledgeLevels => {
            level_modalities(r, &[("EU", "QRU"), ("EBU", "QRU")], &mut t);
            LEVELS_TEXT
        }
        Claim::LongerTmMovesUpdatesToBuffer => {
            ends(r, BUFFER_TTL, UPDATES_BUFFER, Greater, true, &mut t);
            ends(r, BUFFER_TTL, UPDATES_QUERY, Greater, false, &mut t);
            "Shortest against longest t_m: buffer updates rise, query updates fall."
        }
        Claim::BufferTotalUpdatesConstant => {
            ends(r, BUFFER_TTL, UPDATES_TOTAL, Same, false, &mut t);
            "All updates, shortest against longest t_m, equivalent within 10%."
        }
        Claim::LongerTmSpeedsEbu => {
            ends(r, BUFFER_TTL, SPEED, Greater, true, &mut t);
            SPEED_TEXT
        }
        Claim::LongerTmFewerQueries => {
            ends(r, BUFFER_TTL, QUERIES, Greater, false, &mut t);
            "Cumulative queries at the shortest t_m against the longest."
        }
        Claim::BufferLevelsUnchanged => {
            level_ends(r, BUFFER_TTL, Same, &mut t);
            LEVELS_TEXT
        }
        Claim::EbuQueriesAboveEu => {
            modalities(r, QUERIES, &[("EBU", "EU", Greater)], all, &mut t);
            "Cumulative queries: EBU asks again for what it discarded, EU keeps what it overheard."
        }
        Claim::SpeedGrowsWithRange => {
            let updating = |p: &Point| p.get(MODALITY.name()).is_some_and(|m| m != "QRA");
            trend(r, COMM_RANGE, SPEED, Rising, updating, &mut t);
            "Speed against the range for QRU, EU and EBU: a rank correlation over every trial."
        }
        Claim::ResponsesGrowWithRange => {
            trend(r, COMM_RANGE, EFFECTIVE_QUERIES, Rising, |p| is(p, MODALITY, "QRA"), &mut t);
            trend(r, COMM_RANGE, EQ_PERCENT, Rising, |p| is(p, MODALITY, "QRU"), &mut t);
            "QRA's effective queries (queries answered) and QRU's EQ% against the range: rank correlations over every trial."
        }
        Claim::EuHigherLevelsThanEbu => {
            level_modalities(r, &[("EU", "EBU")], &mut t);
            LEVELS_TEXT
        }
        Claim::LiarsSlowTheSwarm => {
            if let Some(most) = liar_counts(r).last() {
                versus(r, SPEED, &[(TRUST, "none"), (LIARS, "0")], &[(TRUST, "none"), (LIARS, most)], Greater, &mut t);
            }
            TRUST_TEXT
        }
        Claim::EavesdroppingSpreadsWrongKnowledge => {
            for n in liar_counts(r) {
                let keep = |p: &Point| is(p, TRUST, "none") && p.get(LIARS.name()) == Some(n.as_str());
                modalities(r, WRONG_UPDATES, &[("EU", "QRU", Greater), ("EBU", "QRU", Greater)], keep, &mut t);
            }
            TRUST_TEXT
        }
        Claim::TrustCutsWrongUpdates => {
            for model in ["outcome", "reputation", "corroborate"] {
                versus(
                    r,
                    WRONG_UPDATES,
                    &[(TRUST, "none"), (LIARS, "4")],
                    &[(TRUST, model), (LIARS, "4")],
                    Greater,
                    &mut t,
                );
            }
            TRUST_TEXT
        }
        Claim::OutcomeKeepsSpeedAtTenPercent => {
            versus(r, SPEED, &[(TRUST, "outcome"), (LIARS, "4")], &[(TRUST, "none"), (LIARS, "0")], AtLeast, &mut t);
            TRUST_TEXT
        }
        Claim::TrustFreeWithoutLiars => {
            for model in ["outcome", "reputation", "corroborate"] {
                versus(r, SPEED, &[(TRUST, model), (LIARS, "0")], &[(TRUST, "none"), (LIARS, "0")], AtLeast, &mut t);
            }
            TRUST_TEXT
        }
        Claim::CorroborationCostsEuItsLead => {
            for (model, assert) in [("none", Greater), ("corroborate", Same)] {
                let keep = |p: &Point| is(p, TRUST, model) && is(p, LIARS, "0");
                modalities(r, SPEED, &[("EU", "QRU", assert)], keep, &mut t);
            }
            TRUST_TEXT
        }
        Claim::Proposition1 => {
            let pairs = [
                ("QRA", "QRU", Greater),
                ("QRU", "EU", AtLeast),
                ("QRU", "EBU", AtLeast),
                ("QRA", "EU", AtLeast),
                ("QRA", "EBU", AtLeast),
            ];
            modalities(r, QUERIES, &pairs, all, &mut t);
            "Cumulative queries."
        }
        Claim::Proposition2 => {
            modalities(r, UPDATES_TOTAL, &[("EU", "EBU", AtLeast)], all, &mut t);
            // Eavesdrop-derived updates: EU merges at once, EBU from its buffer.
            for ctx in contexts(r, MODALITY) {
                let (Some(eu), Some(ebu)) = (at(r, &ctx, MODALITY, "EU"), at(r, &ctx, MODALITY, "EBU")) else {
                    continue;
                };
                let (d, a, b) = compare(r, eu, UPDATES_EAVESDROP, ebu, UPDATES_BUFFER);
                let shown = format!("EU eavesdrop {} · EBU buffer {}", e(estimate(&a)), e(estimate(&b)));
                let label = "eavesdrop-derived updates: EU ≥ EBU".to_string();
                let test = Test::of_diff(ctx_name(&ctx), label, AtLeast, d, margin_of(&a, &b), shown);
                t.push(test.seeded(per_seed(r, eu, UPDATES_EAVESDROP, ebu, UPDATES_BUFFER)));
            }
            "All updates, and updates derived from eavesdropping (EU's eavesdrop updates, EBU's buffer updates)."
        }
    };
    let also = match c {
        // The paper's figure is four bars: "linear" read on the bar index too.
        Claim::UpdatesLinearInOpportunities => linear_on_index(r, TARGETS_EACH, UPDATES_TOTAL),
        _ => String::new(),
    };
    Evaluated::new(c, r.study.name.clone(), format!("{intro}{also}"), t)
}

/// The slope and lack of fit of `m` against the index of `key`'s values
/// (0, 1, 2, ... as a bar chart places them), per context: shown beside a
/// linear claim, not part of its verdict.
fn linear_on_index(r: &StudyResult, key: GridKey, m: Metric) -> String {
    let mut parts = vec![];
    for c in contexts(r, key) {
        let pts = along(r, &c, key);
        let (mut xs, mut ys) = (vec![], vec![]);
        for (k, (_, i)) in pts.iter().enumerate() {
            let v = r.values(*i, m.name());
            xs.extend(std::iter::repeat_n(k as f64, v.len()));
            ys.extend(v);
        }
        let lof = lack_of_fit(&xs, &ys);
        let slope = slope_test(&xs, &ys);
        parts.push(format!(
            "{}: slope {} per bar, lack of fit F {}",
            ctx_name(&c),
            slope.map_or("-".into(), |s| format!("{:.2}", s.0)),
            lof.map_or("-".into(), |l| format!("{:.2} (p {})", l.0, p_fmt(l.1)))
        ));
    }
    if parts.is_empty() {
        return String::new();
    }
    format!(" On the bar index instead of the count (not part of the verdict): {}.", parts.join("; "))
}

fn section(ev: &Evaluated) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### {}\n\n> {} ({})\n\n{}\n", ev.claim.title(), ev.claim.quote(), ev.claim.place(), ev.intro);
    if ev.tests.is_empty() {
        let _ = writeln!(s, "This study has no grid point this claim can be tested on.\n");
    } else {
        let margins = ev.tests.iter().any(|t| t.flip.is_some());
        let (head, rule) = if margins { (" margin: used · holds from · against below |", "---|") } else { ("", "") };
        let _ = writeln!(
            s,
            "| context | comparison | values | test | p for · against (one-sided, raw) |{head}\n|---|---|---|---|---|{rule}"
        );
        for t in &ev.tests {
            let extra = if margins { format!(" {} |", t.flip_text()) } else { String::new() };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |{extra}",
                t.context,
                t.label,
                t.shown,
                t.method.text(),
                t.p_text()
            );
        }
    }
    let decider = ev
        .tests
        .iter()
        .max_by(|a, b| a.p_for.total_cmp(&b.p_for))
        .filter(|_| ev.tests.len() > 1)
        .map_or(String::new(), |t| format!("; decided by {} · {}", t.context, t.label));
    let _ = writeln!(
        s,
        "\nThe claim: p {} (the largest of its {} part(s){decider}), {} after Holm; against: {} after Holm. Verdict: {}.",
        p_fmt(ev.p_for()),
        ev.tests.len(),
        p_fmt(ev.adj_for),
        p_fmt(ev.adj_against),
        ev.verdict().text()
    );
    if ev.verdict() == Verdict::NotShown {
        let _ = writeln!(s, "\n{}", power_text(ev));
    }
    if let Some(m) = ev.holds_from() {
        let _ = writeln!(
            s,
            "\nEvery part passes on its own (raw p < {ALPHA}) from a margin of {} on; the margin used is {}.",
            num_fmt(m),
            ev.tests.iter().map(|t| num_fmt(t.margin)).collect::<Vec<_>>().join(", ")
        );
    }
    s
}

/// For a claim not shown: is it a matter of power? The trials a point its
/// weakest part would need (power 0.8 at the observed effect, at Holm's
/// strictest level α/k), or that the observed effect is against it.
fn power_text(ev: &Evaluated) -> String {
    let alpha = ALPHA / ev.family.max(1) as f64;
    let Some(weak) = ev.tests.iter().max_by(|a, b| a.p_for.total_cmp(&b.p_for)) else {
        return "Power: no part to test.".into();
    };
    let have = weak.n.round() as u64;
    match weak.trials_needed(alpha) {
        Some(n) if n <= have => format!(
            "Power: at the observed effect its weakest part ({}) would need {n} trials a point at α = {alpha:.4} (α/{}); \
it had {have}: what it lacks is the Holm adjustment or chance, not trials.",
            weak.label, ev.family
        ),
        Some(n) => format!(
            "Power: at the observed effect its weakest part ({}) would need about {n} trials a point (power 0.8, α = {alpha:.4}, Holm's strictest step over {} claims); it had {have}.",
            weak.label, ev.family
        ),
        None => format!(
            "Power: its weakest part ({}) has an observed effect of zero or against the claim (or a test without a power figure): more trials would not show it.",
            weak.label
        ),
    }
}

const METHOD: &str = "Method: a claim is one test. Each comparison gives a one-sided p for the claimed direction and one against it; a claim of several parts holds only if every part does, so its p is the largest of its parts' (intersection-union), and its p against is the smallest of its parts' times their number. Holm–Bonferroni runs over the claims of each study (one family per study, the same here and in the study's own report), at α = 0.05. **holds**: the claim's adjusted p < α; **contradicted**: its adjusted p against < α (an effect significantly the other way; for \"no difference\", a difference significantly beyond the margin); **not shown** otherwise. Grid points share their seeds, so two points are compared by a paired t-test over their common seeds (Welch when they share fewer than two); \"at least\" is non-inferiority, \"no difference\" two one-sided tests (TOST); \"grows\" is Spearman's rank correlation over every trial; \"linear\" is the slope over every trial with a lack-of-fit F test. Margins: 10% of the mean of the two groups (±0.1 for a share). Each comparison's row says which test it used.";

/// The table of modelling choices: what each `[model]` key does, its
/// default, and the default's source.
pub const DIFFERENCES: &str = "\
## Modelling choices, their sources, and where this implementation differs

| choice | `[model]` key | default | alternative | source of the default |
|---|---|---|---|---|
| who pays for answering | `responders` | `all`: every free knower in range answers and pauses | `first`: only the answer taken (lowest id) keeps its pause | the original release (the paper is silent) |
| how long a query can be answered | `query` | `once`: only in the tick after it is sent | `open`: repeated every tick for `query_wait` | the original release (the paper is silent) |
| a pending query when its answer arrives otherwise | `cancel_on_learn` | `false`: the querier waits it out | `true`: dropped at once | this implementation (the paper and the original are silent) |
| who can eavesdrop | `eavesdrop` | `responder`: anyone in range of the responder | `both`: only robots that also heard the query | the original release; the proof of Proposition 1 assumes `both` |
| the defaults of the keys above | `preset` | `release` | `paper`: `responders = first` and `eavesdrop = both` (Definitions 1-2, Proposition 1 read literally); a key the scenario sets wins | the original release |

Other differences:
- A QRA answer serves the target asked about and is forgotten when the robot no longer faces it (the paper, definition 5: \"immediately executed\"). A switch that kept it until used once on any target of its colour was removed: a QRA robot stands still while it waits, so its target is still in front of it when the answer comes unless another robot takes it in those ticks, and no committed trial ever reached that case (every number was the default's).
- EBU has a real per-message timer t_m (definition 3); the original release had no EBU message timer.
- Received knowledge is parsed as data against the agent's registry (stringBT); the original compiled received text as C# at run time.
- After an unanswered query a robot leaves targets alone for the no-look window (otherwise it would re-query the same target at once, forever).
- An EBU robot buffers only knowledge it does not have; an identical s_q replaces the older message (its timer restarts).
- Collision avoidance holds one heading per episode (until the robot has moved clear); re-deciding every tick livelocked robots at the edge of the front sensors.
- Loss (0 in the paper's studies) drops all of one sender's messages of a tick for one hearer.
- Each study has its own seeds (`first_seed`), so a claim tested in several studies is tested on independent trials.
";

/// Every claim of these studies, each study's claims adjusted as one family
/// (so a claim gets the same verdict in its study's report and in REPORT.md).
pub fn evaluate_all(rs: &[&StudyResult]) -> Vec<Evaluated> {
    let mut all = Vec::new();
    for r in rs {
        let mut family: Vec<Evaluated> = r.study.claims.iter().map(|c| evaluate(r, *c)).collect();
        adjust(&mut family);
        all.extend(family);
    }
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

/// For a study over the range: how much of the swarm each range reached,
/// measured (the share of robot pairs within range, mean over the run), per
/// range and per cell of the other keys. Empty for other studies, or for
/// trials from before coverage was measured.
fn coverage_table(r: &StudyResult) -> String {
    let cols = contexts(r, COMM_RANGE);
    let measured = r.trials.iter().any(|t| t.metrics.get(COVERAGE.name()).is_some_and(|c| c > 0.0));
    if !measured || !r.points.iter().any(|p| p.get(COMM_RANGE.name()).is_some()) {
        return String::new();
    }
    let mut s = String::from(
        "**Coverage**: the share of pairs of live robots within radio range of each other, from where the robots \
         were (every 100 ticks, averaged over the run; the mean over the trials):\n\n",
    );
    let names: Vec<String> = cols.iter().map(ctx_name).collect();
    let _ = writeln!(s, "| comm_range | {} |\n|---|{}", names.join(" | "), "---|".repeat(cols.len()));
    let mut ranges: Vec<(f64, String)> = vec![];
    for p in &r.points {
        if let (Some(x), Some(v)) = (num(p, COMM_RANGE), p.get(COMM_RANGE.name())) {
            if !ranges.iter().any(|(_, w)| w == v) {
                ranges.push((x, v.to_string()));
            }
        }
    }
    ranges.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, v) in &ranges {
        let row: Vec<String> = cols
            .iter()
            .map(|c| {
                at(r, c, COMM_RANGE, v)
                    .map_or("-".into(), |p| format!("{:.3}", estimate(&r.values(p, COVERAGE.name())).mean))
            })
            .collect();
        let _ = writeln!(s, "| {v} | {} |", row.join(" | "));
    }
    s.push('\n');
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
    s.push_str(&coverage_table(r));
    for p in &r.study.plot {
        let _ = writeln!(s, "![{}]({})\n", p.title, p.file);
    }
    s
}

/// `REPORT.md` of several studies: every claim (each study's claims one Holm family), the command that made it.
pub fn combined(rs: &[StudyResult], command: &str) -> String {
    // A study of model variants has its own table (its report.md).
    let refs: Vec<&StudyResult> = rs.iter().filter(|r| r.study.variants.is_empty()).collect();
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction of the IKT-BT paper's section 5\n");
    let _ = writeln!(s, "Command: `{command}`\n");
    s.push_str(&header(&refs));
    let _ = writeln!(s, "{METHOD}\n");
    let all = evaluate_all(&refs);
    let _ = writeln!(s, "| study | claim | where in the paper | verdict |\n|---|---|---|---|");
    for ev in &all {
        let _ = writeln!(s, "| {} | {} | {} | {} |", ev.study, ev.claim.title(), ev.claim.place(), ev.verdict().text());
    }
    s.push('\n');
    s.push_str(&untested());
    for r in rs.iter().filter(|r| !r.study.variants.is_empty()) {
        let _ = writeln!(s, "Study {} compares model variants: see {}/report.md.\n", r.study.name, r.study.name);
    }
    for r in &refs {
        let _ = writeln!(s, "## {} — {}\n", r.study.name, r.study.title);
        for ev in all.iter().filter(|e| e.study == r.study.name) {
            s.push_str(&section(ev));
            s.push('\n');
        }
        s.push_str(&coverage_table(r));
        for p in &r.study.plot {
            let _ = writeln!(s, "![{}]({}/{})\n", p.title, r.study.name, p.file);
        }
    }
    s.push_str(DIFFERENCES);
    s
}

/// What the presets stand for, in the side-by-side report.
const PRESETS_TEXT: &str = "`release`: the defaults of the `[model]` table (the original release's choices: every knower in range answers, anyone in range of the responder eavesdrops). `paper`: the paper's Definitions 1-2 and the proof of Proposition 1 read literally: one responder answers a query (`responders = first`) and only a robot in range of both the querier and the responder eavesdrops (`eavesdrop = both`). Everything else is the same, trial for trial (the same seeds).";

/// `REPORT.md` of the same studies run under several presets: every claim's
/// verdict under each side by side, and what changed between them. Each
/// preset's own REPORT.md (in its folder) has the tests in full.
pub fn presets(sides: &[(String, Vec<StudyResult>)], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction of the IKT-BT paper's section 5, under each preset\n");
    let _ = writeln!(s, "Command: `{command}`\n");
    let _ = writeln!(s, "{PRESETS_TEXT}\n");
    let evaluated: Vec<(&str, Vec<Evaluated>)> = sides
        .iter()
        .map(|(name, rs)| {
            let refs: Vec<&StudyResult> = rs.iter().filter(|r| r.study.variants.is_empty()).collect();
            let _ = write!(s, "**{name}** ([its report]({name}/REPORT.md)): ");
            s.push_str(&header(&refs));
            (name.as_str(), evaluate_all(&refs))
        })
        .collect();
    let _ = writeln!(s, "{METHOD}\n");
    let names: Vec<&str> = evaluated.iter().map(|(n, _)| *n).collect();
    let _ = writeln!(
        s,
        "| study | claim | where in the paper | {} | what changed |\n|---|---|---|{}---|",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    let Some((_, first)) = evaluated.first() else { return s };
    for ev in first {
        let same: Vec<Option<&Evaluated>> =
            evaluated.iter().map(|(_, all)| all.iter().find(|e| e.study == ev.study && e.claim == ev.claim)).collect();
        let verdicts: Vec<&str> = same.iter().map(|e| e.map_or("-", |e| e.verdict().text())).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            ev.study,
            ev.claim.title(),
            ev.claim.place(),
            verdicts.join(" | "),
            changed(&names, &same)
        );
    }
    s.push('\n');
    s
}

/// Between presets: the verdict if it moved, and each side's adjusted p
/// for · against and its deciding part's effect.
fn changed(names: &[&str], evs: &[Option<&Evaluated>]) -> String {
    let verdicts: Vec<Option<Verdict>> = evs.iter().map(|e| e.map(Evaluated::verdict)).collect();
    let moved = verdicts.windows(2).any(|w| w[0] != w[1]);
    let sides: Vec<String> = names
        .iter()
        .zip(evs)
        .map(|(n, e)| match e {
            None => format!("{n}: not run"),
            Some(e) => {
                let decider = e.tests.iter().max_by(|a, b| a.p_for.total_cmp(&b.p_for));
                let effect = decider.map_or(String::new(), |t| format!(", effect {}", num_fmt(t.diff)));
                format!("{n}: p {} · {}{effect}", p_fmt(e.adj_for), p_fmt(e.adj_against))
            }
        })
        .collect();
    let head = if moved { "**verdict moved**; " } else { "" };
    format!("{head}{}", sides.join("; "))
}

/// The sentences of sections 5 and 6 about the results that no claim tests, each with the reason.
fn untested() -> String {
    let mut s = String::from(
        "**Not tested**: every other sentence of sections 5 and 6 that says something about the results \
         (the claims above are the rest; paragraphs counted from 1 within each subsection):\n\n\
         | where | the paper | why not tested |\n|---|---|---|\n",
    );
    for (place, words, why) in crate::claims::UNTESTED {
        let _ = writeln!(s, "| {place} | \"{words}\" | {why} |");
    }
    s.push('\n');
    s
}

/// Each variant against the default, cell by cell (the other grid keys),
/// paired by seed: what the choice changes, apart from any claim.
fn against_default(r: &StudyResult, variants: &[String]) -> String {
    let mut s = String::from("## Each variant against the default, paired by seed\n\n");
    let Some(default) = variants.first() else { return s };
    let cells: Vec<Point> = contexts(r, MODEL);
    let _ = writeln!(
        s,
        "The variant's mean less the default's over the seeds they share (paired t), in each cell of the other \
         grid keys; **bold**: two-sided p below 0.05 over the number of cells in the table (Bonferroni). The \
         default's own mean heads each column.\n"
    );
    let names: Vec<String> = cells.iter().map(ctx_name).collect();
    let alpha = ALPHA / (cells.len() * variants.len().saturating_sub(1)).max(1) as f64;
    for (m, what) in [(SPEED, "speed"), (EQ_PERCENT, "EQ%"), (UPDATES_TOTAL, "updates"), (QUERIES, "queries")] {
        let _ = writeln!(
            s,
            "**{what}** (`{m}`)\n\n| variant | {} |\n|---|{}",
            names.join(" | "),
            "---|".repeat(cells.len())
        );
        let base: Vec<String> = cells
            .iter()
            .map(|c| at(r, c, MODEL, default).map_or("-".into(), |p| e(estimate(&r.values(p, m.name())))))
            .collect();
        let _ = writeln!(s, "| {default} | {} |", base.join(" | "));
        for v in variants.iter().skip(1) {
            let row: Vec<String> = cells
                .iter()
                .map(|c| {
                    let (Some(pv), Some(pd)) = (at(r, c, MODEL, v), at(r, c, MODEL, default)) else {
                        return "-".into();
                    };
                    match compare(r, pv, m, pd, m).0 {
                        Some((d, _)) => {
                            let p = d.p_two_sided();
                            let cell = format!("{:+.3} (p {})", d.d, p_fmt(p));
                            if p < alpha {
                                format!("**{cell}**")
                            } else {
                                cell
                            }
                        }
                        None => "-".into(),
                    }
                })
                .collect();
            let _ = writeln!(s, "| {v} | {} |", row.join(" | "));
        }
        s.push('\n');
    }
    s
}

/// One explanation tried: does a variant move a contradicted claim's own
/// effect (its part most significantly against it) toward the claim?
#[derive(Clone, Debug)]
pub struct Explanation {
    /// The claim contradicted under the default.
    pub claim: Claim,
    /// The part: context · comparison.
    pub part: String,
    /// The variant tried.
    pub variant: String,
    /// The part's effect (a − b) under the default and under the variant.
    pub effect: (f64, f64),
    /// Difference in differences over the shared seeds, signed so that
    /// positive is toward the claim.
    pub toward: Option<Diff>,
    /// One-sided p of a move toward the claim, raw and after Holm over every explanation tried.
    pub p: f64,
    /// After Holm.
    pub adj: f64,
    /// The claim's verdict under the variant.
    pub verdict: Verdict,
}

/// Every explanation of every claim contradicted under the first variant (the
/// default): each other variant, difference in differences paired by seed,
/// Holm over all of them.
pub fn explanations(variants: &[String], all: &[Evaluated]) -> Vec<Explanation> {
    let Some(default) = variants.first() else { return vec![] };
    let mut out = vec![];
    for base in all.iter().filter(|e| e.study == *default && e.verdict() == Verdict::Contradicted) {
        // The claim's own effect: its part most significantly against it (with per-seed effects).
        let Some(own) =
            base.tests.iter().filter(|t| !t.seeds.is_empty()).min_by(|a, b| a.p_against.total_cmp(&b.p_against))
        else {
            continue;
        };
        let sign = match own.assert {
            Assert::Same | Assert::Near(_) => -own.diff.signum(),
            _ => 1.0,
        };
        for v in variants.iter().skip(1) {
            let Some(ev) = all.iter().find(|e| e.study == *v && e.claim == base.claim) else { continue };
            let Some(t) = ev.tests.iter().find(|t| t.context == own.context && t.label == own.label) else {
                continue;
            };
            let (mut a, mut b) = (vec![], vec![]);
            for (seed, x) in &t.seeds {
                if let Some((_, y)) = own.seeds.iter().find(|(s, _)| s == seed) {
                    a.push(sign * x);
                    b.push(sign * y);
                }
            }
            let toward = Diff::paired(&a, &b);
            out.push(Explanation {
                claim: base.claim,
                part: format!("{} · {}", own.context, own.label),
                variant: v.clone(),
                effect: (own.diff, t.diff),
                p: toward.as_ref().map_or(1.0, Diff::p_greater),
                toward,
                adj: 1.0,
                verdict: ev.verdict(),
            });
        }
    }
    let adj = holm(&out.iter().map(|x| x.p).collect::<Vec<_>>());
    for (x, a) in out.iter_mut().zip(adj) {
        x.adj = a;
    }
    out
}

fn explanations_text(variants: &[String], all: &[Evaluated]) -> String {
    let xs = explanations(variants, all);
    let mut s = String::from("## Explanations: which variant moves a contradiction's own effect\n\n");
    let _ = writeln!(
        s,
        "For each claim contradicted under the default, its own effect is its part most significantly against it. Each \
         other variant is compared with the default on that effect seed by seed: (the variant's a − b) − (the default's \
         a − b), the difference in differences, tested one-sided toward the claim by a paired t, Holm over every \
         explanation tried ({}). A variant **drives** a contradiction only where that adjusted p is below {ALPHA}; \
         otherwise the contradiction is **not explained** by it.\n",
        xs.len()
    );
    let untried: Vec<&Evaluated> = variants
        .first()
        .map(|d| {
            all.iter()
                .filter(|e| e.study == *d && e.verdict() == Verdict::Contradicted)
                .filter(|e| !xs.iter().any(|x| x.claim == e.claim))
                .collect()
        })
        .unwrap_or_default();
    for e in &untried {
        let _ = writeln!(
            s,
            "- {}: **not explained**: no part of it compares two grid points seed by seed (a trend over every \
             trial), so there is no per-seed effect to difference; the verdicts per variant above are all there is.",
            e.claim.title()
        );
    }
    if !untried.is_empty() {
        s.push('\n');
    }
    if xs.is_empty() {
        if untried.is_empty() {
            s.push_str("No claim is contradicted under the default: nothing to explain.\n\n");
        }
        return s;
    }
    let _ = writeln!(
        s,
        "| claim | its own effect | variant | a − b: default · variant | moved toward the claim | p · after Holm | verdict under the variant |\n|---|---|---|---|---|---|---|"
    );
    for x in &xs {
        let moved = x.toward.as_ref().map_or("-".into(), |d| format!("{:+.3} ± {:.3}", d.d, d.se));
        let drives = if x.adj < ALPHA { " **drives**" } else { "" };
        let _ = writeln!(
            s,
            "| {} | {} | {}{drives} | {} · {} | {moved} | {} · {} | {} |",
            x.claim.title(),
            x.part,
            x.variant,
            num_fmt(x.effect.0),
            num_fmt(x.effect.1),
            p_fmt(x.p),
            p_fmt(x.adj),
            x.verdict.text()
        );
    }
    s.push('\n');
    let mut claims: Vec<Claim> = xs.iter().map(|x| x.claim).collect();
    claims.dedup();
    for c in claims {
        let of: Vec<&Explanation> = xs.iter().filter(|x| x.claim == c).collect();
        let drivers: Vec<String> = of.iter().filter(|x| x.adj < ALPHA).map(|x| x.variant.clone()).collect();
        let tried: Vec<String> = of.iter().map(|x| x.variant.clone()).collect();
        let gone: Vec<String> = of
            .iter()
            .filter(|x| x.adj < ALPHA && x.verdict != Verdict::Contradicted)
            .map(|x| x.variant.clone())
            .collect();
        if drivers.is_empty() {
            let _ = writeln!(s, "- {}: **not explained** (tried: {}).", c.title(), tried.join(", "));
        } else {
            let gone = if gone.is_empty() { "none".to_string() } else { gone.join(", ") };
            let _ = writeln!(
                s,
                "- {}: driven by {} (a significant move toward the claim, of {} tried); no longer contradicted under: {gone}.",
                c.title(),
                drivers.join(", "),
                tried.len()
            );
        }
    }
    s.push('\n');
    s
}

/// The sensitivity table: every claim of the study under every model variant
/// (grid key `model`), one family of p-values for the whole table.
pub fn sensitivity(r: &StudyResult) -> String {
    let variants: Vec<String> = {
        let mut v: Vec<String> = vec![];
        for p in &r.points {
            if let Some(m) = p.get(MODEL.name()) {
                if !v.iter().any(|x| x == m) {
                    v.push(m.to_string());
                }
            }
        }
        v
    };
    let mut s = String::new();
    let _ = writeln!(s, "# Sensitivity: which claims depend on which set-up choice\n");
    s.push_str(&header(&[r]));
    let _ = writeln!(
        s,
        "Each column changes one set-up choice from the defaults (first column): a `[model]` key, a timer or the arena's scale (the study file's `[variants]`). {METHOD}\n"
    );
    let mut all = vec![];
    for v in &variants {
        let sub = r.only(&[(MODEL.name(), v.as_str())]);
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
    s.push_str(&explanations_text(&variants, &all));
    s.push_str(&against_default(r, &variants));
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
    use crate::study::{Study, Trial};

    /// A one-part claim comparing a and b (Welch).
    fn claim_of(assert: Assert, a: &[f64], b: &[f64]) -> Evaluated {
        let d = Diff::welch(a, b).map(|d| (d, Method::Welch));
        let t = Test::of_diff("c".into(), "l".into(), assert, d, margin_of(a, b), String::new());
        Evaluated::new(Claim::EuAheadOfEbu, "s".into(), String::new(), vec![t])
    }

    #[test]
    fn the_margin_at_which_a_verdict_changes_is_where_its_p_crosses_alpha() {
        let (a, b) = ([10.0, 10.4, 9.6, 10.2, 9.8], [9.0, 9.4, 8.6, 9.2, 8.8]);
        let d = Diff::welch(&a, &b).unwrap();
        // a ≥ b holds at any margin (a is above); a ≈ b holds only past the difference.
        let ge = claim_of(Assert::AtLeast, &a, &b);
        assert_eq!(ge.tests[0].flip.map(|f| f.0), Some(Some(0.0)));
        let same = claim_of(Assert::Same, &a, &b);
        let (holds, against) = same.tests[0].flip.unwrap();
        let (holds, against) = (holds.unwrap(), against.unwrap());
        assert!(holds > 1.0 && against < 1.0, "{holds} {against}");
        assert!(d.p_equivalent(holds + 1e-6) < ALPHA && d.p_equivalent(holds - 1e-3) >= ALPHA);
        assert!(d.p_beyond(against - 1e-6) < ALPHA && d.p_beyond(against + 1e-3) >= ALPHA);
        assert_eq!(same.holds_from(), Some(holds));
        // b ≥ a by 10 %: inferior below a margin, never passes at a small one.
        let (_, inferior) = claim_of(Assert::AtLeast, &b, &a).tests[0].flip.unwrap();
        assert!(inferior.is_some_and(|m| m > 0.0 && m < 1.0));
        assert!(claim_of(Assert::Greater, &a, &b).tests[0].flip.is_none(), "no margin, nothing to move");
    }

    fn part(p_for: f64, p_against: f64) -> Test {
        let mut t = Test::of_diff("c".into(), "l".into(), Assert::Greater, None, 0.0, String::new());
        (t.p_for, t.p_against) = (p_for, p_against);
        t
    }

    const LOW: [f64; 8] = [10.0, 11.0, 9.0, 10.5, 9.5, 10.2, 9.8, 10.0];
    const HIGH: [f64; 8] = [20.0, 21.0, 19.0, 20.5, 19.5, 20.2, 19.8, 20.0];

    #[test]
    fn orders_hold_only_when_significant_in_their_direction() {
        assert_eq!(claim_of(Assert::Greater, &HIGH, &LOW).verdict(), Verdict::Holds);
        assert_eq!(claim_of(Assert::Greater, &LOW, &HIGH).verdict(), Verdict::Contradicted);
        let close: Vec<f64> = LOW.iter().rev().map(|x| x + 0.05).collect();
        assert_eq!(claim_of(Assert::Greater, &close, &LOW).verdict(), Verdict::NotShown);
    }

    #[test]
    fn at_least_is_non_inferiority_and_contradicted_only_when_inferior_beyond_the_margin() {
        assert_eq!(claim_of(Assert::AtLeast, &HIGH, &LOW).verdict(), Verdict::Holds);
        assert_eq!(claim_of(Assert::AtLeast, &LOW, &HIGH).verdict(), Verdict::Contradicted);
        // Equal means with little spread: non-inferior within 10%.
        assert_eq!(claim_of(Assert::AtLeast, &LOW, &LOW).verdict(), Verdict::Holds);
        // Below by 5% (inside the 10% margin), significantly: not a contradiction, and not shown.
        let lower: Vec<f64> = LOW.iter().map(|x| x * 0.95).collect();
        let c = claim_of(Assert::AtLeast, &lower, &LOW);
        assert!(c.tests[0].p_against > 0.5, "{}", c.tests[0].p_against);
        assert_ne!(c.verdict(), Verdict::Contradicted);
        assert_eq!(claim_of(Assert::AtLeast, &[1.0, 30.0], &[10.0, 20.0]).verdict(), Verdict::NotShown);
    }

    #[test]
    fn no_difference_is_contradicted_only_by_a_difference_significantly_beyond_the_margin() {
        assert_eq!(claim_of(Assert::Same, &LOW, &LOW).verdict(), Verdict::Holds);
        assert_eq!(claim_of(Assert::Same, &LOW, &HIGH).verdict(), Verdict::Contradicted);
        // Wild spread: neither equivalence nor a difference beyond the margin is shown.
        assert_eq!(claim_of(Assert::Same, &[1.0, 30.0], &[10.0, 20.0]).verdict(), Verdict::NotShown);
        // A real difference of 12% with a 10% margin but large noise: not shown, not contradicted.
        let noisy_a = [8.0, 14.0, 9.0, 15.0, 10.0, 13.0];
        let noisy_b: Vec<f64> = noisy_a.iter().map(|x| x * 1.12).collect();
        let noisy_b: Vec<f64> = noisy_b.iter().rev().copied().collect();
        assert_eq!(claim_of(Assert::Same, &noisy_a, &noisy_b).verdict(), Verdict::NotShown);
    }

    #[test]
    fn a_claim_of_several_parts_is_an_intersection_union_test() {
        let e = Evaluated::new(Claim::QraSlowest, "s".into(), String::new(), vec![part(0.01, 0.9), part(0.04, 0.8)]);
        assert_eq!(e.p_for(), 0.04, "the largest part's p");
        assert_eq!(e.verdict(), Verdict::Holds);
        let e = Evaluated::new(Claim::QraSlowest, "s".into(), String::new(), vec![part(1e-9, 0.9), part(0.2, 0.7)]);
        assert_eq!(e.verdict(), Verdict::NotShown, "one part not shown: the claim is not shown");
        // Against: the smallest part's p times the parts.
        let e = Evaluated::new(Claim::QraSlowest, "s".into(), String::new(), vec![part(0.5, 0.02), part(0.5, 0.9)]);
        assert_eq!(e.p_against(), 0.04);
        assert_eq!(e.verdict(), Verdict::Contradicted);
        let e = Evaluated::new(Claim::QraSlowest, "s".into(), String::new(), vec![]);
        assert_eq!(e.verdict(), Verdict::NotShown);
    }

    #[test]
    fn holm_runs_over_claims_not_over_their_parts() {
        let claim = |p: f64, parts: usize| {
            Evaluated::new(Claim::QraSlowest, "s".into(), String::new(), (0..parts).map(|_| part(p, 1.0)).collect())
        };
        // Three claims of p 0.01, 0.02, 0.04 (however many parts): Holm gives 0.03, 0.04, 0.04.
        let mut fam = vec![claim(0.01, 5), claim(0.02, 1), claim(0.04, 7)];
        adjust(&mut fam);
        let adj: Vec<f64> = fam.iter().map(|e| e.adj_for).collect();
        assert!((adj[0] - 0.03).abs() < 1e-12 && (adj[1] - 0.04).abs() < 1e-12 && (adj[2] - 0.04).abs() < 1e-12);
        assert!(fam.iter().all(|e| e.verdict() == Verdict::Holds));
        // Ten claims of p 0.02 each: none holds.
        let mut fam: Vec<Evaluated> = (0..10).map(|_| claim(0.02, 1)).collect();
        adjust(&mut fam);
        assert!(fam.iter().all(|e| e.verdict() == Verdict::NotShown));
    }

    /// A study result with two modality points whose trials share seeds.
    fn paired_study(eu: &[f64], ebu: &[f64]) -> StudyResult {
        let text = "name = \"s\"\nscenario = \"x.toml\"\nclaims = [\"eu_ahead_of_ebu\"]\n[grid]\nmodality = [\"EU\", \"EBU\"]\n";
        let study: Study = toml::from_str(text).expect("a study");
        // A 5-tick run of the smoke scenario (`ikt run scenarios/smoke.toml --set ticks=5
        // --layout tasks --transport mem`): every field real, the one metric set below.
        let base: ikt_world::metrics::Summary =
            serde_json::from_str(include_str!("testdata/smoke_summary.json")).expect("a summary");
        let mut trials = vec![];
        for (point, xs) in [eu, ebu].into_iter().enumerate() {
            for (i, x) in xs.iter().enumerate() {
                let mut summary = base.clone();
                summary.collected_over_time = *x;
                let metrics = crate::study::TrialMetrics::of(&summary);
                trials.push(Trial { point, seed: 100 + i as u64, metrics, rows: vec![] });
            }
        }
        let points = ["EU", "EBU"].iter().map(|m| Point(vec![("modality".into(), m.to_string())])).collect();
        StudyResult {
            study,
            points,
            trials,
            failures: vec![],
            dir: "/nonexistent".into(),
            wall: 0.0,
            reused: 0,
            from_csv: 0,
        }
    }

    #[test]
    fn points_that_share_seeds_are_compared_paired() {
        // EU is EBU + 1 (± 0.1) on every seed, but seeds differ by up to 90: Welch sees
        // nothing, the pairs see it all.
        let ebu = [10.0, 50.0, 90.0, 30.0, 70.0, 20.0];
        let eu: Vec<f64> = ebu.iter().zip([0.9, 1.1, 1.0, 0.95, 1.05, 1.0]).map(|(x, d)| x + d).collect();
        let r = paired_study(&eu, &ebu);
        let ev = evaluate(&r, Claim::EuAheadOfEbu);
        assert_eq!(ev.tests.len(), 1);
        assert_eq!(ev.tests[0].method, Method::Paired);
        assert_eq!(ev.verdict(), Verdict::Holds);
        let welch = Diff::welch(&eu, &ebu).unwrap();
        assert!(welch.p_greater() > 0.3, "Welch would not see it: {}", welch.p_greater());
        // Seeds not shared: Welch.
        let mut r = paired_study(&eu, &ebu);
        for t in r.trials.iter_mut().filter(|t| t.point == 1) {
            t.seed += 1000;
        }
        let ev = evaluate(&r, Claim::EuAheadOfEbu);
        assert_eq!(ev.tests[0].method, Method::Welch);
        assert_eq!(ev.verdict(), Verdict::NotShown);
    }

    /// A claim contradicted under the default, tried against two variants:
    /// one moves its effect toward the claim on every seed, one does not.
    #[test]
    fn an_explanation_is_a_difference_in_differences_paired_by_seed_and_holm_adjusted() {
        let seeds: Vec<u64> = (0..8).collect();
        let wobble = [0.3, -0.2, 0.1, -0.4, 0.2, 0.0, -0.1, 0.3];
        let part = |effects: &[f64]| {
            let zero = vec![0.0; effects.len()];
            let d = Diff::paired(effects, &zero).map(|d| (d, Method::Paired));
            let t = Test::of_diff("all".into(), "eq_percent: EU > QRU".into(), Assert::Greater, d, 0.0, String::new());
            t.seeded(seeds.iter().copied().zip(effects.iter().copied()).collect())
        };
        let default: Vec<f64> = wobble.iter().map(|w| -5.0 + w).collect();
        let moved: Vec<f64> = default.iter().zip(wobble.iter().rev()).map(|(x, w)| x + 4.0 + w).collect();
        let still: Vec<f64> = default.iter().zip(wobble.iter().rev()).map(|(x, w)| x + w).collect();
        let ev =
            |name: &str, xs: &[f64]| Evaluated::new(Claim::EqOrderEbuQruEu, name.into(), String::new(), vec![part(xs)]);
        let all = vec![ev("default", &default), ev("x", &moved), ev("y", &still)];
        assert_eq!(all[0].verdict(), Verdict::Contradicted);
        let variants: Vec<String> = ["default", "x", "y"].iter().map(|s| s.to_string()).collect();
        let xs = explanations(&variants, &all);
        assert_eq!(xs.len(), 2, "one explanation per other variant");
        let (x, y) = (&xs[0], &xs[1]);
        let mean_wobble = wobble.iter().sum::<f64>() / 8.0;
        assert!((x.toward.as_ref().unwrap().d - 4.0 - mean_wobble).abs() < 1e-9, "the mean move, seed by seed");
        assert!(x.adj < ALPHA && x.adj >= x.p, "{x:?}");
        assert!(y.adj >= ALPHA, "{y:?}");
        let text = explanations_text(&variants, &all);
        assert!(text.contains("driven by x (") && !text.contains("driven by x, y"), "{text}");
        // Nothing contradicted: nothing explained, and the report says so.
        let fine = vec![ev("default", &moved.iter().map(|x| x + 10.0).collect::<Vec<_>>()), ev("x", &moved)];
        assert!(explanations(&variants[..2], &fine).is_empty());
    }

    #[test]
    fn the_presets_report_sets_each_claims_verdicts_side_by_side_and_says_what_moved() {
        let ebu = [10.0, 50.0, 90.0, 30.0, 70.0, 20.0];
        let eu: Vec<f64> = ebu.iter().map(|x| x + 1.0 + x / 1000.0).collect();
        let sides = vec![
            ("release".to_string(), vec![paired_study(&eu, &ebu)]),
            ("paper".to_string(), vec![paired_study(&ebu, &eu)]),
        ];
        let text = presets(&sides, "ikt sweep s.toml --presets release,paper");
        let row = text.lines().find(|l| l.starts_with("| s | ")).expect("the claim's row");
        let cells: Vec<&str> = row.split(" | ").collect();
        assert_eq!((cells[3], cells[4]), ("**holds**", "**contradicted**"), "{row}");
        assert!(cells[5].starts_with("**verdict moved**; release: p "), "{row}");
        assert!(text.contains("(release/REPORT.md)") && text.contains("(paper/REPORT.md)"));
        // The same data on both sides: nothing moved.
        let same = vec![
            ("release".to_string(), vec![paired_study(&eu, &ebu)]),
            ("paper".to_string(), vec![paired_study(&eu, &ebu)]),
        ];
        assert!(!presets(&same, "c").contains("verdict moved"));
    }

    #[test]
    fn a_study_report_and_the_combined_report_give_a_claim_the_same_verdict() {
        let ebu = [10.0, 50.0, 90.0, 30.0, 70.0, 20.0];
        let eu: Vec<f64> = ebu.iter().map(|x| x + 1.0 + x / 1000.0).collect();
        let (a, b) = (paired_study(&eu, &ebu), paired_study(&ebu, &eu));
        let alone = evaluate_all(&[&a]);
        let together = evaluate_all(&[&a, &b]);
        assert_eq!(alone[0].verdict(), together[0].verdict());
        assert_eq!(alone[0].adj_for, together[0].adj_for, "the family is the study's claims in both");
        assert!(study_report(&a).contains(alone[0].verdict().text()));
    }
}
