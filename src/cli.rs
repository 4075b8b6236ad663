//! Command-line types (clap derive): [`Cli`] and its [`Command`]s, one argument struct per
//! subcommand, and the shared groups [`WorldArgs`], [`PlannerArgs`], [`ModelArgs`] and
//! [`SamplerArgs`]. The help texts here are the tool's reference.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// The ReorientDiff reorientation planner, in a simulated world.
///
/// A top-down RGB-D view of a pile of YCB objects and a sentence go in; the object ends up on
/// the shelf at the level and facing the sentence asks for, through an intermediate
/// reorientation pose when no suction grasp serves both the pile and the shelf.
#[derive(Debug, Parser)]
#[command(name = "reorient", version, after_help = CLI_HELP)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

const CLI_HELP: &str = "\
Planners: random, random-ik (random, each candidate checked with IK first as the learned
planners' are), search (an oracle that may reset the world), reorientdiff,
reorientdiff-noguide, reorientbot (ReorientBot's two stages with its own networks; in-process
only), m1m2-grid (the last four need the models in models/).

Quick start:
  reorient scene --seed 3                            what scene 3 holds, and its four tasks
  reorient render --seed 3 --out scene.png           the camera's view and the shelf
  reorient episode --seed 3 --planner reorientdiff   one task run in physics
  reorient launch                                    the demo scene set through the graph
  reorient eval --tasks 12 --seeds 1 --out eval/     a small run of the paper's protocol

Environment:
  REORIENT_MODELS_DIR  models directory when --models is not given (default: models/)
  ORT_DYLIB_PATH       libonnxruntime.so to load (default: the cache scripts/setup-ort fills,
                       $REORIENT_CACHE_DIR, else $XDG_CACHE_HOME/reorient, else ~/.cache/reorient)

Every command exits 0 on success and 1 with a message on error (bad input names the file and
line). Scenes, episodes and data sets are reproducible from their seeds on one machine.
`reorient <command> --help` gives each command's arguments, output and an example.";

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Draw one scene and task to a PNG panel: RGB, depth, segmentation, heightmap, shelf.
    #[command(after_help = RENDER_HELP)]
    Render(RenderArgs),
    /// Print a generated scene (pile, shelf contents, tasks).
    #[command(after_help = SCENE_HELP)]
    Scene(SceneArgs),
    /// Run one task of a scene with a planner, in physics, and report the outcome.
    #[command(after_help = EPISODE_HELP)]
    Episode(EpisodeArgs),
    /// Generate training data: scenes, observations and labelled reorientation candidates.
    #[command(after_help = DATAGEN_HELP)]
    Datagen(DatagenArgs),
    /// Run perception on a scene's camera frame, as the perception process does.
    #[command(after_help = PERCEIVE_HELP)]
    Perceive(PerceiveArgs),
    /// Perception on a file of sentences with their expected answers, over held-out scenes.
    #[command(after_help = LANGUAGE_HELP)]
    Language(LanguageArgs),
    /// Success rates and planning times of planners on many held-out tasks, in-process.
    #[command(after_help = EVAL_HELP)]
    Eval(EvalArgs),
    /// Write a scene set (frames, task prompts, scene truths) to MCAP for camera-replay.
    #[command(after_help = SCENES_HELP)]
    Scenes(ScenesArgs),
    /// Run the process graph of a launch file, record it, report outcomes and latency.
    #[command(after_help = LAUNCH_HELP)]
    Launch(LaunchArgs),
    /// Re-run a recorded run through the process graph and compare every output byte for byte.
    #[command(after_help = REPLAY_HELP)]
    Replay(ReplayArgs),
    /// Feed a recording's frames, prompts and scene truths into a running graph.
    #[command(after_help = PLAY_HELP)]
    Play(PlayArgs),
    /// Replay a scene set through the launched graph for each planner; latency and success.
    #[command(after_help = BENCH_HELP)]
    Bench(BenchArgs),
    /// Latency profile of a recorded run: stages, critical path, budget violations, trace.
    #[command(after_help = PROFILE_HELP)]
    Profile(ProfileArgs),
    /// Compare two runs (recordings, bench or eval outputs): latency per stage, success, outcomes.
    #[command(after_help = COMPARE_HELP)]
    Compare(CompareArgs),
    /// The chaos soak: the graph under seeded SIGKILLs and pauses of its processes; what held.
    #[command(after_help = SOAK_HELP)]
    Soak(SoakArgs),
    /// Make a CA and one certificate per host for a graph across machines (quic/ endpoints).
    #[command(after_help = CERTS_HELP)]
    Certs(CertsArgs),
}

