//! Multi-resolution subdomains joined by buffers in which particles split and merge smoothly
//! (the seed's §2.2, after Solenthaler & Gross 2011 and Winchenbach et al. 2017).
//!
//! * [`regions`]: where each resolution is; ε, the depth into a buffer from its coarse side.
//! * [`split_merge`]: once per step, after shifting — coarse particles entering a buffer split
//!   into pairs, pairs that reach the fine side are released, fine particles in a buffer are
//!   paired, pairs that reach the coarse side merge.
//! * [`rigid_pairs`]: inside the density relaxation's result, each pair is moved as one rigid
//!   body (translation and rotation), with its separation and diameter set by ε.
//!
//! Rules for the cases the paper leaves open, each counted in [`BufferTotals`]:
//! * the pair's orientation at a split is across its velocity, its spin half the particle's
//!   vorticity (a fluid parcel in solid rotation has ω = 2Ω);
//! * matching for a merge: among free fine particles in the buffer (or within one fine spacing
//!   of its fine side), pairs closer than 1.5 d_s whose midpoint is in the buffer are formed
//!   greedily, nearest first (ties by index): deterministic and local;
//! * a fine particle that finds no partner stays a free fine particle and keeps looking every
//!   step; if it crosses into the coarse region unpaired it is a "stray" (counted), still looked
//!   after by the matching rule, with the search radius widened to one kernel support; a stray
//!   one coarse kernel support beyond its buffer, where no particle of its level is left, is
//!   absorbed by its free coarser neighbours, which share its mass and momentum by kernel
//!   weight (counted);
//! * a pair has no "drift apart": its members' positions are set from the pair's centre,
//!   orientation and ε every step. A pair whose flow turns round goes back the way it came: a
//!   split pair that returns to the coarse side merges again, a merge pair that returns to the
//!   fine side is released (both counted as reversals). Leaving sideways changes nothing, since
//!   the geometry depends on ε alone;
//! * a pair member whose partner is gone (not expected: buffers lie inside the domain) is made
//!   free and counted.
//!
//! Each split and merge conserves mass exactly (halving and adding two equal halves are exact
//! in binary floating point) and linear momentum to round-off.

pub mod regions;
pub mod rigid_pairs;
pub mod split_merge;

pub use regions::{BufferZone, Regions, RoundedRect, Zone};
use serde::{Deserialize, Serialize};

/// What the buffers did over a run (part of the state, so that a restored run replays bitwise).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BufferTotals {
    /// Id the next pair gets (ids start at 1; 0 marks a free particle).
    pub next_pair_id: u32,
    /// Coarse particles split into a pair on entering a buffer.
    pub splits: u64,
    /// Pairs released as two free fine particles at a buffer's fine side.
    pub released: u64,
    /// Pairs formed from two free fine particles, to merge.
    pub paired: u64,
    /// Pairs merged into one coarse particle at a buffer's coarse side.
    pub merges: u64,
    /// Split pairs that turned round and merged again; merge pairs that were released again.
    pub reversed_splits: u64,
    pub reversed_merges: u64,
    /// Particle-steps of free fine particles inside a buffer waiting for a partner.
    pub waiting_steps: u64,
    /// Particle-steps of free fine particles on the coarse side of their buffer (strays), and
    /// the most at any one time.
    pub stray_steps: u64,
    pub max_strays: u64,
    /// Pair members found without their partner and made free.
    pub orphans: u64,
    /// Strays one coarse kernel support beyond their buffer, absorbed by their coarser
    /// neighbours (mass and momentum shared out by kernel weight).
    pub absorbed_strays: u64,
}

impl BufferTotals {
    /// A fresh pair id (ids start at 1: 0 marks a free particle).
    pub fn new_pair_id(&mut self) -> u32 {
        self.next_pair_id = self.next_pair_id.max(1);
        let id = self.next_pair_id;
        self.next_pair_id += 1;
        id
    }
}
