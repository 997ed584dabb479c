/* QEMU mps2-an386: code in ZBT SSRAM1 at 0x0000_0000, data in SSRAM2 at 0x2000_0000 (4 MiB
   each on the model). The regions are cut to the NUCLEO-F446RE's sizes so that an image that
   links here fits the board too, and stack painting scans 128 KiB, not 4 MiB. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
