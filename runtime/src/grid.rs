//! A uniform hash grid for fixed-radius and nearest-neighbour queries over points.
//!
//! Every neighbour search in the runtime (distribution, control, metrics) goes through this grid,
//! so nothing in a hot loop is O(N²). Building is a sort, O(N log N); a query within one cell
//! size touches 27 cells.

use nalgebra::Point3;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A fast hasher for the grid's packed `u64` cell keys (SipHash is several times slower here and
/// DoS resistance is irrelevant for cell keys).
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x100_0000_01B3);
        }
    }
    fn write_u64(&mut self, k: u64) {
        // MurmurHash3's fmix64: the table indexes by the low bits, so every key bit must reach
        // them (a bare multiply leaves them depending on x alone, and probing degenerates).
        let mut z = k;
        z = (z ^ (z >> 33)).wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        z = (z ^ (z >> 33)).wrapping_mul(0xC4CE_B9FE_1A85_EC53);
        self.0 = z ^ (z >> 33);
    }
}

/// A point the grid indexes: a field's `[f64; 3]` or a drone's [`Point3`]. The grid reads
/// either slice in place, so a controller's positions are never copied into another layout.
pub trait Coords: Copy {
    /// The coordinates `[x, y, z]`, metres.
    fn xyz(&self) -> [f64; 3];
}

impl Coords for [f64; 3] {
    #[inline]
    fn xyz(&self) -> [f64; 3] {
        *self
    }
}

impl Coords for Point3<f64> {
    #[inline]
    fn xyz(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

type CellMap = HashMap<u64, (u32, u32), BuildHasherDefault<CellHasher>>;

/// Points bucketed into cubic cells of side `cell_m`.
///
/// The grid stores indices into the slice it was built from; queries take that slice again so
/// the grid never copies points.
#[derive(Clone, Debug)]
pub struct Grid {
    cell_m: f64,
    inv_cell: f64,
    order: Vec<u32>,
    cells: CellMap,
    /// For compact point sets, CSR offsets into `order` for every cell of the occupied box
    /// (x-major); empty when the box has too many cells and `cells` is used instead.
    dense: Vec<u32>,
    dims: [i64; 3],
    lo: [i64; 3],
    hi: [i64; 3],
}

fn pack(c: [i64; 3]) -> u64 {
    // 21 bits per axis; distant cells may alias, which only adds candidates that the exact
    // distance test then rejects, so queries stay correct.
    let m = (1u64 << 21) - 1;
    ((c[0] as u64) & m) | (((c[1] as u64) & m) << 21) | (((c[2] as u64) & m) << 42)
}

impl Grid {
    /// Buckets `points` into cells of side `cell_m` (a non-finite or non-positive size is
    /// replaced by 1 m; non-finite points are left out of the grid).
    pub fn new<P: Coords>(points: &[P], cell_m: f64) -> Self {
        let cell_m = if cell_m.is_finite() && cell_m > 0.0 {
            cell_m
        } else {
            1.0
        };
        let inv_cell = 1.0 / cell_m;
        let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(points.len());
        let mut lo = [i64::MAX; 3];
        let mut hi = [i64::MIN; 3];
        for (i, p) in points.iter().enumerate() {
            let p = p.xyz();
            if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                continue;
            }
            let c = cell_of(p, inv_cell);
            for a in 0..3 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
            keyed.push((pack(c), i as u32));
        }
        let dims: [i64; 3] = std::array::from_fn(|a| (hi[a] - lo[a] + 1).max(0));
        let volume = dims.iter().map(|d| *d as f64).product::<f64>();
        if !keyed.is_empty() && volume <= (8 * keyed.len() + 4096) as f64 {
            // A direct table beats hashing by several times and costs at most 8 slots a point.
            let total = (dims[0] * dims[1] * dims[2]) as usize;
            let index = |i: usize| {
                let c = cell_of(points[i].xyz(), inv_cell);
                (((c[0] - lo[0]) * dims[1] + (c[1] - lo[1])) * dims[2] + (c[2] - lo[2])) as usize
            };
            let mut dense = vec![0u32; total + 1];
            for &(_, i) in &keyed {
                dense[index(i as usize) + 1] += 1;
            }
            for c in 0..total {
                dense[c + 1] += dense[c];
            }
            let mut fill = dense.clone();
            let mut order = vec![0u32; keyed.len()];
            for &(_, i) in &keyed {
                let slot = &mut fill[index(i as usize)];
                order[*slot as usize] = i;
                *slot += 1;
            }
            return Grid {
                cell_m,
                inv_cell,
                order,
                cells: CellMap::default(),
                dense,
                dims,
                lo,
                hi,
            };
        }
        keyed.sort_unstable();
        let mut cells = CellMap::with_capacity_and_hasher(keyed.len(), Default::default());
        let mut start = 0;
        while start < keyed.len() {
            let key = keyed[start].0;
            let mut end = start + 1;
            while end < keyed.len() && keyed[end].0 == key {
                end += 1;
            }
            cells.insert(key, (start as u32, end as u32));
            start = end;
        }
        let order = keyed.into_iter().map(|(_, i)| i).collect();
        Grid {
            cell_m,
            inv_cell,
            order,
            cells,
            dense: Vec::new(),
            dims,
            lo,
            hi,
        }
    }

    /// The cell size in metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    fn cell(&self, c: [i64; 3]) -> &[u32] {
        if !self.dense.is_empty() {
            if (0..3).any(|a| c[a] < self.lo[a] || c[a] > self.hi[a]) {
                return &[];
            }
            let idx = (((c[0] - self.lo[0]) * self.dims[1] + (c[1] - self.lo[1])) * self.dims[2]
                + (c[2] - self.lo[2])) as usize;
            return &self.order[self.dense[idx] as usize..self.dense[idx + 1] as usize];
        }
        match self.cells.get(&pack(c)) {
            Some(&(s, e)) => &self.order[s as usize..e as usize],
            None => &[],
        }
    }

