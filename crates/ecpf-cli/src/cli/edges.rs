//! `ecpf edges`: the Canny-like edge map of one image, to tune thresholds on a user's footage.

use super::args::EdgesArgs;
use super::failure::{bad, output_error};
use anyhow::Context;
use ecpf_vision::{CannyParams, EdgeScratch, canny_into};

pub(super) fn edges_command(args: &EdgesArgs) -> anyhow::Result<()> {
    ecpf::atomic::check_apart(("OUTPUT", &args.output), &[("INPUT", &args.input)])
        .map_err(output_error)?;
    ecpf::atomic::check_target_file(&args.output, args.force).map_err(output_error)?;
    let image = image::open(&args.input)
        .with_context(|| format!("{}: cannot read the image", args.input.display()))
        .map_err(bad)?
        .to_luma8();
    let params = CannyParams {
        low: args.low,
        high: args.high,
        l2: args.l2,
        sigma: args.sigma,
        ..CannyParams::default()
    };
    let mut out = image::GrayImage::new(image.width(), image.height());
    canny_into(&image, &params, &mut EdgeScratch::new(), &mut out).map_err(bad)?;
    let mut png = Vec::new();
    out.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .with_context(|| format!("{}: cannot encode the PNG", args.output.display()))?;
    let mut file =
        ecpf::atomic::AtomicFile::create(&args.output, args.force).map_err(output_error)?;
    file.write_all(&png).map_err(output_error)?;
    file.commit().map_err(output_error)?;
    let edge_px = out.as_raw().iter().filter(|&&v| v > 0).count();
    println!("{edge_px} edge pixels written to {}", args.output.display());
    Ok(())
}
