//! Faults cost time, never numbers: a robot process or the world-server
//! killed (SIGKILL) at a seeded tick, or the whole run killed and resumed,
//! and every result file ends as the undisturbed run's (`ikt same`: timing
//! and `recovered` aside). The undisturbed runs are the in-memory ones of the
//! same seeds (the same numbers on every layout, `tests/e2e.rs`).

#[allow(dead_code)] // the helpers this file does not use (`ready`)
mod common;
use common::{scenario, Kids, IKT};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// 20 robots, checkpoints every 400 ticks, at most 2 400 ticks.
fn sets(seed: u64, modality: &str) -> Vec<String> {
    [
        "robots.ignorant=19".to_string(),
        "ticks=2400".into(),
        "checkpoint.every=400".into(),
        format!("modality={modality}"),
        format!("seed={seed}"),
    ]
    .into()
}

/// `ikt run` of the smoke scenario into `out` with `sets` and `args`.
fn ikt_run(out: &Path, sets: &[String], args: &[&str]) -> Command {
    let mut c = Command::new(IKT);
    c.arg("run").arg(scenario("smoke.toml")).arg("--quiet").arg("--out").arg(out).args(args);
    for s in sets {
        c.args(["--set", s]);
    }
    c.stdout(Stdio::null()).stderr(Stdio::null());
    c
}

/// The undisturbed run, in memory.
fn reference(dir: &Path, sets: &[String]) -> PathBuf {
    let out = dir.join("reference");
    assert!(ikt_run(&out, sets, &["--layout", "tasks", "--transport", "mem"]).status().unwrap().success());
    out
}

