/* STM32F405RG / VG: 1M flash, 128K main SRAM (SRAM1+SRAM2, contiguous). The 64K CCM RAM
   at 0x10000000 is not used (no DMA access). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
