//! The radio cell grid: square cells of a fixed side over the arena. A radio
//! message's key names the cell of its sender's position at the send tick, and
//! an agent subscribes to the cells its hearing disc can touch, so the
//! subscriptions themselves do the range filtering (the world's radio model
//! still decides exactly who hears what).

use serde::{Deserialize, Serialize};

/// One cell: column `x`, row `y`, counted from the arena's origin. Ordered
/// row first, the order [`CellGrid::cells_near`] lists cells in, so that a
/// disc's cells come out sorted and an agent diffs them without sorting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Cell {
    /// Column: `floor(x / side)`.
    pub x: u32,
    /// Row: `floor(y / side)`.
    pub y: u32,
}

impl Ord for Cell {
    fn cmp(&self, o: &Cell) -> std::cmp::Ordering {
        (self.y, self.x).cmp(&(o.y, o.x))
    }
}

impl PartialOrd for Cell {
    fn partial_cmp(&self, o: &Cell) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

/// Cells of side `side` (> 0) over the quadrant x, y ≥ 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellGrid {
    side: f64,
}

/// The most cells one hearing disc may cover; a disc needing more is clamped
/// to the cells nearest its centre (a scenario validates against this).
pub const MAX_CELLS_PER_DISC: usize = 64;

/// Whether a hearing disc of radius `reach` over cells of side `side` fits
/// within [`MAX_CELLS_PER_DISC`] by its bounding box (the rule scenarios and
/// agent setups are validated by).
pub fn disc_fits(side: f64, reach: f64) -> bool {
    let per_axis = (2.0 * reach / side).ceil() + 1.0;
    side.is_finite() && side > 0.0 && per_axis * per_axis <= MAX_CELLS_PER_DISC as f64
}

/// A disc is enumerated only within this many cells of its centre's cell on
/// each axis. Every disc that fits (`disc_fits`) spans at most 8 cells per
/// axis, so this never clips one; it bounds the work for one that does not
/// (a huge radius over tiny cells would otherwise walk billions of cells).
const WINDOW: u32 = 8;

impl CellGrid {
    /// A grid of cells of this side; a side that is not a positive finite
    /// number is replaced by 1 (scenarios validate it; this keeps the type total).
    pub fn new(side: f64) -> CellGrid {
        CellGrid { side: if side.is_finite() && side > 0.0 { side } else { 1.0 } }
    }

    /// The cell side.
    pub fn side(&self) -> f64 {
        self.side
    }

    fn index(&self, v: f64) -> u32 {
        // Negative, NaN and huge coordinates land in the border cells: a
        // float-to-int cast saturates (NaN to 0), and for what is left it
        // truncates, which is floor (no libm call on baseline x86-64).
        (v / self.side) as u32
    }

    /// The cell a point lies in.
    pub fn cell_of(&self, x: f64, y: f64) -> Cell {
        Cell { x: self.index(x), y: self.index(y) }
    }

    /// Every cell that a closed disc of radius `r` around (x, y) touches, in
    /// ascending order (row, then column). A cell touches the disc when its
    /// closest point is within `r`.
    pub fn cells_near(&self, x: f64, y: f64, r: f64, out: &mut Vec<Cell>) {
        self.cells_near_with_slack(x, y, r, out);
    }

