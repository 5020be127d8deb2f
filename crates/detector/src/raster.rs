//! `GreyImage`: a greyscale image of up to 16 bits per pixel, and decoding of 8- and 16-bit
//! greyscale PNG and TIFF from bytes, and of FITS primary images (`fits.rs`).

use std::io::Cursor;

use image::{DynamicImage, ImageFormat, ImageReader};

use crate::DetectorError;

/// The longest side, pixels, that [`GreyImage::decode`] accepts (larger headers are refused
/// before any allocation).
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// The most bytes [`GreyImage::decode`] lets the decoder allocate (128 MiB: a 8192 x 8192
/// 16-bit frame).
pub const MAX_DECODE_BYTES: u64 = 128 * 1024 * 1024;

/// A greyscale image, row-major from the top-left pixel, one `u16` per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyImage {
    width: u32,
    height: u32,
    bit_depth: u32,
    pixels: Vec<u16>,
}

impl GreyImage {
    /// An image of `width x height` pixels, all `value`, declared as `bit_depth` bits deep
    /// (1..=16). Refuses a zero size, a bit depth outside 1..=16, or a value above
    /// `2^bit_depth - 1`.
    pub fn filled(
        width: u32,
        height: u32,
        bit_depth: u32,
        value: u16,
    ) -> Result<Self, DetectorError> {
        let len = (width as usize) * (height as usize);
        Self::from_pixels(width, height, bit_depth, vec![value; len])
    }

    /// Wraps `pixels` (row-major, `width * height` of them, each at most `2^bit_depth - 1`).
    pub fn from_pixels(
        width: u32,
        height: u32,
        bit_depth: u32,
        pixels: Vec<u16>,
    ) -> Result<Self, DetectorError> {
        let bad = |reason: String| DetectorError::BadImage {
            source_name: "<pixels>".to_owned(),
            reason,
        };
        if width == 0 || height == 0 {
            return Err(bad(format!(
                "size {width} x {height}: expected at least 1 x 1 pixels"
            )));
        }
        if !(1..=16).contains(&bit_depth) {
            return Err(bad(format!("bit depth {bit_depth}: expected 1 to 16 bits")));
        }
        if pixels.len() != (width as usize) * (height as usize) {
            return Err(bad(format!(
                "{} pixels for {width} x {height}: expected width * height",
                pixels.len()
            )));
        }
        let max = ((1u32 << bit_depth) - 1) as u16;
        if let Some(i) = pixels.iter().position(|&p| p > max) {
            return Err(bad(format!(
                "pixel {i} = {}: expected at most {max} for {bit_depth} bits",
                pixels[i]
            )));
        }
        Ok(Self {
            width,
            height,
            bit_depth,
            pixels,
        })
    }

