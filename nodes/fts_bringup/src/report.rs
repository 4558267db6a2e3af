//! The report folder of a run: every estimate and truth as CSV and JSON, the Table 1 table, and
//! PNG plots (pose error against time with the 3σ envelope, obstacle clearance against time,
//! range / reflectance / segmentation images of one frame).

use crate::table1::{Quantity, Table1Accumulator};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use serde::Serialize;
use std::io::Write as _;
use std::path::Path;

/// One filter output compared with truth.
#[derive(Clone, Debug, Default, Serialize)]
pub struct EstimateRecord {
    /// Time since the start of the run [s].
    pub t_s: f64,
    /// True range [m].
    pub true_range_m: f64,
    /// Filter status.
    pub status: String,
    /// Errors in [`Quantity::ALL`] order [SI].
    pub errors: [f64; 10],
    /// 1σ of the estimate in [`Quantity::ALL`] order (attitude: the body-axis σ; attitude
    /// rate: the norm of the per-axis σ) [SI].
    pub sigmas: [f64; 10],
    /// Estimated Table 1 values [range, range rate, az, el, az rate, el rate, roll, pitch, yaw].
    pub estimate: [f64; 9],
    /// True Table 1 values, same order.
    pub truth: [f64; 9],
}

impl EstimateRecord {
    /// Whether the filter had converged (status neither `initialising` nor `lost`).
    pub fn converged(&self) -> bool {
        !matches!(self.status.as_str(), "initialising" | "lost" | "unknown")
    }
}

/// One obstacle-clearance sample.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ClearanceRecord {
    /// Time since the start of the run [s].
    pub t_s: f64,
    /// Minimum clearance over all links [m].
    pub min_clearance_m: f64,
    /// The link closest to an obstacle.
    pub closest_link: String,
    /// Whether stop was raised.
    pub stop: bool,
}

/// Images of one frame, row-major.
#[derive(Clone, Debug, Default)]
pub struct FrameImages {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// Range [m], NaN invalid.
    pub range_m: Vec<f32>,
    /// Reflectance 0..1.
    pub reflectance: Vec<f32>,
    /// Segmentation surface ids (0 = none).
    pub labels: Vec<u16>,
}

/// Everything a run produced.
#[derive(Clone, Debug, Default)]
pub struct RunReport {
    /// Scenario name.
    pub scenario: String,
    /// Estimates against truth.
    pub estimates: Vec<EstimateRecord>,
    /// Obstacle clearance.
    pub clearance: Vec<ClearanceRecord>,
    /// Images of one frame.
    pub frame: Option<FrameImages>,
    /// Extra lines for the summary (latency, CPU, counts).
    pub notes: Vec<String>,
}

fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

impl RunReport {
    /// The Table 1 accumulation of the estimates: converged ones only, every row alike.
    pub fn table1(&self) -> Table1Accumulator {
        let mut acc = Table1Accumulator::new();
        for e in self.estimates.iter().filter(|e| e.converged()) {
            acc.add(e.true_range_m, &e.errors);
        }
        acc
    }

    /// Estimates left out of the statistics because the filter had not converged.
    pub fn unconverged(&self) -> usize {
        self.estimates.iter().filter(|e| !e.converged()).count()
    }

