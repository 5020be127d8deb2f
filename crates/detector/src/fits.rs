//! FITS primary images read into a [`GreyImage`] (header parsing by the `fitsrs` crate).
//!
//! - Recognised by content (`SIMPLE  =` at byte 0) or by the name's extension (`.fits`,
//!   `.fit`, `.fts`, any case); [`GreyImage::decode`] sends such input here.
//! - The primary HDU only: `BITPIX` 8, 16, 32, 64 (integers) or -32, -64 (IEEE floats),
//!   big-endian; `NAXIS` 2, or 3 with `NAXIS3 = 1`; `BZERO` and `BSCALE` applied (physical =
//!   `BZERO + BSCALE * stored`); integer pixels equal to `BLANK` and non-finite float pixels
//!   are *missing*.
//! - Sizes are bounded before any allocation like the PNG/TIFF decoder's:
//!   `NAXIS1, NAXIS2 <= MAX_IMAGE_SIDE_PX` and the decoded 16-bit buffer at most
//!   `MAX_DECODE_BYTES`; the data unit must be in the file.
//! - Pixel values: when every physical value is an integer in 0..=65535 (8- and 16-bit
//!   cameras, with or without the `BZERO = 32768` unsigned convention) the values are kept as
//!   they are (8 bits deep for `BITPIX = 8`, else 16, so the saturation level is the type's
//!   full scale). Otherwise (floats, negative or wider integers) they are mapped linearly from
//!   [min, max] of the finite values onto 0..=65534, so no pixel reads as saturated: a float
//!   image carries no saturation level, and centroids are unchanged by an affine scale.
//! - Missing pixels (NaN, infinities, `BLANK`) are set to the median of the other pixels (the
//!   background), so they neither make nor hide a star.
//! - Rows: FITS pixel `(i, j)` (1-based, `i` along `NAXIS1`) is the project's pixel column
//!   `i - 1`, row `j - 1`, storage order kept (no flip): project `(x, y)` (y down from the top
//!   edge, pixel centres at `+0.5`) is FITS pixel coordinate `(x + 0.5, y + 0.5)`. This is the
//!   order of `data[y, x]` in numpy/astropy and of a TIFF converted with
//!   `astropy.io.fits.writeto(name, numpy.asarray(tiff))`; an image viewer that draws FITS row 1
//!   at the bottom (ds9) shows it upside down relative to the PNG, and the WCS written by
//!   `solve-image` (crates/plate, `wcs.rs`) follows the same mapping, so sky coordinates agree.

use std::io::Cursor;

use fitsrs::card::Value;
use fitsrs::hdu::header::Bitpix;
use fitsrs::{Fits, HDU};

use crate::{DetectorError, GreyImage, MAX_DECODE_BYTES, MAX_IMAGE_SIDE_PX};

/// Whether `bytes` (named `source_name`) is to be read as FITS: the `SIMPLE  =` card at byte 0,
/// or a `.fits`, `.fit` or `.fts` extension.
pub(crate) fn is_fits(bytes: &[u8], source_name: &str) -> bool {
    if bytes.starts_with(b"SIMPLE  =") {
        return true;
    }
    let lower = source_name.to_ascii_lowercase();
    [".fits", ".fit", ".fts"].iter().any(|e| lower.ends_with(e))
}