    /// Calls `f(index, distance²)` for every point of `points` within `radius_m` of `p`
    /// (including a point at `p` itself).
    pub fn for_each_within<P: Coords>(
        &self,
        points: &[P],
        p: P,
        radius_m: f64,
        mut f: impl FnMut(usize, f64),
    ) {
        if self.order.is_empty() || radius_m.is_nan() || radius_m < 0.0 {
            return;
        }
        let r2 = radius_m * radius_m;
        let reach = (radius_m * self.inv_cell).ceil().min(MAX_CELL) as i64;
        let c = cell_of(p.xyz(), self.inv_cell);
        let span = |a: usize| (c[a] - reach).max(self.lo[a])..=(c[a] + reach).min(self.hi[a]);
        let cells: f64 = (0..3)
            .map(|a| {
                let r = span(a);
                (r.end() - r.start() + 1).max(0) as f64
            })
            .product();
        if cells > (8 * self.order.len() + 4096) as f64 {
            // More cells to visit than points: scan the points instead.
            for &j in &self.order {
                let d2 = dist2(points[j as usize], p);
                if d2 <= r2 {
                    f(j as usize, d2);
                }
            }
            return;
        }
        for x in span(0) {
            for y in span(1) {
                for z in span(2) {
                    for &j in self.cell([x, y, z]) {
                        let d2 = dist2(points[j as usize], p);
                        if d2 <= r2 {
                            f(j as usize, d2);
                        }
                    }
                }
            }
        }
    }

    /// The point of `points` nearest to `p`, skipping index `skip`, as `(index, distance_m)`.
    pub fn nearest<P: Coords>(
        &self,
        points: &[P],
        p: P,
        skip: Option<usize>,
    ) -> Option<(usize, f64)> {
        self.nearest_where(points, p, |j| Some(j) != skip)
    }

