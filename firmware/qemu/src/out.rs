//! Line output without `core::fmt` (which would bring float formatting, about 20 KB of flash,
//! into the program whose flash is measured).
//!
//! Machine-readable results are lines `@ key value`; `f32` values are printed as their bit
//! patterns (`0x...`) so that the host reads back exactly the number the target computed.

use crate::semihosting;

/// A line being assembled.
pub struct Line {
    buf: [u8; 160],
    len: usize,
}

impl Line {
    /// An empty line.
    pub fn new() -> Self {
        Self {
            buf: [0; 160],
            len: 0,
        }
    }

    /// Appends a string (truncated at the line's capacity).
    pub fn s(mut self, s: &str) -> Self {
        for &b in s.as_bytes() {
            if self.len < self.buf.len() - 1 {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
        self
    }

    /// Appends an unsigned decimal.
    pub fn u(self, v: u64) -> Self {
        let mut d = [0u8; 20];
        let mut i = d.len();
        let mut v = v;
        loop {
            i -= 1;
            d[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        // The digits are ASCII.
        self.s(core::str::from_utf8(&d[i..]).unwrap_or("?"))
    }

    /// Appends `0x` and eight hex digits.
    pub fn x(self, v: u32) -> Self {
        let mut d = [0u8; 10];
        d[0] = b'0';
        d[1] = b'x';
        for k in 0..8 {
            let nib = (v >> (28 - 4 * k)) & 0xF;
            d[2 + k] = if nib < 10 {
                b'0' + nib as u8
            } else {
                b'a' + (nib - 10) as u8
            };
        }
        self.s(core::str::from_utf8(&d).unwrap_or("?"))
    }

    /// Prints the line with a newline.
    pub fn end(mut self) {
        self.buf[self.len] = b'\n';
        semihosting::write_bytes(&self.buf[..self.len + 1]);
    }
}

impl Default for Line {
    fn default() -> Self {
        Self::new()
    }
}

/// `@ key value` with a decimal value.
pub fn kv(key: &str, v: u64) {
    Line::new().s("@ ").s(key).s(" ").u(v).end();
}

/// `@ key 0x...` with the bits of an `f32`.
pub fn kf(key: &str, v: f32) {
    Line::new().s("@ ").s(key).s(" ").x(v.to_bits()).end();
}

/// `ok`/`FAIL` lines and the closing `N passed, N failed`.
#[derive(Default)]
pub struct Checks {
    /// Checks passed so far.
    pub passed: u32,
    /// Checks failed so far.
    pub failed: u32,
}

impl Checks {
    /// Prints one check.
    pub fn check(&mut self, ok: bool, name: &str) {
        if ok {
            self.passed += 1;
            Line::new().s("ok - ").s(name).end();
        } else {
            self.failed += 1;
            Line::new().s("FAIL - ").s(name).end();
        }
    }

    /// Prints the closing line and stops the emulator: status 0 only if every check passed.
    pub fn finish(self) -> ! {
        Line::new()
            .u(self.passed as u64)
            .s(" passed, ")
            .u(self.failed as u64)
            .s(" failed")
            .end();
        crate::semihosting::exit(self.failed == 0)
    }
}
