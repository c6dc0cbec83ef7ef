//! Every output file is produced, non-empty and decodable; the CSV parser's errors name the file,
//! line and column. Input is a synthetic helix log made here, not the simulator.

use nanompc_plot::{
    Figure, LogData, PlotError, PlotOptions, render_gif, render_png, render_svg, write_all,
    write_all_runs, write_report,
};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::PathBuf;

const HEADER: &str = "t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,T,wx,wy,wz,px_ref,py_ref,pz_ref,vx_ref,vy_ref,\
vz_ref,pos_err_m,solve_us,prepare_us,feedback_us,qp_iters,status";

/// A helix (radius 1 m, period 8 s, climbing 0.1 m/s from z = 0.5 m) flown with a small lag,
/// `rows` steps at 10 Hz, in the simulator's CSV format.
fn helix_csv(rows: usize, lag: f64) -> String {
    let mut s = String::from(HEADER);
    s.push('\n');
    let om = 2.0 * PI / 8.0;
    for k in 0..rows {
        let t = 0.1 * k as f64;
        let r = |t: f64| [(om * t).cos(), (om * t).sin(), 0.5 + 0.1 * t];
        let v = |t: f64| [-om * (om * t).sin(), om * (om * t).cos(), 0.1];
        let (p, pr) = (r(t - lag), r(t));
        let (vv, vr) = (v(t - lag), v(t));
        let yaw = 0.5 * om * t;
        let tilt = 0.08 * (om * t).sin();
        let (cy, sy, ct, st) = (
            (yaw / 2.0).cos(),
            (yaw / 2.0).sin(),
            (tilt / 2.0).cos(),
            (tilt / 2.0).sin(),
        );
        let q = [cy * ct, cy * st, sy * st, sy * ct];
        let err: f64 = (0..3).map(|a| (p[a] - pr[a]).powi(2)).sum::<f64>().sqrt();
        let solve = 120.0 + 30.0 * (1.7 * t).sin().abs() + if k == 0 { 400.0 } else { 0.0 };
        let _ = writeln!(
            s,
            "{t:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{err},{solve:.3},{:.3},{:.3},3,ok",
            p[0],
            p[1],
            p[2],
            q[0],
            q[1],
            q[2],
            q[3],
            vv[0],
            vv[1],
            vv[2],
            0.265 + 0.01 * (om * t).cos(),
            0.3 * (om * t).cos(),
            -0.2 * (om * t).sin(),
            0.5 * om,
            pr[0],
            pr[1],
            pr[2],
            vr[0],
            vr[1],
            vr[2],
            0.7 * solve,
            0.3 * solve,
        );
    }
    s
}

fn helix(rows: usize) -> LogData {
    LogData::from_csv_str(&helix_csv(rows, 0.15), "helix.csv").expect("synthetic log parses")
}

