//! Compiling the firmware's sources and nanompc's entry points into one host library.
//!
//! The source list, include directories and flags follow the firmware's own host build
//! (`bindings/setup.py`, `make bindings_python`), which is known to compile on a host, with two
//! changes: `-fshort-enums`, so that the firmware's structs have the Crazyflie's layout (see
//! `c/nanompc_sil.c`), and the Kalman core's position measurement model and supervisor bounds
//! (`mm_position.c`, `kalman_supervisor.c`), which the bindings leave out. The system C compiler (`cc`, or `$CC`) builds it once per checkout
//! state into a cache folder; a later run with the same checkout, sources and entry points reuses
//! it.
//!
//! For the out-of-tree app the library also has the firmware's controller dispatcher
//! (`controller.c`, with `CONFIG_CONTROLLER_OOT` as an OOT build's configuration sets it, so
//! every controller of its table is compiled, INDI included), its parameter and log code
//! (`param_logic.c`, `log.c`, `crc32.c`), and the app's own C file with the real parameter and
//! log macros (`c/nanompc_sil_app.c`, which includes `firmware/cf-oot/app/src/nmpc_app.c`).

use crate::Error;
use crate::tree::FirmwareTree;
use std::path::{Path, PathBuf};

/// nanompc's entry points, compiled with the firmware's sources.
pub const SHIM_C: &str = include_str!("../c/nanompc_sil.c");

/// The app's part of the library (tables, selection, the system functions it needs), compiled
/// without `UNIT_TEST_MODE`.
pub const APP_SHIM_C: &str = include_str!("../c/nanompc_sil_app.c");

/// The app's C file and header as flashed, written next to the entry points for
/// [`APP_SHIM_C`] to include.
pub const APP_FILES: &[(&str, &str)] = &[
    (
        "nmpc_app.c",
        include_str!("../../../firmware/cf-oot/app/src/nmpc_app.c"),
    ),
    (
        "nanompc_cf.h",
        include_str!("../../../firmware/cf-oot/include/nanompc_cf.h"),
    ),
];

/// The firmware's sources nanompc compiles, relative to the checkout.
pub const SOURCES: &[&str] = &[
    "src/modules/src/pptraj.c",
    "src/modules/src/pptraj_compressed.c",
    "src/modules/src/planner.c",
    "src/modules/src/crtp_commander_high_level.c",
    "src/modules/src/power_distribution_quadrotor.c",
    "src/modules/src/axis3fSubSampler.c",
    "src/modules/src/kalman_supervisor.c",
    "src/modules/src/controller/controller_pid.c",
    "src/modules/src/controller/position_controller_pid.c",
    "src/modules/src/controller/attitude_pid_controller.c",
    "src/modules/src/controller/controller_mellinger.c",
    "src/modules/src/controller/controller_brescianini.c",
    "src/modules/src/controller/controller_lee.c",
    "src/modules/src/controller/controller_indi.c",
    "src/modules/src/controller/position_controller_indi.c",
    "src/modules/src/controller/controller.c",
    "src/modules/src/param_logic.c",
    "src/modules/src/log.c",
    "src/utils/src/crc32.c",
    "src/utils/src/pid.c",
    "src/utils/src/filter.c",
    "src/utils/src/num.c",
    "src/modules/src/kalman_core/kalman_core.c",
    "src/modules/src/kalman_core/mm_position.c",
    "src/modules/src/kalman_core/mm_pose.c",
    "src/modules/src/kalman_core/mm_tof.c",
    "src/modules/src/kalman_core/mm_flow.c",
    "src/modules/src/kalman_core/mm_distance.c",
    "src/modules/src/kalman_core/mm_tdoa.c",
    "src/modules/src/outlierfilter/outlierFilterTdoa.c",
    "vendor/CMSIS/CMSIS/DSP/Source/BasicMathFunctions/arm_add_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/BasicMathFunctions/arm_dot_prod_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/BasicMathFunctions/arm_scale_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/BasicMathFunctions/arm_sub_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/CommonTables/arm_common_tables.c",
    "vendor/CMSIS/CMSIS/DSP/Source/FastMathFunctions/arm_cos_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/FastMathFunctions/arm_sin_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/StatisticsFunctions/arm_power_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/MatrixFunctions/arm_mat_mult_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/MatrixFunctions/arm_mat_scale_f32.c",
    "vendor/CMSIS/CMSIS/DSP/Source/MatrixFunctions/arm_mat_trans_f32.c",
];

/// Include directories, relative to the checkout, in the bindings' order.
pub const INCLUDES: &[&str] = &[
    "src/modules/interface",
    "src/modules/interface/controller",
    "src/modules/interface/kalman_core",
    "src/modules/interface/outlierfilter",
    "src/modules/interface/estimator",
    "src/hal/interface",
    "src/utils/interface/lighthouse",
    "src/utils/interface",
    "build/include/generated",
    "src/config",
    "src/drivers/interface",
    "src/platform/interface",
    "vendor/CMSIS/CMSIS/DSP/Include",
    "vendor/CMSIS/CMSIS/Core/Include",
    "vendor/FreeRTOS/include",
    "vendor/FreeRTOS/portable/GCC/ARM_CM4F",
];

