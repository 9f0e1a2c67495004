//! FlockGPT's four-step point distributor, reproduced faithfully as the baseline to beat.
//!
//! FlockGPT's `point_distributor.py` (Lykov et al., 2024) does, with scipy and sklearn:
//!
//! 1. 1000 uniform random points in the shape's bounds;
//! 2. L-BFGS-B (maxiter 10000) on `Σ|f(p)|`, which pulls every point onto the surface;
//! 3. k-means to N centres;
//! 4. L-BFGS-B (maxiter 100) on `C = 100 Σ|f(p_i)| − 0.5 Σ_i min_j |p_i − p_j| − 0.5 V(P)`,
//!    `V` the volume of the convex hull of the points.
//!
//! Here both optimisations are argmin's L-BFGS (memory 10, as scipy's) with a More-Thuente line
//! search, and every gradient is analytic instead of scipy's finite differences: `sign(f) ∇f`
//! from the field's compiled gradient, the nearest-neighbour term differentiated through both
//! ends of every nearest pair, and the hull volume differentiated face by face
//! ([`hull_volume_and_gradient`]). The cost is not smooth (`|f|` has a kink on the surface,
//! `min` and the hull switch neighbours), exactly as in FlockGPT, so the line search sometimes
//! ends early; every run keeps the best point set it evaluated, which is what is returned
//! whatever argmin reports.
//!
//! Two deliberate departures, both documented where they happen: step 2 runs one small L-BFGS
//! per point instead of one over all 3000 coordinates (the objective is a sum of per-point
//! terms, so the minimisers are the same, and the points no longer share one step length); and
//! for `n > 1000` the cloud holds `n` points, since k-means cannot make more centres than it has
//! points (sklearn raises an error there).

use super::{kmeans, shape_size_m, valid_bounds};
use crate::field::{Aabb, Field};
use crate::grid::{Grid, dist2};
use crate::rng::Rng;
use argmin::core::{CostFunction, Error, Executor, Gradient};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;

/// FlockGPT's random cloud size.
const CLOUD: usize = 1000;
/// FlockGPT's iteration limit for the projection.
const PROJECT_ITERS: u64 = 10_000;
/// FlockGPT's iteration limit for the final optimisation.
const FINAL_ITERS: u64 = 100;
/// The weight of `Σ|f|` in the final cost.
const W_SDF: f64 = 100.0;
/// The weight of `Σ nearest-neighbour distance` (negative: spreading is rewarded).
const W_DIST: f64 = -0.5;
/// The weight of the hull volume (negative: a larger hull is rewarded).
const W_VOL: f64 = -0.5;
/// scipy's L-BFGS-B memory (`maxcor`).
const MEMORY: usize = 10;
/// scipy's L-BFGS-B `ftol`, used as argmin's cost tolerance (scaled by the cost's magnitude
/// for the final stage, as scipy's test is relative).
const FTOL: f64 = 2.220446049250313e-9;
/// scipy's L-BFGS-B `gtol`.
const GTOL: f64 = 1e-5;

/// FlockGPT's distribution pipeline: 1000 random points in `bounds`, each projected onto the
/// surface by L-BFGS on `|f|`, k-means (k-means++ seeding) to `n` centres, then L-BFGS (100
/// iterations) on `100 Σ|f| − 0.5 Σ nn-distance − 0.5 V(hull)`. See the module documentation.
///
/// Deterministic for a given `seed`. Returns exactly `n` points, or none if `n` is zero or the
/// bounds are not finite. Never panics: non-finite field values end an optimisation early with
/// the best points found so far.
pub fn paper(field: &dyn Field, bounds: &Aabb, n: usize, seed: u64) -> Vec<Point3<f64>> {
    if n == 0 || !valid_bounds(bounds) {
        return Vec::new();
    }
    let size = shape_size_m(bounds);
    let mut r = Rng::new(seed);
    let starts = random_cloud(bounds, CLOUD.max(n), &mut r);
    let cloud = project_cloud(field, &starts);
    let centres = kmeans(&cloud, n, &mut r, 50);
    refine(field, &centres, size)
}

/// Step 1: `n` points uniformly at random in `bounds`.
fn random_cloud(bounds: &Aabb, n: usize, r: &mut Rng) -> Vec<Point3<f64>> {
    (0..n)
        .map(|_| {
            Point3::from(Vector3::from_fn(|a, _| {
                r.range(bounds.min[a], bounds.max[a])
            }))
        })
        .collect()
}