/// Decodes the primary image of a FITS file (module docs).
pub(crate) fn decode(bytes: &[u8], source_name: &str) -> Result<GreyImage, DetectorError> {
    let bad = |keyword: &str, reason: String| DetectorError::BadFits {
        source_name: source_name.to_owned(),
        keyword: keyword.to_owned(),
        reason,
    };
    if !bytes.starts_with(b"SIMPLE  =") {
        return Err(bad(
            "SIMPLE",
            "the file does not start with the card `SIMPLE  =`: expected a FITS primary header"
                .to_owned(),
        ));
    }
    precheck(bytes).map_err(|(keyword, reason)| bad(&keyword, reason))?;
    let mut fits = Fits::from_reader(Cursor::new(bytes));
    let hdu = match fits.next() {
        Some(Ok(HDU::Primary(hdu))) => hdu,
        Some(Ok(_)) => {
            return Err(bad(
                "header",
                "the first HDU is not a primary image: expected SIMPLE = T".to_owned(),
            ));
        }
        Some(Err(e)) => {
            return Err(bad(
                "header",
                format!("cannot parse the primary header ({e})"),
            ));
        }
        None => return Err(bad("header", "no primary header".to_owned())),
    };
    let header = hdu.get_header();
    let image = header.get_xtension();
    let naxis = image.get_naxis();
    let (w, h) = match *naxis {
        [w, h] => (w, h),
        [w, h, 1] => (w, h),
        [_, _, n] => {
            return Err(bad(
                "NAXIS3",
                format!("{n} planes: expected a single image plane (NAXIS3 = 1)"),
            ));
        }
        _ => {
            return Err(bad(
                "NAXIS",
                format!("{} axes: expected 2 (or 3 with NAXIS3 = 1)", naxis.len()),
            ));
        }
    };
    for (key, n) in [("NAXIS1", w), ("NAXIS2", h)] {
        if n == 0 || n > u64::from(MAX_IMAGE_SIDE_PX) {
            return Err(bad(
                key,
                format!("{n} pixels: expected 1 to {MAX_IMAGE_SIDE_PX}"),
            ));
        }
    }
    // Both sides are at most 2^14, so the products below cannot overflow.
    let pixels = w * h;
    if pixels * 2 > MAX_DECODE_BYTES {
        return Err(bad(
            "NAXIS2",
            format!(
                "{w} x {h} pixels: expected at most {} pixels (the decoder's {} MiB limit)",
                MAX_DECODE_BYTES / 2,
                MAX_DECODE_BYTES >> 20
            ),
        ));
    }
    let bitpix = image.get_bitpix();
    let size = bitpix.byte_size() as u64;
    let start = hdu.get_data_unit_byte_offset();
    let needed = pixels * size;
    let available = (bytes.len() as u64).saturating_sub(start);
    if available < needed {
        return Err(bad(
            "data unit",
            format!(
                "{available} bytes after the header: expected {needed} ({w} x {h} pixels of BITPIX {})",
                bitpix as i8
            ),
        ));
    }
    let number = |key: &str, default: f64| -> Result<f64, DetectorError> {
        match header.get(key) {
            None => Ok(default),
            Some(Value::Integer { value, .. }) => Ok(*value as f64),
            Some(Value::Float { value, .. }) if value.is_finite() => Ok(*value),
            Some(other) => Err(bad(
                key,
                format!("value {other:?}: expected a finite number"),
            )),
        }
    };
    let bzero = number("BZERO", 0.0)?;
    let bscale = number("BSCALE", 1.0)?;
    if bscale == 0.0 {
        return Err(bad("BSCALE", "0: expected a non-zero scale".to_owned()));
    }
    let blank = match (header.get("BLANK"), bitpix) {
        (None, _) => None,
        (Some(_), Bitpix::F32 | Bitpix::F64) => None, // ignored for floats (standard)
        (Some(Value::Integer { value, .. }), _) => Some(*value),
        (Some(other), _) => {
            return Err(bad(
                "BLANK",
                format!("value {other:?}: expected an integer"),
            ));
        }
    };
    let start = start as usize;
    let data = bytes
        .get(start..start + needed as usize)
        .unwrap_or_default();
    let n = pixels as usize;
    let physical = |i: usize| -> f64 {
        let at = |k: usize| data.get(i * k..i * k + k).unwrap_or_default();
        let (raw, is_blank) = match bitpix {
            Bitpix::U8 => {
                let v = at(1).first().copied().unwrap_or(0);
                (f64::from(v), blank == Some(i64::from(v)))
            }
            Bitpix::I16 => {
                let v = i16::from_be_bytes(at(2).try_into().unwrap_or([0; 2]));
                (f64::from(v), blank == Some(i64::from(v)))
            }
            Bitpix::I32 => {
                let v = i32::from_be_bytes(at(4).try_into().unwrap_or([0; 4]));
                (f64::from(v), blank == Some(i64::from(v)))
            }
            Bitpix::I64 => {
                let v = i64::from_be_bytes(at(8).try_into().unwrap_or([0; 8]));
                (v as f64, blank == Some(v))
            }
            Bitpix::F32 => (
                f64::from(f32::from_be_bytes(at(4).try_into().unwrap_or([0; 4]))),
                false,
            ),
            Bitpix::F64 => (
                f64::from_be_bytes(at(8).try_into().unwrap_or([0; 8])),
                false,
            ),
        };
        if is_blank {
            f64::NAN
        } else {
            bzero + bscale * raw
        }
    };
    // Pass 1: the range of the finite values, and whether they are all 16-bit integers.
    let (mut lo, mut hi, mut integral, mut missing) = (f64::INFINITY, f64::NEG_INFINITY, true, 0);
    for i in 0..n {
        let v = physical(i);
        if !v.is_finite() {
            missing += 1;
            continue;
        }
        lo = lo.min(v);
        hi = hi.max(v);
        integral &= v.fract() == 0.0;
    }
    if missing == n {
        return Err(bad(
            "data unit",
            "every pixel is NaN, infinite or BLANK: expected at least one value".to_owned(),
        ));
    }
    let direct = integral && lo >= 0.0 && hi <= 65_535.0;
    let bit_depth = if direct && bitpix == Bitpix::U8 && hi <= 255.0 {
        8
    } else {
        16
    };
    let scale = if direct || hi == lo {
        1.0
    } else {
        65_534.0 / (hi - lo)
    };
    let offset = if direct { 0.0 } else { lo };
    // Pass 2: the 16-bit pixels and their histogram (for the missing pixels' median).
    let mut out = Vec::with_capacity(n);
    let mut histogram = vec![0u64; 65_536];
    for i in 0..n {
        let v = physical(i);
        if v.is_finite() {
            let p = ((v - offset) * scale).round().clamp(0.0, 65_535.0) as u16;
            histogram[usize::from(p)] += 1;
            out.push(p);
        } else {
            out.push(u16::MAX);
        }
    }
    if missing > 0 {
        let half = (n - missing).div_ceil(2) as u64;
        let mut seen = 0;
        let median = histogram
            .iter()
            .position(|&c| {
                seen += c;
                seen >= half
            })
            .unwrap_or(0) as u16;
        for (i, p) in out.iter_mut().enumerate() {
            if !physical(i).is_finite() {
                *p = median;
            }
        }
    }
    GreyImage::from_pixels(w as u32, h as u32, bit_depth, out).map_err(|e| match e {
        DetectorError::BadImage { reason, .. } => bad("data unit", reason),
        other => other,
    })
}

