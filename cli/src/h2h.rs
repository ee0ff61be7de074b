//! `league h2h`: paired head-to-head matches between two frozen players, locally. Each seed is
//! played twice with the seats swapped (the arena derives serves and the first server from the
//! seed, so the same balls come from the same end, now to the other player): the pair's score
//! cancels any side or serve advantage. Reports the win rate, point share and Elo difference with
//! 95 % intervals, and runs the GSPRT on the pairs, stopping when H0 or H1 is accepted or at the
//! pair limit.

use anyhow::{Result, bail};
use arena::ArenaConfig;
use arena::config::MatchFormat;
use league::stats::{self, Pentanomial, SprtState, Z95};
use player::PlayerSpec;
use proto::v1;
use serde_json::json;

/// `league h2h` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct H2hArgs {
    /// The candidate (idle, tracker, `planner[:NOISE][+placed]`, policy:FILE).
    #[arg(long)]
    pub a: String,
    /// The baseline.
    #[arg(long)]
    pub b: String,
    /// Most seed pairs (each two matches).
    #[arg(long, default_value_t = 200)]
    pub pairs: u32,
    /// Points to win a match (first to N; 0 = the arena's default, one game to 11).
    #[arg(long, default_value_t = 0)]
    pub points: u32,
    /// SPRT H0: the candidate is at most this much stronger (Elo).
    #[arg(long, default_value_t = 0.0)]
    pub elo0: f64,
    /// SPRT H1: the candidate is at least this much stronger (Elo).
    #[arg(long, default_value_t = 50.0)]
    pub elo1: f64,
    /// False-H1 and false-H0 rates.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// False-H0 rate.
    #[arg(long, default_value_t = 0.05)]
    pub beta: f64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// A player kind; `policy:FILE` (a checkpoint file) is checked, put in the default checkpoint
/// cache by its hash, and played from there like a league policy.
fn kind_of(spec: &str) -> Result<v1::PlayerKind> {
    if let Some(path) = spec.strip_prefix("policy:")
        && std::path::Path::new(path).is_file()
    {
        let (bytes, sha) = crate::policy_file(path)?;
        let cache = worker::checkpoints::CheckpointCache::new(
            worker::checkpoints::CheckpointCache::default_dir(),
        );
        if cache.local(&sha).is_none() {
            cache.put(&bytes)?;
        }
        return crate::query::parse_kind(&format!("policy:{sha}"));
    }
    crate::query::parse_kind(spec)
}

/// Plays seed `seed` with `a` on side A and `b` on side B; returns (a won, a's points, b's).
fn play(cfg: &ArenaConfig, a: &str, b: &str, seed: u64) -> Result<(bool, u32, u32)> {
    let side = |id: &str, k: &str| -> Result<v1::MatchSide> {
        Ok(v1::MatchSide {
            player_id: id.into(),
            version: 1,
            kind: Some(kind_of(k)?),
        })
    };
    let spec = v1::MatchSpec {
        match_id: format!("h2h-{seed}"),
        sides: vec![side("a", a)?, side("b", b)?],
        seed,
        arena_config_toml: cfg.to_toml(),
        config_hash: cfg.hash(),
        ..Default::default()
    };
    let o = worker::play_match(&spec)?;
    Ok((o.winner == 0, o.score[0], o.score[1]))
}

/// The outcome of one seed pair from the candidate's view: games won (0, 1 or 2), points.
fn pair(cfg: &ArenaConfig, a: &str, b: &str, seed: u64) -> Result<(usize, [u32; 2])> {
    let (w1, a1, b1) = play(cfg, a, b, seed)?;
    let (w2, b2, a2) = play(cfg, b, a, seed)?;
    let won = usize::from(w1) + usize::from(!w2);
    Ok((won, [a1 + a2, b1 + b2]))
}

/// `league h2h`.
pub fn run(h: &H2hArgs) -> Result<()> {
    PlayerSpec::parse(&h.a).map_err(|e| anyhow::anyhow!("--a: {e}"))?;
    PlayerSpec::parse(&h.b).map_err(|e| anyhow::anyhow!("--b: {e}"))?;
    if h.elo1.is_nan() || h.elo0.is_nan() || h.elo1 <= h.elo0 {
        bail!("--elo1 must exceed --elo0 (both numbers)");
    }
    let mut cfg = ArenaConfig::default();
    if h.points > 0 {
        cfg.rules.format = MatchFormat::FirstTo { points: h.points };
    }
    let bounds = stats::sprt_bounds(h.alpha, h.beta);
    eprintln!(
        "[h2h] {} vs {}: up to {} seed pairs, SPRT elo0 {} elo1 {} (LLR bounds {:.2}, {:.2})",
        h.a, h.b, h.pairs, h.elo0, h.elo1, bounds[0], bounds[1]
    );
    let t = play_pairs(h, &cfg, bounds)?;
    report(h, &t, bounds);
    Ok(())
}

/// What the paired matches of a head-to-head came to.
#[derive(Debug, Clone)]
struct Tally {
    /// Pairs by the candidate's pair score (0, 0.5, 1, 1.5, 2).
    penta: Pentanomial,
    /// Points won by the candidate and the baseline.
    points: [u32; 2],
    /// The LLR after each pair.
    trajectory: Vec<f64>,
    /// The test's state after the last pair.
    state: SprtState,
    /// Pairs played.
    played: u32,
}

