//! The referee: turns physical contact events into table-tennis events and points.
//!
//! It sees only what the physics reports: which surface the ball touched and when (paddle, a half
//! of the table, net, floor, a body), a humanoid touching the table, and the clock. It never looks
//! at positions or velocities to decide a point. Pure: unit-tested with event sequences, and
//! driven by the arena with rapier's contact pairs.

use serde::{Deserialize, Serialize};

use crate::config::{MatchFormat, MatchRules};
use crate::world::Side;

/// A physical happening the arena reports to the referee.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Touch {
    /// The ball started touching a half of the table.
    Table(Side),
    /// The ball touched the net.
    Net,
    /// The ball touched the floor.
    Floor,
    /// The ball started touching a player's paddle.
    Paddle(Side),
    /// The ball touched a player's body (any link but the paddle).
    Body(Side),
    /// A player's humanoid touched the table.
    HumanoidOnTable(Side),
    /// A player's humanoid fell: a link other than its feet touched the floor, or its pelvis
    /// dropped below the robot spec's `fall_pelvis_height_m` (floating mode).
    Fall(Side),
}

/// Why a point was awarded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointReason {
    /// The ball bounced twice on the loser's half.
    DoubleBounce,
    /// The loser's return did not reach the opponent's half (floor).
    Out,
    /// The loser's return ended in the net (touched it, then fell short).
    IntoNet,
    /// The loser's return landed on their own half.
    OwnHalf,
    /// The loser touched the ball twice in a row.
    DoubleHit,
    /// The loser hit the ball before it bounced on their half.
    Volley,
    /// The loser let a ball that bounced on their half go by (it reached the floor).
    Missed,
    /// The ball touched the loser's body.
    BodyHit,
    /// The loser's humanoid touched the table during play.
    TableTouch,
    /// The loser touched the ball when it was not theirs to hit.
    Interference,
    /// Too many lets in a row: awarded to the receiver so the match ends.
    LetCap,
    /// The loser's humanoid fell during play.
    Fall,
}

/// Why a rally was replayed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LetReason {
    /// The machine's launch did not land on the receiver's half.
    ServeMissed,
    /// The serve touched the net.
    ServeNet,
    /// The rally ran past the timeout.
    Timeout,
}

/// A table-tennis event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    /// The serve machine launched the ball from `server`'s end toward the receiver.
    Serve {
        /// The serving side.
        server: Side,
        /// Launched serves so far (0-based).
        serve_index: u32,
    },
    /// A real paddle-ball collision.
    Contact {
        /// Whose paddle.
        player: Side,
        /// Whether the player was allowed to hit (the ball had bounced once on their half).
        legal: bool,
    },
    /// The ball bounced on a half of the table.
    Bounce {
        /// Which half.
        side: Side,
    },
    /// The ball touched the net.
    Net,
    /// The ball touched the floor.
    Floor,
    /// The ball touched a body.
    BodyHit {
        /// Whose.
        player: Side,
    },
    /// A humanoid touched the table.
    TableTouch {
        /// Whose.
        player: Side,
    },
    /// A humanoid fell (see [`Touch::Fall`]); during play the fallen side loses the rally.
    Fall {
        /// Whose.
        player: Side,
    },
    /// A valid return: the player's contact was followed by the ball's next non-net contact on
    /// the opponent's half.
    ValidReturn {
        /// Who returned.
        player: Side,
    },
    /// The rally is replayed.
    Let {
        /// Why.
        reason: LetReason,
    },
    /// A point.
    Point {
        /// Who won it.
        winner: Side,
        /// Why.
        reason: PointReason,
    },
    /// A game ended.
    GameWon {
        /// Who won it.
        winner: Side,
        /// Games won by A and B so far.
        games: [u32; 2],
    },
    /// The match ended.
    MatchWon {
        /// Who won it.
        winner: Side,
    },
}

/// A timestamped event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Simulation time (s since reset).
    pub t_s: f64,
    /// Physics step index at which it happened.
    pub step: u64,
    /// What happened.
    pub kind: EventKind,
}

/// How a rally ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RallyResult {
    /// A point.
    Point {
        /// Winner.
        winner: Side,
        /// Why.
        reason: PointReason,
    },
    /// A let.
    Let {
        /// Why.
        reason: LetReason,
    },
}

