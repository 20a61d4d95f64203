//! The radio model: a message sent in tick k is heard in tick k+1 by every
//! live robot within `range` of the sender's position at tick k, except where
//! the seeded loss draw drops it. Loss is drawn once per (sender, hearer) and
//! tick, in (sender, hearer) id order, so a run is a function of its seed.

use ikt_net::parallel::Pool;
use ikt_wire::msg::Expect;
use ikt_wire::RobotId;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What the radio model needs of one robot in a tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Station {
    /// Where it is at the send tick.
    pub pos: (f64, f64),
    /// Alive: the dead neither send nor hear.
    pub alive: bool,
    /// Its radio messages of the tick.
    pub sent: u16,
}

/// Who hears what: range, seeded loss, the living.
pub struct RadioModel {
    /// Radio range.
    pub range: f64,
    /// Probability a message is lost to a receiver.
    pub loss: f64,
    rng: ChaCha8Rng,
    scratch: Vec<u32>,
}

impl RadioModel {
    /// A radio model drawing loss from `rng`.
    pub fn new(range: f64, loss: f64, rng: ChaCha8Rng) -> RadioModel {
        RadioModel { range, loss, rng, scratch: Vec::new() }
    }

    /// Where its loss draws are (a checkpoint keeps it).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Draw on from where a checkpoint was.
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Per receiver, the senders (ascending) and message counts it hears.
    /// `robots[i]` is robot i at the send tick.
    /// Every robot is looked at for every sender: the definition, for tests;
    /// the world finds the robots near a sender in its grid (`hear_near`).
    pub fn hear(&mut self, robots: &[Station], out: &mut [Vec<Expect>]) {
        let n = robots.len() as u32;
        self.hear_near(robots, out, &Pool::one(), |_, _, _, f| (0..n).for_each(&mut *f));
    }

