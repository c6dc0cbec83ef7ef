//! The firmware's log port as cflib uses it (`cflib.crazyflie.log`): the TOC downloaded item by
//! item, a log block created from TOC ids and started with a period, and the data packets the
//! firmware then sends, decoded by the block's layout. The packets go through `log.c`'s own
//! task loop (`c/nanompc_sil_app.c`, `nsil_log_crtp`), and its blocks' timers run on the
//! simulated clock ([`Firmware::log_tick`]).

use crate::Firmware;

/// The log port's channels and commands (`log.c`, protocol version 2).
mod cmd {
    pub const TOC_CH: u8 = 0;
    pub const CONTROL_CH: u8 = 1;
    pub const CREATE_BLOCK_V2: u8 = 6;
    pub const START_BLOCK_V2: u8 = 8;
    pub const STOP_BLOCK: u8 = 4;
}

/// A log variable's type (`log.h`: `LOG_UINT8` 1 ... `LOG_FLOAT` 7, `LOG_FP16` 8).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogType(pub u8);

impl LogType {
    /// Bytes in a data packet (`log.c`'s `typeLength`); 0 for an unknown type.
    pub fn size(self) -> usize {
        match self.0 {
            1 | 4 => 1,
            2 | 5 | 8 => 2,
            3 | 6 | 7 => 4,
            _ => 0,
        }
    }

    /// The value of `b` (little-endian, [`Self::size`] bytes) as cflib unpacks it.
    pub fn decode(self, b: &[u8]) -> Option<f64> {
        let b4 = |n: usize| {
            let mut a = [0u8; 4];
            a[..n].copy_from_slice(b.get(..n)?);
            Some(a)
        };
        Some(match self.0 {
            1 => f64::from(*b.first()?),
            2 => f64::from(u16::from_le_bytes([*b.first()?, *b.get(1)?])),
            3 => f64::from(u32::from_le_bytes(b4(4)?)),
            4 => f64::from(*b.first()? as i8),
            5 => f64::from(i16::from_le_bytes([*b.first()?, *b.get(1)?])),
            6 => f64::from(i32::from_le_bytes(b4(4)?)),
            7 => f64::from(f32::from_le_bytes(b4(4)?)),
            _ => return None,
        })
    }
}

/// One entry of the log TOC.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogEntry {
    /// The id blocks name it by.
    pub id: u16,
    /// Its type.
    pub ty: LogType,
    /// Group.
    pub group: String,
    /// Name.
    pub name: String,
}

/// What went wrong on the log port.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LogError {
    /// The firmware did not answer, or answered something else.
    Firmware(String),
    /// No such variable in the TOC.
    Unknown(String),
    /// The firmware refused a block command with this errno (`ENOMEM`, `EEXIST`, `E2BIG`, ...).
    Refused(u8),
}

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LogError::Firmware(s) => write!(f, "log port: {s}"),
            LogError::Unknown(s) => write!(f, "no log variable {s} in the firmware's TOC"),
            LogError::Refused(e) => write!(f, "the firmware refused the log block (errno {e})"),
        }
    }
}

impl std::error::Error for LogError {}

/// A log block as cflib's `LogConfig` defines it: an id and the variables, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogBlock {
    /// The block id (cflib numbers its blocks from 1).
    pub id: u8,
    /// The variables.
    pub vars: Vec<LogEntry>,
}

/// One data packet of a block, decoded.
#[derive(Clone, Debug, PartialEq)]
pub struct LogSample {
    /// The firmware's tick when the block ran, ms (24 bits, as sent).
    pub timestamp_ms: u32,
    /// The values, in the block's order.
    pub values: Vec<f64>,
}

impl LogBlock {
    /// Decodes a data packet (block id, 3-byte timestamp, the values packed): `None` if it is
    /// another block's or too short.
    pub fn decode(&self, packet: &[u8]) -> Option<LogSample> {
        if packet.len() < 4 || packet[0] != self.id {
            return None;
        }
        let timestamp_ms = u32::from_le_bytes([packet[1], packet[2], packet[3], 0]);
        let mut at = 4;
        let mut values = Vec::with_capacity(self.vars.len());
        for v in &self.vars {
            let n = v.ty.size();
            values.push(v.ty.decode(packet.get(at..at + n)?)?);
            at += n;
        }
        Some(LogSample {
            timestamp_ms,
            values,
        })
    }
}

impl Firmware {
    fn log_packet(&mut self, ch: u8, data: &[u8]) -> Option<Vec<u8>> {
        crate::app::crtp_packet(self.app_api().log_crtp, ch, data)
    }

