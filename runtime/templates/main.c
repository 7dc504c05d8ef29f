/* example/main.c: how to call the controller (from runtime/templates/main.c).
 *
 * Initialises the controller with the default parameters at q0 = [0.25, 2.1], dq0 = 0 (case 1
 * of the default scenario), then runs 5 samples against the reference qd = [sin t, cos t]
 * frozen at t = 0, with the arm held still, and prints tau. A real loop would read the encoders
 * every h seconds instead. Prints with board_puts only (no printf: no heap in the firmware). */
#include "board.h"
#include "ftsmc.h"

/* v with 4 decimals into buf (at least 24 chars); |v| < 1e9 */
static void format_fixed(char *buf, ftsmc_real v)
{
    char digits[16];
    unsigned long scaled;
    int n = 0, k = 0;
    if (v < 0) {
        buf[n++] = '-';
        v = -v;
    }
    scaled = (unsigned long)(v * (ftsmc_real)10000 + (ftsmc_real)0.5);
    do {
        digits[k++] = (char)('0' + (int)(scaled % 10));
        scaled /= 10;
        if (k == 4) {
            digits[k++] = '.';
        }
    } while (scaled > 0 || k <= 5);
    while (k > 0) {
        buf[n++] = digits[--k];
    }
    buf[n] = '\0';
}

int main(void)
{
    static ftsmc_t ctrl;   /* static: the work arrays live in .bss, not on the stack */
    static const ftsmc_real params[FTSMC_NPARAMS] = FTSMC_DEFAULT_PARAMS;
    const ftsmc_real q[FTSMC_NQ] = {(ftsmc_real)0.25, (ftsmc_real)2.1}, dq[FTSMC_NQ] = {0, 0};
    const ftsmc_real qd[FTSMC_NQ] = {0, 1}, dqd[FTSMC_NQ] = {1, 0}, ddqd[FTSMC_NQ] = {0, -1};
    ftsmc_real tau[FTSMC_NQ];
    char buf[32];
    int i, j;

    if (ftsmc_init(&ctrl, params, q, dq) != FTSMC_INIT_OK) {
        board_puts("ftsmc_init refused the parameters or the initial state\n");
        return 1;
    }
    board_puts("ftsmc example: controller " FTSMC_CONTROLLER " (" FTSMC_MODEL ")\n");
    for (i = 0; i < 5; ++i) {
        if (ftsmc_step(&ctrl, q, dq, qd, dqd, ddqd, tau) != FTSMC_OK) {
            board_puts("ftsmc_step failed\n");
            return 1;
        }
        board_puts("tau =");
        for (j = 0; j < FTSMC_NQ; ++j) {
            format_fixed(buf, tau[j]);
            board_puts(" ");
            board_puts(buf);
        }
        board_puts(" N m\n");
    }
    return 0;
}