const CERTS_HELP: &str = "\
Writes DIR/ca.pem, and per host DIR/HOST.pem (its certificate, common name HOST, signed by the
CA, valid 365 days) and DIR/HOST.key (its private key, mode 0600). The CA's own key is not kept:
to add a host, make a new set. Copy ca.pem, HOST.pem and HOST.key to each machine, name them
in its [host.HOST] table (ca, certificate, key) or pass --certs DIR to reorient launch. A host
whose certificate the CA did not sign is refused at the TLS handshake, and each host may
publish only the topics the launch file gives it. Never commit the keys.

Example: reorient certs --hosts arm,gpu --out certs";

/// `reorient certs`.
#[derive(Debug, Args)]
pub struct CertsArgs {
    /// The hosts, comma-separated (the launch file's `[host.NAME]` names).
    #[arg(long, value_delimiter = ',', required = true)]
    pub hosts: Vec<String>,
    /// Directory to write the files into (made if missing).
    #[arg(long)]
    pub out: PathBuf,
}

const RENDER_HELP: &str = "\
The panel: RGB, depth, segmentation (target outlined), heightmap, target mask, and the shelf
with the placement target in magenta. With --episode a second row: the target where it was
picked (yellow), the reorientation pose (magenta) and where it settled (cyan), the final pose
on the shelf, and a green or red verdict tile. Same seed, same bytes.

Example: reorient render --seed 3 --task-index 1 --episode --planner search --out ep.png";

const SCENE_HELP: &str = "\
The summary lists the pile's objects and their visibility, the shelf's contents and the four
tasks. --json prints {\"seed\", \"objects\": [{\"class\", \"position\", \"quaternion\"}],
\"shelf_objects\", \"tasks\": [{\"prompt\", \"target_index\", \"target_class\", \"reference\",
\"level\", \"face\", \"template\", \"visible_fraction\", \"placement\"}], \"pile\"}; positions in
metres in the world frame (z up, robot base at the origin), quaternions [x, y, z, w].

Example: reorient scene --seed 3 --json";

const EPISODE_HELP: &str = "\
The episode: the camera frame, a direct pick-and-place when one grasp serves both ends, else the
planner's reorientation candidates tried in order (pick, put down, settle, regrasp, insert into
the shelf); an object that settles where no regrasp serves is picked up again, up to 3
reorientations. Success: AUC > 0.9 of the final pose against the target and the label within
20 deg of the commanded facing.

--json prints the outcome: planner, seed, task_index, episode_seed, needs_reorientation,
reorient_success, place_success, success, failure (null, or one of no_pick_grasp,
no_place_grasp, no_ik, no_path, collision, grasp_lost, left_table, wrong_facing, not_placed,
no_candidate), planning_ms (camera frame -> first executable plan), ik_ms, rrt_ms,
foresight_ms and foresight_drops (the drops simulated to foresee where a released object
rests), sim_ms, total_ms, candidates_tried, reorientations, replanning_ms (null when the
object was never picked up again), adds_auc, facing_error_deg, reorientation_pose, settled_pose, final_pose,
placement; the learned planners add perception_ms, grasps_ms,
sampling_ms, motion_planning_ms and planner_note (e.g. why perception found no target).

Example: reorient episode --seed 100004 --task-index 2 --planner reorientdiff --json";

