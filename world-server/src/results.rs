//! Result files of a trial: `scenario.toml`, `timeseries.csv`, `summary.json`,
//! `trees.json`. Each is written to a temporary file and renamed, so a crash
//! never leaves a half-written file.

use crate::server::RunResult;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Write a file so that it is either the old or the new one (temp file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// `timeseries.csv` of a result, as bytes.
pub fn timeseries_csv(r: &RunResult) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    let names: Vec<&str> = r.summary.groups.iter().map(|g| g.name.as_str()).collect();
    let _ = crate::metrics::Row::write_csv(&mut w, &r.rows, Some(&names));
    w.into_inner().unwrap_or_default()
}

/// A trial folder written as the run goes: `scenario.toml` first, then the
/// time-series rows as they are recorded (flushed each time), so a world that
/// crashes leaves what it measured; `finish` rewrites everything at the end.
pub struct TrialWriter {
    dir: std::path::PathBuf,
    csv: csv::Writer<std::fs::File>,
    groups: Vec<String>,
}

impl TrialWriter {
    /// Start the folder: `scenario.toml` as run, `timeseries.csv` with its header only,
    /// and no `summary.json` (an old one could pass for this run).
    pub fn create(dir: &Path, scenario: &crate::scenario::Scenario) -> std::io::Result<TrialWriter> {
        std::fs::create_dir_all(dir)?;
        match std::fs::remove_file(dir.join("summary.json")) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
        write_atomic(&dir.join("scenario.toml"), scenario.to_toml().as_bytes())?;
        let groups: Vec<String> = scenario.groups().into_iter().map(|g| g.name).collect();
        let csv = Self::start_csv(dir, &groups, &[])?;
        Ok(TrialWriter { dir: dir.to_path_buf(), csv, groups })
    }

    fn start_csv(
        dir: &Path,
        groups: &[String],
        rows: &[crate::metrics::Row],
    ) -> std::io::Result<csv::Writer<std::fs::File>> {
        let mut csv = csv::Writer::from_writer(std::fs::File::create(dir.join("timeseries.csv"))?);
        let names: Vec<&str> = groups.iter().map(String::as_str).collect();
        crate::metrics::Row::write_csv(&mut csv, rows, Some(&names)).map_err(std::io::Error::other)?;
        csv.flush()?;
        Ok(csv)
    }

    /// Append rows and flush them to the file; after a rollback (or on
    /// resume), write the file again with the rows the run now has.
    pub fn rows(&mut self, new: &crate::barrier::NewRows) -> std::io::Result<()> {
        if new.restart {
            self.csv = Self::start_csv(&self.dir, &self.groups, &new.rows)?;
            return Ok(());
        }
        crate::metrics::Row::write_csv(&mut self.csv, &new.rows, None).map_err(std::io::Error::other)?;
        self.csv.flush()
    }

    /// Write the whole trial (complete or stopped), replacing the partial files.
    pub fn finish(self, r: &RunResult) -> std::io::Result<()> {
        drop(self.csv);
        write_trial(&self.dir, r)
    }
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
    if r.summary.complete {
        // A finished run needs no way back; a stopped one keeps it to resume.
        match std::fs::remove_file(dir.join(crate::checkpoint::FILE)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
    }
    Ok(())
}
