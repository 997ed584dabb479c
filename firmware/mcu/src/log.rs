//! Log lines without `core::fmt`: [`Line`] collects the pieces of [`crate::info!`] through
//! [`protocol::describe::Sink`], then [`Line::emit`] sends it the board's way (semihosting
//! under QEMU, defmt over RTT on a board).

use protocol::describe::{Describe, Sink, Text};

/// Longest log line, bytes; longer lines are cut.
pub const LINE_LEN: usize = 120;

/// One log line being built.
pub struct Line(Text<LINE_LEN>);

impl Default for Line {
    fn default() -> Self {
        Self::new()
    }
}

impl Line {
    /// An empty line.
    pub const fn new() -> Self {
        Line(Text::new())
    }

    /// The text so far.
    pub fn as_str(&self) -> &str {
        self.0.as_str()
    }

    /// Sends the line: QEMU's stdout over semihosting, or defmt's `info` level on a board.
    pub fn emit(&self) {
        #[cfg(feature = "qemu")]
        if let Ok(mut out) = cortex_m_semihosting::hio::hstdout() {
            let _ = out.write_all(self.as_str().as_bytes());
            let _ = out.write_all(b"\n");
        }
        #[cfg(feature = "nucleo-f446re")]
        defmt::info!("{=str}", self.as_str());
    }
}

impl Sink for Line {
    fn text(&mut self, s: &str) {
        self.0.text(s);
    }
}

/// Appends one piece of an [`crate::info!`] line.
pub fn put(line: &mut Line, piece: &(impl Describe + ?Sized)) {
    piece.describe(line);
}

/// A number logged as `0x` and 8 hexadecimal digits.
pub struct Hex(pub u32);

impl Describe for Hex {
    fn describe(&self, out: &mut dyn Sink) {
        out.hex(self.0);
    }
}
