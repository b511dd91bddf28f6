//! Splitting and merging in the buffers (the seed's §2.2, Fig. 1): run once per step after the
//! particles have moved. All decisions are taken on the particles as they are, in index order,
//! then applied, so the result does not depend on the thread count.

use super::{BufferTotals, BufferZone, Regions};
use crate::geometry::{PairTable, Periodicity};
use crate::particles::{Kind, Particle, Particles};

/// Largest distance between two fine particles paired for a merge, in fine diameters.
const MATCH_RADIUS: f64 = 1.5;

/// Pair members as index pairs (lower index first), in order of pair id, and the indices of
/// members whose partner is missing.
///
/// Ids are handed out in increasing order and a pair lives a few hundred steps, so the live
/// ids span a range not much wider than their number: each member is placed at its id in a
/// table over that range, in one pass in index order, instead of sorting the members by id
/// (a tenth of split and merge's time, twice a step). A range much wider than the members,
/// or an id held by more than two, falls back to the sort, which gives the same answer.
pub fn pair_members(ps: &Particles) -> (Vec<[u32; 2]>, Vec<u32>) {
    let ids = ps.pair.iter().copied().filter(|&id| id != 0);
    let (lo, hi, count) = ids.fold((u32::MAX, 0, 0usize), |(lo, hi, n), id| {
        (lo.min(id), hi.max(id), n + 1)
    });
    if count == 0 {
        return (Vec::new(), Vec::new());
    }
    let span = (hi - lo) as usize + 1;
    if span > 4 * count + 1024 {
        return pair_members_by_sort(ps);
    }
    const NONE: u32 = u32::MAX;
    let (mut first, mut second) = (vec![NONE; span], vec![NONE; span]);
    for (i, &id) in ps.pair.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let k = (id - lo) as usize;
        if first[k] == NONE {
            first[k] = i as u32;
        } else if second[k] == NONE {
            second[k] = i as u32;
        } else {
            return pair_members_by_sort(ps);
        }
    }
    let (mut pairs, mut orphans) = (Vec::with_capacity(count / 2), Vec::new());
    for (&a, &b) in first.iter().zip(&second) {
        match (a, b) {
            (NONE, _) => {}
            (a, NONE) => orphans.push(a),
            (a, b) => pairs.push([a, b]),
        }
    }
    (pairs, orphans)
}

/// [`pair_members`] by sorting the members by (id, index).
fn pair_members_by_sort(ps: &Particles) -> (Vec<[u32; 2]>, Vec<u32>) {
    let mut tagged: Vec<(u32, u32)> = (0..ps.len())
        .filter(|&i| ps.pair[i] != 0)
        .map(|i| (ps.pair[i], i as u32))
        .collect();
    tagged.sort_unstable();
    let (mut pairs, mut orphans) = (Vec::with_capacity(tagged.len() / 2), Vec::new());
    let mut k = 0;
    while k < tagged.len() {
        if k + 1 < tagged.len() && tagged[k + 1].0 == tagged[k].0 {
            pairs.push([tagged[k].1, tagged[k + 1].1]);
            k += 2;
        } else {
            orphans.push(tagged[k].1);
            k += 1;
        }
    }
    (pairs, orphans)
}

/// Split particle `p` (a free particle of the buffer's coarse level at depth ε) into a pair of
/// half-mass members: diameter d(ε), separation span·ε/l across the particle's velocity, the
/// pair's spin half the particle's vorticity.
pub fn split(
    p: &Particle,
    b: &BufferZone,
    fine_level: u8,
    eps: f64,
    id: u32,
    h_factor: f64,
    per: Periodicity,
) -> [Particle; 2] {
    let speed = p.vx.hypot(p.vy);
    let (ex, ey) = if speed > 1e-12 {
        (-p.vy / speed, p.vx / speed)
    } else {
        (0.0, 1.0)
    };
    let span = b.fine_diameter;
    let half = 0.5 * span * (eps / b.width).clamp(0.0, 1.0);
    let spin = 0.5 * p.vorticity;
    let diameter = b.diameter_at(eps);
    let member = |sign: f64| {
        let (x, y) = per.wrap(p.x + sign * half * ex, p.y + sign * half * ey);
        // Rigid rotation of the pair: v = V + Ω × r.
        let (rx, ry) = (sign * half * ex, sign * half * ey);
        Particle {
            x,
            y,
            vx: p.vx - spin * ry,
            vy: p.vy + spin * rx,
            mass: 0.5 * p.mass,
            diameter,
            h: h_factor * diameter,
            level: fine_level,
            pair: id,
            pair_from_split: true,
            pair_span: span,
            spin,
            ..*p
        }
    };
    [member(-1.0), member(1.0)]
}

