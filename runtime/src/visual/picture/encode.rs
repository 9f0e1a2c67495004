//! Encoding pictures into any `Write`: PNG ([`write_png`]) and animated GIF ([`GifWriter`]).
//!
//! The caller chooses where the bytes go and how a file is replaced (`flockc` writes through
//! its one output writer); nothing here opens a path.

use std::io::Write;

use color_quant::NeuQuant;

use super::{PictureError, RgbImage};

/// Encodes a picture as a PNG into `w`.
pub fn write_png(img: &RgbImage, w: &mut dyn Write) -> Result<(), PictureError> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    w.write_all(&bytes)?;
    Ok(())
}

/// Colours kept in every GIF palette whatever the frames hold: the caption's text and shadow,
/// and the white core of a drone, which are too few pixels for the quantiser to keep.
const FIXED: [[u8; 3]; 8] = [
    [0, 0, 0],
    [255, 255, 255],
    [236, 236, 242],
    [200, 200, 210],
    [140, 140, 150],
    [70, 70, 80],
    [255, 240, 220],
    [255, 214, 160],
];

/// Bits per channel of the colour-to-palette table.
const LUT_BITS: u32 = 6;

/// An animated GIF written frame by frame into a `Write`, looping forever.
///
/// Every frame shares one palette, learnt once from sample frames (NeuQuant, as the `image`
/// crate uses per frame) plus a few fixed colours; a table from 18-bit colour to the nearest
/// palette entry, filled as colours first appear, then maps each pixel in one lookup. Quantising every frame on its own took most of a
/// flight's GIF time (about 70 % at 320 x 240) and made the sky's colours flicker from frame
/// to frame.
pub struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    palette: Vec<u8>,
    /// Palette index by 18-bit colour, filled as colours appear.
    lut: Vec<u16>,
    width: u16,
    height: u16,
    delay_cs: u16,
    indices: Vec<u8>,
}

impl<W: Write> GifWriter<W> {
    /// A GIF of `width` x `height` frames shown `delay_ms` each, with the palette learnt from
    /// `samples` (any size; typically a few frames of the flight).
    pub fn new(
        out: W,
        width: u32,
        height: u32,
        delay_ms: u32,
        samples: &[&RgbImage],
    ) -> Result<Self, PictureError> {
        let too_large = || PictureError::TooLarge { width, height };
        let w = u16::try_from(width).map_err(|_| too_large())?;
        let h = u16::try_from(height).map_err(|_| too_large())?;
        let (palette, lut) = palette(samples);
        let mut encoder = gif::Encoder::new(out, w, h, &palette)?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        Ok(GifWriter {
            encoder,
            palette,
            lut,
            width: w,
            height: h,
            delay_cs: (delay_ms.div_ceil(10)).clamp(2, u32::from(u16::MAX)) as u16,
            indices: Vec::new(),
        })
    }

    /// Appends one frame; a frame of another size is cropped or padded with black.
    pub fn frame(&mut self, img: &RgbImage) -> Result<(), PictureError> {
        let (w, h) = (usize::from(self.width), usize::from(self.height));
        self.indices.clear();
        self.indices.resize(w * h, 0);
        let (iw, ih) = (img.width() as usize, img.height() as usize);
        let raw = img.as_raw();
        for y in 0..h.min(ih) {
            for x in 0..w.min(iw) {
                let p = &raw[3 * (y * iw + x)..3 * (y * iw + x) + 3];
                let cell = lut_index(p[0], p[1], p[2]);
                if self.lut[cell] == UNKNOWN {
                    self.lut[cell] = nearest(&self.palette, cell);
                }
                self.indices[y * w + x] = self.lut[cell] as u8;
            }
        }
        let frame = gif::Frame {
            width: self.width,
            height: self.height,
            delay: self.delay_cs,
            buffer: std::borrow::Cow::Borrowed(&self.indices),
            ..gif::Frame::default()
        };
        self.encoder.write_frame(&frame)?;
        Ok(())
    }

    /// Writes the GIF's trailer and hands back the writer.
    pub fn finish(self) -> Result<W, PictureError> {
        Ok(self.encoder.into_inner()?)
    }
}

