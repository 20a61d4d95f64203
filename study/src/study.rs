//! What a study is and what it yields: the study file (grid, variants, seeds,
//! claims, plots), its grid points, finished trials and the metrics read from
//! them. `sweep` runs studies; `report` and `plots` read their results.

use crate::claims::Claim;
pub use crate::grid::{key, GridKey};
use crate::stats::{estimate, Estimate};
use ikt_wire::counters::Counters;
use ikt_world::metrics::{Row, Summary};
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
/// What a plot shows.
pub enum PlotKind {
    /// A row field over ticks, one line (with its 95% CI band) per grid point.
    Timeseries,
    /// A metric against a grid key, one line per value of `series`, with CI bars.
    Lines,
    /// Metrics stacked in bars per value of `x`, bars side by side per `series`.
    Stacked,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// One `[[plot]]` of a study file.
pub struct PlotSpec {
    /// Its kind.
    pub kind: PlotKind,
    /// PNG file name (the CSV beside it shares the name).
    pub file: String,
    #[serde(default)]
    /// Title above the plot.
    pub title: String,
    /// Grid key on the x axis (lines, stacked).
    #[serde(default)]
    pub x: Option<String>,
    /// Grid key whose values are the lines or the bars of a group.
    #[serde(default)]
    pub series: Option<String>,
    /// Metrics (see `study::metrics`, or `ikt metrics`); for a timeseries, one
    /// `timeseries.csv` column (`collected` and `updates` stand for `total` and `updates_total`).
    #[serde(default)]
    pub y: Vec<String>,
    #[serde(default)]
    /// Label of the y axis (default: the metric's).
    pub ylabel: String,
    #[serde(default)]
    /// Label of the x axis (default: the grid key).
    pub xlabel: String,
    /// Only the grid points with these values (other grid keys fixed), e.g. { modality = "EU" }.
    #[serde(default)]
    pub at: std::collections::BTreeMap<String, String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// A study file: a base scenario, a grid of parameters, trials, plots and claims.
pub struct Study {
    /// Its name (the folder of its results).
    pub name: String,
    #[serde(default)]
    /// Title for the report.
    pub title: String,
    /// The base scenario, relative to the study file.
    pub scenario: PathBuf,
    #[serde(default = "twenty")]
    /// Trials per grid point.
    pub trials: u32,
    /// Seeds are first_seed, first_seed + 1, ... Each study has its own (by
    /// default derived from its name), so studies are independent replications.
    pub first_seed: Option<u64>,
    /// Overrides for every trial.
    #[serde(default)]
    pub set: toml::Table,
    /// Parameter -> values; the study runs their cartesian product.
    /// `targets.each` sets all four colours at once.
    pub grid: toml::Table,
    #[serde(default)]
    /// Plots to draw.
    pub plot: Vec<PlotSpec>,
    /// Claims of the paper this study tests (see `report`).
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// Named sets of overrides, run as one more grid key `model` (the
    /// sensitivity study): name -> { "model.responders" = "first", ... }.
    #[serde(default)]
    pub variants: toml::Table,
}

fn twenty() -> u32 {
    20
}

impl Study {
    /// What serde cannot check: every plot's `x`, `series` and `at` name a
    /// grid key, and its `y` a metric.
    pub fn check(&self) -> Result<(), String> {
        let is_key = |k: &str| self.grid.contains_key(k) || (k == "model" && !self.variants.is_empty());
        for p in &self.plot {
            if let Some(k) = p.at.keys().find(|k| !is_key(k)) {
                return Err(format!("plot {}: at.{k} is not a grid key", p.file));
            }
            for (what, k) in [("x", &p.x), ("series", &p.series)] {
                if let Some(k) = k.as_deref().filter(|k| !is_key(k)) {
                    return Err(format!("plot {}: {what} = {k:?} is not a grid key", p.file));
                }
            }
            let known = |m: &str| match p.kind {
                PlotKind::Timeseries => Row::default().value(column(m)).is_some(),
                _ => is_metric(m),
            };
            if let Some(m) = p.y.iter().find(|m| !known(m)) {
                return Err(format!("plot {}: y = {m:?} is not a metric (`ikt metrics` lists them)", p.file));
            }
        }
        // A claim reads grid keys: one the grid lacks is an error now, not
        // "no grid point" in the report after the trials.
        for c in &self.claims {
            if let Some(k) = c.needs().iter().find(|k| !is_key(k.name())) {
                return Err(format!(
                    "claim {:?} ({}): needs `{k}` in [grid], which this study does not vary",
                    c,
                    c.title()
                ));
            }
        }
        Ok(())
    }

