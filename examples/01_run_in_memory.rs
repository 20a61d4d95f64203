//! 01: a scenario run through the library API on the in-memory bus: the
//! world and ten agents in this process, one thread, the same code as the
//! processes. Run twice: the same seed gives the same numbers.
//!
//! cargo run --release -p ikt-examples --example 01_run_in_memory

use ikt_examples::scenario;
use ikt_launch::inproc::run_mem;

fn main() {
    let sc = scenario("smoke.toml", &["ticks=3000", "modality=EU"]);
    let a = run_mem(sc.clone(), "example-01", |_| {}).expect("a run");
    let s = &a.summary;
    println!("{} robots, modality {:?}, seed {}", sc.robots.total(), sc.modality, sc.seed);
    println!("ticks run {} · collected {}/{}", s.ticks_run, s.collected.total, sc.targets.total());
    println!(
        "queries {} · responses {} · updates {}",
        s.counters.queries, s.counters.responses, s.counters.updates_total
    );
    println!("time-series rows {} · knowledge levels {:?}", a.rows.len(), s.knowledge_levels);
    let b = run_mem(sc, "example-01b", |_| {}).expect("a second run");
    let same = ikt_world::metrics::comparable(serde_json::to_value(&a.summary).expect("json"))
        == ikt_world::metrics::comparable(serde_json::to_value(&b.summary).expect("json"));
    println!("same numbers twice: {}", if same { "yes" } else { "NO" });
    assert!(same);
}
