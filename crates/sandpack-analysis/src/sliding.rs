//! Sliding-fraction maps (thesis §2.4.3, Fig. 2.14, 3.24, 3.31; docs/physics.md §13.1).
//!
//! In a measurement sphere of centre x₀ and radius R_m (the thesis used 3 r_max), the sliding
//! fraction is `S = N_slip / N_c` over the contacts whose contact point lies inside the
//! sphere. A contact is at the Coulomb limit either by the engine's flag
//! ([`SlidingCriterion::Flag`]) or, recomputed, when `F_n > 0` and
//! `|F_s| ≥ μ F_n (1 − 10⁻⁶)` ([`SlidingCriterion::Coulomb`]). Wall contacts are left out
//! unless asked for. Where fewer than `min_contacts` contacts fall in a sphere the fraction is
//! `None`: a ratio of two or three contacts is noise, not a map value.

use rayon::prelude::*;
use sandpack_pack::{Boundary, ContactRecord, Other};
use serde::{Deserialize, Serialize};

use crate::grid::RangeGrid;
use crate::{AnalysisError, Axis, Result, check_boundary, check_positive, window_centres};

/// How a contact is judged to be at the Coulomb limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum SlidingCriterion {
    /// The `sliding` flag the engine recorded.
    Flag,
    /// `|F_s| ≥ μ F_n (1 − 10⁻⁶)` with `F_n > 0`.
    Coulomb { friction: f64 },
}

impl SlidingCriterion {
    pub fn is_sliding(&self, c: &ContactRecord) -> bool {
        match *self {
            SlidingCriterion::Flag => c.sliding,
            SlidingCriterion::Coulomb { friction } => {
                let fs = c.shear_force;
                let fs = (fs[0] * fs[0] + fs[1] * fs[1] + fs[2] * fs[2]).sqrt();
                c.normal_force > 0.0 && fs >= friction * c.normal_force * (1.0 - 1e-6)
            }
        }
    }
}

/// What goes into a sliding map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlidingSpec {
    pub normal: Axis,
    pub position: f64,
    /// Measurement sphere radius (the thesis used 3 r_max), m.
    pub sphere_radius: f64,
    /// Spacing of the sphere centres, m.
    pub spacing: f64,
    /// Fewest contacts for a value (else `None`).
    pub min_contacts: usize,
    pub criterion: SlidingCriterion,
    pub include_walls: bool,
}

/// Sliding fraction in one measurement sphere.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SphereSliding {
    pub contacts: usize,
    pub sliding: usize,
    /// `sliding / contacts`, None below the minimum count.
    pub fraction: Option<f64>,
}

/// A sliding-fraction map: entry `iv * u.len() + iu` belongs to the sphere at `(u[iu], v[iv])`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlidingMap {
    pub normal: Axis,
    pub position: f64,
    pub sphere_radius: f64,
    pub spacing: f64,
    pub u_axis: Axis,
    pub v_axis: Axis,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub fraction: Vec<Option<f64>>,
    pub contacts: Vec<usize>,
}

impl SlidingMap {
    /// `(u, v, fraction, contacts)` rows, u fastest.
    pub fn rows(&self) -> impl Iterator<Item = (f64, f64, Option<f64>, usize)> + '_ {
        (0..self.fraction.len()).map(|i| {
            (
                self.u[i % self.u.len()],
                self.v[i / self.u.len()],
                self.fraction[i],
                self.contacts[i],
            )
        })
    }
}

fn counted(c: &ContactRecord, include_walls: bool) -> bool {
    include_walls || matches!(c.b, Other::Particle(_))
}

/// Sliding fraction over the contacts whose point lies in the sphere (`centre`, `radius`).
pub fn sliding_in_sphere(
    contacts: &[ContactRecord],
    centre: [f64; 3],
    radius: f64,
    criterion: SlidingCriterion,
    include_walls: bool,
    min_contacts: usize,
) -> Result<SphereSliding> {
    check_positive("sphere_radius", radius)?;
    check_criterion(&criterion)?;
    let r2 = radius * radius;
    let (mut n, mut s) = (0, 0);
    for c in contacts {
        if counted(c, include_walls) && dist2(c.point, centre) <= r2 {
            n += 1;
            s += criterion.is_sliding(c) as usize;
        }
    }
    Ok(result(n, s, min_contacts))
}

