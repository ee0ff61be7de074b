use arena::config::ArenaConfig;
use arena::scripted::Controller;
use arena::{Arena, EventKind};
use player::striker::{PlannerConfig, Striker};
fn main() {
    let cfg = ArenaConfig::default();
    let pc = PlannerConfig::default();
    let mut arena = Arena::new(cfg.clone(), 101).unwrap();
    let robot = arena.robot().clone();
    let mut s = [Striker::new(pc.clone(), &robot, &cfg, 1), Striker::new(pc.clone(), &robot, &cfg, 2)];
    let mut hist: Vec<String> = vec![];
    let mut shown = 0;
    for _ in 0..1500 {
        let o = arena.output();
        let a = [s[0].act(&o.obs[0], &o.mocap[0]), s[1].act(&o.obs[1], &o.mocap[1])];
        let recv = if arena.referee().in_play() { Some(arena.referee().striker()) } else { None };
        let out = match arena.step(&a) { Ok(o) => o.clone(), Err(_) => break };
        if let Some(r) = recv {
            let i = r.index(); let ob = &out.obs[i];
            if let Some(p) = s[i].plan() {
                hist.push(format!("t {:.3} tau {:+.3} pos {:.2},{:.2},{:.2} vel {:+.2},{:+.2},{:+.2} | plan pos {:.2},{:.2},{:.2} vel {:+.2},{:+.2},{:+.2} carriage {:+.2},{:+.2}", out.obs[0].t_s, p.t_strike_s - ob.t_s, ob.paddle_pos[0], ob.paddle_pos[1], ob.paddle_pos[2], ob.paddle_lin_vel[0], ob.paddle_lin_vel[1], ob.paddle_lin_vel[2], p.paddle_pos[0], p.paddle_pos[1], p.paddle_pos[2], p.paddle_vel[0], p.paddle_vel[1], p.paddle_vel[2], ob.carriage[0], ob.carriage[1]));
            }
        }
        for e in &out.events {
            if let EventKind::Contact { .. } = e.kind {
                if shown < 3 { for h in hist.iter().rev().take(12).rev() { println!("{h}"); } println!("---- contact at {:.3}", e.t_s); shown += 1; }
            }
            if let EventKind::Serve { .. } = e.kind { hist.clear(); }
        }
    }
}
