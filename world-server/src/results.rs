//! Result files of a trial: `scenario.toml`, `timeseries.csv`, `summary.json`,
//! `trees.json`. Each is written to a temporary file and renamed, so a crash
//! never leaves a half-written file.

use crate::server::RunResult;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

pub fn timeseries_csv(r: &RunResult) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in &r.rows {
        w.serialize(row).expect("row serializes");
    }
    w.into_inner().expect("in-memory csv")
}

/// Write the trial folder; `summary.json` last, so its presence means the trial is complete.
pub fn write_trial(dir: &Path, r: &RunResult) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_atomic(&dir.join("scenario.toml"), r.scenario.to_toml().as_bytes())?;
    write_atomic(&dir.join("timeseries.csv"), &timeseries_csv(r))?;
    let trees: BTreeMap<usize, &str> =
        r.trees.iter().enumerate().filter_map(|(i, t)| t.as_deref().map(|t| (i, t))).collect();
    write_atomic(&dir.join("trees.json"), &serde_json::to_vec_pretty(&trees).expect("json"))?;
    write_atomic(&dir.join("summary.json"), &serde_json::to_vec_pretty(&r.summary).expect("json"))?;
    Ok(())
}
