//! 04: a new study file (`examples/04_study.toml`): a grid, seeds, claims and
//! a plot, run the way `ikt sweep` runs it, into a temporary folder. Prints
//! the verdict table of its report.
//!
//! cargo run --release -p ikt-examples --example 04_new_study
//! (the same as: ikt sweep examples/04_study.toml --out DIR)

use ikt_examples::root;
use ikt_launch::trials::Trials;
use ikt_study::sweep::{self, SweepArgs};

fn main() {
    let out = tempfile::tempdir().expect("a temp dir");
    let args = SweepArgs {
        studies: vec![root().join("examples/04_study.toml")],
        trials: None,
        ticks: None,
        sets: vec![],
        jobs: None,
        threads: None,
        out: Some(out.path().to_path_buf()),
        quiet: true,
        shard: None,
        report_only: false,
        presets: vec![],
    };
    // Every trial in this process on the in-memory bus, as `ikt sweep` runs them by default.
    assert_eq!(sweep::main(&args, &Trials::in_memory()), 0, "the sweep ran every trial");
    let report = std::fs::read_to_string(out.path().join("report.md")).expect("report.md");
    for line in
        report.lines().filter(|l| l.starts_with("The claim:") || l.starts_with("### ") || l.contains(" trials ("))
    {
        println!("{line}");
    }
    for f in ["aggregate.csv", "timeseries.csv", "queries.png", "queries.csv"] {
        assert!(out.path().join(f).exists(), "{f}");
        println!("wrote {f}");
    }
}
