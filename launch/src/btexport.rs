//! `ikt bt export`: a robot type's initial tree, or any stringBT tree, as
//! stringBT, BehaviorTree.CPP v4 XML or Graphviz DOT; `ikt bt import`: a
//! BehaviorTree.CPP v4 XML file back to stringBT.

use ikt_agent::trees::initial_tree;
use ikt_bt::tree::{Label, Node};
use ikt_bt::{export, stringbt};
use ikt_wire::{Modality, RobotType};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
/// How `ikt bt export` prints a tree.
pub enum Format {
    /// stringBT, as on the wire
    Stringbt,
    /// stringBT, one node per line
    Pretty,
    /// BehaviorTree.CPP v4 XML, with the TreeNodesModel
    Btcpp,
    /// Graphviz DOT
    Dot,
}

#[derive(clap::Args, Debug, Clone)]
/// `ikt bt export`: a robot type's initial tree, or a given stringBT tree.
pub struct ExportArgs {
    /// Robot type whose initial tree to print
    #[arg(long, value_parser = parse_type, default_value = "ignorant")]
    pub robot_type: RobotType,
    #[arg(long, value_parser = parse_modality, default_value = "EU")]
    /// Modality whose T_Mod the tree carries
    pub modality: Modality,
    #[arg(long, value_enum, default_value = "stringbt")]
    /// Output format
    pub format: Format,
    /// Only T_Control (the paper's control tree) instead of all of T_ikt
    #[arg(long)]
    pub control_only: bool,
    /// Export this stringBT text instead (a robot's tree from trees.json, say);
    /// `@FILE` reads it from a file
    #[arg(long)]
    pub tree: Option<String>,
    /// Print Groot2's palette instead: every leaf of the registry as a
    /// BehaviorTree.CPP v4 TreeNodesModel (load it in Groot2, draw, save, `ikt bt import`)
    #[arg(long)]
    pub palette: bool,
    /// Print instead what a liar (`conduct = "liar"`) answers a query for
    /// this colour with: the item it sends, as the asker would merge it
    #[arg(long, value_parser = parse_colour)]
    pub lie: Option<ikt_wire::Colour>,
    /// With `--lie`: the run's seed and the liar's id (what it sends depends on both)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// With `--lie`: the liar's id
    #[arg(long, default_value_t = 0)]
    pub robot: u16,
}

fn parse_colour(s: &str) -> Result<ikt_wire::Colour, String> {
    ikt_wire::Colour::from_name(s).ok_or_else(|| format!("{s:?} is not a colour (red, green, yellow, blue)"))
}

fn parse_type(s: &str) -> Result<RobotType, String> {
    s.parse()
}

fn parse_modality(s: &str) -> Result<Modality, String> {
    s.parse()
}

/// The tree `a` asks for, rendered.
pub fn export(a: &ExportArgs) -> Result<String, String> {
    if a.palette {
        return Ok(export::palette());
    }
    if let Some(c) = a.lie {
        let s_q = ikt_bt::knowledge::s_q_for(c);
        let t_ka = ikt_agent::trust::wrong_subtree(a.seed, ikt_wire::RobotId(a.robot), &s_q);
        let item = ikt_bt::knowledge::Item::from_wire(&ikt_bt::knowledge::s_q_text(&s_q), &t_ka)
            .map_err(|e| format!("a liar's answer failed the checks: {e}"))?;
        return Ok(render(&item.tree(), a.format, &format!("lie_{}", c.name())));
    }
    let (text, name) = match &a.tree {
        Some(t) => {
            let t = match t.strip_prefix('@') {
                Some(path) => std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?,
                None => t.clone(),
            };
            (t, "tree".to_string())
        }
        None => (initial_tree(a.robot_type, a.modality).0, format!("{}_{}", a.robot_type, a.modality)),
    };
    let mut tree = stringbt::parse(text.trim()).map_err(|e| e.to_string())?;
    if a.control_only {
        tree = tree.find(Label::Control).cloned().ok_or("the tree has no T_Control")?;
    }
    Ok(render(&tree, a.format, &name))
}

/// `tree` in format `f` (`name` is the BehaviorTree.CPP tree id).
pub fn render(tree: &Node, f: Format, name: &str) -> String {
    match f {
        Format::Stringbt => stringbt::print(tree) + "\n",
        Format::Pretty => stringbt::pretty(tree),
        Format::Btcpp => export::to_btcpp(tree, name),
        Format::Dot => export::to_dot(tree, name),
    }
}

#[derive(clap::Args, Debug, Clone)]
/// `ikt bt import`: a BehaviorTree.CPP v4 XML file as stringBT.
pub struct ImportArgs {
    /// The XML file (its main tree: `main_tree_to_execute`, or the only one)
    pub file: std::path::PathBuf,
    /// One node per line instead of the wire's one-line form
    #[arg(long)]
    pub pretty: bool,
}

/// The tree of an XML file as stringBT, or an error naming the file, the
/// line, the column and the reason.
pub fn import(a: &ImportArgs) -> Result<String, String> {
    let f = a.file.display();
    let xml = std::fs::read_to_string(&a.file).map_err(|e| format!("{f}: {e}"))?;
    let tree = ikt_bt::import::from_btcpp(&xml).map_err(|e| format!("{f}: {e}"))?;
    Ok(if a.pretty { stringbt::pretty(&tree).trim_end().to_string() } else { stringbt::print(&tree) })
}