/// Compiler flags: the bindings' (`UNIT_TEST_MODE` stubs out parameters, logs and event
/// triggers; `c/nanompc_sil_app.c` undefines it), position-independent code for a shared
/// library, and short enums. `CRAZYFLIE_FW` and `CONFIG_CONTROLLER_OOT` as an out-of-tree
/// controller build has them (the controllers' firmware entry points of `controller.c`'s table,
/// and its OutOfTree entry). The library's own references bind inside it (`-Bsymbolic`: the host
/// program has functions of the same names, the out-of-tree controller's). log.c's table is the
/// section `nsil_log_table` (`_log_start`, `_log_stop`).
pub const FLAGS: &[&str] = &[
    "-O2",
    "-fPIC",
    "-shared",
    "-fshort-enums",
    "-fno-strict-aliasing",
    "-Wno-address-of-packed-member",
    "-DUNIT_TEST_MODE",
    "-DCRAZYFLIE_FW",
    "-DCONFIG_CONTROLLER_OOT=1",
    "-Wl,-Bsymbolic",
    "-Wl,--defsym=_log_start=__start_nsil_log_table",
    "-Wl,--defsym=_log_stop=__stop_nsil_log_table",
];

/// The folder that holds built libraries: `$NANOMPC_CACHE_DIR`, else `$XDG_CACHE_HOME/nanompc`,
/// else `~/.cache/nanompc`, else the system's temporary folder.
pub fn cache_root() -> PathBuf {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("NANOMPC_CACHE_DIR")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("nanompc")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("nanompc")))
        .unwrap_or_else(|| std::env::temp_dir().join("nanompc"))
}

/// 64-bit FNV-1a, for cache keys.
fn fnv(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h ^= *b as u64;
        *h = h.wrapping_mul(0x0100_0000_01b3);
    }
}

/// The cache key of a build: the entry points, the flags, and every source's and the generated
/// configuration's path, size and modification time.
fn cache_key(tree: &FirmwareTree) -> String {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    fnv(&mut h, SHIM_C.as_bytes());
    fnv(&mut h, APP_SHIM_C.as_bytes());
    for (_, text) in APP_FILES {
        fnv(&mut h, text.as_bytes());
    }
    for f in FLAGS {
        fnv(&mut h, f.as_bytes());
    }
    for f in SOURCES.iter().chain([&crate::tree::AUTOCONF]) {
        fnv(&mut h, f.as_bytes());
        if let Ok(m) = std::fs::metadata(tree.dir.join(f)) {
            fnv(&mut h, &m.len().to_le_bytes());
            if let Ok(t) = m.modified()
                && let Ok(d) = t.duration_since(std::time::UNIX_EPOCH)
            {
                fnv(&mut h, &d.as_nanos().to_le_bytes());
            }
        }
    }
    format!("{}-{h:016x}", tree.commit_label())
}

/// The compiler command for `tree`, writing `out` (the shims' sources in the folder of `shim`,
/// the entry points' file).
pub fn command(tree: &FirmwareTree, shim: &Path, out: &Path) -> Vec<String> {
    let cc = std::env::var("CC")
        .ok()
        .filter(|c| !c.is_empty())
        .unwrap_or_else(|| "cc".into());
    let mut v = vec![cc];
    v.extend(FLAGS.iter().map(|s| s.to_string()));
    for i in INCLUDES {
        v.push(format!("-I{}", tree.dir.join(i).display()));
    }
    if let Some(dir) = shim.parent() {
        v.push(format!("-I{}", dir.display()));
        v.push(dir.join("nanompc_sil_app.c").display().to_string());
    }
    v.push(shim.display().to_string());
    for s in SOURCES {
        v.push(tree.dir.join(s).display().to_string());
    }
    v.push("-lm".into());
    v.push("-o".into());
    v.push(out.display().to_string());
    v
}

/// The library for `tree`: built now, or taken from the cache.
pub fn library(tree: &FirmwareTree) -> Result<PathBuf, Error> {
    let dir = cache_root().join("cfsil").join(cache_key(tree));
    let lib = dir.join("libnanompc_cffw.so");
    if lib.is_file() {
        return Ok(lib);
    }
    // One build at a time in this process: threads of one process (tests) would otherwise
    // write the same sources and the same partial library at once.
    static BUILDING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one = BUILDING.lock().unwrap_or_else(|e| e.into_inner());
    if lib.is_file() {
        return Ok(lib);
    }
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.clone(),
        err: e.to_string(),
    })?;
    let shim = dir.join("nanompc_sil.c");
    let files = [("nanompc_sil.c", SHIM_C), ("nanompc_sil_app.c", APP_SHIM_C)];
    for (name, text) in files.iter().chain(APP_FILES) {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| Error::Io {
            path: path.clone(),
            err: e.to_string(),
        })?;
    }
    // Build under a temporary name and rename, so that an interrupted build is never taken.
    let partial = dir.join(format!("partial-{}.so", std::process::id()));
    let cmd = command(tree, &shim, &partial);
    let out = std::process::Command::new(&cmd[0])
        .args(&cmd[1..])
        .output()
        .map_err(|e| Error::Compiler {
            command: cmd[0].clone(),
            err: e.to_string(),
        })?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let errors: Vec<&str> = stderr
            .lines()
            .filter(|l| l.contains("error"))
            .take(12)
            .collect();
        return Err(Error::CompileFailed {
            dir: tree.dir.clone(),
            command: cmd.join(" "),
            errors: errors.join("\n"),
        });
    }
    std::fs::rename(&partial, &lib).map_err(|e| Error::Io {
        path: lib.clone(),
        err: e.to_string(),
    })?;
    Ok(lib)
}
