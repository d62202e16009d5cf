//! The uniform cell grid of every neighbour search: the engine's Verlet list
//! (`sandpack-dem`), the placement and contact counts of specimen generation
//! (`sandpack-lab`) and the range queries of the analysis (`sandpack-analysis`).
//!
//! [`Cells`] is the lattice of cubic cells (which cell a point falls in); [`CellGrid`]
//! stores a fixed set of points by cell in compressed rows, and [`CellBuckets`] takes
//! points one at a time (a placement that queries while it inserts). Cells are numbered
//! with x fastest, points within a cell in ascending index (the CSR grid) or insertion order
//! (the buckets), and every query visits cells z, then y, then x ascending. So the order in
//! which a query hands out points is fixed by the points alone, whatever the thread count,
//! and every sum built from it is reproducible bit for bit.
//!
//! A point is put in cell `⌊(x − origin) / h⌋` per axis, computed as a product with `1/h`
//! and clamped into the lattice (a point outside, or a non-finite one, goes to the nearest
//! border cell). With an edge `h` at least the largest interaction distance, every pair
//! that interacts lies in the same or adjacent cells.

/// A lattice of cubic cells: origin, inverse edge and cells per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cells {
    origin: [f64; 3],
    inv_edge: f64,
    dims: [usize; 3],
}

