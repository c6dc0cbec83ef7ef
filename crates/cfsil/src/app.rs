//! The out-of-tree app in the host library (`c/nanompc_sil_app.c`): the controller selected with
//! the parameter `stabilizer.controller` through the firmware's own dispatcher (`controller.c`),
//! and the app's parameters and log variables through the firmware's parameter and log code, as
//! cfclient, cflib and Crazyswarm2 reach them.
//!
//! - [`Firmware::bind_out_of_tree`] registers nanompc's out-of-tree controller (this process's
//!   `nanompc_cf`, the same code as flashed) as the library's `controllerOutOfTree*`, and builds
//!   the parameter and log tables (the app's groups `nmpc`, and `stabilizer.controller`).
//! - [`Firmware::stabilizer_init`] and [`Firmware::stabilizer_controller`]: `stabilizer.c`'s
//!   start (auto-selection) and its per-tick controller path (the selection check, then
//!   `controller()`).
//! - [`Firmware::param_toc`], [`Firmware::param_set`], [`Firmware::param_get`]: the parameter
//!   port's packets as cflib sends them (TOC by id, write by id, read by id), dispatched as
//!   `param_task.c` does.
//! - [`Firmware::log_get`]: a log variable by group and name (`logGetVarId`, `logGetFloat`);
//!   the log port as cflib uses it (TOC, blocks, data packets): [`crate::log_port`].

use crate::{Error, Firmware};
use nanompc_cf::log_vars::LogVars;
use nanompc_cf::obstacles::{ObstacleLog, Obstacles};
use nanompc_cf::params::Params;
use nanompc_cf::types::{Control, SensorData, Setpoint, State};
use std::ffi::{CStr, CString, c_char};

/// What `nsil_oot_bind` takes (`nsil_oot_t`).
#[repr(C)]
struct OotBinding {
    init: extern "C" fn(),
    test: extern "C" fn() -> bool,
    update:
        unsafe extern "C" fn(*mut Control, *const Setpoint, *const SensorData, *const State, u32),
    task_init: extern "C" fn() -> i32,
    task_step: extern "C" fn() -> i32,
    set_params: unsafe extern "C" fn(*const Params) -> i32,
    get_params: unsafe extern "C" fn(*mut Params),
    log: *const LogVars,
    log_size: u32,
    params_size: u32,
    set_obstacles: unsafe extern "C" fn(*const Obstacles) -> i32,
    get_obstacles: unsafe extern "C" fn(*mut Obstacles),
    obs_log: *const ObstacleLog,
    obs_log_size: u32,
    obstacles_size: u32,
}

type ControllerFn =
    unsafe extern "C" fn(*mut Control, *const Setpoint, *const SensorData, *const State, u32);

/// The app part's entry points.
#[derive(Clone, Copy)]
pub(crate) struct AppApi {
    bind: unsafe extern "C" fn(*const OotBinding) -> i32,
    stabilizer_init: unsafe extern "C" fn(),
    stabilizer_controller: ControllerFn,
    controller_type: unsafe extern "C" fn(*mut *const c_char) -> i32,
    controller_type_oot: unsafe extern "C" fn() -> i32,
    param_crtp: unsafe extern "C" fn(u8, *const u8, u8, *mut u8) -> i32,
    param_updates: unsafe extern "C" fn(*mut u16, *mut u8) -> u32,
    log_get: unsafe extern "C" fn(*const c_char, *const c_char, *mut i32, *mut f64) -> i32,
    console: unsafe extern "C" fn(*mut *const c_char) -> u32,
    pub(crate) log_crtp: unsafe extern "C" fn(u8, *const u8, u8, *mut u8) -> i32,
    pub(crate) log_data: unsafe extern "C" fn(*mut u8) -> i32,
    pub(crate) log_tick: unsafe extern "C" fn(),
    param_boot: unsafe extern "C" fn() -> i32,
}

/// The symbol `name` of `lib` (built from `c/nanompc_sil_app.c`) as a `T`, the function pointer
/// type it is defined with there.
pub(crate) fn symbol<T: Copy>(
    lib: &libloading::Library,
    path: &std::path::Path,
    name: &str,
) -> Result<T, Error> {
    let mut n = name.as_bytes().to_vec();
    n.push(0);
    // SAFETY: the callers name symbols of c/nanompc_sil_app.c with the exact type each is
    // defined with.
    unsafe { lib.get::<T>(n.as_slice()) }
        .map(|s| *s)
        .map_err(|e| Error::Load {
            path: path.to_path_buf(),
            err: e.to_string(),
        })
}

