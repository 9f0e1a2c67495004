//! A caption: one line of text in a darkened band along the bottom of a picture.
//!
//! The glyphs are the public-domain 8 x 8 bitmap font of the `font8x8` crate (ASCII and
//! Latin-1), scaled by whole pixels so they stay crisp in a GIF's palette: 2x at 640 x 480.
//! A caption needs a legible label, not typography; an outline font would bring a rasteriser
//! and a font file for the same job.

use font8x8::legacy::{BASIC_LEGACY, LATIN_LEGACY};

use super::RgbImage;

/// The glyph scale for a picture `height` pixels high: 1 below 480 pixels, 2 from 480 (so
/// 640 x 480 gets 16-pixel letters), 3 from 720.
pub fn scale_for(height: u32) -> u32 {
    (height / 240).clamp(1, 8)
}

/// The caption band's height in pixels for a picture `height` pixels high (0 if the picture is
/// too small to hold one).
pub fn band_height(height: u32) -> u32 {
    let band = 8 * scale_for(height) + 2 * pad(height);
    if band * 3 > height { 0 } else { band }
}

fn pad(height: u32) -> u32 {
    2 * scale_for(height) + 1
}

fn glyph(c: char) -> [u8; 8] {
    let code = c as usize;
    match code {
        0x20..=0x7e => BASIC_LEGACY[code],
        0xa0..=0xff => LATIN_LEGACY[code - 0xa0],
        _ => BASIC_LEGACY[usize::from(b'?')],
    }
}

/// Draws `text` on a darkened band at the bottom of `img`, left-aligned; what does not fit is
/// cut off. Does nothing on a picture too small for a band.
pub fn draw(img: &mut RgbImage, text: &str) {
    let (w, h) = img.dimensions();
    let band = band_height(h);
    if band == 0 || w == 0 {
        return;
    }
    let (scale, pad) = (scale_for(h), pad(h));
    for y in h - band..h {
        for x in 0..w {
            let p = img.get_pixel_mut(x, y);
            p.0 = p.0.map(|c| (u16::from(c) * 2 / 5) as u8);
        }
    }
    let top = h - band + pad;
    let mut left = pad + scale;
    for c in text.chars() {
        if left + 8 * scale > w {
            break;
        }
        let rows = glyph(c);
        for (gy, bits) in rows.iter().enumerate() {
            for gx in 0..8u32 {
                if bits & (1 << gx) == 0 {
                    continue;
                }
                for sy in 0..scale {
                    for sx in 0..scale {
                        let (x, y) = (left + gx * scale + sx, top + gy as u32 * scale + sy);
                        // A one-pixel shadow below and right keeps letters legible on a glow.
                        if x + 1 < w && y + 1 < h {
                            img.put_pixel(x + 1, y + 1, image::Rgb([0, 0, 0]));
                        }
                        img.put_pixel(x, y, image::Rgb([236, 236, 242]));
                    }
                }
            }
        }
        left += 8 * scale;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn the_caption_is_drawn_in_its_band_only() {
        let blank = RgbImage::from_pixel(640, 480, Rgb([30, 40, 90]));
        let mut img = blank.clone();
        draw(&mut img, "hello  t = 12.5 s");
        let band = band_height(480);
        assert_eq!(band, 16 + 10);
        for y in 0..480 {
            let changed = (0..640).any(|x| img.get_pixel(x, y) != blank.get_pixel(x, y));
            assert_eq!(changed, y >= 480 - band, "row {y}");
        }
        // Text is bright; the band behind it is darkened.
        let bright = (480 - band..480)
            .flat_map(|y| (0..640).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0[0] > 200)
            .count();
        assert!(bright > 100, "{bright}");
        assert_eq!(img.get_pixel(639, 479).0, [12, 16, 36]);
        // Other captions give other pixels.
        let mut other = blank.clone();
        draw(&mut other, "torus  t = 3.0 s");
        assert_ne!(img, other);
    }

    #[test]
    fn tiny_pictures_and_odd_text_do_not_panic() {
        let mut tiny = RgbImage::new(8, 8);
        draw(&mut tiny, "anything");
        assert_eq!(tiny, RgbImage::new(8, 8));
        let mut img = RgbImage::new(64, 48);
        draw(
            &mut img,
            "ünïcødé → 雪 and a line far too long to fit in sixty-four pixels",
        );
    }
}
