//! Which drone flies to which goal.
//!
//! All methods minimise (or, for [`greedy`], approximate) the sum of squared distances, the
//! objective under which CAPT's synchronised straight lines are collision-free (Turpin, Michael
//! and Kumar 2013).
//!
//! - [`greedy`]: FlockGPT's rule, the closest remaining pair first.
//! - [`optimal`]: the Hungarian method with potentials (the shortest-augmenting-path form that
//!   Jonker–Volgenant refine), exact, O(N³) time and O(N) memory: costs are computed on the fly.
//! - [`auction`]: Bertsekas' auction with ε-scaling over k-nearest candidate goals, O(N·k)
//!   memory, for thousands of drones.

use crate::grid::{Grid, dist2};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// How to assign drones to goals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AssignMethod {
    /// [`optimal`] up to [`AUTO_OPTIMAL_MAX`] drones, [`auction`] beyond (the default).
    #[default]
    Auto,
    /// FlockGPT's closest-pair-first rule.
    Greedy,
    /// Exact minimum sum of squared distances.
    Optimal,
    /// Near-optimal auction over k-nearest candidates.
    Auction,
}

/// The largest swarm [`AssignMethod::Auto`] solves exactly. Measured (release, 2 cores, take-off
/// grid to sphere): exact 0.5 s at 1000 and 13 s at 3000; auction 0.1 s and 1.2 s with the
/// same cost.
pub const AUTO_OPTIMAL_MAX: usize = 500;

/// Candidate goals per drone in [`auction`] before a drone's list is widened.
pub const AUCTION_CANDIDATES: usize = 32;

/// The most candidates a drone's list may widen to in [`auction`], which bounds memory at
/// 16 bytes × N × this; a drone that needs more scans all goals with costs computed on the fly.
pub const AUCTION_MAX_CANDIDATES: usize = 512;

/// A drone-to-goal assignment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// `goal_of[i]` is the goal index of drone `i`; a permutation.
    pub goal_of: Vec<usize>,
    /// The sum of squared start-to-goal distances, in m².
    pub cost_m2: f64,
    /// The longest start-to-goal distance, in metres.
    pub max_distance_m: f64,
}

/// Why an assignment could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AssignError {
    /// The numbers of drones and goals differ.
    #[error("{drones} drones cannot be assigned to {goals} goals; the counts must match")]
    CountMismatch {
        /// The number of drones.
        drones: usize,
        /// The number of goals.
        goals: usize,
    },
    /// A start or goal coordinate is NaN or infinite.
    #[error("a drone or goal position is not finite")]
    NotFinite,
}

fn finish(starts: &[Point3<f64>], goals: &[Point3<f64>], goal_of: Vec<usize>) -> Assignment {
    let mut cost_m2 = 0.0;
    let mut max_d2: f64 = 0.0;
    for (i, &j) in goal_of.iter().enumerate() {
        let d2 = dist2(starts[i], goals[j]);
        cost_m2 += d2;
        max_d2 = max_d2.max(d2);
    }
    Assignment {
        goal_of,
        cost_m2,
        max_distance_m: max_d2.sqrt(),
    }
}

fn check(starts: &[Point3<f64>], goals: &[Point3<f64>]) -> Result<(), AssignError> {
    if starts.len() != goals.len() {
        return Err(AssignError::CountMismatch {
            drones: starts.len(),
            goals: goals.len(),
        });
    }
    let finite = |p: &Point3<f64>| p.iter().all(|v| v.is_finite());
    if !starts.iter().all(finite) || !goals.iter().all(finite) {
        return Err(AssignError::NotFinite);
    }
    Ok(())
}

/// Assigns with `method`.
pub fn assign(
    starts: &[Point3<f64>],
    goals: &[Point3<f64>],
    method: AssignMethod,
) -> Result<Assignment, AssignError> {
    match method {
        AssignMethod::Auto if starts.len() <= AUTO_OPTIMAL_MAX => optimal(starts, goals),
        AssignMethod::Auto | AssignMethod::Auction => auction(starts, goals, AUCTION_CANDIDATES),
        AssignMethod::Greedy => greedy(starts, goals),
        AssignMethod::Optimal => optimal(starts, goals),
    }
}

fn typical_spacing(points: &[Point3<f64>]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let ext = (0..3).map(|a| (hi[a] - lo[a]).max(0.0)).fold(0.0, f64::max);
    let s = ext / (points.len() as f64).sqrt().max(1.0);
    if s > 0.0 && s.is_finite() { s } else { 1.0 }
}

