/*
 * STM32F446RE memory layout for flexarm.
 *   flash 512 KB at 0x08000000: sectors 0-3 (16 KB), 4 (64 KB), 5 (128 KB) hold the image
 *   (256 KB, region FLASH); sectors 6 and 7 (128 KB each) are the two parameter records
 *   (region PARAM, never linked into).
 *   SRAM 128 KB at 0x20000000 (SRAM1 112 KB + SRAM2 16 KB): data, bss, then the stack
 *   at the top, growing down from 0x20020000.
 */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 256K
  PARAM (r)   : ORIGIN = 0x08040000, LENGTH = 256K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

__stack_size = 8K;                 /* reserved; the tick path needs <= 4 KB (make test-target) */
_estack = ORIGIN(RAM) + LENGTH(RAM);
__param_record0_start = ORIGIN(PARAM);
__param_record1_start = ORIGIN(PARAM) + 128K;

SECTIONS
{
  .isr_vector ORIGIN(FLASH) :
  {
    KEEP(*(.isr_vector))
  } > FLASH

  .text :
  {
    . = ALIGN(4);
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH

  .ARM.exidx :
  {
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
  } > FLASH

  _sidata = LOADADDR(.data);
  .data :
  {
    . = ALIGN(4);
    _sdata = .;
    *(.ramfunc .ramfunc.*)         /* flash erase/program loops run from SRAM */
    *(.data .data.*)
    . = ALIGN(4);
    _edata = .;
  } > RAM AT > FLASH

  .bss (NOLOAD) :
  {
    . = ALIGN(4);
    _sbss = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  } > RAM

  .stack_reserve (NOLOAD) :
  {
    . = ALIGN(8);
    . = . + __stack_size;
  } > RAM

  _image_end = LOADADDR(.data) + SIZEOF(.data);
  ASSERT(_image_end <= ORIGIN(PARAM), "flexarm image overlaps the parameter sectors")
  ASSERT(_estack - __stack_size >= _ebss, "RAM overflow: data + bss + stack > 128 KB")

  /DISCARD/ : { *(.ARM.attributes.discard) }
}
