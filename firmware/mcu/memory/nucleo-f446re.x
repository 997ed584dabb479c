/* STM32F446RE: 512 KiB flash, 128 KiB SRAM (SRAM1 112 KiB + SRAM2 16 KiB, contiguous).
   FLASH is the image's: sectors 0-4 (4 x 16 KiB + 64 KiB). KEYREC is the start of sector 5
   (128 KiB at 0x0802_0000), which holds the team key record (src/key.rs) and nothing else:
   flashing the image erases only the sectors it writes (0-4), so the key survives it;
   provisioning writes sector 5 (firmware/mcu/README.md). The image cannot grow into it: the
   link fails first. (The image is above 64 KiB on this board, 68 KB, so sector 4 is its.) */
MEMORY
{
  FLASH  : ORIGIN = 0x08000000, LENGTH = 128K
  KEYREC : ORIGIN = 0x08020000, LENGTH = 1K
  RAM    : ORIGIN = 0x20000000, LENGTH = 128K
}
