//! A uniform cell grid over points, stored as compressed rows (cell → point indices in
//! ascending order), so that range queries visit points in a fixed order and every sum built
//! from them is reproducible bit for bit whatever the thread count.

pub(crate) struct CellGrid {
    origin: [f64; 3],
    inv_cell: f64,
    dims: [usize; 3],
    starts: Vec<usize>,
    items: Vec<u32>,
}

impl CellGrid {
    /// A grid of cubic cells of side `cell` over `points` (indices `0..points.len()`).
    pub(crate) fn new(points: &[[f64; 3]], cell: f64) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if points.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        // Cap the cell count so a tiny cell on a huge domain cannot exhaust memory.
        let mut cell = cell.max(f64::MIN_POSITIVE);
        loop {
            let n: f64 = (0..3)
                .map(|k| ((hi[k] - lo[k]) / cell).floor() + 1.0)
                .product();
            if n <= 4.0 * points.len() as f64 + 64.0 {
                break;
            }
            cell *= 1.5;
        }
        let inv_cell = 1.0 / cell;
        let mut dims = [1usize; 3];
        for k in 0..3 {
            dims[k] = ((hi[k] - lo[k]) * inv_cell).floor() as usize + 1;
        }
        let ncell = dims[0] * dims[1] * dims[2];
        let mut grid = CellGrid {
            origin: lo,
            inv_cell,
            dims,
            starts: vec![0; ncell + 1],
            items: vec![0; points.len()],
        };
        let cells: Vec<usize> = points.iter().map(|p| grid.cell_of(p)).collect();
        for &c in &cells {
            grid.starts[c + 1] += 1;
        }
        for i in 0..ncell {
            grid.starts[i + 1] += grid.starts[i];
        }
        let mut fill = grid.starts.clone();
        for (i, &c) in cells.iter().enumerate() {
            grid.items[fill[c]] = i as u32;
            fill[c] += 1;
        }
        grid
    }

    fn coord(&self, x: f64, k: usize) -> usize {
        let t = ((x - self.origin[k]) * self.inv_cell).floor();
        if t <= 0.0 {
            0
        } else {
            (t as usize).min(self.dims[k] - 1)
        }
    }

    fn cell_of(&self, p: &[f64; 3]) -> usize {
        let i = self.coord(p[0], 0);
        let j = self.coord(p[1], 1);
        let k = self.coord(p[2], 2);
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// Calls `f(index)` for every point that may lie in `[lo, hi]` (a superset: whole cells),
    /// in a fixed order.
    pub(crate) fn visit(&self, lo: [f64; 3], hi: [f64; 3], mut f: impl FnMut(usize)) {
        if self.items.is_empty() {
            return;
        }
        let a: [usize; 3] = std::array::from_fn(|k| self.coord(lo[k], k));
        let b: [usize; 3] = std::array::from_fn(|k| self.coord(hi[k], k));
        for k in a[2]..=b[2] {
            for j in a[1]..=b[1] {
                let row = (k * self.dims[1] + j) * self.dims[0];
                let s = self.starts[row + a[0]];
                let e = self.starts[row + b[0] + 1];
                for &it in &self.items[s..e] {
                    f(it as usize);
                }
            }
        }
    }
}
