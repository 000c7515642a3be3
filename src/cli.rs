//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// descry: computer-vision training pipelines as YAML graphs of operators.
#[derive(Debug, Parser)]
#[command(name = "descry", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Colour in messages: auto (on a terminal, unless NO_COLOR is set), always or never.
    #[arg(long, value_enum, default_value_t = ColorChoice::Auto, global = true)]
    pub color: ColorChoice,
    /// Only warnings and errors: no progress bars, no info lines (a run's tables still print).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More log lines: -v for debug, -vv for trace (`--log` sets a filter of its own).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
}

/// When to colour messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ColorChoice {
    /// On a terminal, unless the NO_COLOR environment variable is set and not empty.
    Auto,
    /// Always (also into a pipe or a file).
    Always,
    /// Never.
    Never,
}

/// How descry talks: colour, and how much it says. Made once from the global flags.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Output {
    /// Colour stderr's messages.
    pub color: bool,
    /// `-q`: warnings and errors only.
    pub quiet: bool,
    /// `-v` count.
    pub verbose: u8,
}

impl Output {
    /// The output style of `cli`, given whether stderr is a terminal and NO_COLOR's value.
    pub fn new(cli: &Cli, terminal: bool, no_color: Option<&std::ffi::OsStr>) -> Output {
        let color = match cli.color {
            ColorChoice::Always => true,
            ColorChoice::Never => false,
            ColorChoice::Auto => terminal && no_color.is_none_or(|v| v.is_empty()),
        };
        Output { color, quiet: cli.quiet, verbose: cli.verbose }
    }

    /// The log filter: `--log` when given other than its default, else from -q / -v.
    pub fn log_filter(&self, given: &str) -> String {
        match (given, self.quiet, self.verbose) {
            (g, _, _) if g != DEFAULT_LOG => g.to_string(),
            (_, true, _) => "warn".into(),
            (_, _, 0) => DEFAULT_LOG.into(),
            (_, _, 1) => "debug".into(),
            _ => "trace".into(),
        }
    }

    /// The same flags for a child `descry` process (a sweep's variants).
    pub fn child_args(&self) -> Vec<String> {
        let mut args = vec!["--color".to_string(), if self.color { "always" } else { "never" }.to_string()];
        if self.quiet {
            args.push("--quiet".into());
        }
        args.extend(std::iter::repeat_n("--verbose".to_string(), self.verbose as usize));
        args
    }
}