/// The header cards up to `END`, refused where `fitsrs` 0.4.1 would panic rather than return
/// an error: a value field that is a lone quote (`KEY     = '`) slices a string out of range
/// (found by `mutated_headers_never_panic`).
fn precheck(bytes: &[u8]) -> Result<(), (String, String)> {
    for card in bytes.chunks(80) {
        let keyword = String::from_utf8_lossy(card.get(..8).unwrap_or(card))
            .trim_end()
            .to_owned();
        if keyword == "END" {
            break;
        }
        if card.get(8..10) == Some(b"= ") && card.get(10..).map(<[u8]>::trim_ascii) == Some(b"'") {
            return Err((
                keyword,
                "a lone quote: expected a string in quotes ('...')".to_owned(),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A FITS file from header cards `(keyword, value as written)` and big-endian data bytes:
    /// 80-character cards, END, both units padded to 2880 bytes. Written by hand here (the
    /// independent side of the reader's tests).
    pub(crate) fn fits_bytes(cards: &[(&str, String)], data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        for (k, v) in cards {
            let card = format!("{k:<8}= {v:>20}");
            out.extend_from_slice(format!("{card:<80}").as_bytes());
        }
        out.extend_from_slice(format!("{:<80}", "END").as_bytes());
        out.resize(out.len().div_ceil(2880) * 2880, b' ');
        out.extend_from_slice(data);
        out.resize(out.len().div_ceil(2880) * 2880, 0);
        out
    }

    fn header(
        bitpix: i32,
        w: usize,
        h: usize,
        extra: &[(&'static str, String)],
    ) -> Vec<(&'static str, String)> {
        let mut cards = vec![
            ("SIMPLE", "T".to_owned()),
            ("BITPIX", bitpix.to_string()),
            ("NAXIS", "2".to_owned()),
            ("NAXIS1", w.to_string()),
            ("NAXIS2", h.to_string()),
        ];
        cards.extend_from_slice(extra);
        cards
    }

    const W: usize = 5;
    const H: usize = 3;

    /// The stored values of the tests: `v(i) = 3 i + 1` for pixel `i` in storage order.
    fn stored(i: usize) -> i64 {
        3 * i as i64 + 1
    }

    #[test]
    fn every_bitpix_with_bzero_and_bscale() {
        // BZERO/BSCALE chosen so that the physical values 10 + 2 v(i) are 16-bit integers:
        // kept as they are.
        for bitpix in [8, 16, 32, 64, -32, -64] {
            let mut data = Vec::new();
            for i in 0..W * H {
                let v = stored(i);
                match bitpix {
                    8 => data.push(v as u8),
                    16 => data.extend_from_slice(&(v as i16).to_be_bytes()),
                    32 => data.extend_from_slice(&(v as i32).to_be_bytes()),
                    64 => data.extend_from_slice(&v.to_be_bytes()),
                    -32 => data.extend_from_slice(&(v as f32).to_be_bytes()),
                    _ => data.extend_from_slice(&(v as f64).to_be_bytes()),
                }
            }
            let cards = header(
                bitpix,
                W,
                H,
                &[("BZERO", "10.0".to_owned()), ("BSCALE", "2".to_owned())],
            );
            let img = decode(&fits_bytes(&cards, &data), "t.fits").unwrap();
            assert_eq!(
                (img.width(), img.height()),
                (W as u32, H as u32),
                "{bitpix}"
            );
            // 8 bits deep only for BITPIX 8 whose physical values fit (here up to 96).
            let depth = if bitpix == 8 { 8 } else { 16 };
            assert_eq!(img.bit_depth(), depth, "{bitpix}");
            for i in 0..W * H {
                // Storage order kept: pixel i is column i % W of row i / W (no flip).
                let got = img.get((i % W) as u32, (i / W) as u32).unwrap();
                assert_eq!(
                    i64::from(got),
                    10 + 2 * stored(i),
                    "BITPIX {bitpix} pixel {i}"
                );
            }
        }
    }

    #[test]
    fn unsigned_16_bit_convention_and_8_bit_depth() {
        // BZERO = 32768 on BITPIX 16: the unsigned 16-bit camera convention, 0..=65535 kept.
        let values = [0u16, 1, 32_767, 32_768, 65_535, 40_000];
        let data: Vec<u8> = values
            .iter()
            .flat_map(|&v| ((i32::from(v) - 32_768) as i16).to_be_bytes())
            .collect();
        let cards = header(16, 3, 2, &[("BZERO", "32768".to_owned())]);
        let img = decode(&fits_bytes(&cards, &data), "u16.fits").unwrap();
        assert_eq!(img.pixels(), &values);
        assert_eq!(img.max_value(), 65_535);
        // BITPIX 8 without scaling: 8 bits deep (saturation at 255).
        let cards = header(8, 2, 2, &[]);
        let img = decode(&fits_bytes(&cards, &[0, 7, 200, 255]), "u8.fit").unwrap();
        assert_eq!(
            (img.bit_depth(), img.pixels()),
            (8, &[0u16, 7, 200, 255][..])
        );
    }

    #[test]
    fn floats_are_scaled_and_nan_is_background() {
        // Physical values -1.5 + 0.25 v(i) (fractional, negative): mapped linearly onto
        // 0..=65534; NaN and BLANK set to the median of the others.
        let mut values: Vec<f64> = (0..W * H).map(|i| -1.5 + 0.25 * stored(i) as f64).collect();
        values[7] = f64::NAN;
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
        let cards = header(-64, W, H, &[]);
        let img = decode(&fits_bytes(&cards, &data), "f.fits").unwrap();
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let (lo, hi) = (finite[0], finite[finite.len() - 1]);
        for (i, &v) in values.iter().enumerate() {
            let got = f64::from(img.pixels()[i]);
            if v.is_finite() {
                let expected = (v - lo) / (hi - lo) * 65_534.0;
                assert!(
                    (got - expected).abs() <= 0.5,
                    "pixel {i}: {got} vs {expected}"
                );
            }
        }
        // The missing pixel is the median of the 14 others (the lower middle one, sorted).
        let mut sorted = finite.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len().div_ceil(2) - 1];
        let expected = ((median - lo) / (hi - lo) * 65_534.0).round();
        assert_eq!(f64::from(img.pixels()[7]), expected);
        // An integer BLANK is missing as well.
        let data: Vec<u8> = [5i16, -1, 9, 7]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let cards = header(16, 2, 2, &[("BLANK", "-1".to_owned())]);
        let img = decode(&fits_bytes(&cards, &data), "b.fits").unwrap();
        assert_eq!(img.pixels(), &[5, 7, 9, 7]);
    }

    #[test]
    fn a_single_plane_cube_is_read() {
        let mut cards = header(8, 2, 2, &[]);
        cards[2] = ("NAXIS", "3".to_owned());
        cards.insert(5, ("NAXIS3", "1".to_owned()));
        let img = decode(&fits_bytes(&cards, &[1, 2, 3, 4]), "cube.fits").unwrap();
        assert_eq!(img.pixels(), &[1, 2, 3, 4]);
        cards[5] = ("NAXIS3", "2".to_owned());
        let e = decode(&fits_bytes(&cards, &[0; 8]), "cube.fits").unwrap_err();
        assert!(
            matches!(&e, DetectorError::BadFits { keyword, .. } if keyword == "NAXIS3"),
            "{e}"
        );
    }

    /// The keyword named by a refusal.
    fn keyword_of(bytes: &[u8]) -> String {
        match decode(bytes, "bad.fits") {
            Err(DetectorError::BadFits {
                keyword,
                source_name,
                ..
            }) => {
                assert_eq!(source_name, "bad.fits");
                keyword
            }
            other => panic!("expected a BadFits error, got {other:?}"),
        }
    }

    #[test]
    fn malformed_headers_are_typed_errors() {
        let good = header(16, 4, 4, &[]);
        let data = vec![0u8; 32];
        let with = |i: usize, card: (&'static str, String)| {
            let mut c = good.clone();
            c[i] = card;
            fits_bytes(&c, &data)
        };
        // Too large: refused before any allocation, the keyword named.
        assert_eq!(
            keyword_of(&with(3, ("NAXIS1", "100000".to_owned()))),
            "NAXIS1"
        );
        assert_eq!(keyword_of(&with(4, ("NAXIS2", "0".to_owned()))), "NAXIS2");
        assert_eq!(
            keyword_of(&fits_bytes(&header(16, 16_384, 16_384, &[]), &data)),
            "NAXIS2"
        );
        // One axis, or the data unit cut short.
        assert_eq!(keyword_of(&with(2, ("NAXIS", "1".to_owned()))), "NAXIS");
        assert_eq!(
            keyword_of(&fits_bytes(&header(16, 64, 64, &[]), &data)),
            "data unit"
        );
        // Bad scaling keywords.
        let scaled = |k: &'static str, v: &str| {
            let mut c = good.clone();
            c.push((k, v.to_owned()));
            fits_bytes(&c, &data)
        };
        assert_eq!(keyword_of(&scaled("BSCALE", "0")), "BSCALE");
        assert_eq!(keyword_of(&scaled("BZERO", "'text'")), "BZERO");
        assert_eq!(keyword_of(&scaled("BLANK", "1.5")), "BLANK");
        // An unsupported BITPIX, no END card, not FITS at all: the header named.
        assert_eq!(keyword_of(&with(1, ("BITPIX", "12".to_owned()))), "header");
        let mut no_end = fits_bytes(&good, &[]);
        no_end.truncate(80 * 5);
        assert_eq!(keyword_of(&no_end), "header");
        assert_eq!(keyword_of(b"PNG pretending"), "SIMPLE");
        // All NaN.
        let nan: Vec<u8> = (0..4).flat_map(|_| f32::NAN.to_be_bytes()).collect();
        assert_eq!(
            keyword_of(&fits_bytes(&header(-32, 2, 2, &[]), &nan)),
            "data unit"
        );
        // Every truncation of a good file is an error, never a panic.
        let file = fits_bytes(&good, &data);
        for cut in (0..file.len()).step_by(97) {
            if cut < 2880 + 32 {
                assert!(decode(&file[..cut], "cut.fits").is_err(), "cut at {cut}");
            }
        }
    }

    #[test]
    fn mutated_headers_never_panic() {
        // 200,000 files with 1 to 4 header bytes replaced (a fixed LCG; printable and
        // arbitrary bytes, often in the value columns): each decodes or is refused, none
        // panics, and whatever decodes fits in the data the file holds.
        let good = fits_bytes(
            &header(
                16,
                6,
                4,
                &[("BZERO", "32768".to_owned()), ("BSCALE", "1.5".to_owned())],
            ),
            &[7u8; 48],
        );
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as usize
        };
        let alphabet = b"0123456789 =-+.ETF'/ABCDNX\x00\xff";
        let (mut ok, mut refused) = (0, 0);
        for _ in 0..200_000 {
            let mut bytes = good.clone();
            for _ in 0..1 + next() % 4 {
                let at = next() % (80 * 8);
                bytes[at] = if next() % 2 == 0 {
                    alphabet[next() % alphabet.len()]
                } else {
                    (next() % 256) as u8
                };
            }
            match decode(&bytes, "m.fits") {
                Ok(img) => {
                    // At most the one 2880-byte data block there is (a header's 6 may become 66).
                    assert!(u64::from(img.width()) * u64::from(img.height()) <= 2880);
                    ok += 1;
                }
                Err(DetectorError::BadFits { .. }) => refused += 1,
                Err(e) => panic!("untyped error {e}"),
            }
        }
        assert!(ok > 0 && refused > 0, "{ok} decoded, {refused} refused");
    }

    #[test]
    fn detected_by_content_or_extension() {
        assert!(is_fits(b"SIMPLE  =                    T", "a.bin"));
        for name in ["a.fits", "B.FIT", "c.fts"] {
            assert!(is_fits(b"", name), "{name}");
        }
        assert!(!is_fits(b"\x89PNG", "a.png"));
        // Through GreyImage::decode: a FITS by content with a .png name is read as FITS, and
        // a .fits name on other bytes is a FITS error.
        let bytes = fits_bytes(&header(8, 2, 1, &[]), &[3, 4]);
        assert_eq!(
            GreyImage::decode(&bytes, "x.png").unwrap().pixels(),
            &[3, 4]
        );
        let e = GreyImage::decode(b"\x89PNG....", "x.fits").unwrap_err();
        assert!(matches!(e, DetectorError::BadFits { .. }), "{e}");
    }
}
