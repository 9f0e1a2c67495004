//! Flock's built-in single-stroke font for writing text in the sky.
//!
//! Every printable ASCII character (`' '..='~'`, 0x20..=0x7E) has a [`Glyph`]: a handful of
//! straight-line polylines plus an advance width. The design is original to Flock (it is not
//! derived from the Hershey fonts or any other font data), and it is drawn for a swarm rather
//! than a screen:
//!
//! * **Straight segments only.** Strokes are later turned into capsules (segments with a
//!   radius), so curves such as `O`, `S`, `0`-`9`, `a`, `e` and `g` are polygons of roughly
//!   4-12 segments per curve: enough to read, few enough to keep distance queries cheap.
//! * **Open, simple forms.** Glyphs stay legible with a thick pen (radius around 0.06) and when
//!   sampled by only a few dozen drones; there are no overlapping duplicate segments.
//! * **Dots are tiny segments.** The dots of `i`, `j`, `!`, `?`, `.`, `:` and `;` are segments
//!   of length 0.02, never single points, so every polyline has at least two points.
//!
//! # Coordinates
//!
//! All values are in *cap-height units*: the baseline is `y = 0`, capitals and digits span
//! `y` in `[0, 1]`, the x-height is 0.6, ascenders reach 1.0 and descenders go down to -0.3.
//! Each glyph's strokes lie within `x` in `[0, advance]` (side bearings are included in the
//! advance), so a line of text is laid out by adding each glyph's `advance` to the pen
//! position; successive lines are [`LINE_HEIGHT`] apart.
//!
//! The table holds 578 segments in total, at most 20 in a single glyph.
//!
//! ```ignore
//! let mut pen_x = 0.0;
//! for c in "HELLO".chars() {
//!     let g = font::glyph(c).unwrap();
//!     for stroke in g.strokes {
//!         for pair in stroke.windows(2) {
//!             let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
//!             // capsule from (pen_x + x0, y0) to (pen_x + x1, y1)
//!         }
//!     }
//!     pen_x += g.advance;
//! }
//! ```

/// One glyph: polylines (each a slice of points) and the advance width, in cap-height units.
///
/// Points are `(x, y)` with the baseline at `y = 0` and the cap height at `y = 1`; the glyph's
/// origin is its left edge on the baseline. Consecutive points of a polyline form one straight
/// segment each. A glyph with no strokes (the space) is just an advance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glyph {
    /// Horizontal distance from this glyph's origin to the next glyph's origin.
    pub advance: f32,
    /// The pen strokes: each inner slice is a polyline of at least two points.
    pub strokes: &'static [&'static [(f32, f32)]],
}

impl Glyph {
    /// Number of straight segments in this glyph (sum over strokes of points minus one).
    pub fn segment_count(&self) -> usize {
        self.strokes.iter().map(|s| s.len().saturating_sub(1)).sum()
    }
}

/// Line height (baseline to baseline) in cap-height units.
///
/// 1.5 leaves a clear gap between a descender (-0.3) on one line and a cap or bracket (up to
/// 1.05) on the next, even with a pen radius of 0.06.
pub const LINE_HEIGHT: f32 = 1.5;

/// The first character with a glyph (space, 0x20).
pub const FIRST_CHAR: char = ' ';

/// The last character with a glyph (tilde, 0x7E).
pub const LAST_CHAR: char = '~';

/// The glyph for `c`, or `None` for characters outside printable ASCII.
pub fn glyph(c: char) -> Option<&'static Glyph> {
    let index = (c as u32).checked_sub(FIRST_CHAR as u32)?;
    GLYPHS.get(index as usize)
}