/// `--log`'s default filter.
pub const DEFAULT_LOG: &str = "info";

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate and run a graph, writing a run directory.
    Run(RunArgs),
    /// Check a graph without running it (exit code 2 when invalid; runs no plugin code).
    ///
    /// Plugins are known by the manifests remembered when descry last loaded them, unless
    /// `--load-plugins` is given.
    Validate {
        /// The graph and its overrides.
        #[command(flatten)]
        graph: GraphArgs,
        /// Load the graph's plugins to check them, running their code (trust them first).
        #[arg(long)]
        load_plugins: bool,
    },
    /// Print a graph as a Mermaid flowchart, a Graphviz digraph or resolved YAML.
    ///
    /// No plugin code runs, as in `validate`.
    Graph {
        /// The graph and its overrides.
        #[command(flatten)]
        graph: GraphArgs,
        /// Output format.
        #[arg(long, value_enum, default_value_t = GraphFormat::Mermaid)]
        format: GraphFormat,
        /// Load the graph's plugins, running their code (as in `validate`).
        #[arg(long)]
        load_plugins: bool,
    },
    /// Render videos with exact ground truth into dataset folders (format v1).
    Render(RenderArgs),
    /// Run the variants of a graph's `sweep:` section and tabulate them.
    Sweep(SweepArgs),
    /// Turn a run directory into one self-contained HTML page (tables, figures, images).
    Report {
        /// The run directory (`descry run` prints it).
        run_dir: PathBuf,
        /// Where to write the page (default: RUN_DIR/report.html).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Put two run directories side by side on one HTML page: the figures of the
    /// evaluations both hold (with the difference), their tables, images and videos.
    Compare {
        /// The first run directory (A).
        run_a: PathBuf,
        /// The second run directory (B).
        run_b: PathBuf,
        /// Where to write the page (neither run's folder is written to).
        #[arg(long, default_value = "compare.html")]
        out: PathBuf,
    },
    /// Serve a correspondence viewer of a run on 127.0.0.1: two frames with their descriptor
    /// images; click a pixel of A to see B's distance heatmap, best and true match.
    View {
        /// The run directory (its io.write_descriptors nodes' `.npy` descriptors).
        run_dir: PathBuf,
        /// Port on 127.0.0.1 (0: any free one, printed).
        #[arg(long, default_value_t = 8707)]
        port: u16,
    },
    /// Write a trained descriptor network out of descry: an ONNX model (OpenCV dnn, ONNX
    /// Runtime) for one input size, or SafeTensors in PyTorch layout.
    Export {
        /// A run directory (its train.fit node's last checkpoint) or a checkpoint file
        /// (`.safetensors`, as train.fit writes them).
        source: PathBuf,
        /// Write the network as an ONNX model (opset 13) to this file.
        #[arg(long, required_unless_present = "torch")]
        onnx: Option<PathBuf>,
        /// Write the network as SafeTensors in PyTorch layout (torchvision names for the
        /// encoder) to this file; docs/cli.md has the name table and a PyTorch loader.
        #[arg(long)]
        torch: Option<PathBuf>,
        /// Input size WxH the model is written for (default: the run's frame size).
        #[arg(long, value_parser = parse_size)]
        size: Option<[u32; 2]>,
        /// In a run with several train.fit nodes, the one to export.
        #[arg(long)]
        node: Option<String>,
    },
    /// Benchmarks that print figures.
    Bench {
        /// Which benchmark.
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Inspect and clean the node cache.
    Cache {
        /// What to do.
        #[command(subcommand)]
        command: CacheCommand,
        /// Cache folder (default: `$DESCRY_CACHE_DIR`, else the user's cache folder).
        #[arg(long, value_name = "DIR", global = true)]
        cache_dir: Option<PathBuf>,
        /// The remote tier for `push` and `pull`: `s3://BUCKET/PREFIX` (default:
        /// `$DESCRY_CACHE_REMOTE`).
        #[arg(long, value_name = "URL", global = true)]
        cache_remote: Option<String>,
    },
    /// List and describe operators.
    Ops {
        /// What to show.
        #[command(subcommand)]
        command: OpsCommand,
        /// Also load the operators of this plugin library (repeatable).
        #[arg(long = "plugin", value_name = "PATH", global = true)]
        plugins: Vec<PathBuf>,
        /// Also load the operators of this exec plugin, a command line split at spaces, run
        /// in the current folder (repeatable): `--exec 'python3 my_op.py'`.
        #[arg(long = "exec", value_name = "COMMAND", global = true)]
        execs: Vec<String>,
    },
}

/// A graph file plus its presets and `--set` overrides.
#[derive(Debug, Args)]
pub struct GraphArgs {
    /// The graph file (YAML).
    pub file: PathBuf,
    /// Apply a preset of the graph file's `presets:` section (repeatable, in order; before
    /// the `--set` overrides). `descry validate FILE` lists them.
    #[arg(long = "preset", value_name = "NAME")]
    pub presets: Vec<String>,
    /// Override a value before validation: `node.params.x=V`, `node.op=family.name`, `vars.x=V`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Load the operators of a plugin library (repeatable; graphs may also list `plugins:`).
    #[arg(long = "plugin", value_name = "PATH")]
    pub plugins: Vec<PathBuf>,
}

/// How a run uses the node cache.
#[derive(Debug, Args, Clone, Default)]
pub struct CacheArgs {
    /// Run every node and store nothing (the cache is neither read nor written).
    #[arg(long)]
    pub no_cache: bool,
    /// Cache folder (default: `$DESCRY_CACHE_DIR`, else the user's cache folder).
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// A second cache tier behind the folder, shared by machines: `s3://BUCKET/PREFIX`
    /// (default: `$DESCRY_CACHE_REMOTE`; endpoint and credentials from the standard AWS
    /// variables and files). Lookups try the folder, then the remote; stores go to both.
    #[arg(long, value_name = "URL")]
    pub cache_remote: Option<String>,
}

impl CacheArgs {
    /// The remote tier asked for: `--cache-remote`, else `$DESCRY_CACHE_REMOTE`.
    pub fn remote(&self) -> Option<String> {
        remote_or_env(self.cache_remote.clone())
    }
}

/// `given` (a `--cache-remote` URL), else `$DESCRY_CACHE_REMOTE` when set.
pub fn remote_or_env(given: Option<String>) -> Option<String> {
    given.or_else(|| std::env::var("DESCRY_CACHE_REMOTE").ok().filter(|v| !v.is_empty()))
}

/// `descry cache` subcommands.
#[derive(Debug, Subcommand)]
pub enum CacheCommand {
    /// List the entries, most recently used first, with their size and operator.
    Ls,
    /// Remove entries: unused for longer than `--older-than`, then the least recently
    /// used until the cache fits `--max-size`; or `--all`.
    Gc {
        /// Age limit since last use, e.g. `30d`, `12h`, `90m` (default 30d; `none` keeps all ages).
        #[arg(long, default_value = "30d", value_parser = parse_age)]
        older_than: Limit<std::time::Duration>,
        /// Size limit, e.g. `20G`, `500M` (default 20G; `none` for no limit).
        #[arg(long, default_value = "20G", value_parser = parse_bytes)]
        max_size: Limit<u64>,
        /// Remove every entry.
        #[arg(long)]
        all: bool,
    },
    /// Upload every local entry the remote tier (`--cache-remote`) lacks.
    Push,
    /// Download every entry of the remote tier (`--cache-remote`) the local folder lacks.
    Pull,
}

/// A limit, or `none`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit<T>(pub Option<T>);

/// Parses `30d`, `12h`, `90m`, `45s` or `none`.
fn parse_age(s: &str) -> Result<Limit<std::time::Duration>, String> {
    if s == "none" {
        return Ok(Limit(None));
    }
    let (num, unit) = s.split_at(s.find(|c: char| !c.is_ascii_digit() && c != '.').unwrap_or(s.len()));
    let n: f64 = num.parse().map_err(|_| format!("`{s}` is not an age like 30d, 12h, 90m or none"))?;
    let secs = match unit {
        "d" => 86400.0,
        "h" => 3600.0,
        "m" => 60.0,
        "s" | "" => 1.0,
        _ => return Err(format!("unknown unit `{unit}` in `{s}`: use d, h, m or s")),
    };
    Ok(Limit(Some(std::time::Duration::from_secs_f64(n * secs))))
}

/// Parses `20G`, `500M`, `64K`, a byte count, or `none`.
pub fn parse_bytes(s: &str) -> Result<Limit<u64>, String> {
    if s == "none" {
        return Ok(Limit(None));
    }
    let (num, unit) = s.split_at(s.find(|c: char| !c.is_ascii_digit() && c != '.').unwrap_or(s.len()));
    let n: f64 = num.parse().map_err(|_| format!("`{s}` is not a size like 20G, 500M or none"))?;
    let mult = match unit.trim_end_matches(['B', 'b', 'i']) {
        "" => 1.0,
        "K" | "k" => 1024.0,
        "M" | "m" => 1024.0 * 1024.0,
        "G" | "g" => 1024.0 * 1024.0 * 1024.0,
        "T" | "t" => 1024.0f64.powi(4),
        _ => return Err(format!("unknown unit `{unit}` in `{s}`: use K, M, G or T")),
    };
    Ok(Limit(Some((n * mult) as u64)))
}

/// Arguments of `descry sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The graph file with a `sweep:` section.
    pub file: PathBuf,
    /// Apply a preset of the graph file to every variant (as in `descry run`).
    #[arg(long = "preset", value_name = "NAME")]
    pub presets: Vec<String>,
    /// Override a value of every variant (as in `descry run`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Vary a value over a list, like a `grid:` entry (repeatable; combined with the
    /// graph's `sweep:` section, if any): `--sweep 'flow.op=[flow.farneback, flow.dis]'`.
    #[arg(long = "sweep", value_name = "KEY=[V1, V2]")]
    pub sweep: Vec<String>,
    /// Load the operators of a plugin library (repeatable).
    #[arg(long = "plugin", value_name = "PATH")]
    pub plugins: Vec<PathBuf>,
    /// Sweep directory, one run directory per variant inside (default: `runs/<graph>-sweep`);
    /// running again continues where it stopped.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// List the variants (validated) and what is done already, run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Replace the runs in the sweep directory that another sweep left (variants whose
    /// resolved graph differs from the one asked for now, and variant folders past the
    /// sweep's count); without it such a sweep directory is refused.
    #[arg(long)]
    pub overwrite: bool,
    /// Worker threads of each run.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Do not draw progress bars.
    #[arg(long)]
    pub no_progress: bool,
    /// Run only these nodes of every variant and the nodes they read from (as in `descry run`).
    #[arg(long, value_name = "NODE", value_delimiter = ',')]
    pub only: Vec<String>,
    /// Variants run at the same time: locally each with `--threads` workers (default cores /
    /// jobs; default 1 job); on Slurm the job array's cap (`%N`; default none).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Where the variants run: `local` (child processes here) or `slurm` (one job array
    /// submitted with `sbatch`, each task running its variant into the sweep directory, which
    /// must be on a filesystem the compute nodes share).
    #[arg(long, value_enum, default_value_t = Executor::Local)]
    pub executor: Executor,
    /// An option passed on to `sbatch` (repeatable), e.g. `--sbatch-arg=--partition=gpu`
    /// or `--sbatch-arg=--cpus-per-task=8` (each task then runs with that many threads).
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// The figure the results tables lead with and sort by: fp_image, fp_object, median_px,
    /// pck3, pck5 or pck10 (default: fp_object when every evaluation has object masks, else
    /// fp_image). Every figure is in the last table and in results.csv either way.
    #[arg(long, value_name = "NAME")]
    pub metric: Option<String>,
    /// Node cache use (shared by all variants: unchanged upstream nodes are computed once).
    #[command(flatten)]
    pub cache: CacheArgs,
}