/// The coarse particle two pair members become: mass added, momentum kept, at their centre
/// of mass.
pub fn merge(
    a: &Particle,
    b: &Particle,
    coarse: &BufferZone,
    h_factor: f64,
    per: Periodicity,
) -> Particle {
    let m = a.mass + b.mass;
    let (wa, wb) = (a.mass / m, b.mass / m);
    let (dx, dy) = per.delta(b.x, b.y, a.x, a.y);
    let (x, y) = per.wrap(a.x + wb * dx, a.y + wb * dy);
    let d = coarse.coarse_diameter;
    Particle {
        kind: Kind::Fluid,
        x,
        y,
        vx: (a.mass * a.vx + b.mass * b.vx) / m,
        vy: (a.mass * a.vy + b.mass * b.vy) / m,
        mass: m,
        diameter: d,
        h: h_factor * d,
        rho: wa * a.rho + wb * b.rho,
        p: wa * a.p + wb * b.p,
        vorticity: wa * a.vorticity + wb * b.vorticity,
        apx: wa * a.apx + wb * b.apx,
        apy: wa * a.apy + wb * b.apy,
        p_density: wa * a.p_density + wb * b.p_density,
        level: a.level + 1,
        pair: 0,
        pair_from_split: false,
        pair_span: 0.0,
        spin: 0.0,
    }
}

/// Release particle `i` from its pair: a free particle of diameter `d`.
fn make_free(ps: &mut Particles, i: usize, d: f64, h_factor: f64) {
    ps.pair[i] = 0;
    ps.pair_from_split[i] = false;
    ps.pair_span[i] = 0.0;
    ps.spin[i] = 0.0;
    ps.diameter[i] = d;
    ps.h[i] = h_factor * d;
}

/// Stray `i` absorbed by coarser neighbours `receivers` (index, kernel weight W_ij > 0): each
/// takes the share W_ij / Σ W of its mass (the last one the remainder, so the shares add up to
/// the stray's mass) and of its momentum, so that mass is conserved to round-off in the sums
/// and linear momentum to round-off. The receivers keep their diameters; the caller removes
/// `i`.
fn absorb(ps: &mut Particles, i: usize, receivers: &[(usize, f64)]) {
    let total: f64 = receivers.iter().map(|&(_, w)| w).sum();
    let (m, vx, vy) = (ps.mass[i], ps.vx[i], ps.vy[i]);
    let mut given = 0.0;
    for (n, &(j, w)) in receivers.iter().enumerate() {
        let share = if n + 1 == receivers.len() {
            m - given
        } else {
            m * w / total
        };
        given += share;
        let mj = ps.mass[j] + share;
        ps.vx[j] = (ps.mass[j] * ps.vx[j] + share * vx) / mj;
        ps.vy[j] = (ps.mass[j] * ps.vy[j] + share * vy) / mj;
        ps.mass[j] = mj;
    }
}

/// What one pass of [`exchange`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BufferExchange {
    pub splits: usize,
    pub released: usize,
    pub paired: usize,
    pub merges: usize,
    pub absorbed: usize,
}

/// The particles' geometry and rules that split and merge need.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    pub regions: &'a Regions,
    pub h_factor: f64,
    pub periodicity: Periodicity,
}

