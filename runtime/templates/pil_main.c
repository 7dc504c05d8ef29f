/* pil_main.c: the program `ftsmc pil` runs (from runtime/templates/pil_main.c): the bundle's
 * controller, driven one control period per exchange by the host, which steps the plant.
 *
 * Frames (little-endian; checksum: Adler-32 of every byte before it; see docs/pil.md):
 *   host -> firmware  u32 magic "FPQ1", u32 kind, u32 seq, u32 nbytes, payload, u32 checksum
 *   firmware -> host  u32 magic "FPR1", u32 kind, u32 seq, i32 rc, u32 aux, u32 nbytes, payload, u32 checksum
 *   kind 1 INIT  payload q0, dq0                  -> rc of ftsmc_init, aux = ftsmc_bad_param + 1
 *   kind 2 STEP  payload q, [dq], qd, dqd, ddqd   -> rc of ftsmc_step, payload tau, s, d_hat, v, x
 *                (dq only when FTSMC_READS_VELOCITY: a bundle that estimates q' reads q alone;
 *                v: the velocity the step used, the dq sent or the step's own estimate)
 *   kind 3 END   no payload                       -> aux = stack high-water mark (bytes), then exit
 * Reals are ftsmc_real (the bundle's precision). A malformed frame is answered with rc = -1 and
 * ends the program. */
#include <string.h>

#include "board.h"
#include "ftsmc.h"
#include "pil.h"

#ifndef FTSMC_READS_VELOCITY
#define FTSMC_READS_VELOCITY 1      /* a bundle without the define reads q and dq */
#endif

#define PIL_MAGIC_Q 0x31515046UL     /* "FPQ1" */
#define PIL_MAGIC_R 0x31525046UL     /* "FPR1" */
#define PIL_INIT 1UL
#define PIL_STEP 2UL
#define PIL_END 3UL
#define PIL_ERR_FRAME (-1)
#define NIN (FTSMC_NQ * (4 + FTSMC_READS_VELOCITY))
#define NOUT (4 * FTSMC_NQ + FTSMC_NX)
#define REAL_BYTES(n) ((unsigned long)(n) * (unsigned long)sizeof(ftsmc_real))

typedef unsigned long u32;           /* at least 32 bits; frames hold exactly 4 bytes */

static ftsmc_t ctrl;
static const ftsmc_real params[FTSMC_NPARAMS] = FTSMC_DEFAULT_PARAMS;
static unsigned char buf[24 + (NIN > NOUT ? NIN : NOUT) * sizeof(ftsmc_real) + 4];
static ftsmc_real in[NIN], out[NOUT > 0 ? NOUT : 1];

/* Adler-32 (RFC 1950) of n bytes: the sums are reduced every 5552 bytes, before they overflow. */
static u32 adler32(const unsigned char *p, unsigned long n)
{
    u32 a = 1, b = 0;
    while (n > 0) {
        unsigned long k = n < 5552 ? n : 5552;
        n -= k;
        while (k-- > 0) {
            a += *p++;
            b += a;
        }
        a %= 65521UL;
        b %= 65521UL;
    }
    return (b << 16 | a) & 0xFFFFFFFFUL;
}

static u32 get32(const unsigned char *p)
{
    return (u32)p[0] | (u32)p[1] << 8 | (u32)p[2] << 16 | (u32)p[3] << 24;
}

static void put32(unsigned char *p, u32 v)
{
    p[0] = (unsigned char)(v & 0xFF);
    p[1] = (unsigned char)(v >> 8 & 0xFF);
    p[2] = (unsigned char)(v >> 16 & 0xFF);
    p[3] = (unsigned char)(v >> 24 & 0xFF);
}

static int reply(u32 kind, u32 seq, int rc, u32 aux, const ftsmc_real *v, unsigned long n)
{
    unsigned long nb = REAL_BYTES(n);
    put32(buf, PIL_MAGIC_R);
    put32(buf + 4, kind);
    put32(buf + 8, seq);
    put32(buf + 12, (u32)rc & 0xFFFFFFFFUL);
    put32(buf + 16, aux);
    put32(buf + 20, nb);
    if (nb > 0) {
        memcpy(buf + 24, v, nb);
    }
    put32(buf + 24 + nb, adler32(buf, 24 + nb));
    return pil_write(buf, 28 + nb);
}

/* Reads one request; returns its kind, or 0 for a malformed one (seq is set when readable). */
static u32 request(u32 *seq)
{
    u32 kind, nb, want;
    *seq = 0;
    if (pil_read(buf, 16) != 0 || get32(buf) != PIL_MAGIC_Q) {
        return 0;
    }
    kind = get32(buf + 4);
    *seq = get32(buf + 8);
    nb = get32(buf + 12);
    want = kind == PIL_INIT ? REAL_BYTES(2 * FTSMC_NQ) : kind == PIL_STEP ? REAL_BYTES(NIN) : 0;
    if ((kind != PIL_INIT && kind != PIL_STEP && kind != PIL_END) || nb != want ||
        pil_read(buf + 16, nb + 4) != 0 || get32(buf + 16 + nb) != adler32(buf, 16 + nb)) {
        return 0;
    }
    if (nb > 0) {
        memcpy(in, buf + 16, nb);
    }
    return kind;
}

int main(void)
{
    u32 kind, seq;
    int rc;
    pil_stack_paint();
    if (pil_open() != 0) {
        board_puts("pil: cannot open pil.in / pil.out\n");
        return 1;
    }
    for (;;) {
        kind = request(&seq);
        if (kind == PIL_INIT) {
            rc = ftsmc_init(&ctrl, params, in, in + FTSMC_NQ);
            if (reply(kind, seq, rc, (u32)(ftsmc_bad_param(&ctrl) + 1), out, 0) != 0) {
                return 1;
            }
        } else if (kind == PIL_STEP) {
            const ftsmc_real *q = in, *qd = in + FTSMC_NQ * (1 + FTSMC_READS_VELOCITY);
#if FTSMC_READS_VELOCITY
            const ftsmc_real *dq = in + FTSMC_NQ;
#else
            const ftsmc_real *dq = 0;   /* the step estimates dq from q (ftsmc.h): none is sent */
#endif
            rc = ftsmc_step(&ctrl, q, dq, qd, qd + FTSMC_NQ, qd + 2 * FTSMC_NQ, out);
            memcpy(out + FTSMC_NQ, ftsmc_last_s(&ctrl), REAL_BYTES(FTSMC_NQ));
            memcpy(out + 2 * FTSMC_NQ, ftsmc_last_d_hat(&ctrl), REAL_BYTES(FTSMC_NQ));
#if FTSMC_READS_VELOCITY
            memcpy(out + 3 * FTSMC_NQ, dq, REAL_BYTES(FTSMC_NQ));
#else
            memcpy(out + 3 * FTSMC_NQ, ctrl.v, REAL_BYTES(FTSMC_NQ));   /* the estimate this step used */
#endif
            memcpy(out + 4 * FTSMC_NQ, ctrl.x, REAL_BYTES(FTSMC_NX));
            if (reply(kind, seq, rc, 0, out, NOUT) != 0) {
                return 1;
            }
        } else if (kind == PIL_END) {
            return reply(kind, seq, 0, (u32)pil_stack_used(), out, 0) != 0;
        } else {
            (void)reply(0, seq, PIL_ERR_FRAME, 0, out, 0);
            return 1;
        }
    }
}