/// Glyphs for 0x20..=0x7E, indexed by `code - 0x20`.
#[rustfmt::skip]
static GLYPHS: [Glyph; 95] = [
    // 0x20 space (0 segments)
    Glyph { advance: 0.5, strokes: &[] },
    // 0x21 ! (2 segments)
    Glyph { advance: 0.3, strokes: &[
        &[(0.15, 1.0), (0.15, 0.28)],
        &[(0.15, 0.0), (0.15, 0.02)],
    ] },
    // 0x22 " (2 segments)
    Glyph { advance: 0.4, strokes: &[
        &[(0.12, 1.0), (0.12, 0.75)],
        &[(0.28, 1.0), (0.28, 0.75)],
    ] },
    // 0x23 # (4 segments)
    Glyph { advance: 0.82, strokes: &[
        &[(0.34, 0.9), (0.24, 0.1)],
        &[(0.58, 0.9), (0.48, 0.1)],
        &[(0.12, 0.66), (0.7, 0.66)],
        &[(0.12, 0.34), (0.7, 0.34)],
    ] },
    // 0x24 $ (13 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.611, 0.761), (0.503, 0.886), (0.326, 0.917), (0.171, 0.836), (0.12, 0.687),
          (0.2, 0.548), (0.369, 0.492), (0.538, 0.438), (0.618, 0.304), (0.567, 0.161),
          (0.412, 0.083), (0.235, 0.112), (0.128, 0.233)],
        &[(0.369, 1.02), (0.369, -0.02)],
    ] },
    // 0x25 % (13 segments)
    Glyph { advance: 0.8, strokes: &[
        &[(0.12, 0.0), (0.68, 1.0)],
        &[(0.22, 0.98), (0.133, 0.91), (0.133, 0.77), (0.22, 0.7), (0.307, 0.77), (0.307, 0.91),
          (0.22, 0.98)],
        &[(0.58, 0.3), (0.493, 0.23), (0.493, 0.09), (0.58, 0.02), (0.667, 0.09), (0.667, 0.23),
          (0.58, 0.3)],
    ] },
    // 0x26 & (13 segments)
    Glyph { advance: 0.8, strokes: &[
        &[(0.68, 0.0), (0.24, 0.6), (0.21, 0.78), (0.28, 0.93), (0.4, 0.97), (0.5, 0.88),
          (0.49, 0.73), (0.2, 0.46), (0.12, 0.28), (0.15, 0.1), (0.26, 0.01), (0.42, 0.0),
          (0.56, 0.1), (0.68, 0.32)],
    ] },
    // 0x27 apostrophe (1 segment)
    Glyph { advance: 0.3, strokes: &[
        &[(0.15, 1.0), (0.15, 0.75)],
    ] },
    // 0x28 ( (6 segments)
    Glyph { advance: 0.43, strokes: &[
        &[(0.308, 0.993), (0.209, 0.855), (0.143, 0.647), (0.12, 0.4), (0.143, 0.153),
          (0.209, -0.055), (0.308, -0.193)],
    ] },
    // 0x29 ) (6 segments)
    Glyph { advance: 0.43, strokes: &[
        &[(0.12, 0.993), (0.219, 0.855), (0.284, 0.647), (0.308, 0.4), (0.284, 0.153),
          (0.219, -0.055), (0.12, -0.193)],
    ] },
    // 0x2a * (3 segments)
    Glyph { advance: 0.62, strokes: &[
        &[(0.31, 0.94), (0.31, 0.5)],
        &[(0.12, 0.83), (0.5, 0.61)],
        &[(0.12, 0.61), (0.5, 0.83)],
    ] },
    // 0x2b + (2 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 0.4), (0.62, 0.4)],
        &[(0.37, 0.15), (0.37, 0.65)],
    ] },
    // 0x2c , (2 segments)
    Glyph { advance: 0.3, strokes: &[
        &[(0.18, 0.06), (0.18, 0.0), (0.12, -0.14)],
    ] },
    // 0x2d - (1 segment)
    Glyph { advance: 0.58, strokes: &[
        &[(0.12, 0.4), (0.46, 0.4)],
    ] },
    // 0x2e . (1 segment)
    Glyph { advance: 0.3, strokes: &[
        &[(0.15, 0.0), (0.15, 0.02)],
    ] },
    // 0x2f / (1 segment)
    Glyph { advance: 0.7, strokes: &[
        &[(0.12, -0.05), (0.58, 1.0)],
    ] },
    // 0x30 0 (12 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.37, 1.0), (0.255, 0.933), (0.171, 0.75), (0.14, 0.5), (0.171, 0.25), (0.255, 0.067),
          (0.37, 0.0), (0.485, 0.067), (0.569, 0.25), (0.6, 0.5), (0.569, 0.75), (0.485, 0.933),
          (0.37, 1.0)],
    ] },
    // 0x31 1 (3 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.19, 0.78), (0.37, 1.0), (0.37, 0.0)],
        &[(0.17, 0.0), (0.57, 0.0)],
    ] },
    // 0x32 2 (8 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.144, 0.829), (0.224, 0.946), (0.349, 0.999), (0.481, 0.971), (0.578, 0.87),
          (0.61, 0.729), (0.567, 0.591), (0.12, 0.0), (0.62, 0.0)],
    ] },
    // 0x33 3 (12 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.164, 0.885), (0.279, 0.986), (0.43, 0.986), (0.545, 0.885), (0.571, 0.73),
          (0.496, 0.594), (0.295, 0.54), (0.522, 0.477), (0.611, 0.317), (0.58, 0.135),
          (0.443, 0.016), (0.266, 0.016), (0.129, 0.135)],
    ] },
    // 0x34 4 (3 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.49, 0.0), (0.49, 1.0), (0.11, 0.3), (0.63, 0.3)],
    ] },
    // 0x35 5 (9 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.575, 1.0), (0.175, 1.0), (0.145, 0.56), (0.355, 0.64), (0.522, 0.565),
          (0.611, 0.376), (0.58, 0.16), (0.443, 0.019), (0.266, 0.019), (0.129, 0.16)],
    ] },
    // 0x36 6 (14 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.516, 0.985), (0.359, 0.897), (0.231, 0.741), (0.149, 0.534), (0.12, 0.3),
          (0.168, 0.124), (0.293, 0.015), (0.447, 0.015), (0.572, 0.124), (0.62, 0.3),
          (0.572, 0.476), (0.447, 0.585), (0.293, 0.585), (0.168, 0.476), (0.12, 0.3)],
    ] },
    // 0x37 7 (2 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 1.0), (0.62, 1.0), (0.28, 0.0)],
    ] },
    // 0x38 8 (18 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.37, 0.54), (0.518, 0.607), (0.58, 0.77), (0.518, 0.933), (0.37, 1.0), (0.222, 0.933),
          (0.16, 0.77), (0.222, 0.607), (0.37, 0.54)],
        &[(0.37, 0.54), (0.223, 0.488), (0.132, 0.353), (0.132, 0.187), (0.223, 0.052),
          (0.37, 0.0), (0.517, 0.052), (0.608, 0.187), (0.608, 0.353), (0.517, 0.488),
          (0.37, 0.54)],
    ] },
    // 0x39 9 (14 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.224, 0.015), (0.381, 0.103), (0.509, 0.259), (0.591, 0.466), (0.62, 0.7),
          (0.572, 0.876), (0.447, 0.985), (0.293, 0.985), (0.168, 0.876), (0.12, 0.7),
          (0.168, 0.524), (0.293, 0.415), (0.447, 0.415), (0.572, 0.524), (0.62, 0.7)],
    ] },
    // 0x3a : (2 segments)
    Glyph { advance: 0.3, strokes: &[
        &[(0.15, 0.45), (0.15, 0.47)],
        &[(0.15, 0.0), (0.15, 0.02)],
    ] },
    // 0x3b ; (3 segments)
    Glyph { advance: 0.3, strokes: &[
        &[(0.18, 0.45), (0.18, 0.47)],
        &[(0.18, 0.06), (0.18, 0.0), (0.12, -0.14)],
    ] },
    // 0x3c < (2 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.56, 0.72), (0.12, 0.4), (0.56, 0.08)],
    ] },
    // 0x3d = (2 segments)
    Glyph { advance: 0.7, strokes: &[
        &[(0.12, 0.52), (0.58, 0.52)],
        &[(0.12, 0.28), (0.58, 0.28)],
    ] },
    // 0x3e > (2 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.72), (0.56, 0.4), (0.12, 0.08)],
    ] },
    // 0x3f ? (8 segments)
    Glyph { advance: 0.66, strokes: &[
        &[(0.12, 0.835), (0.23, 0.958), (0.395, 0.969), (0.521, 0.863), (0.538, 0.699),
          (0.437, 0.569), (0.327, 0.45), (0.327, 0.3)],
        &[(0.327, 0.0), (0.327, 0.02)],
    ] },
    // 0x40 @ (20 segments)
    Glyph { advance: 1.0, strokes: &[
        &[(0.585, 0.591), (0.479, 0.65), (0.373, 0.591), (0.329, 0.45), (0.373, 0.309),
          (0.479, 0.25), (0.585, 0.309)],
        &[(0.629, 0.66), (0.629, 0.32), (0.699, 0.25), (0.799, 0.3), (0.87, 0.554),
          (0.786, 0.777), (0.631, 0.919), (0.443, 0.945), (0.269, 0.848), (0.152, 0.653),
          (0.12, 0.408), (0.182, 0.173), (0.323, 0.007), (0.507, -0.05), (0.689, 0.017)],
    ] },
    // 0x41 A (3 segments)
    Glyph { advance: 0.78, strokes: &[
        &[(0.12, 0.0), (0.39, 1.0), (0.66, 0.0)],
        &[(0.21, 0.33), (0.57, 0.33)],
    ] },
    // 0x42 B (14 segments)
    Glyph { advance: 0.76, strokes: &[
        &[(0.12, 0.54), (0.4, 0.54), (0.523, 0.584), (0.6, 0.699), (0.6, 0.841), (0.523, 0.956),
          (0.4, 1.0), (0.12, 1.0), (0.12, 0.0), (0.4, 0.0), (0.547, 0.052), (0.638, 0.187),
          (0.638, 0.353), (0.547, 0.488), (0.4, 0.54)],
    ] },
    // 0x43 C (9 segments)
    Glyph { advance: 0.75, strokes: &[
        &[(0.622, 0.821), (0.493, 0.973), (0.338, 0.989), (0.2, 0.864), (0.12, 0.634),
          (0.12, 0.366), (0.2, 0.136), (0.338, 0.011), (0.493, 0.027), (0.622, 0.179)],
    ] },
    // 0x44 D (10 segments)
    Glyph { advance: 0.78, strokes: &[
        &[(0.32, 0.0), (0.12, 0.0), (0.12, 1.0), (0.32, 1.0), (0.468, 0.95), (0.586, 0.812),
          (0.651, 0.611), (0.651, 0.389), (0.586, 0.188), (0.468, 0.05), (0.32, 0.0)],
    ] },
    // 0x45 E (4 segments)
    Glyph { advance: 0.7, strokes: &[
        &[(0.58, 1.0), (0.12, 1.0), (0.12, 0.0), (0.58, 0.0)],
        &[(0.12, 0.52), (0.48, 0.52)],
    ] },
    // 0x46 F (3 segments)
    Glyph { advance: 0.7, strokes: &[
        &[(0.58, 1.0), (0.12, 1.0), (0.12, 0.0)],
        &[(0.12, 0.52), (0.48, 0.52)],
    ] },
    // 0x47 G (12 segments)
    Glyph { advance: 0.82, strokes: &[
        &[(0.625, 0.821), (0.5, 0.971), (0.348, 0.991), (0.211, 0.874), (0.127, 0.655),
          (0.12, 0.392), (0.191, 0.159), (0.321, 0.021), (0.473, 0.015), (0.606, 0.143),
          (0.683, 0.371), (0.693, 0.44), (0.453, 0.44)],
    ] },
    // 0x48 H (3 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 0.0), (0.12, 1.0)],
        &[(0.62, 0.0), (0.62, 1.0)],
        &[(0.12, 0.52), (0.62, 0.52)],
    ] },
    // 0x49 I (3 segments)
    Glyph { advance: 0.54, strokes: &[
        &[(0.27, 0.0), (0.27, 1.0)],
        &[(0.12, 1.0), (0.42, 1.0)],
        &[(0.12, 0.0), (0.42, 0.0)],
    ] },
    // 0x4a J (8 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.56, 1.0), (0.56, 0.28), (0.531, 0.14), (0.45, 0.038), (0.34, 0.0), (0.23, 0.038),
          (0.149, 0.14), (0.12, 0.28), (0.12, 0.36)],
    ] },
    // 0x4b K (3 segments)
    Glyph { advance: 0.76, strokes: &[
        &[(0.12, 0.0), (0.12, 1.0)],
        &[(0.62, 1.0), (0.12, 0.4)],
        &[(0.29, 0.6), (0.64, 0.0)],
    ] },
    // 0x4c L (2 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 1.0), (0.12, 0.0), (0.56, 0.0)],
    ] },
    // 0x4d M (4 segments)
    Glyph { advance: 0.86, strokes: &[
        &[(0.12, 0.0), (0.12, 1.0), (0.43, 0.3), (0.74, 1.0), (0.74, 0.0)],
    ] },
    // 0x4e N (3 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 0.0), (0.12, 1.0), (0.62, 0.0), (0.62, 1.0)],
    ] },
    // 0x4f O (12 segments)
    Glyph { advance: 0.84, strokes: &[
        &[(0.42, 1.0), (0.27, 0.933), (0.16, 0.75), (0.12, 0.5), (0.16, 0.25), (0.27, 0.067),
          (0.42, 0.0), (0.57, 0.067), (0.68, 0.25), (0.72, 0.5), (0.68, 0.75), (0.57, 0.933),
          (0.42, 1.0)],
    ] },
    // 0x50 P (9 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 0.0), (0.12, 1.0), (0.38, 1.0), (0.5, 0.968), (0.588, 0.88), (0.62, 0.76),
          (0.588, 0.64), (0.5, 0.552), (0.38, 0.52), (0.12, 0.52)],
    ] },
    // 0x51 Q (13 segments)
    Glyph { advance: 0.86, strokes: &[
        &[(0.42, 1.0), (0.27, 0.933), (0.16, 0.75), (0.12, 0.5), (0.16, 0.25), (0.27, 0.067),
          (0.42, 0.0), (0.57, 0.067), (0.68, 0.25), (0.72, 0.5), (0.68, 0.75), (0.57, 0.933),
          (0.42, 1.0)],
        &[(0.48, 0.22), (0.74, -0.08)],
    ] },
    // 0x52 R (10 segments)
    Glyph { advance: 0.76, strokes: &[
        &[(0.12, 0.0), (0.12, 1.0), (0.38, 1.0), (0.5, 0.968), (0.588, 0.88), (0.62, 0.76),
          (0.588, 0.64), (0.5, 0.552), (0.38, 0.52), (0.12, 0.52)],
        &[(0.36, 0.52), (0.64, 0.0)],
    ] },
    // 0x53 S (12 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.611, 0.811), (0.503, 0.96), (0.326, 0.996), (0.171, 0.9), (0.12, 0.723),
          (0.2, 0.557), (0.369, 0.49), (0.538, 0.426), (0.618, 0.266), (0.567, 0.096),
          (0.412, 0.004), (0.235, 0.038), (0.128, 0.182)],
    ] },
    // 0x54 T (2 segments)
    Glyph { advance: 0.76, strokes: &[
        &[(0.12, 1.0), (0.64, 1.0)],
        &[(0.38, 1.0), (0.38, 0.0)],
    ] },
    // 0x55 U (8 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 1.0), (0.12, 0.3), (0.153, 0.15), (0.245, 0.04), (0.37, 0.0), (0.495, 0.04),
          (0.587, 0.15), (0.62, 0.3), (0.62, 1.0)],
    ] },
    // 0x56 V (2 segments)
    Glyph { advance: 0.76, strokes: &[
        &[(0.12, 1.0), (0.38, 0.0), (0.64, 1.0)],
    ] },
    // 0x57 W (4 segments)
    Glyph { advance: 0.96, strokes: &[
        &[(0.12, 1.0), (0.3, 0.0), (0.48, 0.72), (0.66, 0.0), (0.84, 1.0)],
    ] },
    // 0x58 X (2 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 1.0), (0.62, 0.0)],
        &[(0.62, 1.0), (0.12, 0.0)],
    ] },
    // 0x59 Y (3 segments)
    Glyph { advance: 0.76, strokes: &[
        &[(0.12, 1.0), (0.38, 0.48), (0.64, 1.0)],
        &[(0.38, 0.48), (0.38, 0.0)],
    ] },
    // 0x5a Z (3 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 1.0), (0.62, 1.0), (0.12, 0.0), (0.62, 0.0)],
    ] },
    // 0x5b [ (3 segments)
    Glyph { advance: 0.48, strokes: &[
        &[(0.36, 1.0), (0.12, 1.0), (0.12, -0.2), (0.36, -0.2)],
    ] },
    // 0x5c backslash (1 segment)
    Glyph { advance: 0.7, strokes: &[
        &[(0.12, 1.0), (0.58, -0.05)],
    ] },
    // 0x5d ] (3 segments)
    Glyph { advance: 0.48, strokes: &[
        &[(0.12, 1.0), (0.36, 1.0), (0.36, -0.2), (0.12, -0.2)],
    ] },
    // 0x5e ^ (2 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.66), (0.34, 1.0), (0.56, 0.66)],
    ] },
    // 0x5f _ (1 segment)
    Glyph { advance: 0.8, strokes: &[
        &[(0.12, -0.12), (0.68, -0.12)],
    ] },
    // 0x60 ` (1 segment)
    Glyph { advance: 0.36, strokes: &[
        &[(0.12, 1.0), (0.24, 0.82)],
    ] },
    // 0x61 a (9 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.518, 0.476), (0.408, 0.585), (0.272, 0.585), (0.162, 0.476), (0.12, 0.3),
          (0.162, 0.124), (0.272, 0.015), (0.408, 0.015), (0.518, 0.124)],
        &[(0.56, 0.6), (0.56, 0.0)],
    ] },
    // 0x62 b (10 segments)
    Glyph { advance: 0.69, strokes: &[
        &[(0.12, 1.0), (0.12, 0.0)],
        &[(0.142, 0.427), (0.233, 0.558), (0.366, 0.599), (0.493, 0.535), (0.57, 0.389),
          (0.57, 0.211), (0.493, 0.065), (0.366, 0.001), (0.233, 0.042), (0.142, 0.173)],
    ] },
    // 0x63 c (8 segments)
    Glyph { advance: 0.62, strokes: &[
        &[(0.496, 0.512), (0.383, 0.594), (0.256, 0.577), (0.157, 0.467), (0.12, 0.3),
          (0.157, 0.133), (0.256, 0.023), (0.383, 0.006), (0.496, 0.088)],
    ] },
    // 0x64 d (10 segments)
    Glyph { advance: 0.69, strokes: &[
        &[(0.57, 1.0), (0.57, 0.0)],
        &[(0.548, 0.427), (0.457, 0.558), (0.324, 0.599), (0.197, 0.535), (0.12, 0.389),
          (0.12, 0.211), (0.197, 0.065), (0.324, 0.001), (0.457, 0.042), (0.548, 0.173)],
    ] },
    // 0x65 e (10 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.3), (0.56, 0.3), (0.52, 0.472), (0.415, 0.582), (0.283, 0.59), (0.171, 0.493),
          (0.121, 0.326), (0.149, 0.15), (0.247, 0.028), (0.378, 0.005), (0.496, 0.088)],
    ] },
    // 0x66 f (6 segments)
    Glyph { advance: 0.66, strokes: &[
        &[(0.532, 0.862), (0.47, 0.956), (0.376, 0.977), (0.293, 0.916), (0.26, 0.8), (0.26, 0.0)],
        &[(0.12, 0.6), (0.46, 0.6)],
    ] },
    // 0x67 g (14 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.518, 0.476), (0.408, 0.585), (0.272, 0.585), (0.162, 0.476), (0.12, 0.3),
          (0.162, 0.124), (0.272, 0.015), (0.408, 0.015), (0.518, 0.124)],
        &[(0.56, 0.6), (0.56, -0.1), (0.528, -0.206), (0.442, -0.28), (0.328, -0.299),
          (0.221, -0.258), (0.153, -0.168)],
    ] },
    // 0x68 h (8 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 1.0), (0.12, 0.0)],
        &[(0.12, 0.38), (0.149, 0.49), (0.23, 0.571), (0.34, 0.6), (0.45, 0.571), (0.531, 0.49),
          (0.56, 0.38), (0.56, 0.0)],
    ] },
    // 0x69 i (2 segments)
    Glyph { advance: 0.3, strokes: &[
        &[(0.15, 0.0), (0.15, 0.6)],
        &[(0.15, 0.8), (0.15, 0.82)],
    ] },
    // 0x6a j (6 segments)
    Glyph { advance: 0.51, strokes: &[
        &[(0.381, 0.6), (0.381, -0.12), (0.352, -0.23), (0.277, -0.294), (0.188, -0.286),
          (0.12, -0.21)],
        &[(0.381, 0.8), (0.381, 0.82)],
    ] },
    // 0x6b k (3 segments)
    Glyph { advance: 0.66, strokes: &[
        &[(0.12, 1.0), (0.12, 0.0)],
        &[(0.52, 0.6), (0.12, 0.24)],
        &[(0.26, 0.36), (0.54, 0.0)],
    ] },
    // 0x6c l (2 segments)
    Glyph { advance: 0.34, strokes: &[
        &[(0.12, 1.0), (0.12, 0.1), (0.22, 0.0)],
    ] },
    // 0x6d m (11 segments)
    Glyph { advance: 0.84, strokes: &[
        &[(0.12, 0.0), (0.12, 0.6)],
        &[(0.12, 0.44), (0.164, 0.553), (0.27, 0.6), (0.376, 0.553), (0.42, 0.44), (0.42, 0.0)],
        &[(0.42, 0.44), (0.464, 0.553), (0.57, 0.6), (0.676, 0.553), (0.72, 0.44), (0.72, 0.0)],
    ] },
    // 0x6e n (8 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.0), (0.12, 0.6)],
        &[(0.12, 0.38), (0.149, 0.49), (0.23, 0.571), (0.34, 0.6), (0.45, 0.571), (0.531, 0.49),
          (0.56, 0.38), (0.56, 0.0)],
    ] },
    // 0x6f o (10 segments)
    Glyph { advance: 0.7, strokes: &[
        &[(0.348, 0.6), (0.207, 0.543), (0.12, 0.393), (0.12, 0.207), (0.207, 0.057),
          (0.348, 0.0), (0.489, 0.057), (0.577, 0.207), (0.577, 0.393), (0.489, 0.543),
          (0.348, 0.6)],
    ] },
    // 0x70 p (10 segments)
    Glyph { advance: 0.69, strokes: &[
        &[(0.12, 0.6), (0.12, -0.3)],
        &[(0.142, 0.427), (0.233, 0.558), (0.366, 0.599), (0.493, 0.535), (0.57, 0.389),
          (0.57, 0.211), (0.493, 0.065), (0.366, 0.001), (0.233, 0.042), (0.142, 0.173)],
    ] },
    // 0x71 q (10 segments)
    Glyph { advance: 0.69, strokes: &[
        &[(0.57, 0.6), (0.57, -0.3)],
        &[(0.548, 0.427), (0.457, 0.558), (0.324, 0.599), (0.197, 0.535), (0.12, 0.389),
          (0.12, 0.211), (0.197, 0.065), (0.324, 0.001), (0.457, 0.042), (0.548, 0.173)],
    ] },
    // 0x72 r (5 segments)
    Glyph { advance: 0.61, strokes: &[
        &[(0.12, 0.0), (0.12, 0.6)],
        &[(0.12, 0.34), (0.154, 0.48), (0.247, 0.576), (0.369, 0.598), (0.481, 0.539)],
    ] },
    // 0x73 s (10 segments)
    Glyph { advance: 0.62, strokes: &[
        &[(0.489, 0.487), (0.383, 0.587), (0.22, 0.583), (0.12, 0.479), (0.158, 0.351),
          (0.306, 0.294), (0.454, 0.24), (0.492, 0.116), (0.392, 0.016), (0.229, 0.013),
          (0.122, 0.109)],
    ] },
    // 0x74 t (5 segments)
    Glyph { advance: 0.58, strokes: &[
        &[(0.24, 0.9), (0.24, 0.12), (0.286, 0.028), (0.393, 0.002), (0.46, 0.02)],
        &[(0.12, 0.6), (0.42, 0.6)],
    ] },
    // 0x75 u (8 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.6), (0.12, 0.22), (0.149, 0.11), (0.23, 0.029), (0.34, 0.0), (0.45, 0.029),
          (0.531, 0.11), (0.56, 0.22)],
        &[(0.56, 0.6), (0.56, 0.0)],
    ] },
    // 0x76 v (2 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.6), (0.34, 0.0), (0.56, 0.6)],
    ] },
    // 0x77 w (4 segments)
    Glyph { advance: 0.84, strokes: &[
        &[(0.12, 0.6), (0.27, 0.0), (0.42, 0.45), (0.57, 0.0), (0.72, 0.6)],
    ] },
    // 0x78 x (2 segments)
    Glyph { advance: 0.66, strokes: &[
        &[(0.12, 0.6), (0.54, 0.0)],
        &[(0.54, 0.6), (0.12, 0.0)],
    ] },
    // 0x79 y (4 segments)
    Glyph { advance: 0.68, strokes: &[
        &[(0.12, 0.6), (0.335, 0.0)],
        &[(0.56, 0.6), (0.26, -0.2), (0.2, -0.27), (0.12, -0.3)],
    ] },
    // 0x7a z (3 segments)
    Glyph { advance: 0.66, strokes: &[
        &[(0.12, 0.6), (0.54, 0.6), (0.12, 0.0), (0.54, 0.0)],
    ] },
    // 0x7b { (8 segments)
    Glyph { advance: 0.5, strokes: &[
        &[(0.38, 1.0), (0.27, 0.96), (0.24, 0.86), (0.24, 0.5), (0.12, 0.4), (0.24, 0.3),
          (0.24, -0.06), (0.27, -0.16), (0.38, -0.2)],
    ] },
    // 0x7c | (1 segment)
    Glyph { advance: 0.3, strokes: &[
        &[(0.15, 1.05), (0.15, -0.25)],
    ] },
    // 0x7d } (8 segments)
    Glyph { advance: 0.5, strokes: &[
        &[(0.12, 1.0), (0.23, 0.96), (0.26, 0.86), (0.26, 0.5), (0.38, 0.4), (0.26, 0.3),
          (0.26, -0.06), (0.23, -0.16), (0.12, -0.2)],
    ] },
    // 0x7e ~ (5 segments)
    Glyph { advance: 0.74, strokes: &[
        &[(0.12, 0.36), (0.2, 0.45), (0.3, 0.47), (0.44, 0.37), (0.54, 0.35), (0.62, 0.44)],
    ] },
];

