"""The firmware of a PIL run: the bundle exactly as ``ftsmc export`` renders it plus the PIL
board (``board/pil.h``, ``board/board_pil.c``) and program (``pil/pil_main.c``); its Cortex-M
build and its host build by the bundle's own Makefile; the QEMU command line with the
instruction-counting TCG plugin (runtime/csrc/pil_icount.c, built with the host gcc).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from importlib import resources
from pathlib import Path

from .. import build, export
from ..bench import firmware as fb
from ..scenario import Scenario

PIL_FILES = {"pil.h": "board/pil.h", "board_pil.c": "board/board_pil.c", "pil_main.c": "pil/pil_main.c"}
MAIN, EXTRA_SRC = "pil/pil_main.c", "board/board_pil.c"
# core -> (QEMU machine, default clock MHz, highest clock of a shipping part of that core, MHz)
CORES = {"m4f": (fb.CORES["m4f"], 168.0, 300.0), "m7": (fb.CORES["m7"], 480.0, 1000.0)}
NAMES = {"m4f": "Cortex-M4F", "m7": "Cortex-M7"}


def check_core(core: str, clock_mhz: float | None) -> float:
    """The core's clock (MHz): ``clock_mhz`` if given and plausible for the core, else its default."""
    if core not in CORES:
        raise ValueError(f"--core must be m4f or m7 (got {core!r})")
    _, default, top = CORES[core]
    if clock_mhz is None:
        return default
    if not 0 < clock_mhz <= top:
        raise ValueError(f"--clock-mhz must be in (0, {top:g}] for the {NAMES[core]} (got {clock_mhz:g})")
    return float(clock_mhz)


def bundle_files(scen: Scenario, controller: str, precision: str, bake: bool, say=None) -> dict[str, str]:
    """The bundle's files (runtime.export.bundle_files) and the PIL board and program."""
    files = export.bundle_files(scen, controller, precision, bake, say)
    templates = resources.files("ftsmc.runtime") / "templates"
    files.update({rel: (templates / name).read_text() for name, rel in PIL_FILES.items()})
    return files


def reads_velocity(header: str) -> bool:
    """Whether the bundle's ftsmc.h reads q' (``FTSMC_READS_VELOCITY``, 1 when absent)."""
    m = re.search(r"^#define FTSMC_READS_VELOCITY (\d)", header, re.M)
    return m is None or m.group(1) == "1"


def _make(bundle: Path, target: str, out: Path, core: str = "m4f") -> None:
    try:
        fb.make(bundle, target, Path(MAIN), str(out), "-Werror", core, EXTRA_SRC)
    except RuntimeError as e:
        detail = next((ln.strip() for ln in str(e).splitlines() if re.search(r"\berror:", ln)), "")
        raise build.BuildError(f"the bundle failed to build (make {target} CORE={core}){': ' + detail if detail else ''}") from None


def require_tools() -> None:
    """Every program a PIL run needs, before any work (one line naming the missing ones)."""
    if shutil.which("qemu-system-arm") is None:
        raise build.BuildError("ftsmc pil needs qemu-system-arm on PATH (apt-get install qemu-system-arm)")
    missing = [t for t in ("make", "arm-none-eabi-gcc", "arm-none-eabi-objdump", "arm-none-eabi-size", "arm-none-eabi-nm")
               if shutil.which(t) is None]
    if missing:
        raise build.BuildError(f"ftsmc pil needs {', '.join(missing)} on PATH (apt-get install make gcc-arm-none-eabi "
                               f"libnewlib-arm-none-eabi)")
    build.compiler()


def build_arm(bundle: Path, work: Path, core: str) -> Path:
    """The firmware ELF for ``core`` (the Makefile's arm target, -Werror)."""
    _make(bundle, "arm", work / f"arm-{core}", core)
    return fb.arm_elf(bundle, str(work / f"arm-{core}"))


def build_host(bundle: Path, work: Path) -> Path:
    """The host build of the same sources (the host C loop of the equivalence)."""
    build.compiler()
    _make(bundle, "host", work / "host")
    return fb.host_exe(bundle, str(work / "host"))


def sizes(elf: Path) -> dict[str, int]:
    """flash = text + data (the load image), ram = data + bss (static RAM, the stack apart)."""
    text, data, bss = fb.size_berkeley(elf)
    return {"text": text, "data": data, "bss": bss, "flash_bytes": text + data, "ram_bytes": data + bss}


def step_bounds(elf: Path) -> tuple[int, int]:
    """(first instruction of ftsmc_step, the instruction after its one call): what the plugin
    counts between."""
    start = fb.symbols(elf).get("ftsmc_step", -1)
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)], capture_output=True,
                         text=True, check=True).stdout
    calls = [int(m.group(1), 16) for m in re.finditer(r"^\s*([0-9a-f]+):\s+bl\s+[0-9a-f]+ <ftsmc_step>", dis, re.M)]
    if start < 0 or len(calls) != 1:
        raise build.BuildError(f"{elf.name}: expected one call of ftsmc_step (found {len(calls)})")
    return start, calls[0] + 4          # BL is a 32-bit Thumb-2 instruction


def plugin() -> Path:
    """The instruction-counting TCG plugin (cached shared library)."""
    src = Path(str(resources.files("ftsmc.runtime") / "csrc" / "pil_icount.c"))
    return build.build_shared([src], tag="pil_icount")


def qemu_command(core: str, elf: Path, counts: Path) -> list[str]:
    """qemu-system-arm on the core's board, semihosting on, the counting plugin loaded."""
    start, end = step_bounds(elf)
    return fb.qemu(core) + ["-kernel", str(elf), "-plugin",
                            f"{plugin()},start={start:#x},end={end:#x},out={counts}"]
