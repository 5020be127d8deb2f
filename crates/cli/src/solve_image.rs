//! `boresight solve-image IMAGE [--fov-deg F] [--out SOLUTION.json] [--wcs FILE.wcs]`:
//! plate-solve one star image (PNG, TIFF or FITS: extraction, lost-in-space identification over
//! a range of scales, focal-length fit, then the lens refinement of principal point and radial
//! distortion when the stars determine them) with `boresight-plate`, and write the attitude,
//! the image centre, the fitted camera with sigmas, the matched stars, the pinhole's and the
//! kept model's residuals and the stage times as JSON, and a FITS WCS header (TAN, or TAN-SIP
//! with distortion) the way astrometry.net's `.wcs` files are: to `--wcs`, else beside `--out`
//! as `<out without extension>.wcs`.
//!
//! `--repeat N` solves the same decoded image N times with the database warm and prints the
//! median, minimum and maximum wall time of extraction plus identification plus fit.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use boresight_catalog::Catalog;
use boresight_detector::GreyImage;
use boresight_plate::{FovSearch, PlateParams, PlateSky, PlateSolution, PlateSolver};

/// Flags of `boresight solve-image`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The image: 8- or 16-bit greyscale PNG or TIFF, or FITS (primary image, any BITPIX; by
    /// content or the .fits/.fit/.fts extension).
    image: PathBuf,
    /// Horizontal field of view, degrees, if roughly known; searched within
    /// `--fov-tolerance`. Without it, fields from `--fov-min-deg` to `--fov-max-deg` are
    /// searched.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::flags::FOV_DEG.parser())]
    fov_deg: Option<f64>,
    /// Relative tolerance of `--fov-deg` (0.1: from F/1.1 to 1.1 F; 0: exactly F).
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::FOV_TOLERANCE.parser())]
    fov_tolerance: f64,
    /// Narrowest field searched without `--fov-deg`, degrees.
    #[arg(long, default_value_t = 5.0, value_parser = crate::flags::FOV_DEG.parser())]
    fov_min_deg: f64,
    /// Widest field searched without `--fov-deg`, degrees.
    #[arg(long, default_value_t = 20.0, value_parser = crate::flags::FOV_DEG.parser())]
    fov_max_deg: f64,
    /// Where to write SOLUTION.json (standard output when absent).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where to write the FITS WCS header of a solved image (default: beside --out, the
    /// same name with the extension .wcs; none without --out).
    #[arg(long)]
    wcs: Option<PathBuf>,
    /// Write over an existing --out (and WCS) file.
    #[arg(long)]
    force: bool,
    /// Epoch of the observation (Julian year), for the catalogue's proper motions.
    #[arg(long, default_value_t = 2025.0, value_parser = crate::flags::EPOCH_YEAR.parser())]
    epoch_year: f64,
    /// Faintest V magnitude in the identification database.
    #[arg(long, default_value_t = 6.5, value_parser = crate::flags::MAG_LIMIT.parser())]
    mag_limit: f64,
    /// Faintest V magnitude matched in the final fit.
    #[arg(long, default_value_t = 7.5, value_parser = crate::flags::MAG_LIMIT.parser())]
    match_mag_limit: f64,
    /// One-axis centroid noise, pixels.
    #[arg(long, default_value_t = 0.15, value_parser = crate::flags::SIGMA_PX.parser())]
    sigma_px: f64,
    /// Solve the image this many times (database warm) and print the time figures.
    #[arg(long, default_value_t = 1, value_parser = crate::flags::count_usize(1, 1000))]
    repeat: usize,
    #[command(flatten)]
    db: crate::database::DbArgs,
}

#[derive(Debug, Serialize)]
struct MatchOut {
    hip: u32,
    v_mag: f64,
    /// The catalogue star at `--epoch-year`, ICRS, degrees.
    ra_deg: f64,
    dec_deg: f64,
    x: f64,
    y: f64,
    residual_arcsec: f64,
}

#[derive(Debug, Serialize)]
struct ValueSigma {
    value: f64,
    sigma: f64,
}

impl From<boresight_plate::Fitted> for ValueSigma {
    fn from(f: boresight_plate::Fitted) -> Self {
        Self {
            value: f.value,
            sigma: f.sigma,
        }
    }
}

