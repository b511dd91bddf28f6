//! Boundaries: no-slip walls (Adami et al. 2012), the contact rule that keeps the fluid out of
//! the cylinder, and the inflow and outflow strips.

pub mod adami2012_walls;
pub mod cylinder_contact;
pub mod open_strips;
