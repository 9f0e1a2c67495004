#[path = "jit_shapes.rs"]
mod shapes;
#[test]
fn dump() {
    let o =
        flock_compiler::jit::compile_object(&shapes::csg(), "x86_64-unknown-linux-gnu").unwrap();
    std::fs::write("/tmp/csg.o", o).unwrap();
    let o =
        flock_compiler::jit::compile_object(&shapes::sphere(), "x86_64-unknown-linux-gnu").unwrap();
    std::fs::write("/tmp/sphere.o", o).unwrap();
}