fn check_criterion(c: &SlidingCriterion) -> Result<()> {
    if let SlidingCriterion::Coulomb { friction } = *c {
        check_positive("friction", friction)?;
    }
    Ok(())
}

fn result(n: usize, s: usize, min_contacts: usize) -> SphereSliding {
    SphereSliding {
        contacts: n,
        sliding: s,
        fraction: (n >= min_contacts.max(1)).then(|| s as f64 / n as f64),
    }
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum()
}

/// A sliding-fraction map over a slice inside `boundary`: sphere centres on a regular grid
/// that keeps every sphere inside the boundary box.
pub fn sliding_map(
    contacts: &[ContactRecord],
    boundary: &Boundary,
    spec: &SlidingSpec,
) -> Result<SlidingMap> {
    check_boundary(boundary)?;
    check_positive("sphere_radius", spec.sphere_radius)?;
    check_positive("spacing", spec.spacing)?;
    crate::check_finite("position", spec.position)?;
    check_criterion(&spec.criterion)?;
    let n = spec.normal.index();
    let (ua, va) = spec.normal.in_plane();
    let (iu, iv) = (ua.index(), va.index());
    let r = spec.sphere_radius;
    let max_r = 0.5
        * (0..3)
            .map(|k| boundary.hi[k] - boundary.lo[k])
            .fold(f64::INFINITY, f64::min);
    if r > max_r {
        return Err(AnalysisError::OutOfRange {
            field: "sphere_radius",
            value: r,
            min: 0.0,
            max: max_r,
        });
    }
    let (pmin, pmax) = (boundary.lo[n] + r, boundary.hi[n] - r);
    if spec.position < pmin || spec.position > pmax {
        return Err(AnalysisError::OutOfRange {
            field: "position",
            value: spec.position,
            min: pmin,
            max: pmax,
        });
    }
    let sel: Vec<&ContactRecord> = contacts
        .iter()
        .filter(|c| counted(c, spec.include_walls) && c.point.iter().all(|v| v.is_finite()))
        .collect();
    let points: Vec<[f64; 3]> = sel.iter().map(|c| c.point).collect();
    let grid = RangeGrid::new(&points, r);
    let us =
        window_centres(boundary.lo[iu], boundary.hi[iu], 2.0 * r, spec.spacing).unwrap_or_default();
    let vs =
        window_centres(boundary.lo[iv], boundary.hi[iv], 2.0 * r, spec.spacing).unwrap_or_default();
    let r2 = r * r;
    let cells: Vec<SphereSliding> = (0..us.len() * vs.len())
        .into_par_iter()
        .map(|idx| {
            let mut c = [0.0; 3];
            c[n] = spec.position;
            c[iu] = us[idx % us.len()];
            c[iv] = vs[idx / us.len()];
            let (mut nc, mut ns) = (0, 0);
            grid.visit(
                [c[0] - r, c[1] - r, c[2] - r],
                [c[0] + r, c[1] + r, c[2] + r],
                |i| {
                    if dist2(points[i], c) <= r2 {
                        nc += 1;
                        ns += spec.criterion.is_sliding(sel[i]) as usize;
                    }
                },
            );
            result(nc, ns, spec.min_contacts)
        })
        .collect();
    Ok(SlidingMap {
        normal: spec.normal,
        position: spec.position,
        sphere_radius: r,
        spacing: spec.spacing,
        u_axis: ua,
        v_axis: va,
        u: us,
        v: vs,
        fraction: cells.iter().map(|c| c.fraction).collect(),
        contacts: cells.iter().map(|c| c.contacts).collect(),
    })
}

/// Mobilised friction `|F_s| / (μ F_n)` of every particle–particle contact with `F_n > 0`
/// (docs/physics.md §13.1), for a distribution plot.
pub fn mobilised_friction(contacts: &[ContactRecord], friction: f64) -> Result<Vec<f64>> {
    check_positive("friction", friction)?;
    Ok(contacts
        .iter()
        .filter(|c| matches!(c.b, Other::Particle(_)) && c.normal_force > 0.0)
        .map(|c| {
            let f = c.shear_force;
            (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() / (friction * c.normal_force)
        })
        .collect())
}