    /// Writes the report folder: `estimates.csv`, `report.json`, `table1.txt`, `clearance.csv`
    /// and the PNG plots.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir)?;
        let mut csv = std::io::BufWriter::new(std::fs::File::create(dir.join("estimates.csv"))?);
        write!(csv, "t_s,true_range_m,status")?;
        for q in Quantity::ALL {
            let n = q.label().replace([' ', '(', ')'], "_");
            write!(csv, ",err_{n},sigma_{n}")?;
        }
        for n in [
            "range",
            "range_rate",
            "az",
            "el",
            "az_rate",
            "el_rate",
            "roll",
            "pitch",
            "yaw",
        ] {
            write!(csv, ",est_{n},true_{n}")?;
        }
        writeln!(csv)?;
        for e in &self.estimates {
            write!(csv, "{:.4},{:.6},{}", e.t_s, e.true_range_m, e.status)?;
            for i in 0..10 {
                write!(csv, ",{:.9e},{:.9e}", e.errors[i], e.sigmas[i])?;
            }
            for i in 0..9 {
                write!(csv, ",{:.9e},{:.9e}", e.estimate[i], e.truth[i])?;
            }
            writeln!(csv)?;
        }
        csv.flush()?;
        let mut c = std::io::BufWriter::new(std::fs::File::create(dir.join("clearance.csv"))?);
        writeln!(c, "t_s,min_clearance_m,closest_link,stop")?;
        for r in &self.clearance {
            writeln!(
                c,
                "{:.4},{:.6},{},{}",
                r.t_s, r.min_clearance_m, r.closest_link, r.stop
            )?;
        }
        c.flush()?;
        let table = self.table1();
        let mut text = format!(
            "scenario: {}\n{} estimates, {} before convergence left out\n\n{}",
            self.scenario,
            self.estimates.len(),
            self.unconverged(),
            table.render()
        );
        for n in &self.notes {
            text.push_str(n);
            text.push('\n');
        }
        std::fs::write(dir.join("table1.txt"), &text)?;
        let json = serde_json::json!({
            "scenario": self.scenario,
            "table1": table.stats().iter().map(|(q, s)| serde_json::json!({"quantity": q.label(), "requirement": q.requirement_text(), "stats": s})).collect::<Vec<_>>(),
            "notes": self.notes,
            "estimates": self.estimates,
            "clearance": self.clearance,
        });
        std::fs::write(
            dir.join("report.json"),
            serde_json::to_string_pretty(&json)?,
        )?;
        font();
        self.plot_errors(&dir.join("pose_error.png"))?;
        if !self.clearance.is_empty() {
            self.plot_clearance(&dir.join("obstacle_clearance.png"))?;
        }
        if let Some(f) = &self.frame {
            write_frame_images(f, dir)?;
        }
        Ok(())
    }

    fn plot_errors(&self, path: &Path) -> anyhow::Result<()> {
        let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((3, 2));
        let sel = [
            (Quantity::Range, 0),
            (Quantity::RangeRate, 1),
            (Quantity::Azimuth, 2),
            (Quantity::Elevation, 3),
            (Quantity::Roll, 6),
            (Quantity::Yaw, 8),
        ];
        for (panel, (q, i)) in panels.iter().zip(sel) {
            let (unit, k) = q.display_unit();
            let pts: Vec<(f64, f64, f64)> = self
                .estimates
                .iter()
                .filter(|e| e.errors[i].is_finite())
                .map(|e| (e.t_s, e.errors[i] * k, 3.0 * e.sigmas[i] * k))
                .collect();
            let t_max = pts.last().map(|p| p.0).unwrap_or(1.0).max(1e-3);
            let t_min = pts.first().map(|p| p.0).unwrap_or(0.0);
            let mut y = pts
                .iter()
                .map(|p| p.1.abs().max(p.2))
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            y = if y > 0.0 { y * 1.1 } else { 1.0 };
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{} error [{unit}] with 3-sigma envelope", q.label()),
                    ("sans-serif", 18),
                )
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(t_min..t_max, -y..y)?;
            chart
                .configure_mesh()
                .x_desc("time [s]")
                .label_style(("sans-serif", 12))
                .draw()?;
            chart.draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.2)),
                RGBColor(150, 150, 230),
            ))?;
            chart.draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, -p.2)),
                RGBColor(150, 150, 230),
            ))?;
            chart.draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                RED.stroke_width(2),
            ))?;
        }
        root.present()?;
        Ok(())
    }

    fn plot_clearance(&self, path: &Path) -> anyhow::Result<()> {
        let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
        root.fill(&WHITE)?;
        let pts: Vec<(f64, f64)> = self
            .clearance
            .iter()
            .filter(|c| c.min_clearance_m.is_finite())
            .map(|c| (c.t_s, c.min_clearance_m))
            .collect();
        let t_max = self
            .clearance
            .last()
            .map(|c| c.t_s)
            .unwrap_or(1.0)
            .max(1e-3);
        let y_max = pts.iter().map(|p| p.1).fold(0.5f64, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "minimum arm clearance to occupied space [m]",
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_max, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("clearance [m]")
            .draw()?;
        chart.draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))?;
        let stops: Vec<(f64, f64)> = self
            .clearance
            .iter()
            .filter(|c| c.stop)
            .map(|c| (c.t_s, 0.0))
            .collect();
        chart.draw_series(stops.into_iter().map(|p| Circle::new(p, 3, RED.filled())))?;
        root.present()?;
        Ok(())
    }
}

/// Writes `range.png` (colour by range), `reflectance.png` (grey) and `segmentation.png`
/// (one colour per surface).
pub fn write_frame_images(f: &FrameImages, dir: &Path) -> anyhow::Result<()> {
    let (w, h) = (f.width as u32, f.height as u32);
    let valid: Vec<f32> = f
        .range_m
        .iter()
        .copied()
        .filter(|r| r.is_finite())
        .collect();
    let (lo, hi) = valid
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), r| (a.min(*r), b.max(*r)));
    let draw = |name: &str, color: &dyn Fn(usize) -> RGBColor| -> anyhow::Result<()> {
        let path = dir.join(name);
        let root = BitMapBackend::new(&path, (w, h)).into_drawing_area();
        root.fill(&BLACK)?;
        for i in 0..f.height {
            for j in 0..f.width {
                root.draw_pixel((j as i32, i as i32), &color(i * f.width + j))?;
            }
        }
        root.present()?;
        Ok(())
    };
    draw("range.png", &|k| {
        let r = f.range_m.get(k).copied().unwrap_or(f32::NAN);
        if !r.is_finite() || hi <= lo {
            return RGBColor(0, 0, 0);
        }
        let x = ((r - lo) / (hi - lo)).clamp(0.0, 1.0) as f64;
        // near = yellow, far = blue
        RGBColor(
            (255.0 * (1.0 - x)) as u8,
            (220.0 * (1.0 - 0.6 * x)) as u8,
            (60.0 + 195.0 * x) as u8,
        )
    })?;
    draw("reflectance.png", &|k| {
        let v = (f.reflectance.get(k).copied().unwrap_or(0.0).clamp(0.0, 1.0) * 255.0) as u8;
        RGBColor(v, v, v)
    })?;
    draw("segmentation.png", &|k| {
        let l = f.labels.get(k).copied().unwrap_or(0) as u32;
        if l == 0 {
            return RGBColor(0, 0, 0);
        }
        let hsh = l.wrapping_mul(2654435761);
        RGBColor(
            (hsh >> 24) as u8 | 0x40,
            (hsh >> 16) as u8 | 0x40,
            (hsh >> 8) as u8 | 0x40,
        )
    })?;
    Ok(())
}
