//! The C side agrees with the Rust side: the header's structs have the Rust structs' layout, every
//! exported name is declared, and the app's parameter and log tables point at fields of the
//! right type (the firmware compiles them; these checks need no firmware).

use core::mem::{offset_of, size_of};
use nanompc_cf::log_vars::LogVars;
use nanompc_cf::obstacles::{ObstacleLog, Obstacles};
use nanompc_cf::params::Params;

const HEADER: &str = include_str!("../include/nanompc_cf.h");
const APP: &str = include_str!("../app/src/nmpc_app.c");
const KEEP: &str = include_str!("../app/keep-symbols.txt");

/// A field of a C struct: name, C type, element count.
#[derive(Debug, PartialEq)]
struct CField {
    name: String,
    ty: String,
    count: usize,
}

/// The fields of `typedef struct { ... } name;` in `src`.
fn c_struct(src: &str, name: &str) -> Vec<CField> {
    let end = src
        .find(&format!("}} {name};"))
        .unwrap_or_else(|| panic!("typedef {name} not found"));
    let start = src[..end]
        .rfind("typedef struct {")
        .expect("typedef struct {");
    src[start + "typedef struct {".len()..end]
        .lines()
        .filter_map(|l| {
            let decl = l.split("/*").next()?.trim().strip_suffix(';')?;
            let (ty, name) = decl.rsplit_once(' ')?;
            let (name, count) = match name.split_once('[') {
                Some((n, c)) => (n, c.trim_end_matches(']').parse().ok()?),
                None => (name, 1),
            };
            Some(CField {
                name: name.into(),
                ty: ty.trim().into(),
                count,
            })
        })
        .collect()
}

/// Offsets and total size of a C struct as arm-none-eabi-gcc lays it out (natural alignment).
fn c_layout(fields: &[CField]) -> (Vec<usize>, usize) {
    let size = |t: &str| match t {
        "float" | "uint32_t" | "int32_t" => 4,
        "uint8_t" => 1,
        t => panic!("type {t} not handled"),
    };
    let (mut off, mut align, mut offsets) = (0usize, 1usize, Vec::new());
    for f in fields {
        let s = size(&f.ty);
        off = off.div_ceil(s) * s;
        offsets.push(off);
        off += s * f.count;
        align = align.max(s);
    }
    (offsets, off.div_ceil(align) * align)
}

macro_rules! rust_fields {
    ($t:ty; $($f:ident),* $(,)?) => {
        vec![$((stringify!($f), offset_of!($t, $f))),*]
    };
}

fn assert_same_layout(c_name: &str, rust: &[(&str, usize)], rust_size: usize) {
    let fields = c_struct(HEADER, c_name);
    let (offsets, size) = c_layout(&fields);
    let c: Vec<(&str, usize)> = fields
        .iter()
        .map(|f| f.name.as_str())
        .zip(offsets)
        .collect();
    assert_eq!(c, rust, "{c_name}: fields and offsets");
    assert_eq!(size, rust_size, "{c_name}: size");
}

#[test]
fn header_structs_have_the_rust_layout() {
    let params = rust_fields!(Params; w_pos_xy, w_pos_z, w_att, w_vel_xy, w_vel_z, w_thrust,
        w_rate_rp, w_rate_yaw, thrust_min_n, thrust_max_n, rate_max_dps, mass_kg, enable);
    assert_same_layout("nmpc_params_t", &params, size_of::<Params>());
    let log = rust_fields!(LogVars; thrust, rate_roll, rate_pitch, rate_yaw, step_us,
        step_us_max, feedback_us, solves, failures, decisions, status, qp_iters, mode, traj);
    assert_same_layout("nmpc_log_t", &log, size_of::<LogVars>());
    let obs = rust_fields!(Obstacles; obs, seq, n);
    assert_same_layout("nmpc_obstacles_t", &obs, size_of::<Obstacles>());
    let obs_log = rust_fields!(ObstacleLog; obs, seq, refused, n);
    assert_same_layout("nmpc_obs_log_t", &obs_log, size_of::<ObstacleLog>());
}

#[test]
fn every_kept_symbol_is_declared_in_the_header() {
    let names: Vec<&str> = KEEP
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    assert_eq!(names.len(), 13);
    for n in names {
        // A function (the three controllerOutOfTree* as the header cites controller.h) or a
        // variable.
        let function = HEADER.contains(&format!(" {n}("));
        let variable = HEADER
            .lines()
            .any(|l| l.starts_with("extern ") && l.ends_with(&format!(" {n};")));
        assert!(function || variable, "{n} not declared in the header");
    }
}

