//! `league seeds`: one training recipe over several training seeds, each seed's final
//! checkpoint evaluated frozen on the same held-out serves, and the table a learning claim
//! needs: every seed's figure, the across-seed mean with its interval, and baselines played on
//! the same serves.
//!
//! Each seed runs `learner train RECIPE --seed S --out OUT/seed-S` (the `learner` binary beside
//! this one), so a run is exactly what `learner train` would do with that seed; the budget is
//! the recipe's `--updates`, a sample count for the per-step families (updates x arenas x
//! steps x 2) and a count of balls for the per-ball one (reported per seed from its log).

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result, bail};
use league::stats::{Z95, wilson};
use player::PlayerSpec;
use serde::Serialize;

/// Training arena seeds start at this multiple (`learner::strike::TRAIN_SEED_BASE`; the
/// per-step trainer uses the same base): an evaluation seed below it never meets a training
/// serve.
const TRAIN_SEED_BASE: u64 = learner::strike::TRAIN_SEED_BASE;

/// Two-sided 95 % quantiles of Student's t for 1 to 30 degrees of freedom (the across-seed
/// interval of a mean over 2 to 31 seeds); beyond, the normal's.
const T95: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// `league seeds` arguments.
#[derive(clap::Args, Debug)]
pub struct SeedsArgs {
    /// Training seeds, comma-separated (at least 2 for an interval; 5 for a headline).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5")]
    pub seeds: Vec<u64>,
    /// Seed of the evaluation serves: one no configuration was chosen on (777000 is the
    /// development seed). Must be below 10^9, where training serves start.
    #[arg(long)]
    pub eval_seed: u64,
    /// Serves per evaluated player.
    #[arg(long, default_value_t = 500)]
    pub eval_serves: u32,
    /// Evaluation condition (default: the recipe's `--condition`, else original).
    #[arg(long)]
    pub eval_condition: Option<String>,
    /// Player kinds evaluated on the same serves beside the seeds (e.g. planner,tracker).
    #[arg(long, value_delimiter = ',')]
    pub baseline: Vec<String>,
    /// Output folder: seed-S/ per run, seeds.json and seeds.md.
    #[arg(long, default_value = "out/seeds")]
    pub out: PathBuf,
    /// The recipe: `learner train` arguments after `--` (without --seed and --out).
    #[arg(last = true, required = true)]
    pub recipe: Vec<String>,
}

/// One evaluated player.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluated {
    /// The training seed (None for a baseline).
    pub seed: Option<u64>,
    /// What was evaluated (`policy:FILE` or a player kind).
    pub player: String,
    /// Samples the run trained on (its log's last `env_steps`).
    pub samples: Option<u64>,
    /// Updates the run made.
    pub updates: Option<u64>,
    /// Serves counted.
    pub serves: u64,
    /// Valid returns.
    pub valid: u64,
    /// Valid-return rate and its Wilson 95 % interval (serve sampling only).
    pub valid_rate: f64,
    /// The interval.
    pub valid_ci95: [f64; 2],
    /// Contact rate.
    pub contact_rate: f64,
}

/// The across-seed summary.
#[derive(Debug, Clone, Serialize)]
pub struct AcrossSeeds {
    /// Seeds.
    pub n: usize,
    /// Mean of the seeds' valid-return rates.
    pub mean: f64,
    /// Their sample standard deviation.
    pub sd: f64,
    /// Student's t 95 % interval of the mean (run-to-run variance; None for one seed).
    pub ci95: Option<[f64; 2]>,
    /// Lowest and highest seed.
    pub min: f64,
    /// Highest.
    pub max: f64,
}