/// Step 2: every point of `starts` moved to (near) the surface by L-BFGS on `|f|`.
///
/// FlockGPT minimises `Σ|f|` over all points at once. The sum separates, so its minimisers are
/// the per-point minimisers; optimising each point on its own gives the same answer without
/// one point's kink on the surface cutting every other point's step short, and runs in
/// parallel. Order is kept, so the result does not depend on the thread count.
fn project_cloud(field: &dyn Field, starts: &[Point3<f64>]) -> Vec<Point3<f64>> {
    starts
        .par_iter()
        .map(|p| {
            let objective = AbsSdf { field };
            let x = lbfgs(
                &objective,
                p.coords.as_slice().to_vec(),
                PROJECT_ITERS,
                FTOL,
            );
            to_points(&x).and_then(|v| v.first().copied()).unwrap_or(*p)
        })
        .collect()
}

/// Step 4: L-BFGS on FlockGPT's combined cost from `start` (the k-means centres).
fn refine(field: &dyn Field, start: &[Point3<f64>], size: f64) -> Vec<Point3<f64>> {
    let objective = Combined { field, size };
    let x0 = flatten(start);
    let tol = objective
        .cost(&x0)
        .map_or(FTOL, |c| FTOL * c.abs().max(1.0));
    let x = lbfgs(&objective, x0, FINAL_ITERS, tol);
    match to_points(&x) {
        Some(points) if points.len() == start.len() => points,
        _ => start.to_vec(),
    }
}

/// A cost with an analytic gradient; `None` where it cannot be evaluated (a non-finite value).
trait Objective {
    fn cost(&self, x: &[f64]) -> Option<f64>;
    fn gradient(&self, x: &[f64]) -> Option<Vec<f64>>;
}

/// The best parameters an optimisation evaluated, kept outside argmin so that an error from the
/// solver still leaves the best point set so far.
struct Best {
    cost: f64,
    x: Vec<f64>,
}

/// An [`Objective`] as an argmin problem, recording every evaluated cost in `best`.
struct Tracked<'a, O> {
    objective: &'a O,
    best: &'a RefCell<Best>,
}

impl<O: Objective> CostFunction for Tracked<'_, O> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, Error> {
        let c = self
            .objective
            .cost(x)
            .ok_or_else(|| Error::msg("the cost is not finite"))?;
        let mut best = self.best.borrow_mut();
        if c < best.cost {
            best.cost = c;
            best.x.clone_from(x);
        }
        Ok(c)
    }
}

impl<O: Objective> Gradient for Tracked<'_, O> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, x: &Vec<f64>) -> Result<Vec<f64>, Error> {
        self.objective
            .gradient(x)
            .ok_or_else(|| Error::msg("the gradient is not finite"))
    }
}

/// Minimises `objective` from `x0` with L-BFGS and a More-Thuente line search for at most
/// `max_iters` iterations; returns the best parameters evaluated (`x0` if none could be).
///
/// The first trial step moves `x` by a distance of 1 (metre), scipy's L-BFGS-B rule
/// (`stp = 1/|d|` on the first iteration); argmin would try the whole gradient, which for
/// FlockGPT's cost (gradients of 100 per point) is a jump of hundreds of metres. argmin has no
/// setting for it, so the problem is solved in scaled coordinates `x = x0 + s y` with
/// `s² = 1/|∇(x0)|`: the first trial `y = −s ∇` is then scipy's, and from the second iteration
/// on L-BFGS rescales itself (`γ = sᵀy / yᵀy`), so the scaling changes nothing else.
fn lbfgs<O: Objective>(objective: &O, x0: Vec<f64>, max_iters: u64, tol_cost: f64) -> Vec<f64> {
    let norm = objective
        .gradient(&x0)
        .map_or(0.0, |g| g.iter().map(|v| v * v).sum::<f64>().sqrt());
    let scale = if norm.is_finite() && norm > 0.0 {
        norm.recip().sqrt()
    } else {
        1.0
    };
    let scaled = Scaled {
        inner: objective,
        origin: &x0,
        scale,
    };
    let best = RefCell::new(Best {
        cost: f64::INFINITY,
        x: vec![0.0; x0.len()],
    });
    let problem = Tracked {
        objective: &scaled,
        best: &best,
    };
    let solver = MoreThuenteLineSearch::new()
        .with_c(1e-4, 0.9)
        .and_then(|ls| LBFGS::new(ls, MEMORY).with_tolerance_grad(GTOL))
        .and_then(|s| s.with_tolerance_cost(tol_cost));
    if let Ok(solver) = solver {
        // An error (a non-finite value, a failed line search) only ends the run early: the
        // best point set so far is in `best` either way.
        let _ = Executor::new(problem, solver)
            .configure(|state| state.param(vec![0.0; x0.len()]).max_iters(max_iters))
            .run();
    }
    scaled.unscale(&best.into_inner().x)
}

