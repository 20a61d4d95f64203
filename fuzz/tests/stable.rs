//! The fuzz harnesses on stable: the committed seed corpus, then a fixed
//! budget of generated cases (proptest, deterministic seed, so CI runs the
//! same cases every time; a failure is shrunk to a small input).
//! `IKT_FUZZ_CASES=N` multiplies the budget by N for a longer run.

use ikt_fuzz::HARNESSES;
use proptest::collection::vec;
use proptest::prelude::any;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::path::PathBuf;

fn corpus(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("corpus").join(name)
}

fn harness(name: &str) -> fn(&[u8]) {
    HARNESSES.iter().find(|(n, _)| *n == name).map(|(_, f)| *f).expect("a harness of that name")
}

fn run(name: &str, cases: u32) {
    let f = harness(name);
    let mut seeds = 0;
    for e in std::fs::read_dir(corpus(name)).expect("the seed corpus folder") {
        let path = e.expect("a corpus entry").path();
        f(&std::fs::read(&path).expect("a corpus file"));
        seeds += 1;
    }
    assert!(seeds >= 4, "{name}: {seeds} seed files");
    let scale: u32 = std::env::var("IKT_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    let config = Config { cases: cases * scale, failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    if let Err(e) = runner.run(&vec(any::<u8>(), 0..4096), |data| {
        f(&data);
        Ok(())
    }) {
        panic!("{name}: {e}");
    }
}

#[test]
fn fuzz_codec() {
    run("codec", 50_000);
}

#[test]
fn fuzz_stringbt() {
    run("stringbt", 50_000);
}

#[test]
fn fuzz_agent_bytes() {
    run("agent_bytes", 30_000);
}

#[test]
fn fuzz_agent_trees() {
    run("agent_trees", 10_000);
}

#[test]
fn fuzz_world() {
    run("world", 10_000);
}

#[test]
fn fuzz_hubs() {
    run("hubs", 5_000);
}

#[test]
fn every_harness_has_a_seed_corpus_and_a_cargo_fuzz_target() {
    let targets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("targets").join("fuzz_targets");
    for (name, _) in HARNESSES {
        assert!(corpus(name).is_dir(), "no corpus for {name}");
        let t = std::fs::read_to_string(targets.join(format!("{name}.rs"))).expect("a cargo-fuzz target");
        assert!(
            t.contains("ikt_fuzz::HARNESSES") && t.contains(&format!("\"{name}\"")),
            "{name}.rs calls another harness"
        );
    }
}

/// Writes the seed corpus (`cargo test -p ikt-fuzz -- --ignored write_seed_corpus`):
/// valid encodings and texts behind the byte that selects raw input, and
/// fixed pseudo-random inputs for the structured harnesses.
#[test]
#[ignore]
fn write_seed_corpus() {
    use ikt_wire::codec::encode;
    use ikt_wire::msg::{Action, Radio, RadioBody, RobotState};
    use ikt_wire::{Modality, RobotId, RobotType};
    let write = |name: &str, i: usize, bytes: &[u8]| {
        std::fs::create_dir_all(corpus(name)).unwrap();
        std::fs::write(corpus(name).join(format!("seed-{i:02}")), bytes).unwrap();
    };
    let raw = |b: Vec<u8>| [vec![0u8], b].concat();
    let item = ikt_bt::knowledge::Item::for_colour(ikt_wire::Colour::Red);
    let codec = [
        encode(&Action::idle(7, RobotState::Carrying)),
        encode(&Radio {
            epoch: 0,
            tick: 3,
            sender: RobotId(2),
            seq: 0,
            body: RadioBody::Query { s_q: item.s_q_text() },
        }),
        encode(&Radio {
            epoch: 0,
            tick: 3,
            sender: RobotId(2),
            seq: 1,
            body: RadioBody::Response { querier: RobotId(1), s_q: item.s_q_text(), subtree: item.t_ka_text() },
        }),
        encode(&ikt_wire::msg::Report::default()),
        ikt_wire::codec::header_then(b""),
    ];
    for (i, b) in codec.into_iter().enumerate() {
        write("codec", i, &raw(b));
    }
    let mut texts: Vec<String> = Vec::new();
    for t in RobotType::ALL {
        texts.push(ikt_agent::trees::initial_tree(t, Modality::Ebu).0);
    }
    texts.push(item.t_ka_text());
    texts.push("<sq><c>(target_seen)<c>(no_such_leaf)<e>".into());
    texts.push("<pl:9><a>(pick)<e>".into());
    for (i, t) in texts.into_iter().enumerate() {
        write("stringbt", i, &raw(t.into_bytes()));
    }
    // A fixed generator (xorshift) for the structured harnesses' seeds.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for name in ["agent_bytes", "agent_trees", "world"] {
        for (i, len) in [64usize, 256, 1024, 2048, 4096, 8192].into_iter().enumerate() {
            let b: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            write(name, i, &b);
        }
    }
}
