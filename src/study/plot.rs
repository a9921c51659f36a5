//! Scatter plots of error against time with the Pareto front marked, drawn into an RGB image
//! with the built-in bitmap font: one per knob of `raytree study`.
//!
//! An axis is logarithmic when its positive values span more than [`LOG_RATIO_X`] (time) or
//! [`LOG_RATIO_Y`] (error), else linear (a linear time axis starts at 0). Zeros on a
//! logarithmic axis are drawn one decade below the smallest positive value, at a tick labelled
//! `0`.

use image::{Rgb, RgbImage};

use super::font::{draw_text, draw_text_vertical, text_width, HEIGHT};
use super::pareto_front;

/// Span of the time values beyond which the time axis is logarithmic.
pub const LOG_RATIO_X: f64 = 8.0;
/// Span of the error values beyond which the error axis is logarithmic.
pub const LOG_RATIO_Y: f64 = 10.0;

/// Size of a plot image.
pub const WIDTH: u32 = 800;
pub const HEIGHT_PX: u32 = 540;

const MARGIN_LEFT: i32 = 96;
const MARGIN_RIGHT: i32 = 40;
const MARGIN_TOP: i32 = 68;
const MARGIN_BOTTOM: i32 = 64;
const TEXT_SCALE: u32 = 2;

const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
const GRID: Rgb<u8> = Rgb([225, 225, 225]);
const AXIS: Rgb<u8> = Rgb([80, 80, 80]);
const FRONT: Rgb<u8> = Rgb([200, 40, 30]);
const DOMINATED: Rgb<u8> = Rgb([110, 110, 110]);
const DEFAULT_RING: Rgb<u8> = Rgb([30, 90, 210]);

/// One setting.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Render time, seconds.
    pub x: f64,
    /// Error (≥ 0).
    pub y: f64,
    /// The knob's value, written next to the point.
    pub label: String,
    /// The default setting, ringed.
    pub is_default: bool,
}

/// A plot: title, axis labels and points.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub points: Vec<Point>,
}

/// One axis: linear or logarithmic over [lo, hi] (for a log axis, of log10 values).
#[derive(Debug, Clone, Copy)]
struct Axis {
    log: bool,
    lo: f64,
    hi: f64,
    /// On a log axis with zero values: the value (a power of ten) where zeros are drawn.
    zero_at: Option<f64>,
}

impl Axis {
    fn new(values: &[f64], log_ratio: f64, from_zero: bool) -> Axis {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let pos: Vec<f64> = finite.iter().copied().filter(|&v| v > 0.0).collect();
        let max = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min_pos = pos.iter().copied().fold(f64::INFINITY, f64::min);
        if pos.len() >= 2 && max / min_pos > log_ratio {
            let mut lo = min_pos.log10().floor();
            let hi = max.log10().ceil().max(lo + 1.0);
            let zero_at = if finite.iter().any(|&v| v <= 0.0) {
                lo -= 1.0;
                Some(10f64.powf(lo))
            } else {
                None
            };
            return Axis {
                log: true,
                lo,
                hi,
                zero_at,
            };
        }
        let min = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let (mut lo, mut hi) = if finite.is_empty() {
            (0.0, 1.0)
        } else {
            (if from_zero { min.min(0.0) } else { min }, max)
        };
        if hi <= lo {
            let pad = if hi.abs() > 0.0 { hi.abs() * 0.1 } else { 1.0 };
            if lo == 0.0 {
                hi = lo + pad;
            } else {
                lo -= pad;
                hi += pad;
            }
        } else if !from_zero {
            let pad = (hi - lo) * 0.08;
            lo = if lo >= 0.0 {
                (lo - pad).max(0.0)
            } else {
                lo - pad
            };
            hi += pad;
        } else {
            hi += (hi - lo) * 0.05;
        }
        let step = nice_step((hi - lo) / 5.0);
        Axis {
            log: false,
            lo: (lo / step).floor() * step,
            hi: (hi / step).ceil() * step,
            zero_at: None,
        }
    }

