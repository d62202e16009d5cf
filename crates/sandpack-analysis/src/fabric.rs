//! Contact fabric and coordination number, for the specimen summary.
//!
//! * Fabric tensor `φ = (1/N_c) Σ_c n⊗n` over contact normals (Satake 1982; Oda 1982): trace 1,
//!   `I/3` for an isotropic network.
//! * Deviatoric anisotropy `a_c = (15/2)(φ_max − φ_min)`: for a normal density
//!   `E(n) = (1 + a_ij n_i n_j)/4π` with deviatoric `a`, `φ = I/3 + (2/15) a` (Ouadfel &
//!   Rothenburg 2001, Comput. Geotech. 28:3), so `a_c` is the spread of `a`'s eigenvalues.
//! * Coordination number `Z = 2C / N_p` over the C particle–particle contacts, and the
//!   mechanical coordination number `Z_m = (2C − N₁)/(N_p − N₁ − N₀)` of Thornton (2000,
//!   Géotechnique 50:43), N₀ and N₁ being the particles with no or one particle contact.

use std::collections::HashMap;

use sandpack_pack::{ContactRecord, Other, sym3_eigen};
use serde::Serialize;

use crate::{AnalysisError, Result};

/// Contact fabric of a set of contacts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactFabric {
    pub contacts: usize,
    pub tensor: [[f64; 3]; 3],
    /// Ascending.
    pub eigenvalues: [f64; 3],
    pub eigenvectors: [[f64; 3]; 3],
    /// `(15/2)(φ_max − φ_min)`.
    pub anisotropy: f64,
}

/// Fabric tensor of the contact normals (particle–particle only unless `include_walls`).
pub fn contact_fabric(contacts: &[ContactRecord], include_walls: bool) -> Result<ContactFabric> {
    let mut t = [[0.0; 3]; 3];
    let mut n = 0usize;
    for c in contacts {
        if !include_walls && !matches!(c.b, Other::Particle(_)) {
            continue;
        }
        let v = c.normal;
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(l > 0.0 && l.is_finite()) {
            return Err(AnalysisError::Degenerate {
                what: "contact normal",
                reason: "zero or non-finite",
            });
        }
        for i in 0..3 {
            for j in 0..3 {
                t[i][j] += v[i] * v[j] / (l * l);
            }
        }
        n += 1;
    }
    if n == 0 {
        return Err(AnalysisError::Empty {
            what: "contacts",
            needed: 1,
        });
    }
    for row in &mut t {
        for v in row.iter_mut() {
            *v /= n as f64;
        }
    }
    let (vals, vecs) = sym3_eigen(t);
    Ok(ContactFabric {
        contacts: n,
        tensor: t,
        eigenvalues: vals,
        eigenvectors: vecs,
        anisotropy: 7.5 * (vals[2] - vals[0]),
    })
}

/// Coordination numbers of a pack of `particles` spheres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Coordination {
    /// `2 C / N_p` with C the particle–particle contacts.
    pub coordination: f64,
    /// Thornton's `(2C − N₁)/(N_p − N₁ − N₀)`; None when every particle is a rattler.
    pub mechanical: Option<f64>,
    /// `N₀ + N₁`: particles with no or one particle contact.
    pub rattlers: usize,
    pub particle_contacts: usize,
    pub wall_contacts: usize,
}

/// Coordination numbers of `particles` spheres from their contact list.
pub fn coordination(contacts: &[ContactRecord], particles: usize) -> Result<Coordination> {
    if particles == 0 {
        return Err(AnalysisError::Empty {
            what: "particles",
            needed: 1,
        });
    }
    let mut count: HashMap<u64, usize> = HashMap::new();
    let (mut pp, mut pw) = (0usize, 0usize);
    for c in contacts {
        match c.b {
            Other::Particle(b) => {
                *count.entry(c.a).or_default() += 1;
                *count.entry(b).or_default() += 1;
                pp += 1;
            }
            Other::Wall(_) => pw += 1,
        }
    }
    let n1 = count.values().filter(|&&k| k == 1).count();
    let touched = count.len().min(particles);
    let n0 = particles - touched;
    let active = particles - n0 - n1.min(particles - n0);
    Ok(Coordination {
        coordination: 2.0 * pp as f64 / particles as f64,
        mechanical: (active > 0).then(|| (2 * pp - n1) as f64 / active as f64),
        rattlers: n0 + n1,
        particle_contacts: pp,
        wall_contacts: pw,
    })
}
