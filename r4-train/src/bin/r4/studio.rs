//! `r4 studio`: the rating studio (see `r4_train::studio`).

use std::net::IpAddr;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use r4_train::fit::{Recipe, SearchOptions};
use r4_train::studio::{Studio, StudioConfig};
use r4_train::train::TrainConfig;

/// Rate trajectories in a browser, train and check reward models while
/// rating, export the ratings. Prints a URL with an access token.
#[derive(Args)]
pub struct StudioArgs {
    /// Rollouts to rate (.npz or .csv; ratings in it are not shown). An NPZ
    /// may hold `frames [N, H, h, w, 3]` uint8 for playback. Optional with
    /// --live.
    #[arg(long, required_unless_present = "live")]
    data: Option<PathBuf>,
    /// Take trajectories from a running job while people rate (see
    /// docs/live.md): it posts batches to /api/live/submit and waits on
    /// /api/live/ratings. The URL and token are written to
    /// PROJECT/server.json for the job to find.
    #[arg(long)]
    live: bool,
    /// The access token (at least 16 letters or digits; default: random).
    #[arg(long)]
    token: Option<String>,
    /// Show every rater's ratings of a trajectory before one rates it
    /// (default: hidden until one has, so nobody is anchored by others).
    #[arg(long)]
    show_others: bool,
    /// The project owner's evaluation view: TAC against the data's true
    /// returns, and the true-return panel of model pictures (never shown to
    /// raters otherwise).
    #[arg(long)]
    evaluation: bool,
    /// Project folder: project.json, the ratings journal, models/, export/
    /// (created when missing).
    #[arg(long)]
    project: PathBuf,
    /// Rating classes of a new project (default 3).
    #[arg(long)]
    classes: Option<u32>,
    /// Class labels of a new project, lowest first, comma-separated.
    #[arg(long, value_delimiter = ',')]
    labels: Option<Vec<String>>,
    /// Port (0: any free port).
    #[arg(long, default_value_t = 8000)]
    port: u16,
    /// Address to serve on. Anything but a loopback address lets other
    /// machines reach the studio (they still need the token).
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Folder of videos named by trajectory index (`7.mp4`, `7.webm`).
    #[arg(long)]
    videos: Option<PathBuf>,
    /// The rater name the page starts with.
    #[arg(long, default_value = "rater")]
    rater: String,
    /// Optimiser steps per member of the Train button (changeable on the page).
    #[arg(long, default_value_t = Recipe::default().train.steps)]
    steps: usize,
    /// Ensemble members.
    #[arg(long, default_value_t = Recipe::default().train.ensemble)]
    ensemble: usize,
    /// Hidden widths.
    #[arg(long, value_delimiter = ',', default_values_t = Recipe::default().train.hidden)]
    hidden: Vec<usize>,
    /// A fixed L2 penalty λ for the Train button. Without it, each training
    /// chooses λ from 0.01 and 0.1, and the output from linear and softplus
    /// where the trajectories differ in length (linear where they all have
    /// one), on two validation splits of the trajectories it trains on, each
    /// training half as long, as `r4 train` does by default (about twice
    /// the training's time); `--l2 0.01` trains at once, with a linear
    /// output.
    #[arg(long)]
    l2: Option<f64>,
    /// Choose the output activation jointly with λ from these [default:
    /// linear,softplus where trajectory lengths differ], as `r4 train
    /// --output-choose` does, on any data: each output multiplies the
    /// search's trainings.
    #[arg(long, value_parser = crate::common::named::<r4_infer::OutputActivation>(), value_delimiter = ',', conflicts_with = "l2")]
    output_choose: Option<Vec<r4_infer::OutputActivation>>,
    /// Training threads (0: all cores).
    #[arg(long, default_value_t = Recipe::default().train.threads)]
    threads: usize,
    /// Seed of training, the held-out split and the random order.
    #[arg(long, default_value_t = Recipe::default().train.seed)]
    seed: u64,
    /// Most bytes read from the data file (and its frames).
    #[arg(long, default_value_t = r4_train::data::DEFAULT_MAX_INPUT_BYTES)]
    max_input_bytes: u64,
}

/// `r4 studio`.
pub fn run(a: StudioArgs) -> Result<()> {
    let mut cfg = match &a.data {
        Some(d) => StudioConfig::new(d, &a.project),
        None => StudioConfig::live(&a.project),
    };
    cfg.live = a.live;
    cfg.token = a.token;
    cfg.show_others = a.show_others;
    cfg.evaluation = a.evaluation;
    cfg.classes = a.classes;
    cfg.labels = a.labels;
    cfg.port = a.port;
    cfg.bind = a.bind;
    cfg.videos = a.videos;
    cfg.rater = a.rater;
    cfg.seed = a.seed;
    cfg.load.max_input_bytes = a.max_input_bytes;
    if let Some(l2) = a.l2
        && (!l2.is_finite() || l2 < 0.0)
    {
        anyhow::bail!("--l2 must be finite and >= 0, not {l2}");
    }
    let train = TrainConfig {
        steps: a.steps,
        ensemble: a.ensemble,
        hidden: a.hidden,
        threads: a.threads,
        seed: a.seed,
        ..Recipe::default().train
    };
    let options = SearchOptions {
        l2: a.l2,
        output_choose: a.output_choose.clone(),
        ..SearchOptions::default()
    };
    cfg.recipe = Recipe::from_options(train, &options)?;
    let studio = Studio::open(cfg).context("cannot open the studio")?;
    for w in studio.warnings() {
        eprintln!("warning: {w}");
    }
    if let Some(r) = studio.recovery() {
        eprintln!("warning: {r}");
    }
    let r = studio.ratings();
    let (_, rated) = r.counts();
    let project = studio.project().clone();
    let server = studio.bind()?;
    println!(
        "r4 studio: {} trajectories, {} rated, project {} ({} classes: {})",
        r.len(),
        rated,
        project.dir.display(),
        project.classes,
        project.labels.join(", ")
    );
    if !a.bind.is_loopback() {
        eprintln!(
            "warning: serving on {} lets other machines reach the studio over plain HTTP: the token in the URL travels in clear. Put TLS in front (docs/studio.md, \"Serving to other machines\") or use an SSH tunnel",
            a.bind
        );
    }
    if a.live {
        let path = project.dir.join("server.json");
        let text = serde_json::to_string_pretty(&serde_json::json!({
            "url": format!("http://{}", server.addr()),
            "token": server.token(),
            "pid": std::process::id(),
        }))?;
        write_private(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("live: jobs find the studio in {}", path.display());
    }
    if a.bind.is_unspecified() {
        // 0.0.0.0 is not an address a browser can open: this machine's
        // loopback, and the port on its other addresses.
        println!(
            "other machines: http://<this machine's address>:{}/?token={}",
            server.addr().port(),
            server.token()
        );
        println!(
            "open http://127.0.0.1:{}/?token={}",
            server.addr().port(),
            server.token()
        );
    } else {
        println!("open {}", server.url());
    }
    use std::io::Write;
    std::io::stdout().flush().ok();
    server.run()?;
    Ok(())
}

/// Writes `bytes` to `path` readable by its owner alone (where the system
/// has permissions): the file holds the access token.
fn write_private(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    r4_infer::write_atomic(path, |f| {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            f.set_permissions(std::fs::Permissions::from_mode(0o600))?;
        }
        std::io::Write::write_all(f, bytes)
    })
}