    /// The first seed: given, or derived from the name (FNV-1a), so that two
    /// studies share no trial unless they say so.
    pub fn seed_base(&self) -> u64 {
        self.first_seed.unwrap_or_else(|| {
            let h =
                self.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
            1 + (h % 1_000_000) * 1000
        })
    }
}

/// A metric the report names. Only the constants of [`metric`](mod@metric) exist (the
/// field is private), and a test checks each against [`metrics`]: a misspelt
/// metric in a claim does not compile, an unknown one cannot be added unseen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Metric(&'static str);

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl Metric {
    /// Its name in `trials.csv`, `aggregate.csv` and `ikt metrics`.
    pub const fn name(self) -> &'static str {
        self.0
    }
}

/// The metrics the report's claims read.
pub mod metric {
    use super::Metric;
    /// Targets collected over time: the paper's speed.
    pub const SPEED: Metric = Metric("collected_over_time");
    /// Effective queries, %.
    pub const EQ_PERCENT: Metric = Metric("eq_percent");
    /// The share of robot pairs within radio range.
    pub const COVERAGE: Metric = Metric("coverage");
    /// Every update.
    pub const UPDATES_TOTAL: Metric = Metric("updates_total");
    /// Updates from answers to one's own queries.
    pub const UPDATES_QUERY: Metric = Metric("updates_query");
    /// EBU's updates from its buffer.
    pub const UPDATES_BUFFER: Metric = Metric("updates_buffer");
    /// EU's updates from overheard answers.
    pub const UPDATES_EAVESDROP: Metric = Metric("updates_eavesdrop");
    /// Queries.
    pub const QUERIES: Metric = Metric("queries");
    /// Queries that got an answer.
    pub const EFFECTIVE_QUERIES: Metric = Metric("effective_queries");
    /// Updates from queries over all updates.
    pub const SHARE_QUERY: Metric = Metric("share_query");
    /// Merged subtrees that send their colour to another zone.
    pub const WRONG_UPDATES: Metric = Metric("wrong_updates");
    /// Every one of them.
    pub const ALL: [Metric; 10] = [
        WRONG_UPDATES,
        SPEED,
        EQ_PERCENT,
        UPDATES_TOTAL,
        UPDATES_QUERY,
        UPDATES_BUFFER,
        UPDATES_EAVESDROP,
        QUERIES,
        EFFECTIVE_QUERIES,
        SHARE_QUERY,
    ];
}

/// The `timeseries.csv` column a time-series plot's `y` names.
pub fn column(y: &str) -> &str {
    match y {
        "collected" => "total",
        "updates" => "updates_total",
        c => c,
    }
}

/// One grid point: its parameter values, in grid order.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Point(pub Vec<(String, String)>);

impl Point {
    /// The value of grid key `k`.
    pub fn get(&self, k: &str) -> Option<&str> {
        self.0.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
    }
    /// `key=value, ...` for legends.
    pub fn label(&self) -> String {
        self.0.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ")
    }
    /// The folder name of its trials.
    pub fn dir(&self) -> String {
        let s: Vec<String> = self.0.iter().map(|(k, v)| format!("{}-{}", k.replace('.', "_"), v)).collect();
        if s.is_empty() {
            "base".into()
        } else {
            s.join("_")
        }
    }
    /// Its values as `--set` overrides (a variant expands to its keys).
    pub fn sets(&self, variants: &toml::Table) -> Vec<String> {
        let mut v = vec![];
        for (k, val) in &self.0 {
            if k == "model" {
                if let Some(toml::Value::Table(t)) = variants.get(val) {
                    v.extend(t.iter().map(|(k, x)| format!("{k}={}", value_text(x))));
                }
            } else if k == "targets.each" {
                for c in ["red", "green", "yellow", "blue"] {
                    v.push(format!("targets.{c}={val}"));
                }
            } else {
                v.push(format!("{k}={val}"));
            }
        }
        v
    }
}

/// A TOML value as an override's text.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The cartesian product of the grid (and the variants, as grid key `model`).
pub fn points(grid: &toml::Table, variants: &toml::Table) -> Result<Vec<Point>, String> {
    let mut pts = vec![Point(vec![])];
    let mut dims: Vec<(String, Vec<toml::Value>)> = vec![];
    if !variants.is_empty() {
        for (name, v) in variants {
            if !v.is_table() {
                return Err(format!("variants.{name}: expected a table of overrides"));
            }
        }
        // The defaults first, the alternatives after them.
        let mut names: Vec<&String> = variants.keys().collect();
        names.sort_by_key(|n| *n != "default");
        dims.push(("model".into(), names.into_iter().map(|k| toml::Value::String(k.clone())).collect()));
    }
    for (k, vals) in grid {
        let vals = vals.as_array().ok_or_else(|| format!("grid.{k}: expected a list of values"))?;
        dims.push((k.clone(), vals.clone()));
    }
    for (k, vals) in &dims {
        if vals.is_empty() {
            return Err(format!("grid.{k}: empty list"));
        }
        let mut next = vec![];
        for p in &pts {
            for v in vals {
                let mut q = p.clone();
                q.0.push((k.clone(), value_text(v)));
                next.push(q);
            }
        }
        pts = next;
    }
    Ok(pts)
}

/// One finished trial.
#[derive(Clone, Debug)]
pub struct Trial {
    /// Its grid point (index into the points).
    pub point: usize,
    /// Its seed.
    pub seed: u64,
    /// Every metric of it.
    pub metrics: TrialMetrics,
    /// Its time series (empty when read back from `trials.csv`).
    pub rows: Vec<Row>,
}

/// Every metric of one trial, in [`metrics`] order, and its target count:
/// all a report or a table reads of a trial. Computed from its summary, or
/// read back from the study's `trials.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialMetrics {
    /// The values, in `metrics()` order.
    pub values: Vec<f64>,
    /// Targets in the arena at the start.
    pub targets: u32,
}

