//! A uniform spatial grid over the arena, so that neighbourhood queries cost
//! O(neighbours) and a tick O(N).

#[derive(Clone, Debug)]
/// A uniform grid of ids by cell, for neighbour look-ups in O(1).
pub struct Grid {
    cell: f64,
    cols: usize,
    rows: usize,
    cells: Vec<Vec<u32>>,
}

impl Grid {
    /// A grid over a width × height arena with square cells of side `cell`.
    pub fn new(width: f64, height: f64, cell: f64) -> Grid {
        let cols = ((width / cell).ceil() as usize).max(1);
        let rows = ((height / cell).ceil() as usize).max(1);
        Grid { cell, cols, rows, cells: vec![Vec::new(); cols * rows] }
    }

    fn index(&self, x: f64, y: f64) -> usize {
        let c = ((x / self.cell).max(0.0) as usize).min(self.cols - 1);
        let r = ((y / self.cell).max(0.0) as usize).min(self.rows - 1);
        r * self.cols + c
    }

    /// Empty every cell.
    pub fn clear(&mut self) {
        for c in &mut self.cells {
            c.clear();
        }
    }

    /// Put `id` in the cell of (x, y).
    pub fn insert(&mut self, id: u32, x: f64, y: f64) {
        let i = self.index(x, y);
        self.cells[i].push(id);
    }

    /// Take `id` out of the cell of (x, y).
    pub fn remove(&mut self, id: u32, x: f64, y: f64) {
        let i = self.index(x, y);
        if let Some(p) = self.cells[i].iter().position(|v| *v == id) {
            self.cells[i].swap_remove(p);
        }
    }

    /// Calls `f` for every id in the cells that the disc (x, y, r) touches;
    /// the caller checks the exact distance.
    pub fn for_each_near(&self, x: f64, y: f64, r: f64, mut f: impl FnMut(u32)) {
        let c0 = (((x - r) / self.cell).max(0.0) as usize).min(self.cols - 1);
        let c1 = (((x + r) / self.cell).max(0.0) as usize).min(self.cols - 1);
        let r0 = (((y - r) / self.cell).max(0.0) as usize).min(self.rows - 1);
        let r1 = (((y + r) / self.cell).max(0.0) as usize).min(self.rows - 1);
        for row in r0..=r1 {
            for col in c0..=c1 {
                for id in &self.cells[row * self.cols + col] {
                    f(*id);
                }
            }
        }
    }
}
