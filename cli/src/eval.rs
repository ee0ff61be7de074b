//! `league eval`: frozen players against the serve machine under one named condition. Every
//! player faces the same balls: serve `k` of arena seed `s` is a pure function of `(s, k)`, and
//! both sides of each evaluation arena are the evaluated player, so every launch is received by
//! it. Rates are over all launched serves that reached the receiver's half (lets, where the
//! machine missed the table, are counted apart), each with a Wilson 95 % interval.

use std::path::PathBuf;

use anyhow::{Context, Result};
use league::stats::{Z95, wilson};
use player::PlayerSpec;
use player::wbc::WbcConfig;
use serde_json::json;
use worker::eval::{ContactRecord, Counts, condition_in, evaluate_traced};

/// `league eval` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Players to evaluate, comma-separated: locally player kinds (idle, tracker, planner,
    /// `planner[:NOISE][+placed]`, policy:FILE for a checkpoint file); with --coordinator the league's player names or ids, optionally
    /// NAME@VERSION (default: the version the league follows).
    #[arg(long, default_value = "planner,tracker,idle")]
    pub players: String,
    /// Run the evaluation on this league's workers instead of locally; the results are stored
    /// with the player version and listed by `league evaluations`.
    #[arg(long)]
    pub coordinator: Option<String>,
    /// TLS files for an `https://` coordinator (with --coordinator).
    #[command(flatten)]
    pub tls: proto::ClientTls,
    /// Admin token (with --coordinator).
    #[arg(long, env = "LEAGUE_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// Serves per player.
    #[arg(long, default_value_t = 1_000)]
    pub serves: u32,
    /// Evaluation condition: a name of `arena/conditions.toml` (original: the arena config's own
    /// serves; narrowed: the curriculum's start; faster: 10 % faster than original) or of
    /// --conditions. With --coordinator, one the league offers.
    #[arg(long, default_value = "original")]
    pub condition: String,
    /// More conditions (TOML, the format of `arena/conditions.toml`), added to the built-in ones
    /// (local evaluation; a league offers those it was started with).
    #[arg(long)]
    pub conditions: Option<PathBuf>,
    /// Arena config the condition is laid over (TOML; default: the arena's defaults), for a
    /// one-off local evaluation.
    #[arg(long)]
    pub arena_config: Option<PathBuf>,
    /// Seed of the serve stream (the same for every player).
    #[arg(long, default_value_t = 20_261_215)]
    pub seed: u64,
    /// Output folder for the CSV and JSON files.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
    /// Also record the receiver's first paddle contact of every serve (local evaluation): blade
    /// velocity and normal and the ball's velocity before and after, in the receiver's own frame
    /// (x toward the opponent, z up), written to OUT/contacts.jsonl (one object per contact,
    /// with the player) and summarised per player as medians.
    #[arg(long)]
    pub contacts: bool,
    /// Whole-body controller constants for floating-base players (TOML, the fields of
    /// `player::wbc::WbcConfig`, a missing field taking `WbcConfig::default()`'s value; examples
    /// in player/wbc/). Without it, the constants players play with (`WbcConfig::for_play`,
    /// the same as player/wbc/play.toml). Local evaluation only: a league's matches and
    /// evaluations always play `for_play`, so every worker plays them alike.
    #[arg(long)]
    pub wbc_config: Option<PathBuf>,
}

/// The whole-body controller constants of `--wbc-config`.
fn wbc_config(a: &EvalArgs) -> Result<WbcConfig> {
    let Some(path) = &a.wbc_config else {
        return Ok(WbcConfig::for_play());
    };
    let what = || format!("--wbc-config {}", path.display());
    let text = std::fs::read_to_string(path).with_context(what)?;
    toml::from_str(&text).with_context(what)
}

fn rate(k: u64, n: u64) -> serde_json::Value {
    let ci = wilson(k, n, Z95);
    json!({"rate": if n == 0 { 0.0 } else { k as f64 / n as f64 }, "ci95": ci})
}

/// The arena config a local evaluation runs under.
fn local_config(a: &EvalArgs) -> Result<arena::ArenaConfig> {
    let conditions = crate::conditions_file(a.conditions.as_deref())?;
    let base = crate::arena_config(a.arena_config.as_deref())?;
    Ok(condition_in(&conditions, &base, &a.condition)?)
}