#[cfg(test)]
mod tests {
    use super::*;

    fn printable() -> impl Iterator<Item = char> {
        (0x20u8..=0x7E).map(char::from)
    }

    #[test]
    fn every_printable_ascii_char_has_a_glyph() {
        for c in printable() {
            assert!(glyph(c).is_some(), "missing glyph for {c:?}");
        }
    }

    #[test]
    fn characters_outside_printable_ascii_have_no_glyph() {
        for c in [
            '\0', '\t', '\n', '\r', '\u{1f}', '\u{7f}', '\u{80}', 'é', 'λ', '✈', '🚁',
        ] {
            assert!(glyph(c).is_none(), "unexpected glyph for {c:?}");
        }
    }

    #[test]
    fn points_lie_within_the_cell() {
        for c in printable() {
            let g = glyph(c).unwrap();
            assert!(
                g.advance > 0.0 && g.advance <= 1.2,
                "{c:?}: advance {}",
                g.advance
            );
            for stroke in g.strokes {
                for &(x, y) in *stroke {
                    assert!(x.is_finite() && y.is_finite(), "{c:?}: non-finite point");
                    assert!(
                        (0.0..=g.advance).contains(&x),
                        "{c:?}: x {x} outside [0, {}]",
                        g.advance
                    );
                    assert!(
                        (-0.35..=1.05).contains(&y),
                        "{c:?}: y {y} outside [-0.35, 1.05]"
                    );
                }
            }
        }
    }

