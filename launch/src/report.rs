//! The Markdown report: for each claim of the paper a study tests, the
//! measured numbers with 95% confidence intervals and a verdict. Two means
//! differ only when their intervals do not overlap; otherwise we cannot tell.

use crate::stats::{linear_fit, Estimate};
use crate::sweep::{Point, StudyResult};
use serde::Deserialize;
use std::fmt::Write;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Claim {
    /// QRA takes the longest to collect the targets.
    QraSlowest,
    /// EU and EBU collect faster than QRU.
    IndirectFasterThanQru,
    /// EU is (slightly) ahead of EBU.
    EuAheadOfEbu,
    /// EQ% is lowest for QRA.
    EqLowestForQra,
    /// Cumulative updates grow linearly with the opportunities.
    UpdatesLinearInOpportunities,
    /// Longer t_m moves updates from queries to the buffer.
    LongerTmMovesUpdatesToBuffer,
    /// Longer t_m speeds EBU up.
    LongerTmSpeedsEbu,
    /// Proposition 1: n_q(QRA) > n_q(QRU) >= n_q(EU or EBU).
    Proposition1,
    /// Proposition 2: n_u(EBU) <= n_u(EU).
    Proposition2,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Holds,
    DoesNotHold,
    CannotTell,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "**holds**",
            Verdict::DoesNotHold => "**does not hold**",
            Verdict::CannotTell => "**cannot tell**",
        }
    }
    /// All of them: fails if any fails, unknown if any is unknown.
    fn all(vs: &[Verdict]) -> Verdict {
        if vs.contains(&Verdict::DoesNotHold) {
            Verdict::DoesNotHold
        } else if vs.contains(&Verdict::CannotTell) || vs.is_empty() {
            Verdict::CannotTell
        } else {
            Verdict::Holds
        }
    }
}

/// Speed of collection: targets collected averaged over the run (the area
/// under the paper's collection curves), higher is faster. It needs no trial
/// to finish, unlike the tick of completion.
const SPEED_METRIC: &str = "collected_over_time";
const SPEED: &str = "Targets collected, averaged over the ticks of the run (the area under the collection curve divided by the tick cap; higher is faster):";

fn e(x: Estimate) -> String {
    if x.mean.abs() >= 100.0 {
        format!("{:.0} ± {:.0}", x.mean, x.ci)
    } else {
        format!("{:.1} ± {:.1}", x.mean, x.ci)
    }
}

/// a < b with non-overlapping intervals: Holds; a > b so: DoesNotHold.
fn less(a: Estimate, b: Estimate) -> Verdict {
    if a.hi() < b.lo() {
        Verdict::Holds
    } else if a.lo() > b.hi() {
        Verdict::DoesNotHold
    } else {
        Verdict::CannotTell
    }
}

/// a > b with non-overlapping intervals.
fn more(a: Estimate, b: Estimate) -> Verdict {
    less(b, a)
}

/// a <= b: Holds unless a is clearly greater.
fn at_most(a: Estimate, b: Estimate) -> Verdict {
    if a.lo() > b.hi() {
        Verdict::DoesNotHold
    } else {
        Verdict::Holds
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
    if c.0.is_empty() {
        "all".into()
    } else {
        c.label()
    }
}

/// Compare a metric across modalities in every context; `test` decides per context.
fn by_modality(
    r: &StudyResult,
    metric: &str,
    mods: &[&str],
    out: &mut String,
    test: impl Fn(&dyn Fn(&str) -> Estimate) -> Verdict,
) -> Verdict {
    let _ = writeln!(out, "\n| context | {} | verdict |", mods.join(" | "));
    let _ = writeln!(out, "|---|{}---|", "---|".repeat(mods.len()));
    let mut vs = vec![];
    for c in contexts(r, "modality") {
        let ps: Vec<Option<usize>> = mods.iter().map(|m| at(r, &c, "modality", m)).collect();
        if ps.iter().any(Option::is_none) {
            continue;
        }
        let get = |m: &str| -> Estimate {
            let i = mods.iter().position(|x| *x == m).expect("known modality");
            r.estimate(ps[i].expect("present"), metric)
        };
        let v = test(&get);
        vs.push(v);
        let cells: Vec<String> = mods.iter().map(|m| e(get(m))).collect();
        let _ = writeln!(out, "| {} | {} | {} |", ctx_name(&c), cells.join(" | "), v.text());
    }
    Verdict::all(&vs)
}

fn numeric(s: &str) -> f64 {
    s.parse().unwrap_or(f64::NAN)
}

/// A metric against a numeric grid key, per context (modality): the fit, and the ends.
fn trend(r: &StudyResult, key: &str, metric: &str, out: &mut String) -> Vec<(String, f64, f64, Estimate, Estimate)> {
    let mut rows = vec![];
    for c in contexts(r, key) {
        let mut pts: Vec<(f64, Estimate)> = r
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| c.0.iter().all(|(k, v)| p.get(k) == Some(v)))
            .filter_map(|(i, p)| p.get(key).map(|x| (numeric(x), r.estimate(i, metric))))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        if pts.len() < 2 {
            continue;
        }
        let (xs, ys): (Vec<f64>, Vec<f64>) = pts.iter().map(|(x, e)| (*x, e.mean)).unzip();
        let (_, slope, r2) = linear_fit(&xs, &ys);
        let series: Vec<String> = pts.iter().map(|(x, v)| format!("{x}: {}", e(*v))).collect();
        let _ = writeln!(out, "- {} — {metric}: {} (slope {slope:.4}, R² {r2:.3})", ctx_name(&c), series.join("; "));
        rows.push((ctx_name(&c), slope, r2, pts[0].1, pts[pts.len() - 1].1));
    }
    rows
}