/// One pass over the buffers: pair free fine particles in them (and strays), release pairs at
/// the fine side, merge pairs at the coarse side, split coarse particles that entered. A
/// partner is looked for among the step's pairs (`step_pairs`, those within the support at the
/// step's start: every particle within 1.5 d_s now was within the support 2 h_s, 2.6 d_s at the
/// default h = 1.3 d, then, short of a relative motion of 1.1 d_s in one step), and
/// `members` is [`pair_members`] of `ps` as it is, found by the step's rigid motion (the
/// particles have moved since, but kept their indices and pairs).
pub fn exchange(
    ps: &mut Particles,
    step_pairs: &PairTable,
    members: (&[[u32; 2]], &[u32]),
    ctx: Context,
    totals: &mut BufferTotals,
) -> BufferExchange {
    let mut ex = BufferExchange::default();
    let buffers = &ctx.regions.buffers;
    let per = ctx.periodicity;
    let n = ps.len();
    let free_fluid = |ps: &Particles, i: usize| ps.kind[i] == Kind::Fluid && ps.pair[i] == 0;

    // 1. Orphans (a member without its partner) become free particles of their level.
    let (pairs, orphans) = members;
    let mut pairs = pairs.to_vec();
    for &i in orphans {
        let i = i as usize;
        let d = buffers[ps.level[i] as usize].fine_diameter;
        make_free(ps, i, d, ctx.h_factor);
        totals.orphans += 1;
    }

    // 2. Match free fine particles inside a buffer (and strays beyond it) for merging.
    let depth_in_own_buffer = |ps: &Particles, i: usize| -> Option<(usize, f64)> {
        let k = ps.level[i] as usize;
        buffers.get(k).map(|b| (k, b.eps(ps.x[i], ps.y[i])))
    };
    let mut proposals: Vec<(f64, u32, u32)> = Vec::new();
    // The pairs made here, in the order of their ids.
    let mut new_pairs: Vec<[u32; 2]> = Vec::new();
    let mut strays = 0u64;
    // Strays one coarse kernel support beyond their buffer: absorbed in step 3 if still free.
    let mut far_strays: Vec<(usize, usize)> = Vec::new();
    for i in 0..n {
        if !free_fluid(ps, i) {
            continue;
        }
        let Some((k, eps)) = depth_in_own_buffer(ps, i) else {
            continue;
        };
        let b = &buffers[k];
        if eps >= b.width {
            continue;
        }
        if eps <= 0.0 {
            strays += 1;
            if eps <= -2.0 * ctx.h_factor * b.coarse_diameter {
                far_strays.push((i, k));
            }
        } else {
            totals.waiting_steps += 1;
        }
        let radius = if eps <= 0.0 {
            2.0 * ctx.h_factor * b.fine_diameter
        } else {
            MATCH_RADIUS * b.fine_diameter
        };
        for q in step_pairs.of(i) {
            let j = q.j as usize;
            if j == i || !free_fluid(ps, j) || ps.level[j] as usize != k {
                continue;
            }
            let eps_j = b.eps(ps.x[j], ps.y[j]);
            // A partner may sit up to one fine spacing inside the fine region.
            if eps_j >= b.width + b.fine_diameter {
                continue;
            }
            let (dx, dy) = per.delta(ps.x[j], ps.y[j], ps.x[i], ps.y[i]);
            let r2 = dx * dx + dy * dy;
            if r2 >= radius * radius {
                continue;
            }
            let (cx, cy) = per.wrap(ps.x[i] + 0.5 * dx, ps.y[i] + 0.5 * dy);
            if b.eps(cx, cy) >= b.width {
                continue;
            }
            let (a, c) = (i.min(j) as u32, i.max(j) as u32);
            proposals.push((r2, a, c));
        }
    }
    totals.stray_steps += strays;
    totals.max_strays = totals.max_strays.max(strays);
    proposals.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)).then(p.2.cmp(&q.2)));
    // A pair of two candidates is proposed from both sides.
    proposals.dedup_by(|p, q| p.1 == q.1 && p.2 == q.2);
    for &(_, a, c) in &proposals {
        let (a, c) = (a as usize, c as usize);
        if ps.pair[a] != 0 || ps.pair[c] != 0 {
            continue;
        }
        let id = totals.new_pair_id();
        let k = ps.level[a] as usize;
        let b = &buffers[k];
        let (dx, dy) = per.delta(ps.x[c], ps.y[c], ps.x[a], ps.y[a]);
        let (cx, cy) = per.wrap(ps.x[a] + 0.5 * dx, ps.y[a] + 0.5 * dy);
        let eps_c = b.eps(cx, cy);
        // The separation starts at the partners' distance and shrinks linearly to zero at the
        // coarse side (a span kept within [½, 3⁄2] d_s).
        let r = dx.hypot(dy);
        let span = if eps_c > 0.0 {
            (r * b.width / eps_c).clamp(0.5 * b.fine_diameter, 1.5 * b.fine_diameter)
        } else {
            b.fine_diameter
        };
        // Spin that keeps the pair's angular momentum about its centre.
        let (ua, va, uc, vc) = (ps.vx[a], ps.vy[a], ps.vx[c], ps.vy[c]);
        let r2 = r * r;
        let spin = if r2 > 0.0 {
            // L = Σ m r × v with r_c = −r_a = r/2, equal masses: Ω = (r × (v_c − v_a)) / r².
            (dx * (vc - va) - dy * (uc - ua)) / r2
        } else {
            // Coincident partners: half the mean vorticity, as at a split.
            0.25 * (ps.vorticity[a] + ps.vorticity[c])
        };
        for m in [a, c] {
            ps.pair[m] = id;
            ps.pair_from_split[m] = false;
            ps.pair_span[m] = span;
            ps.spin[m] = spin;
        }
        new_pairs.push([a as u32, c as u32]);
        totals.paired += 1;
        ex.paired += 1;
    }
    // The pairs now: those of step 1 (orphans are in none) and the new ones, merged by id —
    // what `pair_members` would give, without sorting every member again.
    if !new_pairs.is_empty() {
        let id = |p: &[u32; 2]| ps.pair[p[0] as usize];
        let mut merged = Vec::with_capacity(pairs.len() + new_pairs.len());
        let (mut old, mut new) = (pairs.iter().peekable(), new_pairs.iter().peekable());
        while let (Some(o), Some(n)) = (old.peek(), new.peek()) {
            if id(o) < id(n) {
                merged.push(**o);
                old.next();
            } else {
                merged.push(**n);
                new.next();
            }
        }
        merged.extend(old.copied());
        merged.extend(new.copied());
        pairs = merged;
    }

    // 3. A stray one coarse kernel support beyond its buffer's coarse side, where no particle
    //    of its level is left to pair with, is absorbed by its free coarser neighbours: alone
    //    among particles of two or more times its mass it would carry a density error of
    //    0.3 and more, and push its neighbours about (docs/multiresolution.md).
    let mut keep = vec![true; n];
    let mut receivers: Vec<(usize, f64)> = Vec::new();
    for &(i, k) in &far_strays {
        // Matched in step 2 after all: it merges instead.
        if !free_fluid(ps, i) {
            continue;
        }
        receivers.clear();
        receivers.extend(
            step_pairs
                .of(i)
                .iter()
                .map(|q| (q.j as usize, q.w()))
                .filter(|&(j, w)| {
                    j != i && keep[j] && w > 0.0 && free_fluid(ps, j) && ps.level[j] as usize > k
                }),
        );
        if receivers.is_empty() {
            continue;
        }
        absorb(ps, i, &receivers);
        keep[i] = false;
        totals.absorbed_strays += 1;
        ex.absorbed += 1;
    }

    // 4. Pairs at the fine side are released, pairs at the coarse side merge; others take the
    //    diameter of their depth.
    for [a, c] in pairs {
        let (a, c) = (a as usize, c as usize);
        let k = ps.level[a] as usize;
        let b = &buffers[k];
        let (dx, dy) = per.delta(ps.x[c], ps.y[c], ps.x[a], ps.y[a]);
        let wc = ps.mass[c] / (ps.mass[a] + ps.mass[c]);
        let (cx, cy) = per.wrap(ps.x[a] + wc * dx, ps.y[a] + wc * dy);
        let eps = b.eps(cx, cy);
        if eps >= b.width {
            if !ps.pair_from_split[a] {
                totals.reversed_merges += 1;
            }
            for m in [a, c] {
                make_free(ps, m, b.fine_diameter, ctx.h_factor);
            }
            totals.released += 1;
            ex.released += 1;
        } else if eps <= 0.0 {
            let merged = merge(&ps.get(a), &ps.get(c), b, ctx.h_factor, per);
            if ps.pair_from_split[a] {
                totals.reversed_splits += 1;
            }
            ps.set(a, merged);
            keep[c] = false;
            totals.merges += 1;
            ex.merges += 1;
        } else {
            let d = b.diameter_at(eps);
            for m in [a, c] {
                ps.diameter[m] = d;
                ps.h[m] = ctx.h_factor * d;
            }
        }
    }

    // 5. Free coarse particles that entered a buffer split.
    for i in 0..n {
        if !keep[i] || !free_fluid(ps, i) || ps.level[i] == 0 {
            continue;
        }
        let k = ps.level[i] as usize - 1;
        let Some(b) = buffers.get(k) else { continue };
        if !b.may_contain(ps.x[i], ps.y[i]) {
            continue;
        }
        let eps = b.eps(ps.x[i], ps.y[i]);
        if eps <= 0.0 {
            continue;
        }
        let id = totals.new_pair_id();
        let [first, second] = split(&ps.get(i), b, k as u8, eps, id, ctx.h_factor, per);
        ps.set(i, first);
        ps.push(second);
        keep.push(true);
        totals.splits += 1;
        ex.splits += 1;
    }
    if keep.iter().any(|&k| !k) {
        ps.retain(&keep);
    }
    ex
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multiresolution::RoundedRect;

    fn zone() -> BufferZone {
        BufferZone {
            outline: RoundedRect {
                x_min: -3.0,
                x_max: 3.0,
                y_min: -3.0,
                y_max: 3.0,
                corner_radius: 1.0,
            },
            width: 1.0,
            fine_diameter: 0.1,
            coarse_diameter: 0.1 * std::f64::consts::SQRT_2,
        }
    }

    /// A stray's mass and momentum go to its receivers by kernel weight: the totals kept to
    /// round-off, the shares in proportion, the receivers' sizes unchanged.
    #[test]
    fn an_absorbed_stray_gives_its_mass_and_momentum_to_its_receivers() {
        let particle = |mass: f64, vx: f64, vy: f64, level: u8| Particle {
            kind: Kind::Fluid,
            mass,
            vx,
            vy,
            diameter: 0.1 * 2f64.sqrt().powi(level as i32),
            level,
            ..Default::default()
        };
        let mut ps = Particles::default();
        ps.push(particle(0.0025, 0.3, 0.9, 0));
        for (m, vx, vy) in [(0.01, 1.0, 0.0), (0.0102, 0.9, -0.1), (0.0099, 1.1, 0.05)] {
            ps.push(particle(m, vx, vy, 2));
        }
        let weights = [(1, 3.0), (2, 1.0), (3, 0.5)];
        let sum = |f: &dyn Fn(usize) -> f64| (0..ps.len()).map(f).sum::<f64>();
        let mass = sum(&|i| ps.mass[i]);
        let px = sum(&|i| ps.mass[i] * ps.vx[i]);
        let py = sum(&|i| ps.mass[i] * ps.vy[i]);
        let before = ps.mass.clone();
        absorb(&mut ps, 0, &weights);
        let after = |f: &dyn Fn(usize) -> f64| (1..ps.len()).map(f).sum::<f64>();
        assert!((after(&|i| ps.mass[i]) - mass).abs() <= 1e-16 * mass);
        assert!((after(&|i| ps.mass[i] * ps.vx[i]) - px).abs() <= 1e-15 * px.abs());
        assert!((after(&|i| ps.mass[i] * ps.vy[i]) - py).abs() <= 1e-15);
        for (j, w) in weights {
            let share = ps.mass[j] - before[j];
            assert!(
                (share - 0.0025 * w / 4.5).abs() < 1e-15,
                "share of {j}: {share}"
            );
            assert_eq!(ps.level[j], 2);
        }
    }

    #[test]
    fn split_then_merge_restores_mass_momentum_and_count() {
        let b = zone();
        let coarse = Particle {
            kind: Kind::Fluid,
            x: -2.7,
            y: 0.3,
            vx: 0.93,
            vy: -0.17,
            mass: 0.0201,
            diameter: b.coarse_diameter,
            h: 1.3 * b.coarse_diameter,
            rho: 1.01,
            vorticity: 1.7,
            level: 1,
            ..Default::default()
        };
        let per = Periodicity::default();
        let eps = b.eps(coarse.x, coarse.y);
        let [a, c] = split(&coarse, &b, 0, eps, 7, 1.3, per);
        assert_eq!(a.mass + c.mass, coarse.mass, "mass exactly");
        let px = a.mass * a.vx + c.mass * c.vx;
        let py = a.mass * a.vy + c.mass * c.vy;
        assert!((px - coarse.mass * coarse.vx).abs() < 1e-15);
        assert!((py - coarse.mass * coarse.vy).abs() < 1e-15);
        // Separation span·ε/l across the velocity; spin ω/2; diameter d(ε).
        let s = (c.x - a.x).hypot(c.y - a.y);
        assert!((s - 0.1 * eps).abs() < 1e-12);
        assert!(((c.x - a.x) * coarse.vx + (c.y - a.y) * coarse.vy).abs() < 1e-12);
        assert_eq!(a.spin, 0.85);
        assert_eq!(a.diameter, b.diameter_at(eps));
        let merged = merge(&a, &c, &b, 1.3, per);
        assert_eq!(merged.mass, coarse.mass);
        assert!((merged.vx - coarse.vx).abs() < 1e-15 && (merged.vy - coarse.vy).abs() < 1e-15);
        assert!((merged.x - coarse.x).abs() < 1e-15 && (merged.y - coarse.y).abs() < 1e-15);
        assert_eq!(
            (merged.level, merged.pair, merged.diameter),
            (1, 0, b.coarse_diameter)
        );
    }

    #[test]
    fn pair_members_finds_pairs_and_orphans() {
        let mut ps = Particles::default();
        for id in [3, 0, 5, 3, 9, 5] {
            ps.push(Particle {
                pair: id,
                ..Default::default()
            });
        }
        let (pairs, orphans) = pair_members(&ps);
        assert_eq!(pairs, vec![[0, 3], [2, 5]]);
        assert_eq!(orphans, vec![4]);
    }

    #[test]
    fn pair_members_by_table_and_by_sort_agree() {
        // Ids close together (the table), far apart (the sort's fallback), and one id held by
        // three members (the fallback too).
        let cases: [&[u32]; 4] = [
            &[12, 0, 10, 11, 12, 0, 10, 15, 13, 13, 11],
            &[7, 1_000_000, 7, 0, 1_000_000, 3],
            &[4, 4, 4, 5, 0, 5],
            &[0, 0, 0],
        ];
        for ids in cases {
            let mut ps = Particles::default();
            for &id in ids {
                ps.push(Particle {
                    pair: id,
                    ..Default::default()
                });
            }
            assert_eq!(pair_members(&ps), pair_members_by_sort(&ps), "{ids:?}");
        }
        let mut ps = Particles::default();
        for id in [12, 0, 10, 11, 12, 0, 10, 15, 13, 13, 11] {
            ps.push(Particle {
                pair: id,
                ..Default::default()
            });
        }
        let (pairs, orphans) = pair_members(&ps);
        assert_eq!(pairs, vec![[2, 6], [3, 10], [0, 4], [8, 9]]);
        assert_eq!(orphans, vec![7]);
    }
}