/// One rally's statistics, for rewards, evaluation and the league.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RallyOutcome {
    /// Launched serves before this one (0-based serve index).
    pub serve_index: u32,
    /// Who served.
    pub server: Side,
    /// How it ended.
    pub result: RallyResult,
    /// Paddle contacts per player (A, B).
    pub contacts: [u32; 2],
    /// Valid returns per player.
    pub valid_returns: [u32; 2],
    /// Whether the receiver's paddle touched the serve (the first incoming pass).
    pub receiver_contact: bool,
    /// Whether the receiver returned the serve validly.
    pub receiver_valid_return: bool,
    /// Closest approach of the ball's surface to the receiver's blade during the first incoming
    /// pass (m): `hit@tau` is `receiver_min_dist_m <= tau`.
    pub receiver_min_dist_m: f32,
    /// Rally duration (s).
    pub duration_s: f64,
}

/// The score.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Score {
    /// Points of A and B in the current game.
    pub points: [u32; 2],
    /// Games won by A and B.
    pub games: [u32; 2],
    /// Points won over the whole match.
    pub total_points: [u32; 2],
    /// The match winner, once decided.
    pub winner: Option<Side>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Waiting for the serve machine (launch at this time).
    Waiting { launch_at_s: f64 },
    /// The ball is in play.
    Rally,
    /// The match is over.
    Over,
}

/// The referee's state.
#[derive(Debug, Clone)]
pub struct Referee {
    rules: MatchRules,
    serve_interval_s: f64,
    phase: Phase,
    score: Score,
    /// First server of the current game.
    game_first_server: Side,
    server: Side,
    serve_index: u32,
    consecutive_lets: u32,
    // Rally state.
    rally_start_s: f64,
    /// The player who must hit next.
    striker: Side,
    /// Who hit last (None: the serve machine).
    last_hitter: Option<Side>,
    /// The ball has bounced once on the striker's half since the last hit or launch.
    bounced: bool,
    /// The serve has not yet bounced on the receiver's half.
    serve_phase: bool,
    /// The net was touched since the last hit or launch.
    net_since_hit: bool,
    stats: RallyOutcome,
}

impl Referee {
    /// A referee for a fresh match; `first_server` serves first, the first launch is at
    /// `first_launch_s`.
    pub fn new(
        rules: MatchRules,
        first_server: Side,
        first_launch_s: f64,
        serve_interval_s: f64,
    ) -> Self {
        Self {
            rules,
            serve_interval_s,
            phase: Phase::Waiting {
                launch_at_s: first_launch_s,
            },
            score: Score::default(),
            game_first_server: first_server,
            server: first_server,
            serve_index: 0,
            consecutive_lets: 0,
            rally_start_s: 0.0,
            striker: first_server.other(),
            last_hitter: None,
            bounced: false,
            serve_phase: false,
            net_since_hit: false,
            stats: empty_stats(first_server),
        }
    }

    /// The score so far.
    pub fn score(&self) -> Score {
        self.score
    }
    /// Whether the match is over.
    pub fn is_over(&self) -> bool {
        self.phase == Phase::Over
    }
    /// Whether the ball is in play.
    pub fn in_play(&self) -> bool {
        self.phase == Phase::Rally
    }
    /// The side serving the current or next rally.
    pub fn server(&self) -> Side {
        self.server
    }
    /// The player who must hit the ball next (meaningful while in play).
    pub fn striker(&self) -> Side {
        self.striker
    }
    /// Launched serves so far.
    pub fn serve_index(&self) -> u32 {
        self.serve_index
    }
    /// Whether the striker is on the first incoming pass of the rally (receiving the serve).
    pub fn receiving_serve(&self) -> bool {
        self.in_play() && self.last_hitter.is_none()
    }

    /// If the serve machine should launch at `t`, starts the rally and returns the server.
    pub fn poll_launch(&mut self, t: f64, step: u64, events: &mut Vec<Event>) -> Option<Side> {
        match self.phase {
            Phase::Waiting { launch_at_s } if t + 1e-9 >= launch_at_s => {
                self.phase = Phase::Rally;
                self.rally_start_s = t;
                self.striker = self.server.other();
                self.last_hitter = None;
                self.bounced = false;
                self.serve_phase = true;
                self.net_since_hit = false;
                self.stats = empty_stats(self.server);
                self.stats.serve_index = self.serve_index;
                push(
                    events,
                    t,
                    step,
                    EventKind::Serve {
                        server: self.server,
                        serve_index: self.serve_index,
                    },
                );
                self.serve_index += 1;
                Some(self.server)
            }
            _ => None,
        }
    }

