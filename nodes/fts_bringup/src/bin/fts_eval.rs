//! `fts_eval`: runs scenarios headless through the in-process pipeline (no DDS, deterministic)
//! and prints the paper's Table 1 with achieved errors, stage latencies and per-stage CPU.
//!
//! ```text
//! fts_eval [SCENARIO.yaml ...] [--all] [--duration S] [--seed N] [--report DIR]
//!          [--params FILE]... [--obstacles] [--dds]
//! ```
//! Without a scenario it runs `config/scenarios/docking_approach.yaml`; `--all` runs every file
//! in `config/scenarios/`. `--report DIR` writes one report folder per scenario under DIR.
//!
//! Each stage runs with the parameters its node would get from the launch scripts: its
//! `config/<node>.yaml`, then the scenario's `<scenario>.params.yaml` when there is one (e.g.
//! `hemisphere_sweep.params.yaml`: a hemispheric raster), then every `--params FILE` (ROS 2
//! params files, `node_name: ros__parameters:` or `/**:`).
//!
//! Scenarios with objects besides the target (and every scenario with `--obstacles`) also run
//! the obstacle evaluation ([`fts_bringup::obstacle_eval`]): the obstacle_avoidance library on
//! the same frames, its reported clearance against the exact clearance of the arm to the
//! scenario's objects, stop before contact, false and missed stops, insertion and check times.
//!
//! `--dds` runs each scenario over DDS instead, to measure the transport too: the node binaries
//! as separate processes, started by `launch_scripts/demo.sh` (the demo's own launch, with its
//! `fts_monitor`, private `ROS_DOMAIN_ID` and DDS kept on 127.0.0.1), which prints the same
//! Table 1, the latency from the end of each scan to each stage's output as received over DDS
//! (median and p99), and the CPU of every node process. Not deterministic (wall-clock timing).

use anyhow::{Context as _, bail};
use fts_bringup::node_params::{self, ParamsFiles};
use fts_bringup::obstacle_eval;
use fts_bringup::pipeline::{PipelineConfig, median_p99, run};
use std::path::PathBuf;
use std::process::ExitCode;

struct Args {
    scenarios: Vec<PathBuf>,
    duration_s: f64,
    seed: Option<u64>,
    report: Option<PathBuf>,
    dds: bool,
    params: Vec<PathBuf>,
    obstacles: bool,
}