impl TrialMetrics {
    /// From a trial's summary.
    pub fn of(s: &Summary) -> TrialMetrics {
        TrialMetrics { values: metrics().map(|(n, _)| metric(s, n).unwrap_or(f64::NAN)).collect(), targets: s.targets }
    }

    /// The value of metric `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        metrics().position(|(n, _)| n == name).and_then(|i| self.values.get(i).copied())
    }
}

/// A study's results, aggregated.
pub struct StudyResult {
    /// The study.
    pub study: Study,
    /// Its grid points.
    pub points: Vec<Point>,
    /// Every finished trial.
    pub trials: Vec<Trial>,
    /// Trials that failed, with why.
    pub failures: Vec<String>,
    /// Its result folder.
    pub dir: PathBuf,
    /// Wall seconds of this invocation.
    pub wall: f64,
    /// Trials found finished from an earlier invocation (not run again).
    pub reused: usize,
    /// Of those, trials read back from `trials.csv` (no time series).
    pub from_csv: usize,
}

/// A metric of a trial that is not one of the run's counters: derived here
/// from the summary (the counters themselves are metrics by their own name).
struct Derived {
    name: &'static str,
    label: &'static str,
    /// Where it comes from in summary.json, and its timeseries.csv column, for `ikt metrics`.
    from: &'static str,
    column: &'static str,
    get: fn(&Summary) -> f64,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        0.0
    } else {
        a / b
    }
}