/// One value of a contact record.
type ContactValue = fn(&ContactRecord) -> f64;

/// The medians `--contacts` reports: (JSON key, value of a contact).
const CONTACT_MEDIANS: [(&str, ContactValue); 7] = [
    ("blade_vx_mps", |r| f64::from(r.blade_velocity_mps[0])),
    ("blade_vz_mps", |r| f64::from(r.blade_velocity_mps[2])),
    ("blade_normal_x", |r| f64::from(r.blade_normal[0])),
    ("blade_normal_z", |r| f64::from(r.blade_normal[2])),
    ("ball_in_vx_mps", |r| r.ball_in_mps[0]),
    ("ball_out_vx_mps", |r| r.ball_out_mps[0]),
    ("ball_out_vz_mps", |r| r.ball_out_mps[2]),
];

/// One player's contacts as medians (NaN for none): prints the `--contacts` table row and
/// returns the JSON object.
fn contact_summary(name: &str, contacts: &[ContactRecord]) -> serde_json::Value {
    let forward = contacts.iter().filter(|r| r.ball_out_mps[0] > 0.0).count();
    let forward_rate = forward as f64 / contacts.len().max(1) as f64;
    let mut summary = json!({
        "player": name,
        "contacts": contacts.len(),
        "ball_out_forward_rate": forward_rate,
    });
    let mut row = format!("| {name} | {} |", contacts.len());
    for (key, of) in CONTACT_MEDIANS {
        let m = if contacts.is_empty() {
            f64::NAN
        } else {
            arena::tools::bench::median(contacts.iter().map(of).collect())
        };
        summary[key] = json!(m);
        row += &format!(" {m:.2} |");
    }
    println!("{row} {:.1} % |", 100.0 * forward_rate);
    summary
}