impl AppApi {
    /// The entry points of `lib`.
    pub(crate) fn load(lib: &libloading::Library, path: &std::path::Path) -> Result<Self, Error> {
        Ok(Self {
            bind: symbol(lib, path, "nsil_oot_bind")?,
            stabilizer_init: symbol(lib, path, "nsil_stabilizer_init")?,
            stabilizer_controller: symbol(lib, path, "nsil_stabilizer_controller")?,
            controller_type: symbol(lib, path, "nsil_controller_type")?,
            controller_type_oot: symbol(lib, path, "nsil_controller_type_oot")?,
            param_crtp: symbol(lib, path, "nsil_param_crtp")?,
            param_updates: symbol(lib, path, "nsil_param_updates")?,
            log_get: symbol(lib, path, "nsil_log_get")?,
            console: symbol(lib, path, "nsil_console")?,
            log_crtp: symbol(lib, path, "nsil_log_crtp")?,
            log_data: symbol(lib, path, "nsil_log_data")?,
            log_tick: symbol(lib, path, "nsil_log_tick")?,
            param_boot: symbol(lib, path, "nsil_param_boot")?,
        })
    }
}

/// The parameter port's channels (`param.h`).
mod channel {
    pub const TOC: u8 = 0;
    pub const READ: u8 = 1;
    pub const WRITE: u8 = 2;
    pub const MISC: u8 = 3;
}
/// `MISC_PERSISTENT_STORE` and `MISC_PERSISTENT_CLEAR` (`param.h`).
const MISC_PERSISTENT_STORE: u8 = 3;
const MISC_PERSISTENT_CLEAR: u8 = 5;
/// TOC commands of protocol version 2 (`param_logic.c`).
const CMD_GET_ITEM_V2: u8 = 2;
const CMD_GET_INFO_V2: u8 = 3;

/// A parameter's type byte (`param.h`): bits 0-1 the size, bit 2 float, bit 3 unsigned, bit 6
/// read-only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamType(pub u8);

impl ParamType {
    /// Bytes of the value.
    pub fn size(self) -> usize {
        1 << (self.0 & 0x03)
    }
    /// A float.
    pub fn is_float(self) -> bool {
        self.0 & 0x04 != 0
    }
    /// An unsigned integer.
    pub fn is_unsigned(self) -> bool {
        self.0 & 0x08 != 0
    }
    /// Read-only.
    pub fn is_read_only(self) -> bool {
        self.0 & 0x40 != 0
    }
}

/// One entry of the parameter TOC, as cflib downloads it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamEntry {
    /// The id cflib reads and writes it by.
    pub id: u16,
    /// Its type byte.
    pub ty: ParamType,
    /// Group.
    pub group: String,
    /// Name.
    pub name: String,
}

/// Why a parameter could not be set or read.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ParamError {
    /// No `group.name` in the TOC.
    Unknown(String),
    /// The value does not fit the parameter's type.
    OutOfType {
        /// `group.name`.
        name: String,
        /// The value.
        value: f64,
    },
    /// The firmware did not answer, or answered with an error code.
    Firmware(String),
}

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamError::Unknown(n) => write!(f, "no parameter {n} in the firmware's TOC"),
            ParamError::OutOfType { name, value } => {
                write!(f, "{value} does not fit the type of parameter {name}")
            }
            ParamError::Firmware(m) => write!(f, "the firmware's parameter code: {m}"),
        }
    }
}

impl std::error::Error for ParamError {}

/// The bytes of `value` for a parameter of type `ty` (little-endian, as cflib packs them), or
/// `None` if it does not fit.
fn encode(ty: ParamType, value: f64) -> Option<Vec<u8>> {
    if ty.is_float() {
        return (ty.size() == 4 && value.is_finite())
            .then(|| (value as f32).to_le_bytes().to_vec());
    }
    if value.fract() != 0.0 || !value.is_finite() {
        return None;
    }
    let bits = ty.size() * 8;
    let (lo, hi) = if ty.is_unsigned() {
        (0.0, 2f64.powi(bits as i32) - 1.0)
    } else {
        (
            -(2f64.powi(bits as i32 - 1)),
            2f64.powi(bits as i32 - 1) - 1.0,
        )
    };
    if !(lo..=hi).contains(&value) {
        return None;
    }
    let v = value as i64;
    Some(v.to_le_bytes()[..ty.size()].to_vec())
}