    /// The log TOC as cflib downloads it (`CMD_GET_INFO_V2`, then `CMD_GET_ITEM_V2` per id).
    pub fn log_toc(&mut self) -> Result<Vec<LogEntry>, LogError> {
        let items = crate::app::toc_download(|pk| self.log_packet(cmd::TOC_CH, pk))
            .map_err(|what| LogError::Firmware(format!("no answer to {what}")))?;
        Ok(items
            .into_iter()
            .map(|(id, ty, group, name)| LogEntry {
                id,
                ty: LogType(ty),
                group,
                name,
            })
            .collect())
    }

    fn control(&mut self, data: &[u8]) -> Result<(), LogError> {
        match self.log_packet(cmd::CONTROL_CH, data) {
            Some(r) if r.len() == 3 && r[..2] == data[..2] => match r[2] {
                0 => Ok(()),
                e => Err(LogError::Refused(e)),
            },
            other => Err(LogError::Firmware(format!(
                "block command {data:?} answered {other:?}"
            ))),
        }
    }

    /// Creates log block `id` of the variables `names` (`group.name`, looked up in the TOC),
    /// as cflib's `LogConfig.create` does (`CONTROL_CREATE_BLOCK_V2`, each variable's TOC id
    /// with its own type as the storage type).
    pub fn log_block_create(&mut self, id: u8, names: &[&str]) -> Result<LogBlock, LogError> {
        let toc = self.log_toc()?;
        let mut vars = Vec::with_capacity(names.len());
        let mut pk = vec![cmd::CREATE_BLOCK_V2, id];
        for full in names {
            let e = toc
                .iter()
                .find(|e| format!("{}.{}", e.group, e.name) == *full)
                .ok_or_else(|| LogError::Unknown((*full).to_string()))?;
            pk.push(e.ty.0);
            pk.extend(e.id.to_le_bytes());
            vars.push(e.clone());
        }
        self.control(&pk)?;
        Ok(LogBlock { id, vars })
    }

    /// Starts block `id` with a period of `period_ms` (`CONTROL_START_BLOCK_V2`).
    pub fn log_block_start(&mut self, id: u8, period_ms: u16) -> Result<(), LogError> {
        let [lo, hi] = period_ms.to_le_bytes();
        self.control(&[cmd::START_BLOCK_V2, id, lo, hi])
    }

    /// Stops block `id` (`CONTROL_STOP_BLOCK`).
    pub fn log_block_stop(&mut self, id: u8) -> Result<(), LogError> {
        self.control(&[cmd::STOP_BLOCK, id])
    }

    /// Runs the firmware's timers that are due at the simulated time ([`Firmware::set_time_us`]):
    /// each started block whose period has passed sends a data packet.
    pub fn log_tick(&mut self) {
        // SAFETY: no arguments.
        unsafe { (self.app_api().log_tick)() }
    }

    /// The data packets sent since the last call (as the radio delivers them to cflib).
    pub fn log_data(&mut self) -> Vec<Vec<u8>> {
        let mut v = Vec::new();
        let mut out = [0u8; 32];
        // SAFETY: `out` holds a whole packet's data (at most 30 bytes).
        while let n @ 0.. = unsafe { (self.app_api().log_data)(out.as_mut_ptr()) } {
            v.push(out[..n as usize].to_vec());
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_data_packet_is_decoded_by_its_blocks_layout() {
        let var = |ty: u8, name: &str| LogEntry {
            id: 0,
            ty: LogType(ty),
            group: "nmpc".into(),
            name: name.into(),
        };
        let b = LogBlock {
            id: 3,
            vars: vec![
                var(3, "solves"),
                var(6, "status"),
                var(7, "thrust"),
                var(1, "mode"),
            ],
        };
        let mut pk = vec![3, 0x10, 0x27, 0x00];
        pk.extend(1234u32.to_le_bytes());
        pk.extend((-2i32).to_le_bytes());
        pk.extend(31_000.5f32.to_le_bytes());
        pk.push(1);
        let s = b.decode(&pk).unwrap();
        assert_eq!(s.timestamp_ms, 10_000);
        assert_eq!(s.values, [1234.0, -2.0, 31_000.5, 1.0]);
        assert!(b.decode(&pk[..pk.len() - 1]).is_none(), "short");
        pk[0] = 4;
        assert!(b.decode(&pk).is_none(), "another block");
        assert_eq!(LogType(5).decode(&[0xfe, 0xff]), Some(-2.0));
        assert_eq!(LogType(9).size(), 0);
    }
}