fn parse() -> anyhow::Result<Args> {
    let mut a = Args {
        scenarios: Vec::new(),
        duration_s: 60.0,
        seed: None,
        report: None,
        dds: false,
        params: Vec::new(),
        obstacles: false,
    };
    let mut it = std::env::args().skip(1);
    let mut all = false;
    while let Some(x) = it.next() {
        match x.as_str() {
            "--all" => all = true,
            "--dds" => a.dds = true,
            "--obstacles" => a.obstacles = true,
            "--params" => {
                let f = PathBuf::from(it.next().context("--params needs a file")?);
                if !f.is_file() {
                    bail!("--params {}: no such file", f.display());
                }
                a.params.push(f);
            }
            "--duration" => {
                let v = it.next().context("--duration needs seconds")?;
                a.duration_s = v
                    .parse()
                    .ok()
                    .filter(|d: &f64| *d > 0.0 && d.is_finite())
                    .with_context(|| format!("--duration {v}: must be > 0 s"))?;
            }
            "--seed" => {
                let v = it.next().context("--seed needs a number")?;
                a.seed = Some(
                    v.parse()
                        .with_context(|| format!("--seed {v}: not an integer"))?,
                );
            }
            "--report" => {
                a.report = Some(PathBuf::from(it.next().context("--report needs a folder")?))
            }
            "-h" | "--help" => {
                println!(
                    "usage: fts_eval [SCENARIO.yaml ...] [--all] [--duration S] [--seed N] [--report DIR] [--params FILE]... [--obstacles] [--dds]"
                );
                std::process::exit(0);
            }
            s if s.starts_with('-') => bail!("unknown option '{s}' (see --help)"),
            s => a.scenarios.push(PathBuf::from(s)),
        }
    }
    if all {
        let mut v: Vec<PathBuf> = std::fs::read_dir("config/scenarios")
            .context("reading config/scenarios (run from the repository root)")?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().is_some_and(|x| x == "yaml")
                    && !p.to_string_lossy().ends_with(".params.yaml")
            })
            .collect();
        v.sort();
        a.scenarios.extend(v);
    }
    if a.scenarios.is_empty() {
        a.scenarios
            .push(PathBuf::from("config/scenarios/docking_approach.yaml"));
    }
    Ok(a)
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fts_eval: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    if args.dds {
        return match run_dds(&args) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::FAILURE,
            Err(e) => {
                eprintln!("fts_eval: error: {e:#}");
                ExitCode::from(2)
            }
        };
    }
    let mut failed = false;
    for path in &args.scenarios {
        let mut cfg = PipelineConfig::new(path, 0);
        let files = ParamsFiles::for_scenario(&root(), path, &args.params);
        let loaded = (|| -> anyhow::Result<()> {
            cfg.scanner = node_params::load(&files, "scanner_driver")?;
            cfg.segmentation = node_params::load(&files, "segmentation")?;
            cfg.matching = node_params::load(&files, "model_matching")?;
            cfg.filter = node_params::load(&files, "pose_kalman")?;
            Ok(())
        })();
        if let Err(e) = loaded {
            eprintln!("fts_eval: error: {}: {e:#}", path.display());
            return ExitCode::from(2);
        }
        if let Some(s) = args.seed {
            cfg.scanner.seed = s;
        }
        cfg.frames = (args.duration_s * cfg.scanner.frame_rate_hz).round() as usize;
        cfg.capture_frame = cfg.frames / 2;
        let t0 = std::time::Instant::now();
        match run(&cfg) {
            Ok(mut r) => {
                let wall = t0.elapsed().as_secs_f64();
                println!(
                    "=== {} ({} frames, {:.1} s simulated, {:.1} s wall) ===",
                    path.display(),
                    r.frames,
                    args.duration_s,
                    wall
                );
                println!("{}", r.report.table1().render());
                println!(
                    "left out: {} estimates before convergence (every row is scored over the converged ones)",
                    r.report.unconverged()
                );
                for l in r.latency_lines() {
                    println!("{l}");
                }
                let l = &r.latency;
                let sim_s = args.duration_s;
                for (name, v) in [
                    ("scanner_driver", &l.scan),
                    ("segmentation", &l.segmentation),
                    ("model_matching", &l.matching),
                    ("pose_kalman", &l.filter),
                ] {
                    let cpu: f64 = v.iter().sum();
                    println!(
                        "cpu {name:<16} {:6.1} % of one core at the scenario's frame rate (median {:.3} ms/frame)",
                        100.0 * cpu / sim_s,
                        median_p99(v).0 * 1e3
                    );
                }
                match obstacle_eval::has_obstacles(path) {
                    Ok(has) if has || args.obstacles => {
                        let ocfg = node_params::load(&files, "obstacle_avoidance").map(|o| {
                            obstacle_eval::ObstacleEvalConfig {
                                scenario: path.clone(),
                                frames: cfg.frames,
                                scanner: cfg.scanner.clone(),
                                obstacles: o,
                                root: root(),
                            }
                        });
                        match ocfg
                            .map_err(anyhow::Error::from)
                            .and_then(|c| obstacle_eval::run_obstacles(&c))
                        {
                            Ok(o) => {
                                for l in o.lines() {
                                    println!("{l}");
                                }
                                r.report.notes.extend(o.lines());
                            }
                            Err(e) => {
                                eprintln!("fts_eval: error: {} (obstacles): {e:#}", path.display());
                                failed = true;
                            }
                        }
                    }
                    Ok(_) => {}
                    Err(e) => {
                        eprintln!("fts_eval: error: {e:#}");
                        failed = true;
                    }
                }
                if let Some(dir) = &args.report {
                    let name = path
                        .file_stem()
                        .and_then(|s| s.to_str())
                        .unwrap_or("scenario");
                    let d = dir.join(name);
                    if let Err(e) = r.report.write(&d) {
                        eprintln!("fts_eval: error: writing {}: {e:#}", d.display());
                        failed = true;
                    } else {
                        println!("report: {}", d.display());
                    }
                }
                println!();
            }
            Err(e) => {
                eprintln!("fts_eval: error: {}: {e:#}", path.display());
                failed = true;
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

/// `--dds`: every scenario through `launch_scripts/demo.sh` (separate node processes over DDS).
/// Returns whether every run succeeded.
fn run_dds(args: &Args) -> anyhow::Result<bool> {
    if args.seed.is_some() {
        bail!(
            "--seed applies to the in-process mode; over DDS set scanner_driver's seed in a params file"
        );
    }
    let script = root().join("launch_scripts/demo.sh");
    if !script.is_file() {
        bail!("{} not found", script.display());
    }
    // The node binaries beside this one (same profile), built beforehand by the caller or here.
    let exe = std::env::current_exe().context("locating fts_eval")?;
    let profile = if exe.components().any(|c| c.as_os_str() == "release") {
        "release"
    } else {
        "debug"
    };
    let mut ok = true;
    for path in &args.scenarios {
        let scenario =
            std::fs::canonicalize(path).with_context(|| format!("scenario {}", path.display()))?;
        let mut cmd = std::process::Command::new("bash");
        cmd.arg(&script)
            .arg("--scenario")
            .arg(&scenario)
            .arg("--duration")
            .arg(format!("{}", args.duration_s))
            .arg("--profile")
            .arg(profile);
        if let Some(dir) = &args.report {
            let name = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("scenario");
            cmd.arg("--report").arg(dir.join(format!("{name}-dds")));
        }
        match args.params.as_slice() {
            [] => {}
            [one] => {
                cmd.arg("--params").arg(one);
            }
            _ => bail!("--dds takes at most one --params file (the launch scripts' --params)"),
        }
        println!(
            "=== {} over DDS ({} s) ===",
            path.display(),
            args.duration_s
        );
        let status = cmd
            .status()
            .with_context(|| format!("running {}", script.display()))?;
        if !status.success() {
            eprintln!(
                "fts_eval: error: {} over DDS: demo.sh exited with {status}",
                path.display()
            );
            ok = false;
        }
        println!();
    }
    Ok(ok)
}

/// The repository root (holds `config/` and `launch_scripts/`).
fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}