impl SweepArgs {
    /// Variants run side by side here (`--jobs`, default 1).
    pub fn local_jobs(&self) -> usize {
        self.jobs.unwrap_or(1)
    }
}

/// Where a sweep's variants run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Executor {
    /// `descry run` child processes on this machine.
    #[default]
    Local,
    /// A Slurm job array, one task per variant.
    Slurm,
}

/// Arguments of `descry run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The graph and its overrides.
    #[command(flatten)]
    pub graph: GraphArgs,
    /// Run directory (default: `runs/<graph name>-<UTC time>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace a run that already exists in `--out`.
    #[arg(long)]
    pub overwrite: bool,
    /// Continue an interrupted run in its run directory: the graph (with its overrides) must
    /// resolve to the one that run started with; nodes that saved state (training) go on
    /// from it and give the same results as an uninterrupted run.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["out", "overwrite"])]
    pub resume: Option<PathBuf>,
    /// Start a new run (in `--out`) from an earlier run's saved state: for a graph that
    /// differs from that run's only in growable params (`train.fit` epochs, `sample.pairs`
    /// draws), training goes on from where it ended and gives what an uninterrupted run of
    /// this graph gives.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "resume")]
    pub extend: Option<PathBuf>,
    /// Backend of every node that has a `backend` param (training, inference): flex, tch in a
    /// build with the `tch` feature, or cuda with the `cuda` feature. The same as `--set <node>.params.backend=…` for each.
    #[arg(long)]
    pub backend: Option<String>,
    /// Worker threads (default: number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only these nodes and the nodes they read from, directly or not (repeat, or
    /// separate with commas; `*` matches any run of characters: `--only 'e2_ours_*'`).
    /// Each node computes what it computes in the whole graph (same seed, same cache key).
    #[arg(long, value_name = "NODE", value_delimiter = ',')]
    pub only: Vec<String>,
    /// Log filter, e.g. `info`, `debug`, `descry_graph=trace` (tracing env-filter syntax;
    /// `-q` and `-v` choose one too).
    #[arg(long, default_value = DEFAULT_LOG)]
    pub log: String,
    /// A failed node stops only the nodes that read from it; the others run to their end and
    /// write their results (the exit code is still 1, and the summary names every failure).
    #[arg(long)]
    pub keep_going: bool,
    /// The SHA-256 of the resolved graph this run must have (a sweep passes it to each
    /// variant): refused when the graph file changed after the sweep validated it.
    #[arg(long, hide = true, value_name = "SHA256")]
    pub expect_resolved: Option<String>,
    /// Do not draw progress bars.
    #[arg(long)]
    pub no_progress: bool,
    /// Node cache use.
    #[command(flatten)]
    pub cache: CacheArgs,
}