pub fn claim(r: &StudyResult, c: Claim) -> (String, Verdict) {
    let mut s = String::new();
    let v = match c {
        Claim::QraSlowest => {
            let _ = writeln!(s, "### QRA is the slowest to collect the targets\n{SPEED}");
            by_modality(r, SPEED_METRIC, &["QRA", "QRU", "EU", "EBU"], &mut s, |g| {
                Verdict::all(&["QRU", "EU", "EBU"].map(|m| more(g(m), g("QRA"))))
            })
        }
        Claim::IndirectFasterThanQru => {
            let _ = writeln!(s, "### EU and EBU collect faster than QRU\n{SPEED}");
            by_modality(r, SPEED_METRIC, &["QRU", "EU", "EBU"], &mut s, |g| {
                Verdict::all(&[more(g("EU"), g("QRU")), more(g("EBU"), g("QRU"))])
            })
        }
        Claim::EuAheadOfEbu => {
            let _ = writeln!(s, "### EU is slightly ahead of EBU\n{SPEED}");
            by_modality(r, SPEED_METRIC, &["EU", "EBU"], &mut s, |g| more(g("EU"), g("EBU")))
        }
        Claim::EqLowestForQra => {
            let _ = writeln!(
                s,
                "### EQ% is lowest for QRA\nEffective queries (queries that got at least one response), in %:"
            );
            by_modality(r, "eq_percent", &["QRA", "QRU", "EU", "EBU"], &mut s, |g| {
                Verdict::all(&["QRU", "EU", "EBU"].map(|m| less(g("QRA"), g(m))))
            })
        }
        Claim::Proposition1 => {
            let _ = writeln!(s, "### Proposition 1: n_q(QRA) > n_q(QRU) ≥ n_q(EU), n_q(EBU)\nCumulative queries:");
            by_modality(r, "queries", &["QRA", "QRU", "EU", "EBU"], &mut s, |g| {
                Verdict::all(&[less(g("QRU"), g("QRA")), at_most(g("EU"), g("QRU")), at_most(g("EBU"), g("QRU"))])
            })
        }
        Claim::Proposition2 => {
            let _ = writeln!(
                s,
                "### Proposition 2: n_u(EBU) ≤ n_u(EU)\nUpdates through eavesdropping (EU: merged at once; EBU: merged from the buffer), then all updates:"
            );
            let _ = writeln!(s, "\nEavesdrop-derived updates (EBU's buffer updates vs EU's eavesdrop updates):");
            let mut t = String::new();
            let _ = writeln!(t, "\n| context | EU (eavesdrop) | EBU (buffer) | verdict |\n|---|---|---|---|");
            let mut vs = vec![];
            for c in contexts(r, "modality") {
                let (Some(eu), Some(ebu)) = (at(r, &c, "modality", "EU"), at(r, &c, "modality", "EBU")) else {
                    continue;
                };
                let (a, b) = (r.estimate(eu, "updates_eavesdrop"), r.estimate(ebu, "updates_buffer"));
                let v = at_most(b, a);
                vs.push(v);
                let _ = writeln!(t, "| {} | {} | {} | {} |", ctx_name(&c), e(a), e(b), v.text());
            }
            s.push_str(&t);
            let _ = writeln!(s, "\nAll updates:");
            let total = by_modality(r, "updates_total", &["EU", "EBU"], &mut s, |g| at_most(g("EBU"), g("EU")));
            vs.push(total);
            Verdict::all(&vs)
        }
        Claim::UpdatesLinearInOpportunities => {
            let _ = writeln!(s, "### Updates grow linearly with opportunities\nCumulative updates against targets per colour (a linear fit of the means):\n");
            let rows = trend(r, "targets.each", "updates_total", &mut s);
            let vs: Vec<Verdict> = rows
                .iter()
                .map(|(_, slope, r2, _, _)| {
                    if *slope > 0.0 && *r2 >= 0.9 {
                        Verdict::Holds
                    } else if *slope <= 0.0 || *r2 < 0.7 {
                        Verdict::DoesNotHold
                    } else {
                        Verdict::CannotTell
                    }
                })
                .collect();
            let _ = writeln!(s, "\nVerdict rule: positive slope and R² ≥ 0.9 holds; slope ≤ 0 or R² < 0.7 does not. Updates cannot exceed (robots without prior knowledge) × 4 colours, so a modality that saturates that ceiling bends the line.");
            Verdict::all(&vs)
        }
        Claim::LongerTmMovesUpdatesToBuffer => {
            let _ =
                writeln!(s, "### Longer t_m moves updates from queries to the buffer\nShortest against longest t_m:\n");
            let b = trend(r, "buffer_ttl", "updates_buffer", &mut s);
            let q = trend(r, "buffer_ttl", "updates_query", &mut s);
            let mut vs: Vec<Verdict> = b.iter().map(|(_, _, _, lo, hi)| less(*lo, *hi)).collect();
            vs.extend(q.iter().map(|(_, _, _, lo, hi)| less(*hi, *lo)));
            Verdict::all(&vs)
        }
        Claim::LongerTmSpeedsEbu => {
            let _ = writeln!(s, "### Longer t_m speeds EBU up\n{SPEED} Shortest against longest t_m:\n");
            let rows = trend(r, "buffer_ttl", SPEED_METRIC, &mut s);
            Verdict::all(&rows.iter().map(|(_, _, _, lo, hi)| less(*lo, *hi)).collect::<Vec<_>>())
        }
    };
    let _ = writeln!(s, "\nVerdict: {}.", v.text());
    (s, v)
}