    /// Position of `v` in [0, 1] along the axis.
    fn unit(&self, v: f64) -> f64 {
        if self.log {
            let v = if v <= 0.0 {
                self.zero_at.unwrap_or(10f64.powf(self.lo))
            } else {
                v
            };
            (v.log10() - self.lo) / (self.hi - self.lo)
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    /// Tick values and their labels.
    fn ticks(&self) -> Vec<(f64, String)> {
        if self.log {
            let decades = (self.hi - self.lo).round() as i32;
            let mantissas: &[f64] = if decades <= 2 {
                &[1.0, 2.0, 5.0]
            } else {
                &[1.0]
            };
            let mut out = Vec::new();
            for k in self.lo as i32..=self.hi as i32 {
                for &m in mantissas {
                    let v = m * 10f64.powi(k);
                    if v.log10() > self.hi + 1e-9 {
                        continue;
                    }
                    let label = match self.zero_at {
                        Some(z) if (v - z).abs() <= z * 1e-9 => "0".to_string(),
                        // The decade between the zero row and the data holds no values.
                        Some(z) if v < z * 10.0 && m != 1.0 => continue,
                        _ => format_number(v),
                    };
                    out.push((v, label));
                }
            }
            out
        } else {
            let step = nice_step((self.hi - self.lo) / 5.0);
            let n = ((self.hi - self.lo) / step).round() as i32;
            (0..=n)
                .map(|i| {
                    let v = self.lo + i as f64 * step;
                    let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
                    (v, format_number(v))
                })
                .collect()
        }
    }
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if raw.is_nan() || raw <= 0.0 || !raw.is_finite() {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let n = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    n * p
}

/// A number in at most three significant digits: `0`, `0.25`, `12.5`, `3`, `0.005`, `1e-4`,
/// `2.5e-4`, `1.2e5`.
pub fn format_number(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return if v.is_nan() {
            "nan".into()
        } else {
            "inf".into()
        };
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.')
        } else {
            m
        };
        return format!("{m}e{e}");
    }
    let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Draws `plot`: points on the Pareto front filled red and joined, the others hollow grey,
/// the default setting ringed in blue, each labelled with its value.
pub fn draw(plot: &Plot) -> RgbImage {
    let mut img = RgbImage::from_pixel(WIDTH, HEIGHT_PX, WHITE);
    let xs: Vec<f64> = plot.points.iter().map(|p| p.x).collect();
    let ys: Vec<f64> = plot.points.iter().map(|p| p.y).collect();
    let ax = Axis::new(&xs, LOG_RATIO_X, true);
    let ay = Axis::new(&ys, LOG_RATIO_Y, true);
    let (x0, x1) = (MARGIN_LEFT, WIDTH as i32 - MARGIN_RIGHT);
    let (y0, y1) = (MARGIN_TOP, HEIGHT_PX as i32 - MARGIN_BOTTOM);
    let px = |v: f64| x0 + (ax.unit(v) * f64::from(x1 - x0)).round() as i32;
    let py = |v: f64| y1 - (ay.unit(v) * f64::from(y1 - y0)).round() as i32;
    let s = TEXT_SCALE;
    let th = (HEIGHT * s) as i32;

    // Grid, ticks and their labels.
    for (v, label) in ax.ticks() {
        let x = px(v);
        vline(&mut img, x, y0, y1, GRID);
        vline(&mut img, x, y1, y1 + 5, AXIS);
        let w = text_width(&label, s) as i32;
        let lx = (x - w / 2).clamp(0, WIDTH as i32 - w - 1);
        draw_text(&mut img, lx, y1 + 9, &label, s, BLACK);
    }
    for (v, label) in ay.ticks() {
        let y = py(v);
        hline(&mut img, x0, x1, y, GRID);
        hline(&mut img, x0 - 5, x0, y, AXIS);
        let w = text_width(&label, s) as i32;
        draw_text(&mut img, x0 - 9 - w, y - th / 2 + 1, &label, s, BLACK);
    }
    // Frame.
    hline(&mut img, x0, x1, y0, AXIS);
    hline(&mut img, x0, x1, y1, AXIS);
    vline(&mut img, x0, y0, y1, AXIS);
    vline(&mut img, x1, y0, y1, AXIS);

    // Title and axis labels.
    draw_text(&mut img, x0, 10, &plot.title, s, BLACK);
    let xl = format!("{}{}", plot.x_label, if ax.log { " (log)" } else { "" });
    let w = text_width(&xl, s) as i32;
    draw_text(
        &mut img,
        (x0 + x1) / 2 - w / 2,
        y1 + 12 + th + 6,
        &xl,
        s,
        BLACK,
    );
    let yl = format!("{}{}", plot.y_label, if ay.log { " (log)" } else { "" });
    // Scale 1 when the label is longer than the axis.
    let ys_scale = if text_width(&yl, s) as i32 > y1 - y0 {
        1
    } else {
        s
    };
    let w = text_width(&yl, ys_scale) as i32;
    draw_text_vertical(&mut img, 8, (y0 + y1) / 2 + w / 2, &yl, ys_scale, BLACK);

    // The front, then the points and labels.
    let pts: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
    let front = pareto_front(&pts);
    let mut on: Vec<(i32, i32)> = plot
        .points
        .iter()
        .zip(&front)
        .filter(|(_, &f)| f)
        .map(|(p, _)| (px(p.x), py(p.y)))
        .collect();
    on.sort();
    for w in on.windows(2) {
        line(&mut img, w[0], w[1], FRONT);
    }
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    for (p, &f) in plot.points.iter().zip(&front) {
        let (x, y) = (px(p.x), py(p.y));
        if p.is_default {
            ring(&mut img, x, y, 9, DEFAULT_RING);
            ring(&mut img, x, y, 10, DEFAULT_RING);
        }
        if f {
            disc(&mut img, x, y, 5, FRONT);
        } else {
            ring(&mut img, x, y, 5, DOMINATED);
            ring(&mut img, x, y, 4, DOMINATED);
        }
    }
    for (p, &f) in plot.points.iter().zip(&front) {
        let (x, y) = (px(p.x), py(p.y));
        let w = text_width(&p.label, s) as i32;
        // Right-above, right-below, left-above, left-below, above, below: the first that
        // overlaps no earlier label and stays inside the frame.
        let candidates = [
            (x + 9, y - th - 4),
            (x + 9, y + 5),
            (x - 9 - w, y - th - 4),
            (x - 9 - w, y + 5),
            (x - w / 2, y - th - 12),
            (x - w / 2, y + 12),
        ];
        let fits = |&(lx, ly): &(i32, i32)| {
            lx >= x0 + 2
                && lx + w <= x1 - 2
                && ly >= y0 + 2
                && ly + th <= y1 - 2
                && placed.iter().all(|&(a, b, c, d)| {
                    lx + w + 6 < a || lx > c + 6 || ly + th + 2 < b || ly > d + 2
                })
        };
        let (lx, ly) = candidates
            .iter()
            .copied()
            .find(|c| fits(c))
            .unwrap_or(candidates[0]);
        placed.push((lx, ly, lx + w, ly + th));
        draw_text(
            &mut img,
            lx,
            ly,
            &p.label,
            s,
            if f { FRONT } else { DOMINATED },
        );
    }

    // Legend, one line under the title.
    let entries = [
        ("Pareto front", 0u8),
        ("dominated", 1),
        ("default setting", 2),
    ];
    let (mut lx, ly) = (x0, 10 + th + 8);
    for (text, kind) in entries {
        let (cx, cy) = (lx + 10, ly + th / 2);
        match kind {
            0 => disc(&mut img, cx, cy, 5, FRONT),
            1 => {
                ring(&mut img, cx, cy, 5, DOMINATED);
                ring(&mut img, cx, cy, 4, DOMINATED);
            }
            _ => {
                ring(&mut img, cx, cy, 9, DEFAULT_RING);
                ring(&mut img, cx, cy, 10, DEFAULT_RING);
            }
        }
        draw_text(&mut img, lx + 26, ly, text, s, BLACK);
        lx += 26 + text_width(text, s) as i32 + 28;
    }
    img
}

fn put(img: &mut RgbImage, x: i32, y: i32, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn hline(img: &mut RgbImage, xa: i32, xb: i32, y: i32, c: Rgb<u8>) {
    for x in xa.min(xb)..=xa.max(xb) {
        put(img, x, y, c);
    }
}

fn vline(img: &mut RgbImage, x: i32, ya: i32, yb: i32, c: Rgb<u8>) {
    for y in ya.min(yb)..=ya.max(yb) {
        put(img, x, y, c);
    }
}

/// A line two pixels wide (Bresenham).
fn line(img: &mut RgbImage, (xa, ya): (i32, i32), (xb, yb): (i32, i32), c: Rgb<u8>) {
    let (dx, dy) = ((xb - xa).abs(), -(yb - ya).abs());
    let (sx, sy) = (if xa < xb { 1 } else { -1 }, if ya < yb { 1 } else { -1 });
    let (mut x, mut y, mut err) = (xa, ya, dx + dy);
    loop {
        put(img, x, y, c);
        put(img, x + 1, y, c);
        put(img, x, y + 1, c);
        if x == xb && y == yb {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

fn disc(img: &mut RgbImage, cx: i32, cy: i32, r: i32, c: Rgb<u8>) {
    for y in -r..=r {
        for x in -r..=r {
            if x * x + y * y <= r * r {
                put(img, cx + x, cy + y, c);
            }
        }
    }
}

fn ring(img: &mut RgbImage, cx: i32, cy: i32, r: i32, c: Rgb<u8>) {
    for y in -r..=r {
        for x in -r..=r {
            let d = x * x + y * y;
            if d <= r * r && d > (r - 1) * (r - 1) {
                put(img, cx + x, cy + y, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        assert_eq!(format_number(0.0), "0");
        assert_eq!(format_number(0.25), "0.25");
        assert_eq!(format_number(12.5), "12.5");
        assert_eq!(format_number(3.0), "3");
        assert_eq!(format_number(1e-4), "1e-4");
        assert_eq!(format_number(10f64.powi(-4)), "1e-4");
        assert_eq!(format_number(0.0025), "0.0025");
        assert_eq!(format_number(0.00025), "2.5e-4");
        assert_eq!(format_number(123456.0), "1.23e5");
        assert_eq!(format_number(0.123456), "0.123");
    }

    #[test]
    fn axes_choose_log_for_wide_spans() {
        let a = Axis::new(&[0.01, 0.1, 1.0, 10.0], LOG_RATIO_X, true);
        assert!(a.log && a.lo == -2.0 && a.hi == 1.0);
        let z = Axis::new(&[0.0, 1e-3, 1.0], LOG_RATIO_Y, true);
        assert!(z.log && z.zero_at == Some(1e-4));
        assert!(z.ticks().iter().any(|(_, l)| l == "0"));
        let l = Axis::new(&[1.0, 1.5, 2.0], LOG_RATIO_X, true);
        assert!(!l.log && l.lo == 0.0 && l.hi >= 2.0);
        assert!((l.unit(l.lo)).abs() < 1e-12);
    }

    #[test]
    fn a_plot_draws() {
        let plot = Plot {
            title: "max depth".into(),
            x_label: "render time (s)".into(),
            y_label: "RMSE".into(),
            points: (0..5)
                .map(|i| Point {
                    x: 0.1 * (i + 1) as f64,
                    y: if i == 4 { 0.0 } else { 10f64.powi(-i) },
                    label: i.to_string(),
                    is_default: i == 2,
                })
                .collect(),
        };
        let img = draw(&plot);
        assert_eq!((img.width(), img.height()), (WIDTH, HEIGHT_PX));
        assert!(img.pixels().any(|p| *p == FRONT));
        assert!(img.pixels().any(|p| *p == DEFAULT_RING));
    }
}