    /// The point nearest to `p` among those for which `keep(index)` holds, as
    /// `(index, distance_m)`.
    pub fn nearest_where<P: Coords>(
        &self,
        points: &[P],
        p: P,
        mut keep: impl FnMut(usize) -> bool,
    ) -> Option<(usize, f64)> {
        if self.order.is_empty() {
            return None;
        }
        let c = cell_of(p.xyz(), self.inv_cell);
        let first = self.min_shell(c);
        let mut best: Option<(usize, f64)> = None;
        for k in first..=self.max_shell(c) {
            if k - first > MAX_SHELLS {
                // A very sparse grid: a linear scan is cheaper than walking empty shells.
                return self
                    .scan(points, p, keep, 1)
                    .pop()
                    .map(|(j, d2)| (j, d2.sqrt()));
            }
            self.for_each_in_shell(c, k, |j| {
                if !keep(j) {
                    return;
                }
                let d2 = dist2(points[j], p);
                if best.is_none_or(|(_, b)| d2 < b) {
                    best = Some((j, d2));
                }
            });
            // Points in shells beyond k are at least k cells away.
            if let Some((_, b)) = best
                && b <= (k as f64 * self.cell_m).powi(2)
            {
                break;
            }
        }
        best.map(|(j, d2)| (j, d2.sqrt()))
    }

    /// The `k` points nearest to `p`, nearest first, as `(index, distance²)`.
    pub fn k_nearest<P: Coords>(&self, points: &[P], p: P, k: usize) -> Vec<(usize, f64)> {
        let mut found: Vec<(usize, f64)> = Vec::new();
        if self.order.is_empty() || k == 0 {
            return found;
        }
        let c = cell_of(p.xyz(), self.inv_cell);
        let first = self.min_shell(c);
        for s in first..=self.max_shell(c) {
            if s - first > MAX_SHELLS {
                return self.scan(points, p, |_| true, k);
            }
            self.for_each_in_shell(c, s, |j| found.push((j, dist2(points[j], p))));
            if found.len() >= k {
                // Linear-time selection of the k-th distance; sorting every shell made widening
                // queries quadratic.
                found.select_nth_unstable_by(k - 1, by_distance);
                found.truncate(k);
                if found[k - 1].1 <= (s as f64 * self.cell_m).powi(2) {
                    break;
                }
            }
        }
        found.sort_unstable_by(by_distance);
        found.truncate(k);
        found
    }

    /// The `k` nearest kept points by a linear scan, nearest first, as `(index, distance²)`.
    fn scan<P: Coords>(
        &self,
        points: &[P],
        p: P,
        mut keep: impl FnMut(usize) -> bool,
        k: usize,
    ) -> Vec<(usize, f64)> {
        let mut all: Vec<(usize, f64)> = self
            .order
            .iter()
            .map(|&j| j as usize)
            .filter(|&j| keep(j))
            .map(|j| (j, dist2(points[j], p)))
            .collect();
        if all.len() > k && k > 0 {
            all.select_nth_unstable_by(k - 1, by_distance);
            all.truncate(k);
        }
        all.sort_unstable_by(by_distance);
        all.truncate(k);
        all
    }

    fn max_shell(&self, c: [i64; 3]) -> i64 {
        (0..3)
            .map(|a| (c[a] - self.lo[a]).abs().max((self.hi[a] - c[a]).abs()))
            .max()
            .unwrap_or(0)
    }