const DATAGEN_HELP: &str = "\
For each scene (seeds B..B+N, one task each): the camera frame, heightmap, target mask,
sentence and placement, and K reorientation candidates from ReorientBot's grid labelled M1
(pick and carry feasible) and M2 (regrasp and place feasible) by IK and collision checks; every
E-th candidate is also executed in physics to check the labels. Written as shards of 16 scenes
(shard-NNNNN.npz + .json sidecar) and index.json; resumable, splittable with --shard, bit for
bit reproducible. Ends with a summary table. The training package reads DIR:
uv run --project training reorient-train all --data DIR --out models/

Example: reorient datagen --scenes 64 --out data/";

const LANGUAGE_HELP: &str = "\
Each sentence of the file (TOML, [[sentence]] with text and class = YCB id, or refers =
heaviest / lightest / largest / smallest, with level and face; or class = \"absent\" for
nothing in the catalogue)
is asked of scenes where its object is a possible target, and must be answered with its
class, level and face; a named object is also asked of a scene without it, and nothing in the
catalogue must be refused as such. The same scenes are asked the data generator's template
sentence for the same answer, the baseline. Prints a table by kind: right, wrong object, wrong
level or face, refused wrongly, answered wrongly, refused for the other reason, and
perception's time. --out DIR writes language.md, language.json and trials.jsonl (one line per
sentence and scene).

Example: reorient language --seed-base 100000 --scenes 60 --out runs/language";

const PERCEIVE_HELP: &str = "\
Perception: the sentence read by the text encoder (which object or relative reference, level
and face) and restated as a training template; the heightmap from depth; the scene-task
network's target, mask, level and face; a relative reference (heaviest, lightest, largest,
smallest) is resolved by naming each class, and the target's pile pose is estimated from the
mask. The answer is refused (target null, with the reason) for an empty prompt, one naming no
known object, an object the network does not find, low confidence, an empty mask, a failed
pose estimate, or a pose that shows the object is not there.

--json prints {prompt, asked (the restated sentence), target (YCB id or null), predicted,
confidence, level, face, mask_pixels, placement, pose (or null), mask_iou, inlier_fraction,
see_through, reason (null or why), perception_ms}.

Example: reorient perceive --seed 100004 --prompt \"place the heaviest object on the top shelf facing left\"";

const EVAL_HELP: &str = "\
The paper's protocol: N held-out scene-task settings balanced over the six target objects and
four faces, each run with S episode seeds in parallel; a task succeeds if any seed does. The
committed models saw scene seeds below 2560; their settings were chosen on seeds 20000+.