/// The value of the little-endian `bytes` of a parameter of type `ty`.
fn decode(ty: ParamType, bytes: &[u8]) -> f64 {
    let mut b = [0u8; 8];
    b[..ty.size()].copy_from_slice(&bytes[..ty.size()]);
    if ty.is_float() {
        return f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    }
    let u = u64::from_le_bytes(b);
    if ty.is_unsigned() {
        u as f64
    } else {
        let shift = 64 - 8 * ty.size() as u32;
        (((u << shift) as i64) >> shift) as f64
    }
}

impl Firmware {
    fn app(&self) -> &AppApi {
        &self.app
    }

    /// Registers nanompc's out-of-tree controller as this library's `controllerOutOfTree*` and
    /// builds the parameter and log tables. Once per library (and the controller's statics allow
    /// one flight per process: [`crate::stabilizer::claim_out_of_tree`]).
    pub fn bind_out_of_tree(&mut self) -> Result<(), Error> {
        use nanompc_cf::ffi;
        let b = OotBinding {
            init: ffi::controllerOutOfTreeInit,
            test: ffi::controllerOutOfTreeTest,
            update: ffi::controllerOutOfTree,
            task_init: ffi::nmpc_task_init,
            task_step: ffi::nmpc_task_step,
            set_params: ffi::nmpc_set_params,
            get_params: ffi::nmpc_get_params,
            log: &ffi::nmpc_log,
            log_size: size_of::<LogVars>() as u32,
            params_size: size_of::<Params>() as u32,
            set_obstacles: ffi::nmpc_set_obstacles,
            get_obstacles: ffi::nmpc_get_obstacles,
            obs_log: &ffi::nmpc_obs_log,
            obs_log_size: size_of::<ObstacleLog>() as u32,
            obstacles_size: size_of::<Obstacles>() as u32,
        };
        // SAFETY: a live binding; the library copies it. The functions and the log variable are
        // this process's statics, valid as long as the library.
        match unsafe { (self.app().bind)(&b) } {
            0 => Ok(()),
            -1 => Err(Error::Interface {
                what: "nmpc_log_t, nmpc_params_t, nmpc_obstacles_t or nmpc_obs_log_t of the app's header differ from nanompc's"
                    .into(),
            }),
            _ => Err(Error::Interface {
                what: "the out-of-tree controller was bound to this library already".into(),
            }),
        }
    }

    /// `stabilizer.c`'s start: `controllerInit(ControllerTypeAutoSelect)`, and the parameter
    /// `stabilizer.controller` takes the type chosen.
    pub fn stabilizer_init(&mut self) {
        // SAFETY: no arguments; the dispatcher's init of the chosen controller.
        unsafe { (self.app().stabilizer_init)() }
    }

    /// One tick of `stabilizer.c`'s controller path: if `stabilizer.controller` differs from the
    /// controller in use, `controllerInit` of it; then `controller()`.
    pub fn stabilizer_controller(
        &mut self,
        control: &mut Control,
        setpoint: &Setpoint,
        sensors: &SensorData,
        state: &State,
        tick: u32,
    ) {
        // SAFETY: pointers to live structs of the firmware's layout (checked at load).
        unsafe { (self.app().stabilizer_controller)(control, setpoint, sensors, state, tick) }
    }

