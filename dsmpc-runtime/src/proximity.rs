//! Which boxes are near one another, without looking at all pairs: a
//! uniform grid over axis-aligned boxes of 1 to 3 coordinates (the
//! encounters between agents, `controllers/encounters.rs`; the agents'
//! smallest distance in the metrics; the start check of the builder).

use std::collections::HashMap;

/// A box spans at most this many cells along an axis; a larger one is
/// compared with every query instead of being put in its cells.
const MAX_CELLS_PER_AXIS: i64 = 8;

/// The axis-aligned box around positions of `dim` coordinates (at most 3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    lo: [f64; 3],
    hi: [f64; 3],
    dim: usize,
}

impl Bounds {
    /// The box around the positions `p` (flattened, `dim` per stage);
    /// `None` for none.
    pub fn of(p: &[f64], dim: usize) -> Option<Bounds> {
        if p.is_empty() || dim == 0 || dim > 3 {
            return None;
        }
        let mut b = Bounds {
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
            dim,
        };
        for q in p.chunks(dim) {
            for (k, v) in q.iter().enumerate() {
                b.lo[k] = b.lo[k].min(*v);
                b.hi[k] = b.hi[k].max(*v);
            }
        }
        (0..dim)
            .all(|k| b.lo[k].is_finite() && b.hi[k].is_finite())
            .then_some(b)
    }

    /// The smallest box around both.
    pub fn union(self, other: Option<Bounds>) -> Bounds {
        let Some(o) = other.filter(|o| o.dim == self.dim) else {
            return self;
        };
        let mut b = self;
        for k in 0..self.dim {
            b.lo[k] = b.lo[k].min(o.lo[k]);
            b.hi[k] = b.hi[k].max(o.hi[k]);
        }
        b
    }

    /// The box grown by `by` on every side.
    pub fn grown(self, by: f64) -> Bounds {
        let mut b = self;
        for k in 0..self.dim {
            b.lo[k] -= by;
            b.hi[k] += by;
        }
        b
    }

    /// Whether the two boxes share a point.
    pub fn overlaps(&self, o: &Bounds) -> bool {
        self.dim == o.dim && (0..self.dim).all(|k| self.lo[k] <= o.hi[k] && o.lo[k] <= self.hi[k])
    }

    fn extent(&self) -> f64 {
        (0..self.dim).map(|k| self.hi[k] - self.lo[k]).fold(0.0, f64::max)
    }
}

/// A uniform grid over boxes (one per agent, or none): the boxes that
/// overlap a query are found in the cells it covers, in time linear in
/// their number where the agents are spread.
pub struct Grid {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<usize>>,
    large: Vec<usize>,
    boxes: Vec<Option<Bounds>>,
}

impl Grid {
    /// The grid over `boxes`, its cell the median box's extent (at least
    /// `smallest`, the distance the agents keep).
    pub fn new(boxes: Vec<Option<Bounds>>, smallest: f64) -> Grid {
        let mut extents: Vec<f64> = boxes.iter().flatten().map(Bounds::extent).collect();
        extents.sort_by(f64::total_cmp);
        let median = extents.get(extents.len() / 2).copied().unwrap_or(0.0);
        let mut grid = Grid {
            cell: median.max(smallest).max(f64::MIN_POSITIVE),
            cells: HashMap::new(),
            large: Vec::new(),
            boxes,
        };
        for j in 0..grid.boxes.len() {
            let Some(b) = grid.boxes[j] else { continue };
            match grid.cells_of(&b) {
                Some(cells) => cells.for_each(|c| grid.cells.entry(c).or_default().push(j)),
                None => grid.large.push(j),
            }
        }
        grid
    }

    /// The cells a box covers, or `None` if there are too many.
    fn cells_of(&self, b: &Bounds) -> Option<impl Iterator<Item = [i64; 3]>> {
        let (mut lo, mut hi) = ([0i64; 3], [0i64; 3]);
        for k in 0..b.dim {
            let (l, h) = ((b.lo[k] / self.cell).floor(), (b.hi[k] / self.cell).floor());
            // Also an infinite or NaN side (a box grown by an unbounded reach).
            if !(h - l < MAX_CELLS_PER_AXIS as f64) {
                return None;
            }
            (lo[k], hi[k]) = (l as i64, h as i64);
        }
        let cells = (lo[0]..=hi[0])
            .flat_map(move |x| (lo[1]..=hi[1]).map(move |y| (x, y)))
            .flat_map(move |(x, y)| (lo[2]..=hi[2]).map(move |z| [x, y, z]));
        Some(cells)
    }

    /// The boxes that overlap `query`, by index, in increasing order.
    pub fn near(&self, query: &Bounds, out: &mut Vec<usize>) {
        out.clear();
        match self.cells_of(query) {
            Some(cells) => {
                for c in cells {
                    out.extend(self.cells.get(&c).into_iter().flatten());
                }
                out.extend(&self.large);
            }
            None => out.extend((0..self.boxes.len()).filter(|&j| self.boxes[j].is_some())),
        }
        out.sort_unstable();
        out.dedup();
        out.retain(|&j| self.boxes[j].is_some_and(|b| b.overlaps(query)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_finds_exactly_the_overlapping_boxes() {
        // Boxes of 1 x 1 on a line, one long one across all, one missing.
        let mut boxes: Vec<Option<Bounds>> = (0..50)
            .map(|k| Bounds::of(&[2.0 * k as f64, 0.0, 2.0 * k as f64 + 1.0, 1.0], 2))
            .collect();
        boxes.push(Bounds::of(&[0.0, 0.5, 100.0, 0.5], 2));
        boxes.push(None);
        let grid = Grid::new(boxes.clone(), 0.1);
        let query = Bounds::of(&[10.5, 0.2, 13.5, 0.6], 2).unwrap();
        let mut out = Vec::new();
        grid.near(&query, &mut out);
        let all: Vec<usize> = (0..boxes.len())
            .filter(|&j| boxes[j].is_some_and(|b| b.overlaps(&query)))
            .collect();
        assert_eq!(out, all);
        assert_eq!(out, vec![5, 6, 50]);
        // A query without bounds looks at every box.
        grid.near(&query.grown(f64::INFINITY), &mut out);
        assert_eq!(out.len(), 51);
    }
}
