/* pil.h: the processor-in-the-loop transport of `ftsmc pil` (from runtime/templates/pil.h).
 * board_pil.c implements it over Arm semihosting on the MPS2 boards (the host's FIFOs pil.in and
 * pil.out, opened by name in QEMU's working folder) and over stdio files on a host build, so the
 * same pil_main.c runs in QEMU and on the host. Frames: docs/pil.md. */
#ifndef PIL_H
#define PIL_H

int pil_open(void);                           /* 0: both channels open */
int pil_read(void *buf, unsigned long n);     /* 0: exactly n bytes read */
int pil_write(const void *buf, unsigned long n);  /* 0: n bytes written */
void pil_stack_paint(void);                   /* fill the free stack with a pattern (firmware) */
unsigned long pil_stack_used(void);           /* stack high-water mark in bytes (0 on a host build) */

#endif /* PIL_H */