/// `inner` in the coordinates `y` of `x = origin + scale · y`.
struct Scaled<'a, O> {
    inner: &'a O,
    origin: &'a [f64],
    scale: f64,
}

impl<O> Scaled<'_, O> {
    fn unscale(&self, y: &[f64]) -> Vec<f64> {
        self.origin
            .iter()
            .zip(y)
            .map(|(o, v)| o + self.scale * v)
            .collect()
    }
}

impl<O: Objective> Objective for Scaled<'_, O> {
    fn cost(&self, y: &[f64]) -> Option<f64> {
        self.inner.cost(&self.unscale(y))
    }

    fn gradient(&self, y: &[f64]) -> Option<Vec<f64>> {
        let mut g = self.inner.gradient(&self.unscale(y))?;
        for v in &mut g {
            *v *= self.scale;
        }
        Some(g)
    }
}

/// `|f(p)|` for a single point `p = x`, with gradient `sign(f) ∇f`.
struct AbsSdf<'a> {
    field: &'a dyn Field,
}

impl Objective for AbsSdf<'_> {
    fn cost(&self, x: &[f64]) -> Option<f64> {
        let p = point(x)?;
        let f = self.field.distance(p);
        f.is_finite().then_some(f.abs())
    }

    fn gradient(&self, x: &[f64]) -> Option<Vec<f64>> {
        let p = point(x)?;
        let (f, g) = self.field.distance_and_gradient(p);
        let s = sign(f)?;
        let out = vec![s * g[0], s * g[1], s * g[2]];
        out.iter().all(|v| v.is_finite()).then_some(out)
    }
}

/// FlockGPT's final cost over all points `x = [x0, y0, z0, x1, ...]`:
/// `W_SDF Σ|f| + W_DIST Σ nn-distance + W_VOL V(hull)`.
struct Combined<'a> {
    field: &'a dyn Field,
    /// The shape's size, for the neighbour grid's cell.
    size: f64,
}

impl Combined<'_> {
    /// Each point's nearest other point and its distance.
    fn nearest(&self, points: &[Point3<f64>]) -> Vec<Option<(usize, f64)>> {
        // A line search may try points very far away, where grid cells would overflow; there a
        // direct scan is used (such trial points are rejected by the search anyway).
        let reach = 1e6 * self.size;
        let near = points
            .iter()
            .flat_map(|p| p.iter())
            .all(|v| v.abs() < reach);
        if near && points.len() > 64 {
            let cell = self.size / (points.len() as f64).sqrt().max(1.0);
            let grid = Grid::new(points, cell);
            return points
                .iter()
                .enumerate()
                .map(|(i, p)| grid.nearest(points, *p, Some(i)))
                .collect();
        }
        (0..points.len())
            .map(|i| {
                let mut best: Option<(usize, f64)> = None;
                for (j, q) in points.iter().enumerate() {
                    let d2 = dist2(points[i], *q);
                    if j != i && best.is_none_or(|(_, b)| d2 < b) {
                        best = Some((j, d2));
                    }
                }
                best.map(|(j, d2)| (j, d2.sqrt()))
            })
            .collect()
    }
}

