//! `ecpf synth`: a built-in take or a BVH motion rendered into a sequence folder.

use super::args::SynthArgs;
use super::failure::{bad, flag_terms};
use super::interrupt::exit_on_interrupt;
use super::setup::check_apart;
use anyhow::Context;
use ecpf::bvh::{Axis, Bvh, BvhImport, JointMap, body_shape_from_bvh, bvh_states, frame_step_for};
use ecpf::sequence::{WriteOptions, write_sequence};
use ecpf::{Error, FrameSource, synth};
use ecpf_core::BodyModel;

pub(super) fn synth_command(args: &SynthArgs) -> anyhow::Result<()> {
    exit_on_interrupt();
    let selection = args.selection.selection().map_err(bad)?;
    if let Some(bvh) = &args.bvh {
        check_apart(("--out", &args.out), &[("--bvh", bvh.clone())])?;
    }
    let mut take = match &args.bvh {
        None => synth::builtin(&args.seq, args.seed).map_err(bad)?,
        Some(path) => {
            let bvh = Bvh::load(path).map_err(bad)?;
            let up_axis = args
                .bvh_up
                .as_deref()
                .map(|t| {
                    t.parse::<Axis>()
                        .map_err(|e| bad(anyhow::anyhow!("--bvh-up: {e}")))
                })
                .transpose()?;
            let import = BvhImport {
                scale_m_per_unit: args.bvh_scale,
                up_axis,
            };
            let map = match &args.bvh_map {
                Some(text) => JointMap::parse(text).map_err(bad)?,
                None => JointMap::generic(),
            };
            let shape = body_shape_from_bvh(&bvh, &import, &map).map_err(bad)?;
            let model = BodyModel::new(shape)
                .with_context(|| format!("{}: the measured body", path.display()))
                .map_err(bad)?;
            let states = bvh_states(&bvh, &import, &map, &model).map_err(bad)?;
            let source_fps = bvh.fps();
            let fps = args.fps.unwrap_or(source_fps);
            let step = frame_step_for(source_fps, fps).map_err(bad)?;
            let states: Vec<_> = states.into_iter().step_by(step).collect();
            let name = path
                .file_stem()
                .map_or_else(|| "bvh".to_string(), |s| s.to_string_lossy().into_owned());
            synth::from_states(&name, source_fps / step as f64, states, shape, args.seed)
                .map_err(bad)?
        }
    };
    take = take.with_masks(!args.no_masks);
    let info = take.info().clone();
    let frames = selection
        .apply(info.frame_start, info.frame_count)
        .map_err(|e| bad(flag_terms(e)))?;
    write_sequence(
        &mut take,
        &frames,
        &args.out,
        &WriteOptions {
            force: args.force,
            ..WriteOptions::default()
        },
    )
    .map_err(|e| match &e {
        // A failure to write (disk full, permissions) is not the input's fault; an output
        // folder that already exists is.
        Error::Io { source, .. } if source.kind() != std::io::ErrorKind::AlreadyExists => {
            anyhow::Error::new(e)
        }
        _ => bad(e),
    })?;
    println!(
        "wrote {} frames of `{}` ({} cameras) to {}",
        frames.len(),
        info.name,
        info.cameras.len(),
        args.out.display()
    );
    Ok(())
}