    /// Records the receiver's current blade-ball distance (first incoming pass only).
    pub fn observe_receiver_distance(&mut self, dist_m: f32) {
        if self.receiving_serve() && dist_m < self.stats.receiver_min_dist_m {
            self.stats.receiver_min_dist_m = dist_m;
        }
    }

    /// Checks the rally timeout; returns the finished rally if it ended.
    pub fn poll_timeout(
        &mut self,
        t: f64,
        step: u64,
        events: &mut Vec<Event>,
    ) -> Option<RallyOutcome> {
        if self.phase == Phase::Rally && t - self.rally_start_s > self.rules.rally_timeout_s {
            return Some(self.let_(LetReason::Timeout, t, step, events));
        }
        None
    }

    /// Feeds one physical touch; returns the finished rally if this touch ended it.
    pub fn touch(
        &mut self,
        touch: Touch,
        t: f64,
        step: u64,
        events: &mut Vec<Event>,
    ) -> Option<RallyOutcome> {
        if let Touch::Fall(p) = touch
            && self.phase != Phase::Over
        {
            // A fall is recorded whenever it happens; it costs a point only during play.
            push(events, t, step, EventKind::Fall { player: p });
            return (self.phase == Phase::Rally)
                .then(|| self.point(p.other(), PointReason::Fall, t, step, events));
        }
        if self.phase != Phase::Rally {
            return None;
        }
        match touch {
            Touch::Net => {
                push(events, t, step, EventKind::Net);
                self.net_since_hit = true;
                None
            }
            Touch::Table(side) => {
                push(events, t, step, EventKind::Bounce { side });
                if self.serve_phase {
                    if side == self.striker {
                        if self.net_since_hit {
                            return Some(self.let_(LetReason::ServeNet, t, step, events));
                        }
                        self.serve_phase = false;
                        self.bounced = true;
                        None
                    } else {
                        Some(self.let_(LetReason::ServeMissed, t, step, events))
                    }
                } else if !self.bounced {
                    let hitter = self.last_hitter.unwrap_or(self.striker.other());
                    if side == self.striker {
                        self.bounced = true;
                        self.stats.valid_returns[hitter.index()] += 1;
                        push(events, t, step, EventKind::ValidReturn { player: hitter });
                        None
                    } else {
                        Some(self.point(self.striker, PointReason::OwnHalf, t, step, events))
                    }
                } else {
                    // Bounced once already and nobody hit it: the striker failed.
                    Some(self.point(
                        self.striker.other(),
                        PointReason::DoubleBounce,
                        t,
                        step,
                        events,
                    ))
                }
            }
            Touch::Floor => {
                push(events, t, step, EventKind::Floor);
                if self.serve_phase {
                    Some(self.let_(LetReason::ServeMissed, t, step, events))
                } else if self.bounced {
                    Some(self.point(self.striker.other(), PointReason::Missed, t, step, events))
                } else {
                    let reason = if self.net_since_hit {
                        PointReason::IntoNet
                    } else {
                        PointReason::Out
                    };
                    Some(self.point(self.striker, reason, t, step, events))
                }
            }
            Touch::Paddle(p) => {
                let legal = p == self.striker && self.bounced;
                push(events, t, step, EventKind::Contact { player: p, legal });
                self.stats.contacts[p.index()] += 1;
                if self.last_hitter.is_none() && p == self.server.other() {
                    self.stats.receiver_contact = true;
                    self.stats.receiver_min_dist_m = 0.0;
                }
                if legal {
                    self.last_hitter = Some(p);
                    self.striker = p.other();
                    self.bounced = false;
                    self.net_since_hit = false;
                    None
                } else if p == self.striker {
                    Some(self.point(p.other(), PointReason::Volley, t, step, events))
                } else if self.last_hitter == Some(p) {
                    Some(self.point(p.other(), PointReason::DoubleHit, t, step, events))
                } else {
                    Some(self.point(p.other(), PointReason::Interference, t, step, events))
                }
            }
            Touch::Body(p) => {
                push(events, t, step, EventKind::BodyHit { player: p });
                Some(self.point(p.other(), PointReason::BodyHit, t, step, events))
            }
            Touch::HumanoidOnTable(p) => {
                push(events, t, step, EventKind::TableTouch { player: p });
                Some(self.point(p.other(), PointReason::TableTouch, t, step, events))
            }
            Touch::Fall(_) => None,
        }
    }

