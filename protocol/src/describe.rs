//! Short texts (Nack details, log lines) built without `core::fmt`.
//!
//! `core::fmt` costs an MCU image flash (measured: docs/PERFORMANCE.md, “Firmware under QEMU”):
//! the formatter, integer and padding support, every `Display`/`Debug` reached through it. The
//! texts the firmware sends or logs are only words and unsigned integers, so they are written through [`Sink`] instead: a type
//! that [`Describe`]s itself writes its text piece by piece. The `Display` impls of the crate's
//! errors and of the planner's go through the same [`Describe`] (see [`display`]), so the host
//! and the firmware print the same text, written once.
//!
//! ```
//! use protocol::describe::{Describe, Sink, Text};
//! struct Late { seq: u32 }
//! impl Describe for Late {
//!     fn describe(&self, out: &mut dyn Sink) {
//!         out.text("seq ");
//!         out.number(self.seq);
//!         out.text(" is late");
//!     }
//! }
//! let mut t = Text::<16>::new();
//! Late { seq: 42 }.describe(&mut t);
//! assert_eq!(t.as_str(), "seq 42 is late");
//! ```

use heapless::String;

/// Where a text goes.
pub trait Sink {
    /// Appends `s`.
    fn text(&mut self, s: &str);

    /// Appends `n` in decimal.
    fn number(&mut self, n: u32) {
        self.text(Digits::decimal(n).as_str());
    }

    /// Appends `n` as `0x` and 8 hexadecimal digits.
    fn hex(&mut self, n: u32) {
        self.text(Digits::hex(n).as_str());
    }
}

/// A number's digits, written once for every [`Sink`] (each sink's `number` and `hex` only
/// pass them on: one copy of the digit loops in an MCU image, not one per sink type).
struct Digits {
    buf: [u8; 10],
    start: usize,
}

impl Digits {
    /// `n` in decimal.
    #[inline(never)]
    fn decimal(mut n: u32) -> Self {
        let mut d = Digits {
            buf: [0u8; 10],
            start: 10,
        };
        loop {
            d.start -= 1;
            d.buf[d.start] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break d;
            }
        }
    }

    /// `n` as `0x` and 8 hexadecimal digits.
    #[inline(never)]
    fn hex(n: u32) -> Self {
        let mut buf = *b"0x00000000";
        for k in 0..8 {
            let d = ((n >> (28 - 4 * k)) & 0xF) as u8;
            buf[2 + k] = if d < 10 { b'0' + d } else { b'a' + d - 10 };
        }
        Digits { buf, start: 0 }
    }

    /// The digits (ASCII, so UTF-8; empty if they were not).
    #[inline(never)]
    fn as_str(&self) -> &str {
        core::str::from_utf8(self.buf.get(self.start..).unwrap_or_default()).unwrap_or_default()
    }
}

/// A value with a short text, written into a [`Sink`].
pub trait Describe {
    /// Writes the text.
    fn describe(&self, out: &mut dyn Sink);
}

impl Describe for str {
    fn describe(&self, out: &mut dyn Sink) {
        out.text(self);
    }
}

impl Describe for u8 {
    fn describe(&self, out: &mut dyn Sink) {
        out.number(u32::from(*self));
    }
}

impl Describe for u32 {
    fn describe(&self, out: &mut dyn Sink) {
        out.number(*self);
    }
}

impl<T: Describe + ?Sized> Describe for &T {
    fn describe(&self, out: &mut dyn Sink) {
        (**self).describe(out);
    }
}

/// A text of at most `N` bytes. What does not fit is dropped, cut at a character boundary.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Text<const N: usize>(String<N>);

impl<const N: usize> Text<N> {
    /// Empty.
    pub const fn new() -> Self {
        Text(String::new())
    }

    /// What was written (and fitted).
    pub fn as_str(&self) -> &str {
        self.0.as_str()
    }

    /// The text as a heapless string.
    pub fn into_string(self) -> String<N> {
        self.0
    }

    /// Empties it.
    pub fn clear(&mut self) {
        self.0.clear();
    }
}

impl<const N: usize> Sink for Text<N> {
    fn text(&mut self, s: &str) {
        append(self.0.as_mut_view(), s);
    }
}

/// Appends `s` to `out`, cut at a character boundary where it stops fitting. On the string's
/// view: one copy for every capacity `N`.
#[inline(never)]
fn append(out: &mut heapless::string::StringView, s: &str) {
    if out.push_str(s).is_ok() {
        return;
    }
    for c in s.chars() {
        if out.push(c).is_err() {
            break;
        }
    }
}

/// Writes `d`'s text to a formatter: the body of a `Display` impl for a [`Describe`] type.
pub fn display(
    d: &(impl Describe + ?Sized),
    f: &mut core::fmt::Formatter<'_>,
) -> core::fmt::Result {
    struct Fmt<'a, 'b> {
        f: &'a mut core::fmt::Formatter<'b>,
        result: core::fmt::Result,
    }
    impl Sink for Fmt<'_, '_> {
        fn text(&mut self, s: &str) {
            if self.result.is_ok() {
                self.result = self.f.write_str(s);
            }
        }
    }
    let mut sink = Fmt { f, result: Ok(()) };
    d.describe(&mut sink);
    sink.result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_hex_as_core_fmt_writes_them() {
        for n in [0u32, 7, 10, 99, 100, 65_535, 1_000_000, u32::MAX] {
            let mut t = Text::<32>::new();
            t.number(n);
            t.text(" ");
            t.hex(n);
            let want: heapless::String<32> = {
                use core::fmt::Write;
                let mut s = heapless::String::new();
                write!(s, "{n} {n:#010x}").unwrap();
                s
            };
            assert_eq!(t.as_str(), want.as_str());
        }
    }

    #[test]
    fn an_overlong_text_is_cut_at_a_character_boundary() {
        let mut t = Text::<5>::new();
        t.text("ab");
        t.text("cdéf");
        assert_eq!(t.as_str(), "abcd");
    }
}