fn lut_index(r: u8, g: u8, b: u8) -> usize {
    let s = 8 - LUT_BITS;
    ((usize::from(r >> s)) << (2 * LUT_BITS))
        | ((usize::from(g >> s)) << LUT_BITS)
        | usize::from(b >> s)
}

/// The palette (RGB triples) and an empty colour-to-index table.
fn palette(samples: &[&RgbImage]) -> (Vec<u8>, Vec<u16>) {
    let learnt = 256 - FIXED.len();
    let mut rgba: Vec<u8> = Vec::new();
    for img in samples {
        for p in img.as_raw().chunks_exact(3) {
            rgba.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
    }
    if rgba.is_empty() {
        rgba.extend_from_slice(&[0, 0, 0, 255]);
    }
    // NeuQuant reads every `factor`th pixel: 10 is its recommended quality for pictures; a
    // small sample is read whole, or the network learns too little of it.
    let factor = (rgba.len() / 4 / 30_000).clamp(1, 10) as i32;
    let nq = NeuQuant::new(factor, learnt, &rgba);
    let mut palette = nq.color_map_rgb();
    palette.truncate(3 * learnt);
    palette.resize(3 * learnt, 0);
    for c in FIXED {
        palette.extend_from_slice(&c);
    }
    (palette, vec![UNKNOWN; 1 << (3 * LUT_BITS)])
}

/// A table entry not looked up yet.
const UNKNOWN: u16 = u16::MAX;

/// The palette index nearest to the centre of the table cell `cell`.
fn nearest(palette: &[u8], cell: usize) -> u16 {
    let mask = (1 << LUT_BITS) - 1;
    let step = 1usize << (8 - LUT_BITS);
    let c = [
        cell >> (2 * LUT_BITS),
        (cell >> LUT_BITS) & mask,
        cell & mask,
    ]
    .map(|v| (v * step + step / 2) as u8);
    palette
        .chunks_exact(3)
        .enumerate()
        .min_by_key(|(_, p)| dist2(p, &c))
        .map_or(0, |(i, _)| i as u16)
}

fn dist2(a: &[u8], b: &[u8; 3]) -> u32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (i32::from(x) - i32::from(y)).unsigned_abs().pow(2))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn png_is_encoded_and_write_errors_come_back() {
        let img = RgbImage::from_pixel(32, 24, Rgb([10, 200, 30]));
        let mut bytes = Vec::new();
        write_png(&img, &mut bytes).unwrap();
        let back = image::load_from_memory(&bytes).unwrap();
        assert_eq!((back.width(), back.height()), (32, 24));
        let mut full = [0u8; 16];
        assert!(matches!(
            write_png(&RgbImage::new(2, 2), &mut &mut full[..]),
            Err(PictureError::Io(_))
        ));
    }

    #[test]
    fn gif_frames_keep_their_size_and_colours() {
        let a = RgbImage::from_fn(40, 30, |x, _| Rgb([(x * 6) as u8, 20, 60]));
        let b = RgbImage::from_pixel(40, 30, Rgb([255, 255, 255]));
        let mut gif = GifWriter::new(Vec::new(), 40, 30, 100, &[&a]).unwrap();
        gif.frame(&a).unwrap();
        gif.frame(&b).unwrap();
        let bytes = gif.finish().unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), 40);
        assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 30);
        let mut d = gif::DecodeOptions::new();
        d.set_color_output(gif::ColorOutput::RGBA);
        let mut d = d.read_info(&bytes[..]).unwrap();
        let mut frames = 0;
        while let Some(f) = d.read_next_frame().unwrap() {
            frames += 1;
            assert_eq!((f.width, f.height, f.delay), (40, 30, 10));
            if frames == 2 {
                // White is a fixed colour, kept though no sample had it.
                assert!(f.buffer.chunks(4).all(|p| p.iter().all(|&c| c >= 250)));
            } else {
                let p = &f.buffer[4 * 20..4 * 20 + 3];
                assert!(p[0].abs_diff(120) < 12 && p[2].abs_diff(60) < 12, "{p:?}");
            }
        }
        assert_eq!(frames, 2);
        assert!(matches!(
            GifWriter::new(Vec::new(), 70_000, 10, 100, &[]),
            Err(PictureError::TooLarge { .. })
        ));
    }
}