    fn for_each_in_shell(&self, c: [i64; 3], k: i64, mut f: impl FnMut(usize)) {
        // Only cells inside the occupied range can hold points; clip the shell to it.
        let (x0, x1) = ((c[0] - k).max(self.lo[0]), (c[0] + k).min(self.hi[0]));
        let (y0, y1) = ((c[1] - k).max(self.lo[1]), (c[1] + k).min(self.hi[1]));
        let (z0, z1) = ((c[2] - k).max(self.lo[2]), (c[2] + k).min(self.hi[2]));
        for x in x0..=x1 {
            for y in y0..=y1 {
                let edge = (x - c[0]).abs() == k || (y - c[1]).abs() == k;
                let mut visit = |z: i64| {
                    for &j in self.cell([x, y, z]) {
                        f(j as usize);
                    }
                };
                if edge {
                    (z0..=z1).for_each(&mut visit);
                } else {
                    // Inside the shell's x-y square only the two z caps belong to the shell.
                    for z in [c[2] - k, c[2] + k] {
                        if (z0..=z1).contains(&z) {
                            visit(z);
                        }
                    }
                }
            }
        }
    }

    /// The first shell around cell `c` that can touch the occupied range.
    fn min_shell(&self, c: [i64; 3]) -> i64 {
        (0..3)
            .map(|a| (self.lo[a] - c[a]).max(c[a] - self.hi[a]).max(0))
            .max()
            .unwrap_or(0)
    }
}

/// Shells a query walks before falling back to a linear scan; keeps far or sparse queries
/// bounded by O(N) instead of the number of empty cells.
const MAX_SHELLS: i64 = 48;

fn by_distance(a: &(usize, f64), b: &(usize, f64)) -> std::cmp::Ordering {
    a.1.total_cmp(&b.1).then(a.0.cmp(&b.0))
}

/// Cell coordinates are clamped to ±2⁴⁰ so that differences of them never overflow; points
/// farther out share the boundary cells, which only adds candidates that the exact distance
/// tests reject.
const MAX_CELL: f64 = (1u64 << 40) as f64;

fn cell_of(p: [f64; 3], inv_cell: f64) -> [i64; 3] {
    p.map(|x| (x * inv_cell).floor().clamp(-MAX_CELL, MAX_CELL) as i64)
}

/// The squared distance between two points.
#[inline]
pub fn dist2<P: Coords>(a: P, b: P) -> f64 {
    let (a, b) = (a.xyz(), b.xyz());
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// For each point, the distance to its nearest other point (infinite for a lone point).
pub fn nearest_neighbour_distances<P: Coords>(points: &[P], cell_m: f64) -> Vec<f64> {
    let grid = Grid::new(points, cell_m);
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            grid.nearest(points, *p, Some(i))
                .map_or(f64::INFINITY, |(_, d)| d)
        })
        .collect()
}

