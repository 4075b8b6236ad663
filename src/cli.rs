//! Command-line types (clap derive).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// ReorientDiff reorientation planner: scenes, rendering and (as it lands) the launched graph.
#[derive(Debug, Parser)]
#[command(name = "reorient", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Draw one scene and task to a PNG panel: RGB, depth, segmentation, heightmap, shelf.
    Render(RenderArgs),
    /// Print a generated scene (pile, shelf contents, tasks).
    Scene(SceneArgs),
    /// Run one task of a scene with a planner, in physics, and report the outcome.
    Episode(EpisodeArgs),
    /// Generate training data: scenes, observations and labelled reorientation candidates.
    Datagen(DatagenArgs),
    /// Run perception alone (text encoder + scene-task network) on a scene's camera frame.
    Perceive(PerceiveArgs),
    /// Success rates and planning times of planners on many held-out tasks, in-process.
    Eval(EvalArgs),
    /// Write a scene set (frames, task prompts, scene truths) to MCAP for camera-replay.
    Scenes(ScenesArgs),
    /// Run the process graph of a launch file, record it, report outcomes and latency.
    Launch(LaunchArgs),
    /// Re-run a recorded run through the process graph and compare every output byte for byte.
    Replay(ReplayArgs),
    /// Feed a recording's frames, prompts and scene truths into a running graph.
    Play(PlayArgs),
    /// Replay a scene set through the launched graph for each planner; latency and success.
    Bench(BenchArgs),
    /// Latency profile of a recorded run: stages, critical path, budget violations, trace.
    Profile(ProfileArgs),
}

/// `reorient replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recorded run.
    pub run: PathBuf,
    /// Compare the replay's outputs with the recording (exit non-zero if any topic differs).
    #[arg(long)]
    pub verify: bool,
    /// The launch file of the graph to replay through.
    #[arg(long, default_value = "launch.toml")]
    pub launch: PathBuf,
    /// Keep the replay's recording here [default: a temporary file].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `reorient play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// A scene set or a recorded run.
    pub file: PathBuf,
    /// The run (iceoryx2 domain) of the graph to feed: the name `reorient launch` printed.
    #[arg(long)]
    pub run: String,
    /// Publish at this many episodes per second instead of waiting for each outcome.
    #[arg(long, conflicts_with = "speed")]
    pub rate: Option<f64>,
    /// Replay the recorded timing scaled by this factor (runs only; 1 = as recorded).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Start over at the end until interrupted.
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Lock-step: give up on an episode's outcome after this many ms.
    #[arg(long, default_value_t = 120_000)]
    pub episode_timeout_ms: u64,
}

/// `reorient bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// The scene set to replay.
    #[arg(default_value = "recordings/demo.mcap")]
    pub scenes: PathBuf,
    /// Planners of the sampler process, each run in turn.
    #[arg(long, value_delimiter = ',', default_value = "reorientdiff,reorientdiff-noguide,reorientbot")]
    pub planners: Vec<String>,
    /// Passes over the scene set per planner.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// The launch file of the graph.
    #[arg(long, default_value = "launch.toml")]
    pub launch: PathBuf,
    /// Also run each planner without the recorder, to measure the recorder's overhead.
    #[arg(long)]
    pub recorder_overhead: bool,
    /// Write `bench.md`, `bench.json` and `latency.svg` here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `reorient profile`.
#[derive(Debug, Args)]
pub struct ProfileArgs {
    /// The recorded run.
    pub run: PathBuf,
    /// The planning budget, ms [default: the run's `budget_ms` metadata, else 1000].
    #[arg(long)]
    pub budget_ms: Option<f64>,
    /// Write `trace.json` (Chrome trace events), `timeline.svg` and `histogram.svg` here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `reorient launch`.
#[derive(Debug, Args)]
pub struct LaunchArgs {
    /// The launch file.
    #[arg(default_value = "launch.toml")]
    pub file: PathBuf,
    /// Episodes to run (0: the whole scene set).
    #[arg(long, default_value_t = 0)]
    pub episodes: usize,
    /// Record to this MCAP file [default: the launch file's `[record] path`].
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Do not record (the recorder process is left out).
    #[arg(long, conflicts_with = "record")]
    pub no_record: bool,
    /// The planner of the sampler process: reorientdiff, reorientdiff-noguide, reorientbot.
    #[arg(long, default_value = "reorientdiff")]
    pub planner: String,
    /// The scene set to replay [default: the launch file's `[run] scenes`].
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Leave camera-replay out: the graph runs until Ctrl-C, fed by `reorient play`.
    #[arg(long)]
    pub no_camera: bool,
}

/// `reorient scenes`.
#[derive(Debug, Args)]
pub struct ScenesArgs {
    /// Scene-task settings, balanced over target objects and faces.
    #[arg(long, default_value_t = 8)]
    pub count: usize,
    /// Episode seeds per setting (each its own episode in the set).
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// First scene seed (held out: the committed models saw seeds below 2560).
    #[arg(long, default_value_t = 200_000)]
    pub seed_base: u64,
    /// Output MCAP file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Settings of the learned samplers (ignored by the other planners).
#[derive(Debug, Args, Clone)]
pub struct SamplerArgs {
    /// DDIM steps K.
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Poses drawn per plan (default: the model card's choice).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Of those, how many are tried, best M1 * M2 first (default: the model card's choice).
    #[arg(long)]
    pub keep: Option<usize>,
    /// Classifier-free guidance weight w_c (default: the model card's choice).
    #[arg(long)]
    pub w_c: Option<f64>,
    /// Feasibility guidance weight, w_1 = w_2 (default: the model card's choice).
    #[arg(long)]
    pub w_feas: Option<f64>,
    /// Noise scale on the guidance term (default: the model card's choice).
    #[arg(long)]
    pub sigma_g: Option<f64>,
}

/// One planner and its settings (`render --episode`, `episode`).
#[derive(Debug, Args)]
pub struct PlannerArgs {
    /// Reorientation planner: random, search, reorientdiff, reorientdiff-noguide, reorientbot.
    #[arg(long, default_value = "search")]
    pub planner: String,
    #[command(flatten)]
    pub models: ModelArgs,
    #[command(flatten)]
    pub sampler: SamplerArgs,
}

/// `reorient eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Comma-separated planners.
    #[arg(long, default_value = "random,reorientbot,reorientdiff-noguide,reorientdiff")]
    pub planners: String,
    /// Scene-task settings, balanced over target objects and faces.
    #[arg(long, default_value_t = 120)]
    pub tasks: usize,
    /// Episode seeds per task (a task succeeds if any seed does).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// First scene seed (held out: the committed models saw seeds below 2560).
    #[arg(long, default_value_t = 100_000)]
    pub seed_base: u64,
    /// Output directory: episodes.jsonl (resumable), table.md, table.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub models: ModelArgs,
    #[command(flatten)]
    pub sampler: SamplerArgs,
}

/// Where the learned models are and how many threads each ONNX Runtime session gets.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Models directory with `manifest.toml` (default: the repository's `models/`, or
    /// `$REORIENT_MODELS_DIR`).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Intra-op threads per ONNX Runtime session.
    #[arg(long, default_value_t = 1)]
    pub model_threads: usize,
}

