/* QEMU -machine mps2-an386 (Cortex-M4F). QEMU maps 4M at each origin (mps.ssram1 at
   0x0 is where it loads code, VTOR=0; mps.ssram23 at 0x20000000). The lengths are cut
   to the STM32F405's 1M flash / 128K SRAM so that an image that would not fit the real
   board already fails to link for QEMU. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
