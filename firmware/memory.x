/* mps2-an386: 4 MiB SSRAM1 at 0x0 holds the image, SSRAM2 at 0x20000000 the data. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
