//! 06: a tree authored in Groot2 (BehaviorTree.CPP XML, `cautious.xml`) run
//! as a robot group of one's own (`scenario.toml`: `[[robots.group]] tree =
//! "cautious.xml"`), and how far the scouts' own items spread under each
//! modality: the robots whose final tree holds the scouts' cautious T_ka*.
//!
//! cargo run --release -p ikt-examples --example 06_groot2_tree

use ikt_launch::inproc::run_mem;
use ikt_wire::Modality;
use ikt_world::scenario::Scenario;

fn main() {
    let dir = ikt_examples::root().join("examples/06_groot2_tree");
    let text = std::fs::read_to_string(dir.join("scenario.toml")).expect("scenario.toml");
    // The scouts' own action sub-tree, as the scenario read it from the XML.
    let base = Scenario::from_toml_in(&text, &[], &dir).unwrap_or_else(|e| panic!("{e}"));
    let scouts = base.groups().into_iter().find(|g| g.name == "scouts").expect("a scouts group");
    let cautious = "<sq><iv><c>(obstacle_near)<e><a>(pick)";
    println!("scouts: {} robots, ids {}-{}, items:", scouts.count, scouts.first, scouts.first + scouts.count - 1);
    for i in &scouts.items {
        println!("  {i}");
    }
    let others = base.robots.total() - scouts.count as usize;
    let mut reached = vec![];
    for m in [Modality::Qru, Modality::Eu, Modality::Ebu] {
        let (mut holders, mut levels, mut ticks) = (0.0, 0.0, 0.0);
        let seeds = 1..=3u64;
        for seed in seeds.clone() {
            let sets = [format!("modality={}", m.name()), format!("seed={seed}")];
            let sc = Scenario::from_toml_in(&text, &sets, &dir).unwrap_or_else(|e| panic!("{e}"));
            let r = run_mem(sc, &format!("example-06-{m}-{seed}"), |_| {}).expect("a run");
            let mine = scouts.first as usize..(scouts.first + scouts.count) as usize;
            holders += r
                .trees
                .iter()
                .enumerate()
                .filter(|(i, t)| !mine.contains(i) && t.as_deref().is_some_and(|t| t.contains(cautious)))
                .count() as f64;
            let ignorant = r.summary.groups.iter().find(|g| g.name == "ignorant").expect("ignorant robots");
            levels += ignorant.mean_level;
            ticks += r.summary.ticks_run as f64;
        }
        let n = seeds.count() as f64;
        println!(
            "{:>3}: the scouts' cautious items reached {:4.1} of {others} other robots · ignorant mean level {:.2} · {:.0} ticks (mean of {n} seeds)",
            m.name(),
            holders / n,
            levels / n,
            ticks / n
        );
        reached.push(holders / n);
    }
    let spread = reached.iter().all(|r| *r > 0.0);
    println!("the Groot2 tree's own items spread under every modality: {}", if spread { "yes" } else { "NO" });
    assert!(spread);
}
