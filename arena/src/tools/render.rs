//! `arena render`: one rally drawn as top (x-y) and side (x-z) views: the table, the net, the
//! ball's recent path ([`TRAIL_S`]) and both humanoids as stick figures, as PNG frames or an
//! animated GIF.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::config::ArenaConfig;
use crate::error::ArenaError;
use crate::tools::export::{Recording, record};

/// Frame width (px): two panels side by side.
pub const FRAME_W_PX: u32 = 960;
/// Frame height (px).
pub const FRAME_H_PX: u32 = 360;
/// Most frames rendered (a GIF of a long rally stays small).
pub const FRAMES_MAX: usize = 1_000;
const SCALE_PX_PER_M: f32 = 62.0;
/// The ball's trail drawn behind it (s): its last shot or two, so a long rally stays readable.
pub const TRAIL_S: f64 = 1.2;

/// Draws a one-pixel line from `a` to `b` (pixels), clipped to the image.
pub fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), c: Rgb<u8>) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i32).max(1);
    for i in 0..=n {
        let t = i as f32 / n as f32;
        let x = a.0 + t * (b.0 - a.0);
        let y = a.1 + t * (b.1 - a.1);
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, c);
        }
    }
}

/// Draws a filled disc of radius `r` pixels at `p`, clipped to the image.
pub fn dot(img: &mut RgbImage, p: (f32, f32), r: i32, c: Rgb<u8>) {
    for dx in -r..=r {
        for dy in -r..=r {
            if dx * dx + dy * dy <= r * r {
                let (x, y) = (p.0 as i32 + dx, p.1 as i32 + dy);
                if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                    img.put_pixel(x as u32, y as u32, c);
                }
            }
        }
    }
}

/// Draws frame `k` of a recording.
pub fn frame(rec: &Recording, cfg: &ArenaConfig, k: usize) -> RgbImage {
    let mut img = RgbImage::from_pixel(FRAME_W_PX, FRAME_H_PX, Rgb([250, 250, 245]));
    let half = FRAME_W_PX as f32 / 2.0;
    // Panel transforms: top view (x right, y up), side view (x right, z up).
    let top = |p: [f32; 3]| {
        (
            half / 2.0 + p[0] * SCALE_PX_PER_M,
            FRAME_H_PX as f32 / 2.0 - p[1] * SCALE_PX_PER_M,
        )
    };
    let side = |p: [f32; 3]| {
        (
            half + half / 2.0 + p[0] * SCALE_PX_PER_M,
            FRAME_H_PX as f32 - 20.0 - p[2] * SCALE_PX_PER_M,
        )
    };
    let (hl, hw, h) = (
        cfg.table.half_length_m() as f32,
        cfg.table.half_width_m() as f32,
        cfg.table.height_m as f32,
    );
    let green = Rgb([30, 110, 60]);
    let corners = [[-hl, -hw, h], [hl, -hw, h], [hl, hw, h], [-hl, hw, h]];
    for i in 0..4 {
        line(&mut img, top(corners[i]), top(corners[(i + 1) % 4]), green);
    }
    let net_h = h + cfg.table.net_height_m as f32;
    let net_y = hw + cfg.table.net_overhang_m as f32;
    line(
        &mut img,
        top([0.0, -net_y, h]),
        top([0.0, net_y, h]),
        Rgb([60, 60, 60]),
    );
    line(&mut img, side([-hl, 0.0, h]), side([hl, 0.0, h]), green);
    line(
        &mut img,
        side([0.0, 0.0, h]),
        side([0.0, 0.0, net_h]),
        Rgb([60, 60, 60]),
    );
    line(
        &mut img,
        side([-3.5, 0.0, 0.0]),
        side([3.5, 0.0, 0.0]),
        Rgb([150, 150, 150]),
    );
    line(
        &mut img,
        (half, 0.0),
        (half, FRAME_H_PX as f32),
        Rgb([200, 200, 200]),
    );
    let row = &rec.rows[k];
    for (s, colour) in [(0, Rgb([40, 70, 200])), (1, Rgb([200, 60, 40]))] {
        let links = &row.links[s];
        for (i, parent) in rec.parents.iter().enumerate() {
            if let Some(p) = parent {
                let (a, b) = (links[*p].0, links[i].0);
                line(&mut img, top(a), top(b), colour);
                line(&mut img, side(a), side(b), colour);
            }
        }
        if let Some(i) = rec.link_names.iter().position(|n| n == "paddle") {
            dot(&mut img, top(links[i].0), 4, colour);
            dot(&mut img, side(links[i].0), 4, colour);
        }
    }
    let orange = Rgb([240, 140, 0]);
    let first = rec.rows[..=k].partition_point(|r| r.t_s < rec.rows[k].t_s - TRAIL_S);
    for w in rec.rows[first..=k].windows(2) {
        let (a, b) = (
            w[0].ball_pos.map(|x| x as f32),
            w[1].ball_pos.map(|x| x as f32),
        );
        if (a[2] - b[2]).abs() < 1.0 {
            line(&mut img, top(a), top(b), orange);
            line(&mut img, side(a), side(b), orange);
        }
    }
    let b = row.ball_pos.map(|x| x as f32);
    dot(&mut img, top(b), 3, orange);
    dot(&mut img, side(b), 3, orange);
    img
}

/// Renders rally `rally` to `out`: a `.gif`, or a folder of `frame_NNNN.png`. Returns frames.
pub fn render(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
    rally: u32,
    fps: f64,
    out: &Path,
) -> Result<usize, ArenaError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(ArenaError::Config(format!("fps must be > 0, got {fps}")));
    }
    render_recording(&record(cfg, seed, a, b, rally)?, cfg, fps, out)
}

/// Renders a recording to `out`: a `.gif`, or a folder of `frame_NNNN.png`. Returns frames.
pub fn render_recording(
    rec: &Recording,
    cfg: &ArenaConfig,
    fps: f64,
    out: &Path,
) -> Result<usize, ArenaError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(ArenaError::Config(format!("fps must be > 0, got {fps}")));
    }
    let t0 = rec.rows[0].t_s;
    let mut picks = Vec::new();
    let mut next_t = t0;
    for (k, r) in rec.rows.iter().enumerate() {
        if r.t_s + 1e-9 >= next_t && picks.len() < FRAMES_MAX {
            picks.push(k);
            next_t += 1.0 / fps;
        }
    }
    let io = |e: String| ArenaError::Config(format!("{}: {e}", out.display()));
    if out.extension().is_some_and(|e| e == "gif") {
        let file = std::fs::File::create(out).map_err(|e| io(e.to_string()))?;
        let mut enc = image::codecs::gif::GifEncoder::new(std::io::BufWriter::new(file));
        enc.set_repeat(image::codecs::gif::Repeat::Infinite)
            .map_err(|e| io(e.to_string()))?;
        let delay = image::Delay::from_numer_denom_ms((1000.0 / fps) as u32, 1);
        for &k in &picks {
            let rgba = image::DynamicImage::ImageRgb8(frame(rec, cfg, k)).to_rgba8();
            enc.encode_frame(image::Frame::from_parts(rgba, 0, 0, delay))
                .map_err(|e| io(e.to_string()))?;
        }
    } else {
        std::fs::create_dir_all(out).map_err(|e| io(e.to_string()))?;
        for (i, &k) in picks.iter().enumerate() {
            frame(rec, cfg, k)
                .save(out.join(format!("frame_{i:04}.png")))
                .map_err(|e| io(e.to_string()))?;
        }
    }
    Ok(picks.len())
}