/// The lens fit: the model kept (`pinhole`, `k1`, `k1_principal_point`), why, its parameters
/// with one-sigma uncertainties (0 when held), and both RMS figures on the same stars.
#[derive(Debug, Serialize)]
struct LensOut {
    model: &'static str,
    note: String,
    focal_px: ValueSigma,
    cx_px: ValueSigma,
    cy_px: ValueSigma,
    k1: ValueSigma,
    pinhole_focal_px: ValueSigma,
    pinhole_rms_arcsec: f64,
    rms_arcsec: f64,
}

#[derive(Debug, Serialize)]
struct Timings {
    decode_ms: f64,
    database_build_ms: f64,
    extract_ms: f64,
    identify_ms: f64,
    fit_ms: f64,
    total_ms: f64,
}

/// SOLUTION.json.
#[derive(Debug, Serialize)]
struct SolutionOut {
    image: String,
    width_px: u32,
    height_px: u32,
    status: &'static str,
    /// ICRS -> camera, scalar first, w >= 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    camera_q: Option<[f64; 4]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    centre_ra_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    centre_dec_deg: Option<f64>,
    fov_searched_deg: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    fov_fitted_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    focal_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    residual_rms_arcsec: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lens: Option<LensOut>,
    /// The WCS header written, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    wcs: Option<String>,
    centroids: usize,
    trials_tried: usize,
    identified: usize,
    matched: Vec<MatchOut>,
    timings: Timings,
}