const DERIVED: [Derived; 15] = [
    // A trial that did not collect every target is counted at its cap.
    Derived {
        name: "collection_ticks",
        label: "ticks to collect every target",
        from: "`completed_tick`, else `ticks_run`",
        column: "",
        get: |s| s.completed_tick.unwrap_or(s.ticks_run) as f64,
    },
    Derived {
        name: "collected_over_time",
        label: "targets collected, mean over the run",
        from: "`collected_over_time`",
        column: "",
        get: |s| s.collected_over_time,
    },
    Derived {
        name: "collected",
        label: "targets collected",
        from: "`collected.total`",
        column: "`total`",
        get: |s| s.collected.total as f64,
    },
    Derived {
        name: "eq_percent",
        label: "effective queries (%)",
        from: "`eq_percent` = 100 × effective_queries / queries",
        column: "",
        get: |s| s.eq_percent,
    },
    // How much of the swarm a message could reach, from where the robots were (0..1).
    Derived {
        name: "coverage",
        label: "share of robot pairs within radio range",
        from: "`coverage`: in-range pairs of live robots over all their pairs, mean of the rows",
        column: "`in_range_pairs`",
        get: |s| s.coverage,
    },
    Derived {
        name: "level0",
        label: "robots at knowledge level 0",
        from: "`knowledge_levels[0]`",
        column: "`level0`",
        get: |s| s.knowledge_levels[0] as f64,
    },
    Derived {
        name: "level1",
        label: "robots at knowledge level 1",
        from: "`knowledge_levels[1]`",
        column: "`level1`",
        get: |s| s.knowledge_levels[1] as f64,
    },
    Derived {
        name: "level2",
        label: "robots at knowledge level 2",
        from: "`knowledge_levels[2]`",
        column: "`level2`",
        get: |s| s.knowledge_levels[2] as f64,
    },
    Derived {
        name: "level3",
        label: "robots at knowledge level 3",
        from: "`knowledge_levels[3]`",
        column: "`level3`",
        get: |s| s.knowledge_levels[3] as f64,
    },
    Derived {
        name: "level4",
        label: "robots at knowledge level 4",
        from: "`knowledge_levels[4]`",
        column: "`level4`",
        get: |s| s.knowledge_levels[4] as f64,
    },
    // Colours known, averaged over the robots (0..4).
    Derived {
        name: "mean_level",
        label: "colours known per robot",
        from: "mean of `knowledge_levels`",
        column: "",
        get: |s| ikt_world::metrics::mean_level(&s.knowledge_levels),
    },
    // The share of updates that came from the robot's own queries (0..1).
    Derived {
        name: "share_query",
        label: "share of updates from own queries",
        from: "`updates.query` / `updates.total`",
        column: "",
        get: |s| ratio(s.counters.updates_query as f64, s.counters.updates_total as f64),
    },
    // The trust study's: what honest robots delivered, and whom they stopped believing.
    Derived {
        name: "honest_delivered",
        label: "targets delivered by honest robots",
        from: "`groups[].delivered` of the groups without a `conduct`",
        column: "",
        get: |s| s.groups.iter().filter(|g| !g.conduct.misleads()).map(|g| g.delivered as f64).sum(),
    },
    Derived {
        name: "liars_found",
        label: "robots that stopped believing a misleading robot",
        from: "`distrust[]` with `misleading`, distinct `by`",
        column: "",
        get: |s| {
            let mut by: Vec<u16> = s.distrust.iter().filter(|d| d.misleading).map(|d| d.by).collect();
            by.dedup();
            by.len() as f64
        },
    },
    Derived {
        name: "false_accusations",
        label: "times a robot stopped believing an honest one",
        from: "`distrust[]` without `misleading`",
        column: "",
        get: |s| s.distrust.iter().filter(|d| !d.misleading).count() as f64,
    },
];

/// Every metric a trial yields, by name, with its label: the derived ones,
/// then every counter that does not depend on the layout.
pub fn metrics() -> impl Iterator<Item = (&'static str, &'static str)> {
    DERIVED
        .iter()
        .map(|d| (d.name, d.label))
        .chain(Counters::ALL.iter().filter(|c| !c.layout_dependent).map(|c| (c.name, c.label)))
}

/// The value of metric `name` in a trial's summary.
pub fn metric(s: &Summary, name: &str) -> Option<f64> {
    if let Some(d) = DERIVED.iter().find(|d| d.name == name) {
        return Some((d.get)(s));
    }
    s.counters.get(name).map(|v| v as f64)
}

/// A metric's label (its name if it is not one).
pub fn label(name: &str) -> String {
    metrics().find(|(n, _)| *n == name).map_or_else(|| name.replace('_', " "), |(_, l)| l.to_string())
}

/// Every metric as a Markdown table (`ikt metrics`; docs/metrics.md's list is this).
pub fn metrics_markdown() -> String {
    use ikt_wire::counters::CountedBy;
    let mut s =
        String::from("| metric | summary.json | timeseries.csv | counted by | meaning |\n|---|---|---|---|---|\n");
    for d in &DERIVED {
        s += &format!("| `{}` | {} | {} | derived | {} |\n", d.name, d.from, d.column, d.label);
    }
    for c in Counters::ALL {
        let by = match c.counted_by {
            CountedBy::Agent => "agents",
            CountedBy::World => "world",
            CountedBy::Both => "agents + world",
        };
        let (col, note) =
            if c.layout_dependent { (String::new(), " Depends on the layout.") } else { (format!("`{}`", c.name), "") };
        s += &format!("| `{}` | `{}` | {col} | {by} | {}{note} |\n", c.name, c.path.replace('/', "."), c.doc);
    }
    s
}

/// Whether `name` is a metric.
pub fn is_metric(name: &str) -> bool {
    metrics().any(|(n, _)| n == name)
}