/// FlockGPT's greedy rule: repeatedly join the closest remaining drone–goal pair.
///
/// A heap holds each free drone's nearest free goal; a popped pair whose goal was taken
/// meanwhile is refreshed and pushed back, so each pop is the global closest pair.
pub(crate) fn greedy(
    starts: &[Point3<f64>],
    goals: &[Point3<f64>],
) -> Result<Assignment, AssignError> {
    check(starts, goals)?;
    let n = starts.len();
    let grid = Grid::new(goals, typical_spacing(goals));
    let mut taken = vec![false; n];
    let mut goal_of = vec![usize::MAX; n];
    let mut heap = std::collections::BinaryHeap::new();
    let push = |heap: &mut std::collections::BinaryHeap<_>, i: usize, taken: &[bool]| {
        if let Some((j, d)) = grid.nearest_where(goals, starts[i], |j| !taken[j]) {
            heap.push(std::cmp::Reverse((OrdF64(d), i, j)));
        }
    };
    for i in 0..n {
        push(&mut heap, i, &taken);
    }
    while let Some(std::cmp::Reverse((_, i, j))) = heap.pop() {
        if taken[j] {
            push(&mut heap, i, &taken);
            continue;
        }
        taken[j] = true;
        goal_of[i] = j;
    }
    Ok(finish(starts, goals, goal_of))
}

