//! A floating-base match of two players on the whole-body controller, with what their bodies
//! did: falls, the feet's slide, pelvis height and the controller's estimates.
//!
//! `cargo run --release -p player --example wbc_stand -- [SECONDS] [KIND] [ROBOT] [SEED]`;
//! KIND `step:DY` holds the stance and asks for the base DY metres to the side from 1 s.

use arena::config::{ArenaConfig, BaseMode};
use arena::{Arena, Side};
use player::PlayerSpec;
use player::bench::wbc::BaseMover;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).map_or(Ok(30.0), |s| s.parse())?;
    let kind = args.get(2).map_or("idle", String::as_str);
    let robot_name = args.get(3).map_or("g1", String::as_str);
    let seed: u64 = args.get(4).map_or(Ok(1), |s| s.parse())?;
    // WBC_FALLS (with WBC_CONFIG): the controller's estimates over the last second before each
    // fall, beside the simulator's true pelvis.
    let probes: [std::sync::Arc<std::sync::Mutex<std::collections::VecDeque<Probed>>>; 2] =
        Default::default();
    let mut cfg = ArenaConfig::default();
    cfg.robot.base_mode = BaseMode::Floating;
    cfg.robot.name = robot_name.into();
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let robot = arena.robot().clone();
    let mut players: [Box<dyn arena::Controller>; 2] = if let Some(dy) = kind.strip_prefix("step:")
    {
        let dy: f64 = dy.parse()?;
        let wrap =
            |inner: Box<dyn arena::Controller>| -> anyhow::Result<Box<dyn arena::Controller>> {
                // WBC_CONFIG: a whole-body controller config (TOML) to try instead of the defaults.
                let wbc: player::wbc::WbcConfig = match std::env::var("WBC_CONFIG") {
                    Ok(text) => toml::from_str(&text)?,
                    Err(_) => Default::default(),
                };
                Ok(Box::new(player::wbc::WholeBody::new(
                    inner, wbc, &robot, &cfg,
                )?))
            };
        [
            wrap(Box::new(BaseMover::new(
                robot.stance(),
                1.0,
                [0.0, dy, 0.0],
            )))?,
            wrap(Box::new(BaseMover::new(robot.stance(), 1.0, [0.0; 3])))?,
        ]
    } else if let Ok(text) = std::env::var("WBC_CONFIG") {
        // Any player kind on a whole-body controller config to try; WBC_HOLD (comma-separated
        // joint-name fragments) also holds those joints at the stance and WBC_HOLD_BASE sends
        // no base target, to find what in a player's motion topples it.
        let wbc: player::wbc::WbcConfig = toml::from_str(&text)?;
        let spec = PlayerSpec::parse(kind)?;
        let hold: Vec<String> = std::env::var("WBC_HOLD")
            .map(|h| {
                h.split(',')
                    .filter(|x| !x.is_empty())
                    .map(String::from)
                    .collect()
            })
            .unwrap_or_default();
        let mut out = Vec::new();
        for (side, s) in [seed, seed + 1].into_iter().enumerate() {
            let inner: Box<dyn arena::Controller> = Box::new(Hold {
                inner: spec.build_upper(&robot, &cfg, s)?,
                joints: robot
                    .joints
                    .iter()
                    .enumerate()
                    .filter(|(_, j)| hold.iter().any(|h| j.name.contains(h.as_str())))
                    .map(|(k, _)| k)
                    .collect(),
                stance: robot.stance(),
                hold_base: std::env::var("WBC_HOLD_BASE").is_ok(),
            });
            out.push(Box::new(Probe {
                wbc: player::wbc::WholeBody::new(inner, wbc.clone(), &robot, &cfg)?,
                log: std::sync::Arc::clone(&probes[side]),
            }) as Box<dyn arena::Controller>);
        }
        let b = out.pop().expect("two players");
        let a = out.pop().expect("two players");
        [a, b]
    } else {
        let spec = PlayerSpec::parse(kind)?;
        [
            spec.build(&robot, &cfg, seed)?,
            spec.build(&robot, &cfg, seed + 1)?,
        ]
    };
    let verbose = std::env::var("WBC_TRACE").is_ok();
    let feet = robot.spec.foot_links.clone();
    let foot_pos = |a: &Arena, side: Side| -> [[f32; 3]; 2] {
        let mut out = [[0.0; 3]; 2];
        for (name, pose) in a.link_poses(side) {
            for (k, f) in feet.iter().enumerate() {
                if name == f {
                    out[k] = pose.translation.to_array();
                }
            }
        }
        out
    };
    let steps = (secs / cfg.physics.control_dt_s()).round() as usize;
    let mut start = [foot_pos(&arena, Side::A), foot_pos(&arena, Side::B)];
    let mut slide_max = [0.0f32; 2];
    let mut pelvis_min = [f32::INFINITY; 2];
    let mut falls_seen = [0u32; 2];
    for step in 0..steps {
        let out = arena.output();
        let actions = [
            players[0].act(&out.obs[0], &out.mocap[0]),
            players[1].act(&out.obs[1], &out.mocap[1]),
        ];
        let out = arena.step(&actions)?;
        let falls = [out.obs[0].falls, out.obs[1].falls];
        let pelvis = [out.obs[0].base_pos[2], out.obs[1].base_pos[2]];
        let t = out.obs[0].t_s;
        for side in Side::BOTH {
            let i = side.index();
            if falls[i] != falls_seen[i] {
                eprintln!("t {t:.2} s: {side:?} fell (pelvis {:.3} m)", pelvis[i]);
                if std::env::var("WBC_FALLS").is_ok() {
                    let every = std::env::var("WBC_FALLS")
                        .ok()
                        .and_then(|s| s.parse().ok())
                        .unwrap_or(5);
                    for p in probes[i].lock().unwrap().iter().step_by(every) {
                        eprintln!("  {p}");
                    }
                }
                falls_seen[i] = falls[i];
            }
        }
        if step == 25 {
            // After the first half second of settling: the feet's reference positions.
            start = [foot_pos(&arena, Side::A), foot_pos(&arena, Side::B)];
        }
        if step > 25 {
            for side in Side::BOTH {
                let i = side.index();
                let now = foot_pos(&arena, side);
                for k in 0..2 {
                    let dx = now[k][0] - start[i][k][0];
                    let dy = now[k][1] - start[i][k][1];
                    slide_max[i] = slide_max[i].max((dx * dx + dy * dy).sqrt());
                }
                pelvis_min[i] = pelvis_min[i].min(pelvis[i]);
            }
        }
        if verbose {
            let o = &arena.output().obs[0];
            let mut soles = String::new();
            for (name, pose) in arena.link_poses(Side::A) {
                if feet.iter().any(|f| f == name) {
                    let p = pose.translation;
                    let (r, pt, y) = pose
                        .rotation
                        .to_euler(arena::rapier3d::glamx::EulerRot::ZYX);
                    soles += &format!(
                        " [{:+.3} {:+.3} {:.3} rpy {:+.2} {:+.2} {:+.2}]",
                        p.x, p.y, p.z, y, pt, r
                    );
                }
            }
            eprintln!(
                "t {t:5.2} pelvis {:+.3} {:+.3} {:.3} feet {:?}{soles}",
                o.base_pos[0], o.base_pos[1], o.base_pos[2], o.foot_contact
            );
        }
        if step % 250 == 0 {
            let o = &arena.output().obs[0];
            eprintln!(
                "t {t:6.1} s  A pelvis z {:.3} feet {:?}  B pelvis z {:.3}",
                o.base_pos[2],
                o.foot_contact,
                arena.output().obs[1].base_pos[2]
            );
        }
        if arena.output().done {
            break;
        }
    }
    println!(
        "{kind} on {robot_name}, {secs} s floating, seed {seed}: falls A {} B {}; feet slide max \
         A {:.1} mm B {:.1} mm; pelvis min A {:.3} B {:.3} m",
        falls_seen[0],
        falls_seen[1],
        slide_max[0] * 1e3,
        slide_max[1] * 1e3,
        pelvis_min[0],
        pelvis_min[1]
    );
    Ok(())
}

