/* pil_icount.c: a QEMU TCG plugin (QEMU >= 4.2, plugin API version 1) counting the guest
 * instructions of each call of the firmware's ftsmc_step, for `ftsmc pil`
 * (runtime/pil/firmware.py builds it with the host gcc; hand-written, not generated).
 *
 *   qemu-system-arm ... -plugin pil_icount.so,start=0xADDR,end=0xADDR,out=FILE
 *
 * Every executed instruction adds one to a counter (an inline add, exact: not a translation-block
 * estimate). start is ftsmc_step's first instruction, end the instruction after the one call of
 * it; each time end executes after start, the instructions in between (start inclusive, end
 * exclusive: everything ftsmc_step calls) are written to FILE as one decimal line. QEMU ships no
 * plugin header on Debian: the few declarations below are the documented API of qemu-plugin.h. */
#include <inttypes.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*tb_trans_cb)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*vcpu_udata_cb)(unsigned int vcpu_index, void *userdata);
typedef void (*udata_cb)(qemu_plugin_id_t id, void *userdata);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, tb_trans_cb cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op,
                                                void *ptr, uint64_t imm);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn, vcpu_udata_cb cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, udata_cb cb, void *userdata);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

static uint64_t executed, begun, start_pc, end_pc;
static int inside;
static FILE *out;

static void on_start(unsigned int vcpu, void *u)
{
    (void)vcpu;
    (void)u;
    begun = executed;
    inside = 1;
}

static void on_end(unsigned int vcpu, void *u)
{
    (void)vcpu;
    (void)u;
    if (inside) {
        fprintf(out, "%" PRIu64 "\n", executed - begun);
        inside = 0;
    }
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    size_t i, n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        /* callbacks before the count of their own instruction: both ends see the same offset */
        if (pc == start_pc) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_start, QEMU_PLUGIN_CB_NO_REGS, 0);
        }
        if (pc == end_pc) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, QEMU_PLUGIN_CB_NO_REGS, 0);
        }
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &executed, 1);
    }
}

static void at_exit_cb(qemu_plugin_id_t id, void *u)
{
    (void)id;
    (void)u;
    if (out) {
        fclose(out);
        out = 0;
    }
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                                               int argc, char **argv)
{
    int i;
    const char *path = 0;
    (void)info;
    for (i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "start=", 6) == 0) {
            start_pc = strtoull(argv[i] + 6, 0, 0);
        } else if (strncmp(argv[i], "end=", 4) == 0) {
            end_pc = strtoull(argv[i] + 4, 0, 0);
        } else if (strncmp(argv[i], "out=", 4) == 0) {
            path = argv[i] + 4;
        } else {
            fprintf(stderr, "pil_icount: unknown argument %s\n", argv[i]);
            return -1;
        }
    }
    if (!start_pc || !end_pc || !path || !(out = fopen(path, "w"))) {
        fprintf(stderr, "pil_icount: needs start=, end= and a writable out=\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, at_exit_cb, 0);
    return 0;
}