/// The smallest pairwise distance among `points` and the pair, via the grid (infinite below two
/// points). `cell_m` should be near the expected spacing.
pub fn min_pair_distance<P: Coords>(points: &[P], cell_m: f64) -> (f64, Option<(usize, usize)>) {
    let grid = Grid::new(points, cell_m);
    let mut best = (f64::INFINITY, None);
    for (i, p) in points.iter().enumerate() {
        if let Some((j, d)) = grid.nearest(points, *p, Some(i))
            && d < best.0
        {
            best = (d, Some((i.min(j), i.max(j))));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_and_non_finite_points_neither_panic_nor_hang() {
        let pts = vec![
            [0.0, 0.0, 0.0],
            [1e102, -1e300, 0.0],
            [f64::NAN, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [f64::INFINITY, 0.0, 0.0],
        ];
        let g = Grid::new(&pts, 0.3);
        assert_eq!(g.nearest(&pts, pts[0], Some(0)), Some((3, 0.5)));
        let mut seen = Vec::new();
        g.for_each_within(&pts, [0.0; 3], 10.0, |j, _| seen.push(j));
        seen.sort_unstable();
        assert_eq!(seen, [0, 3]);
        let far = g.nearest(&pts, [1e102, -1e300, 0.0], None);
        assert_eq!(far.map(|(j, _)| j), Some(1));
        let (d, _) = min_pair_distance(&pts, 0.3);
        assert_eq!(d, 0.5);
    }
    use crate::rng::Rng;

    fn cloud(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut r = Rng::new(seed);
        (0..n)
            .map(|_| [r.range(-3.0, 3.0), r.range(-3.0, 3.0), r.range(0.0, 2.0)])
            .collect()
    }

    #[test]
    fn within_matches_brute_force() {
        let pts = cloud(500, 1);
        let grid = Grid::new(&pts, 0.4);
        for q in cloud(30, 2) {
            let mut got = Vec::new();
            grid.for_each_within(&pts, q, 0.7, |j, _| got.push(j));
            got.sort();
            let want: Vec<usize> = (0..pts.len())
                .filter(|&j| dist2(pts[j], q) <= 0.49)
                .collect();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn nearest_matches_brute_force() {
        let pts = cloud(300, 3);
        let grid = Grid::new(&pts, 0.25);
        for (i, q) in pts.iter().enumerate().take(50) {
            let (j, d) = grid.nearest(&pts, *q, Some(i)).unwrap();
            let want = (0..pts.len())
                .filter(|&k| k != i)
                .map(|k| dist2(pts[k], *q).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!((d - want).abs() < 1e-12, "{i}: {d} vs {want}");
            assert_ne!(i, j);
        }
        // A query far outside the cloud still finds the nearest point.
        let far = [40.0, 0.0, 1.0];
        let (_, d) = grid.nearest(&pts, far, None).unwrap();
        let want = pts
            .iter()
            .map(|p| dist2(*p, far).sqrt())
            .fold(f64::INFINITY, f64::min);
        assert!((d - want).abs() < 1e-12);
    }

    #[test]
    fn k_nearest_and_filtered_nearest_match_brute_force() {
        let pts = cloud(400, 5);
        let grid = Grid::new(&pts, 0.3);
        for q in cloud(20, 6) {
            let got = grid.k_nearest(&pts, q, 12);
            let mut all: Vec<(usize, f64)> =
                (0..pts.len()).map(|j| (j, dist2(pts[j], q))).collect();
            all.sort_by(|a, b| a.1.total_cmp(&b.1));
            assert_eq!(got, all[..12].to_vec());
            let even = grid.nearest_where(&pts, q, |j| j % 2 == 0).unwrap();
            let want = all.iter().find(|(j, _)| j % 2 == 0).unwrap();
            assert_eq!(even.0, want.0);
        }
    }

    #[test]
    fn sparse_point_sets_use_the_hashed_cells_correctly() {
        // Spread so wide that the direct table would be huge: the hash map path.
        let pts: Vec<[f64; 3]> = cloud(300, 8)
            .iter()
            .map(|p| [p[0] * 300.0, p[1] * 300.0, p[2]])
            .collect();
        let grid = Grid::new(&pts, 0.5);
        assert!(grid.dense.is_empty());
        for (i, q) in pts.iter().enumerate().take(20) {
            let (_, d) = grid.nearest(&pts, *q, Some(i)).unwrap();
            let want = (0..pts.len())
                .filter(|&k| k != i)
                .map(|k| dist2(pts[k], *q).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!((d - want).abs() < 1e-9);
        }
        let mut got = Vec::new();
        grid.for_each_within(&pts, pts[0], 40.0, |j, _| got.push(j));
        got.sort();
        let want: Vec<usize> = (0..pts.len())
            .filter(|&j| dist2(pts[j], pts[0]) <= 1600.0)
            .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn huge_coordinates_stay_fast_and_correct() {
        let pts = vec![[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1e15, 0.0, 0.0]];
        let grid = Grid::new(&pts, 0.1);
        assert_eq!(grid.nearest(&pts, pts[2], Some(2)).map(|x| x.0), Some(1));
        assert_eq!(grid.k_nearest(&pts, pts[2], 2).len(), 2);
        assert_eq!(min_pair_distance(&pts, 0.1).0, 0.5);
    }

    #[test]
    fn non_finite_points_are_ignored() {
        let pts = vec![[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let (d, pair) = min_pair_distance(&pts, 0.5);
        assert_eq!(d, 1.0);
        assert_eq!(pair, Some((0, 2)));
    }
}