/// The `X(TYPE, name, field, FLAGS)` lines of the app's parameter list (without the flags).
fn app_params() -> Vec<(String, String, String)> {
    app_flags()
        .into_iter()
        .map(|(ty, name, field, _)| (ty, name, field))
        .collect()
}

#[test]
fn the_parameter_table_covers_nmpc_params_t_with_matching_types() {
    let fields = c_struct(HEADER, "nmpc_params_t");
    let params = app_params();
    assert_eq!(params.len(), fields.len());
    for f in &fields {
        let (ty, name, _) = params
            .iter()
            .find(|(_, _, field)| *field == f.name)
            .unwrap_or_else(|| panic!("{} has no parameter", f.name));
        let want = match f.ty.as_str() {
            "float" => "PARAM_FLOAT",
            "uint8_t" => "PARAM_UINT8",
            t => panic!("{t}"),
        };
        assert_eq!(ty, want, "{name}");
        // The header's comment names the parameter.
        assert!(
            HEADER.contains(&format!("/* {name}: ")),
            "{name} not in the header's comments"
        );
    }
    // The weights' names are the ones a refusal reports.
    let weight_names: Vec<&str> = Params::DEFAULT.weights().iter().map(|w| w.0).collect();
    let app_weights: Vec<&str> = params
        .iter()
        .filter(|p| p.2.starts_with("w_"))
        .map(|p| p.1.as_str())
        .collect();
    assert_eq!(app_weights, weight_names);
    // Persistent: the weights, bounds and mass; not `enable`.
    for (_, name, _, flags) in app_flags() {
        let want = if name == "enable" {
            "0"
        } else {
            "PARAM_PERSISTENT"
        };
        assert_eq!(flags, want, "{name}");
    }
}

/// The `X(TYPE, name, field, FLAGS)` lines of the app's parameter list, with their flags.
fn app_flags() -> Vec<(String, String, String, String)> {
    let start = APP.find("#define NMPC_PARAMS(X)").expect("NMPC_PARAMS");
    APP[start..]
        .lines()
        .skip(1)
        .take_while(|l| l.trim_start().starts_with("X("))
        .map(|l| {
            let inner = l.trim().trim_end_matches('\\').trim();
            let p: Vec<String> = inner
                .strip_prefix("X(")
                .and_then(|s| s.strip_suffix(')'))
                .expect("X(...)")
                .split(',')
                .map(|s| s.trim().to_string())
                .collect();
            (p[0].clone(), p[1].clone(), p[2].clone(), p[3].clone())
        })
        .collect()
}

#[test]
fn the_log_table_points_at_nmpc_log_t_fields_of_its_type() {
    let fields = c_struct(HEADER, "nmpc_log_t");
    let start = APP.find("LOG_GROUP_START(nmpc)").expect("log group");
    let entries: Vec<(&str, &str, &str)> = APP[start..]
        .lines()
        .filter_map(|l| l.trim().strip_prefix("LOG_ADD(")?.strip_suffix(')'))
        .map(|s| {
            let p: Vec<&str> = s.split(',').map(str::trim).collect();
            (p[0], p[1], p[2])
        })
        .collect();
    let mut logged = std::collections::BTreeSet::new();
    for (ty, name, addr) in &entries {
        let field = addr
            .strip_prefix("&nmpc_log.")
            .unwrap_or_else(|| panic!("{name}: {addr}"));
        let (field, index) = match field.split_once('[') {
            Some((f, i)) => (f, i.trim_end_matches(']').parse::<usize>().unwrap()),
            None => (field, 0),
        };
        let f = fields
            .iter()
            .find(|f| f.name == field)
            .unwrap_or_else(|| panic!("{name}: no field {field}"));
        assert!(index < f.count, "{name}: index {index}");
        let want = match f.ty.as_str() {
            "float" => "LOG_FLOAT",
            "uint32_t" => "LOG_UINT32",
            "int32_t" => "LOG_INT32",
            "uint8_t" => "LOG_UINT8",
            t => panic!("{t}"),
        };
        assert_eq!(*ty, want, "{name}");
        logged.insert((field.to_string(), index));
    }
    // Every element of nmpc_log_t is logged once.
    let all: usize = fields.iter().map(|f| f.count).sum();
    assert_eq!(entries.len(), all);
    assert_eq!(logged.len(), all);
}
