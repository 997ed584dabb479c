//! What authentication costs per tick under QEMU: times, with the board's cost clock, the
//! frame-MAC work of one tick of protocol/SPEC.md §8's example (verifying the 92-byte
//! TickInput frame's tag over its 78 signed bytes, making the 55-byte TickOutput frame's tag
//! over its 41) and the frame CRC over each (bitwise since version 4, table-driven before), then
//! logs the counts and exits. `firmware/qemu/tests` runs it; docs/PERFORMANCE.md,
//! "Authentication", has the figures. A program of its own: none of it is in the image.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::board::Board;
use firmware::info;
use planner::serve::CostClock as _;
use protocol::auth::FrameKey;
use protocol::frame::FRAME_CRC;
use protocol::Key;

/// Prefix of each result line: `authcost: WHAT C counts`.
const PREFIX: &str = "authcost:";
/// Repetitions of each measurement (the count is of all of them).
const REPEAT: u32 = 100;

#[entry]
fn main() -> ! {
    let Board { mut clock, .. } = Board::init();
    let key = FrameKey::new(&Key([0x5A; 32]));
    // SPEC.md §8's example: the TickInput's signed bytes (tag … counter) and whole raw frame
    // (with mac and CRC); the TickOutput's. The bytes' values do not change the work.
    let input_signed = [0x44u8; 78];
    let output_signed = [0x45u8; 41];
    let tag = key.tag(&input_signed);
    let table = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
    let mut sink = 0u32;
    let mut measure = |what: &str, f: &mut dyn FnMut() -> u32| {
        clock.start();
        for _ in 0..REPEAT {
            sink = sink.wrapping_add(core::hint::black_box(f()));
        }
        let counts = clock.elapsed();
        info!(PREFIX, " ", what, " ", counts, " counts per ", REPEAT);
    };
    measure("verify-tickinput", &mut || {
        u32::from(key.verify(core::hint::black_box(&input_signed), &tag))
    });
    measure("tag-tickoutput", &mut || {
        u32::from(key.tag(core::hint::black_box(&output_signed))[0])
    });
    measure("crc-bitwise-tickinput", &mut || {
        FRAME_CRC.checksum(core::hint::black_box(&[0x44u8; 86]))
    });
    measure("crc-table-tickinput", &mut || {
        table.checksum(core::hint::black_box(&[0x44u8; 86]))
    });
    measure("crc-bitwise-tickoutput", &mut || {
        FRAME_CRC.checksum(core::hint::black_box(&[0x45u8; 49]))
    });
    measure("crc-table-tickoutput", &mut || {
        table.checksum(core::hint::black_box(&[0x45u8; 49]))
    });
    info!(PREFIX, " done ", sink & 1);
    firmware::board::done()
}
