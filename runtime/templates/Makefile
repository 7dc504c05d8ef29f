# Build the ftsmc controller bundle (written by `ftsmc export`; see README.md).
#
#   make host       host build (gcc) of $(MAIN)        -> $(BUILD)/host/ftsmc_example
#   make arm        firmware for CORE, hard float      -> $(BUILD)/arm/ftsmc_example.elf
#   make run-host   run the host build
#   make run-qemu   run the firmware in QEMU (CORE's board, semihosting console)
#   make size       text/data/bss of the firmware and of each object
#
# CORE=m4f (default): Cortex-M4F, single-precision FPU (fpv4-sp-d16), QEMU board mps2-an386.
# CORE=m7:            Cortex-M7, double-precision FPU (fpv5-d16), QEMU board mps2-an500.
# Variables: MAIN=program.c  BUILD=folder  CORE=m4f|m7  OPT=-O2  EXTRA_CFLAGS=-Werror  HOST_CC  ARM_PREFIX
#            EXTRA_SRC=more.c (more sources for both builds, e.g. `ftsmc pil`'s board/board_pil.c)

MAIN ?= example/main.c
BUILD ?= build
OPT ?= -O2
HOST_CC ?= gcc
ARM_PREFIX ?= arm-none-eabi-
ARM_CC = $(ARM_PREFIX)gcc
ARM_SIZE = $(ARM_PREFIX)size
QEMU ?= qemu-system-arm

WARN = -std=c99 -Wall -Wextra -pedantic -Wdouble-promotion -Wfloat-conversion
CFLAGS = $(WARN) $(OPT) -Iinclude -Isrc -Iboard $(EXTRA_CFLAGS)
CORE ?= m4f
ifeq ($(CORE),m7)
ARM_ARCH = -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard
BOARD = mps2_an500
else ifeq ($(CORE),m4f)
ARM_ARCH = -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
BOARD = mps2_an386
else
$(error CORE must be m4f or m7 (got $(CORE)))
endif
ARM_CFLAGS = $(CFLAGS) $(ARM_ARCH) -ffunction-sections -fdata-sections
ARM_LDFLAGS = $(ARM_ARCH) -T board/mps2.ld -nostartfiles --specs=nano.specs -Wl,--gc-sections

SRC = $(wildcard src/*.c)
EXTRA_SRC ?=
HDR = include/ftsmc.h $(wildcard board/*.h) $(wildcard src/*.h)
ARM_OBJ = $(patsubst src/%.c,$(BUILD)/arm/%.o,$(SRC)) $(BUILD)/arm/board_mps2.o $(BUILD)/arm/main.o \
    $(patsubst %.c,$(BUILD)/arm/extra/%.o,$(EXTRA_SRC))

.PHONY: all host arm run-host run-qemu size clean
all: host arm

host: $(BUILD)/host/ftsmc_example
$(BUILD)/host/ftsmc_example: $(SRC) board/board_host.c $(EXTRA_SRC) $(MAIN) $(HDR)
	@mkdir -p $(@D)
	$(HOST_CC) $(CFLAGS) -o $@ $(SRC) board/board_host.c $(EXTRA_SRC) $(MAIN) -lm

arm: $(BUILD)/arm/ftsmc_example.elf
$(BUILD)/arm/ftsmc_example.elf: $(ARM_OBJ) board/mps2.ld
	$(ARM_CC) $(ARM_LDFLAGS) -o $@ $(ARM_OBJ) -lm
$(BUILD)/arm/%.o: src/%.c $(HDR)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $<
$(BUILD)/arm/board_mps2.o: board/board_mps2.c board/board.h
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $<
$(BUILD)/arm/main.o: $(MAIN) $(HDR)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $(MAIN)
$(BUILD)/arm/extra/%.o: %.c $(HDR)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $<

run-host: host
	$(BUILD)/host/ftsmc_example

run-qemu: arm
	$(QEMU) -M $(subst _,-,$(BOARD)) -nographic -semihosting-config enable=on,target=native \
	    -kernel $(BUILD)/arm/ftsmc_example.elf

size: arm
	$(ARM_SIZE) $(BUILD)/arm/ftsmc_example.elf $(ARM_OBJ)

clean:
	rm -rf $(BUILD)
