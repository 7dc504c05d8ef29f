# Build the ftsmc controller bundle (written by `ftsmc export`; see README.md).
#
#   make host       host build (gcc) of $(MAIN)        -> $(BUILD)/host/ftsmc_example
#   make arm        Cortex-M4F firmware, hard float    -> $(BUILD)/arm/ftsmc_example.elf
#   make run-host   run the host build
#   make run-qemu   run the firmware in QEMU (mps2-an386, semihosting console)
#   make size       text/data/bss of the firmware and of each object
#
# Variables: MAIN=program.c  BUILD=folder  OPT=-O2  EXTRA_CFLAGS=-Werror  HOST_CC  ARM_PREFIX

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
ARM_ARCH = -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
ARM_CFLAGS = $(CFLAGS) $(ARM_ARCH) -ffunction-sections -fdata-sections
ARM_LDFLAGS = $(ARM_ARCH) -T board/mps2_an386.ld -nostartfiles --specs=nano.specs -Wl,--gc-sections

SRC = $(wildcard src/*.c)
HDR = include/ftsmc.h board/board.h $(wildcard src/*.h)
ARM_OBJ = $(patsubst src/%.c,$(BUILD)/arm/%.o,$(SRC)) $(BUILD)/arm/board_mps2_an386.o $(BUILD)/arm/main.o

.PHONY: all host arm run-host run-qemu size clean
all: host arm

host: $(BUILD)/host/ftsmc_example
$(BUILD)/host/ftsmc_example: $(SRC) board/board_host.c $(MAIN) $(HDR)
	@mkdir -p $(@D)
	$(HOST_CC) $(CFLAGS) -o $@ $(SRC) board/board_host.c $(MAIN) -lm

arm: $(BUILD)/arm/ftsmc_example.elf
$(BUILD)/arm/ftsmc_example.elf: $(ARM_OBJ) board/mps2_an386.ld
	$(ARM_CC) $(ARM_LDFLAGS) -o $@ $(ARM_OBJ) -lm
$(BUILD)/arm/%.o: src/%.c $(HDR)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $<
$(BUILD)/arm/board_mps2_an386.o: board/board_mps2_an386.c board/board.h
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $<
$(BUILD)/arm/main.o: $(MAIN) $(HDR)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -c -o $@ $(MAIN)

run-host: host
	$(BUILD)/host/ftsmc_example

run-qemu: arm
	$(QEMU) -M mps2-an386 -nographic -semihosting-config enable=on,target=native \
	    -kernel $(BUILD)/arm/ftsmc_example.elf

size: arm
	$(ARM_SIZE) $(BUILD)/arm/ftsmc_example.elf $(ARM_OBJ)

clean:
	rm -rf $(BUILD)