/// The across-seed mean, standard deviation and t interval of `rates`.
pub fn across_seeds(rates: &[f64]) -> AcrossSeeds {
    let n = rates.len();
    let mean = rates.iter().sum::<f64>() / n.max(1) as f64;
    let sd = if n > 1 {
        (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let ci95 = (n > 1).then(|| {
        let t = T95.get(n - 2).copied().unwrap_or(Z95);
        let half = t * sd / (n as f64).sqrt();
        [mean - half, mean + half]
    });
    AcrossSeeds {
        n,
        mean,
        sd,
        ci95,
        min: rates.iter().copied().fold(f64::INFINITY, f64::min),
        max: rates.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

/// The last line of a run's `train.jsonl`: (updates, samples).
fn run_budget(dir: &std::path::Path) -> Option<(u64, u64)> {
    let text = std::fs::read_to_string(dir.join("train.jsonl")).ok()?;
    let last: serde_json::Value = serde_json::from_str(text.lines().last()?).ok()?;
    Some((last["update"].as_u64()?, last["env_steps"].as_u64()?))
}

/// The value of `--flag` in `args`, if given.
fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    let eq = format!("{name}=");
    args.iter().enumerate().find_map(|(i, a)| {
        if a == name {
            args.get(i + 1).map(String::as_str)
        } else {
            a.strip_prefix(&eq)
        }
    })
}

fn evaluate(
    cfg: &arena::ArenaConfig,
    player: &str,
    serves: u32,
    seed: u64,
) -> Result<(u64, u64, f64)> {
    let spec = PlayerSpec::parse(player).with_context(|| format!("player {player}"))?;
    let c = worker::eval::evaluate(cfg, &spec, serves, seed)
        .with_context(|| format!("evaluating {player}"))?;
    let contact = c.contact as f64 / c.serves.max(1) as f64;
    Ok((c.serves, c.valid, contact))
}

fn row(
    seed: Option<u64>,
    player: String,
    budget: Option<(u64, u64)>,
    c: (u64, u64, f64),
) -> Evaluated {
    let (serves, valid, contact_rate) = c;
    Evaluated {
        seed,
        player,
        updates: budget.map(|b| b.0),
        samples: budget.map(|b| b.1),
        serves,
        valid,
        valid_rate: valid as f64 / serves.max(1) as f64,
        valid_ci95: wilson(valid, serves, Z95),
        contact_rate,
    }
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// The Markdown table of the seeds, the across-seed line and the baselines.
pub fn table(
    rows: &[Evaluated],
    across: &AcrossSeeds,
    recipe: &str,
    condition: &str,
    eval_seed: u64,
) -> String {
    let mut s = format!(
        "Recipe: `learner train {recipe}`; frozen evaluation of each seed's final checkpoint, condition `{condition}`, evaluation seed {eval_seed}.\n\n| seed | player | updates | samples | valid return (95 % CI) | contact |\n|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let opt = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        s += &format!(
            "| {} | {} | {} | {} | {} [{:.1}, {:.1}] | {} |\n",
            r.seed.map_or("baseline".into(), |x| x.to_string()),
            r.player,
            opt(r.updates),
            opt(r.samples),
            pct(r.valid_rate),
            100.0 * r.valid_ci95[0],
            100.0 * r.valid_ci95[1],
            pct(r.contact_rate),
        );
    }
    let ci = across.ci95.map_or("-".to_string(), |[lo, hi]| {
        format!("[{:.1}, {:.1}]", 100.0 * lo, 100.0 * hi)
    });
    s += &format!(
        "\nAcross {} seeds: mean {} (95 % t interval {ci}), sd {:.1} points, lowest {}, highest {}.\n",
        across.n,
        pct(across.mean),
        100.0 * across.sd,
        pct(across.min),
        pct(across.max)
    );
    s
}

/// Runs `league seeds`.
pub fn run(a: &SeedsArgs) -> Result<()> {
    if a.eval_seed >= TRAIN_SEED_BASE {
        bail!(
            "--eval-seed {} is a training seed (>= {TRAIN_SEED_BASE})",
            a.eval_seed
        );
    }
    if a.seeds.is_empty() {
        bail!("--seeds names no seed");
    }
    for f in ["--seed", "--out"] {
        if flag(&a.recipe, f).is_some() {
            bail!("the recipe sets {f}; league seeds sets it per seed");
        }
    }
    let exe = std::env::current_exe().context("this binary's path")?;
    let learner = exe.with_file_name(format!("learner{}", std::env::consts::EXE_SUFFIX));
    if !learner.exists() {
        bail!(
            "{} not found: build it beside this binary (cargo build --release -p learner)",
            learner.display()
        );
    }
    let condition = a
        .eval_condition
        .clone()
        .or_else(|| flag(&a.recipe, "--condition").map(String::from))
        .unwrap_or_else(|| "original".into());
    let cfg = worker::eval::condition(&condition)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut rows = Vec::new();
    for (i, &seed) in a.seeds.iter().enumerate() {
        let dir = a.out.join(format!("seed-{seed}"));
        eprintln!(
            "[seeds] {}/{}: learner train {} --seed {seed} --out {}",
            i + 1,
            a.seeds.len(),
            a.recipe.join(" "),
            dir.display()
        );
        let status = Command::new(&learner)
            .arg("train")
            .args(&a.recipe)
            .arg("--seed")
            .arg(seed.to_string())
            .arg("--out")
            .arg(&dir)
            // The run's own summary goes with its progress, so stdout holds the table alone.
            .stdout(std::process::Stdio::from(std::io::stderr()))
            .status()
            .with_context(|| format!("running {}", learner.display()))?;
        if !status.success() {
            bail!("training seed {seed} failed ({status})");
        }
        let player = format!("policy:{}", dir.join("policy.safetensors").display());
        let c = evaluate(&cfg, &player, a.eval_serves, a.eval_seed)?;
        let r = row(Some(seed), player, run_budget(&dir), c);
        eprintln!(
            "[seeds] seed {seed}: valid return {} [{:.1}, {:.1}]",
            pct(r.valid_rate),
            100.0 * r.valid_ci95[0],
            100.0 * r.valid_ci95[1]
        );
        rows.push(r);
    }
    let across = across_seeds(&rows.iter().map(|r| r.valid_rate).collect::<Vec<_>>());
    for b in &a.baseline {
        eprintln!("[seeds] baseline {b}");
        let c = evaluate(&cfg, b, a.eval_serves, a.eval_seed)?;
        rows.push(row(None, b.clone(), None, c));
    }
    let recipe = a.recipe.join(" ");
    let md = table(&rows, &across, &recipe, &condition, a.eval_seed);
    std::fs::write(a.out.join("seeds.md"), &md)?;
    let json = serde_json::json!({
        "recipe": recipe,
        "condition": condition,
        "eval_seed": a.eval_seed,
        "eval_serves": a.eval_serves,
        "rows": rows,
        "across_seeds": across,
    });
    std::fs::write(
        a.out.join("seeds.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    print!("{md}");
    eprintln!("[seeds] wrote {}/seeds.md and seeds.json", a.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_across_seed_interval_is_students_t_over_the_seeds() {
        // Five seeds: mean 0.5, sd 0.0791 (scipy.stats.t.interval(0.95, 4, 0.5, sd / 5 ** 0.5):
        // 0.4018 to 0.5982).
        let a = across_seeds(&[0.4, 0.45, 0.5, 0.55, 0.6]);
        let sd = (0.025f64 / 4.0).sqrt();
        assert!((a.mean - 0.5).abs() < 1e-12 && (a.sd - sd).abs() < 1e-12);
        let [lo, hi] = a.ci95.unwrap();
        assert!((lo - (0.5 - 2.776 * sd / 5f64.sqrt())).abs() < 1e-9, "{lo}");
        assert!((hi - (0.5 + 2.776 * sd / 5f64.sqrt())).abs() < 1e-9, "{hi}");
        assert_eq!((a.min, a.max), (0.4, 0.6));
        assert!(
            across_seeds(&[0.3]).ci95.is_none(),
            "one seed has no interval"
        );
    }

    #[test]
    fn recipe_flags_are_read_in_both_spellings() {
        let args: Vec<String> = ["--family", "flat-reactive", "--condition=narrowed"]
            .map(String::from)
            .to_vec();
        assert_eq!(flag(&args, "--condition"), Some("narrowed"));
        assert_eq!(flag(&args, "--family"), Some("flat-reactive"));
        assert_eq!(flag(&args, "--seed"), None);
    }
}