    /// The controller in use: its `ControllerType` number and name (`controllerGetName`).
    pub fn controller_in_use(&self) -> (i32, String) {
        let mut p: *const c_char = std::ptr::null();
        // SAFETY: writes a pointer to a static string of the library.
        let t = unsafe { (self.app().controller_type)(&mut p) };
        let name = if p.is_null() {
            String::new()
        } else {
            // SAFETY: controller.c's names are NUL-terminated literals.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        };
        (t, name)
    }

    /// `ControllerTypeOot` of this checkout (6 at 2a18fc29).
    pub fn controller_type_oot(&self) -> i32 {
        // SAFETY: no arguments.
        unsafe { (self.app().controller_type_oot)() }
    }

    pub(crate) fn app_api(&self) -> &AppApi {
        self.app()
    }

    fn param_packet(&self, ch: u8, data: &[u8]) -> Option<Vec<u8>> {
        crtp_packet(self.app().param_crtp, ch, data)
    }

    /// The parameter TOC as cflib downloads it (`CMD_GET_INFO_V2`, then `CMD_GET_ITEM_V2` for
    /// each id).
    pub fn param_toc(&self) -> Result<Vec<ParamEntry>, ParamError> {
        let items = toc_download(|pk| self.param_packet(channel::TOC, pk))
            .map_err(|what| ParamError::Firmware(format!("no answer to {what}")))?;
        Ok(items
            .into_iter()
            .map(|(id, ty, group, name)| ParamEntry {
                id,
                ty: ParamType(ty),
                group,
                name,
            })
            .collect())
    }

    fn param_entry(&self, group: &str, name: &str) -> Result<ParamEntry, ParamError> {
        self.param_toc()?
            .into_iter()
            .find(|e| e.group == group && e.name == name)
            .ok_or_else(|| ParamError::Unknown(format!("{group}.{name}")))
    }

    /// Sets `group.name` to `value` as cflib's `set_value` does: the id from the TOC, one write
    /// packet with the value in the parameter's type; the firmware stores it and runs the
    /// parameter's callback (which may put back the old value and announce it).
    pub fn param_set(&mut self, group: &str, name: &str, value: f64) -> Result<(), ParamError> {
        let e = self.param_entry(group, name)?;
        let bytes = encode(e.ty, value).ok_or_else(|| ParamError::OutOfType {
            name: format!("{group}.{name}"),
            value,
        })?;
        let mut pk = e.id.to_le_bytes().to_vec();
        pk.extend(bytes);
        match self.param_packet(channel::WRITE, &pk) {
            Some(r) if r == pk => Ok(()),
            Some(r) => Err(ParamError::Firmware(format!(
                "write of {group}.{name} answered {r:?}"
            ))),
            None => Err(ParamError::Firmware(format!(
                "no answer to the write of {group}.{name} (read-only?)"
            ))),
        }
    }

    /// The value of `group.name` as cflib reads it (one read packet by id).
    pub fn param_get(&self, group: &str, name: &str) -> Result<f64, ParamError> {
        let e = self.param_entry(group, name)?;
        let r = self
            .param_packet(channel::READ, &e.id.to_le_bytes())
            .ok_or_else(|| {
                ParamError::Firmware(format!("no answer to the read of {group}.{name}"))
            })?;
        if r.len() < 3 + e.ty.size() || r[2] != 0 {
            return Err(ParamError::Firmware(format!(
                "read of {group}.{name} answered {r:?}"
            )));
        }
        Ok(decode(e.ty, &r[3..]))
    }

    /// cflib's `persistent_store(name)` (`true`) or `persistent_clear(name)` (`false`): the
    /// value in force of `group.name` kept in the Crazyflie's storage, or removed from it.
    /// Refused (`ENOENT`) for a parameter that is not persistent.
    pub fn param_persistent(
        &mut self,
        group: &str,
        name: &str,
        store: bool,
    ) -> Result<(), ParamError> {
        let e = self.param_entry(group, name)?;
        let c = if store {
            MISC_PERSISTENT_STORE
        } else {
            MISC_PERSISTENT_CLEAR
        };
        let [lo, hi] = e.id.to_le_bytes();
        match self.param_packet(channel::MISC, &[c, lo, hi]) {
            Some(r) if r.len() == 4 && r[3] == 0 => Ok(()),
            r => Err(ParamError::Firmware(format!(
                "persistent {} of {group}.{name} answered {r:?}",
                if store { "store" } else { "clear" }
            ))),
        }
    }

    /// A boot, as far as the parameters go: the firmware loads the stored persistent values
    /// (without their callbacks), then the app checks them as a set before the controller
    /// starts. Whether they were taken (`false`: refused, the values in force kept).
    pub fn param_boot(&mut self) -> bool {
        // SAFETY: no arguments.
        unsafe { (self.app().param_boot)() == 1 }
    }

    /// Value updates the firmware sent by itself (as cflib receives them): how many so far, and
    /// the id and value bytes of the last one.
    pub fn param_updates(&self) -> (u32, u16, [u8; 4]) {
        let (mut id, mut v) = (0u16, [0u8; 4]);
        // SAFETY: writes one u16 and 4 bytes.
        let n = unsafe { (self.app().param_updates)(&mut id, v.as_mut_ptr()) };
        (n, id, v)
    }

    /// A log variable by group and name (`logGetVarId`, then `logGetFloat` for floats, else
    /// `logGetUint` / `logGetInt`): `None` if there is no such variable.
    pub fn log_get(&self, group: &str, name: &str) -> Option<f64> {
        let (g, n) = (CString::new(group).ok()?, CString::new(name).ok()?);
        let (mut ty, mut v) = (0i32, 0f64);
        // SAFETY: two NUL-terminated strings; writes an int and a double.
        let r = unsafe { (self.app().log_get)(g.as_ptr(), n.as_ptr(), &mut ty, &mut v) };
        (r == 0).then_some(v)
    }
}

/// One packet through a port's entry point of the library (`nsil_param_crtp`,
/// `nsil_log_crtp`): the reply's bytes, or `None` for no reply.
pub(crate) fn crtp_packet(
    f: unsafe extern "C" fn(u8, *const u8, u8, *mut u8) -> i32,
    ch: u8,
    data: &[u8],
) -> Option<Vec<u8>> {
    let mut out = [0u8; 32];
    // SAFETY: `data` is at most 30 bytes (checked by the library), `out` holds 32.
    let n = unsafe {
        f(
            ch,
            data.as_ptr(),
            data.len().min(255) as u8,
            out.as_mut_ptr(),
        )
    };
    (n >= 0).then(|| out[..n as usize].to_vec())
}

/// A TOC as cflib downloads it, the same for parameters and logs (`CMD_GET_INFO_V2`, then
/// `CMD_GET_ITEM_V2` per id, through `ask` on the TOC channel): id, type byte, group and name
/// of each entry; on a missing answer, what was asked.
pub(crate) fn toc_download(
    mut ask: impl FnMut(&[u8]) -> Option<Vec<u8>>,
) -> Result<Vec<(u16, u8, String, String)>, &'static str> {
    let info = ask(&[CMD_GET_INFO_V2])
        .filter(|r| r.len() >= 3)
        .ok_or("the TOC's info")?;
    let count = u16::from_le_bytes([info[1], info[2]]);
    let mut toc = Vec::with_capacity(count as usize);
    for id in 0..count {
        let [lo, hi] = id.to_le_bytes();
        let r = ask(&[CMD_GET_ITEM_V2, lo, hi])
            .filter(|r| r.len() > 4)
            .ok_or("a TOC item")?;
        let mut parts = r[4..].split(|b| *b == 0);
        let group = String::from_utf8_lossy(parts.next().unwrap_or_default()).into_owned();
        let name = String::from_utf8_lossy(parts.next().unwrap_or_default()).into_owned();
        toc.push((id, r[3], group, name));
    }
    Ok(toc)
}

