//! The time-series figures built from one or more logs.

use crate::chart2d::{Line, Panel, Stacked};
use crate::error::PlotError;
use crate::log::LogData;
use crate::options::PlotOptions;
use crate::style::{BOUND_GREY, REF_BLUE, run_color};
use crate::{Figure, Run};

/// Legend label of run `i`: "flown" alone, the run's name when several are overlaid.
pub(crate) fn run_label(runs: &[Run<'_>], i: usize) -> String {
    if runs.len() == 1 || runs[i].0.is_empty() {
        if runs.len() == 1 {
            "flown".to_string()
        } else {
            format!("run {}", i + 1)
        }
    } else {
        runs[i].0.to_string()
    }
}

const TIME: &str = "time t (s)";

fn per_axis(
    runs: &[Run<'_>],
    y_desc: [&str; 3],
    min_span: f64,
    flown: impl Fn(&LogData) -> [&[f64]; 3],
    reference: impl Fn(&LogData) -> Option<[&[f64]; 3]>,
) -> Vec<Panel> {
    (0..3)
        .map(|a| {
            let mut lines = Vec::new();
            if let Some(r) = reference(runs[0].1) {
                lines.push(Line::dashed(
                    Some("reference".into()),
                    &runs[0].1.t,
                    r[a],
                    REF_BLUE,
                ));
            }
            for (i, (_, log)) in runs.iter().enumerate() {
                lines.push(Line::solid(
                    Some(run_label(runs, i)),
                    &log.t,
                    flown(log)[a],
                    run_color(i),
                ));
            }
            Panel {
                y_desc: y_desc[a].to_string(),
                lines,
                min_span,
                include: Vec::new(),
            }
        })
        .collect()
}

fn arr3(v: &[Vec<f64>; 3]) -> [&[f64]; 3] {
    [&v[0], &v[1], &v[2]]
}

/// Builds the figure's panels; `Err` when the logs lack what the figure needs.
pub(crate) fn build(
    figure: Figure,
    runs: &[Run<'_>],
    opts: &PlotOptions,
) -> Result<Stacked, PlotError> {
    let title = opts.figure_title(figure.title());
    let panels = match figure {
        Figure::Position => per_axis(
            runs,
            ["x (m)", "y (m)", "z (m)"],
            0.1,
            |l| arr3(&l.pos),
            |l| Some(arr3(&l.pos_ref)),
        ),
        Figure::Velocity => per_axis(
            runs,
            ["vx (m/s)", "vy (m/s)", "vz (m/s)"],
            0.1,
            |l| arr3(&l.vel),
            |l| l.vel_ref.as_ref().map(arr3),
        ),
        Figure::Attitude => {
            let eul: Vec<[Vec<f64>; 3]> = runs.iter().map(|(_, l)| l.euler_deg()).collect();
            let eul_ref = runs[0].1.euler_ref_deg();
            let mut panels = Vec::new();
            for (a, desc) in [
                "roll \u{3c6} (deg)",
                "pitch \u{3b8} (deg)",
                "yaw \u{3c8} (deg)",
            ]
            .iter()
            .enumerate()
            {
                let mut lines = Vec::new();
                if let Some(r) = &eul_ref {
                    lines.push(Line::dashed(
                        Some("reference".into()),
                        &runs[0].1.t,
                        &r[a],
                        REF_BLUE,
                    ));
                }
                for (i, (_, log)) in runs.iter().enumerate() {
                    lines.push(Line::solid(
                        Some(run_label(runs, i)),
                        &log.t,
                        &eul[i][a],
                        run_color(i),
                    ));
                }
                panels.push(Panel {
                    y_desc: desc.to_string(),
                    lines,
                    min_span: 2.0,
                    include: Vec::new(),
                });
            }
            panels
        }
        Figure::Inputs => inputs(runs, opts),
        Figure::SolverTime => solver_time(runs)?,
        Figure::PositionError => {
            let mut lines = Vec::new();
            for (i, (_, log)) in runs.iter().enumerate() {
                let (rms, max) = rms_max(&log.pos_err_m);
                let name = if runs.len() == 1 {
                    "flown".to_string()
                } else {
                    run_label(runs, i)
                };
                let label = format!("{name}: RMS {} m, max {} m", sig3(rms), sig3(max));
                lines.push(Line::solid(
                    Some(label),
                    &log.t,
                    &log.pos_err_m,
                    run_color(i),
                ));
            }
            vec![Panel {
                y_desc: "position error \u{2016}p \u{2212} p_ref\u{2016} (m)".into(),
                lines,
                min_span: 0.01,
                include: vec![0.0],
            }]
        }
        Figure::Trajectory3d | Figure::TopView => {
            return Err(PlotError::InvalidOptions(format!(
                "{} is not a time-series figure",
                figure.title()
            )));
        }
    };
    Ok(Stacked {
        title,
        x_desc: TIME.into(),
        panels,
    })
}

fn inputs(runs: &[Run<'_>], opts: &PlotOptions) -> Vec<Panel> {
    let log0 = runs[0].1;
    let (t0, t1) = (
        log0.t.first().copied().unwrap_or(0.0),
        log0.t.last().copied().unwrap_or(1.0),
    );
    let bound_label = Some("bounds".to_string());
    // Commands are held over each control period: drawn as steps.
    let mut thrust = Vec::new();
    let mut thrust_include = Vec::new();
    if let Some((lo, hi)) = opts.thrust_bounds_n {
        thrust.push(Line::level(bound_label.clone(), t0, t1, lo, BOUND_GREY));
        thrust.push(Line::level(bound_label.clone(), t0, t1, hi, BOUND_GREY));
        thrust_include.extend([lo, hi]);
    } else {
        for col in [&log0.thrust_min_n, &log0.thrust_max_n]
            .into_iter()
            .flatten()
        {
            thrust.push(Line::dashed(bound_label.clone(), &log0.t, col, BOUND_GREY));
        }
    }
    for (i, (_, log)) in runs.iter().enumerate() {
        thrust.push(Line::held(
            Some(run_label(runs, i)),
            &log.t,
            &log.thrust_n,
            run_color(i),
        ));
    }
    let mut panels = vec![Panel {
        y_desc: "thrust T (N)".into(),
        lines: thrust,
        min_span: 0.05,
        include: thrust_include,
    }];
    for (a, desc) in ["\u{3c9}x (rad/s)", "\u{3c9}y (rad/s)", "\u{3c9}z (rad/s)"]
        .iter()
        .enumerate()
    {
        let mut lines = Vec::new();
        let mut include = Vec::new();
        if let Some(w) = opts.rate_bound_rad_s {
            lines.push(Line::level(bound_label.clone(), t0, t1, w, BOUND_GREY));
            lines.push(Line::level(bound_label.clone(), t0, t1, -w, BOUND_GREY));
            include.extend([-w, w]);
        } else if let Some(col) = &log0.rate_max_rad_s {
            let neg: Vec<f64> = col.iter().map(|v| -v).collect();
            lines.push(Line::dashed(bound_label.clone(), &log0.t, col, BOUND_GREY));
            lines.push(Line::dashed(bound_label.clone(), &log0.t, &neg, BOUND_GREY));
        }
        for (i, (_, log)) in runs.iter().enumerate() {
            lines.push(Line::held(
                Some(run_label(runs, i)),
                &log.t,
                &log.rates_rad_s[a],
                run_color(i),
            ));
        }
        panels.push(Panel {
            y_desc: desc.to_string(),
            lines,
            min_span: 0.5,
            include,
        });
    }
    panels
}

fn solver_time(runs: &[Run<'_>]) -> Result<Vec<Panel>, PlotError> {
    let mut lines = Vec::new();
    for (i, (_, log)) in runs.iter().enumerate() {
        let Some(us) = &log.solve_us else { continue };
        let med = median(us);
        let max = us
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max);
        let name = if runs.len() == 1 {
            String::new()
        } else {
            format!("{}: ", run_label(runs, i))
        };
        let mut l = Line::solid(
            Some(format!("{name}per step (max {} \u{b5}s)", sig3(max))),
            &log.t,
            us,
            run_color(i),
        );
        l.width = 1;
        lines.push(l);
        let (t0, t1) = (
            log.t.first().copied().unwrap_or(0.0),
            log.t.last().copied().unwrap_or(1.0),
        );
        let color = if runs.len() == 1 {
            BOUND_GREY
        } else {
            run_color(i)
        };
        lines.push(Line::level(
            Some(format!("{name}median {} \u{b5}s", sig3(med))),
            t0,
            t1,
            med,
            color,
        ));
    }
    if lines.is_empty() {
        return Err(PlotError::InvalidLog {
            name: runs[0].1.name.clone(),
            message: "no solve_us column: the solver-time figure needs it".into(),
        });
    }
    Ok(vec![Panel {
        y_desc: "solve time (\u{b5}s)".into(),
        lines,
        min_span: 10.0,
        include: vec![0.0],
    }])
}

/// Median of the finite values (NaN when there are none).
pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn rms_max(v: &[f64]) -> (f64, f64) {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let rms = (f.iter().map(|x| x * x).sum::<f64>() / f.len() as f64).sqrt();
    (rms, f.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// Three significant digits, without exponent for the usual magnitudes.
pub(crate) fn sig3(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    let dec = (2 - mag).clamp(0, 9) as usize;
    format!("{v:.dec$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_sig3() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0, f64::NAN]), 2.5);
        assert_eq!(sig3(0.031234), "0.0312");
        assert_eq!(sig3(123.4), "123");
        assert_eq!(sig3(1234.0), "1234");
        assert_eq!(sig3(1.5), "1.50");
    }
}
