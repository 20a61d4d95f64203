//! What a study is and what it yields: the study file (grid, variants, seeds,
//! claims, plots), its grid points, finished trials and the metrics read from
//! them. `sweep` runs studies; `report` and `plots` read their results.

use crate::claims::Claim;
use crate::stats::{estimate, Estimate};
use ikt_world::metrics::{Row, Summary};
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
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
pub struct PlotSpec {
    pub kind: PlotKind,
    pub file: String,
    #[serde(default)]
    pub title: String,
    /// Grid key on the x axis (lines, stacked).
    #[serde(default)]
    pub x: Option<String>,
    /// Grid key whose values are the lines or the bars of a group.
    #[serde(default)]
    pub series: Option<String>,
    /// Metrics (see `study::METRICS`); for timeseries one of collected, updates, queries.
    #[serde(default)]
    pub y: Vec<String>,
    #[serde(default)]
    pub ylabel: String,
    #[serde(default)]
    pub xlabel: String,
    /// Only the grid points with these values (other grid keys fixed), e.g. { modality = "EU" }.
    #[serde(default)]
    pub at: std::collections::BTreeMap<String, String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    pub name: String,
    #[serde(default)]
    pub title: String,
    /// The base scenario, relative to the study file.
    pub scenario: PathBuf,
    #[serde(default = "twenty")]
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
    /// What serde cannot check: every plot's `at` names a grid key.
    pub fn check(&self) -> Result<(), String> {
        let is_key = |k: &str| self.grid.contains_key(k) || (k == "model" && !self.variants.is_empty());
        for p in &self.plot {
            if let Some(k) = p.at.keys().find(|k| !is_key(k)) {
                return Err(format!("plot {}: at.{k} is not a grid key", p.file));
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

/// One grid point: its parameter values, in grid order.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Point(pub Vec<(String, String)>);

impl Point {
    pub fn get(&self, k: &str) -> Option<&str> {
        self.0.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
    }
    pub fn label(&self) -> String {
        self.0.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ")
    }
    pub fn dir(&self) -> String {
        let s: Vec<String> = self.0.iter().map(|(k, v)| format!("{}-{}", k.replace('.', "_"), v)).collect();
        if s.is_empty() {
            "base".into()
        } else {
            s.join("_")
        }
    }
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

pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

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
    pub point: usize,
    pub seed: u64,
    pub summary: Summary,
    pub rows: Vec<Row>,
}

/// A study's results, aggregated.
pub struct StudyResult {
    pub study: Study,
    pub points: Vec<Point>,
    pub trials: Vec<Trial>,
    pub failures: Vec<String>,
    pub dir: PathBuf,
    pub wall: f64,
    /// Trials found finished from an earlier invocation (not run again).
    pub reused: usize,
}

/// The metrics every trial yields, by name (used by plots and claims).
pub const METRICS: [&str; 19] = [
    "collection_ticks",
    "collected_over_time",
    "collected",
    "queries",
    "responses",
    "effective_queries",
    "eq_percent",
    "updates_query",
    "updates_eavesdrop",
    "updates_buffer",
    "updates_total",
    "level0",
    "level1",
    "level2",
    "level3",
    "level4",
    "mean_level",
    "share_query",
    "radio_sent",
];

pub fn metric(s: &Summary, name: &str) -> Option<f64> {
    Some(match name {
        // Ticks to collect every target; a trial that did not is counted at its cap.
        "collection_ticks" => s.completed_tick.unwrap_or(s.ticks_run) as f64,
        "collected" => s.collected.total as f64,
        "collected_over_time" => s.collected_over_time,
        "queries" => s.queries as f64,
        "responses" => s.responses as f64,
        "effective_queries" => s.effective_queries as f64,
        "eq_percent" => s.eq_percent,
        "updates_query" => s.updates.query as f64,
        "updates_eavesdrop" => s.updates.eavesdrop as f64,
        "updates_buffer" => s.updates.buffer as f64,
        "updates_total" => s.updates.total as f64,
        "level0" => s.knowledge_levels[0] as f64,
        "level1" => s.knowledge_levels[1] as f64,
        "level2" => s.knowledge_levels[2] as f64,
        "level3" => s.knowledge_levels[3] as f64,
        "level4" => s.knowledge_levels[4] as f64,
        // Colours known, averaged over the robots (0..4).
        "mean_level" => {
            let n: u32 = s.knowledge_levels.iter().sum();
            let k: u32 = s.knowledge_levels.iter().enumerate().map(|(i, c)| i as u32 * c).sum();
            if n == 0 {
                0.0
            } else {
                k as f64 / n as f64
            }
        }
        // The share of updates that came from the robot's own queries.
        "share_query" => {
            if s.updates.total == 0 {
                0.0
            } else {
                s.updates.query as f64 / s.updates.total as f64
            }
        }
        "radio_sent" => s.radio.sent as f64,
        _ => return None,
    })
}

impl StudyResult {
    pub fn of_point(&self, p: usize) -> impl Iterator<Item = &Trial> {
        self.trials.iter().filter(move |t| t.point == p)
    }

    pub fn estimate(&self, p: usize, m: &str) -> Estimate {
        estimate(&self.values(p, m))
    }

    /// The grid keys, in point order (`model` first in a sensitivity study).
    pub fn keys(&self) -> Vec<String> {
        self.points.first().map(|p| p.0.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default()
    }

    /// A metric of every trial of a point, in seed order.
    pub fn values(&self, p: usize, m: &str) -> Vec<f64> {
        self.of_point(p).filter_map(|t| metric(&t.summary, m)).collect()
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
        }
    }

    /// The grid point whose values are exactly these.
    pub fn find(&self, want: &[(&str, &str)]) -> Option<usize> {
        self.points.iter().position(|p| want.iter().all(|(k, v)| p.get(k) == Some(*v)))
    }

    /// Mean and CI of a row field at every recorded tick (a trial that
    /// finished early keeps its last values).
    pub fn series(&self, p: usize, field: fn(&Row) -> f64) -> Vec<(u64, Estimate)> {
        let ts: Vec<&Trial> = self.of_point(p).collect();
        let len = ts.iter().map(|t| t.rows.len()).max().unwrap_or(0);
        (0..len)
            .map(|i| {
                let tick = ts.iter().filter_map(|t| t.rows.get(i)).map(|r| r.tick).max().unwrap_or(0);
                let xs: Vec<f64> = ts.iter().filter_map(|t| t.rows.get(i).or(t.rows.last())).map(field).collect();
                (tick, estimate(&xs))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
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