/// Wait until the run in `out` has written its row of `tick` (rows come every 100 ticks).
fn wait_for_row(out: &Path, tick: u64, run: &mut Child) {
    let end = Instant::now() + Duration::from_secs(60);
    let want = (tick / 100 * 100).to_string();
    loop {
        let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap_or_default();
        if text.lines().any(|l| l.split(',').next() == Some(want.as_str())) {
            return;
        }
        assert!(run.try_wait().unwrap().is_none(), "the run ended before tick {tick}");
        assert!(Instant::now() < end, "no row of tick {want} within a minute");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn kill(pid: i32) {
    // SAFETY: a pid of a process of this test's run, found a moment ago.
    unsafe {
        libc::kill(pid, libc::SIGKILL);
    }
}

fn same(a: &Path, b: &Path) {
    let o = Command::new(IKT).arg("same").arg(a).arg(b).output().unwrap();
    assert!(o.status.success(), "{} vs {}: {}", a.display(), b.display(), String::from_utf8_lossy(&o.stdout));
}

fn recovered(out: &Path) -> serde_json::Value {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    s["recovered"].clone()
}

/// A small seeded generator (the test's own draws; splitmix64).
fn draw(seed: u64, k: u64) -> u64 {
    let mut z = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(k);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[test]
fn a_robot_killed_at_a_random_tick_comes_back_and_the_run_is_the_undisturbed_one() {
    let dir = tempfile::tempdir().unwrap();
    for seed in 1..=10u64 {
        let modality = if seed % 2 == 0 { "EBU" } else { "EU" };
        let s = sets(seed, modality);
        let want = reference(&dir.path().join(format!("s{seed}")), &s);
        let out = dir.path().join(format!("s{seed}/killed"));
        let (robot, tick) = (draw(seed, 1) % 20, 150 + draw(seed, 2) % 1200);
        let name = format!("rec-{}-{seed}", std::process::id());
        let mut run = Kids(vec![ikt_run(&out, &s, &["--run", &name]).spawn().unwrap()]);
        wait_for_row(&out, tick, &mut run.0[0]);
        let pid = ikt_launch::procs::pid_of(&["agent", "--run", &name, "--id", &robot.to_string()])
            .expect("the robot's process");
        kill(pid);
        let st = common::wait_exit(&mut run.0[0], Duration::from_secs(120), "the run");
        assert!(st.success(), "seed {seed}: {st}");
        let r = recovered(&out);
        assert_eq!(r["rollbacks"], 1, "seed {seed}: robot {robot} killed near tick {tick}: {r}");
        assert_eq!(r["respawned"], serde_json::json!([robot]), "seed {seed}");
        same(&want, &out);
    }
}

#[test]
fn a_killed_world_server_or_hub_is_started_again_and_a_killed_run_resumes_all_with_the_undisturbed_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let s = sets(11, "EU");
    let want = reference(dir.path(), &s);
    // The world-server killed: `ikt run` starts it again from its last checkpoint, with every robot.
    let out = dir.path().join("world-killed");
    let name = format!("recw-{}", std::process::id());
    let mut run = Kids(vec![ikt_run(&out, &s, &["--run", &name]).spawn().unwrap()]);
    wait_for_row(&out, 900, &mut run.0[0]);
    kill(
        ikt_launch::procs::pid_of(&["world", &scenario("smoke.toml").to_string_lossy(), "--run", &name])
            .expect("the world-server"),
    );
    let st = common::wait_exit(&mut run.0[0], Duration::from_secs(120), "the run");
    assert!(st.success(), "{st}");
    assert_eq!(recovered(&out)["resumed_from"], 800, "the last checkpoint before tick 900");
    same(&want, &out);
    // A finished run has nothing to resume: said, and its files stay as they are.
    let o = Command::new(IKT).arg("run").arg("--resume").arg(&out).arg("--quiet").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("nothing to resume"), "{err}");
    same(&want, &out);
    // The whole run killed (the launcher; its children die with it), then `ikt run --resume`.
    let out = dir.path().join("all-killed");
    let name = format!("reca-{}", std::process::id());
    let mut run = Kids(vec![ikt_run(&out, &s, &["--run", &name]).spawn().unwrap()]);
    wait_for_row(&out, 1300, &mut run.0[0]);
    let _ = run.0[0].kill();
    let _ = run.0[0].wait();
    // Its children go with it (PR_SET_PDEATHSIG); the resumed run names the run anew.
    let st =
        Command::new(IKT).arg("run").arg("--resume").arg(&out).arg("--quiet").stdout(Stdio::null()).status().unwrap();
    assert!(st.success());
    assert_eq!(recovered(&out)["resumed_from"], 1200);
    same(&want, &out);
    // A host hub killed (`--hosts 2`): `ikt run` starts it again, and its robots, whose links went with it.
    let out = dir.path().join("hub-killed");
    let name = format!("rech-{}", std::process::id());
    let mut run = Kids(vec![ikt_run(&out, &s, &["--run", &name, "--hosts", "2"]).spawn().unwrap()]);
    wait_for_row(&out, 700, &mut run.0[0]);
    kill(ikt_launch::procs::pid_of(&["host", "--run", &name]).expect("a hub"));
    let st = common::wait_exit(&mut run.0[0], Duration::from_secs(120), "the run");
    assert!(st.success(), "{st}");
    let r = recovered(&out);
    assert_eq!((r["rollbacks"].as_u64(), r["respawned"].as_array().map(Vec::len)), (Some(1), Some(10)), "{r}");
    same(&want, &out);
}

#[test]
fn a_sweep_goes_on_with_an_interrupted_trial_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("s.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"resumed\"\nscenario = \"{}\"\ntrials = 1\nfirst_seed = 3\nclaims = []\n[set]\nticks = 60000\nstop_when_collected = false\n\"checkpoint.every\" = 500\n[grid]\nmodality = [\"EBU\"]\n",
            scenario("smoke.toml").display()
        ),
    )
    .unwrap();
    let sweep = |out: &Path| {
        let st = Command::new(IKT).arg("sweep").arg(&study).args(["--quiet", "--out"]).arg(out).status().unwrap();
        assert!(st.success());
        out.join("trials/modality-EBU/seed-3")
    };
    let want = sweep(&dir.path().join("whole"));
    // The same trial, stopped in this process once it is past tick 1 500
    // (as Ctrl-C would), its checkpoints in the trial's folder.
    let trial = dir.path().join("stopped/trials/modality-EBU/seed-3");
    std::fs::create_dir_all(&trial).unwrap();
    let sc =
        ikt_world::scenario::Scenario::from_toml(&std::fs::read_to_string(want.join("scenario.toml")).unwrap(), &[])
            .unwrap();
    let mo = ikt_launch::inproc::MemOptions { checkpoints: Some(trial.clone()), ..Default::default() };
    ikt_world::signals::clear();
    let r = ikt_launch::inproc::run_mem_with(sc, "stop", mo, |p| {
        std::thread::spawn(move || {
            let end = Instant::now() + Duration::from_secs(60);
            while p.tick.load(std::sync::atomic::Ordering::Relaxed) < 1500 && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(1));
            }
            ikt_world::signals::request_stop();
        });
    })
    .unwrap();
    ikt_world::signals::clear();
    assert!(!r.summary.complete && r.summary.ticks_run >= 1500, "stopped at {}", r.summary.ticks_run);
    ikt_world::results::write_trial(&trial, &r).unwrap();
    assert!(trial.join("checkpoint.bin").exists());
    // The sweep runs it on from there, and it ends as the whole one.
    sweep(&dir.path().join("stopped"));
    let from = recovered(&trial)["resumed_from"].as_u64().expect("resumed from its checkpoint");
    assert!(from >= 1000 && from <= r.summary.ticks_run, "{from}");
    same(&want, &trial);
}