impl Cells {
    /// Cells over the bounding box of `points`, origin at its smallest corner, of edge at
    /// least `edge`: the edge grows by half until there are at most `max_cells` cells, so
    /// a sparse cloud with outliers cannot exhaust memory. No points: one cell at the origin.
    pub fn around<P: Copy + Into<[f64; 3]>>(points: &[P], edge: f64, max_cells: usize) -> Cells {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &p in points {
            let p: [f64; 3] = p.into();
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if points.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let ext: [f64; 3] = std::array::from_fn(|k| (hi[k] - lo[k]).max(0.0));
        let mut h = edge.max(f64::MIN_POSITIVE);
        let max_cells = max_cells as f64;
        loop {
            let c = ((ext[0] / h).floor() + 1.0)
                * ((ext[1] / h).floor() + 1.0)
                * ((ext[2] / h).floor() + 1.0);
            if c <= max_cells {
                break;
            }
            h *= 1.5;
        }
        Cells {
            origin: lo,
            inv_edge: 1.0 / h,
            dims: std::array::from_fn(|k| (ext[k] / h).floor() as usize + 1),
        }
    }

    /// Cells of edge `edge` over the box `[lo, hi]`, ⌈extent / edge⌉ per axis (at least
    /// one). A box or an edge that is not finite and positive (an empty set of grains has
    /// an infinite box), or more than 2²⁷ cells, gives one cell, so the caller can report
    /// what is wrong instead of overflowing.
    pub fn over_box(lo: [f64; 3], hi: [f64; 3], edge: f64) -> Cells {
        let ext: [f64; 3] = std::array::from_fn(|k| hi[k] - lo[k]);
        let dims: [usize; 3] = std::array::from_fn(|k| ((ext[k] / edge).ceil() as usize).max(1));
        let count = dims[0]
            .checked_mul(dims[1])
            .and_then(|n| n.checked_mul(dims[2]));
        let sane = ext.iter().all(|e| e.is_finite()) && edge.is_finite() && edge > 0.0;
        let dims = match count {
            Some(n) if sane && n <= 1 << 27 => dims,
            _ => [1, 1, 1],
        };
        Cells {
            origin: lo,
            inv_edge: 1.0 / edge,
            dims,
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Always false: a lattice has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Cells per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The cell of a point, per axis.
    #[inline]
    pub fn coords(&self, p: [f64; 3]) -> [usize; 3] {
        // `max(0.0)` also sends NaN to the first cell; the cast truncates, which is the
        // floor of a non-negative value.
        std::array::from_fn(|k| {
            (((p[k] - self.origin[k]) * self.inv_edge).max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    /// The number of a cell, x fastest.
    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// The cells `a ..= b` as rows along x: `f(first, last)` for z, then y ascending.
    #[inline]
    fn rows(&self, a: [usize; 3], b: [usize; 3], mut f: impl FnMut(usize, usize)) {
        for z in a[2]..=b[2] {
            for y in a[1]..=b[1] {
                let row = self.dims[0] * (y + self.dims[1] * z);
                f(row + a[0], row + b[0]);
            }
        }
    }

    /// The 3 × 3 × 3 block of cells around cell `c`, cut at the lattice's border.
    #[inline]
    fn block(&self, c: [usize; 3]) -> ([usize; 3], [usize; 3]) {
        (
            std::array::from_fn(|k| c[k].saturating_sub(1)),
            std::array::from_fn(|k| (c[k] + 1).min(self.dims[k] - 1)),
        )
    }
}

/// A fixed set of points stored by cell in compressed rows (cell → point indices in
/// ascending order).
#[derive(Debug, Clone)]
pub struct CellGrid {
    cells: Cells,
    /// Offset of each cell's first point in `items`, and the total at the end.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl CellGrid {
    /// Sort `points` (indices `0..points.len()`) into `cells`.
    pub fn new<P: Copy + Into<[f64; 3]>>(cells: Cells, points: &[P]) -> CellGrid {
        let nc = cells.len();
        let mut start = vec![0u32; nc + 1];
        let of: Vec<u32> = points
            .iter()
            .map(|&p| cells.index(cells.coords(p.into())) as u32)
            .collect();
        for &c in &of {
            start[c as usize + 1] += 1;
        }
        for c in 0..nc {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; points.len()];
        for (i, &c) in of.iter().enumerate() {
            items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        CellGrid {
            cells,
            start,
            items,
        }
    }

    /// The lattice.
    pub fn cells(&self) -> &Cells {
        &self.cells
    }

    /// Every point index in grid order (cell by cell): a storage order with neighbours
    /// close in memory.
    pub fn order(&self) -> &[u32] {
        &self.items
    }

    /// `f(run)` for each row of the 27 cells around the cell of `p`: together, every point
    /// that may lie within one edge of `p`, in a fixed order.
    #[inline]
    pub fn for_each_near(&self, p: [f64; 3], mut f: impl FnMut(&[u32])) {
        let (a, b) = self.cells.block(self.cells.coords(p));
        self.cells.rows(a, b, |first, last| {
            f(&self.items[self.start[first] as usize..self.start[last + 1] as usize])
        });
    }

    /// `f(run)` for each row of cells that meets the box `[lo, hi]`: every point that may
    /// lie in it (a superset: whole cells), in a fixed order.
    #[inline]
    pub fn for_each_in_box(&self, lo: [f64; 3], hi: [f64; 3], mut f: impl FnMut(&[u32])) {
        if self.items.is_empty() {
            return;
        }
        let (a, b) = (self.cells.coords(lo), self.cells.coords(hi));
        self.cells.rows(a, b, |first, last| {
            f(&self.items[self.start[first] as usize..self.start[last + 1] as usize])
        });
    }
}

/// Points added one at a time, for a search that queries while it inserts.
#[derive(Debug, Clone)]
pub struct CellBuckets {
    cells: Cells,
    buckets: Vec<Vec<u32>>,
}

impl CellBuckets {
    pub fn new(cells: Cells) -> CellBuckets {
        CellBuckets {
            buckets: vec![Vec::new(); cells.len()],
            cells,
        }
    }

    /// Store index `i` at point `p`.
    pub fn insert(&mut self, p: [f64; 3], i: u32) {
        let c = self.cells.index(self.cells.coords(p));
        self.buckets[c].push(i);
    }

    /// `f(i)` for every stored index in the 27 cells around the cell of `p`, in a fixed
    /// order; stops at the first `false` and returns whether none was.
    pub fn all_near(&self, p: [f64; 3], mut f: impl FnMut(u32) -> bool) -> bool {
        let (a, b) = self.cells.block(self.cells.coords(p));
        let mut all = true;
        self.cells.rows(a, b, |first, last| {
            if all {
                all = self.buckets[first..=last].iter().flatten().all(|&i| f(i));
            }
        });
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pair within `reach` is found by the 27-cell search, each pair once from each side.
    #[test]
    fn near_search_finds_every_close_pair() {
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<[f64; 3]> = (0..500).map(|_| [next(), next(), 0.5 * next()]).collect();
        let reach = 0.08;
        let grid = CellGrid::new(Cells::around(&pts, reach, 8 * pts.len()), &pts);
        let mut buckets = CellBuckets::new(Cells::over_box([0.0; 3], [1.0, 1.0, 0.5], reach));
        for (i, &p) in pts.iter().enumerate() {
            buckets.insert(p, i as u32);
        }
        let d2 = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>();
        for (i, &p) in pts.iter().enumerate() {
            let mut found = Vec::new();
            grid.for_each_near(p, |run| found.extend(run.iter().map(|&j| j as usize)));
            let mut from_buckets = Vec::new();
            assert!(buckets.all_near(p, |j| {
                from_buckets.push(j as usize);
                true
            }));
            for (j, &q) in pts.iter().enumerate() {
                if d2(p, q) < reach * reach {
                    assert!(found.contains(&j), "grid misses {i}–{j}");
                    assert!(from_buckets.contains(&j), "buckets miss {i}–{j}");
                }
            }
        }
    }

    #[test]
    fn box_query_and_degenerate_lattices() {
        let pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]];
        let grid = CellGrid::new(Cells::around(&pts, 0.5, 64), &pts);
        let mut seen = Vec::new();
        grid.for_each_in_box([0.9, -0.1, -0.1], [1.1, 0.1, 0.1], |run| {
            seen.extend_from_slice(run)
        });
        assert_eq!(seen, vec![1]);
        // No points, an infinite box, a zero edge: one cell, no panic.
        let empty: [[f64; 3]; 0] = [];
        assert_eq!(Cells::around(&empty, 1.0, 64).len(), 1);
        let inf = Cells::over_box([f64::INFINITY; 3], [f64::NEG_INFINITY; 3], 1.0);
        assert_eq!(inf.len(), 1);
        assert_eq!(inf.coords([f64::NAN, 0.0, 1e300]), [0, 0, 0]);
        assert_eq!(Cells::over_box([0.0; 3], [1.0; 3], 0.0).len(), 1);
        // Too many cells for the points: the edge grows.
        let two = [[0.0; 3], [1e6, 1e6, 1e6]];
        assert!(Cells::around(&two, 1e-3, 64).len() <= 64);
    }
}