/// `reorient perceive`.
#[derive(Debug, Args)]
pub struct PerceiveArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Which of the scene's tasks supplies the sentence.
    #[arg(long, default_value_t = 0)]
    pub task_index: usize,
    /// A sentence to use instead of the task's.
    #[arg(long)]
    pub prompt: Option<String>,
    #[command(flatten)]
    pub models: ModelArgs,
    /// The scene-task network's own answer alone: no pose estimate, and a relative reference
    /// ("the heaviest object") left to the network instead of resolved by name.
    #[arg(long)]
    pub network_only: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Which scene and which object models.
#[derive(Debug, Args)]
pub struct WorldArgs {
    /// Scene seed: the pile, the shelf's contents and the tasks all derive from it.
    #[arg(long)]
    pub seed: u64,
    /// Folder of real YCB models (`<id>_<name>/textured_simple.obj`); objects found there
    /// replace the built-in shapes (V-HACD convex decomposition).
    #[arg(long)]
    pub ycb_dir: Option<PathBuf>,
}

/// `reorient render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Which of the scene's tasks to show.
    #[arg(long, default_value_t = 0)]
    pub task_index: usize,
    /// Output PNG file.
    #[arg(long)]
    pub out: PathBuf,
    /// Also run the task (see `reorient episode`) and draw what it did.
    #[arg(long)]
    pub episode: bool,
    #[command(flatten)]
    pub plan: PlannerArgs,
    /// Episode seed for `--episode`.
    #[arg(long, default_value_t = 0)]
    pub episode_seed: u64,
}

/// `reorient scene`.
#[derive(Debug, Args)]
pub struct SceneArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Print the whole scene as JSON instead of a summary.
    #[arg(long)]
    pub json: bool,
}

/// `reorient episode`.
#[derive(Debug, Args)]
pub struct EpisodeArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Which of the scene's tasks to run.
    #[arg(long, default_value_t = 0)]
    pub task_index: usize,
    #[command(flatten)]
    pub plan: PlannerArgs,
    /// Episode seed (grasp draws, IK restarts, RRT, the planner's choices); with the scene seed
    /// and the task index it determines the episode.
    #[arg(long, default_value_t = 0)]
    pub episode_seed: u64,
    /// Print the outcome as JSON instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

/// `reorient datagen`.
#[derive(Debug, Args)]
pub struct DatagenArgs {
    /// Scenes in the whole data set.
    #[arg(long)]
    pub scenes: usize,
    /// Output directory (created; shards already finished there are skipped).
    #[arg(long)]
    pub out: PathBuf,
    /// Generate only the shards `k` with `k % N == I`, given as `I/N`, to split one data set
    /// across machines.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Seed of the first scene.
    #[arg(long, default_value_t = 0)]
    pub seed_base: u64,
    /// Candidates labelled per scene.
    #[arg(long, default_value_t = 64)]
    pub candidates: usize,
    /// Execute every n-th candidate in full to check the labels (0: never).
    #[arg(long, default_value_t = 16)]
    pub execute_every: usize,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s.split_once('/').ok_or_else(|| format!("--shard {s:?}: expected I/N, e.g. 0/4"))?;
    let i: usize = i.trim().parse().map_err(|e| format!("--shard {s:?}: shard index: {e}"))?;
    let n: usize = n.trim().parse().map_err(|e| format!("--shard {s:?}: shard count: {e}"))?;
    if n == 0 || i >= n {
        return Err(format!("--shard {s:?}: need 0 <= I < N"));
    }
    Ok((i, n))
}
