//! Boundaries: no-slip walls (Adami et al. 2012) and the inflow and outflow strips.

pub mod adami2012_walls;
pub mod open_strips;