fn opts() -> PlotOptions {
    PlotOptions::default()
        .with_title("synthetic helix")
        .with_thrust_bounds_n(0.0, 0.6)
        .with_rate_bound_rad_s(4.0 * PI)
        .with_gif_size_px(320, 300)
        .with_gif_max_frames(40)
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nanompc-plot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Decodes a PNG; returns (width, height, number of distinct colours seen on a sample grid).
fn decode_png(bytes: &[u8]) -> (u32, u32, usize) {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .expect("PNG header decodes");
    let mut buf = vec![0; dec.output_buffer_size().expect("PNG size")];
    let info = dec.next_frame(&mut buf).expect("PNG data decodes");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let mut colours = std::collections::HashSet::new();
    for px in buf[..info.buffer_size()].chunks_exact(3).step_by(97) {
        colours.insert([px[0], px[1], px[2]]);
    }
    (info.width, info.height, colours.len())
}

fn gif_frames(bytes: &[u8]) -> (u16, u16, usize) {
    let mut opt = gif::DecodeOptions::new();
    opt.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opt
        .read_info(std::io::Cursor::new(bytes))
        .expect("GIF header decodes");
    let (w, h) = (dec.width(), dec.height());
    let mut n = 0;
    while dec.read_next_frame().expect("GIF frame decodes").is_some() {
        n += 1;
    }
    (w, h, n)
}

#[test]
fn write_all_produces_every_file_decodable() {
    let log = helix(200);
    let dir = out_dir("all");
    let files = write_all(&dir, &log, &opts()).expect("figures written");
    // 7 figures x (svg, png) + the animation.
    assert_eq!(files.len(), 15, "{files:?}");
    for f in &files {
        let bytes = std::fs::read(f).expect("file readable");
        assert!(!bytes.is_empty(), "{} is empty", f.display());
        match f.extension().and_then(|e| e.to_str()) {
            Some("png") => {
                let stem = f.file_stem().unwrap().to_str().unwrap();
                let fig = Figure::ALL
                    .into_iter()
                    .find(|g| g.file_stem() == stem)
                    .expect("known figure");
                let (w, h, colours) = decode_png(&bytes);
                assert_eq!((w, h), fig.size_px(), "{}", f.display());
                assert!(
                    colours > 3,
                    "{} looks flat ({colours} colours)",
                    f.display()
                );
            }
            Some("svg") => {
                let text = String::from_utf8(bytes).expect("SVG is UTF-8");
                assert!(text.contains("<svg"), "{}", f.display());
                assert!(text.trim_end().ends_with("</svg>"), "{}", f.display());
                assert!(text.contains("<text"), "{}", f.display());
                assert!(
                    text.contains("(m)") || text.contains("(s)"),
                    "{}",
                    f.display()
                );
            }
            Some("gif") => {
                let (w, h, n) = gif_frames(&bytes);
                assert_eq!((w, h), (320, 300));
                assert_eq!(n, 40);
            }
            other => panic!("unexpected file type {other:?}"),
        }
    }
    let summary = vec![
        ("scenario".to_string(), "helix".to_string()),
        ("RMS position error (m)".to_string(), "0.0123".to_string()),
    ];
    let report = write_report(&dir, "Synthetic helix", &summary, &files).expect("report");
    let md = std::fs::read_to_string(&report).expect("report readable");
    assert!(md.contains("| RMS position error (m) | 0.0123 |"));
    assert!(md.contains("](trajectory_3d.png)"));
    assert!(md.contains("](flight.gif)"));
    for f in &files {
        let name = f.file_name().unwrap().to_str().unwrap();
        assert!(md.contains(&format!("]({name})")), "report lacks {name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn svg_axis_labels_and_units() {
    let log = helix(60);
    let runs = [("", &log)];
    let cases = [
        (Figure::Position, "z (m)"),
        (Figure::Velocity, "vz (m/s)"),
        (Figure::Attitude, "(deg)"),
        (Figure::Inputs, "thrust T (N)"),
        (Figure::Inputs, "(rad/s)"),
        (Figure::SolverTime, "solve time"),
        (Figure::PositionError, "position error"),
        (Figure::Trajectory3d, "x (m)"),
        (Figure::Trajectory3d, "reference"),
    ];
    for (fig, label) in cases {
        let svg = render_svg(fig, &runs, &opts()).expect("svg");
        assert!(svg.contains(label), "{fig:?} lacks '{label}'");
        assert!(svg.contains("time t (s)") || fig == Figure::Trajectory3d);
    }
}

#[test]
fn overlaid_runs_and_single_row_logs_render() {
    let a = helix(80);
    let b = LogData::from_csv_str(&helix_csv(80, 0.4), "baseline.csv").unwrap();
    let runs = [("NMPC", &a), ("baseline", &b)];
    for fig in Figure::ALL {
        let svg = render_svg(fig, &runs, &opts()).expect("svg");
        assert!(
            svg.contains("baseline"),
            "{fig:?} legend lacks the second run"
        );
    }
    let dir = out_dir("runs");
    let files = write_all_runs(&dir, &runs, &opts()).expect("overlay written");
    assert_eq!(files.len(), 15);
    let _ = std::fs::remove_dir_all(&dir);

    let one = helix(1);
    for fig in Figure::ALL {
        let png = render_png(fig, &[("", &one)], &opts()).expect("one-row png");
        assert!(!png.is_empty());
    }
    let (_, _, n) = gif_frames(&render_gif(&one, &opts()).unwrap());
    assert_eq!(n, 1);
}

#[test]
fn non_finite_cells_leave_gaps() {
    let mut csv = helix_csv(50, 0.1);
    // Row 20 (line 22): NaN position and attitude, infinite solver time.
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[21].split(',').map(String::from).collect();
    for c in 1..8 {
        cells[c] = "NaN".into();
    }
    cells[22] = "inf".into();
    lines[21] = cells.join(",");
    csv = lines.join("\n");
    let log = LogData::from_csv_str(&csv, "nan.csv").unwrap();
    assert!(log.pos[0][20].is_nan());
    for fig in Figure::ALL {
        let png = render_png(fig, &[("", &log)], &opts()).expect("renders with gaps");
        assert!(decode_png(&png).2 > 3);
    }
    let (_, _, n) = gif_frames(&render_gif(&log, &opts()).unwrap());
    assert!(n > 1);
}

#[test]
fn minimal_log_without_optional_columns() {
    let csv = "t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,T,wx,wy,wz,px_ref,py_ref,pz_ref,T_min,T_max,w_max\n\
               0,0,0,0,1,0,0,0,0,0,0,0.26,0,0,0,0,0,1,0,0.6,12.5\n\
               0.1,0,0,0.1,1,0,0,0,0,0,1,0.3,0,0,0,0,0,1,0,0.6,12.5\n\
               0.2,0,0,0.2,1,0,0,0,0,0,1,0.3,0.1,0,0,0,0,1,0,0.6,12.5\n";
    let log = LogData::from_csv_str(csv, "min.csv").unwrap();
    assert!(log.solve_us.is_none() && log.vel_ref.is_none());
    assert_eq!(log.thrust_max_n.as_deref(), Some(&[0.6, 0.6, 0.6][..]));
    assert!((log.pos_err_m[0] - 1.0).abs() < 1e-12);
    assert!(!Figure::SolverTime.is_available(&[("", &log)]));
    let err = render_svg(Figure::SolverTime, &[("", &log)], &PlotOptions::default()).unwrap_err();
    assert!(err.to_string().contains("solve_us"), "{err}");
    let svg = render_svg(Figure::Inputs, &[("", &log)], &PlotOptions::default()).unwrap();
    assert!(svg.contains("bounds"));
    let dir = out_dir("min");
    let files = write_all(&dir, &log, &opts()).unwrap();
    assert_eq!(files.len(), 13, "solver-time figure skipped");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn parser_accepts_reordered_and_extra_columns() {
    let csv = helix_csv(5, 0.1);
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Reverse the column order and add a column.
    let mut text = String::new();
    let rev: Vec<&str> = header.iter().rev().copied().collect();
    let _ = writeln!(text, "extra,{}", rev.join(","));
    for r in &rows {
        let rr: Vec<&str> = r.iter().rev().copied().collect();
        let _ = writeln!(text, "x,{}", rr.join(","));
    }
    let a = LogData::from_csv_str(&csv, "a").unwrap();
    let b = LogData::from_csv_str(&text, "a").unwrap();
    assert_eq!(a, b);
    assert_eq!(a.status.as_ref().unwrap()[0], "ok");
}

fn parse_err(text: &str) -> String {
    match LogData::from_csv_str(text, "bad.csv") {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted a bad log"),
    }
}

#[test]
fn parser_errors_name_file_line_and_column() {
    let good = helix_csv(4, 0.1);
    // Missing required column: drop pz_ref.
    let no_pz: String = good
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let mut c2 = c.clone();
            c2.remove(17);
            c2.join(",") + "\n"
        })
        .collect();
    let e = parse_err(&no_pz);
    assert!(e.contains("bad.csv:1") && e.contains("pz_ref"), "{e}");
    let e = parse_err(&format!("# comment\n{no_pz}"));
    assert!(e.contains("bad.csv:2") && e.contains("pz_ref"), "{e}");

    // Non-numeric cell on line 3 in column 4 (pz).
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[2].split(',').map(String::from).collect();
    cells[3] = "abc".into();
    lines[2] = cells.join(",");
    let e = parse_err(&(lines.join("\n") + "\n"));
    assert!(e.contains("bad.csv:3"), "{e}");
    assert!(e.contains("column 4 (pz)") && e.contains("'abc'"), "{e}");

    // Short row on line 2.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[1] = lines[1].rsplit_once(',').unwrap().0.to_string();
    let e = parse_err(&lines.join("\n"));
    assert!(
        e.contains("bad.csv:2") && e.contains("expected 27 cells"),
        "{e}"
    );

    // Header only; empty file; duplicate column.
    assert!(parse_err(&format!("{HEADER}\n")).contains("no data rows"));
    assert!(parse_err("").contains("bad.csv"));
    let dup = format!("t,{HEADER}\n");
    let e = parse_err(&dup);
    assert!(
        e.contains("bad.csv:1") && e.contains("duplicate") && e.contains("(t)"),
        "{e}"
    );

    // From a file: the message names the path.
    let dir = out_dir("parse");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("log.csv");
    std::fs::write(&p, &no_pz).unwrap();
    let e = LogData::from_csv(&p).unwrap_err().to_string();
    assert!(
        e.contains(&p.display().to_string()) && e.contains("pz_ref"),
        "{e}"
    );
    let missing = LogData::from_csv(dir.join("nope.csv")).unwrap_err();
    assert!(matches!(missing, PlotError::Io { .. }));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn options_are_validated() {
    let log = helix(10);
    let bad = [
        PlotOptions::default().with_thrust_bounds_n(0.6, 0.0),
        PlotOptions::default().with_rate_bound_rad_s(-1.0),
        PlotOptions::default().with_gif_size_px(10, 10),
        PlotOptions::default().with_gif_max_frames(1),
        PlotOptions::default().with_view_deg(0.0, 120.0),
    ];
    for o in bad {
        let e = render_png(Figure::Position, &[("", &log)], &o).unwrap_err();
        assert!(matches!(e, PlotError::InvalidOptions(_)), "{e}");
    }
    let mut broken = log.clone();
    broken.pos[2].pop();
    let e = render_png(Figure::Position, &[("", &broken)], &PlotOptions::default()).unwrap_err();
    assert!(e.to_string().contains("pos"), "{e}");
}