/// Output format of `descry graph`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum GraphFormat {
    /// Mermaid flowchart.
    Mermaid,
    /// Graphviz dot.
    Dot,
    /// The resolved graph (presets, overrides and variables applied), as a run's
    /// `graph.yaml` records it.
    Yaml,
}

/// Subcommands of `descry ops`.
#[derive(Debug, Subcommand)]
pub enum OpsCommand {
    /// One line per operator.
    List,
    /// Every port and param of one operator, with types, defaults and docs.
    Describe {
        /// Operator name, e.g. `source.images`.
        name: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Dataset presets of `descry render`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RenderPreset {
    /// The paper's setting: drill and figure, each in front of two backgrounds, strongly
    /// varying light; first half of each video train, second half test.
    Paper,
    /// One video of `--object` in front of `--background`.
    Single,
}

/// Arguments of `descry render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Output folder: one dataset folder per video, plus the generated graph `render.yaml`.
    #[arg(long)]
    pub out: PathBuf,
    /// What to render.
    #[arg(long, value_enum, default_value_t = RenderPreset::Single)]
    pub preset: RenderPreset,
    /// Object of the single preset: drill, figure, sphere or an OBJ file.
    #[arg(long, default_value = "drill")]
    pub object: String,
    /// Background of the single preset: office, clutter, plain or an image file.
    #[arg(long, default_value = "office")]
    pub background: String,
    /// Frames per video (default: 60 for paper, 30 for single).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Frame size WIDTHxHEIGHT (default 320x240).
    #[arg(long, default_value = "320x240", value_parser = parse_size)]
    pub size: [u32; 2],
    /// Seed of trajectories, lights and textures.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Anti-aliasing samples per pixel along each axis.
    #[arg(long, default_value_t = 2)]
    pub antialias: u32,
    /// Light variation over each video, 0 (fixed) to 1 (default: 1 for paper, 0.5 for single).
    #[arg(long)]
    pub light_variation: Option<f32>,
    /// Worker threads (default: number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Replace datasets that already exist in `--out`.
    #[arg(long)]
    pub overwrite: bool,
    /// Do not draw progress bars.
    #[arg(long)]
    pub no_progress: bool,
}

/// Parses `WIDTHxHEIGHT`.
fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s.split_once(['x', 'X', '×']).ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT, e.g. 320x240"))?;
    let parse = |v: &str| v.trim().parse::<u32>().map_err(|_| format!("`{v}` in `{s}` is not a whole number"));
    Ok([parse(w)?, parse(h)?])
}

