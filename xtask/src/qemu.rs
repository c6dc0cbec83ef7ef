//! Running one emulator program under a timeout and reading what it printed.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A bare-metal target and how QEMU emulates it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Target {
    /// Rust target triple.
    pub triple: &'static str,
    /// Short name for tables.
    pub short: &'static str,
    /// QEMU binary.
    pub qemu: &'static str,
    /// Machine and CPU arguments.
    pub machine: &'static [&'static str],
}

/// The STM32F405 (Crazyflie) on QEMU's netduinoplus2 board.
pub const CORTEX_M4F: Target = Target {
    triple: "thumbv7em-none-eabihf",
    short: "cortex-m4f",
    qemu: "qemu-system-arm",
    machine: &["-M", "netduinoplus2"],
};

/// An RV32IMC core without F and D (GAP8 class) on QEMU's virt board. `zfa=false` because QEMU
/// 8+ enables Zfa by default and refuses it without F.
pub const RV32IMC: Target = Target {
    triple: "riscv32imc-unknown-none-elf",
    short: "rv32imc",
    qemu: "qemu-system-riscv32",
    machine: &[
        "-M",
        "virt",
        "-cpu",
        "rv32,f=false,d=false,zfa=false,c=true",
        "-bios",
        "none",
    ],
};

/// The command line of a run (for reports and docs).
pub fn command_line(t: &Target, elf: &Path) -> Vec<String> {
    let mut v: Vec<String> = vec![t.qemu.into()];
    v.extend(t.machine.iter().map(|s| s.to_string()));
    for s in [
        "-display",
        "none",
        "-serial",
        "null",
        "-monitor",
        "none",
        "-semihosting-config",
        "enable=on,target=native",
        "-icount",
        "shift=0",
        "-kernel",
    ] {
        v.push(s.into());
    }
    v.push(elf.display().to_string());
    v
}

/// What a run printed and how it ended.
#[derive(Clone, Debug, Default)]
pub struct RunOutput {
    /// Exit status (None: killed by the timeout or a signal).
    pub status: Option<i32>,
    /// Whether the timeout fired.
    pub timed_out: bool,
    /// Wall time in s.
    pub seconds: f64,
    /// Everything on stdout.
    pub stdout: String,
    /// Everything on stderr.
    pub stderr: String,
}

/// A started run.
#[derive(Debug)]
pub struct Running {
    child: std::process::Child,
    out: std::thread::JoinHandle<String>,
    err: std::thread::JoinHandle<String>,
    start: Instant,
    timeout: Duration,
}

/// Starts `cmd` (first element the program) with piped output.
pub fn start(cmd: &[String], timeout: Duration) -> Result<Running, String> {
    let mut child = Command::new(&cmd[0])
        .args(&cmd[1..])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{}: {e}", cmd[0]))?;
    let mut so = child.stdout.take().ok_or("no stdout")?;
    let mut se = child.stderr.take().ok_or("no stderr")?;
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = so.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = se.read_to_string(&mut s);
        s
    });
    Ok(Running {
        child,
        out,
        err,
        start: Instant::now(),
        timeout,
    })
}

impl Running {
    /// Whether the process has ended or its time is up (then [`Self::wait`] returns at once).
    pub fn finished(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(Some(_)) | Err(_)) || self.start.elapsed() > self.timeout
    }

    /// Waits for the end or the timeout (then kills the process).
    pub fn wait(mut self) -> RunOutput {
        let mut timed_out = false;
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(st)) => break st.code(),
                Ok(None) if self.start.elapsed() > self.timeout => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    timed_out = true;
                    break None;
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(20)),
                Err(_) => break None,
            }
        };
        RunOutput {
            status,
            timed_out,
            seconds: self.start.elapsed().as_secs_f64(),
            stdout: self.out.join().unwrap_or_default(),
            stderr: self.err.join().unwrap_or_default(),
        }
    }
}

/// What a program reported: `@ key value` lines, check lines and its closing count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Report {
    /// Values by key, as printed (decimal or `0x` bit patterns).
    pub values: BTreeMap<String, String>,
    /// `(passed, name)` per check line.
    pub checks: Vec<(bool, String)>,
    /// The closing `N passed, M failed` line, if printed.
    pub closing: Option<(u32, u32)>,
}

impl Report {
    /// Parses a program's stdout.
    pub fn parse(stdout: &str) -> Self {
        let mut r = Report::default();
        for line in stdout.lines() {
            let line = line.trim_end();
            if let Some(kv) = line.strip_prefix("@ ") {
                if let Some((k, v)) = kv.split_once(' ') {
                    r.values.insert(k.to_string(), v.trim().to_string());
                }
            } else if let Some(n) = line.strip_prefix("ok - ") {
                r.checks.push((true, n.to_string()));
            } else if let Some(n) = line.strip_prefix("FAIL - ") {
                r.checks.push((false, n.to_string()));
            } else if let Some((p, f)) = parse_closing(line) {
                r.closing = Some((p, f));
            }
        }
        r
    }

    /// A decimal value.
    pub fn u(&self, key: &str) -> Option<u64> {
        self.values.get(key)?.parse().ok()
    }

    /// An `f32` printed as its bit pattern.
    pub fn f(&self, key: &str) -> Option<f32> {
        let v = self.values.get(key)?.strip_prefix("0x")?;
        u32::from_str_radix(v, 16).ok().map(f32::from_bits)
    }
}

/// `N passed, M failed` alone on a line.
pub fn parse_closing(line: &str) -> Option<(u32, u32)> {
    let (p, rest) = line.split_once(" passed, ")?;
    let f = rest.strip_suffix(" failed")?;
    Some((p.trim().parse().ok()?, f.trim().parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_values_checks_and_closing_line() {
        let out = "# banner\n@ horizon 10\n@ helix_rmse_m 0x3c69b24b\nok - a\nFAIL - b\n7 passed, 1 failed\n";
        let r = Report::parse(out);
        assert_eq!(r.u("horizon"), Some(10));
        assert_eq!(r.f("helix_rmse_m"), Some(f32::from_bits(0x3c69b24b)));
        assert_eq!(r.checks, vec![(true, "a".into()), (false, "b".into())]);
        assert_eq!(r.closing, Some((7, 1)));
        assert_eq!(parse_closing("x passed, 1 failed"), None);
    }

    #[test]
    fn command_lines_use_icount_and_semihosting() {
        let c = command_line(&RV32IMC, Path::new("p.elf"));
        let s = c.join(" ");
        assert!(s.contains("-icount shift=0"));
        assert!(s.contains("enable=on,target=native"));
        assert!(s.contains("f=false,d=false"));
        assert!(s.ends_with("-kernel p.elf"));
        assert_eq!(
            command_line(&CORTEX_M4F, Path::new("p"))[0],
            "qemu-system-arm"
        );
    }

    #[test]
    fn a_run_that_hangs_is_killed() {
        let r = start(&["sleep".into(), "5".into()], Duration::from_millis(200))
            .unwrap()
            .wait();
        assert!(r.timed_out);
        assert!(r.seconds < 4.0);
    }
}