const DIFFERENCES: &str = "\
## Where this implementation differs from the paper or the original simulator
- EBU has a real per-message timer t_m (definition 3); the original release had no EBU message timer.
- Received knowledge is parsed as data against the agent's registry (stringBT); the original compiled received text as C# at run time.
- After an unanswered query a robot leaves targets alone for the no-look window (otherwise it would re-query the same target at once, forever).
- An EBU robot buffers only knowledge it does not have; an identical s_q replaces the older message (its timer restarts).
- Collision avoidance holds one heading per episode (until the robot has moved 30 units); re-deciding every tick livelocked robots at the edge of the front sensors.
- Loss (0 in the paper's studies) drops all of one sender's messages of a tick for one hearer.
";

pub fn study_report(r: &StudyResult) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Study: {} — {}\n", r.study.name, r.study.title);
    let trials = r.trials.len();
    let _ = writeln!(
        s,
        "{} grid points, {trials} trials ({} failed; {} run now in {:.0} s, {} reused from an earlier invocation).\n",
        r.points.len(),
        r.failures.len(),
        trials - r.reused,
        r.wall,
        r.reused
    );
    for f in &r.failures {
        let _ = writeln!(s, "- failed: {f}");
    }
    for c in &r.study.claims {
        s.push_str(&claim(r, *c).0);
        s.push('\n');
    }
    for p in &r.study.plot {
        let _ = writeln!(s, "![{}]({})\n", p.title, p.file);
    }
    s
}

pub fn combined(rs: &[StudyResult], wall: f64, command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction of the IKT-BT paper's four studies\n");
    let trials: usize = rs.iter().map(|r| r.trials.len()).sum();
    let failed: usize = rs.iter().map(|r| r.failures.len()).sum();
    let reused: usize = rs.iter().map(|r| r.reused).sum();
    let _ = writeln!(
        s,
        "Command: `{command}`\n\n{trials} trials ({failed} failed); {} run by this invocation in {wall:.0} s, {reused} reused from an earlier one (finished trials are never rerun).\n",
        trials - reused
    );
    let _ = writeln!(s, "| study | claim | verdict |\n|---|---|---|");
    // Each claim is evaluated once: its verdict goes in the table, its text below.
    let mut sections = String::new();
    for r in rs {
        let _ = writeln!(sections, "## {} — {}\n", r.study.name, r.study.title);
        for c in &r.study.claims {
            let (text, v) = claim(r, *c);
            let title = text.lines().next().unwrap_or("").trim_start_matches("### ");
            let _ = writeln!(s, "| {} | {} | {} |", r.study.name, title, v.text());
            sections.push_str(&text);
            sections.push('\n');
        }
        for p in &r.study.plot {
            let _ = writeln!(sections, "![{}]({}/{})\n", p.title, r.study.name, p.file);
        }
    }
    s.push('\n');
    s.push_str(&sections);
    s.push_str(DIFFERENCES);
    s
}