DIR gets episodes.jsonl (one line per finished episode: rerunning the same command resumes),
table.md and table.json (reorient / place / overall success, single-seed success, planning time
mean / p50 / p99 and its split per stage, the share of episodes picked up again from a settle,
their replanning time, and success with one reorientation, the paper's method), and the plot
success_vs_time.svg / .png. The full run (120 x 3 x 5 planners) takes 6-14 minutes on 2 cores.

Example: reorient eval --planners reorientdiff,m1m2-grid --tasks 120 --seeds 3 --out eval/";

const SCENES_HELP: &str = "\
Each (setting, episode seed) is one episode of the set: its camera frame, its prompt with the
shelf map and its scene truth (for the executor, which stands in for the world). Capture times
are one second apart. The committed set recordings/demo.mcap holds 8 episodes.

Example: reorient scenes --count 8 --out recordings/demo.mcap";

const LAUNCH_HELP: &str = "\
Starts the processes of FILE (camera-replay, perception, grasp, sampler, executor, recorder) in
dependency order, each once the ones it waits for are ready, with their logs prefixed; restarts
a failed process by its policy. Prints one line per episode and a summary: success, planning
p50 / p99 against the budget, interrupted episodes, restarts, leftover shared memory and the
recording's per-topic counts. Stops on Ctrl-C or when camera-replay is done, and exits non-zero
when a process failed for good. The process binaries are found next to this one (build them
with cargo build --release --workspace --bins); scripts/demo builds and runs this.

A launch file with [host.NAME] tables (launch.two-hosts.toml) spans hosts joined by Zenoh:
--host NAME --run RUN runs one host's processes and its bridge (give every host's launcher the
same RUN); without --host every host runs here, each under a launcher of its own. Hosts joined
by quic/ (or tls/) endpoints authenticate each other with certificates of one CA: make them with reorient
certs and give each host its files ([host.NAME] ca, certificate, key, or --certs DIR); with
every host here and none given, the run makes a throw-away CA of its own. Plain tcp/ endpoints
are allowed on loopback only. --live [ADDR] serves the recording's Foxglove views over
WebSocket (default 127.0.0.1:8765; connect Foxglove to ws://ADDR, subprotocol foxglove.sdk.v1),
on a graph across hosts from the recorder's host (or --live-host NAME), every topic included.

Example: reorient launch --planner m1m2-grid --record runs/grid.mcap
Example: reorient launch launch.two-hosts.toml --episodes 2";

const SOAK_HELP: &str = "\
Runs the launch file's graph once per schedule seed with every core kept busy, and while each
run goes on injects a seeded schedule of faults into its processes, one every 1.5 to 4 s:
SIGKILL of a process the launcher restarts (perception, grasp, sampler, executor, world), or
SIGSTOP and, 0.2 to 2 s later, SIGCONT of any process (the recorder, camera-replay and, on a
graph across hosts, the bridges too; each run's first fault, once its first episode is
accounted for, pauses the recorder, or across hosts a bridge). After each run it checks what
a run guarantees: every episode accounted for exactly once (an outcome, or interrupted with the
process to blame), the recording holding every message the launcher counted published, no
shared memory left, and replay --verify identical on the finished episodes. Prints a table per run and the totals
(kills by process, pauses, restarts, messages lost, episodes told twice); exits 1 naming every
guarantee broken. A process whose restarts run out stops its run: that is the restart policy,
and the episodes never started are not owed an account.

Example: reorient soak --seeds 3 --episodes 6 --out runs/soak
Example: reorient soak launch.two-hosts.toml --seeds 1";

const REPLAY_HELP: &str = "\
Re-runs the run's camera inputs through a fresh graph with the run's planner and compares every
message of every topic byte for byte (header timestamps and Outcome.planning_ms aside); prints
a table per topic. Identical on one machine or one CPU type: ONNX Runtime's kernels depend on
the instruction set.

Example: reorient replay runs/<time>.mcap --verify";

const PLAY_HELP: &str = "\
The graph must have been started with reorient launch --no-camera, which prints the run's
name. Lock-step by default: the next episode once the last one's outcome arrived.

Example: reorient play recordings/demo.mcap --run <name> --rate 0.5";

const BENCH_HELP: &str = "\
Runs the scene set through the launched graph once per planner, in this one invocation:
planning (frame captured -> first executable motion plan), end-to-end and per-stage latency
(p50 / p90 / p99 / max), the share within the budget, throughput and success. With
--recorder-overhead each planner also runs without the recorder on the same episodes. DIR gets
bench.md, bench.json and latency.svg / .png.

Example: reorient bench --repeat 2 --recorder-overhead --out bench/";

const PROFILE_HELP: &str = "\
From the run's message headers: per-stage latency distributions and waits, each episode's
critical path, budget violations with the stage to blame, sizes and rates per topic. DIR gets
trace.json (Chrome trace events: open it in Perfetto), timeline.svg / .png and
histogram.svg / .png.

Example: reorient profile runs/<time>.mcap --out profile/";

const COMPARE_HELP: &str = "\
A is the baseline, B the run judged against it; both recorded runs (.mcap), both `reorient bench
--out` directories (or their bench.json), or both `reorient eval --out` directories (or their
episodes.jsonl; table.json alone gives summaries only).

Latency per planner and stage, A -> B: n, p50, p90, p99 (ms, nearest rank), the ratio of the
medians, the Hodges-Lehmann shift (median of B - A over all pairs), Cliff's delta
(P(B > A) - P(B < A)) and the two-sided p of the Mann-Whitney U test (normal approximation, ties
corrected). A recording gives every stage's span, end to end and planning per episode, from its
headers as `reorient profile` does; eval rows give planning, perception, grasps, sampling, motion
planning and the episode's total; bench.json holds summaries only, so nothing is tested there.
Success per planner with 95% Wilson intervals; the episodes whose outcome changed, matched by
episode id (recordings of the same inputs: the same scene truths) or by planner, scene seed, task
index and episode seed (eval rows). For recordings of the same inputs every message of the
episodes both finished is compared as `reorient replay --verify` does, timestamps and
outcome.planning_ms masked, and the first difference is named down to its field.

Exit status 1 when a threshold is crossed, each named on a line starting CROSSED: a stage whose
median in B is over --max-slowdown percent and over --min-slowdown-ms slower than A's with
p < --alpha, a planner whose success rate fell by over --max-success-drop points. Samples too
small for any p to reach --alpha (4 against 4 episodes: 0.030 at best) are noted. --json prints
{a, b, thresholds, latency: [{planner, stage, a, b, median_ratio, shift_ms, cliffs_delta, u, z,
p, significant, flagged}], success: [{planner, a, b, change_pp, flagged}], inputs,
matched_episodes, only_in_a, only_in_b, changed: [{episode, a, b}], messages: {episodes,
sequence_masked, topics, first: {topic, index, episode, offset, field}}, notes, crossed}.

Example: reorient compare runs/last-week.mcap runs/today.mcap --max-slowdown 20 --max-success-drop 10";

/// `reorient compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The baseline: a recorded run, or a `reorient bench` / `reorient eval` output directory.
    pub a: PathBuf,
    /// The run judged against it, of the same kind.
    pub b: PathBuf,
    /// Fail when a stage's median is slower in B by more than PCT percent, significantly.
    #[arg(long, value_name = "PCT")]
    pub max_slowdown: Option<f64>,
    /// With --max-slowdown: a stage must also be slower by more than this many ms.
    #[arg(long, value_name = "MS", default_value_t = 1.0)]
    pub min_slowdown_ms: f64,
    /// Significance level of the Mann-Whitney U test.
    #[arg(long, default_value_t = 0.01)]
    pub alpha: f64,
    /// Fail when a planner's success rate is lower in B by more than PP percentage points.
    #[arg(long, value_name = "PP")]
    pub max_success_drop: Option<f64>,
    /// Print the comparison as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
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
    /// Re-run only the stages after this topic: its recorded messages (and those before it)
    /// are fed in place of the stages that made them. rgbd_frame (the default) re-runs every
    /// stage; scene_task skips perception (whose ONNX kernels depend on the CPU type, so a run
    /// recorded on one CPU verifies on another from grasp on); grasp_set also skips grasp;
    /// pose_batch re-runs the executor alone.
    #[arg(long, default_value = "rgbd_frame", value_parser = ["rgbd_frame", "scene_task", "grasp_set", "pose_batch"])]
    pub from: String,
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
    #[arg(long, value_delimiter = ',', default_value = "reorientdiff,reorientdiff-noguide,m1m2-grid")]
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
    /// What the robot knows: belief (the executor plans from perception) or oracle (the world
    /// process plans from the truth).
    #[arg(long, default_value = "belief")]
    pub regime: episode::Regime,
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
    /// The planning budget, ms [default: the launch file's `[run] budget_ms`]: the share within
    /// it is reported, and an episode planned later counts as no success.
    #[arg(long)]
    pub budget_ms: Option<u64>,
    /// Write `bench.md`, `bench.json` and `latency.svg` / `.png` here.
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
    /// Write `trace.json` (Chrome trace events), the timeline and histogram charts (SVG and PNG) here.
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
    /// The planner of the sampler process: reorientdiff, reorientdiff-noguide, m1m2-grid.
    #[arg(long, default_value = "reorientdiff")]
    pub planner: String,
    /// What the robot knows: belief (the executor plans from perception) or oracle (the world
    /// process plans from the truth: an upper bound).
    #[arg(long, default_value = "belief")]
    pub regime: episode::Regime,
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
    /// The scene set to replay [default: the launch file's `[run] scenes`].
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Leave camera-replay out: the graph runs until Ctrl-C, fed by `reorient play`.
    #[arg(long)]
    pub no_camera: bool,
    /// Run only this host's processes (a launch file with `[host.NAME]` tables), joined to the
    /// other hosts over Zenoh [default: every host, each by its own launcher, on this machine].
    #[arg(long)]
    pub host: Option<String>,
    /// The run's name, the same on every host [default: a new one, unique on this machine].
    #[arg(long)]
    pub run: Option<String>,
    /// A directory of certificates made by `reorient certs` (ca.pem, HOST.pem, HOST.key) for
    /// the hosts whose `[host.NAME]` table names none (quic/ or tls/ endpoints).
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Serve the graph's Foxglove views live over WebSocket on host:port (port 0: any free
    /// port; the process prints the address). Open it in Foxglove while the run goes on. Any
    /// address but loopback lets other machines watch, unauthenticated: it is warned about.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub live: Option<String>,
    /// In a launch file with hosts, the host that serves --live [default: the recorder's host,
    /// else the one whose process ends the run]. It shows every topic, those of the other hosts
    /// included. On separate machines, give every host's launcher the same --live and
    /// --live-host.
    #[arg(long, value_name = "NAME")]
    pub live_host: Option<String>,
}

