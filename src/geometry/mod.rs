//! Space: periodic wrap, the cell-linked neighbour search, and the initial particle layout.

mod layout;
mod neighbours;
mod pairs;
mod periodic;

pub use layout::{build_initial_particles, Layout};
pub use neighbours::{GridBounds, NeighbourList, SearchGrid};
pub use pairs::{rows_mut, Pair, PairTable};
pub use periodic::Periodicity;
