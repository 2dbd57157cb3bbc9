//! PNG plots of the paper's figures with plotters: sum |tau| over time (Figs. 3, 7), each joint's
//! torque against its limit (Figs. 4a, 8a), each joint's angle against its limits (Figs. 4b, 8b).

use crate::output;
use brace_control::scenario::Scenario;
use brace_control::simulation::SimulationResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const COLOURS: [RGBColor; 4] = [RGBColor(31, 119, 180), RGBColor(255, 127, 14), RGBColor(44, 160, 44), RGBColor(214, 39, 40)];

/// Joints drawn in the per-joint figures (a model with more gets the first ones, and says so).
const MAX_PLOTTED_JOINTS: usize = 24;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("cannot draw: {e}")
}

/// Draws into an RGB buffer in memory, encodes it as PNG and writes it atomically: a failure
/// leaves no file, and every error names `path`.
fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), String> {
    let named = |e: String| format!("{}: {e}", path.display());
    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw(&root).map_err(named)?;
        root.present().map_err(err).map_err(named)?;
    }
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, size.0, size.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let encoded = encoder.write_header().and_then(|mut w| {
        w.write_image_data(&pixels)?;
        w.finish()
    });
    encoded.map_err(|e| named(format!("cannot encode PNG: {e}")))?;
    output::write_file(path, &bytes)
}

/// Writes `sum_abs_tau.png`, `joint_torques.png` and `joint_angles.png` into `dir`.
pub fn all(dir: &Path, scenario: &Scenario, results: &[SimulationResult]) -> Result<(), String> {
    sum_abs_tau(&dir.join("sum_abs_tau.png"), scenario, results)?;
    per_joint(&dir.join("joint_torques.png"), scenario, results, Quantity::Torque)?;
    per_joint(&dir.join("joint_angles.png"), scenario, results, Quantity::Angle)?;
    Ok(())
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

fn sum_abs_tau(path: &Path, scenario: &Scenario, results: &[SimulationResult]) -> Result<(), String> {
    render(path, (1000, 600), |root| {
        root.fill(&WHITE).map_err(err)?;
        let (lo, hi) = range(results.iter().flat_map(|r| r.records.iter().map(|x| x.outputs.sum_abs_tau)));
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: sum of absolute joint torques", scenario.name), ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..scenario.duration, lo.min(0.0)..hi)
            .map_err(err)?;
        chart.configure_mesh().x_desc("time (s)").y_desc("sum |tau| (N m)").draw().map_err(err)?;
        for (k, r) in results.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(r.records.iter().map(|x| (x.time, x.outputs.sum_abs_tau)), colour.stroke_width(2)))
                .map_err(err)?
                .label(r.summary.method.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
        Ok(())
    })
}

#[derive(Clone, Copy, PartialEq)]
enum Quantity {
    Torque,
    Angle,
}

fn per_joint(path: &Path, scenario: &Scenario, results: &[SimulationResult], quantity: Quantity) -> Result<(), String> {
    let model = &scenario.model;
    let n = model.nv().min(MAX_PLOTTED_JOINTS);
    let cols = 3;
    let rows = n.div_ceil(cols).max(1);
    render(path, (1200, 300 * rows as u32), |root| per_joint_draw(root, scenario, results, quantity, n, rows, cols))
}

#[allow(clippy::too_many_arguments)]
fn per_joint_draw(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    scenario: &Scenario,
    results: &[SimulationResult],
    quantity: Quantity,
    n: usize,
    rows: usize,
    cols: usize,
) -> Result<(), String> {
    let model = &scenario.model;
    root.fill(&WHITE).map_err(err)?;
    let title = match quantity {
        Quantity::Torque => "joint torques and torque limits",
        Quantity::Angle => "joint angles and joint limits",
    };
    let (top, body) = root.split_vertically(40);
    let shown = if n < model.nv() { format!(" (first {n} of {} joints)", model.nv()) } else { String::new() };
    top.titled(&format!("{}: {title}{shown}", scenario.name), ("sans-serif", 24)).map_err(err)?;
    let areas = body.split_evenly((rows, cols));
    for (i, area) in areas.iter().enumerate().take(n) {
        let joint = &model.joints[i];
        // Torques are the physical joints' (virtual joints carry none): their position among them.
        let physical = (!joint.is_virtual).then(|| model.joints[..i].iter().filter(|j| !j.is_virtual).count());
        let value = |r: &brace_control::simulation::Record| match quantity {
            Quantity::Torque => physical.and_then(|k| r.outputs.tau.get(k).copied()).unwrap_or(0.0),
            Quantity::Angle => r.q[i],
        };
        let limits: Vec<f64> = match quantity {
            Quantity::Torque if joint.limits.effort > 0.0 && !joint.is_virtual => vec![-joint.limits.effort, joint.limits.effort],
            Quantity::Angle if joint.limits.lower.is_finite() => vec![joint.limits.lower, joint.limits.upper],
            _ => vec![],
        };
        let (lo, hi) = range(results.iter().flat_map(|r| r.records.iter().map(value)).chain(limits.iter().copied()));
        let unit = match quantity {
            Quantity::Torque => "tau (N m)",
            Quantity::Angle => "q (rad)",
        };
        let label = if joint.is_virtual { format!("{} (virtual)", joint.name) } else { joint.name.clone() };
        let mut chart = ChartBuilder::on(area)
            .caption(label, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..scenario.duration, lo..hi)
            .map_err(err)?;
        chart.configure_mesh().x_desc("time (s)").y_desc(unit).label_style(("sans-serif", 12)).draw().map_err(err)?;
        for limit in &limits {
            chart.draw_series(LineSeries::new(vec![(0.0, *limit), (scenario.duration, *limit)], BLACK.stroke_width(1))).map_err(err)?;
        }
        for (k, r) in results.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let series =
                chart.draw_series(LineSeries::new(r.records.iter().map(|x| (x.time, value(x))), colour.stroke_width(2))).map_err(err)?;
            if i == 0 {
                series
                    .label(r.summary.method.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            }
        }
        if i == 0 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(err)?;
        }
    }
    Ok(())
}