impl Objective for Combined<'_> {
    fn cost(&self, x: &[f64]) -> Option<f64> {
        let points = to_points(x)?;
        let sdf: Vec<f64> = points.par_iter().map(|p| self.field.distance(*p)).collect();
        let c_sdf: f64 = sdf.iter().map(|f| f.abs()).sum();
        let c_dist: f64 = self
            .nearest(&points)
            .iter()
            .map(|nn| nn.map_or(0.0, |(_, d)| d))
            .sum();
        let (c_vol, _) = hull_volume_and_gradient(&points);
        let c = W_SDF * c_sdf + W_DIST * c_dist + W_VOL * c_vol;
        c.is_finite().then_some(c)
    }

    fn gradient(&self, x: &[f64]) -> Option<Vec<f64>> {
        let points = to_points(x)?;
        let sdf: Vec<(f64, Vector3<f64>)> = points
            .par_iter()
            .map(|p| self.field.distance_and_gradient(*p))
            .collect();
        let mut grad = vec![0.0; x.len()];
        for (i, (f, g)) in sdf.iter().enumerate() {
            let s = W_SDF * sign(*f)?;
            for a in 0..3 {
                grad[3 * i + a] += s * g[a];
            }
        }
        // d/dp of min_j |p_i − p_j| moves both ends of the nearest pair; a coincident pair
        // has no direction and contributes nothing.
        for (i, nn) in self.nearest(&points).iter().enumerate() {
            let Some((j, d)) = *nn else { continue };
            if d.is_nan() || d <= 1e-12 * self.size {
                continue;
            }
            let u = W_DIST * (points[i] - points[j]) / d;
            for a in 0..3 {
                grad[3 * i + a] += u[a];
                grad[3 * j + a] -= u[a];
            }
        }
        let (_, dv) = hull_volume_and_gradient(&points);
        for (i, g) in dv.iter().enumerate() {
            for a in 0..3 {
                grad[3 * i + a] += W_VOL * g[a];
            }
        }
        grad.iter().all(|v| v.is_finite()).then_some(grad)
    }
}

/// The volume of the convex hull of `points` and its gradient with respect to every point.
///
/// The hull comes from parry3d-f64's quickhull (`transformation::try_convex_hull`): dimforge's
/// actively maintained geometry crate, f64 throughout, and its `try_` form reports degenerate
/// input as an error instead of panicking (chull, the other candidate, has seen no release in
/// years). parry returns the hull's vertices as copies of input points, so they are mapped
/// back to input indices by their exact coordinates.
///
/// With outward faces `(a, b, c)`, `V = (1/6) Σ a · (b × c)`, so `∂V/∂a = (1/6) Σ b × c` over
/// the faces around `a` (`(1/3) Σ area · outward normal`); points inside the hull get zero.
/// Coordinates are taken relative to the centroid, which leaves the gradient unchanged (each
/// vertex's fan of faces is closed) and keeps the products accurate far from the origin.
///
/// Fewer than four distinct points, non-finite or coplanar points, or a hull parry cannot
/// build all give volume 0 and gradient 0.
pub(crate) fn hull_volume_and_gradient(points: &[Point3<f64>]) -> (f64, Vec<Vector3<f64>>) {
    let mut grad = vec![Vector3::zeros(); points.len()];
    let finite = points.iter().all(|p| p.iter().all(|v| v.is_finite()));
    if points.len() < 4 || !finite {
        return (0.0, grad);
    }
    let centroid = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64;
    let rel: Vec<Vector3<f64>> = points.iter().map(|p| p.coords - centroid).collect();
    // Exact duplicates are given to parry once (and the gradient to the first copy).
    let key = |x: f64, y: f64, z: f64| [x, y, z].map(f64::to_bits);
    let mut index: HashMap<[u64; 3], usize> = HashMap::with_capacity(rel.len());
    // parry's own vector type (its nalgebra may be another release than the runtime's).
    let mut unique: Vec<parry3d_f64::math::Vector3> = Vec::with_capacity(rel.len());
    for (i, p) in rel.iter().enumerate() {
        if let std::collections::hash_map::Entry::Vacant(e) = index.entry(key(p.x, p.y, p.z)) {
            e.insert(i);
            unique.push(parry3d_f64::math::Vector3::new(p.x, p.y, p.z));
        }
    }
    if unique.len() < 4 {
        return (0.0, grad);
    }
    // parry reports degenerate input as an error; a panic deep inside quickhull on some
    // pathological input is caught too, so that a hull can never bring the pipeline down.
    let hull = std::panic::catch_unwind(|| parry3d_f64::transformation::try_convex_hull(&unique));
    let Ok(Ok((vertices, faces))) = hull else {
        return (0.0, grad);
    };
    let ids: Option<Vec<usize>> = vertices
        .iter()
        .map(|v| index.get(&key(v.x, v.y, v.z)).copied())
        .collect();
    let Some(ids) = ids else {
        return (0.0, grad);
    };
    let corner = |face: &[u32; 3], k: usize| -> Option<usize> {
        ids.get(usize::try_from(face[k]).ok()?).copied()
    };
    let mut volume = 0.0;
    let mut parts: Vec<([usize; 3], [Vector3<f64>; 3])> = Vec::with_capacity(faces.len());
    for face in &faces {
        let (Some(ia), Some(ib), Some(ic)) = (corner(face, 0), corner(face, 1), corner(face, 2))
        else {
            return (0.0, grad);
        };
        let [a, b, c] = [rel[ia], rel[ib], rel[ic]];
        volume += a.dot(&b.cross(&c)) / 6.0;
        parts.push(([ia, ib, ic], [b.cross(&c), c.cross(&a), a.cross(&b)]));
    }
    // A flat set gives a two-sided hull of zero volume; its volume is not differentiable.
    let extent = rel.iter().map(|p| p.amax()).fold(0.0, f64::max);
    if volume.is_nan() || volume.abs() <= 1e-12 * extent.powi(3) {
        return (0.0, grad);
    }
    // parry winds faces counter-clockwise seen from outside; if not, every term flips.
    let s = volume.signum() / 6.0;
    for (ids, crosses) in &parts {
        for k in 0..3 {
            grad[ids[k]] += s * crosses[k];
        }
    }
    (volume.abs(), grad)
}