    /// [`CellGrid::cells_near`], and how far the centre may move before the
    /// list can change (0 when this cannot say). A point's distance to a cell
    /// changes by at most the distance the point moves, so no cell can cross
    /// the radius, either way, within the smallest gap between a cell's
    /// distance and `r`; cells beyond the disc's bounding box are at least
    /// the box's gap to the next row or column away. Less a margin far above
    /// the rounding of the distance test, so the test on the new point gives
    /// the same answer for every cell.
    pub fn cells_near_with_slack(&self, x: f64, y: f64, r: f64, out: &mut Vec<Cell>) -> f64 {
        out.clear();
        let r = if r.is_finite() && r >= 0.0 { r } else { 0.0 };
        let (cx, cy) = (self.index(x), self.index(y));
        let (bx0, bx1, by0, by1) = (self.index(x - r), self.index(x + r), self.index(y - r), self.index(y + r));
        let x0 = bx0.max(cx.saturating_sub(WINDOW));
        let x1 = bx1.min(cx.saturating_add(WINDOW));
        let y0 = by0.max(cy.saturating_sub(WINDOW));
        let y1 = by1.min(cy.saturating_add(WINDOW));
        let side = self.side;
        // A window clipped to the centre's neighbourhood: no promise.
        let mut slack = if (x0, x1, y0, y1) == (bx0, bx1, by0, by1) { f64::INFINITY } else { 0.0 };
        if x0 > 0 {
            slack = slack.min(x - x0 as f64 * side - r);
        }
        if x1 < u32::MAX {
            slack = slack.min((x1 as f64 + 1.0) * side - x - r);
        }
        if y0 > 0 {
            slack = slack.min(y - y0 as f64 * side - r);
        }
        if y1 < u32::MAX {
            slack = slack.min((y1 as f64 + 1.0) * side - y - r);
        }
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let near = |c: u32, v: f64| {
                    let lo = c as f64 * side;
                    v.clamp(lo, lo + side)
                };
                let (nx, ny) = (near(cx, x), near(cy, y));
                let d2 = (nx - x).powi(2) + (ny - y).powi(2);
                if d2 <= r * r && out.len() < MAX_CELLS_PER_DISC {
                    out.push(Cell { x: cx, y: cy });
                }
                slack = slack.min((d2.sqrt() - r).abs());
            }
        }
        if out.len() >= MAX_CELLS_PER_DISC {
            slack = 0.0; // clipped by the cap
        }
        if out.is_empty() {
            out.push(self.cell_of(x, y));
            slack = 0.0;
        }
        let margin = 1e-7 * (1.0 + r + x.abs() + y.abs() + side);
        if slack.is_finite() {
            (slack - margin).max(0.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn cells_of_points_and_borders() {
        let g = CellGrid::new(200.0);
        assert_eq!(g.cell_of(0.0, 0.0), Cell { x: 0, y: 0 });
        assert_eq!(g.cell_of(199.999, 200.0), Cell { x: 0, y: 1 });
        assert_eq!(g.cell_of(-5.0, f64::NAN), Cell { x: 0, y: 0 });
        assert_eq!(g.cell_of(1e30, 450.0), Cell { x: u32::MAX, y: 2 });
        assert_eq!(CellGrid::new(0.0).side(), 1.0);
        assert_eq!(CellGrid::new(f64::NAN).side(), 1.0);
    }

    #[test]
    fn the_slack_is_the_nearest_change() {
        let g = CellGrid::new(100.0);
        let mut v = Vec::new();
        // Centre of cell (5,5), radius 60: the side neighbours are 10 inside
        // the disc, the corners 10.7 outside, the next ring 90 away: 10.
        let s = g.cells_near_with_slack(550.0, 550.0, 60.0, &mut v);
        assert!((s - 10.0).abs() < 1e-3, "{s}");
        // On a border the list changes with any move: no slack.
        assert_eq!(g.cells_near_with_slack(550.0, 550.0, 50.0, &mut v), 0.0);
    }

    #[test]
    fn a_disc_touches_the_cells_it_reaches_and_no_corner_it_misses() {
        let g = CellGrid::new(100.0);
        let mut v = Vec::new();
        // Centre of cell (5,5), radius 60: reaches the 4 side neighbours, not the corners.
        g.cells_near(550.0, 550.0, 60.0, &mut v);
        assert_eq!(v.len(), 5, "{v:?}");
        assert!(!v.contains(&Cell { x: 4, y: 4 }));
        // Radius 75 reaches the corners too (distance to a corner point is 70.7).
        g.cells_near(550.0, 550.0, 75.0, &mut v);
        assert_eq!(v.len(), 9);
    }

    proptest! {
        /// The property the radio relies on: a point within r of the centre lies in a listed cell.
        #[test]
        fn every_point_in_the_disc_is_in_a_listed_cell(
            cx in 0.0..3000.0f64, cy in 0.0..3000.0f64, r in 0.0..600.0f64,
            a in 0.0..std::f64::consts::TAU, f in 0.0..0.999f64, side in 20.0..800.0f64,
        ) {
            let g = CellGrid::new(side);
            let mut v = Vec::new();
            g.cells_near(cx, cy, r, &mut v);
            let (px, py) = (cx + f * r * a.cos(), cy + f * r * a.sin());
            prop_assume!(px >= 0.0 && py >= 0.0);
            prop_assume!(v.len() < MAX_CELLS_PER_DISC);
            prop_assert!(v.contains(&g.cell_of(px, py)), "{:?} not in {:?}", g.cell_of(px, py), v);
        }

        /// Within its slack, a centre that moves keeps its list of cells.
        #[test]
        fn a_centre_moving_less_than_the_slack_keeps_its_cells(
            cx in 0.0..3000.0f64, cy in 0.0..3000.0f64, r in 0.0..600.0f64, side in 20.0..800.0f64,
            a in 0.0..std::f64::consts::TAU, f in 0.0..1.0f64,
        ) {
            let g = CellGrid::new(side);
            let (mut before, mut after) = (Vec::new(), Vec::new());
            let slack = g.cells_near_with_slack(cx, cy, r, &mut before);
            let (mx, my) = (cx + f * slack * a.cos(), cy + f * slack * a.sin());
            g.cells_near(mx, my, r, &mut after);
            prop_assert_eq!(&before, &after, "moved {} of a slack of {}", f * slack, slack);
        }

        /// Agents diff consecutive lists by merging: the list must be strictly ascending.
        #[test]
        fn a_disc_lists_its_cells_strictly_ascending(
            cx in -100.0..3000.0f64, cy in -100.0..3000.0f64, r in 0.0..900.0f64, side in 20.0..800.0f64,
        ) {
            let mut v = Vec::new();
            CellGrid::new(side).cells_near(cx, cy, r, &mut v);
            prop_assert!(v.windows(2).all(|w| w[0] < w[1]), "{:?}", v);
        }
    }
}
