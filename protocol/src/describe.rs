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

/// An error that can travel as a short code instead of its text: a letter naming its type and
/// three numbers. The receiving end rebuilds the value from the code ([`Coded::from_code`])
/// and describes it, so the text is written once, beside the type, for both ends; an MCU
/// image that sends codes carries none of the texts (docs/PERFORMANCE.md, "The zone belief
/// (issue #13): what it costs on the MCU").
///
/// A code is written `#`, the letter, then the numbers separated by `.`: `#C23.1.5`.
pub trait Coded: Describe + Sized {
    /// The letter naming the type (one ASCII letter, unique among the coded types).
    const KIND: &'static str;

    /// The value as three numbers.
    fn code(&self) -> [u32; 3];

    /// The value whose [`Coded::code`] is `code`; `None` for numbers no value has.
    fn from_code(code: [u32; 3]) -> Option<Self>;

    /// Writes the code.
    fn write_code(&self, out: &mut dyn Sink) {
        write_code(Self::KIND, self.code(), out);
    }

    /// The value written as `text` by [`Coded::write_code`], if it is one of this type's.
    fn parse_code(text: &str) -> Option<Self> {
        let rest = text.strip_prefix('#')?.strip_prefix(Self::KIND)?;
        let mut parts = rest.split('.');
        let mut code = [0u32; 3];
        for n in code.iter_mut() {
            let part = parts.next()?;
            // Plain decimal digits only, as `Sink::number` writes them.
            if part.is_empty() || !part.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            *n = part.parse().ok()?;
        }
        if parts.next().is_some() {
            return None;
        }
        Self::from_code(code)
    }
}

/// Writes the code `[a, b, c]` of the type with letter `kind` ([`Coded`]): `#`, the letter,
/// `a.b.c`. One copy for every coded type.
#[inline(never)]
pub fn write_code(kind: &str, [a, b, c]: [u32; 3], out: &mut dyn Sink) {
    out.text("#");
    out.text(kind);
    out.number(a);
    out.text(".");
    out.number(b);
    out.text(".");
    out.number(c);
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

    /// A coded value for the tests: the code is the value.
    #[derive(Debug, PartialEq)]
    struct Pair(u32, u32);
    impl Describe for Pair {
        fn describe(&self, out: &mut dyn Sink) {
            out.text("pair ");
            out.number(self.0);
        }
    }
    impl Coded for Pair {
        const KIND: &'static str = "P";
        fn code(&self) -> [u32; 3] {
            [self.0, self.1, 7]
        }
        fn from_code([a, b, c]: [u32; 3]) -> Option<Self> {
            (c == 7).then_some(Pair(a, b))
        }
    }

    #[test]
    fn a_code_is_written_and_read_back() {
        for p in [Pair(0, 0), Pair(23, 1), Pair(u32::MAX, 9)] {
            let mut t = Text::<32>::new();
            p.write_code(&mut t);
            assert!(t.as_str().starts_with("#P"), "{}", t.as_str());
            assert_eq!(Pair::parse_code(t.as_str()), Some(p));
        }
        let mut t = Text::<32>::new();
        Pair(23, 1).write_code(&mut t);
        assert_eq!(t.as_str(), "#P23.1.7");
        // Not a code of this type, or not a code at all.
        for bad in [
            "#Q23.1.7",
            "#P23.1.8",
            "#P23.1",
            "#P23.1.7.0",
            "#P+3.1.7",
            "#P23..7",
            "P23.1.7",
            "#P99999999999.1.7",
            "robots: got 3, config has 4",
        ] {
            assert_eq!(Pair::parse_code(bad), None, "{bad}");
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
