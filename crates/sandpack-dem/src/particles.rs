//! Particle storage as a structure of arrays; the storage slot (index) is separate from the
//! stable id, because storage is re-ordered along the cell grid for memory locality.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Stable particle id (never reused within a world).
pub type ParticleId = u64;

/// The particle keeps its spin (the integrator skips the rotational update).
pub const FLAG_FIXED_SPIN: u8 = 1;
/// The particle keeps its velocity (the integrator skips the translational update).
pub const FLAG_FIXED_VEL: u8 = 2;

/// Structure of arrays; every vector has one entry per storage slot.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    pub id: Vec<ParticleId>,
    pub pos: Vec<DVec3>,
    /// Velocity at the last half step, m/s.
    pub vel: Vec<DVec3>,
    /// Angular velocity at the last half step, rad/s.
    pub spin: Vec<DVec3>,
    /// Total force of the current step (contacts + gravity + controllers), N.
    pub force: Vec<DVec3>,
    pub torque: Vec<DVec3>,
    pub radius: Vec<f64>,
    /// Inertial mass (density scaling included), kg.
    pub mass: Vec<f64>,
    /// Moment of inertia 2/5 m r² (density scaling included), kg·m².
    pub inertia: Vec<f64>,
    pub material: Vec<u16>,
    pub flags: Vec<u8>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    pub(crate) fn push(&mut self, id: ParticleId, pos: DVec3, r: f64, m: f64, mat: u16) {
        self.id.push(id);
        self.pos.push(pos);
        self.vel.push(DVec3::ZERO);
        self.spin.push(DVec3::ZERO);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.radius.push(r);
        self.mass.push(m);
        self.inertia.push(0.4 * m * r * r);
        self.material.push(mat);
        self.flags.push(0);
    }

    /// Keep only the slots where `keep` is true, preserving order.
    pub(crate) fn retain(&mut self, keep: &[bool]) {
        fn f<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = 0;
            for i in 0..v.len() {
                if keep[i] {
                    v[k] = v[i];
                    k += 1;
                }
            }
            v.truncate(k);
        }
        f(&mut self.id, keep);
        f(&mut self.pos, keep);
        f(&mut self.vel, keep);
        f(&mut self.spin, keep);
        f(&mut self.force, keep);
        f(&mut self.torque, keep);
        f(&mut self.radius, keep);
        f(&mut self.mass, keep);
        f(&mut self.inertia, keep);
        f(&mut self.material, keep);
        f(&mut self.flags, keep);
    }

    /// Re-order storage: new slot k holds old slot `perm[k]`.
    pub(crate) fn permute(&mut self, perm: &[u32]) {
        fn f<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            let n: Vec<T> = perm.iter().map(|&p| v[p as usize]).collect();
            *v = n;
        }
        f(&mut self.id, perm);
        f(&mut self.pos, perm);
        f(&mut self.vel, perm);
        f(&mut self.spin, perm);
        f(&mut self.force, perm);
        f(&mut self.torque, perm);
        f(&mut self.radius, perm);
        f(&mut self.mass, perm);
        f(&mut self.inertia, perm);
        f(&mut self.material, perm);
        f(&mut self.flags, perm);
    }

    pub(crate) fn bytes(&self) -> usize {
        self.id.capacity() * 8
            + (self.pos.capacity()
                + self.vel.capacity()
                + self.spin.capacity()
                + self.force.capacity()
                + self.torque.capacity())
                * 24
            + (self.radius.capacity() + self.mass.capacity() + self.inertia.capacity()) * 8
            + self.material.capacity() * 2
            + self.flags.capacity()
    }
}
