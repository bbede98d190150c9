//! `wmra scenes generate`: scenario files sampled from a declared distribution.

use std::path::{Path, PathBuf};

use super::CliError;
use crate::backend::sim::scene::{Distribution, Scenario, Texture};
use crate::model::data;

/// The bundled distribution of generated scenes (a data path: see [`crate::model::data`]).
pub const DEFAULT_DISTRIBUTION: &str = "scenes/distribution.toml";

/// What `wmra scenes` does.
#[derive(Debug, clap::Subcommand)]
pub enum ScenesCommand {
    /// Write N scenario files drawn from the distribution: scene i has seed S + i.
    Generate(GenerateArgs),
}

/// Arguments of `wmra scenes generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Number of scenes.
    #[arg(long, default_value_t = 10)]
    pub n: u64,
    /// Seed of the first scene (scene i has seed S + i). Tune on seeds below 1,000,000;
    /// report on seeds from 1,000,000 up.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder: generated-<seed>.toml per scene, and the label images they use.
    #[arg(long, default_value = "scenes-out")]
    pub out: PathBuf,
    /// The distribution file.
    #[arg(long, default_value = DEFAULT_DISTRIBUTION)]
    pub distribution: PathBuf,
}

/// Scenes `seed + i` of the distribution in `path` for each `i` of `indices`, in that order,
/// and the folder their label paths resolve against (the distribution file's).
pub fn generated(
    path: &Path,
    seed: u64,
    indices: &[u64],
) -> Result<(Vec<Scenario>, PathBuf), CliError> {
    let dist = Distribution::load(path)?;
    let scenes = indices
        .iter()
        .map(|&i| {
            let s = seed.checked_add(i).ok_or_else(|| CliError::Usage {
                flag: "--seed".into(),
                problem: format!("{seed} + {i} overflows a u64"),
            })?;
            Ok(dist.generate(s)?)
        })
        .collect::<Result<Vec<_>, CliError>>()?;
    let base = path.parent().map(PathBuf::from).unwrap_or_default();
    Ok((scenes, base))
}

/// Runs `wmra scenes`.
pub fn run(command: &ScenesCommand) -> Result<(), CliError> {
    let ScenesCommand::Generate(args) = command;
    let all: Vec<u64> = (0..args.n).collect();
    let (scenes, base) = generated(&args.distribution, args.seed, &all)?;
    let io = |p: &Path, e: std::io::Error| CliError::Usage {
        flag: "--out".into(),
        problem: format!("{}: {e}", p.display()),
    };
    std::fs::create_dir_all(&args.out).map_err(|e| io(&args.out, e))?;
    for s in &scenes {
        for o in &s.objects {
            if let Texture::File { path } = &o.texture {
                let (from, to) = (base.join(path), args.out.join(path));
                if let Some(dir) = to.parent() {
                    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
                }
                if !to.exists() {
                    let (bytes, _) = data::read(&from).map_err(|e| io(&from, e))?;
                    std::fs::write(&to, bytes).map_err(|e| io(&to, e))?;
                }
            }
        }
        let file = args.out.join(format!("{}.toml", s.name));
        s.save(&file)?;
        println!("{}", file.display());
    }
    Ok(())
}
