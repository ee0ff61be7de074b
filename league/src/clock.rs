//! The league's clock: Unix milliseconds that never step backward while the coordinator runs.

use std::time::{SystemTime, UNIX_EPOCH};

/// The league's time in Unix milliseconds: the wall clock read once, at the process's first
/// call, plus the monotonic time since ([`MonotonicClock`]). Lease deadlines, heartbeats and
/// expiry all read it, so a step of the system clock while the coordinator runs (NTP, an
/// operator) neither expires every lease at once nor keeps dead ones alive. A restart re-reads
/// the wall clock: a step across a restart moves the deadlines stored before it once.
pub fn now_ms() -> i64 {
    static CLOCK: std::sync::OnceLock<MonotonicClock> = std::sync::OnceLock::new();
    CLOCK.get_or_init(MonotonicClock::start).now_ms()
}

/// Unix time from one reading of the wall clock and the monotonic clock since.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    wall_ms: i64,
    at: std::time::Instant,
}

impl MonotonicClock {
    /// Anchored at the wall clock now.
    pub fn start() -> Self {
        let wall_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_millis() as i64)
            .unwrap_or(0);
        Self::anchored(wall_ms, std::time::Instant::now())
    }

    /// Anchored at `wall_ms` at the instant `at`.
    pub fn anchored(wall_ms: i64, at: std::time::Instant) -> Self {
        Self { wall_ms, at }
    }

    /// The anchor plus the monotonic milliseconds since it (never decreasing).
    pub fn now_ms(&self) -> i64 {
        self.wall_ms + self.at.elapsed().as_millis() as i64
    }
}

#[cfg(test)]
mod tests {
    use super::{MonotonicClock, now_ms};

    #[test]
    fn the_clock_advances_with_the_monotonic_clock_only() {
        // Anchored at a wall time far from today's: what it reads after is that anchor plus the
        // elapsed monotonic time, whatever the system clock says meanwhile.
        let start = std::time::Instant::now();
        let c = MonotonicClock::anchored(1_000, start);
        std::thread::sleep(std::time::Duration::from_millis(20));
        let (t, elapsed) = (c.now_ms(), start.elapsed().as_millis() as i64);
        assert!(
            (1_020..=1_000 + elapsed).contains(&t),
            "{t} after {elapsed} ms"
        );
        let mut last = t;
        for _ in 0..1000 {
            let now = c.now_ms();
            assert!(now >= last);
            last = now;
        }
        // The process clock starts at the wall clock.
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis() as i64;
        assert!((now_ms() - wall).abs() < 60_000);
    }
}