    /// `hear`, with the robots near a point found by `near` (x, y, radius,
    /// then every id in cells the disc touches, each once, any order): the
    /// world passes its physics grid, which holds every robot where
    /// `robots` says. `out` is emptied on `pool` (at 10 000 robots, emptying
    /// it on the driving thread was a tenth of the world's serial apply).
    pub fn hear_near(
        &mut self,
        robots: &[Station],
        out: &mut [Vec<Expect>],
        pool: &Pool,
        near: impl Fn(f64, f64, f64, &mut dyn FnMut(u32)),
    ) {
        pool.each_mut(out, Vec::clear);
        let r2 = self.range * self.range;
        // A tick's senders are few (some 150 messages a tick at 10 000
        // robots): found on the pool, they are all the serial loop visits.
        for s in pool.positions(robots, |_, st| st.sent > 0 && st.alive) {
            let st = &robots[s];
            let n = st.sent;
            let (sx, sy) = st.pos;
            self.scratch.clear();
            let scratch = &mut self.scratch;
            near(sx, sy, self.range, &mut |j| {
                let Some(r) = robots.get(j as usize) else { return };
                let (dx, dy) = (r.pos.0 - sx, r.pos.1 - sy);
                if j as usize != s && r.alive && dx * dx + dy * dy <= r2 {
                    scratch.push(j);
                }
            });
            self.scratch.sort_unstable();
            for &j in &self.scratch {
                let lost = if self.loss <= 0.0 {
                    false
                } else if self.loss >= 1.0 {
                    true
                } else {
                    self.rng.random::<f64>() < self.loss
                };
                if !lost {
                    out[j as usize].push(Expect { sender: RobotId(s as u16), count: n });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;

    fn model(range: f64, loss: f64) -> RadioModel {
        RadioModel::new(range, loss, ChaCha8Rng::seed_from_u64(7))
    }

    fn st(pos: &[(f64, f64)], alive: &[bool], sent: &[u16]) -> Vec<Station> {
        pos.iter().zip(alive).zip(sent).map(|((&pos, &alive), &sent)| Station { pos, alive, sent }).collect()
    }

    fn hears(out: &[Vec<Expect>], r: usize, s: u16) -> bool {
        out[r].iter().any(|e| e.sender == RobotId(s))
    }

    #[test]
    fn exact_at_the_range() {
        let pos = [(100.0, 100.0), (300.0, 100.0), (300.0001, 100.0)];
        let mut out = vec![vec![]; 3];
        model(200.0, 0.0).hear(&st(&pos, &[true; 3], &[1, 0, 0]), &mut out);
        assert!(hears(&out, 1, 0), "at exactly the range");
        assert!(!hears(&out, 2, 0), "just beyond");
        assert!(out[0].is_empty(), "a sender does not hear itself");
    }

    #[test]
    fn loss_zero_and_one_are_exact_and_dead_robots_neither_send_nor_hear() {
        let pos: Vec<(f64, f64)> = (0..20).map(|i| (1000.0 + i as f64 * 5.0, 1000.0)).collect();
        let sent: Vec<u16> = (0..20).map(|i| (i % 3 == 0) as u16).collect();
        let mut out = vec![vec![]; 20];
        model(500.0, 0.0).hear(&st(&pos, &[true; 20], &sent), &mut out);
        assert!(out.iter().enumerate().all(|(r, e)| e.len() == 7 - (r % 3 == 0) as usize));
        model(500.0, 1.0).hear(&st(&pos, &[true; 20], &sent), &mut out);
        assert!(out.iter().all(|e| e.is_empty()));
        let mut alive = [true; 20];
        alive[0] = false;
        alive[5] = false;
        model(500.0, 0.0).hear(&st(&pos, &alive, &sent), &mut out);
        assert!(out[5].is_empty() && !hears(&out, 1, 0));
    }

    /// Range is Euclidean (a diagonal neighbour at 212 is beyond 200), and
    /// a tick in which every robot sends is heard like any other.
    #[test]
    fn range_is_a_disc_and_everyone_may_send_at_once() {
        let pos = [(100.0, 100.0), (250.0, 250.0), (100.0, 290.0)];
        let mut out = vec![vec![]; 3];
        model(200.0, 0.0).hear(&st(&pos, &[true; 3], &[1, 1, 1]), &mut out);
        assert!(!hears(&out, 1, 0) && !hears(&out, 0, 1), "212 apart on the diagonal");
        assert!(hears(&out, 2, 0) && hears(&out, 0, 2), "190 apart");
        assert!(hears(&out, 1, 2) && hears(&out, 2, 1), "158 apart");
    }

    /// Loss strictly between 0 and 1 drops about that share of the pairs
    /// (one seeded draw per pair; 780 pairs here).
    #[test]
    fn a_loss_of_a_fifth_drops_about_a_fifth() {
        let pos: Vec<(f64, f64)> =
            (0..40).map(|i| (1000.0 + (i % 8) as f64 * 10.0, 1000.0 + (i / 8) as f64 * 10.0)).collect();
        let mut out = vec![vec![]; 40];
        model(500.0, 0.2).hear(&st(&pos, &[true; 40], &[1; 40]), &mut out);
        let heard: usize = out.iter().map(Vec::len).sum();
        let lost = 1.0 - heard as f64 / (40.0 * 39.0);
        assert!((0.15..0.25).contains(&lost), "lost {lost:.3} of the pairs");
    }

    proptest! {
        /// Whoever finds the neighbours (a grid of every robot, dead ones
        /// too, as the world's physics grid, or every robot offered), the
        /// same robots hear the same senders.
        #[test]
        fn any_neighbour_search_hears_the_same(
            pts in proptest::collection::vec((0.0..2667.0f64, 0.0..2667.0f64, any::<bool>(), 0u16..3), 2..60),
            range in 1.0..900.0f64,
        ) {
            let pos: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
            let alive: Vec<bool> = pts.iter().map(|p| p.2).collect();
            let sent: Vec<u16> = pts.iter().map(|p| p.3).collect();
            let (mut a, mut b) = (vec![vec![]; pts.len()], vec![vec![]; pts.len()]);
            model(range, 0.3).hear(&st(&pos, &alive, &sent), &mut a);
            let mut grid = crate::grid::Grid::new(2667.0, 2667.0, 94.0);
            pos.iter().enumerate().for_each(|(i, (x, y))| grid.insert(i as u32, *x, *y));
            model(range, 0.3).hear_near(&st(&pos, &alive, &sent), &mut b, &Pool::one(), |x, y, r, f| grid.for_each_near(x, y, r, f));
            prop_assert_eq!(a, b);
        }

        #[test]
        fn hearing_is_symmetric_for_equal_ranges(pts in proptest::collection::vec((0.0..2667.0f64, 0.0..2667.0f64), 2..40), range in 1.0..1500.0f64) {
            let n = pts.len();
            let mut out = vec![vec![]; n];
            model(range, 0.0).hear(&st(&pts, &vec![true; n], &vec![1; n]), &mut out);
            for i in 0..n {
                for j in 0..n {
                    prop_assert_eq!(hears(&out, i, j as u16), hears(&out, j, i as u16));
                }
            }
        }
    }
}