    fn finish(&mut self, result: RallyResult, t: f64) -> RallyOutcome {
        let mut out = self.stats;
        out.result = result;
        out.duration_s = t - self.rally_start_s;
        // This rally's receiver: `self.server` may already name the next rally's server.
        let receiver = out.server.other();
        out.receiver_valid_return = out.valid_returns[receiver.index()] > 0;
        self.phase = if self.score.winner.is_some() {
            Phase::Over
        } else {
            Phase::Waiting {
                launch_at_s: t + self.serve_interval_s,
            }
        };
        out
    }

    fn let_(
        &mut self,
        reason: LetReason,
        t: f64,
        step: u64,
        events: &mut Vec<Event>,
    ) -> RallyOutcome {
        self.consecutive_lets += 1;
        if self.consecutive_lets > self.rules.max_consecutive_lets {
            return self.point(self.server.other(), PointReason::LetCap, t, step, events);
        }
        push(events, t, step, EventKind::Let { reason });
        self.finish(RallyResult::Let { reason }, t)
    }

    fn point(
        &mut self,
        winner: Side,
        reason: PointReason,
        t: f64,
        step: u64,
        events: &mut Vec<Event>,
    ) -> RallyOutcome {
        self.consecutive_lets = 0;
        push(events, t, step, EventKind::Point { winner, reason });
        let w = winner.index();
        self.score.points[w] += 1;
        self.score.total_points[w] += 1;
        let [a, b] = self.score.points;
        let (game_over, match_over) = match self.rules.format {
            MatchFormat::FirstTo { points } => {
                let over = a >= points || b >= points;
                (over, over)
            }
            MatchFormat::Games { best_of, points } => {
                let game = (a >= points || b >= points) && a.abs_diff(b) >= 2;
                let needed = best_of / 2 + 1;
                let games_w = self.score.games[w] + u32::from(game);
                (game, game && games_w >= needed)
            }
        };
        if game_over {
            self.score.games[w] += 1;
            push(
                events,
                t,
                step,
                EventKind::GameWon {
                    winner,
                    games: self.score.games,
                },
            );
            self.score.points = [0, 0];
            self.game_first_server = self.game_first_server.other();
        }
        if match_over {
            self.score.winner = Some(winner);
            push(events, t, step, EventKind::MatchWon { winner });
        }
        self.server = self.next_server();
        self.finish(RallyResult::Point { winner, reason }, t)
    }

    /// Service changes every `serves_per_turn` points, every point once both reach
    /// `points - 1` (10-10 in a game to 11).
    fn next_server(&self) -> Side {
        let [a, b] = self.score.points;
        let played = a + b;
        let deuce_at = match self.rules.format {
            MatchFormat::Games { points, .. } => points.saturating_sub(1),
            MatchFormat::FirstTo { .. } => u32::MAX,
        };
        let turns = if a >= deuce_at && b >= deuce_at {
            let before = 2 * deuce_at / self.rules.serves_per_turn;
            before + (played - 2 * deuce_at)
        } else {
            played / self.rules.serves_per_turn
        };
        if turns % 2 == 0 {
            self.game_first_server
        } else {
            self.game_first_server.other()
        }
    }
}

fn empty_stats(server: Side) -> RallyOutcome {
    RallyOutcome {
        serve_index: 0,
        server,
        result: RallyResult::Let {
            reason: LetReason::Timeout,
        },
        contacts: [0, 0],
        valid_returns: [0, 0],
        receiver_contact: false,
        receiver_valid_return: false,
        receiver_min_dist_m: f32::INFINITY,
        duration_s: 0.0,
    }
}

fn push(events: &mut Vec<Event>, t_s: f64, step: u64, kind: EventKind) {
    // The arena reserves room for every event one control step can produce, so this does not
    // allocate; were the reservation ever short, the event is still kept (an event dropped
    // would change the match's events hash), and debug builds say so.
    debug_assert!(
        events.len() < events.capacity(),
        "the referee's event buffer is full: reserve more per control step"
    );
    events.push(Event { t_s, step, kind });
}

#[cfg(test)]
mod tests {
    use super::*;
    use Side::{A, B};
    use Touch::*;