impl StudyResult {
    /// The trials of grid point `p`.
    pub fn of_point(&self, p: usize) -> impl Iterator<Item = &Trial> {
        self.trials.iter().filter(move |t| t.point == p)
    }

    /// Mean and CI of metric `m` at point `p`.
    pub fn estimate(&self, p: usize, m: &str) -> Estimate {
        estimate(&self.values(p, m))
    }

    /// The grid keys, in point order (`model` first in a sensitivity study).
    pub fn keys(&self) -> Vec<String> {
        self.points.first().map(|p| p.0.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default()
    }

    /// A metric of every trial of a point with its seed, in seed order.
    pub fn seeded(&self, p: usize, m: &str) -> Vec<(u64, f64)> {
        self.of_point(p).filter_map(|t| t.metrics.get(m).map(|v| (t.seed, v))).collect()
    }

    /// A metric of every trial of a point, in seed order.
    pub fn values(&self, p: usize, m: &str) -> Vec<f64> {
        self.of_point(p).filter_map(|t| t.metrics.get(m)).collect()
    }

    /// The points (and their trials) with these values.
    pub fn only(&self, want: &[(&str, &str)]) -> StudyResult {
        let keep: Vec<usize> =
            (0..self.points.len()).filter(|i| want.iter().all(|(k, v)| self.points[*i].get(k) == Some(*v))).collect();
        let trials = self
            .trials
            .iter()
            .filter_map(|t| keep.iter().position(|k| *k == t.point).map(|np| Trial { point: np, ..t.clone() }))
            .collect();
        StudyResult {
            study: self.study.clone(),
            points: keep.iter().map(|i| self.points[*i].clone()).collect(),
            trials,
            failures: self.failures.clone(),
            dir: self.dir.clone(),
            wall: self.wall,
            reused: self.reused,
            from_csv: self.from_csv,
        }
    }

    /// The grid point whose values are exactly these.
    pub fn find(&self, want: &[(&str, &str)]) -> Option<usize> {
        self.points.iter().position(|p| want.iter().all(|(k, v)| p.get(k) == Some(*v)))
    }

    /// Mean and CI of a row field at every recorded tick (a trial that
    /// finished early keeps its last values).
    pub fn series(&self, p: usize, field: impl Fn(&Row) -> f64) -> Vec<(u64, Estimate)> {
        let ts: Vec<&Trial> = self.of_point(p).collect();
        let len = ts.iter().map(|t| t.rows.len()).max().unwrap_or(0);
        (0..len)
            .map(|i| {
                let tick = ts.iter().filter_map(|t| t.rows.get(i)).map(|r| r.tick).max().unwrap_or(0);
                let xs: Vec<f64> = ts.iter().filter_map(|t| t.rows.get(i).or(t.rows.last())).map(&field).collect();
                (tick, estimate(&xs))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn every_metric_the_report_names_is_a_metric_and_every_study_loads() {
        for m in metric::ALL {
            assert!(is_metric(m.name()), "{m} is not in metrics()");
        }
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut files: Vec<_> =
            std::fs::read_dir(root.join("scenarios/studies")).unwrap().map(|e| e.unwrap().path()).collect();
        files.push(root.join("examples/04_study.toml"));
        for f in files {
            let study: Study = toml::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
            study.check().unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        }
        // A claim whose grid key the study does not vary is refused at load.
        let bad: Study = toml::from_str(
            "name = \"x\"\nscenario = \"s.toml\"\nclaims = [\"buffer_levels_unchanged\"]\n[grid]\nmodality = [\"EU\"]\n",
        )
        .unwrap();
        let e = bad.check().unwrap_err();
        assert!(e.contains("needs `buffer_ttl` in [grid]"), "{e}");
    }
    use super::*;

    #[test]
    fn a_plot_fixing_an_unknown_key_is_refused_by_name() {
        let text = "name = \"s\"\nscenario = \"x.toml\"\n[grid]\ncomm_range = [200]\n[[plot]]\nkind = \"lines\"\nfile = \"a.png\"\nat = { comm_rnage = \"200\" }\n";
        let s: Study = toml::from_str(text).unwrap();
        assert_eq!(s.check().unwrap_err(), "plot a.png: at.comm_rnage is not a grid key");
        let ok: Study = toml::from_str(&text.replace("comm_rnage", "comm_range")).unwrap();
        assert!(ok.check().is_ok());
    }
}