impl Firmware {
    /// The firmware's debug prints (`DEBUG_PRINT`): how many lines so far, and the last one.
    pub fn console(&self) -> (u32, String) {
        let mut p: *const c_char = std::ptr::null();
        // SAFETY: writes a pointer to the library's NUL-terminated line buffer.
        let n = unsafe { (self.app().console)(&mut p) };
        // SAFETY: the buffer is NUL-terminated (vsnprintf) and lives as long as the library.
        let line = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
        (n, line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_packed_as_cflib_packs_them() {
        let u8t = ParamType(0x08);
        let i16t = ParamType(0x01);
        let f = ParamType(0x06);
        assert_eq!(encode(u8t, 6.0), Some(vec![6]));
        assert_eq!(encode(u8t, 256.0), None);
        assert_eq!(encode(u8t, -1.0), None);
        assert_eq!(encode(u8t, 1.5), None);
        assert_eq!(encode(i16t, -2.0), Some(vec![0xfe, 0xff]));
        assert_eq!(decode(i16t, &[0xfe, 0xff]), -2.0);
        assert_eq!(encode(f, 0.031), Some(0.031f32.to_le_bytes().to_vec()));
        assert_eq!(encode(f, f64::NAN), None);
        assert_eq!(decode(f, &0.031f32.to_le_bytes()), f64::from(0.031f32));
        assert_eq!(decode(ParamType(0x0a), &[1, 0, 0, 0x80]), 2_147_483_649.0);
        assert!(ParamType(0x48).is_read_only());
        assert_eq!(ParamType(0x02).size(), 4);
    }
}
