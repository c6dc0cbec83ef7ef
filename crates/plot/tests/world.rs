//! The world description (`world.json`) and the figures that draw it: the top view is written
//! only with a world and decodes, the 3-D figure and the animation draw obstacles, the file
//! round-trips and its errors name the file; without a world everything works as before.

use nanompc_plot::{
    Figure, LogData, ObstacleData, ObstacleShape, PlotOptions, WORLD_FILE, WorldData, render_gif,
    render_png, render_svg, write_all,
};
use std::fmt::Write as _;
use std::path::PathBuf;

/// A 10 s cruise from (0, 0, 1) to (4, 0, 1) m at 10 Hz that swerves to y = -0.35 m around
/// x = 2 m, in the simulator's CSV format.
fn swerve_log() -> LogData {
    let mut s =
        String::from("t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,T,wx,wy,wz,px_ref,py_ref,pz_ref,solve_us\n");
    for k in 0..=100 {
        let t = 0.1 * k as f64;
        let x = 0.4 * t;
        let y = -0.35 * (-(x - 2.0).powi(2) / 0.18).exp();
        let _ = writeln!(
            s,
            "{t:.2},{x},{y},1,1,0,0,0,0.4,0,0,0.27,0,0,0,{x},0,1,{}",
            100.0 + k as f64
        );
    }
    LogData::from_csv_str(&s, "swerve.csv").expect("synthetic log parses")
}

/// A pillar in the way, a ball crossing the path at x = 3 m at t = 7.5 s, and a corridor.
fn world() -> WorldData {
    WorldData::new(0.05)
        .with_margin_m(0.15)
        .with_obstacle(ObstacleData::cylinder(2.0, 0.05, 0.15))
        .with_obstacle(ObstacleData::sphere([3.0, -1.5, 1.0], 0.2).moving([0.0, 0.2, 0.0]))
        .with_wall([0.0, 0.8, 0.0], [0.0, -1.0, 0.0])
        .with_wall([0.0, -0.8, 0.0], [0.0, 1.0, 0.0])
}

