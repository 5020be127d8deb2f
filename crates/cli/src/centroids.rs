//! `boresight centroids IMAGE... [--out FILE.json]`: extract star centroids from 8- or
//! 16-bit greyscale PNG or TIFF images, or FITS primary images (any BITPIX, BZERO/BSCALE
//! applied, NaN as background; FITS row j is the image's row j - 1), and write them as a FRAMES.json file (one frame per
//! image, in the order given, brightest first, with fluxes).

use std::path::PathBuf;

use anyhow::{Result, bail};
use boresight_detector::frames_file::{FrameEntry, FramesFile};
use boresight_detector::{ExtractParams, Extractor, GreyImage};

/// Arguments of `boresight centroids`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Images to read (PNG or TIFF, 8- or 16-bit greyscale, or FITS); all of the same size.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// Where to write FRAMES.json (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write over an existing --out file.
    #[arg(long)]
    force: bool,
    /// Horizontal field of view written into the file, degrees (the image does not say; the
    /// default is that of the real test images in ../shared/real-sky).
    #[arg(long, default_value_t = 11.42, value_parser = crate::flags::FOV_DEG.parser())]
    fov_deg: f64,
    /// Detection threshold, noise sigmas above the background.
    #[arg(long, default_value_t = ExtractParams::default().threshold_sigma,
          value_parser = crate::flags::THRESHOLD_SIGMA.parser())]
    threshold_sigma: f64,
    /// Keep at most this many centroids per image (the brightest).
    #[arg(long, default_value_t = 100, value_parser = crate::flags::count_usize(1, 100_000))]
    max_stars: usize,
    /// Centroid window sigma, pixels (default: estimated from each image's stars).
    #[arg(long, value_parser = crate::flags::WINDOW_SIGMA_PX.parser())]
    window_sigma_px: Option<f64>,
}

pub fn run(args: &Args) -> Result<()> {
    let inputs = args
        .images
        .iter()
        .fold(crate::output::Inputs::new(), |i, p| i.with("IMAGE", p));
    let out = match &args.out {
        Some(path) => Some(crate::output::file(path, &inputs, args.force)?),
        None => None,
    };
    let params = ExtractParams {
        threshold_sigma: args.threshold_sigma,
        window_sigma_px: args.window_sigma_px,
        max_detections: args.max_stars,
        ..ExtractParams::default()
    };
    let mut extractor = Extractor::new(params);
    let mut frames = Vec::with_capacity(args.images.len());
    let mut size: Option<(u32, u32)> = None;
    for (id, path) in args.images.iter().enumerate() {
        let name = path.display().to_string();
        let bytes = crate::input::read_bytes(path, crate::input::IMAGE)?;
        let image = GreyImage::decode(&bytes, &name)?;
        let this = (image.width(), image.height());
        match size {
            None => size = Some(this),
            Some(first) if first != this => bail!(
                "{name} is {} x {} px but the first image is {} x {} px: one FRAMES.json holds one camera",
                this.0,
                this.1,
                first.0,
                first.1
            ),
            Some(_) => {}
        }
        let start = std::time::Instant::now();
        let detections = extractor.extract(&image).to_vec();
        let elapsed = start.elapsed();
        let stats = extractor.stats();
        eprintln!(
            "{name}: {} x {} px, {}-bit; background {:.1} ADU, noise {:.2} ADU, window sigma {:.2} px; {} groups ({} too small, {} too large); {} centroids kept; {:.2} ms",
            this.0,
            this.1,
            image.bit_depth(),
            stats.background,
            stats.noise,
            stats.window_sigma_px,
            stats.groups,
            stats.too_small,
            stats.too_large,
            detections.len(),
            elapsed.as_secs_f64() * 1e3
        );
        frames.push(FrameEntry {
            id: id as u64,
            centroids: detections.iter().map(|d| [d.x, d.y]).collect(),
            flux: Some(detections.iter().map(|d| d.flux).collect()),
            prior_q: None,
            truth: Some(serde_json::json!({ "image": name })),
            time: None,
            exposure_s: None,
        });
    }
    let (width_px, height_px) = size.unwrap_or((0, 0));
    let file = FramesFile {
        fov_deg: args.fov_deg,
        width_px,
        height_px,
        epoch_year: None,
        frames,
    };
    // Refuse to write what the reader would refuse (a bad --fov-deg, say).
    file.validate("--fov-deg/images")?;
    let text = file.to_json_string();
    match out {
        Some(mut pending) => {
            std::io::Write::write_all(pending.file(), (text + "\n").as_bytes())?;
            pending.commit()?;
        }
        None => println!("{text}"),
    }
    Ok(())
}