    #[test]
    fn no_zero_length_segments_and_no_degenerate_polylines() {
        for c in printable() {
            for (i, stroke) in glyph(c).unwrap().strokes.iter().enumerate() {
                assert!(
                    stroke.len() >= 2,
                    "{c:?}: stroke {i} has {} point(s)",
                    stroke.len()
                );
                for pair in stroke.windows(2) {
                    let (dx, dy) = (pair[1].0 - pair[0].0, pair[1].1 - pair[0].1);
                    let len = (dx * dx + dy * dy).sqrt();
                    assert!(
                        len >= 0.015,
                        "{c:?}: stroke {i} has a segment of length {len}"
                    );
                }
            }
        }
    }

    #[test]
    fn no_duplicate_segments() {
        for c in printable() {
            let mut seen: Vec<((f32, f32), (f32, f32))> = Vec::new();
            for stroke in glyph(c).unwrap().strokes {
                for pair in stroke.windows(2) {
                    let (a, b) = (pair[0], pair[1]);
                    assert!(
                        !seen
                            .iter()
                            .any(|&(p, q)| (p, q) == (a, b) || (p, q) == (b, a)),
                        "{c:?}: segment {a:?}-{b:?} drawn twice"
                    );
                    seen.push((a, b));
                }
            }
        }
    }

