//! A uniform spatial grid over the arena, so that neighbourhood queries cost
//! O(neighbours) and a tick O(N).

/// No id: the end of a cell's list.
const NONE: u32 = u32::MAX;

#[derive(Clone, Debug, PartialEq)]
/// A uniform grid of ids by cell, for neighbour look-ups in O(1).
///
/// Each cell is the head of a list threaded through `next` (by id): four
/// bytes a cell, where a `Vec` per cell was 24 and a pointer away from its
/// ids. With 10 000 robots the arena has some 200 000 cells, nearly all
/// empty, so what a look-up costs is the cache lines of the heads it reads.
/// Ids come out of a cell in no particular order: every caller's result is
/// independent of it (minimums, any-of, or sorted afterwards).
pub struct Grid {
    cell: f64,
    cols: usize,
    rows: usize,
    head: Vec<u32>,
    next: Vec<u32>,
}

impl Grid {
    /// A grid over a width × height arena with square cells of side `cell`.
    pub fn new(width: f64, height: f64, cell: f64) -> Grid {
        let cols = ((width / cell).ceil() as usize).max(1);
        let rows = ((height / cell).ceil() as usize).max(1);
        Grid { cell, cols, rows, head: vec![NONE; cols * rows], next: Vec::new() }
    }

    /// The column (row, with `rows`) of coordinate `v`, clamped to the grid
    /// (`as` saturates; NaN is 0). Through i64: x86's conversion is signed,
    /// and one to usize takes twice the instructions.
    #[inline(always)]
    fn slot(&self, v: f64, n: usize) -> usize {
        ((v / self.cell) as i64).clamp(0, n as i64 - 1) as usize
    }

    fn index(&self, x: f64, y: f64) -> usize {
        self.slot(y, self.rows) * self.cols + self.slot(x, self.cols)
    }

    /// Empty every cell.
    pub fn clear(&mut self) {
        self.head.fill(NONE);
    }

    /// Put `id` in the cell of (x, y) (an id is in at most one cell).
    pub fn insert(&mut self, id: u32, x: f64, y: f64) {
        let i = self.index(x, y);
        let slot = id as usize;
        if self.next.len() <= slot {
            self.next.resize(slot + 1, NONE);
        }
        self.next[slot] = self.head[i];
        self.head[i] = id;
    }

    /// Whether two points are in one cell.
    pub fn same_cell(&self, (ax, ay): (f64, f64), (bx, by): (f64, f64)) -> bool {
        self.index(ax, ay) == self.index(bx, by)
    }

    /// Take `id` out of the cell of (x, y).
    pub fn remove(&mut self, id: u32, x: f64, y: f64) {
        let i = self.index(x, y);
        let after = self.next.get(id as usize).copied().unwrap_or(NONE);
        if self.head[i] == id {
            self.head[i] = after;
            return;
        }
        let mut j = self.head[i];
        while let Some(&n) = self.next.get(j as usize) {
            if n == id {
                self.next[j as usize] = after;
                return;
            }
            j = n;
        }
    }

    /// Calls `f` for every id in the cells that the disc (x, y, r) touches;
    /// the caller checks the exact distance.
    pub fn for_each_near(&self, x: f64, y: f64, r: f64, mut f: impl FnMut(u32)) {
        let (c0, c1) = (self.slot(x - r, self.cols), self.slot(x + r, self.cols));
        let (r0, r1) = (self.slot(y - r, self.rows), self.slot(y + r, self.rows));
        for row in r0..=r1 {
            for &h in &self.head[row * self.cols + c0..=row * self.cols + c1] {
                let mut j = h;
                while j != NONE {
                    f(j);
                    j = self.next.get(j as usize).copied().unwrap_or(NONE);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A move as the physics makes it: another cell's list only when the
    /// move leaves its cell.
    fn move_to(g: &mut Grid, id: u32, old: (f64, f64), new: (f64, f64)) {
        if !g.same_cell(old, new) {
            g.remove(id, old.0, old.1);
            g.insert(id, new.0, new.1);
        }
    }

    proptest! {
        /// Whatever the inserts and removes, a look-up finds exactly the ids
        /// whose cells the disc's bounding box covers (each once).
        #[test]
        fn look_ups_find_exactly_what_is_in_the_cells(
            ops in proptest::collection::vec((0u32..40, 0.0..1000.0f64, 0.0..1000.0f64, any::<bool>()), 0..200),
            (qx, qy, qr) in (0.0..1000.0f64, 0.0..1000.0f64, 0.0..300.0f64),
        ) {
            let mut g = Grid::new(1000.0, 1000.0, 70.0);
            let mut at: std::collections::BTreeMap<u32, (f64, f64)> = Default::default();
            for (id, x, y, add) in ops {
                // Present and kept: moved (within its cell or to another); else taken out and maybe put back.
                match (at.remove(&id), add) {
                    (Some(old), true) => move_to(&mut g, id, old, (x, y)),
                    (Some((ox, oy)), false) => g.remove(id, ox, oy),
                    (None, true) => g.insert(id, x, y),
                    (None, false) => {}
                }
                if add {
                    at.insert(id, (x, y));
                }
            }
            let mut found = Vec::new();
            g.for_each_near(qx, qy, qr, |id| found.push(id));
            found.sort_unstable();
            let cell = |v: f64| ((v / 70.0).max(0.0) as usize).min(14);
            let (c0, c1, r0, r1) = (cell(qx - qr), cell(qx + qr), cell(qy - qr), cell(qy + qr));
            let want: Vec<u32> = at
                .iter()
                .filter(|(_, (x, y))| (c0..=c1).contains(&cell(*x)) && (r0..=r1).contains(&cell(*y)))
                .map(|(id, _)| *id)
                .collect();
            prop_assert_eq!(found, want);
        }
    }

    #[test]
    fn a_move_within_a_cell_or_across_keeps_the_id_where_it_is() {
        let mut g = Grid::new(100.0, 100.0, 10.0);
        let found = |g: &Grid, x: f64, y: f64| {
            let mut v = vec![];
            g.for_each_near(x, y, 0.5, |id| v.push(id));
            v
        };
        g.insert(1, 5.0, 5.0);
        g.insert(2, 5.5, 5.5);
        move_to(&mut g, 1, (5.0, 5.0), (6.0, 6.0));
        assert_eq!(found(&g, 6.0, 6.0).len(), 2, "same cell: both still there");
        move_to(&mut g, 1, (6.0, 6.0), (15.0, 5.0));
        assert_eq!(found(&g, 15.0, 5.0), [1]);
        assert_eq!(found(&g, 5.0, 5.0), [2], "left its old cell");
    }

    #[test]
    fn clear_empties_every_cell_and_ids_may_come_back() {
        let mut g = Grid::new(100.0, 100.0, 10.0);
        g.insert(3, 5.0, 5.0);
        g.insert(7, 5.0, 5.0);
        g.clear();
        let mut n = 0;
        g.for_each_near(50.0, 50.0, 100.0, |_| n += 1);
        assert_eq!(n, 0);
        g.insert(7, 95.0, 95.0);
        let mut found = vec![];
        g.for_each_near(95.0, 95.0, 1.0, |id| found.push(id));
        assert_eq!(found, [7]);
    }
}
