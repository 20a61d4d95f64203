//! `ikt snapshot`: one frame of a recorded run (`telemetry.jsonl`) as a PNG,
//! drawn without a browser: the arena to scale, the zones, free targets, and
//! robots by state (carriers filled with the colour they carry).

use ikt_wire::msg::{RobotState, Telemetry};
use ikt_wire::Colour;
use plotters::prelude::*;
use std::io::BufRead;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
/// `ikt snapshot`: one recorded frame as PNG.
pub struct SnapshotArgs {
    /// A result folder with telemetry.jsonl (`ikt run --record`), or the file itself
    pub dir: PathBuf,
    /// The frame at or before this tick (default: the last)
    #[arg(long)]
    pub tick: Option<u64>,
    #[arg(long, default_value = "frame.png")]
    /// Output PNG
    pub out: PathBuf,
    /// Draw this robot's communication range
    #[arg(long)]
    pub range_of: Option<u16>,
    /// Image side in pixels
    #[arg(long, default_value_t = 900)]
    pub size: u32,
}

/// The colour a target colour is drawn in.
pub fn colour(c: Colour) -> RGBColor {
    match c {
        Colour::Red => RGBColor(220, 40, 40),
        Colour::Green => RGBColor(40, 160, 60),
        Colour::Yellow => RGBColor(225, 190, 0),
        Colour::Blue => RGBColor(40, 90, 220),
    }
}

/// The colour a robot state is drawn in.
pub fn state_colour(s: RobotState) -> RGBColor {
    match s {
        RobotState::RandomWalk => RGBColor(120, 120, 120),
        RobotState::Querying => RGBColor(200, 0, 200),
        RobotState::Responding => RGBColor(0, 180, 200),
        RobotState::Eavesdropping => RGBColor(255, 140, 0),
        RobotState::Carrying => RGBColor(0, 0, 0),
        RobotState::Waiting => RGBColor(30, 30, 30),
        RobotState::Avoiding => RGBColor(140, 90, 40),
    }
}

/// The frame at or before `tick` (the last frame when `tick` is None).
pub fn load_frame(path: &Path, tick: Option<u64>) -> Result<Telemetry, String> {
    let file = if path.is_dir() { path.join("telemetry.jsonl") } else { path.to_path_buf() };
    let f = std::fs::File::open(&file)
        .map_err(|e| format!("{}: {e} (record a run with `ikt run --record`)", file.display()))?;
    let mut best: Option<Telemetry> = None;
    for (n, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| e.to_string())?;
        let t: Telemetry = serde_json::from_str(&line).map_err(|e| format!("{}:{}: {e}", file.display(), n + 1))?;
        if tick.is_some_and(|k| t.tick > k) {
            break;
        }
        best = Some(t);
    }
    best.ok_or_else(|| format!("{}: no frame at or before that tick", file.display()))
}

/// Draw frame `t` into `out` (`size` pixels a side, optionally one robot's radio range).
pub fn draw(t: &Telemetry, out: &Path, size: u32, range_of: Option<u16>) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let root = BitMapBackend::new(out, (size, size + 60)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let total: u32 = t.collected.iter().sum();
    let caption = format!(
        "{} · tick {} · collected {total} · queries {} · updates {}",
        t.run, t.tick, t.counters.queries, t.counters.updates_total
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(10)
        .build_cartesian_2d(0f64..t.arena[0], 0f64..t.arena[1])
        .map_err(|x| e(&x))?;
    chart.plotting_area().fill(&RGBColor(250, 250, 245)).map_err(|x| e(&x))?;
    for z in &t.zones {
        let c = colour(z.colour);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(z.cx - z.half, z.cy - z.half), (z.cx + z.half, z.cy + z.half)],
                c.mix(0.25).filled(),
            )))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(z.cx - z.half, z.cy - z.half), (z.cx + z.half, z.cy + z.half)],
                c.stroke_width(2),
            )))
            .map_err(|x| e(&x))?;
    }
    chart
        .draw_series(
            t.targets
                .iter()
                .map(|g| Rectangle::new([(g.x - 6.0, g.y - 6.0), (g.x + 6.0, g.y + 6.0)], colour(g.colour).filled())),
        )
        .map_err(|x| e(&x))?;
    if let Some(id) = range_of {
        if let Some(r) = t.robots.iter().find(|r| r.id == id) {
            let px = (t.comm_range / t.arena[0] * size as f64) as i32;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (r.x, r.y),
                    px,
                    RGBColor(0, 120, 255).mix(0.6).stroke_width(2),
                )))
                .map_err(|x| e(&x))?;
        }
    }
    let rpx = ((11.0 / t.arena[0]) * size as f64).max(4.0) as i32;
    for r in &t.robots {
        let st = if r.alive { state_colour(r.state) } else { RGBColor(255, 255, 255) };
        let fill = r.carrying.map(colour).unwrap_or(st);
        chart.draw_series(std::iter::once(Circle::new((r.x, r.y), rpx, fill.filled()))).map_err(|x| e(&x))?;
        chart.draw_series(std::iter::once(Circle::new((r.x, r.y), rpx + 1, st.stroke_width(2)))).map_err(|x| e(&x))?;
        let (hx, hy) = (r.x + r.heading.cos() * 25.0, r.y + r.heading.sin() * 25.0);
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(r.x, r.y), (hx, hy)], st.stroke_width(1))))
            .map_err(|x| e(&x))?;
    }
    // Legend of states.
    for (i, s) in RobotState::ALL.iter().enumerate() {
        let x = 10 + (i as i32 % 4) * (size as i32 / 4);
        let y = size as i32 + 20 + (i as i32 / 4) * 20;
        root.draw(&Circle::new((x + 6, y), 6, state_colour(*s).filled())).map_err(|x| e(&x))?;
        let label = if *s == RobotState::Carrying {
            "carrying (filled: its colour)".to_string()
        } else {
            s.name().replace('_', " ")
        };
        root.draw(&Text::new(label, (x + 18, y - 8), ("sans-serif", 15))).map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))
}

/// `ikt snapshot`.
pub fn main(a: &SnapshotArgs) -> i32 {
    match load_frame(&a.dir, a.tick).and_then(|t| draw(&t, &a.out, a.size, a.range_of).map(|_| t.tick)) {
        Ok(tick) => {
            println!("{}: tick {tick}", a.out.display());
            0
        }
        Err(e) => {
            eprintln!("ikt snapshot: {e}");
            2
        }
    }
}