/// Benchmarks.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The node cache: a 3-variant flow sweep (render → flow → sample → train → describe →
    /// eval) cold, then again with a downstream param changed; prints both times and the ratio.
    Cache {
        /// Training epochs per variant.
        #[arg(long, default_value_t = 4)]
        epochs: usize,
        /// Frame size WIDTHxHEIGHT.
        #[arg(long, default_value = "96x72", value_parser = parse_size)]
        size: [u32; 2],
    },
    /// Rendering speed (frames/s with full ground truth) per object, size and thread count.
    Render {
        /// Frames rendered per measurement.
        #[arg(long, default_value_t = 24)]
        frames: usize,
    },
    /// Flow accuracy (EPE against exact flow) and speed per flow operator; graph overhead;
    /// thread scaling; segmenter IoU.
    Flow {
        /// Frames per rendered video.
        #[arg(long, default_value_t = 10)]
        frames: usize,
        /// Also measure `segment.onnx` with this model (threshold mode, ImageNet normalisation).
        #[arg(long)]
        onnx_model: Option<PathBuf>,
    },
    /// Training step time and peak memory of the FCN per size (with the PyTorch reference
    /// when its script is given), the loss's share of a step, and `sample.pairs` speed.
    Train {
        /// Frame sizes WIDTHxHEIGHT, comma-separated.
        #[arg(long, value_delimiter = ',', value_parser = parse_size, default_value = "160x120,320x240,640x480")]
        sizes: Vec<[u32; 2]>,
        /// Encoder: resnet18, resnet34 or mobilenetv2.
        #[arg(long, value_parser = descry_operators::learn::fcn::Encoder::parse, default_value = "resnet34")]
        encoder: descry_operators::learn::fcn::Encoder,
        /// Decoder layout: plain (the reference script's, so the ratio compares one workload),
        /// batchnorm (descry's default in `model.fcn`) or resize (batchnorm's with
        /// resize-convolutions).
        #[arg(long, value_parser = descry_operators::learn::fcn::Decoder::parse, default_value = "plain")]
        decoder: descry_operators::learn::fcn::Decoder,
        /// Timed steps per size.
        #[arg(long, default_value_t = 3)]
        steps: usize,
        /// Untimed warm-up steps per size.
        #[arg(long, default_value_t = 1)]
        warmup: usize,
        /// The PyTorch reference script (torch_fcn_step.py) to run beside, same sizes.
        #[arg(long)]
        torch_script: Option<PathBuf>,
        /// Python interpreter for the reference.
        #[arg(long, default_value = "python3")]
        python: String,
        /// Backends to measure, comma-separated (default: all this build has).
        #[arg(long, value_delimiter = ',', value_parser = descry_operators::learn::backend::Backend::parse)]
        backends: Vec<descry_operators::learn::backend::Backend>,
        /// Print only the step times, one JSON line per size and backend (for scripts and
        /// `cargo xtask bench alloc`); skips the reference, the loss share and the sampler.
        #[arg(long)]
        json: bool,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ages_and_sizes_parse() {
        assert_eq!(parse_age("30d").unwrap().0, Some(std::time::Duration::from_secs(30 * 86400)));
        assert_eq!(parse_age("90m").unwrap().0, Some(std::time::Duration::from_secs(5400)));
        assert_eq!(parse_age("none").unwrap().0, None);
        assert!(parse_age("3w").unwrap_err().contains("unknown unit"));
        assert_eq!(parse_bytes("20G").unwrap().0, Some(20 << 30));
        assert_eq!(parse_bytes("500MiB").unwrap().0, Some(500 << 20));
        assert_eq!(parse_bytes("123").unwrap().0, Some(123));
        assert!(parse_bytes("lots").is_err());
    }
}
