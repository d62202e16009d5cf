//! Uniform cell grid for the Verlet neighbour search. The cell edge is the largest diameter
//! plus the search range, so every pair closer than r_i + r_j + range lies in adjacent cells,
//! whatever the size ratio of a polydisperse pack.

use glam::DVec3;
use rayon::prelude::*;

pub(crate) struct Grid {
    lo: DVec3,
    inv_h: f64,
    dims: [usize; 3],
    /// Particles sorted by cell (x fastest); start offsets per cell.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    pub fn build(pos: &[DVec3], rad: &[f64], range: f64) -> Grid {
        let n = pos.len();
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let mut rmax: f64 = 0.0;
        for (p, &r) in pos.iter().zip(rad) {
            lo = lo.min(*p);
            hi = hi.max(*p);
            rmax = rmax.max(r);
        }
        let mut h = (2.0 * rmax + range).max(1e-300);
        let ext = (hi - lo).max(DVec3::splat(0.0));
        // Keep the cell count proportional to N even for a sparse cloud with outliers.
        let max_cells = (8 * n).max(64) as f64;
        loop {
            let c = ((ext.x / h).floor() + 1.0)
                * ((ext.y / h).floor() + 1.0)
                * ((ext.z / h).floor() + 1.0);
            if c <= max_cells {
                break;
            }
            h *= 1.5;
        }
        let dims = [
            (ext.x / h).floor() as usize + 1,
            (ext.y / h).floor() as usize + 1,
            (ext.z / h).floor() as usize + 1,
        ];
        let inv_h = 1.0 / h;
        let nc = dims[0] * dims[1] * dims[2];
        let mut g = Grid {
            lo,
            inv_h,
            dims,
            start: vec![0; nc + 1],
            items: vec![0; n],
        };
        let cells: Vec<u32> = pos.iter().map(|p| g.cell_of(*p) as u32).collect();
        for &c in &cells {
            g.start[c as usize + 1] += 1;
        }
        for c in 0..nc {
            g.start[c + 1] += g.start[c];
        }
        let mut fill = g.start.clone();
        for (i, &c) in cells.iter().enumerate() {
            g.items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        g
    }

    #[inline]
    fn coords(&self, p: DVec3) -> [usize; 3] {
        let q = (p - self.lo) * self.inv_h;
        [
            (q.x.max(0.0) as usize).min(self.dims[0] - 1),
            (q.y.max(0.0) as usize).min(self.dims[1] - 1),
            (q.z.max(0.0) as usize).min(self.dims[2] - 1),
        ]
    }

    #[inline]
    fn cell_of(&self, p: DVec3) -> usize {
        let c = self.coords(p);
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Storage order along the grid: slot k gets particle `order()[k]`.
    pub fn order(&self) -> &[u32] {
        &self.items
    }

    /// Every pair (i, j) with ids[i] < ids[j] and centre distance < r_i + r_j + range, in a
    /// deterministic order.
    pub fn pairs(&self, pos: &[DVec3], rad: &[f64], ids: &[u64], range: f64) -> Vec<(u32, u32)> {
        let n = pos.len();
        let [nx, ny, nz] = self.dims;
        (0..n)
            .into_par_iter()
            .with_min_len(256)
            .flat_map_iter(|i| {
                let mut out = Vec::new();
                let pi = pos[i];
                let ri = rad[i];
                let idi = ids[i];
                let c = self.coords(pi);
                for z in c[2].saturating_sub(1)..=(c[2] + 1).min(nz - 1) {
                    for y in c[1].saturating_sub(1)..=(c[1] + 1).min(ny - 1) {
                        let row = nx * (y + ny * z);
                        let x0 = c[0].saturating_sub(1);
                        let x1 = (c[0] + 1).min(nx - 1);
                        let s = self.start[row + x0] as usize;
                        let e = self.start[row + x1 + 1] as usize;
                        for &j in &self.items[s..e] {
                            let j = j as usize;
                            if ids[j] <= idi {
                                continue;
                            }
                            let lim = ri + rad[j] + range;
                            if (pos[j] - pi).length_squared() < lim * lim {
                                out.push((i as u32, j as u32));
                            }
                        }
                    }
                }
                out
            })
            .collect()
    }
}
