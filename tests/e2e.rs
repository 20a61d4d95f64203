//! End-to-end tests with the real `ikt` binary: whole runs as processes,
//! determinism across layouts, a robot killed mid-run, bad input, exports.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{ready, root, scenario, wait_exit, Kids, IKT};

fn ikt(args: &[&str]) -> std::process::Output {
    Command::new(IKT).args(args).stdin(Stdio::null()).output().expect("run ikt")
}

fn ok(args: &[&str]) -> String {
    let out = ikt(args);
    assert!(
        out.status.success(),
        "ikt {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json")).expect("valid JSON")
}

/// summary.json without the machine- and transport-dependent fields.
fn comparable(dir: &Path) -> serde_json::Value {
    ikt_world::metrics::comparable(summary(dir))
}

fn check_complete(dir: &Path, ticks: u64) {
    let s = summary(dir);
    for k in [
        "seed",
        "ticks_run",
        "completed_tick",
        "collected",
        "queries",
        "responses",
        "effective_queries",
        "eq_percent",
        "updates",
        "knowledge_levels",
        "radio",
        "decode_errors",
        "rejected_knowledge",
        "dead_robots",
        "wall_seconds",
        "ticks_per_second",
    ] {
        assert!(s.get(k).is_some(), "summary.json lacks {k}");
    }
    let run = s["ticks_run"].as_u64().unwrap();
    assert!(run <= ticks && run > 0);
    let ts = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows = ts.lines().count() - 1;
    let expected = run / 100 + 1 + u64::from(!run.is_multiple_of(100));
    assert_eq!(rows as u64, expected, "a row at tick 0, every 100 ticks, and at the end");
    assert!(dir.join("scenario.toml").exists() && dir.join("trees.json").exists());
    let trees: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("trees.json")).unwrap()).unwrap();
    for (_, t) in trees.as_object().unwrap() {
        ikt_bt::stringbt::parse(t.as_str().unwrap()).expect("final trees are valid stringBT");
    }
}

