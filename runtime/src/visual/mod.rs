//! Seeing a shape or a flight: triangle meshes ([`mesh`]) and, with the cargo feature
//! `pictures`, rendered pictures of shapes and flights (`picture`).

pub mod mesh;
#[cfg(feature = "pictures")]
pub mod picture;
