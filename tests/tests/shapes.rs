//! Snapshot tests of every library shape (`stdlib/shapes/*.flock`): bounds, graph and tape
//! size, distances at fixed probe points, mesh statistics and a small ASCII cross-section. A
//! changed snapshot is a reviewed change (`cargo insta review`).

use std::fmt::Write as _;

use flock_compiler::interval::{Bounds, shape_bounds};
use flock_compiler::ir::Tape;
use flock_runtime::mesh::{MeshResolution, mesh};
use flock_runtime::render::{Axis, slice_ascii};
use flock_runtime::{Aabb, Field, Point};

struct TapeField(Tape);

impl Field for TapeField {
    fn distance(&self, p: Point) -> f64 {
        self.0.eval(p)
    }
    fn distance_and_gradient(&self, p: Point) -> (f64, Point) {
        self.0.eval_grad(p)
    }
}

fn describe(name: &str, source: &str) -> String {
    let shape = flock_stdlib::compile(source, name)
        .unwrap_or_else(|d| panic!("{name} does not compile: {d:?}"));
    let mut out = String::new();
    let _ = writeln!(out, "{}", flock_stdlib::shape_description(source));
    let _ = writeln!(
        out,
        "graph: {} nodes; tape: {} instructions",
        shape.graph_nodes,
        shape.tape.len()
    );
    let Bounds::Finite { min, max } =
        shape_bounds(&shape.tape, [-40.0, -40.0, -10.0], [40.0, 40.0, 40.0])
    else {
        panic!("{name}: not bounded");
    };
    let _ = writeln!(
        out,
        "bounds: [{:.1}, {:.1}, {:.1}] to [{:.1}, {:.1}, {:.1}] m",
        min[0], min[1], min[2], max[0], max[1], max[2]
    );
    let field = TapeField(shape.tape);
    let centre = [
        (min[0] + max[0]) / 2.0,
        (min[1] + max[1]) / 2.0,
        (min[2] + max[2]) / 2.0,
    ];
    let probes = [
        centre,
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 2.0],
        [1.0, 0.0, 1.5],
        [0.0, -1.0, 2.5],
        [3.0, 3.0, 3.0],
    ];
    for p in probes {
        let _ = writeln!(
            out,
            "d({:.2}, {:.2}, {:.2}) = {:.5}",
            p[0],
            p[1],
            p[2],
            field.distance(p)
        );
    }
    let bounds = Aabb::new(min, max).expanded(0.05);
    let m = mesh(&field, bounds, MeshResolution::Samples(40_000), None)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(m.is_watertight(), "{name}: the mesh is not watertight");
    assert!(m.volume() > 0.0, "{name}: negative volume");
    let _ = writeln!(
        out,
        "mesh (40k samples): {} triangles, area {:.2} m², volume {:.2} m³, watertight",
        m.triangles.len(),
        m.area(),
        m.volume()
    );
    // Every library shape stands above the floor (lowest point about 0.5 m), centred on the z
    // axis; the mesh's box is tight where the interval bounds are conservative.
    let tight = m.bounds().unwrap_or_else(|| panic!("{name}: empty mesh"));
    let _ = writeln!(
        out,
        "mesh box: [{:.1}, {:.1}, {:.1}] to [{:.1}, {:.1}, {:.1}] m",
        tight.min[0], tight.min[1], tight.min[2], tight.max[0], tight.max[1], tight.max[2]
    );
    assert!(
        (0.35..0.75).contains(&tight.min[2]),
        "{name}: lowest point {:.2} m, not about 0.5 m above the floor",
        tight.min[2]
    );
    let (cx, cy) = (
        (tight.min[0] + tight.max[0]) / 2.0,
        (tight.min[1] + tight.max[1]) / 2.0,
    );
    assert!(
        cx.abs() < 0.7 && cy.abs() < 0.7,
        "{name}: not centred on the z axis ({cx:.2}, {cy:.2})"
    );
    let _ = writeln!(out, "slice z = {:.2}:", centre[2]);
    out.push_str(&slice_ascii(&field, bounds, Axis::Z, centre[2], 36, 14));
    let _ = writeln!(out, "slice y = {:.2}:", centre[1]);
    out.push_str(&slice_ascii(&field, bounds, Axis::Y, centre[1], 36, 18));
    out
}

#[test]
fn library_shapes() {
    assert!(
        flock_stdlib::SHAPES.len() >= 40,
        "the library has {} shapes",
        flock_stdlib::SHAPES.len()
    );
    for (name, source) in flock_stdlib::SHAPES {
        // Every shape is canonically formatted and has the header the library promises.
        let formatted =
            flock_grammar::format_source(source).unwrap_or_else(|| panic!("{name} does not parse"));
        assert_eq!(
            &formatted, source,
            "{name} is not formatted: run `flockc fmt stdlib/shapes/{name}.flock`"
        );
        let mut lines = source.lines();
        assert!(
            lines
                .next()
                .is_some_and(|l| l.starts_with("# ") && l.contains(':')),
            "{name}: first line must be `# Title: description`"
        );
        assert!(
            lines
                .next()
                .is_some_and(|l| l.starts_with("# size:") && l.contains("drones:")),
            "{name}: second line must give size and drones"
        );
        assert!(
            lines.next().is_some_and(|l| l.starts_with("# resize:")),
            "{name}: third line must say how to resize"
        );
        insta::assert_snapshot!(format!("shape_{name}"), describe(name, source));
    }
}
