/* QEMU mps2-an386: code in ZBT SSRAM1 at 0x0000_0000, data in SSRAM2 at 0x2000_0000 (4 MiB
   each on the model). The regions are cut to the NUCLEO-F446RE's so that an image that links
   here fits the board too, and stack painting scans 128 KiB, not 4 MiB.
   FLASH is the image's 64 KiB budget; KEYREC, just past it, holds the team key record
   (src/key.rs), put there by QEMU's loader (`-device loader,file=REC,addr=0x10000`,
   qemu_link::QemuLink::boot_keyed). The image cannot grow into it: the link fails first. */
MEMORY
{
  FLASH  : ORIGIN = 0x00000000, LENGTH = 64K
  KEYREC : ORIGIN = 0x00010000, LENGTH = 1K
  RAM    : ORIGIN = 0x20000000, LENGTH = 128K
}
