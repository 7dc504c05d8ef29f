/* board_mps2.c: startup and console for the Arm MPS2 boards QEMU emulates, AN386 (Cortex-M4F,
 * qemu-system-arm -M mps2-an386) and AN500 (Cortex-M7 with the double-precision FPU fpv5-d16,
 * -M mps2-an500): the same code and memory map (mps2.ld) for both; Makefile CORE=m4f|m7 picks
 * the compiler flags and QEMU's machine. From runtime/templates/board_mps2.c.
 *
 * Vector table, reset handler (copy .data, zero .bss, enable the FPU, call main) and board.h
 * over Arm semihosting (BKPT 0xAB): QEMU needs -semihosting-config enable=on,target=native.
 * No newlib stdio and no heap: the linked firmware contains no malloc. */
#include <stdint.h>

#include "board.h"

int main(void);
void Reset_Handler(void);

extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];

#define SYS_WRITE0 0x04
#define SYS_EXIT 0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u   /* QEMU exits with status 0 */
#define ADP_STOPPED_RUNTIME_ERROR 0x20023u      /* QEMU exits with status 1 */
#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

static uint32_t semihost(uint32_t op, uint32_t arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register uint32_t r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void board_puts(const char *s)
{
    (void)semihost(SYS_WRITE0, (uint32_t)(uintptr_t)s);
}

void board_exit(int code)
{
    (void)semihost(SYS_EXIT, code == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUNTIME_ERROR);
    for (;;) {
    }
}

static void Fault_Handler(void)
{
    board_puts("FAULT\n");
    board_exit(1);
}

void Reset_Handler(void)
{
    uint32_t *src = _sidata, *dst;
    for (dst = _sdata; dst < _edata; ++dst) {
        *dst = *src++;
    }
    for (dst = _sbss; dst < _ebss; ++dst) {
        *dst = 0;
    }
    SCB_CPACR |= 0xFu << 20;    /* full access to CP10/CP11: the FPU (single, or single and double) */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    board_exit(main());
}

/* Initial stack pointer, then the 15 Cortex-M system exception handlers. */
__attribute__((section(".isr_vector"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)_estack, Reset_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,   /* NMI..Usage */
    0, 0, 0, 0,
    Fault_Handler, Fault_Handler, 0, Fault_Handler, Fault_Handler,              /* SVC..SysTick */
};