/// `reorient scenes`.
#[derive(Debug, Args)]
pub struct ScenesArgs {
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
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

impl SamplerArgs {
    pub fn settings(&self) -> evaluation::SamplerSettings {
        evaluation::SamplerSettings {
            steps: self.steps,
            samples: self.samples,
            keep: self.keep,
            w_c: self.w_c,
            w_feas: self.w_feas,
            sigma_g: self.sigma_g,
        }
    }
}

/// One planner and its settings (`render --episode`, `episode`).
#[derive(Debug, Args)]
pub struct PlannerArgs {
    /// Reorientation planner: random, random-ik, search, reorientdiff, reorientdiff-noguide,
    /// reorientbot, m1m2-grid.
    #[arg(long, default_value = "search")]
    pub planner: String,
    /// What the robot knows: belief (what it perceives) or oracle (the simulator's truth, an
    /// upper bound no robot has).
    #[arg(long, default_value = "belief")]
    pub regime: episode::Regime,
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
    #[command(flatten)]
    pub models: ModelArgs,
    #[command(flatten)]
    pub sampler: SamplerArgs,
}

/// `reorient eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Comma-separated planners.
    #[arg(long, default_value = "random,random-ik,m1m2-grid,reorientbot,reorientdiff-noguide,reorientdiff")]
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
    /// Output directory: settings.json, episodes.jsonl (resumable), table.md, table.json,
    /// success_vs_time.svg and .png.
    ///
    /// settings.json records what determines the results (planners, tasks, seeds, seed base,
    /// sampler settings, the models' manifest hash and intra-op threads, the shard); a rerun
    /// into DIR with other settings is refused, naming the fields that differ.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Run only part I of N of the episodes (1 <= I <= N), to split one evaluation across
    /// machines; join the parts with --merge.
    ///
    /// Part I takes every N-th (planner, setting, episode seed) of the list the whole run works
    /// through, from the I-th on, so each part gets its share of every planner. DIR gets that
    /// part's episodes.jsonl (resumable) and tables of that part alone.
    #[arg(long, value_name = "I/N", value_parser = evaluation::parse_shard)]
    pub shard: Option<evaluation::Shard>,
    /// Join the output directories of the runs --shard 1/N .. N/N (comma-separated) into --out:
    /// its episodes.jsonl, settings.json, tables and plots are those of the whole run.
    ///
    /// Nothing is run. Refused when the parts' settings differ (naming the field and both
    /// values), when a part is given twice or missing, or when a part is unfinished. The
    /// settings come from the parts' settings.json, so only --out goes with it.
    #[arg(
        long,
        value_name = "DIR,...",
        value_delimiter = ',',
        conflicts_with_all = [
            "planners", "tasks", "seeds", "seed_base", "shard", "threads", "models", "model_threads", "regime", "realism",
            "steps", "samples", "keep", "w_c", "w_feas", "sigma_g", "sentences",
        ]
    )]
    pub merge: Option<Vec<PathBuf>>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// What the robot knows: belief (what it perceives; `random` and `search` see through the
    /// learned perception) or oracle (the simulator's truth: an upper bound, named in the table).
    #[arg(long, default_value = "belief")]
    pub regime: episode::Regime,
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
    /// Ask each task in a sentence from FILE (a phrasings file such as
    /// benches/phrasings/heldout.toml) instead of the data generator's template: one that asks
    /// for the same target, level and face, by the same kind of reference where the file has
    /// one (else by name), chosen by the scene seed and task index.
    #[arg(long, value_name = "FILE")]
    pub sentences: Option<PathBuf>,
    /// The planning budget, ms: an episode whose plan came later fails (`over_budget`), as it
    /// would for a robot that stops planning at the budget.
    ///
    /// The budget judges the episodes and does not change them, so a finished run is judged
    /// again under another budget by rerunning its command with this option: nothing runs
    /// again, and the tables are rewritten (copy the directory first to keep both).
    /// [default: 1000; with --merge, the budget the shards' tables were judged by]
    #[arg(long)]
    pub budget_ms: Option<f64>,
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

