//! Porosity of a box, of the specimen, and porosity maps over a slice (thesis §2.4.1,
//! Fig. 2.12 and 3.25; appendix B; docs/physics.md §11).
//!
//! `n = 1 − (Σ_p V(sphere_p ∩ box) − Σ_lens V_lens) / V_box`, with the exact sphere ∩ box
//! volume of [`crate::volume`] and the pairwise lens volumes subtracted so that overlapping
//! DEM spheres are not counted twice. Each lens is assigned whole to the box holding its
//! centroid; [`BoxPorosity::lens_error_bound`] is the total volume of the lenses that a box
//! face may cut, i.e. a bound on what that assignment can get wrong (docs/physics.md §11.1 item 5).
//! Triple overlaps are not corrected (negligible at DEM overlaps of 10⁻³ of a diameter).
//!
//! A map sweeps a measurement cube (the thesis used a side of 5 r_max) over a plane normal to
//! x, y or z; the cube centres form a regular grid, centred in the specimen, that keeps every
//! cube inside the specimen boundary. Spheres and lenses are binned in cell grids so a cube
//! only looks at its neighbourhood; cubes are evaluated in parallel with a fixed summation
//! order inside each cube, so the map is bit-identical on any number of threads.

use rayon::prelude::*;
use sandpack_pack::{Boundary, Pack};
use serde::Serialize;

use crate::grid::RangeGrid;
use crate::volume::{Lens, lens, sphere_box_volume};
use crate::{AnalysisError, Axis, Result, check_boundary, check_positive, window_centres};

/// Porosity of one box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoxPorosity {
    pub porosity: f64,
    /// Solid volume in the box after the lens correction, m³.
    pub solid_volume: f64,
    pub box_volume: f64,
    /// Lens volume subtracted (lenses whose centroid is in the box), m³.
    pub lens_volume: f64,
    /// Total volume of lenses that straddle a face of the box: the largest error the
    /// centroid assignment can make in the solid volume, m³.
    pub lens_error_bound: f64,
    /// Number of spheres that meet the box.
    pub spheres: usize,
}

/// Sphere and lens neighbourhoods of a pack, built once and reused for many boxes.
pub struct PorosityIndex<'a> {
    pack: &'a Pack,
    r_max: f64,
    spheres: RangeGrid,
    lenses: Vec<Lens>,
    lens_grid: RangeGrid,
    lens_r_max: f64,
}

impl<'a> PorosityIndex<'a> {
    /// Bins the spheres and finds every overlapping pair (lens). The pack is validated.
    pub fn new(pack: &'a Pack) -> Result<Self> {
        pack.validate()?;
        if pack.is_empty() {
            return Err(AnalysisError::Empty {
                what: "pack",
                needed: 1,
            });
        }
        let r_max = pack.r_max();
        let spheres = RangeGrid::new(&pack.centres, 2.0 * r_max);
        let per_sphere: Vec<Vec<Lens>> = (0..pack.len())
            .into_par_iter()
            .map(|i| {
                let c = pack.centres[i];
                let r = pack.radii[i];
                let reach = r + r_max;
                let mut out = Vec::new();
                spheres.visit(
                    [c[0] - reach, c[1] - reach, c[2] - reach],
                    [c[0] + reach, c[1] + reach, c[2] + reach],
                    |j| {
                        if j > i
                            && let Some(l) = lens(c, r, pack.centres[j], pack.radii[j])
                        {
                            out.push(l);
                        }
                    },
                );
                out
            })
            .collect();
        let lenses: Vec<Lens> = per_sphere.into_iter().flatten().collect();
        let lens_r_max = lenses.iter().map(|l| l.bound_radius).fold(0.0, f64::max);
        let centroids: Vec<[f64; 3]> = lenses.iter().map(|l| l.centroid).collect();
        let lens_grid = RangeGrid::new(&centroids, 2.0 * r_max);
        Ok(PorosityIndex {
            pack,
            r_max,
            spheres,
            lenses,
            lens_grid,
            lens_r_max,
        })
    }

    /// Number of overlapping pairs found.
    pub fn lens_count(&self) -> usize {
        self.lenses.len()
    }

    /// Total lens volume of the pack, m³.
    pub fn total_lens_volume(&self) -> f64 {
        self.lenses.iter().map(|l| l.volume).sum()
    }

    /// Porosity of the box `[lo, hi]`.
    pub fn box_porosity(&self, lo: [f64; 3], hi: [f64; 3]) -> Result<BoxPorosity> {
        for k in 0..3 {
            crate::check_finite("box.lo", lo[k])?;
            crate::check_finite("box.hi", hi[k])?;
            if hi[k] <= lo[k] {
                return Err(AnalysisError::OutOfRange {
                    field: "box.hi",
                    value: hi[k],
                    min: lo[k],
                    max: f64::INFINITY,
                });
            }
        }
        Ok(self.box_porosity_unchecked(lo, hi))
    }