/// The sign of `f` (0 on the surface, where `|f|` has a kink), `None` if `f` is not finite.
fn sign(f: f64) -> Option<f64> {
    if !f.is_finite() {
        None
    } else if f > 0.0 {
        Some(1.0)
    } else if f < 0.0 {
        Some(-1.0)
    } else {
        Some(0.0)
    }
}

fn point(x: &[f64]) -> Option<Point3<f64>> {
    match x {
        [a, b, c] if a.is_finite() && b.is_finite() && c.is_finite() => {
            Some(Point3::new(*a, *b, *c))
        }
        _ => None,
    }
}

fn to_points(x: &[f64]) -> Option<Vec<Point3<f64>>> {
    let chunks = x.chunks_exact(3);
    if !chunks.remainder().is_empty() {
        return None;
    }
    chunks.map(point).collect()
}

fn flatten(points: &[Point3<f64>]) -> Vec<f64> {
    points.iter().flat_map(|p| p.iter().copied()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Sphere;
    use crate::planning::distribute::tests::cuboid;

    fn sphere() -> (Sphere, Aabb) {
        (
            Sphere::new([0.0, 0.0, 2.0], 1.0),
            Aabb::new([-1.0, -1.0, 1.0], [1.0, 1.0, 3.0]),
        )
    }

    fn max_abs_sdf(field: &dyn Field, points: &[Point3<f64>]) -> f64 {
        points
            .iter()
            .map(|p| field.distance(*p).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn hull_volume_of_a_cube_and_its_gradient() {
        let mut corners = Vec::new();
        for i in 0..8 {
            corners.push(Point3::new(
                (i & 1) as f64,
                ((i >> 1) & 1) as f64,
                ((i >> 2) & 1) as f64 + 5.0,
            ));
        }
        corners.push(Point3::new(0.5, 0.5, 5.5));
        let (v, g) = hull_volume_and_gradient(&corners);
        assert!((v - 1.0).abs() < 1e-12, "{v}");
        assert_eq!(g[8], Vector3::zeros());
    }

    #[test]
    fn hull_volume_gradient_matches_finite_differences() {
        let mut r = Rng::new(7);
        let points: Vec<Point3<f64>> = (0..40)
            .map(|_| Point3::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(1.0, 3.0)))
            .collect();
        let (v, g) = hull_volume_and_gradient(&points);
        assert!(v > 0.5, "{v}");
        let h = 1e-6;
        let mut on_hull = 0;
        for i in 0..points.len() {
            if g[i] != Vector3::zeros() {
                on_hull += 1;
            }
            for a in 0..3 {
                let mut plus = points.clone();
                let mut minus = points.clone();
                plus[i][a] += h;
                minus[i][a] -= h;
                let fd = (hull_volume_and_gradient(&plus).0 - hull_volume_and_gradient(&minus).0)
                    / (2.0 * h);
                assert!(
                    (fd - g[i][a]).abs() < 1e-6,
                    "point {i} axis {a}: analytic {} finite difference {fd}",
                    g[i][a]
                );
            }
        }
        assert!(on_hull >= 4 && on_hull < points.len(), "{on_hull}");
    }

    #[test]
    fn degenerate_hulls_have_no_volume() {
        let flat: Vec<Point3<f64>> = (0..20)
            .map(|i| Point3::new((i % 5) as f64, (i / 5) as f64, 1.0))
            .collect();
        assert_eq!(
            hull_volume_and_gradient(&flat),
            (0.0, vec![Vector3::zeros(); 20])
        );
        let three = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]].map(Point3::from);
        assert_eq!(hull_volume_and_gradient(&three).0, 0.0);
        let same = vec![Point3::new(1.0, 2.0, 3.0); 10];
        assert_eq!(hull_volume_and_gradient(&same).0, 0.0);
        let nan = [[f64::NAN; 3], [0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]].map(Point3::from);
        assert_eq!(hull_volume_and_gradient(&nan).0, 0.0);
    }

    #[test]
    fn paper_combined_gradient_matches_finite_differences() {
        let (s, b) = sphere();
        let mut r = Rng::new(3);
        let points: Vec<Point3<f64>> = (0..20)
            .map(|_| Point3::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(1.0, 3.0)))
            .collect();
        let objective = Combined {
            field: &s,
            size: shape_size_m(&b),
        };
        let x = flatten(&points);
        let g = objective.gradient(&x).unwrap();
        let h = 1e-7;
        for k in 0..x.len() {
            let mut plus = x.clone();
            let mut minus = x.clone();
            plus[k] += h;
            minus[k] -= h;
            let fd = (objective.cost(&plus).unwrap() - objective.cost(&minus).unwrap()) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-4 * (1.0 + fd.abs()),
                "{k}: {fd} {}",
                g[k]
            );
        }
    }

    #[test]
    fn paper_points_are_near_the_surface() {
        let (s, b) = sphere();
        for n in [64, 256] {
            let points = paper(&s, &b, n, 0);
            assert_eq!(points.len(), n);
            let worst = max_abs_sdf(&s, &points);
            // FlockGPT's own result on this sphere is 0.061 m at 64 and 0.19 m at 256; with
            // analytic gradients the worst point is within about 1e-3 m (release flockc, the
            // radius-2 sphere: 2.8e-4 m at 64, 8.1e-4 m at 256; the pawn: 0.0625 m).
            assert!(worst < 2e-3 * shape_size_m(&b), "n {n}: {worst}");
        }
    }

    #[test]
    fn paper_projection_reaches_the_surface() {
        let (s, b) = sphere();
        let mut r = Rng::new(1);
        let starts = random_cloud(&b, 200, &mut r);
        let cloud = project_cloud(&s, &starts);
        assert!(
            max_abs_sdf(&s, &cloud) < 1e-6,
            "{}",
            max_abs_sdf(&s, &cloud)
        );
    }

    #[test]
    fn paper_cost_decreases_from_the_kmeans_start() {
        let (s, b) = sphere();
        let size = shape_size_m(&b);
        let mut r = Rng::new(5);
        let starts = random_cloud(&b, CLOUD, &mut r);
        let cloud = project_cloud(&s, &starts);
        let centres = kmeans(&cloud, 64, &mut r, 50);
        let objective = Combined { field: &s, size };
        let before = objective.cost(&flatten(&centres)).unwrap();
        let after = objective
            .cost(&flatten(&refine(&s, &centres, size)))
            .unwrap();
        assert!(after < before - 1.0, "{before} -> {after}");
    }

    #[test]
    fn paper_same_seed_same_points() {
        let (s, b) = sphere();
        assert_eq!(paper(&s, &b, 40, 9), paper(&s, &b, 40, 9));
        assert_ne!(paper(&s, &b, 40, 9), paper(&s, &b, 40, 10));
    }

    #[test]
    fn paper_odd_inputs_do_not_panic() {
        let (s, b) = sphere();
        assert_eq!(paper(&s, &b, 1, 0).len(), 1);
        assert_eq!(paper(&s, &b, 1100, 0).len(), 1100);
        assert!(paper(&s, &b, 0, 0).is_empty());
        // A flat shape: a 1.5 m square plate 1 mm thick, in bounds of zero thickness.
        let plate = cuboid([0.0, 0.0, 2.0], [0.75, 0.75, 0.0005]);
        let flat = Aabb::new([-0.75, -0.75, 2.0], [0.75, 0.75, 2.0]);
        let points = paper(&plate, &flat, 32, 0);
        assert_eq!(points.len(), 32);
        assert!(points.iter().all(|p| p.iter().all(|v| v.is_finite())));
        // A field that is not finite anywhere, and one with no surface.
        let nan = crate::field::FnField(|_p: Point3<f64>| f64::NAN);
        assert_eq!(paper(&nan, &b, 8, 0).len(), 8);
        let empty = crate::field::FnField(|_p: Point3<f64>| 1.0);
        assert_eq!(paper(&empty, &b, 8, 0).len(), 8);
        let bad = Aabb::new([f64::NAN, 0.0, 0.0], [1.0, 1.0, 1.0]);
        assert!(paper(&s, &bad, 8, 0).is_empty());
    }
}