/// `reorient language`.
#[derive(Debug, Args)]
pub struct LanguageArgs {
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
    /// The sentences (default: the committed held-out set, benches/phrasings/heldout.toml).
    #[arg(long)]
    pub prompts: Option<PathBuf>,
    /// Scenes in the pool, from --seed-base on.
    #[arg(long, default_value_t = 60)]
    pub scenes: usize,
    /// First scene seed (validation seeds by default; the test range starts at 900,000).
    #[arg(long, default_value_t = 100_000)]
    pub seed_base: u64,
    /// Scenes each sentence about an object in the pile is asked of.
    #[arg(long, default_value_t = 2)]
    pub per_sentence: usize,
    #[command(flatten)]
    pub models: ModelArgs,
    /// Directory for language.md, language.json and trials.jsonl.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `reorient perceive`.
#[derive(Debug, Args)]
pub struct PerceiveArgs {
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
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
    /// The world: realistic (a noisy camera whose pose is off by a little, physics the robot
    /// does not know, all drawn from the episode seed) or ideal (the robot's exact twin).
    #[arg(long = "world", value_name = "WORLD", default_value = "realistic")]
    pub realism: world::Realism,
    /// Scenes in the whole data set.
    #[arg(long)]
    pub scenes: usize,
    /// Output directory (created; shards already finished there are skipped).
    #[arg(long)]
    pub out: PathBuf,
    /// Generate only part I of N (I from 1 to N) of the data set's shards, every N-th shard
    /// from the I-th, to split one data set across machines (a Slurm array's task id as is).
    #[arg(long, value_name = "I/N", value_parser = evaluation::parse_shard)]
    pub shard: Option<evaluation::Shard>,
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

/// `reorient soak`.
#[derive(Debug, Args)]
pub struct SoakArgs {
    /// The launch file.
    #[arg(default_value = "launch.toml")]
    pub file: PathBuf,
    /// Episodes per run.
    #[arg(long, default_value_t = 6)]
    pub episodes: usize,
    /// Runs, one per schedule seed.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// The first schedule seed (then +1 per run).
    #[arg(long, default_value_t = 1)]
    pub seed_base: u64,
    /// Keep the runs' recordings here (soak-SEED.mcap) [default: a temporary directory].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Leave the cores idle (by default every core runs a busy loop throughout).
    #[arg(long)]
    pub no_load: bool,
    /// Print the launcher's lines as they come.
    #[arg(long)]
    pub verbose: bool,
}
