use arena::config::ArenaConfig;
use arena::scripted::Controller;
use arena::{Arena, EventKind, Side};
use player::striker::{PlannerConfig, Striker};
fn main() {
    let cfg = ArenaConfig::default();
    let lead: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.03);
    let nw: f64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let mut pc = PlannerConfig::default();
    pc.servo_lead_s = lead;
    pc.ik_normal_weight = nw;
    pc.model.paddle_tangential_retention = std::env::var("KT").map(|s| s.parse().unwrap()).unwrap_or(0.6);
    pc.swing_blend = std::env::var("BLEND").map(|s| s.parse().unwrap()).unwrap_or(0.3);
    pc.approach_s = std::env::var("APPROACH").map(|s| s.parse().unwrap()).unwrap_or(0.15);
    let mut tot = [0usize; 4];
    for seed in 0..6u64 {
        let mut arena = Arena::new(cfg.clone(), 100 + seed).unwrap();
        let robot = arena.robot().clone();
        let mut s = [Striker::new(pc.clone(), &robot, &cfg, 1), Striker::new(pc.clone(), &robot, &cfg, 2)];
        let mut plan_at: [Option<player::plan::StrikePlan>; 2] = [None, None];
        for _ in 0..1500 {
            let o = arena.output();
            let a = [s[0].act(&o.obs[0], &o.mocap[0]), s[1].act(&o.obs[1], &o.mocap[1])];
            for i in 0..2 { if let Some(p) = s[i].plan() { plan_at[i] = Some(*p); } }
            let out = match arena.step(&a) { Ok(o) => o.clone(), Err(_) => break };
            for e in &out.events {
                if let EventKind::Contact { player, legal } = e.kind {
                    let i = player.index();
                    let ob = &out.obs[i];
                    if let Some(p) = plan_at[i] {
                        let n = ob.paddle_normal; let v = ob.paddle_lin_vel;
                        let dn = (n[0] as f64*p.paddle_normal[0]+n[1] as f64*p.paddle_normal[1]+n[2] as f64*p.paddle_normal[2]).abs().acos().to_degrees();
                        let pv = p.paddle_vel;
                        println!("{:?} legal {} t {:.3} plan t {:.3} | normal err {:5.1} deg | paddle v {:5.2},{:5.2},{:5.2} plan {:5.2},{:5.2},{:5.2} | pos {:.2},{:.2},{:.2} plan {:.2},{:.2},{:.2}",
                          player, legal, e.t_s, p.t_strike_s, dn, v[0],v[1],v[2], pv[0],pv[1],pv[2], ob.paddle_pos[0],ob.paddle_pos[1],ob.paddle_pos[2], p.paddle_pos[0],p.paddle_pos[1],p.paddle_pos[2]);
                    }
                    tot[0] += 1;
                }
                if let EventKind::ValidReturn { .. } = e.kind { tot[1] += 1; }
                if let EventKind::Point { reason, .. } = e.kind { println!("   point {:?}", reason); }
            }
        }
    }
    println!("contacts {} valid {}", tot[0], tot[1]);
    let _ = Side::A;
}