    /// True if segments `a`-`b` and `c`-`d` are collinear and share a stretch of positive length.
    fn collinear_overlap(a: (f32, f32), b: (f32, f32), c: (f32, f32), d: (f32, f32)) -> bool {
        let (ux, uy) = (b.0 - a.0, b.1 - a.1);
        let len = (ux * ux + uy * uy).sqrt();
        let off = |p: (f32, f32)| ((p.0 - a.0) * uy - (p.1 - a.1) * ux).abs() / len;
        if off(c) > 1e-3 || off(d) > 1e-3 {
            return false;
        }
        let along = |p: (f32, f32)| ((p.0 - a.0) * ux + (p.1 - a.1) * uy) / len;
        let (tc, td) = (along(c), along(d));
        tc.max(td).min(len) - tc.min(td).max(0.0) > 1e-3
    }

    #[test]
    fn no_overlapping_segments() {
        for c in printable() {
            let segs: Vec<_> = glyph(c)
                .unwrap()
                .strokes
                .iter()
                .flat_map(|s| s.windows(2).map(|w| (w[0], w[1])))
                .collect();
            for (i, &(a, b)) in segs.iter().enumerate() {
                for &(p, q) in &segs[i + 1..] {
                    assert!(
                        !collinear_overlap(a, b, p, q),
                        "{c:?}: {a:?}-{b:?} overlaps {p:?}-{q:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn space_has_no_strokes_but_an_advance() {
        let g = glyph(' ').unwrap();
        assert!(g.strokes.is_empty());
        assert_eq!(g.segment_count(), 0);
        assert!(g.advance > 0.3);
    }

    #[test]
    fn every_visible_char_has_strokes() {
        for c in printable().filter(|&c| c != ' ') {
            assert!(
                glyph(c).unwrap().segment_count() > 0,
                "{c:?} has no strokes"
            );
        }
    }

    #[test]
    fn dots_are_tiny_segments() {
        for c in ['.', 'i', 'j', '!', '?', ':'] {
            let g = glyph(c).unwrap();
            let shortest = g
                .strokes
                .iter()
                .map(|s| {
                    let (dx, dy) = (s[s.len() - 1].0 - s[0].0, s[s.len() - 1].1 - s[0].1);
                    (dx * dx + dy * dy).sqrt()
                })
                .fold(f32::INFINITY, f32::min);
            assert!(
                (0.015..=0.03).contains(&shortest),
                "{c:?}: shortest stroke {shortest}"
            );
        }
    }

    #[test]
    fn metrics_are_consistent() {
        // Capitals reach the cap height and sit on the baseline.
        for c in 'A'..='Z' {
            let g = glyph(c).unwrap();
            let ys = g.strokes.iter().flat_map(|s| s.iter().map(|p| p.1));
            let top = ys.clone().fold(f32::NEG_INFINITY, f32::max);
            let bottom = ys.fold(f32::INFINITY, f32::min);
            assert!((0.95..=1.0).contains(&top), "{c:?}: top {top}");
            assert!(bottom <= 0.05, "{c:?}: bottom {bottom}");
        }
        // Descenders go below the baseline.
        for c in ['g', 'j', 'p', 'q', 'y'] {
            let g = glyph(c).unwrap();
            let bottom = g
                .strokes
                .iter()
                .flat_map(|s| s.iter().map(|p| p.1))
                .fold(f32::INFINITY, f32::min);
            assert!(bottom < -0.2, "{c:?}: bottom {bottom}");
        }
        // Narrow and wide glyphs.
        let adv = |c| glyph(c).unwrap().advance;
        assert!(adv('i') < adv('n') && adv('l') < adv('n') && adv('.') < adv('n'));
        assert!(adv('M') > adv('N') && adv('W') > adv('V'));
        const { assert!(LINE_HEIGHT >= 1.4) };
    }

    #[test]
    fn lowercase_differs_from_uppercase() {
        for (lower, upper) in ('a'..='z').zip('A'..='Z') {
            assert_ne!(
                glyph(lower).unwrap(),
                glyph(upper).unwrap(),
                "{lower:?} equals {upper:?}"
            );
        }
    }

    #[test]
    fn segment_budget() {
        let counts: Vec<usize> = printable()
            .map(|c| glyph(c).unwrap().segment_count())
            .collect();
        assert!(
            counts.iter().all(|&n| n <= 24),
            "a glyph has too many segments"
        );
        assert!(counts.iter().sum::<usize>() < 1200);
    }
}