#[derive(Clone, Copy, PartialEq)]
struct OrdF64(f64);
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Eq for OrdF64 {}
impl Ord for OrdF64 {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// The exact minimum-sum-of-squared-distances assignment (Hungarian method with potentials).
// The 1-based index loops mirror the textbook algorithm, which is easier to check than iterators.
#[allow(clippy::needless_range_loop)]
pub(crate) fn optimal(
    starts: &[Point3<f64>],
    goals: &[Point3<f64>],
) -> Result<Assignment, AssignError> {
    check(starts, goals)?;
    let n = starts.len();
    // Rows are drones, columns goals, both 1-based with 0 as the sentinel column.
    let cost = |i: usize, j: usize| dist2(starts[i - 1], goals[j - 1]);
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; n + 1];
    let mut owner = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    let mut minv = vec![0.0; n + 1];
    let mut used = vec![false; n + 1];
    // Jonker–Volgenant-style start: column reduction, then row reduction, then every row takes
    // its tightest column if still free. Only the rows left over need augmenting paths, which
    // typically cuts the work several times over.
    for (j, vj) in v.iter_mut().enumerate().skip(1) {
        *vj = (1..=n).map(|i| cost(i, j)).fold(f64::INFINITY, f64::min);
    }
    let mut matched = vec![false; n + 1];
    for i in 1..=n {
        let (mut best, mut arg) = (f64::INFINITY, 0);
        for j in 1..=n {
            let r = cost(i, j) - v[j];
            if r < best {
                best = r;
                arg = j;
            }
        }
        u[i] = best;
        if arg != 0 && owner[arg] == 0 {
            owner[arg] = i;
            matched[i] = true;
        }
    }
    for i in 1..=n {
        if matched[i] {
            continue;
        }
        owner[0] = i;
        let mut j0 = 0;
        minv.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=n {
                if !used[j] {
                    let cur = cost(i0, j) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[owner[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if j0 == 0 || owner[j0] == 0 {
                break;
            }
        }
        while j0 != 0 {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
        }
    }
    let mut goal_of = vec![0; n];
    for j in 1..=n {
        if owner[j] > 0 {
            goal_of[owner[j] - 1] = j - 1;
        }
    }
    Ok(finish(starts, goals, goal_of))
}

fn centroid_and_rms(points: &[Point3<f64>]) -> (Point3<f64>, f64) {
    let n = points.len().max(1) as f64;
    let c = Point3::from(points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n);
    let rms = (points.iter().map(|p| dist2(*p, c)).sum::<f64>() / n).sqrt();
    (c, rms)
}

/// A near-optimal assignment by Bertsekas' auction with ε-scaling, bidding over the `k`
/// nearest goals of each drone.
///
/// The argmin of Σ|s − g|² is unchanged by translating the goals or scaling them about their
/// centroid, so candidates are chosen after mapping the goals onto the starts' centroid and
/// spread; that keeps the nearest goals meaningful when the shape is far from the takeoff
/// grid. A drone whose candidates all became dearer than any goal outside its list could be
/// widens its list, so the result is a valid auction on the full problem; its cost is within
/// N·ε of the optimum for the final ε.
pub(crate) fn auction(
    starts: &[Point3<f64>],
    goals: &[Point3<f64>],
    k: usize,
) -> Result<Assignment, AssignError> {
    check(starts, goals)?;
    let n = starts.len();
    if n == 0 {
        return Ok(finish(starts, goals, Vec::new()));
    }
    let (cs, rs) = centroid_and_rms(starts);
    let (cg, rg) = centroid_and_rms(goals);
    let scale = if rg > 1e-12 && rs > 1e-12 {
        rs / rg
    } else {
        1.0
    };
    let mapped: Vec<Point3<f64>> = goals.iter().map(|g| cs + scale * (g - cg)).collect();
    // Coarse cells (about 16 goals each on a surface) keep k-nearest queries to few lookups.
    let grid = Grid::new(&mapped, 4.0 * typical_spacing(&mapped));
    let mut k_of = vec![k.clamp(1, n); n];
    let mut full = vec![false; n];
    // Candidates (goal, cost) and the cost of the nearest goal left out of the list.
    let mut cands: Vec<Vec<(usize, f64)>> = Vec::with_capacity(n);
    let mut outside: Vec<f64> = Vec::with_capacity(n);
    let fill = |i: usize, kk: usize| {
        let mut c = grid.k_nearest(&mapped, starts[i], (kk + 1).min(n));
        let out = if c.len() > kk {
            c.pop().map_or(f64::INFINITY, |x| x.1)
        } else {
            f64::INFINITY
        };
        (c, out)
    };
    for (i, &ki) in k_of.iter().enumerate() {
        let (c, o) = fill(i, ki);
        cands.push(c);
        outside.push(o);
    }
    let mean_cost = cands.iter().map(|c| c[0].1).sum::<f64>() / n as f64;
    let max_cost = cands
        .iter()
        .flat_map(|c| c.iter().map(|x| x.1))
        .fold(0.0, f64::max);
    let eps_final = 1e-6 * mean_cost.max(1e-12);
    let mut eps = (max_cost / 4.0).max(eps_final);
    let mut price = vec![0.0f64; n];
    let mut owner = vec![usize::MAX; n];
    let mut goal_of = vec![usize::MAX; n];
    let bid_limit = 400 * n * k.max(1) + 10_000;
    loop {
        owner.fill(usize::MAX);
        goal_of.fill(usize::MAX);
        let mut queue: std::collections::VecDeque<usize> = (0..n).collect();
        let mut bids = 0usize;
        while let Some(i) = queue.pop_front() {
            bids += 1;
            if bids > bid_limit {
                break;
            }
            let (mut best, mut v1, mut v2) = (usize::MAX, f64::NEG_INFINITY, f64::NEG_INFINITY);
            let mut consider = |j: usize, c: f64| {
                let val = -c - price[j];
                if val > v1 {
                    v2 = v1;
                    v1 = val;
                    best = j;
                } else if val > v2 {
                    v2 = val;
                }
            };
            if full[i] {
                for (j, g) in mapped.iter().enumerate() {
                    consider(j, dist2(starts[i], *g));
                }
            } else {
                for &(j, c) in &cands[i] {
                    consider(j, c);
                }
            }
            // Every goal outside the list is worth at most -outside (prices are never negative).
            let v_out = if full[i] {
                f64::NEG_INFINITY
            } else {
                -outside[i]
            };
            if v_out > v1 {
                if k_of[i] < AUCTION_MAX_CANDIDATES.min(n) {
                    // Straight to the bound: each widening query costs about as much as the
                    // largest, so intermediate sizes only add queries.
                    k_of[i] = n.min(AUCTION_MAX_CANDIDATES);
                    let (c, o) = fill(i, k_of[i]);
                    cands[i] = c;
                    outside[i] = o;
                } else {
                    // Past the memory bound this drone scans every goal, costs on the fly.
                    full[i] = true;
                    cands[i] = Vec::new();
                }
                queue.push_front(i);
                continue;
            }
            let v2 = v2.max(v_out);
            let bump = if v2.is_finite() {
                (v1 - v2).max(0.0) + eps
            } else {
                eps + max_cost
            };
            price[best] += bump;
            if owner[best] != usize::MAX {
                let prev = owner[best];
                goal_of[prev] = usize::MAX;
                queue.push_back(prev);
            }
            owner[best] = i;
            goal_of[i] = best;
        }
        if eps <= eps_final || bids > bid_limit {
            break;
        }
        eps = (eps / 5.0).max(eps_final);
    }
    // Should the bid limit ever be hit, complete the matching greedily so the result is valid.
    if goal_of.contains(&usize::MAX) {
        let mut free: Vec<usize> = (0..n).filter(|&j| owner[j] == usize::MAX).collect();
        for g in goal_of.iter_mut().filter(|g| **g == usize::MAX) {
            if let Some(j) = free.pop() {
                *g = j;
            }
        }
    }
    Ok(finish(starts, goals, goal_of))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn cloud(n: usize, seed: u64, lo: f64, hi: f64) -> Vec<Point3<f64>> {
        let mut r = Rng::new(seed);
        (0..n)
            .map(|_| Point3::new(r.range(lo, hi), r.range(lo, hi), r.range(lo, hi)))
            .collect()
    }

    fn is_permutation(a: &Assignment) -> bool {
        let mut seen = vec![false; a.goal_of.len()];
        a.goal_of
            .iter()
            .all(|&j| j < seen.len() && !std::mem::replace(&mut seen[j], true))
    }

    fn brute(starts: &[Point3<f64>], goals: &[Point3<f64>]) -> f64 {
        fn rec(
            i: usize,
            s: &[Point3<f64>],
            g: &[Point3<f64>],
            used: &mut Vec<bool>,
            acc: f64,
            best: &mut f64,
        ) {
            if i == s.len() {
                *best = best.min(acc);
                return;
            }
            for j in 0..g.len() {
                if !used[j] {
                    used[j] = true;
                    rec(i + 1, s, g, used, acc + dist2(s[i], g[j]), best);
                    used[j] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(
            0,
            starts,
            goals,
            &mut vec![false; goals.len()],
            0.0,
            &mut best,
        );
        best
    }

    #[test]
    fn optimal_matches_brute_force() {
        for seed in 0..5 {
            let s = cloud(7, seed, 0.0, 5.0);
            let g = cloud(7, seed + 100, 0.0, 5.0);
            let a = optimal(&s, &g).unwrap();
            assert!(is_permutation(&a));
            assert!((a.cost_m2 - brute(&s, &g)).abs() < 1e-9);
        }
    }

    #[test]
    fn optimal_beats_greedy_and_auction_is_close() {
        for (seed, n) in [(1, 50), (2, 200), (3, 400)] {
            let s = cloud(n, seed, 0.0, 10.0);
            let g = cloud(n, seed + 7, 3.0, 8.0);
            let o = optimal(&s, &g).unwrap();
            let gr = greedy(&s, &g).unwrap();
            let au = auction(&s, &g, 16).unwrap();
            assert!(is_permutation(&o) && is_permutation(&gr) && is_permutation(&au));
            assert!(
                o.cost_m2 <= gr.cost_m2 + 1e-9,
                "{} vs {}",
                o.cost_m2,
                gr.cost_m2
            );
            assert!(
                au.cost_m2 <= o.cost_m2 * 1.001 + 1e-9,
                "{} vs {}",
                au.cost_m2,
                o.cost_m2
            );
        }
    }

    #[test]
    fn auction_handles_goals_far_from_starts() {
        // A takeoff grid on the floor and a cluster of goals high above one corner: every
        // drone's nearest goals are the same ones, which a plain k-nearest list cannot solve.
        let s: Vec<Point3<f64>> = (0..144)
            .map(|i| Point3::new((i % 12) as f64, (i / 12) as f64, 0.0))
            .collect();
        let g = cloud(144, 9, 20.0, 22.0);
        let o = optimal(&s, &g).unwrap();
        let au = auction(&s, &g, 4).unwrap();
        assert!(is_permutation(&au));
        assert!(
            au.cost_m2 <= o.cost_m2 * 1.001,
            "{} vs {}",
            au.cost_m2,
            o.cost_m2
        );
    }

    #[test]
    fn greedy_takes_closest_pair_first() {
        let s = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]].map(Point3::from);
        let g = [[1.1, 0.0, 0.0], [5.0, 0.0, 0.0]].map(Point3::from);
        let a = greedy(&s, &g).unwrap();
        assert_eq!(a.goal_of, vec![1, 0]);
        let o = optimal(&s, &g).unwrap();
        assert!(o.cost_m2 <= a.cost_m2);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let s = [Point3::origin()];
        assert!(matches!(
            optimal(&s, &[]),
            Err(AssignError::CountMismatch { .. })
        ));
        let g = [Point3::new(f64::NAN, 0.0, 0.0)];
        assert_eq!(auction(&s, &g, 4), Err(AssignError::NotFinite));
        assert!(
            assign(&[], &[], AssignMethod::Auto)
                .unwrap()
                .goal_of
                .is_empty()
        );
    }
}
