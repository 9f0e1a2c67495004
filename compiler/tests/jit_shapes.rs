//! Shapes shared by the JIT tests and benchmarks (included with `#[path]`), with checks of the
//! shapes themselves against closed-form values.
#![allow(dead_code)]

use flock_compiler::ir::{Axis, BinaryOp, Graph, NodeId, Tape, UnaryOp};

/// The three inputs.
pub fn xyz(g: &mut Graph) -> [NodeId; 3] {
    [g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z)]
}

/// A shape that moves: a sphere of radius 0.5 orbiting the z axis at radius 1, one turn per
/// 2π s: `|p - (cos t, sin t, 0)| - 0.5`.
pub fn orbit() -> Tape {
    let mut g = Graph::new();
    let [x, y, z] = xyz(&mut g);
    let t = g.input(Axis::T);
    let (c, s) = (g.unary(UnaryOp::Cos, t), g.unary(UnaryOp::Sin, t));
    let (dx, dy) = (g.binary(BinaryOp::Sub, x, c), g.binary(BinaryOp::Sub, y, s));
    let len = length(&mut g, &[dx, dy, z]);
    let r = g.constant(0.5);
    let d = g.binary(BinaryOp::Sub, len, r);
    g.tape(d)
}

/// `sqrt(a^2 + b^2 (+ c^2))`.
pub fn length(g: &mut Graph, v: &[NodeId]) -> NodeId {
    let mut acc = g.unary(UnaryOp::Square, v[0]);
    for &c in &v[1..] {
        let sq = g.unary(UnaryOp::Square, c);
        acc = g.binary(BinaryOp::Add, acc, sq);
    }
    g.unary(UnaryOp::Sqrt, acc)
}

/// The sphere of radius `r` at the origin.
pub fn sphere_node(g: &mut Graph, r: f64) -> NodeId {
    let p = xyz(g);
    let len = length(g, &p);
    let r = g.constant(r);
    g.binary(BinaryOp::Sub, len, r)
}

/// The exact box of half-size `h`: `q = |p| - h; length(max(q, 0)) + min(max(qx, qy, qz), 0)`.
pub fn box_node(g: &mut Graph, h: f64) -> NodeId {
    let p = xyz(g);
    let h = g.constant(h);
    let zero = g.constant(0.0);
    let q = p.map(|c| {
        let a = g.unary(UnaryOp::Abs, c);
        g.binary(BinaryOp::Sub, a, h)
    });
    let outside: Vec<NodeId> = q
        .iter()
        .map(|&c| g.binary(BinaryOp::Max, c, zero))
        .collect();
    let outside = length(g, &outside);
    let m = g.binary(BinaryOp::Max, q[0], q[1]);
    let m = g.binary(BinaryOp::Max, m, q[2]);
    let inside = g.binary(BinaryOp::Min, m, zero);
    g.binary(BinaryOp::Add, outside, inside)
}

/// The infinite cylinder of radius `r` along `axis`.
pub fn cylinder_node(g: &mut Graph, axis: usize, r: f64) -> NodeId {
    let p = xyz(g);
    let others: Vec<NodeId> = (0..3).filter(|&i| i != axis).map(|i| p[i]).collect();
    let len = length(g, &others);
    let r = g.constant(r);
    g.binary(BinaryOp::Sub, len, r)
}

/// `sqrt(x^2 + y^2 + z^2) - 1`.
pub fn sphere() -> Tape {
    let mut g = Graph::new();
    let s = sphere_node(&mut g, 1.0);
    g.tape(s)
}

/// The exact box of half-size 0.5.
pub fn cube() -> Tape {
    let mut g = Graph::new();
    let b = box_node(&mut g, 0.5);
    g.tape(b)
}

/// The benchmark CSG: `max(box, sphere(1.3))` minus the union of three cylinders of radius 0.5
/// along X, Y and Z, i.e. `max(a, -min(cx, cy, cz))`. The box is the exact box with
/// `q = |p| - 0.5`.
pub fn csg() -> Tape {
    let mut g = Graph::new();
    let b = box_node(&mut g, 0.5);
    let s = sphere_node(&mut g, 1.3);
    let a = g.binary(BinaryOp::Max, b, s);
    let cx = cylinder_node(&mut g, 0, 0.5);
    let cy = cylinder_node(&mut g, 1, 0.5);
    let cz = cylinder_node(&mut g, 2, 0.5);
    let c = g.binary(BinaryOp::Min, cx, cy);
    let c = g.binary(BinaryOp::Min, c, cz);
    let nc = g.unary(UnaryOp::Neg, c);
    let root = g.binary(BinaryOp::Max, a, nc);
    g.tape(root)
}

/// Polynomial smooth union of two spheres (`k = 0.3`), with sqrt, max and min:
/// `h = max(k - |a - b|, 0) / k; min(a, b) - h^2 k / 4`.
pub fn smooth_union() -> Tape {
    let mut g = Graph::new();
    let p = xyz(&mut g);
    let shift = g.constant(0.6);
    let xl = g.binary(BinaryOp::Add, p[0], shift);
    let xr = g.binary(BinaryOp::Sub, p[0], shift);
    let one = g.constant(0.8);
    let la = length(&mut g, &[xl, p[1], p[2]]);
    let a = g.binary(BinaryOp::Sub, la, one);
    let lb = length(&mut g, &[xr, p[1], p[2]]);
    let b = g.binary(BinaryOp::Sub, lb, one);
    let k = g.constant(0.3);
    let zero = g.constant(0.0);
    let d = g.binary(BinaryOp::Sub, a, b);
    let d = g.unary(UnaryOp::Abs, d);
    let h = g.binary(BinaryOp::Sub, k, d);
    let h = g.binary(BinaryOp::Max, h, zero);
    let h = g.binary(BinaryOp::Div, h, k);
    let h2 = g.unary(UnaryOp::Square, h);
    let k4 = g.constant(0.3 / 4.0);
    let corr = g.binary(BinaryOp::Mul, h2, k4);
    let m = g.binary(BinaryOp::Min, a, b);
    let root = g.binary(BinaryOp::Sub, m, corr);
    g.tape(root)
}

/// The benchmark grid: `n^3` points on `[-1.5, 1.5]^3`, as three coordinate arrays.
pub fn grid(n: usize) -> [Vec<f32>; 3] {
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    let step = 3.0 / (n - 1) as f32;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                out[0].push(-1.5 + step * i as f32);
                out[1].push(-1.5 + step * j as f32);
                out[2].push(-1.5 + step * k as f32);
            }
        }
    }
    out
}

#[test]
fn shapes_have_their_closed_forms() {
    assert!((sphere().eval([2.0, 0.0, 0.0]) - 1.0).abs() < 1e-12);
    assert!((cube().eval([1.5, 0.0, 0.0]) - 1.0).abs() < 1e-12);
    assert!((cube().eval([0.0, 0.0, 0.0]) + 0.5).abs() < 1e-12);
    // Inside the box, away from the cylinders: the corner region.
    assert!(csg().eval([0.45, 0.45, 0.45]) < 0.0);
    // On an axis: carved out by the cylinders.
    assert!(csg().eval([0.3, 0.0, 0.0]) > 0.0);
    assert!(smooth_union().eval([0.0, 0.0, 0.0]) < 0.0);
    assert_eq!(
        grid(3)[0],
        vec![-1.5; 9]
            .into_iter()
            .chain(vec![0.0; 9])
            .chain(vec![1.5; 9])
            .collect::<Vec<_>>()
    );
}
