//! The Verlet neighbour search on the shared cell grid (`sandpack_pack::grid`). The cell
//! edge is the largest diameter plus the search range, so every pair closer than
//! r_i + r_j + range lies in adjacent cells, whatever the size ratio of a polydisperse pack.

use glam::DVec3;
use rayon::prelude::*;
use sandpack_pack::grid::{CellGrid, Cells};

pub(crate) struct Grid(CellGrid);

impl Grid {
    pub fn build(pos: &[DVec3], rad: &[f64], range: f64) -> Grid {
        let rmax = rad.iter().copied().fold(0.0, f64::max);
        let edge = (2.0 * rmax + range).max(1e-300);
        // Keep the cell count proportional to N even for a sparse cloud with outliers.
        let max_cells = (8 * pos.len()).max(64);
        Grid(CellGrid::new(Cells::around(pos, edge, max_cells), pos))
    }

    /// Storage order along the grid: slot k gets particle `order()[k]`.
    pub fn order(&self) -> &[u32] {
        self.0.order()
    }

    /// Every pair (i, j) with ids[i] < ids[j] and centre distance < r_i + r_j + range, in a
    /// deterministic order.
    pub fn pairs(&self, pos: &[DVec3], rad: &[f64], ids: &[u64], range: f64) -> Vec<(u32, u32)> {
        (0..pos.len())
            .into_par_iter()
            .with_min_len(256)
            .flat_map_iter(|i| {
                let mut out = Vec::new();
                let pi = pos[i];
                let ri = rad[i];
                let idi = ids[i];
                self.0.for_each_near(pi.into(), |run| {
                    for &j in run {
                        let j = j as usize;
                        if ids[j] <= idi {
                            continue;
                        }
                        let lim = ri + rad[j] + range;
                        if (pos[j] - pi).length_squared() < lim * lim {
                            out.push((i as u32, j as u32));
                        }
                    }
                });
                out
            })
            .collect()
    }
}