fn opts() -> PlotOptions {
    PlotOptions::default()
        .with_title("synthetic swerve")
        .with_gif_size_px(320, 300)
        .with_gif_max_frames(20)
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nanompc-world-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn decode_png(bytes: &[u8]) -> (u32, u32, usize) {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .expect("PNG header decodes");
    let mut buf = vec![0; dec.output_buffer_size().expect("PNG size")];
    let info = dec.next_frame(&mut buf).expect("PNG data decodes");
    let mut colours = std::collections::HashSet::new();
    for px in buf[..info.buffer_size()].chunks_exact(3).step_by(97) {
        colours.insert([px[0], px[1], px[2]]);
    }
    (info.width, info.height, colours.len())
}

#[test]
fn top_view_is_written_with_a_world_and_decodes() {
    let log = swerve_log();
    let dir = out_dir("top");
    let files = write_all(&dir, &log, &opts().with_world(world())).expect("figures written");
    // 7 figures and the top view x (svg, png) + the animation.
    assert_eq!(files.len(), 17, "{files:?}");
    let png = std::fs::read(dir.join("topview.png")).expect("topview.png");
    assert!(!png.is_empty());
    let (w, h, colours) = decode_png(&png);
    assert_eq!((w, h), Figure::TopView.size_px());
    assert!(colours > 5, "top view looks flat ({colours} colours)");
    let svg = std::fs::read_to_string(dir.join("topview.svg")).expect("topview.svg");
    let doc = roxmltree::Document::parse(&svg).expect("SVG is well-formed XML");
    let circles = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .count();
    // The pillar (fill and outline), the ball's snapshots and the closest-approach rings.
    assert!(circles >= 8, "{circles} circles");
    for text in [
        "x (m)",
        "y (m)",
        "cylinder",
        "moving obstacle",
        "wall",
        "keep-out",
    ] {
        assert!(svg.contains(text), "top view lacks '{text}'");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn top_view_circle_has_the_obstacle_radius_at_equal_scale() {
    // One resting cylinder: its SVG circle's radius in pixels over the grid spacing in pixels,
    // in x and in y, gives the radius in metres both ways.
    let log = swerve_log();
    let w = WorldData::new(0.05).with_obstacle(ObstacleData::cylinder(2.0, 0.05, 0.15));
    let svg = render_svg(Figure::TopView, &[("", &log)], &opts().with_world(w)).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let num = |n: &roxmltree::Node<'_, '_>, a: &str| -> f64 {
        n.attribute(a)
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN)
    };
    let r_px = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .map(|n| num(&n, "r"))
        .fold(0.0, f64::max);
    // Tick labels: "1.0", "1.5", ... along x (same y), "-0.5", "0.0", ... along y (same x).
    let labels: Vec<(String, f64, f64)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| {
            let t = n.text()?.trim().to_string();
            t.parse::<f64>().ok()?;
            Some((t, num(&n, "x"), num(&n, "y")))
        })
        .collect();
    let by_row = |same_y: bool| -> Option<f64> {
        for (a, ax, ay) in &labels {
            for (b, bx, by) in &labels {
                let (va, vb): (f64, f64) = (a.parse().ok()?, b.parse().ok()?);
                let aligned = if same_y {
                    (ay - by).abs() < 0.5 && (ax - bx).abs() > 1.0
                } else {
                    (ax - bx).abs() < 0.5 && (ay - by).abs() > 1.0
                };
                if aligned && vb > va {
                    let d_px = if same_y { bx - ax } else { ay - by };
                    return Some(d_px / (vb - va));
                }
            }
        }
        None
    };
    let px_per_m_x = by_row(true).expect("x tick labels");
    let px_per_m_y = by_row(false).expect("y tick labels");
    assert!(
        (px_per_m_x - px_per_m_y).abs() < 0.02 * px_per_m_x,
        "unequal scales: {px_per_m_x} vs {px_per_m_y} px/m"
    );
    assert!(
        (r_px / px_per_m_x - 0.15).abs() < 0.01,
        "circle radius {} m",
        r_px / px_per_m_x
    );
}

#[test]
fn world_json_round_trips_and_errors_name_the_file() {
    let w = world();
    let text = w.to_json_string();
    for key in [
        "body_radius_m",
        "margin_m",
        "\"shape\": \"cylinder\"",
        "\"shape\": \"sphere\"",
        "center_m",
        "velocity_m_s",
        "radius_m",
        "point_m",
        "normal",
    ] {
        assert!(text.contains(key), "world.json lacks {key}: {text}");
    }
    assert_eq!(WorldData::from_json_str(&text, "w.json").unwrap(), w);

    let dir = out_dir("json");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(WORLD_FILE);
    w.write_json_file(&path).unwrap();
    assert_eq!(WorldData::from_json_file(&path).unwrap(), w);
    let _ = std::fs::remove_dir_all(&dir);

    // Optional fields: no margin, resting obstacles without velocity, no walls.
    let min = r#"{"body_radius_m": 0.05,
                 "obstacles": [{"shape": "sphere", "center_m": [1, 2, 1], "radius_m": 0.3}]}"#;
    let m = WorldData::from_json_str(min, "min.json").unwrap();
    assert_eq!(m.margin_m, None);
    assert!(m.walls.is_empty());
    assert_eq!(m.obstacles[0].shape, ObstacleShape::Sphere);
    assert!(!m.obstacles[0].is_moving());

    let e = WorldData::from_json_str("{\n  \"body_radius_m\": ,\n}", "bad.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.json:2"), "{e}");
    let e = WorldData::from_json_str(
        r#"{"body_radius_m": 0.05, "obstacles": [{"shape": "cube", "center_m": [0,0,0], "radius_m": 1}]}"#,
        "shape.json",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("shape.json") && e.contains("cube"), "{e}");
    let e = WorldData::from_json_str(
        r#"{"body_radius_m": 0.05, "obstacles": [{"shape": "sphere", "center_m": [0,0,0], "radius_m": 0}]}"#,
        "r.json",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("r.json") && e.contains("obstacles[0]"), "{e}");
    let e = WorldData::from_json_file(dir.join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.json"), "{e}");
}

#[test]
fn without_a_world_no_top_view_and_the_rest_as_before() {
    let log = swerve_log();
    let runs = [("", &log)];
    assert!(!Figure::TopView.is_available_with(&runs, &opts()));
    assert!(Figure::TopView.is_available_with(&runs, &opts().with_world(world())));
    let dir = out_dir("none");
    let files = write_all(&dir, &log, &opts()).expect("figures written");
    assert_eq!(files.len(), 15, "{files:?}");
    assert!(!dir.join("topview.png").exists());
    // The top view renders on request without a world: the paths alone.
    let png = render_png(Figure::TopView, &runs, &opts()).unwrap();
    assert!(decode_png(&png).2 > 3);
    let svg = render_svg(Figure::TopView, &runs, &opts()).unwrap();
    assert!(!svg.contains("cylinder"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn obstacles_show_in_the_3d_figure_and_the_animation() {
    let log = swerve_log();
    let runs = [("", &log)];
    let with = opts().with_world(world());
    let svg = render_svg(Figure::Trajectory3d, &runs, &with).unwrap();
    let plain = render_svg(Figure::Trajectory3d, &runs, &opts()).unwrap();
    assert!(svg.contains("obstacle") && svg.contains("wall"));
    assert!(svg.matches("<polygon").count() > plain.matches("<polygon").count());
    let a = render_gif(&log, &with).unwrap();
    let b = render_gif(&log, &opts()).unwrap();
    assert_ne!(a, b, "the animation draws the world");
    let mut opt = gif::DecodeOptions::new();
    opt.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opt.read_info(std::io::Cursor::new(a)).unwrap();
    let mut n = 0;
    while dec.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, 20);
    // A world that is out of range is refused by the options' check.
    let bad = WorldData::new(-1.0);
    let e = render_svg(Figure::TopView, &runs, &opts().with_world(bad)).unwrap_err();
    assert!(e.to_string().contains("body_radius_m"), "{e}");
}