    fn referee() -> Referee {
        Referee::new(MatchRules::default(), B, 0.0, 1.0)
    }

    /// Plays one rally from a launch by B (receiver A) through `touches`; returns its result.
    fn rally(r: &mut Referee, touches: &[Touch]) -> Option<RallyResult> {
        let mut ev = Vec::with_capacity(64);
        let t0 = match r.phase {
            Phase::Waiting { launch_at_s } => launch_at_s,
            _ => 0.0,
        };
        r.poll_launch(t0, 0, &mut ev).expect("launch");
        let mut last = None;
        for (i, &touch) in touches.iter().enumerate() {
            last = r
                .touch(touch, t0 + 0.1 * (i + 1) as f64, 0, &mut ev)
                .map(|o| o.result);
        }
        last
    }

    fn point(winner: Side, reason: PointReason) -> Option<RallyResult> {
        Some(RallyResult::Point { winner, reason })
    }

    #[test]
    fn rules_from_event_sequences() {
        let cases: Vec<(Vec<Touch>, Option<RallyResult>)> = vec![
            (
                vec![Table(A), Paddle(A), Table(B), Table(B)],
                point(A, PointReason::DoubleBounce),
            ),
            (
                vec![Table(A), Table(A)],
                point(B, PointReason::DoubleBounce),
            ),
            (vec![Table(A), Paddle(A), Floor], point(B, PointReason::Out)),
            (
                vec![Table(A), Paddle(A), Net, Floor],
                point(B, PointReason::IntoNet),
            ),
            (
                vec![Table(A), Paddle(A), Net, Table(B), Floor],
                point(A, PointReason::Missed),
            ),
            (
                vec![Table(A), Paddle(A), Table(A)],
                point(B, PointReason::OwnHalf),
            ),
            (
                vec![Table(A), Paddle(A), Paddle(A)],
                point(B, PointReason::DoubleHit),
            ),
            (vec![Paddle(A)], point(B, PointReason::Volley)),
            (
                vec![Table(A), Paddle(A), Paddle(B)],
                point(A, PointReason::Volley),
            ),
            (vec![Table(A), Body(A)], point(B, PointReason::BodyHit)),
            (
                vec![Table(A), HumanoidOnTable(B)],
                point(A, PointReason::TableTouch),
            ),
            (vec![Fall(A)], point(B, PointReason::Fall)),
            (
                vec![Table(A), Paddle(A), Fall(B)],
                point(A, PointReason::Fall),
            ),
            (
                vec![Table(B)],
                Some(RallyResult::Let {
                    reason: LetReason::ServeMissed,
                }),
            ),
            (
                vec![Floor],
                Some(RallyResult::Let {
                    reason: LetReason::ServeMissed,
                }),
            ),
            (
                vec![Net, Table(A)],
                Some(RallyResult::Let {
                    reason: LetReason::ServeNet,
                }),
            ),
            (
                vec![Table(A), Paddle(A), Table(B), Paddle(B), Table(A), Floor],
                point(B, PointReason::Missed),
            ),
            (vec![Table(A), Paddle(A), Table(B)], None),
        ];
        for (touches, expected) in cases {
            let mut r = referee();
            assert_eq!(rally(&mut r, &touches), expected, "{touches:?}");
        }
    }

    #[test]
    fn the_receivers_return_is_credited_when_service_changes_after_the_point() {
        let mut r = referee();
        let mut ev = Vec::with_capacity(64);
        // Two rallies served by B: A returns, B lets it bounce twice. After the second point
        // the service passes to A; that rally's outcome still belongs to receiver A.
        for k in 0..2 {
            let t0 = match r.phase {
                Phase::Waiting { launch_at_s } => launch_at_s,
                _ => 0.0,
            };
            r.poll_launch(t0, 0, &mut ev).expect("launch");
            let mut out = None;
            for (i, t) in [Table(A), Paddle(A), Table(B), Table(B)]
                .into_iter()
                .enumerate()
            {
                out = r.touch(t, t0 + 0.1 * (i + 1) as f64, 0, &mut ev);
            }
            let out = out.expect("a point");
            assert_eq!(out.server, B, "rally {k}");
            assert!(out.receiver_valid_return, "rally {k}: {out:?}");
        }
        assert_eq!(r.server, A, "service changed after two points");
    }