    /// Decodes an 8- or 16-bit greyscale PNG or TIFF, or a FITS primary image (recognised by
    /// `SIMPLE  =` at byte 0 or a `.fits`/`.fit`/`.fts` name; 8/16/32/64-bit integer or
    /// 32/64-bit float pixels, `BZERO`/`BSCALE` applied, NaN as background: `fits.rs`);
    /// `source_name` (a file name) is used in errors. Refuses empty input, unknown formats,
    /// truncated or corrupt files, and images that are not single-channel greyscale (colour,
    /// greyscale with alpha, float TIFF).
    pub fn decode(bytes: &[u8], source_name: &str) -> Result<Self, DetectorError> {
        if crate::fits::is_fits(bytes, source_name) {
            return crate::fits::decode(bytes, source_name);
        }
        let bad = |reason: String| DetectorError::BadImage {
            source_name: source_name.to_owned(),
            reason,
        };
        if bytes.is_empty() {
            return Err(bad(
                "the file is empty: expected a PNG or TIFF image".to_owned()
            ));
        }
        let format = image::guess_format(bytes).map_err(|_| {
            bad(
                "not a PNG or TIFF file (unrecognised signature): expected a PNG, TIFF or FITS image"
                    .to_owned(),
            )
        })?;
        if !matches!(format, ImageFormat::Png | ImageFormat::Tiff) {
            return Err(bad(format!(
                "{format:?} image: expected a PNG or TIFF image"
            )));
        }
        let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
        // Refuse what a header claims before allocating it: a frame is at most
        // MAX_IMAGE_SIDE_PX on a side and its decoded buffer at most MAX_DECODE_BYTES (the
        // decoder's own default allowed 512 MiB and any side).
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_IMAGE_SIDE_PX);
        limits.max_image_height = Some(MAX_IMAGE_SIDE_PX);
        limits.max_alloc = Some(MAX_DECODE_BYTES);
        reader.limits(limits);
        let decoded = reader
            .decode()
            .map_err(|e| bad(format!("cannot decode the {format:?} data ({e})")))?;
        let (width, height) = (decoded.width(), decoded.height());
        let (bit_depth, pixels) = match decoded {
            DynamicImage::ImageLuma8(img) => {
                (8, img.into_raw().into_iter().map(u16::from).collect())
            }
            DynamicImage::ImageLuma16(img) => (16, img.into_raw()),
            other => {
                return Err(bad(format!(
                    "pixel type {:?}: expected 8- or 16-bit single-channel greyscale",
                    other.color()
                )));
            }
        };
        Self::from_pixels(width, height, bit_depth, pixels).map_err(|e| match e {
            DetectorError::BadImage { reason, .. } => bad(reason),
            other => other,
        })
    }

    /// Encodes as a 16-bit (or, for `bit_depth <= 8`, 8-bit) greyscale PNG.
    pub fn encode_png(&self) -> Result<Vec<u8>, DetectorError> {
        let mut out = Cursor::new(Vec::new());
        let result = if self.bit_depth <= 8 {
            let data: Vec<u8> = self.pixels.iter().map(|&p| p as u8).collect();
            image::GrayImage::from_raw(self.width, self.height, data)
                .map(|img| img.write_to(&mut out, ImageFormat::Png))
        } else {
            image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
                self.width,
                self.height,
                self.pixels.clone(),
            )
            .map(|img| img.write_to(&mut out, ImageFormat::Png))
        };
        match result {
            Some(Ok(())) => Ok(out.into_inner()),
            Some(Err(e)) => Err(DetectorError::BadImage {
                source_name: "<encode>".to_owned(),
                reason: format!("cannot encode PNG ({e})"),
            }),
            None => Err(DetectorError::BadImage {
                source_name: "<encode>".to_owned(),
                reason: "pixel buffer does not match the size".to_owned(),
            }),
        }
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Bits per pixel the image was declared or decoded with.
    pub fn bit_depth(&self) -> u32 {
        self.bit_depth
    }

    /// The largest value a pixel can take, `2^bit_depth - 1`.
    pub fn max_value(&self) -> u16 {
        ((1u32 << self.bit_depth) - 1) as u16
    }

    /// The pixels, row-major from the top-left.
    pub fn pixels(&self) -> &[u16] {
        &self.pixels
    }

    /// The pixels, mutable (for the renderer).
    pub(crate) fn pixels_mut(&mut self) -> &mut [u16] {
        &mut self.pixels
    }

    /// The pixel in column `x`, row `y`, or `None` off the image.
    pub fn get(&self, x: u32, y: u32) -> Option<u16> {
        (x < self.width && y < self.height)
            .then(|| self.pixels[(y as usize) * (self.width as usize) + x as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(bits: u32) -> GreyImage {
        let max = (1u32 << bits) - 1;
        let pixels = (0..64 * 48u32)
            .map(|i| ((i * 37) % (max + 1)) as u16)
            .collect();
        GreyImage::from_pixels(64, 48, bits, pixels).unwrap()
    }

    #[test]
    fn png_round_trip_8_and_16_bit() {
        for bits in [8, 16] {
            let img = gradient(bits);
            let bytes = img.encode_png().unwrap();
            let back = GreyImage::decode(&bytes, "g.png").unwrap();
            assert_eq!(back, img, "{bits} bits");
        }
    }

    #[test]
    fn tiff_8_and_16_bit() {
        for bits in [8u32, 16] {
            let img = gradient(bits);
            let mut out = Cursor::new(Vec::new());
            if bits == 8 {
                let data: Vec<u8> = img.pixels().iter().map(|&p| p as u8).collect();
                image::GrayImage::from_raw(64, 48, data)
                    .unwrap()
                    .write_to(&mut out, ImageFormat::Tiff)
                    .unwrap();
            } else {
                image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
                    64,
                    48,
                    img.pixels().to_vec(),
                )
                .unwrap()
                .write_to(&mut out, ImageFormat::Tiff)
                .unwrap();
            }
            let bytes = out.into_inner();
            let back = GreyImage::decode(&bytes, "g.tiff").unwrap();
            assert_eq!(back, img, "{bits} bits");
            // A truncated TIFF is refused with the file named.
            let e = GreyImage::decode(&bytes[..bytes.len() / 2], "cut.tiff").unwrap_err();
            let s = e.to_string();
            assert!(s.contains("cut.tiff") && s.contains("decode"), "{s}");
        }
    }

    #[test]
    fn bad_images_are_refused() {
        let e = GreyImage::decode(&[], "empty.png").unwrap_err();
        assert!(e.to_string().contains("empty.png") && e.to_string().contains("empty"));
        let e = GreyImage::decode(b"hello world, not an image", "text.png").unwrap_err();
        assert!(e.to_string().contains("not a PNG or TIFF"), "{e}");
        // A colour image.
        let rgb = image::RgbImage::from_raw(4, 4, vec![7u8; 48]).unwrap();
        let mut out = Cursor::new(Vec::new());
        rgb.write_to(&mut out, ImageFormat::Png).unwrap();
        let e = GreyImage::decode(&out.into_inner(), "colour.png").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("colour.png") && s.contains("greyscale"), "{s}");
        // Pixel values above the bit depth.
        assert!(GreyImage::from_pixels(2, 1, 8, vec![3, 256]).is_err());
        assert!(GreyImage::filled(0, 5, 8, 0).is_err());
    }
}