/// Plays seed pairs, one per core at a time, until the SPRT decides or `h.pairs` are played;
/// the test is checked after each pair, in seed order.
fn play_pairs(h: &H2hArgs, cfg: &ArenaConfig, bounds: [f64; 2]) -> Result<Tally> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u32;
    let mut t = Tally {
        penta: [0; 5],
        points: [0; 2],
        trajectory: Vec::new(),
        state: SprtState::Continue,
        played: 0,
    };
    while t.played < h.pairs && t.state == SprtState::Continue {
        let batch = threads.min(h.pairs - t.played);
        let played = t.played;
        let outcomes: Vec<Result<(usize, [u32; 2])>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..batch)
                .map(|k| {
                    let seed = h.seed + u64::from(played + k);
                    s.spawn(move || pair(cfg, &h.a, &h.b, seed))
                })
                .collect();
            handles
                .into_iter()
                .map(|t| {
                    t.join()
                        .unwrap_or_else(|_| Err(anyhow::anyhow!("a match panicked")))
                })
                .collect()
        });
        for o in outcomes {
            let (won, p) = o?;
            // Pentanomial index: pair score 0, 0.5, 1, 1.5, 2 -> 0..4; no draws, so 0, 2, 4.
            t.penta[won * 2] += 1;
            t.points[0] += p[0];
            t.points[1] += p[1];
            t.played += 1;
            let llr = stats::llr(&t.penta, h.elo0, h.elo1);
            t.trajectory.push(llr);
            t.state = stats::sprt_state(llr, bounds);
            if t.state != SprtState::Continue {
                break;
            }
        }
        eprintln!(
            "[h2h] {} pairs: LLR {:.3} ({:?})",
            t.played,
            t.trajectory.last().copied().unwrap_or(0.0),
            t.state
        );
    }
    Ok(t)
}

/// Prints the result: pairs, win rate and point share, the Elo difference with its 95 %
/// interval, the SPRT's verdict and LLR trajectory (and one JSON line with `--json`).
fn report(h: &H2hArgs, t: &Tally, bounds: [f64; 2]) {
    let (penta, points, trajectory, state, played) =
        (&t.penta, &t.points, &t.trajectory, t.state, t.played);
    let n = played as f64;
    let games = 2 * played as u64;
    let wins = penta[2] + 2 * penta[4];
    let win_ci = stats::wilson(wins, games, Z95);
    // Elo difference with a 95 % interval from the pair scores' mean and variance.
    let scores: Vec<f64> = (0..5)
        .flat_map(|i| std::iter::repeat_n(i as f64 / 4.0, penta[i] as usize))
        .collect();
    let mean = scores.iter().sum::<f64>() / n.max(1.0);
    let var = scores.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let half = Z95 * (var / n.max(1.0)).sqrt();
    let elo = stats::elo_of_score(mean);
    let elo_ci = [
        stats::elo_of_score(mean - half),
        stats::elo_of_score(mean + half),
    ];
    let share = points[0] as f64 / (points[0] + points[1]).max(1) as f64;
    println!(
        "{} vs {}: {played} seed pairs ({games} matches), pairs won 2-0/1-1/0-2: {}/{}/{}",
        h.a, h.b, penta[4], penta[2], penta[0]
    );
    println!(
        "  win rate {:.1} % [{:.1}, {:.1}], point share {:.1} %, Elo difference {:+.0} [{:+.0}, {:+.0}]",
        100.0 * wins as f64 / games.max(1) as f64,
        100.0 * win_ci[0],
        100.0 * win_ci[1],
        100.0 * share,
        elo,
        elo_ci[0],
        elo_ci[1]
    );
    let verdict = match state {
        SprtState::H1 => "H1 accepted: the candidate is stronger",
        SprtState::H0 => "H0 accepted: not stronger by elo1",
        SprtState::Continue => "no decision within the pair limit",
    };
    let llr_text: Vec<String> = trajectory.iter().map(|x| format!("{x:.2}")).collect();
    println!("  SPRT: {verdict}; LLR trajectory: {}", llr_text.join(" "));
    if h.json {
        println!(
            "{}",
            json!({"a": h.a, "b": h.b, "pairs": played, "games": games, "pentanomial": penta,
                   "win_rate": wins as f64 / games.max(1) as f64, "win_rate_ci95": win_ci,
                   "point_share": share, "elo_diff": elo, "elo_diff_ci95": elo_ci,
                   "sprt": {"elo0": h.elo0, "elo1": h.elo1, "alpha": h.alpha, "beta": h.beta,
                            "bounds": bounds, "state": format!("{state:?}"), "llr": trajectory}})
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_pair_swaps_the_seats() {
        let mut cfg = ArenaConfig::default();
        cfg.rules.format = MatchFormat::FirstTo { points: 1 };
        // Two idle players: whoever receives the first serve loses it, so swapping the seats
        // swaps the winner and the pair is always 1-1.
        for seed in [3, 4] {
            let (won, points) = pair(&cfg, "idle", "idle", seed).unwrap();
            assert_eq!((won, points), (1, [1, 1]), "seed {seed}");
        }
        let (won, _) = pair(&cfg, "planner", "idle", 5).unwrap();
        assert_eq!(won, 2);
    }
}
