//! Range queries over points on the shared cell grid (`sandpack_pack::grid`): cell → point
//! indices in ascending order, so that queries visit points in a fixed order and every sum
//! built from them is reproducible bit for bit whatever the thread count.

use sandpack_pack::grid::{self, Cells};

pub(crate) struct RangeGrid(grid::CellGrid);

impl RangeGrid {
    /// A grid of cubic cells of side at least `cell` over `points` (indices
    /// `0..points.len()`); the side grows so that there are at most 4 cells a point.
    pub(crate) fn new(points: &[[f64; 3]], cell: f64) -> Self {
        let cells = Cells::around(points, cell, 4 * points.len() + 64);
        RangeGrid(grid::CellGrid::new(cells, points))
    }

    /// Calls `f(index)` for every point that may lie in `[lo, hi]` (a superset: whole cells),
    /// in a fixed order.
    pub(crate) fn visit(&self, lo: [f64; 3], hi: [f64; 3], mut f: impl FnMut(usize)) {
        self.0.for_each_in_box(lo, hi, |run| {
            for &i in run {
                f(i as usize);
            }
        });
    }
}
