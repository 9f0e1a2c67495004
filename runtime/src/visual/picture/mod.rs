//! Pictures: shaded renders of a shape, the GIF and PNG of a flight, terminal previews and
//! cross-sections — one renderer behind all of them (the cargo feature `pictures`).
//!
//! - [`camera`][]: the one [`Camera`] and its [`View`]s (orbit, front, side, top, iso), with the
//!   automatic choice of a face-on view for flat shapes ([`View::auto`]).
//! - [`raytrace`][]: sphere tracing and shading; a shape in daylight, or at night as a faint
//!   ghost under glowing drones, or drones alone over a floor.
//! - [`flight`][]: a flight's pictures, from its event stream: [`flight::Film`] keeps frames as
//!   ticks arrive; the GIF and the PNG come from the same [`flight::PictureOptions`] (size,
//!   camera, caption).
//! - [`caption`][]: a line of text in a band at the bottom of a picture.
//! - [`slice`][]: cross-sections.
//! - [`encode`][]: PNG and GIF encoding into any `Write`.
//!
//! ```
//! use flock_runtime::field::{Aabb, Sphere};
//! use flock_runtime::visual::picture::{self, RenderOptions, View};
//!
//! let ball = Sphere::new([0.0, 0.0, 1.0], 1.0 );
//! let bounds = Aabb::new([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]);
//! let options = RenderOptions { width: 64, height: 48, view: View::Front, ..Default::default() };
//! let img = picture::render(&ball, bounds, &options);
//! let mut png = Vec::new();
//! picture::write_png(&img, &mut png).unwrap();
//! assert!(png.starts_with(b"\x89PNG"));
//! ```

mod camera;
mod caption;
mod encode;
pub mod flight;
mod raytrace;
mod slice;

pub use camera::{Camera, View};
pub use encode::{GifWriter, write_png};
/// The picture type every renderer returns (the `image` crate's RGB image).
pub use image::RgbImage;
pub use raytrace::{RenderOptions, render, render_ascii, render_from};
pub use slice::{Axis, slice_ascii, slice_image};

/// The largest picture side the renderers draw; larger requests are clamped.
pub const MAX_SIZE: u32 = 16_384;

/// Why a picture could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// PNG encoding failed.
    #[error("cannot encode the PNG: {0}")]
    Png(#[from] image::ImageError),
    /// GIF encoding failed (writing included).
    #[error("cannot encode the GIF: {0}")]
    Gif(#[from] gif::EncodingError),
    /// Writing the picture failed.
    #[error("cannot write the picture: {0}")]
    Io(#[from] std::io::Error),
    /// There was nothing to draw.
    #[error("the flight has no frames to draw")]
    Empty,
    /// A GIF side is stored in 16 bits.
    #[error("a GIF is at most 65535 pixels on a side, not {width}x{height}")]
    TooLarge {
        /// The width asked for.
        width: u32,
        /// The height asked for.
        height: u32,
    },
}

/// A picture size `WIDTHxHEIGHT` that could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SizeError {
    /// Not two numbers around an `x`.
    #[error("`{0}` is not a size: expected `WIDTHxHEIGHT` in pixels, e.g. `640x480`")]
    Syntax(String),
    /// A side out of range.
    #[error("`{text}`: width and height must each be between {min} and {max} pixels")]
    Range {
        /// What was given.
        text: String,
        /// The smallest side allowed.
        min: u32,
        /// The largest side allowed.
        max: u32,
    },
}

/// Reads `WIDTHxHEIGHT` (`640x480`), each side within `min..=max` pixels.
pub fn parse_size(text: &str, min: u32, max: u32) -> Result<(u32, u32), SizeError> {
    let syntax = || SizeError::Syntax(text.to_string());
    let (w, h) = text.trim().split_once(['x', 'X']).ok_or_else(syntax)?;
    let w: u32 = w.trim().parse().map_err(|_| syntax())?;
    let h: u32 = h.trim().parse().map_err(|_| syntax())?;
    if !(min..=max).contains(&w) || !(min..=max).contains(&h) {
        return Err(SizeError::Range {
            text: text.to_string(),
            min,
            max,
        });
    }
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_say_why() {
        assert_eq!(parse_size("640x480", 8, 8192), Ok((640, 480)));
        assert_eq!(parse_size(" 32X24 ", 8, 8192), Ok((32, 24)));
        for bad in ["640", "640x", "x480", "axb", "-1x5", "640x480x2"] {
            assert!(
                matches!(parse_size(bad, 8, 8192), Err(SizeError::Syntax(_))),
                "{bad}"
            );
        }
        let e = parse_size("4x4000", 8, 2048).unwrap_err();
        assert!(matches!(e, SizeError::Range { .. }));
        assert!(e.to_string().contains("between 8 and 2048"), "{e}");
    }
}