    #[test]
    fn valid_returns_and_receiver_stats_are_counted() {
        let mut r = referee();
        let mut ev = Vec::with_capacity(64);
        r.poll_launch(0.0, 0, &mut ev);
        r.observe_receiver_distance(0.3);
        r.observe_receiver_distance(0.1);
        for (i, t) in [Table(A), Paddle(A), Table(B), Paddle(B), Table(A)]
            .into_iter()
            .enumerate()
        {
            assert!(r.touch(t, i as f64, 0, &mut ev).is_none());
        }
        let out = r.touch(Table(A), 9.0, 0, &mut ev).unwrap();
        assert_eq!(out.valid_returns, [1, 1]);
        assert_eq!(out.contacts, [1, 1]);
        assert!(out.receiver_contact && out.receiver_valid_return);
        assert_eq!(out.receiver_min_dist_m, 0.0);
        assert!(
            ev.iter()
                .any(|e| e.kind == EventKind::ValidReturn { player: A })
        );
    }

    #[test]
    fn timeout_is_a_let_and_the_cap_awards_a_point() {
        let rules = MatchRules {
            max_consecutive_lets: 2,
            rally_timeout_s: 1.0,
            ..MatchRules::default()
        };
        let mut r = Referee::new(rules, A, 0.0, 0.5);
        let mut ev = Vec::with_capacity(64);
        let mut t = 0.0;
        let mut results = vec![];
        while results.len() < 3 {
            r.poll_launch(t, 0, &mut ev);
            if let Some(o) = r.poll_timeout(t, 0, &mut ev) {
                results.push(o.result);
            }
            t += 0.01;
        }
        assert_eq!(
            results[0],
            RallyResult::Let {
                reason: LetReason::Timeout
            }
        );
        assert_eq!(
            results[1],
            RallyResult::Let {
                reason: LetReason::Timeout
            }
        );
        assert_eq!(
            results[2],
            RallyResult::Point {
                winner: B,
                reason: PointReason::LetCap
            }
        );
    }

    #[test]
    fn game_to_eleven_won_by_two_with_service_rotation() {
        let mut r = Referee::new(MatchRules::default(), A, 0.0, 0.0);
        let mut ev = Vec::with_capacity(256);
        let mut servers = vec![];
        // A wins 10 points, B wins 10 points alternately; then B, A, A (deuce play), then A wins.
        let winners: Vec<Side> = (0..20)
            .map(|i| if i % 2 == 0 { A } else { B })
            .chain([B, A, A, A])
            .collect();
        for w in winners {
            if r.is_over() {
                break;
            }
            servers.push(r.server());
            r.poll_launch(1e9, 0, &mut ev);
            // The loser's body is hit: a point for the winner.
            r.touch(Touch::Body(w.other()), 1e9, 0, &mut ev);
            r.phase = Phase::Waiting { launch_at_s: 0.0 };
            if r.score.winner.is_some() {
                r.phase = Phase::Over;
            }
        }
        assert_eq!(&servers[..6], &[A, A, B, B, A, A]);
        // From 10-10 service alternates every point.
        assert_eq!(servers[20], A);
        assert_eq!(servers[21], B);
        assert_eq!(r.score().winner, Some(A));
        assert_eq!(r.score().games, [1, 0]);
        assert_eq!(r.score().total_points, [13, 11]);
    }

    #[test]
    fn first_to_n_never_draws() {
        let rules = MatchRules {
            format: MatchFormat::FirstTo { points: 3 },
            ..MatchRules::default()
        };
        let mut r = Referee::new(rules, A, 0.0, 0.0);
        let mut ev = Vec::with_capacity(64);
        for w in [A, B, A, B, B] {
            r.poll_launch(0.0, 0, &mut ev);
            r.touch(Touch::Body(w.other()), 0.0, 0, &mut ev);
        }
        assert_eq!(r.score().winner, Some(B));
        assert!(r.is_over());
    }

    #[test]
    fn a_fall_between_rallies_is_recorded_and_costs_no_point() {
        let mut r = referee();
        let mut ev = Vec::new();
        assert_eq!(r.touch(Fall(A), 0.0, 0, &mut ev), None);
        assert_eq!(ev.len(), 1);
        assert!(matches!(ev[0].kind, EventKind::Fall { player: A }));
        assert_eq!(r.score().total_points, [0, 0]);
        assert!(!r.in_play());
    }
}