/// Another player with some joints held at the stance (and, with `hold_base`, no base target).
struct Hold {
    inner: Box<dyn arena::Controller>,
    joints: Vec<usize>,
    stance: Vec<f32>,
    hold_base: bool,
}

impl arena::Controller for Hold {
    fn act(
        &mut self,
        obs: &arena::Observation,
        mocap: &[arena::mocap::MocapSample],
    ) -> arena::Action {
        let mut a = self.inner.act(obs, mocap);
        for &k in &self.joints {
            a.joint_targets[k] = self.stance[k];
        }
        if self.hold_base {
            a.base_target = [0.0; 3];
        }
        a
    }
}

/// One control step as the fall probe saw it.
#[derive(Debug, Clone, Copy)]
struct Probed {
    t_s: f64,
    /// The simulator's pelvis (own frame).
    pelvis: [f32; 3],
    /// Gravity in the pelvis frame (unit): its x and y are the tilt.
    tilt: [f32; 2],
    state: player::wbc::WbcState,
    contact: [bool; 2],
}

impl std::fmt::Display for Probed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.state;
        write!(
            f,
            "t {:6.2} pelvis true {:+.3} {:+.3} {:.3} est {:+.3} {:+.3} tilt {:+.2} {:+.2} | \
             com {:+.3} {:+.3} {:.3} dcm {:+.3} {:+.3} cop {:+.3} {:+.3} support {:?} contact {:?}",
            self.t_s,
            self.pelvis[0],
            self.pelvis[1],
            self.pelvis[2],
            s.base[0],
            s.base[1],
            self.tilt[0],
            self.tilt[1],
            s.com_m[0],
            s.com_m[1],
            s.com_m[2],
            s.dcm_m[0],
            s.dcm_m[1],
            s.cop_m[0],
            s.cop_m[1],
            s.support,
            self.contact,
        )
    }
}

/// A whole-body controller that keeps its last second of estimates for the fall probe.
struct Probe {
    wbc: player::wbc::WholeBody,
    log: std::sync::Arc<std::sync::Mutex<std::collections::VecDeque<Probed>>>,
}

impl arena::Controller for Probe {
    fn act(
        &mut self,
        obs: &arena::Observation,
        mocap: &[arena::mocap::MocapSample],
    ) -> arena::Action {
        let a = self.wbc.act(obs, mocap);
        let mut log = self.log.lock().unwrap();
        if log.len() == 50 {
            log.pop_front();
        }
        log.push_back(Probed {
            t_s: obs.t_s,
            pelvis: obs.base_pos,
            tilt: [obs.gravity_base[0], obs.gravity_base[1]],
            state: *self.wbc.state(),
            contact: obs.foot_contact,
        });
        a
    }
}