fn fov_search(args: &Args) -> anyhow::Result<FovSearch> {
    let fov = match args.fov_deg {
        Some(f) => {
            if !(args.fov_tolerance.is_finite() && (0.0..=1.0).contains(&args.fov_tolerance)) {
                anyhow::bail!(
                    "--fov-tolerance {}: expected a relative tolerance from 0 to 1",
                    args.fov_tolerance
                );
            }
            FovSearch::around(f, args.fov_tolerance)
        }
        None => FovSearch {
            nominal_deg: (args.fov_min_deg * args.fov_max_deg).sqrt(),
            min_deg: args.fov_min_deg,
            max_deg: args.fov_max_deg,
        },
    };
    for (flag, value) in [
        ("--fov-deg", fov.nominal_deg),
        ("--fov-min-deg", fov.min_deg),
        ("--fov-max-deg", fov.max_deg),
    ] {
        if !(value.is_finite() && value > 0.0 && value < 120.0) {
            anyhow::bail!("{flag} {value}: expected a field of view in (0, 120) degrees");
        }
    }
    if fov.min_deg > fov.max_deg {
        anyhow::bail!(
            "--fov-min-deg {} is above --fov-max-deg {}: expected min <= max",
            fov.min_deg,
            fov.max_deg
        );
    }
    Ok(fov)
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let inputs = crate::output::Inputs::new().with("IMAGE", &args.image);
    let pending = match &args.out {
        Some(path) => Some(crate::output::file(path, &inputs, args.force)?),
        None => None,
    };
    let wcs_path = args
        .wcs
        .clone()
        .or_else(|| args.out.as_ref().map(|p| p.with_extension("wcs")));
    let wcs_pending = match &wcs_path {
        Some(path) if Some(path) == args.out.as_ref() => {
            anyhow::bail!("--wcs {}: the same file as --out", path.display())
        }
        Some(path) => Some(crate::output::file(path, &inputs, args.force)?),
        None => None,
    };
    let name = args.image.display().to_string();
    let fov = fov_search(args)?;
    if args.repeat == 0 {
        anyhow::bail!("--repeat 0: expected at least 1");
    }
    let bytes = crate::input::read_bytes(&args.image, crate::input::IMAGE)?;
    let start = Instant::now();
    let image = GreyImage::decode(&bytes, &name)?;
    let decode_ms = start.elapsed().as_secs_f64() * 1e3;

    let mut params = PlateParams::new(image.width(), image.height(), fov);
    params.id_mag_limit = args.mag_limit;
    params.match_mag_limit = args.match_mag_limit;
    params.sigma_px = args.sigma_px;
    let start = Instant::now();
    let catalog = Catalog::bundled()
        .context("loading the bundled catalogue")?
        .propagate_to(args.epoch_year);
    let field = PlateSky::identification_field(&params).context("setting up the plate solver")?;
    let id_sky = crate::database::sky(
        &catalog,
        catalog.epoch_year(),
        args.mag_limit,
        field,
        &args.db,
    )?;
    let sky =
        PlateSky::with_sky(&catalog, params, id_sky).context("setting up the plate solver")?;
    let database_build_ms = start.elapsed().as_secs_f64() * 1e3;
    let stats = sky.database().stats();
    eprintln!(
        "database: {} stars to V {}, {} triangles, {:.1} MB; catalogue and database ready in {:.0} ms; {} trial scales",
        stats.stars,
        args.mag_limit,
        stats.triangles,
        stats.heap_bytes as f64 / 1e6,
        database_build_ms,
        sky.trials().len()
    );
    let mut solver = PlateSolver::new(&sky)?;
    let mut solution: Option<PlateSolution> = None;
    let mut totals = Vec::with_capacity(args.repeat);
    for _ in 0..args.repeat {
        let s = solver.solve_image(&image, &name)?;
        totals.push(s.times.total_s() * 1e3);
        solution.get_or_insert(s);
    }
    let solution = solution.context("no solve ran")?;
    if args.repeat > 1 {
        totals.sort_by(f64::total_cmp);
        let median = totals.get(totals.len() / 2).copied().unwrap_or(f64::NAN);
        eprintln!(
            "{name}: {} solves, extraction + identification + fit: median {median:.3} ms, min {:.3} ms, max {:.3} ms",
            totals.len(),
            totals.first().copied().unwrap_or(f64::NAN),
            totals.last().copied().unwrap_or(f64::NAN),
        );
    }
    let fit = solution.fit.as_ref();
    let out = SolutionOut {
        image: name.clone(),
        width_px: image.width(),
        height_px: image.height(),
        status: solution.status.as_str(),
        camera_q: fit.map(|f| f.attitude.to_wxyz()),
        centre_ra_deg: fit.map(|f| f.centre_ra_deg),
        centre_dec_deg: fit.map(|f| f.centre_dec_deg),
        fov_searched_deg: [fov.min_deg, fov.nominal_deg, fov.max_deg],
        fov_fitted_deg: fit.map(|f| f.fov_deg),
        focal_px: fit.map(|f| f.focal_px),
        residual_rms_arcsec: fit.map(|f| f.residual_rms_arcsec),
        lens: fit.map(|f| {
            let l = &f.lens;
            LensOut {
                model: l.model.as_str(),
                note: l.note.clone(),
                focal_px: l.focal_px.into(),
                cx_px: l.cx_px.into(),
                cy_px: l.cy_px.into(),
                k1: l.k1.into(),
                pinhole_focal_px: l.pinhole_focal_px.into(),
                pinhole_rms_arcsec: l.pinhole_rms_arcsec,
                rms_arcsec: l.rms_arcsec,
            }
        }),
        wcs: wcs_path
            .as_ref()
            .filter(|_| fit.is_some())
            .map(|p| p.display().to_string()),
        centroids: solution.centroids,
        trials_tried: solution.trials_tried,
        identified: fit.map_or(0, |f| f.identified),
        matched: fit
            .map(|f| {
                f.matched
                    .iter()
                    .map(|m| MatchOut {
                        hip: m.hip,
                        v_mag: m.v_mag,
                        ra_deg: m.ra_deg,
                        dec_deg: m.dec_deg,
                        x: m.x,
                        y: m.y,
                        residual_arcsec: m.residual_arcsec,
                    })
                    .collect()
            })
            .unwrap_or_default(),
        timings: Timings {
            decode_ms,
            database_build_ms,
            extract_ms: solution.times.extract_s * 1e3,
            identify_ms: solution.times.identify_s * 1e3,
            fit_ms: solution.times.fit_s * 1e3,
            total_ms: solution.times.total_s() * 1e3,
        },
    };
    eprintln!(
        "{name}: {}; {} centroids, {} trial scales, {} stars matched",
        out.status,
        out.centroids,
        out.trials_tried,
        out.matched.len()
    );
    if let Some(l) = &out.lens {
        eprintln!(
            "{name}: lens model {} ({}); matched-star RMS {:.2} arcsec pinhole, {:.2} arcsec kept",
            l.model, l.note, l.pinhole_rms_arcsec, l.rms_arcsec
        );
    }
    // The WCS first: the JSON that names it is committed after it.
    if let (Some(mut pending), Some(f)) = (wcs_pending, fit) {
        let header = boresight_plate::WcsHeader::new(&f.attitude, &f.camera);
        std::io::Write::write_all(pending.file(), &header.to_bytes())?;
        pending.commit()?;
    }
    let text = serde_json::to_string_pretty(&out)? + "\n";
    match pending {
        Some(mut pending) => {
            std::io::Write::write_all(pending.file(), text.as_bytes())?;
            pending.commit()?;
        }
        None => print!("{text}"),
    }
    if fit.is_none() {
        anyhow::bail!("{name}: not solved ({})", out.status);
    }
    Ok(())
}
