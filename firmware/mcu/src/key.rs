//! The team key, read from the board's key record (protocol/SPEC.md §4.1; the record's format
//! is `protocol::auth::key_record`'s). The record sits in a flash region of its own, just past
//! the image's 64 KiB (`KEYREC` in `memory/*.x`), written when the board is provisioned and
//! kept when the image is flashed again: the key is never compiled into the image.
//!
//! An erased, absent or damaged record means "no key provisioned": the firmware then serves
//! the insecure protocol (the documented all-zero key) and says so at boot.

use protocol::auth::{read_key_record, KeyRecordError, KEY_RECORD_LEN};
use protocol::Key;

/// Where the key record is: `ORIGIN(KEYREC)` of the board's `memory.x`.
#[cfg(feature = "qemu")]
pub const KEY_RECORD_ADDR: usize = 0x0001_0000;
/// Where the key record is: `ORIGIN(KEYREC)` of the board's `memory.x` (flash sector 5).
#[cfg(feature = "nucleo-f446re")]
pub const KEY_RECORD_ADDR: usize = 0x0802_0000;

/// The team key in the key record, or why there is none.
#[inline(never)]
pub fn team_key() -> Result<Key, KeyRecordError> {
    // SAFETY: KEY_RECORD_ADDR is the start of the KEYREC region of memory.x, 1 KiB of flash
    // (ZBT SSRAM under QEMU) that the linker keeps out of the image and that no Rust code
    // writes; any bytes there are a valid [u8; N] (alignment 1). A plain copy (memcpy), not a
    // volatile one, which the compiler unrolled into 44 byte loads and stores.
    let record: [u8; KEY_RECORD_LEN] =
        unsafe { core::ptr::read(KEY_RECORD_ADDR as *const [u8; KEY_RECORD_LEN]) };
    read_key_record(&record)
}
