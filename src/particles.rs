//! The particle store: struct-of-arrays, one list of fields.
//!
//! Every per-particle field is declared once in `particle_fields!`; creating, copying,
//! retiring and reordering particles goes through the methods generated from that list, so a
//! new field can never be forgotten by an inflow, an outflow or a sort.

use serde::{Deserialize, Serialize};

/// What a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[repr(u8)]
pub enum Kind {
    /// Free fluid: moved by pressure, viscosity and body forces.
    #[default]
    Fluid = 0,
    /// Fixed wall particle (cylinder rings, channel walls): Adami et al. 2012 boundary.
    Wall = 1,
    /// Inflow strip: moves with the prescribed inflow; becomes fluid when it enters the domain.
    Inlet = 2,
    /// Outflow strip: moves with the prescribed far-field velocity; removed at the strip's end.
    Outlet = 3,
}

macro_rules! particle_fields {
    ($( $(#[$doc:meta])* $name:ident : $ty:ty ),* $(,)?) => {
        /// All particles, one `Vec` per field.
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct Particles {
            $( $(#[$doc])* pub $name: Vec<$ty>, )*
        }

        /// One particle's values, to create a particle.
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct Particle {
            $( $(#[$doc])* pub $name: $ty, )*
        }

        impl Particles {
            /// Append one particle.
            pub fn push(&mut self, p: Particle) {
                $( self.$name.push(p.$name); )*
            }

            /// A copy of particle `i`.
            pub fn get(&self, i: usize) -> Particle {
                Particle { $( $name: self.$name[i], )* }
            }

            /// Overwrite particle `i`.
            pub fn set(&mut self, i: usize, p: Particle) {
                $( self.$name[i] = p.$name; )*
            }

            /// Keep the particles whose `keep` flag is set, in their order.
            pub fn retain(&mut self, keep: &[bool]) {
                // A step retires a handful of particles out of thousands: find them once,
                // then close each field's gaps by block moves, not a test per element.
                let gone: Vec<usize> = (0..keep.len()).filter(|&i| !keep[i]).collect();
                $( remove_sorted(&mut self.$name, &gone); )*
            }

            /// Reorder: particle `k` of the result is particle `order[k]` of the input.
            pub fn permute(&mut self, order: &[u32]) {
                $( self.$name = order.iter().map(|&i| self.$name[i as usize]).collect(); )*
            }

            /// Undo [`Self::permute`] with the same `order`.
            pub fn unpermute(&mut self, order: &[u32]) {
                $(
                    let mut v = self.$name.clone();
                    for (k, &i) in order.iter().enumerate() {
                        v[i as usize] = self.$name[k];
                    }
                    self.$name = v;
                )*
            }

            fn lengths_agree(&self) -> bool {
                let n = self.x.len();
                true $( && self.$name.len() == n )*
            }
        }
    };
}

particle_fields! {
    /// Kind of particle.
    kind: Kind,
    /// Position.
    x: f64,
    y: f64,
    /// Velocity.
    vx: f64,
    vy: f64,
    /// Mass.
    mass: f64,
    /// Diameter (lattice spacing of its resolution).
    diameter: f64,
    /// Smoothing length.
    h: f64,
    /// Density (summation density at the end of the last step).
    rho: f64,
    /// Pressure.
    p: f64,
    /// Vorticity (z component).
    vorticity: f64,
    /// Pressure acceleration of the last step: warm start of the density relaxation.
    apx: f64,
    apy: f64,
    /// The share of the last step's pressure that corrected its density error by the
    /// positions (`solver.density_correction = "positions"`): the warm start of that solve.
    p_density: f64,
    /// Resolution level: 0 finest, one more per buffer outward (multi-resolution scenes).
    level: u8,
    /// Id of the split/merge pair this particle belongs to; 0 = a free particle.
    pair: u32,
    /// The pair was made by a split (true) or for a merge (false).
    pair_from_split: bool,
    /// The pair's separation at the buffer's fine side: separation = span · ε / l.
    pair_span: f64,
    /// The pair's angular velocity (both members carry it).
    spin: f64,
}

/// Remove the elements at the ascending indices `gone`, keeping the others in their order.
fn remove_sorted<T: Copy>(v: &mut Vec<T>, gone: &[usize]) {
    let Some(&first) = gone.first() else { return };
    let mut write = first;
    for (k, &g) in gone.iter().enumerate() {
        let next = gone.get(k + 1).copied().unwrap_or(v.len());
        v.copy_within(g + 1..next, write);
        write += next - g - 1;
    }
    v.truncate(write);
}

impl Particles {
    pub fn len(&self) -> usize {
        debug_assert!(self.lengths_agree());
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of particles of one kind.
    pub fn count(&self, kind: Kind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }

    /// Total mass of one kind, summed in index order (deterministic).
    pub fn mass_of(&self, kind: Kind) -> f64 {
        self.kind
            .iter()
            .zip(&self.mass)
            .filter(|(&k, _)| k == kind)
            .map(|(_, &m)| m)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_retain_permute_keep_fields_together() {
        let mut ps = Particles::default();
        for i in 0..5 {
            ps.push(Particle {
                x: i as f64,
                mass: 10.0 + i as f64,
                kind: if i % 2 == 0 { Kind::Fluid } else { Kind::Wall },
                ..Default::default()
            });
        }
        ps.retain(&[true, false, true, true, false]);
        assert_eq!(ps.x, vec![0.0, 2.0, 3.0]);
        assert_eq!(ps.mass, vec![10.0, 12.0, 13.0]);
        ps.permute(&[2, 0, 1]);
        assert_eq!(ps.x, vec![3.0, 0.0, 2.0]);
        assert_eq!(ps.kind[0], Kind::Wall);
        assert_eq!(ps.count(Kind::Fluid), 2);
        assert_eq!(ps.mass_of(Kind::Fluid), 22.0);
        let before = ps.clone();
        ps.permute(&[1, 2, 0]);
        ps.unpermute(&[1, 2, 0]);
        assert_eq!(ps, before);
    }

    #[test]
    fn removing_sorted_indices_keeps_what_retain_keeps() {
        // Masks with runs of removals, at both ends, none and all.
        let n = 40;
        let masks: Vec<Vec<bool>> = vec![
            vec![true; n],
            vec![false; n],
            (0..n).map(|i| i % 3 != 0).collect(),
            (0..n).map(|i| !(5..9).contains(&i) && i != n - 1).collect(),
            (0..n).map(|i| (i * 7919) % 11 > 3).collect(),
        ];
        for keep in masks {
            let mut v: Vec<usize> = (0..n).collect();
            let gone: Vec<usize> = (0..n).filter(|&i| !keep[i]).collect();
            remove_sorted(&mut v, &gone);
            let expected: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
            assert_eq!(v, expected);
        }
    }
}