#[test]
fn every_modality_runs_end_to_end_as_processes() {
    let tmp = tempfile::tempdir().unwrap();
    for m in ["QRA", "QRU", "EU", "EBU"] {
        let out = tmp.path().join(m);
        let text = ok(&[
            "run",
            scenario("smoke.toml").to_str().unwrap(),
            "--set",
            &format!("modality={m}"),
            "--set",
            "ticks=2500",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(text.contains("collected"), "a summary table is printed:\n{text}");
        check_complete(&out, 2500);
        let s = summary(&out);
        assert_eq!(s["modality"], m);
        assert!(s["queries"].as_u64().unwrap() > 0, "{m}: robots queried");
        assert_eq!(s["dead_robots"].as_array().unwrap().len(), 0);
    }
}

#[test]
fn same_seed_same_numbers_as_processes_tasks_in_memory_and_through_host_hubs() {
    let tmp = tempfile::tempdir().unwrap();
    // The smoke scenario's set-up with robot groups of one's own: a tree
    // from XML, colours, inline stringBT (their items travel in tick 0's setup).
    let sc = scenario("groups.toml");
    let mut dirs = vec![];
    for (name, layout) in [
        ("p", &["--layout", "processes", "--transport", "zenoh"][..]),
        ("t", &["--layout", "tasks", "--transport", "zenoh"]),
        ("m", &["--layout", "tasks", "--transport", "mem"]),
        // Robots behind three host hubs (10 robots: 3, 3 and 4), radio between
        // hosts through the world's batches; and the same on the in-memory bus.
        ("h", &["--layout", "processes", "--hosts", "3"]),
        ("hm", &["--layout", "tasks", "--transport", "mem", "--hosts", "2"]),
    ] {
        let d = tmp.path().join(name);
        let mut a = vec![
            "run",
            sc.to_str().unwrap(),
            "--seed",
            "11",
            "--set",
            "modality=EBU",
            "--set",
            "ticks=4000",
            // Radio cells of 120 (comm range 400): a robot moving 2 a tick
            // crosses a cell every 60 ticks or so, dozens of times in the run,
            // and its subscriptions move with it.
            "--set",
            "radio_cell=120",
            "--quiet",
            "--out",
            d.to_str().unwrap(),
        ];
        a.extend(layout);
        ok(&a);
        dirs.push(d);
    }
    let base = comparable(&dirs[0]);
    assert!(base["queries"].as_u64().unwrap() > 0);
    let groups: Vec<&str> = base["groups"].as_array().unwrap().iter().map(|g| g["name"].as_str().unwrap()).collect();
    assert_eq!(groups, ["ignorant", "scouts", "blue-green", "sorter"]);
    assert!(base["updates"]["total"].as_u64().unwrap() > 0, "the groups' knowledge spread");
    for d in &dirs {
        let s = summary(d);
        assert_eq!(s["missing_radio"], 0, "{}: an agent waited for a message its subscriptions missed", d.display());
        assert_eq!(s["radio"]["rejected"], 0);
        let (heard, delivered) = (s["radio"]["heard"].as_u64().unwrap(), s["radio"]["delivered"].as_u64().unwrap());
        assert!(heard > 0 && delivered >= heard, "{}: heard {heard}, delivered {delivered}", d.display());
    }
    for d in &dirs[1..] {
        assert_eq!(comparable(d), base, "summary differs for {}", d.display());
        for f in ["timeseries.csv", "trees.json", "scenario.toml"] {
            assert_eq!(
                std::fs::read(dirs[0].join(f)).unwrap(),
                std::fs::read(d.join(f)).unwrap(),
                "{f} differs for {}",
                d.display()
            );
        }
        // What a user runs to check the same: `ikt same` agrees.
        ok(&["same", dirs[0].to_str().unwrap(), d.to_str().unwrap()]);
    }
    // And it names the first difference when there is one.
    let bad = tmp.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    for f in ["trees.json", "summary.json"] {
        std::fs::copy(dirs[0].join(f), bad.join(f)).unwrap();
    }
    let mut ts = std::fs::read_to_string(dirs[0].join("timeseries.csv")).unwrap();
    ts.push_str("4100,0\n");
    std::fs::write(bad.join("timeseries.csv"), ts.as_bytes()).unwrap();
    let out = ikt(&["same", dirs[0].to_str().unwrap(), bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let lines = ts.lines().count();
    assert!(
        String::from_utf8_lossy(&out.stderr).contains(&format!("timeseries.csv differs from line {lines}")),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_robot_killed_mid_run_is_recorded_dead_and_the_run_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("kill");
    let run = format!("kill-{}", std::process::id());
    let mut kids = Kids(vec![]);
    let mut world = Command::new(IKT)
        .args([
            "world",
            scenario("smoke.toml").to_str().unwrap(),
            "--run",
            &run,
            "--listen",
            "tcp/127.0.0.1:0",
            "--progress",
            "--set",
            "ticks=3000",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(world.stdout.take().unwrap()).lines();
    kids.0.push(world);
    let ep = ready(lines.next(), "the world");
    for i in 0..10 {
        kids.0.push(
            Command::new(IKT).args(["agent", "--run", &run, "--id", &i.to_string(), "--connect", &ep]).spawn().unwrap(),
        );
    }
    // Kill robot 3 once the run is under way.
    let end = Instant::now() + Duration::from_secs(60);
    for line in lines.by_ref() {
        let line = line.unwrap();
        let tick = ikt_world::barrier::ProgressLine::parse(&line).map_or(0, |p| p.tick);
        if tick > 300 {
            break;
        }
        assert!(Instant::now() < end, "the run never got going");
    }
    let robot3 = kids.0[4].id() as i32;
    // SAFETY: plain kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(robot3, libc::SIGKILL) }, 0);
    let status = wait_exit(&mut kids.0[0], Duration::from_secs(60), "the world");
    assert!(status.success());
    check_complete(&out, 3000);
    let s = summary(&out);
    assert_eq!(s["dead_robots"], serde_json::json!([3]));
    assert_eq!(s["ticks_run"], 3000, "the run went on to its end");
    let trees: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trees.json")).unwrap()).unwrap();
    assert_eq!(trees.as_object().unwrap().len(), 10, "every robot's last reported tree, the dead one's too");
}

#[test]
fn forty_robot_processes_complete_under_every_modality_and_knowledge_spreads() {
    let tmp = tempfile::tempdir().unwrap();
    for m in ["QRA", "QRU", "EU", "EBU"] {
        let out = tmp.path().join(m);
        ok(&[
            "run",
            scenario("paper.toml").to_str().unwrap(),
            "--set",
            &format!("modality={m}"),
            "--set",
            "ticks=15000",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        check_complete(&out, 15000);
        let s = summary(&out);
        assert_eq!(s["robots"], 40);
        assert_eq!(s["dead_robots"].as_array().unwrap().len(), 0, "{m}: no robot died");
        let level0 = s["knowledge_levels"][0].as_u64().unwrap();
        match m {
            "QRA" => assert_eq!(level0, 39, "QRA keeps nothing"),
            _ => assert!(level0 < 39, "{m}: knowledge spread ({level0} robots still know nothing)"),
        }
        if m == "EU" {
            assert!(s["updates"]["eavesdrop"].as_u64().unwrap() > 0);
        }
        if m == "EBU" {
            assert!(s["updates"]["buffer"].as_u64().unwrap() > 0);
        }
    }
}

#[test]
fn the_robots_cpu_is_measured_while_the_ticks_run_apart_from_their_start_up() {
    // What `ikt bench` builds its CPU-sum prediction on: the robot processes'
    // CPU from samples of /proc taken while the ticks run (a half second apart).
    let tmp = tempfile::tempdir().unwrap();
    let scen = tmp.path().join("cpu.toml");
    std::fs::write(
        &scen,
        "name = \"cpu\"\nseed = 3\nticks = 40000\nstop_when_collected = false\nmodality = \"EU\"\n[robots]\nignorant = 2\nmulti = 1\n",
    )
    .unwrap();
    let args = ikt_launch::runcmd::RunArgs::quiet(scen, tmp.path().join("out"), format!("cpu-{}", std::process::id()));
    let (s, st) =
        ikt_launch::runcmd::run_processes(&args, Path::new(IKT), &indicatif::ProgressBar::hidden()).expect("a run");
    assert_eq!(s.ticks_run, 40000);
    let busy = st.robots_cpu_per_second.expect("sampled while the ticks ran");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    assert!(busy > 0.0 && busy <= cores * 1.05, "{busy} cores busy with robots, of {cores}");
    // Over the ticks alone: less than all the children's CPU, start-up and the world's included.
    let ticks_seconds = s.ticks_run as f64 / s.ticks_per_second;
    assert!(busy * ticks_seconds < st.cpu_seconds_all, "{busy} x {ticks_seconds} s against {} s", st.cpu_seconds_all);
}

#[test]
fn bad_scenarios_name_the_key_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = [
        ("comm_rnage = 200\n", "comm_rnage"),
        ("comm_range = \"far\"\n", "comm_range"),
        ("comm_range = -5\n", "comm_range"),
        ("[robots]\nignorant = 60000\n", "robots"),
        ("ticks = [\n", "byte"),
    ];
    for (i, (text, key)) in bad.iter().enumerate() {
        let f = tmp.path().join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = tmp.path().join(format!("out{i}"));
        for layout in ["processes", "tasks"] {
            let o = ikt(&["run", f.to_str().unwrap(), "--layout", layout, "--out", out.to_str().unwrap()]);
            assert!(!o.status.success());
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains(key), "error for {text:?} names {key}: {err}");
            assert!(!out.exists(), "no result files for a bad scenario");
        }
    }
    let o = ikt(&[
        "run",
        scenario("smoke.toml").to_str().unwrap(),
        "--set",
        "robots.purple=3",
        "--out",
        tmp.path().join("x").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("purple"));
}

#[test]
fn bt_export_prints_every_format() {
    for t in ["ignorant", "multi", "red", "green", "yellow", "blue"] {
        let s = ok(&["bt", "export", "--robot-type", t, "--format", "stringbt"]);
        ikt_bt::stringbt::parse(s.trim()).unwrap();
        let x = ok(&["bt", "export", "--robot-type", t, "--format", "btcpp"]);
        assert!(x.contains("<root BTCPP_format=\"4\""));
        let d = ok(&["bt", "export", "--robot-type", t, "--format", "dot", "--control-only"]);
        assert!(d.starts_with("digraph"));
    }
    let multi = ok(&["bt", "export", "--robot-type", "multi", "--format", "pretty", "--control-only"]);
    assert_eq!(multi.matches("<st:T_k>").count(), 4, "a Multi-target robot knows four colours");
    let e = ikt(&["bt", "export", "--tree", "<sq><a>(rm_rf)<e>"]);
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("byte 8"));
}

#[test]
fn a_recorded_run_renders_a_snapshot() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rec");
    ok(&[
        "run",
        scenario("smoke.toml").to_str().unwrap(),
        "--set",
        "ticks=600",
        "--record",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let frames = std::fs::read_to_string(out.join("telemetry.jsonl")).unwrap();
    let lines: Vec<&str> = frames.lines().collect();
    assert_eq!(lines.len(), 61, "a frame every 10 ticks and the final one");
    let last: serde_json::Value = serde_json::from_str(lines[60]).unwrap();
    assert_eq!(last["finished"], true);
    assert_eq!(last["robots"].as_array().unwrap().len(), 10);
    let png = tmp.path().join("f.png");
    let text =
        ok(&["snapshot", out.to_str().unwrap(), "--tick", "300", "--out", png.to_str().unwrap(), "--range-of", "9"]);
    assert!(text.contains("tick 300"));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let e = ikt(&["snapshot", tmp.path().to_str().unwrap()]);
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("--record"));
}

/// The processes whose parent is `pid`.
fn children_of(pid: u32) -> Vec<u32> {
    let mut v = vec![];
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else { continue };
        // Fields after the command name, which is in parentheses: state, ppid, ...
        let rest = stat.rsplit_once(')').map(|x| x.1).unwrap_or("");
        if rest.split_whitespace().nth(1).and_then(|x| x.parse::<u32>().ok()) == Some(pid) {
            v.push(p);
        }
    }
    v
}

/// Send SIGINT to `run` and wait (bounded) for it to end.
fn interrupt(run: &mut std::process::Child, what: &str) -> std::process::ExitStatus {
    // SAFETY: plain kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(run.id() as i32, libc::SIGINT) }, 0);
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(s) = run.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > end {
            let _ = run.kill();
            panic!("{what}: ikt run did not end after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Ctrl-C in the one-process layouts: the world stops itself (the in-memory
/// bus has no thread that could), and what was measured is written.
#[test]
fn ctrl_c_stops_a_run_in_one_process_and_keeps_what_it_measured() {
    for transport in ["mem", "zenoh"] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("x");
        let mut run = Command::new(IKT)
            .args(["run", scenario("smoke.toml").to_str().unwrap(), "--layout", "tasks", "--transport", transport])
            .args(["--set", "ticks=10000000", "--set", "stop_when_collected=false", "--quiet", "--out"])
            .arg(&out)
            .args(["--record", "--set", "telemetry_every=10"])
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // This layout writes its result files at the end only; the recording
        // grows as it goes, so bytes in it mean the run is under way.
        let rec = out.join("telemetry.jsonl.tmp");
        let end = Instant::now() + Duration::from_secs(60);
        while std::fs::metadata(&rec).map(|m| m.len()).unwrap_or(0) == 0 {
            assert!(Instant::now() < end, "{transport}: the run never got under way");
            std::thread::sleep(Duration::from_millis(20));
        }
        let status = interrupt(&mut run, transport);
        assert!(!status.success(), "{transport}: an interrupted run says so");
        let s = summary(&out);
        assert_eq!((s["complete"].as_bool(), s["stopped"].as_str()), (Some(false), Some("interrupted")), "{transport}");
        assert!(s["ticks_run"].as_u64().unwrap() > 0, "{transport}");
        // Every row up to the stop: tick 0, every 100 ticks, and the stop tick itself.
        let t = s["ticks_run"].as_u64().unwrap();
        let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        let ticks: Vec<u64> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        let mut want: Vec<u64> = (0..=t / 100).map(|i| i * 100).collect();
        if !t.is_multiple_of(100) {
            want.push(t);
        }
        assert_eq!(ticks, want, "{transport}: the rows up to the stop at tick {t}");
    }
}

#[test]
fn ctrl_c_ends_every_child_process() {
    let tmp = tempfile::tempdir().unwrap();
    let mut run = Command::new(IKT)
        .args([
            "run",
            scenario("smoke.toml").to_str().unwrap(),
            "--set",
            "ticks=10000000",
            "--set",
            "stop_when_collected=false",
            "--quiet",
        ])
        .arg("--out")
        .arg(tmp.path().join("x"))
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let pid = run.id();
    let end = Instant::now() + Duration::from_secs(60);
    let kids = loop {
        let k = children_of(pid);
        if k.len() == 11 {
            break k;
        }
        assert!(Instant::now() < end, "the world and 10 robots never started ({} children)", k.len());
        std::thread::sleep(Duration::from_millis(50));
    };
    // Under way: the world has written rows (tick 0 and tick 100).
    let csv = tmp.path().join("x/timeseries.csv");
    while std::fs::read_to_string(&csv).map(|t| t.lines().count()).unwrap_or(0) < 3 {
        assert!(Instant::now() < end, "the run never got under way");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = interrupt(&mut run, "processes");
    assert!(!status.success(), "an interrupted run says so");
    for k in kids {
        assert!(!Path::new(&format!("/proc/{k}")).exists(), "child {k} outlived the launcher");
    }
    // What was measured is kept, marked incomplete.
    let s = summary(&tmp.path().join("x"));
    assert_eq!(s["complete"], false);
    assert_eq!(s["stopped"], "interrupted");
    let ticks = s["ticks_run"].as_u64().unwrap();
    assert!(ticks > 0, "it ran a while before the interrupt");
    assert!(s["dead_robots"].as_array().unwrap().is_empty(), "robots stopped after the world, not counted dead");
    let rows = std::fs::read_to_string(tmp.path().join("x/timeseries.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows as u64, ticks / 100 + 1 + u64::from(!ticks.is_multiple_of(100)), "every row up to the stop");
}

#[test]
fn a_world_killed_mid_run_leaves_its_rows_and_the_launcher_says_where() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("w");
    let run = Command::new(IKT)
        .args(["run", scenario("smoke.toml").to_str().unwrap(), "--set", "ticks=10000000", "--set"])
        // No restart (`tests/recovery.rs` has the world started again).
        .args(["stop_when_collected=false", "--quiet", "--restart", "0", "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = run.id();
    let mut kids = Kids(vec![run]);
    // The world is the child that has written rows; wait for a few.
    let end = Instant::now() + Duration::from_secs(60);
    let rows = |p: &Path| std::fs::read_to_string(p.join("timeseries.csv")).map(|t| t.lines().count()).unwrap_or(0);
    while rows(&out) < 6 {
        assert!(Instant::now() < end, "no rows written as the run went");
        std::thread::sleep(Duration::from_millis(50));
    }
    let world = children_of(pid)
        .into_iter()
        .find(|k| std::fs::read_to_string(format!("/proc/{k}/cmdline")).unwrap_or_default().contains("world"))
        .expect("the world-server child");
    // SAFETY: plain kill(2) on our child's child.
    assert_eq!(unsafe { libc::kill(world as i32, libc::SIGKILL) }, 0);
    let run = kids.0.pop().unwrap();
    let o = run.wait_with_output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("world-server failed") && err.contains("timeseries.csv"), "{err}");
    assert!(rows(&out) >= 6, "the rows it wrote are still there");
    assert!(out.join("scenario.toml").exists());
    assert!(!out.join("summary.json").exists(), "no summary: the world never finished");
}

#[test]
fn a_sweep_resumes_without_rerunning_finished_trials() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("s.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"tiny\"\nscenario = \"{}\"\ntrials = 2\nfirst_seed = 1\nclaims = [\"proposition1\"]\n[set]\nticks = 800\n[grid]\nmodality = [\"QRU\", \"EU\"]\n[[plot]]\nkind = \"lines\"\nfile = \"q.png\"\nx = \"modality\"\ny = [\"queries\"]\n",
            scenario("smoke.toml").display()
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let sweep = || ok(&["sweep", study.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]);
    sweep();
    let trials: Vec<PathBuf> = ["modality-QRU", "modality-EU"]
        .iter()
        .flat_map(|p| (1..=2).map(move |s| format!("{p}/seed-{s}")))
        .map(|d| out.join("trials").join(d).join("summary.json"))
        .collect();
    let stamps: Vec<_> = trials.iter().map(|t| std::fs::metadata(t).unwrap().modified().unwrap()).collect();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("4 trials (0 failed or missing; 4 run now"), "{report}");
    // A half-finished trial (no summary.json) and an interrupted one
    // ("complete": false) are run again; the others are not.
    std::fs::remove_file(&trials[3]).unwrap();
    let mut s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&trials[2]).unwrap()).unwrap();
    s["complete"] = serde_json::Value::Bool(false);
    std::fs::write(&trials[2], s.to_string()).unwrap();
    sweep();
    for (t, s) in trials.iter().zip(&stamps).take(2) {
        assert_eq!(std::fs::metadata(t).unwrap().modified().unwrap(), *s, "{} was run again", t.display());
    }
    assert!(trials[3].exists());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("2 run now") && report.contains("2 reused"), "{report}");
    assert_eq!(summary(trials[2].parent().unwrap())["complete"], true, "the interrupted trial was rerun");
    for f in ["aggregate.csv", "timeseries.csv", "q.png", "q.csv"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The study changed (another tick limit): every trial's scenario differs
    // from the one it ran, so every trial runs again.
    let text = std::fs::read_to_string(&study).unwrap().replace("ticks = 800", "ticks = 700");
    std::fs::write(&study, text).unwrap();
    sweep();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("4 run now"), "{report}");
    for t in &trials {
        assert_eq!(summary(t.parent().unwrap())["ticks_limit"], 700, "{} was not rerun", t.display());
    }
}

/// The committed per-trial numbers are enough: with every trial folder gone,
/// `--report-only` rebuilds the same report (every claim, number and verdict)
/// and the same aggregate table from `trials.csv` alone.
#[test]
fn a_report_rebuilt_from_trials_csv_alone_equals_the_sweeps_own() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("s.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"tiny\"\nscenario = \"{}\"\ntrials = 3\nfirst_seed = 1\nclaims = [\"proposition1\", \"eu_ahead_of_ebu\"]\n[set]\nticks = 600\n[grid]\nmodality = [\"QRA\", \"QRU\", \"EU\", \"EBU\"]\n",
            scenario("smoke.toml").display()
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let s = study.to_str().unwrap();
    ok(&["sweep", s, "--quiet", "--out", out.to_str().unwrap()]);
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let (report, aggregate, trials) = (read("report.md"), read("aggregate.csv"), read("trials.csv"));
    assert_eq!(trials.lines().count(), 1 + 12, "a header and one row per trial");
    assert!(trials.lines().next().unwrap().starts_with("point,modality,seed,targets,"));
    std::fs::remove_dir_all(out.join("trials")).unwrap();
    ok(&["sweep", s, "--quiet", "--out", out.to_str().unwrap(), "--report-only"]);
    // The header says how many trials ran now and were reused: every one is reused now.
    let body = |r: &str| r.lines().filter(|l| !l.contains(" trials (")).collect::<Vec<_>>().join("\n");
    let rebuilt = read("report.md");
    assert!(rebuilt.contains("12 trials (0 failed or missing; 0 run now, 12 reused"), "{rebuilt}");
    assert_eq!(body(&rebuilt), body(&report));
    assert_eq!(read("aggregate.csv"), aggregate);
    assert_eq!(read("trials.csv"), trials, "written back the same");
}

#[test]
fn a_sweep_in_shards_reports_what_one_sweep_does() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("s.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"shards\"\nscenario = \"{}\"\ntrials = 3\nclaims = [\"proposition1\", \"indirect_faster_than_qru\"]\n[set]\nticks = 600\n[grid]\nmodality = [\"QRU\", \"EU\"]\n",
            scenario("smoke.toml").display()
        ),
    )
    .unwrap();
    let (sharded, whole) = (tmp.path().join("sharded"), tmp.path().join("whole"));
    let sweep = |out: &Path, extra: &[&str]| {
        let mut a = vec!["sweep", study.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        ikt(&a)
    };
    assert!(sweep(&sharded, &["--shard", "1/2"]).status.success());
    assert!(!sharded.join("report.md").exists(), "a shard writes no report");
    // Half the trials are there: a report now names what is missing (and says so by its exit code).
    let partial = sweep(&sharded, &["--report-only"]);
    assert!(!partial.status.success());
    let report = std::fs::read_to_string(sharded.join("report.md")).unwrap();
    assert_eq!(report.matches("- shards: missing: ").count(), 3, "{report}");
    assert!(sweep(&sharded, &["--shard", "2/2"]).status.success());
    assert!(sweep(&sharded, &["--report-only"]).status.success());
    assert!(sweep(&whole, &[]).status.success());
    let body = |d: &Path| {
        let r = std::fs::read_to_string(d.join("report.md")).unwrap();
        r.lines().filter(|l| !l.contains(" trials (")).collect::<Vec<_>>().join("\n")
    };
    assert_eq!(body(&sharded), body(&whole));
    assert_eq!(
        std::fs::read_to_string(sharded.join("aggregate.csv")).unwrap(),
        std::fs::read_to_string(whole.join("aggregate.csv")).unwrap()
    );
    assert!(body(&whole).contains("Proposition 1"));
    assert!(ikt(&["sweep", study.to_str().unwrap(), "--shard", "3/2"]).status.code() == Some(2));
}

#[test]
fn the_documented_metric_list_is_the_counter_table() {
    let metrics = ok(&["metrics"]);
    let doc = std::fs::read_to_string(root().join("docs/metrics.md")).unwrap();
    assert!(doc.contains(&metrics), "docs/metrics.md's list differs from `ikt metrics`; paste its output:\n{metrics}");
    for c in ikt_wire::counters::Counters::ALL {
        assert!(metrics.contains(&format!("`{}`", c.name)), "{}", c.name);
    }
}

#[test]
fn the_documented_node_list_is_the_registry_and_the_export_describes_each_leaf() {
    let nodes = ok(&["bt", "nodes"]);
    let doc = std::fs::read_to_string(root().join("docs/trees.md")).unwrap();
    assert!(doc.contains(&nodes), "docs/trees.md's node list differs from `ikt bt nodes`; paste its output:\n{nodes}");
    let xml = ok(&["bt", "export", "--robot-type", "multi", "--format", "btcpp"]);
    for l in ikt_bt::tree::registry().iter().filter(|l| !l.name.contains('<')) {
        if xml.contains(&format!("ID=\"{}\"", l.name)) {
            assert!(xml.contains(&format!("ID=\"{}\"><MetadataFields><Metadata description=", l.name)), "{}", l.name);
        }
    }
}

/// The `[model]` table of docs/studies.md names every key of `Model` with
/// its default and its one alternative (`Model::alternatives`), in that order.
#[test]
fn the_documented_model_table_is_the_model() {
    let doc = std::fs::read_to_string(root().join("docs/studies.md")).unwrap();
    let rows: Vec<Vec<String>> = doc
        .lines()
        .skip_while(|l| !l.starts_with("| choice | `[model]` key |"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    let default = serde_json::to_value(ikt_wire::model::Model::default()).unwrap();
    let keys = default.as_object().unwrap();
    assert_eq!(rows.len(), keys.len(), "one row per [model] key: {rows:?}");
    let value = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        v => v.to_string(),
    };
    for (name, m) in ikt_wire::model::Model::alternatives() {
        let (key, alt) = name.split_once('=').expect("alternatives are named key=value");
        let alt_json = serde_json::to_value(m).unwrap();
        assert_eq!(value(&alt_json[key]), alt, "{name}");
        let row = rows.iter().find(|r| r[2] == format!("`{key}`")).unwrap_or_else(|| panic!("no row for `{key}`"));
        assert!(row[3].starts_with(&format!("`{}`", value(&keys[key]))), "{key}: default is {}: {row:?}", keys[key]);
        assert!(row[4].starts_with(&format!("`{alt}`")), "{key}: alternative is {alt}: {row:?}");
    }
}

/// One source for every number: each decimal figure the study guides quote
/// (docs/studies.md's findings, docs/trust.md) is in a committed report, so
/// a rerun that changes a report fails here until the guide says the same.
#[test]
fn every_figure_the_study_guides_quote_is_in_a_committed_report() {
    fn reports(dir: &std::path::Path, out: &mut String) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                reports(&p, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push_str(&std::fs::read_to_string(&p).unwrap());
            }
        }
    }
    let mut all = String::new();
    reports(&root().join("results"), &mut all);
    let studies = std::fs::read_to_string(root().join("docs/studies.md")).unwrap();
    let found = studies.split("## What the committed reproduction found").nth(1).expect("the findings section");
    let trust = std::fs::read_to_string(root().join("docs/trust.md")).unwrap();
    let found_trust = trust.split("### What it found").nth(1).expect("the trust study's findings");
    for (doc, text) in [("docs/studies.md", found), ("docs/trust.md", found_trust)] {
        let b = text.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let starts = b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'));
            if !starts {
                i += 1;
                continue;
            }
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            let n = text[i..j].trim_end_matches('.');
            if n.contains('.') && !(j < b.len() && b[j].is_ascii_alphabetic()) {
                assert!(all.contains(n), "{doc} quotes {n}, which no committed report under results/ has");
            }
            i = j.max(i + 1);
        }
    }
}

/// A verdict table in the study guide is a copy of a committed report's:
/// each of its rows is the first cells of a row of some report under results/.
#[test]
fn every_verdict_row_the_study_guide_shows_is_a_committed_reports_row() {
    fn rows(dir: &std::path::Path, out: &mut Vec<Vec<String>>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                rows(&p, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.extend(std::fs::read_to_string(&p).unwrap().lines().filter(|l| l.starts_with("| ")).map(cells));
            }
        }
    }
    fn cells(line: &str) -> Vec<String> {
        line.trim().trim_matches('|').split(" | ").map(|c| c.trim().to_string()).collect()
    }
    let mut reported = vec![];
    rows(&root().join("results"), &mut reported);
    let studies = std::fs::read_to_string(root().join("docs/studies.md")).unwrap();
    let found = studies.split("## What the committed reproduction found").nth(1).expect("the findings section");
    let verdict = |c: &String| ["**holds**", "**contradicted**", "**not shown**"].contains(&c.as_str());
    let mut checked = 0;
    for line in found.lines().filter(|l| l.starts_with("| ")) {
        let mine = cells(line);
        if !mine.iter().any(verdict) {
            continue;
        }
        checked += 1;
        assert!(
            reported.iter().any(|r| r.len() >= mine.len() && r[..mine.len()] == mine[..]),
            "docs/studies.md shows a verdict row no committed report has: {line}"
        );
    }
    assert!(checked >= 20, "the findings show the reproduction's verdicts ({checked} rows)");
}

/// `ikt bt export --lie` prints the item a liar sends: well-formed, about
/// the colour asked, and sending it to another zone; a bad colour is named.
#[test]
fn bt_export_shows_what_a_liar_sends() {
    let text = ok(&["bt", "export", "--lie", "red", "--seed", "3", "--robot", "7"]);
    let tree = ikt_bt::stringbt::parse(text.trim()).expect("stringBT");
    let ikt_bt::tree::Node::Subtree { child, .. } = tree else { panic!("an item: {text}") };
    let ikt_bt::tree::Node::Sequence(parts) = *child else { panic!("a sequence: {text}") };
    let s_q = ikt_bt::stringbt::print(&ikt_bt::tree::Node::Sequence(parts[..2].to_vec()));
    let item =
        ikt_bt::knowledge::Item::from_wire(&s_q, &ikt_bt::stringbt::print(&parts[2])).expect("passes the checks");
    assert_eq!(item.colour(), Some(ikt_wire::Colour::Red));
    assert!(item.misdirects(), "{text}");
    let bad = ikt(&["bt", "export", "--lie", "purple"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("\"purple\" is not a colour"));
}
