/* board_pil.c: pil.h for `ftsmc pil` (from runtime/templates/board_pil.c).
 *
 * On the MPS2 boards (arm-none-eabi-gcc): Arm semihosting (BKPT 0xAB) SYS_OPEN, SYS_READ and
 * SYS_WRITE on the host files "pil.in" and "pil.out" (FIFOs that ftsmc pil creates in QEMU's
 * working folder; QEMU needs -semihosting-config enable=on,target=native). Each call blocks the
 * emulated core until the host answers: the loop runs in lockstep. Stack painting fills the RAM
 * between the end of .bss and the stack pointer with a pattern; the high-water mark is the
 * deepest word no longer holding it.
 * On a host build (gcc): the same two files through C stdio, no stack measurement. */
#include "pil.h"

#if defined(__arm__)
#include <stdint.h>

#define SYS_OPEN 0x01
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define MODE_RB 1u      /* ISO C fopen modes by index: 1 = "rb", 5 = "wb" */
#define MODE_WB 5u
#define PAINT 0xC5A5C5A5u

extern uint32_t _ebss[], _estack[];
static uint32_t h_in = 0xFFFFFFFFu, h_out = 0xFFFFFFFFu;

static uint32_t semihost(uint32_t op, const volatile uint32_t *block)
{
    register uint32_t r0 __asm__("r0") = op;
    register const volatile uint32_t *r1 __asm__("r1") = block;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static uint32_t open_file(const char *name, uint32_t len, uint32_t mode)
{
    volatile uint32_t block[3];
    block[0] = (uint32_t)(uintptr_t)name;
    block[1] = mode;
    block[2] = len;
    return semihost(SYS_OPEN, block);
}

int pil_open(void)
{
    h_in = open_file("pil.in", 6, MODE_RB);
    h_out = open_file("pil.out", 7, MODE_WB);
    return h_in == 0xFFFFFFFFu || h_out == 0xFFFFFFFFu;
}

/* SYS_READ/SYS_WRITE return the number of bytes NOT transferred: a FIFO may deliver less. */
static int transfer(uint32_t op, uint32_t handle, unsigned char *buf, unsigned long n)
{
    volatile uint32_t block[3];
    while (n > 0) {
        uint32_t left;
        block[0] = handle;
        block[1] = (uint32_t)(uintptr_t)buf;
        block[2] = (uint32_t)n;
        left = semihost(op, block);
        if (left >= n) {
            return 1;           /* nothing moved: end of file or an error */
        }
        buf += n - left;
        n = left;
    }
    return 0;
}

int pil_read(void *buf, unsigned long n)
{
    return transfer(SYS_READ, h_in, (unsigned char *)buf, n);
}

int pil_write(const void *buf, unsigned long n)
{
    return transfer(SYS_WRITE, h_out, (unsigned char *)(uintptr_t)buf, n);
}

__attribute__((noinline)) void pil_stack_paint(void)
{
    uint32_t *p = _ebss, *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    while (p < sp - 64) {       /* keep clear of this function's own frame */
        *p++ = PAINT;
    }
}

unsigned long pil_stack_used(void)
{
    const uint32_t *p = _ebss;
    while (p < _estack && *p == PAINT) {
        ++p;
    }
    return (unsigned long)((uintptr_t)_estack - (uintptr_t)p);
}

#else
#include <stdio.h>

static FILE *f_in, *f_out;

int pil_open(void)
{
    f_in = fopen("pil.in", "rb");
    f_out = fopen("pil.out", "wb");
    if (f_in == 0 || f_out == 0) {
        return 1;
    }
    setvbuf(f_in, 0, _IONBF, 0);
    return 0;
}

int pil_read(void *buf, unsigned long n)
{
    return fread(buf, 1, n, f_in) != n;
}

int pil_write(const void *buf, unsigned long n)
{
    return fwrite(buf, 1, n, f_out) != n || fflush(f_out) != 0;
}

void pil_stack_paint(void)
{
}

unsigned long pil_stack_used(void)
{
    return 0;
}
#endif
