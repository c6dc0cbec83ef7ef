//! Numbers as messages print them.

use core::fmt;

/// A number for a message: the shortest form that reads back exactly, in e-notation below 1e-4
/// and from 1e9 on in magnitude (`3600`, `0.001`, `100000000`, `1e300`, `2.5e-9`: never a
/// 40-digit number).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Readable(pub f64);

impl fmt::Display for Readable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Readable;
    use std::format;

    #[test]
    fn plain_in_the_middle_e_notation_at_the_ends() {
        let r = |x: f64| format!("{}", Readable(x));
        assert_eq!(r(3600.0), "3600");
        assert_eq!(r(0.001), "0.001");
        assert_eq!(r(-12.5), "-12.5");
        assert_eq!(r(0.0), "0");
        assert_eq!(r(1e300), "1e300");
        assert_eq!(r(7.06e39), "7.06e39");
        assert_eq!(r(1e8), "100000000");
        assert_eq!(r(1e9), "1e9");
        assert_eq!(r(-2.5e-9), "-2.5e-9");
        assert_eq!(r(f64::INFINITY), "inf");
        assert_eq!(r(f64::NAN), "NaN");
    }
}