/// Evaluates each player locally: (name, counts). With `--contacts`, writes the contact records
/// and their summary table.
fn local(a: &EvalArgs) -> Result<Vec<(String, Counts)>> {
    let cfg = local_config(a)?;
    let wbc = wbc_config(a)?;
    let mut out = Vec::new();
    let mut records = String::new();
    let mut summaries = Vec::new();
    for name in a
        .players
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
    {
        let spec = PlayerSpec::parse(name).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        eprintln!(
            "[eval] {name}: {} serves, condition {}",
            a.serves, a.condition
        );
        let (counts, contacts) = evaluate_traced(&cfg, &spec, a.serves, a.seed, a.contacts, &wbc)?;
        for r in &contacts {
            let mut line = serde_json::to_value(r)?;
            line["player"] = json!(name);
            records += &format!("{line}\n");
        }
        if a.contacts {
            summaries.push((name.to_string(), contacts));
        }
        out.push((name.to_string(), counts));
    }
    if a.contacts {
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        std::fs::write(a.out.join("contacts.jsonl"), records)?;
        println!(
            "| player | contacts | blade vx (m/s) | blade vz | normal x | normal z | ball in vx | ball out vx | ball out vz | ball out forward |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        let rows: Vec<_> = summaries
            .iter()
            .map(|(name, c)| contact_summary(name, c))
            .collect();
        std::fs::write(
            a.out.join("contacts-summary.json"),
            serde_json::to_string_pretty(&rows)?,
        )?;
        eprintln!(
            "[eval] wrote {}/contacts.jsonl and contacts-summary.json (medians, receiver's frame)",
            a.out.display()
        );
    }
    Ok(out)
}

/// Evaluates each player on the league's workers, waiting for every evaluation: (name,
/// counts), and the arena version and config hash the league ran.
async fn remote(a: &EvalArgs, url: &str) -> Result<(Vec<(String, Counts)>, String, String)> {
    let token = a
        .admin_token
        .as_deref()
        .context("--coordinator needs the admin token (--admin-token or LEAGUE_ADMIN_TOKEN)")?;
    if a.contacts {
        anyhow::bail!("--contacts is for local evaluations (the workers do not send contacts)");
    }
    if a.conditions.is_some() || a.arena_config.is_some() {
        anyhow::bail!(
            "--conditions and --arena-config are for local evaluations; a league evaluates under \
             the conditions it was started with (league serve --conditions)"
        );
    }
    let mut c = crate::query::connect_with(url, &a.tls).await?;
    let players = crate::query::all_players(&mut c, true).await?.players;
    let mut started = Vec::new();
    for item in a
        .players
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
    {
        let (who, version) = match item.split_once('@') {
            Some((w, v)) => (
                w,
                v.parse().with_context(|| format!("version in '{item}'"))?,
            ),
            None => (item, 0),
        };
        let p = players
            .iter()
            .find(|p| p.player_id == who || p.name == who)
            .with_context(|| format!("the league has no player '{who}'"))?;
        let e = c
            .evaluate(crate::query::admin(
                proto::v1::EvaluateRequest {
                    player_id: p.player_id.clone(),
                    version,
                    condition: a.condition.clone(),
                    serves: a.serves,
                    seed: a.seed,
                },
                token,
            )?)
            .await
            .map_err(crate::query::status_err)?
            .into_inner();
        eprintln!(
            "[eval] {item}: evaluation {} of version {}, {} serves in {} jobs, condition {}",
            e.evaluation_id, e.version, e.serves, e.jobs_total, e.condition
        );
        started.push((format!("{}@{}", p.name, e.version), e.evaluation_id));
    }
    let mut out = Vec::new();
    let (mut arena_version, mut config_hash) = (String::new(), String::new());
    for (name, id) in started {
        let mut last = u32::MAX;
        let e = loop {
            let e = c
                .get_evaluation(proto::v1::GetEvaluationRequest {
                    evaluation_id: id.clone(),
                })
                .await
                .map_err(crate::query::status_err)?
                .into_inner();
            if e.jobs_done != last {
                eprintln!("[eval] {name}: {}/{} jobs done", e.jobs_done, e.jobs_total);
                last = e.jobs_done;
            }
            match e.status.as_str() {
                "done" => break e,
                "failed" => anyhow::bail!("evaluation {id} failed: {}", e.failure),
                _ => tokio::time::sleep(std::time::Duration::from_millis(500)).await,
            }
        };
        arena_version = e.arena_version.clone();
        config_hash = e.config_hash.clone();
        out.push((name, Counts::from_proto(&e.counts.unwrap_or_default())));
    }
    Ok((out, arena_version, config_hash))
}

/// `league eval`: locally, or on the league's workers with `--coordinator`.
pub fn run(a: &EvalArgs) -> Result<()> {
    let (evaluated, arena_version, config_hash) = match &a.coordinator {
        None => {
            let cfg = local_config(a)?;
            (local(a)?, arena::ARENA_VERSION.to_string(), cfg.hash())
        }
        Some(_) if a.wbc_config.is_some() => {
            anyhow::bail!("--wbc-config is for local evaluation: a league plays its own constants")
        }
        Some(url) => tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?
            .block_on(remote(a, url))?,
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut results = Vec::new();
    // Per player: (contact, valid returns, serves), for the chart.
    let mut bars = Vec::new();
    let mut csv = String::from(
        "player,serves,lets,contact_rate,contact_lo,contact_hi,hit_rate_at_0_12,hit_rate_at_0_05,valid_return_rate,valid_return_lo,valid_return_hi,falls,falls_per_1000_serves\n",
    );
    println!(
        "| player | serves | lets | contact | hit@0.12 m | hit@0.05 m | over the net | on the table | landing error | valid return (95 % CI) | falls / 1,000 serves | failures |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (name, c) in &evaluated {
        let n = c.serves;
        let v = wilson(c.valid, n, Z95);
        let ct = wilson(c.contact, n, Z95);
        let pct = |k: u64| 100.0 * k as f64 / n.max(1) as f64;
        let failures: Vec<String> = c.failures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        // Falls per 1,000 launched serves (lets included: a humanoid can fall on any serve).
        let falls_per_1000 = 1000.0 * c.falls as f64 / (n + c.lets).max(1) as f64;
        println!(
            "| {name} | {n} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {} | {:.1} % [{:.1}, {:.1}] | {falls_per_1000:.1} | {} |",
            c.lets,
            pct(c.contact),
            pct(c.hit_12),
            pct(c.hit_05),
            pct(c.net_cleared),
            pct(c.landed),
            if c.landed > 0 {
                format!("{:.2} m", c.landing_error_sum_m / c.landed as f64)
            } else {
                "-".into()
            },
            pct(c.valid),
            100.0 * v[0],
            100.0 * v[1],
            failures.join(", ")
        );
        csv += &format!(
            "{name},{n},{},{},{},{},{},{},{},{},{},{},{falls_per_1000}\n",
            c.lets,
            c.contact as f64 / n.max(1) as f64,
            ct[0],
            ct[1],
            c.hit_12 as f64 / n.max(1) as f64,
            c.hit_05 as f64 / n.max(1) as f64,
            c.valid as f64 / n.max(1) as f64,
            v[0],
            v[1],
            c.falls
        );
        bars.push((c.contact, c.valid, n));
        results.push(json!({
            "player": name, "serves": n, "lets": c.lets,
            "contact_rate": c.contact as f64 / n.max(1) as f64, "contact": rate(c.contact, n),
            "hit_rate_at_0_12": c.hit_12 as f64 / n.max(1) as f64, "hit_at_0_12": rate(c.hit_12, n),
            "hit_rate_at_0_05": c.hit_05 as f64 / n.max(1) as f64, "hit_at_0_05": rate(c.hit_05, n),
            "valid_return_rate": c.valid as f64 / n.max(1) as f64, "valid_return_ci95": v,
            "net_clearance_rate": c.net_cleared as f64 / n.max(1) as f64,
            "net_clearance": rate(c.net_cleared, n),
            "landing_rate": c.landed as f64 / n.max(1) as f64, "landing": rate(c.landed, n),
            "landing_error_m": if c.landed > 0 { c.landing_error_sum_m / c.landed as f64 } else { f64::NAN },
            "falls": c.falls, "falls_per_1000_serves": falls_per_1000,
            "failures": c.failures,
        }));
    }
    let summary = json!({
        "condition": a.condition, "serves": a.serves, "seed": a.seed,
        "arena_version": arena_version, "config_hash": config_hash, "results": results,
        "where": if a.coordinator.is_some() { "league" } else { "local" },
    });
    std::fs::write(a.out.join("eval.csv"), csv)?;
    chart(&bars, &a.out.join("eval.png"))?;
    std::fs::write(
        a.out.join("eval.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    eprintln!(
        "[eval] wrote {}/eval.csv, eval.json and eval.png",
        a.out.display()
    );
    if a.json {
        println!("{summary}");
    }
    Ok(())
}

/// The bar chart: per player (in the order given, left to right) contact (blue) and valid return
/// (red), from `(contact, valid returns, serves)`, with their Wilson 95 % intervals as whiskers;
/// y from 0 to 100 % with a grid line every 25 %.
pub fn chart(bars: &[(u64, u64, u64)], path: &std::path::Path) -> Result<()> {
    use image::{Rgb, RgbImage};
    let (w_group, h, left, bottom, top) = (140u32, 420u32, 60u32, 30u32, 20u32);
    let width = left + w_group * bars.len().max(1) as u32 + 20;
    let mut img = RgbImage::from_pixel(width, h, Rgb([255, 255, 255]));
    let plot_h = (h - bottom - top) as f64;
    let y_of = |v: f64| h - bottom - (v.clamp(0.0, 1.0) * plot_h).round() as u32;
    for tick in 0..=4 {
        let y = y_of(tick as f64 / 4.0);
        for x in left..width - 10 {
            img.put_pixel(x, y, Rgb([215, 215, 215]));
        }
        player::bench::text(
            &mut img,
            &format!("{}", tick * 25),
            8,
            y.saturating_sub(7),
            Rgb([0, 0, 0]),
        );
    }
    let colours = [Rgb([40, 90, 200]), Rgb([200, 40, 40])];
    for (g, &(contact, valid, n)) in bars.iter().enumerate() {
        for (k, hits) in [contact, valid].into_iter().enumerate() {
            let v = &(hits as f64 / n.max(1) as f64);
            let [lo, hi] = &wilson(hits, n, Z95);
            let x0 = left + g as u32 * w_group + 20 + k as u32 * 50;
            for x in x0..x0 + 40 {
                for y in y_of(*v)..=y_of(0.0) {
                    img.put_pixel(x, y, colours[k]);
                }
            }
            let xc = x0 + 20;
            for y in y_of(*hi)..=y_of(*lo) {
                img.put_pixel(xc, y, Rgb([0, 0, 0]));
            }
            for x in xc - 8..=xc + 8 {
                img.put_pixel(x, y_of(*hi), Rgb([0, 0, 0]));
                img.put_pixel(x, y_of(*lo), Rgb([0, 0, 0]));
            }
        }
    }
    img.save(path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
