//! The 58 inlet/outlet regions of the spherical control volume (thesis 2.5.2 and
//! `Perm_Pack_Sphere.m`).
//!
//! The shell of the control sphere is split into 7 latitude bands by the polar angle θ from
//! +z: [0, 15), [15, 45), [45, 75), [75, 105), [105, 135), [135, 165), [165, 180] degrees, with
//! 1, 8, 12, 16, 12, 8, 1 longitude sectors of equal width in φ = atan2(y, x) ∈ [0, 360).
//! Region `(band, sector)` is paired with the diametrically opposite region
//! `(6 − band, (sector + n/2) mod n)`. The thesis computes θ as `acos(z / R_cv)` for a pore at
//! radius `|x| ≤ R_cv`; here θ is the pore's true polar angle `acos(z / |x|)` (the thesis's
//! form shifts pores of the shell by up to a few degrees toward the equator).

use serde::{Deserialize, Serialize};

/// Band edges in degrees of polar angle.
pub const BAND_EDGES_DEG: [f64; 8] = [0.0, 15.0, 45.0, 75.0, 105.0, 135.0, 165.0, 180.0];
/// Longitude sectors per band.
pub const SECTORS: [usize; 7] = [1, 8, 12, 16, 12, 8, 1];
/// Number of regions (= number of directional values).
pub const N_REGIONS: usize = 58;

const OFFSET: [usize; 7] = [0, 1, 9, 21, 37, 49, 57];

/// One region of the shell and the direction it stands for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Region {
    pub index: usize,
    pub band: usize,
    pub sector: usize,
    /// Polar angle of the region's centre, degrees (0 and 180 for the caps).
    pub theta_deg: f64,
    /// Azimuth of the region's centre, degrees (0 for the caps).
    pub phi_deg: f64,
    /// Unit vector from the control-sphere centre to the region's centre.
    pub direction: [f64; 3],
    /// Solid angle of the region, sr (area = `solid_angle · R_cv²`, the thesis's `Area(lat)`).
    pub solid_angle_sr: f64,
    /// Index of the diametrically opposite region.
    pub opposite: usize,
}

/// Region index of `(band, sector)`.
pub fn region_index(band: usize, sector: usize) -> usize {
    OFFSET[band] + sector
}

/// The diametrically opposite region (the thesis's `Out_index_lat`, `Out_index_long`).
pub fn opposite(index: usize) -> usize {
    let band = (0..7).rev().find(|&b| OFFSET[b] <= index).unwrap_or(0);
    let n = SECTORS[band];
    let s = index - OFFSET[band];
    region_index(6 - band, (s + n / 2) % n)
}

/// All 58 regions in order: band by band, sector by sector.
pub fn regions() -> Vec<Region> {
    let mut out = Vec::with_capacity(N_REGIONS);
    for band in 0..7 {
        let n = SECTORS[band];
        let (lo, hi) = (BAND_EDGES_DEG[band], BAND_EDGES_DEG[band + 1]);
        let omega =
            2.0 * std::f64::consts::PI * (lo.to_radians().cos() - hi.to_radians().cos()) / n as f64;
        let theta = match band {
            0 => 0.0,
            6 => 180.0,
            b => 30.0 * b as f64,
        };
        for sector in 0..n {
            let phi = if n == 1 {
                0.0
            } else {
                (sector as f64 + 0.5) * 360.0 / n as f64
            };
            let (st, ct) = theta.to_radians().sin_cos();
            let (sp, cp) = phi.to_radians().sin_cos();
            let index = region_index(band, sector);
            out.push(Region {
                index,
                band,
                sector,
                theta_deg: theta,
                phi_deg: phi,
                direction: [st * cp, st * sp, ct],
                solid_angle_sr: omega,
                opposite: opposite(index),
            });
        }
    }
    out
}

/// Region of a point at offset `d` from the control-sphere centre (`None` at the centre).
pub fn region_of(d: [f64; 3]) -> Option<usize> {
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if len == 0.0 || !len.is_finite() {
        return None;
    }
    let theta = (d[2] / len).clamp(-1.0, 1.0).acos().to_degrees();
    let band = (0..7).find(|&b| theta < BAND_EDGES_DEG[b + 1]).unwrap_or(6);
    let mut phi = d[1].atan2(d[0]).to_degrees();
    if phi < 0.0 {
        phi += 360.0;
    }
    let n = SECTORS[band];
    let sector = ((phi / (360.0 / n as f64)) as usize).min(n - 1);
    Some(region_index(band, sector))
}

/// Lower-hemisphere equal-area (Lambert–Schmidt) coordinates of the axis `d` (its sign
/// ignored): `ρ = √2 sin(α/2)` with α the angle from straight down, so the horizontal maps to
/// the unit circle; x is east (+x), y is north (+y).
pub fn equal_area_lower(d: [f64; 3]) -> [f64; 2] {
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let mut v = [d[0] / len, d[1] / len, d[2] / len];
    if v[2] > 0.0 {
        v = [-v[0], -v[1], -v[2]];
    }
    let alpha = (-v[2]).clamp(-1.0, 1.0).acos();
    let rho = 2f64.sqrt() * (alpha / 2.0).sin();
    let h = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if h == 0.0 {
        [0.0, 0.0]
    } else {
        [rho * v[0] / h, rho * v[1] / h]
    }
}

#[cfg(test)]
mod tests {
    //! Bookkeeping of the 58 regions: they tile the sphere (solid angles sum to 4π to
    //! round-off), each pairs with one whose direction is exactly opposite (to 1e-12), and a
    //! point at a region's centre is assigned to that region.
    use super::*;

    #[test]
    fn regions_tile_the_sphere_and_pair_opposite() {
        let r = regions();
        assert_eq!(r.len(), N_REGIONS);
        let total: f64 = r.iter().map(|x| x.solid_angle_sr).sum();
        assert!((total - 4.0 * std::f64::consts::PI).abs() < 1e-12);
        for x in &r {
            let o = &r[x.opposite];
            assert_eq!(o.opposite, x.index);
            for k in 0..3 {
                assert!(
                    (x.direction[k] + o.direction[k]).abs() < 1e-12,
                    "{x:?} {o:?}"
                );
            }
            assert_eq!(region_of(x.direction), Some(x.index));
        }
    }

    #[test]
    fn equal_area_maps_vertical_to_centre_and_horizontal_to_rim() {
        assert_eq!(equal_area_lower([0.0, 0.0, 1.0]), [0.0, 0.0]);
        let e = equal_area_lower([1.0, 0.0, 0.0]);
        assert!((e[0] - 1.0).abs() < 1e-15 && e[1].abs() < 1e-15);
    }
}