    fn box_porosity_unchecked(&self, lo: [f64; 3], hi: [f64; 3]) -> BoxPorosity {
        let m = self.r_max;
        let mut solid = 0.0;
        let mut count = 0usize;
        self.spheres.visit(
            [lo[0] - m, lo[1] - m, lo[2] - m],
            [hi[0] + m, hi[1] + m, hi[2] + m],
            |i| {
                let v = sphere_box_volume(self.pack.centres[i], self.pack.radii[i], lo, hi);
                if v > 0.0 {
                    solid += v;
                    count += 1;
                }
            },
        );
        let mut lens_in = 0.0;
        let mut bound = 0.0;
        let e = self.lens_r_max;
        self.lens_grid.visit(
            [lo[0] - e, lo[1] - e, lo[2] - e],
            [hi[0] + e, hi[1] + e, hi[2] + e],
            |i| {
                let l = &self.lenses[i];
                let inside = (0..3).all(|k| l.centroid[k] >= lo[k] && l.centroid[k] < hi[k]);
                if inside {
                    lens_in += l.volume;
                }
                let b = l.bound_centre;
                let rr = l.bound_radius;
                let fully_in = (0..3).all(|k| b[k] - rr >= lo[k] && b[k] + rr <= hi[k]);
                let fully_out = (0..3).any(|k| b[k] + rr <= lo[k] || b[k] - rr >= hi[k]);
                if !fully_in && !fully_out {
                    bound += l.volume;
                }
            },
        );
        let box_volume = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
        let solid_volume = solid - lens_in;
        BoxPorosity {
            porosity: 1.0 - solid_volume / box_volume,
            solid_volume,
            box_volume,
            lens_volume: lens_in,
            lens_error_bound: bound,
            spheres: count,
        }
    }

    /// A porosity map over a slice (see [`SliceSpec`]) inside `boundary`.
    pub fn map(&self, boundary: &Boundary, spec: &SliceSpec) -> Result<PorosityMap> {
        check_boundary(boundary)?;
        check_positive("cube_side", spec.cube_side)?;
        check_positive("spacing", spec.spacing)?;
        crate::check_finite("position", spec.position)?;
        let min_side = 2.0 * self.r_max;
        let n = spec.normal.index();
        let (ua, va) = spec.normal.in_plane();
        let (iu, iv) = (ua.index(), va.index());
        let max_side = (boundary.hi[iu] - boundary.lo[iu])
            .min(boundary.hi[iv] - boundary.lo[iv])
            .min(boundary.hi[n] - boundary.lo[n]);
        if spec.cube_side < min_side || spec.cube_side > max_side {
            return Err(AnalysisError::OutOfRange {
                field: "cube_side",
                value: spec.cube_side,
                min: min_side,
                max: max_side,
            });
        }
        let half = 0.5 * spec.cube_side;
        let (pmin, pmax) = (boundary.lo[n] + half, boundary.hi[n] - half);
        if spec.position < pmin || spec.position > pmax {
            return Err(AnalysisError::OutOfRange {
                field: "position",
                value: spec.position,
                min: pmin,
                max: pmax,
            });
        }
        let us = window_centres(
            boundary.lo[iu],
            boundary.hi[iu],
            spec.cube_side,
            spec.spacing,
        )
        .unwrap_or_default();
        let vs = window_centres(
            boundary.lo[iv],
            boundary.hi[iv],
            spec.cube_side,
            spec.spacing,
        )
        .unwrap_or_default();
        let porosity: Vec<f64> = (0..us.len() * vs.len())
            .into_par_iter()
            .map(|idx| {
                let (u, v) = (us[idx % us.len()], vs[idx / us.len()]);
                let mut c = [0.0; 3];
                c[n] = spec.position;
                c[iu] = u;
                c[iv] = v;
                let lo = [c[0] - half, c[1] - half, c[2] - half];
                let hi = [c[0] + half, c[1] + half, c[2] + half];
                self.box_porosity_unchecked(lo, hi).porosity
            })
            .collect();
        Ok(PorosityMap {
            normal: spec.normal,
            position: spec.position,
            cube_side: spec.cube_side,
            spacing: spec.spacing,
            u_axis: ua,
            v_axis: va,
            u: us,
            v: vs,
            porosity,
        })
    }
}

/// A plane of measurement windows: normal axis, its position, the window size and the grid
/// spacing of the window centres (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct SliceSpec {
    pub normal: Axis,
    pub position: f64,
    /// Side of the measurement cube (the thesis used 5 r_max), m.
    pub cube_side: f64,
    pub spacing: f64,
}

/// A porosity map: `porosity[iv * u.len() + iu]` is the porosity of the cube centred at
/// `(u[iu], v[iv])` in the (u_axis, v_axis) plane at `position` along `normal`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PorosityMap {
    pub normal: Axis,
    pub position: f64,
    pub cube_side: f64,
    pub spacing: f64,
    pub u_axis: Axis,
    pub v_axis: Axis,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub porosity: Vec<f64>,
}

impl PorosityMap {
    /// The map as `(u, v, porosity)` rows, u fastest (one CSV line each).
    pub fn rows(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        self.porosity
            .iter()
            .enumerate()
            .map(|(i, &p)| (self.u[i % self.u.len()], self.v[i / self.u.len()], p))
    }
}

/// Porosity of the box `[lo, hi]` (builds a throw-away index; use [`PorosityIndex`] for
/// many boxes).
pub fn box_porosity(pack: &Pack, lo: [f64; 3], hi: [f64; 3]) -> Result<BoxPorosity> {
    PorosityIndex::new(pack)?.box_porosity(lo, hi)
}

/// Porosity of the whole specimen inside its boundary box. For a cylindrical specimen the
/// boundary is the box around the cylinder, so this is the porosity of that box.
pub fn specimen_porosity(pack: &Pack, boundary: &Boundary) -> Result<BoxPorosity> {
    check_boundary(boundary)?;
    box_porosity(pack, boundary.lo, boundary.hi)
}

/// A porosity map over a slice of `pack` inside `boundary`.
pub fn porosity_map(pack: &Pack, boundary: &Boundary, spec: &SliceSpec) -> Result<PorosityMap> {
    PorosityIndex::new(pack)?.map(boundary, spec)
}
