//! Motion capture: players see the ball only through timestamped, delayed, noisy samples.
//!
//! Samples are taken at `rate_hz` on a fixed clock, each one the ball's true position at its
//! capture time (linear between physics steps) plus Gaussian noise, and delivered `delay` later
//! (one delay per episode, uniform in the configured range). Fixed-size buffers: nothing is
//! allocated per step.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::MocapConfig;

/// Largest supported delivery delay (s).
pub const DELAY_S_MAX: f64 = 0.05;
/// Largest supported sample rate (Hz).
pub const RATE_HZ_MAX: f64 = 2000.0;
/// Capacity of the in-flight sample queue: DELAY_S_MAX * RATE_HZ_MAX samples, plus margin.
pub const PENDING_MAX: usize = 128;
/// Most samples one control step can deliver (a 0.05 s control step at 2 kHz is 100).
pub const SAMPLES_PER_CONTROL_STEP_MAX: usize = 128;

/// One motion-capture sample, in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// Capture time (s since reset).
    pub t_s: f64,
    /// Measured position (m).
    pub pos: [f32; 3],
}

/// The capture clock, the in-flight queue and the noise model.
#[derive(Debug, Clone)]
pub struct Mocap {
    period_s: f64,
    delay_s: f64,
    sigma_m: f64,
    next_capture: u64,
    pending: [MocapSample; PENDING_MAX],
    pending_head: usize,
    pending_len: usize,
}

impl Mocap {
    /// A fresh capture system; draws this episode's delay from `rng`.
    pub fn new(cfg: &MocapConfig, rng: &mut ChaCha8Rng) -> Self {
        let delay_s = if cfg.delay_s[1] > cfg.delay_s[0] {
            rng.random_range(cfg.delay_s[0]..=cfg.delay_s[1])
        } else {
            cfg.delay_s[0]
        };
        Self {
            period_s: 1.0 / cfg.rate_hz,
            delay_s,
            sigma_m: cfg.noise_sigma_m,
            next_capture: 0,
            pending: [MocapSample {
                t_s: 0.0,
                pos: [0.0; 3],
            }; PENDING_MAX],
            pending_head: 0,
            pending_len: 0,
        }
    }

    /// This episode's delivery delay (s).
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// Captures every sample whose time falls in `(t0, t1]`, the ball moving linearly from `p0`
    /// to `p1`; `visible` false (ball parked) captures nothing but keeps the clock.
    pub fn capture(
        &mut self,
        t0: f64,
        t1: f64,
        p0: [f64; 3],
        p1: [f64; 3],
        visible: bool,
        rng: &mut ChaCha8Rng,
    ) {
        loop {
            let tc = self.next_capture as f64 * self.period_s;
            if tc > t1 + 1e-12 {
                break;
            }
            self.next_capture += 1;
            if !visible || tc < t0 - 1e-12 {
                continue;
            }
            let a = if t1 > t0 {
                ((tc - t0) / (t1 - t0)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let mut pos = [0.0f32; 3];
            for k in 0..3 {
                let n: f64 = StandardNormal.sample(rng);
                pos[k] = (p0[k] + a * (p1[k] - p0[k]) + self.sigma_m * n) as f32;
            }
            if self.pending_len == PENDING_MAX {
                // Cannot happen within the validated rate and delay; drop the oldest.
                self.pending_head = (self.pending_head + 1) % PENDING_MAX;
                self.pending_len -= 1;
            }
            let tail = (self.pending_head + self.pending_len) % PENDING_MAX;
            self.pending[tail] = MocapSample { t_s: tc, pos };
            self.pending_len += 1;
        }
    }

    /// Moves every sample delivered by time `t` (capture time + delay <= t) into `out`.
    pub fn deliver(&mut self, t: f64, out: &mut Vec<MocapSample>) {
        while self.pending_len > 0 {
            let s = self.pending[self.pending_head];
            if s.t_s + self.delay_s > t + 1e-12 {
                break;
            }
            if out.len() < out.capacity() {
                out.push(s);
            }
            self.pending_head = (self.pending_head + 1) % PENDING_MAX;
            self.pending_len -= 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn samples_arrive_at_rate_after_delay_without_noise() {
        let cfg = MocapConfig {
            rate_hz: 360.0,
            delay_s: [0.006, 0.006],
            noise_sigma_m: 0.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut m = Mocap::new(&cfg, &mut rng);
        let mut out = Vec::with_capacity(SAMPLES_PER_CONTROL_STEP_MAX);
        let dt = 0.002;
        for i in 0..50 {
            let (t0, t1) = (i as f64 * dt, (i + 1) as f64 * dt);
            m.capture(t0, t1, [t0, 0.0, 0.0], [t1, 0.0, 0.0], true, &mut rng);
        }
        m.deliver(0.1, &mut out);
        // Captures at k/360 <= 0.1 - 0.006.
        let expected = (0.094f64 * 360.0).floor() as usize + 1;
        assert_eq!(out.len(), expected);
        for s in &out {
            assert!(
                (s.pos[0] as f64 - s.t_s).abs() < 1e-6,
                "linear interpolation"
            );
        }
    }
}
