"""The hardware target: the exported library built for a Cortex-M7 with a double-precision FPU
(Debian's ``gcc-arm-none-eabi``), and its flash, static RAM, workspace and stack
(docs/flight-code.md §4)."""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from ..base.errors import LibraryError
from .export import HEADER, SOURCE

ARM_CC = "arm-none-eabi-gcc"
#: The Cortex-M7 with the double-precision FPU (fpv5-d16), hard-float ABI, Thumb-2.
ARM_FLAGS = ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb", "-O2",
             "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


@dataclass(frozen=True)
class TargetSize:
    """What the library costs on the target [bytes]: ``flash`` (code and constants: text),
    ``static_ram`` (data + bss of the library itself), ``workspace`` (sizeof the caller's
    workspace), ``stack_step`` (the frames of step -> eval -> the generated body) and
    ``stack_init`` (init + set_params + default_params + reset, an upper bound: each frame
    counted as if none were inlined), from -fstack-usage."""

    flash: int
    static_ram: int
    workspace: int
    stack_step: int
    stack_init: int


def have_arm_compiler() -> bool:
    """Whether ``arm-none-eabi-gcc`` is on PATH."""
    return shutil.which(ARM_CC) is not None and shutil.which("arm-none-eabi-size") is not None


def _run(cmd) -> str:
    r = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise LibraryError(f"{' '.join(map(str, cmd))} failed: {r.stderr.strip()[:2000]}")
    return r.stdout


def _size(obj: Path) -> tuple[int, int, int]:
    row = _run(["arm-none-eabi-size", obj]).split("\n")[1].split()
    return int(row[0]), int(row[1]), int(row[2])


def arm_size(folder, prefix: str) -> TargetSize:
    """Build ``folder``'s ``hssv_controller.c`` for the Cortex-M7 and measure it."""
    out = Path(folder)
    obj = out / "cortex_m7.o"
    _run([ARM_CC, *ARM_FLAGS, "-fstack-usage", "-c", out / SOURCE, "-o", obj])
    text, data, bss = _size(obj)
    frames = {}
    for line in (out / "cortex_m7.su").read_text().splitlines():
        where, nbytes, _ = line.split("\t")
        name = where.rsplit(":", 1)[-1].split(".")[0]      # f.constprop, f.part.0: f
        frames[name] = max(frames.get(name, 0), int(nbytes))
    # step calls eval, which calls the generated body (a static casadi_f<i>); finite, also
    # nothing recursive: the deepest chain is their sum
    body = max((v for k, v in frames.items() if k.startswith(f"{prefix}cg_f")), default=0)
    stack = frames.get(f"{prefix}step", 0) + frames.get(f"{prefix}eval", 0) + body
    init = sum(frames.get(f"{prefix}{n}", 0)
               for n in ("init", "set_params", "default_params", "reset"))
    probe = out / "workspace_probe.c"
    probe.write_text(f'#include "{HEADER}"\nchar {prefix}probe[sizeof({prefix}workspace)];\n')
    pobj = out / "workspace_probe.o"
    _run([ARM_CC, *ARM_FLAGS, "-fno-common", "-I", out, "-c", probe, "-o", pobj])
    _, pdata, pbss = _size(pobj)
    return TargetSize(text, data + bss, pdata + pbss, stack, init)
