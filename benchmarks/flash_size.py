"""Flash and RAM of the C export on a Cortex-M4 (the board class of the thesis robot's
controller), measured with the GNU Arm toolchain on the generated files.

For each model and each function set -- the apex-time AAS controller (``AAS_FUNCTIONS``)
and the 'exact' controller on board (``EXACT_FUNCTIONS``: exact map, apex estimate, exact
deadbeat, exact-map update, the whole step) -- it generates the export, compiles both C
files with

    arm-none-eabi-gcc -std=c99 -Os -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
                      -ffunction-sections -fdata-sections -c

and prints ``arm-none-eabi-size`` (text = flash code + constants, data = initialised RAM
(also stored in flash), bss = zeroed RAM) per file and in total. The M4's FPU is single
precision: the generated code computes in double, so the toolchain's software double
routines (libgcc, a few kB, linked once) come on top; ``--link`` links the whole step into
one image with ``--gc-sections`` to count them too.

Run: ``python benchmarks/flash_size.py [--model slip|tdslip|both] [--link]``. Needs
``arm-none-eabi-gcc`` (Debian: ``apt-get install gcc-arm-none-eabi``); without it the script
says so and exits 0.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from slipcas.codegen import AAS_FUNCTIONS, generate
from slipcas.codegen.spec import EXACT_FUNCTIONS
from slipcas.models.registry import model_from_name, model_names

CFLAGS = ["-std=c99", "-Os", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
          "-ffunction-sections", "-fdata-sections"]
SETS = {"aas controller": AAS_FUNCTIONS, "exact controller": EXACT_FUNCTIONS}


def _size(objects: list[Path]) -> list[tuple[str, int, int, int]]:
    out = subprocess.run(["arm-none-eabi-size", *map(str, objects)], capture_output=True, text=True,
                         check=True).stdout.splitlines()[1:]
    rows = []
    for line in out:
        text, data, bss, *_rest, name = line.split()
        rows.append((Path(name).name, int(text), int(data), int(bss)))
    return rows


def _link(folder: Path, objects: list[Path], prefix: str, functions) -> tuple[int, int, int]:
    """One image: an empty main, the exported functions kept (``-u``), --gc-sections."""
    main = folder / "m4_main.c"
    main.write_text(f'#include "{prefix}.h"\nint main(void) {{ return 0; }}\n')
    obj = folder / "m4_main.o"
    subprocess.run(["arm-none-eabi-gcc", *CFLAGS, "-I", str(folder), "-c", str(main), "-o", str(obj)],
                   check=True)
    elf = folder / "m4.elf"
    subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
                    "--specs=nosys.specs", "-Wl,--gc-sections",
                    *[f"-Wl,-u,{prefix}_{key}_eval" for key in functions], str(obj),
                    *map(str, objects), "-lm", "-o", str(elf)], check=True, capture_output=True)
    _, text, data, bss = _size([elf])[0]
    return text, data, bss


def run_model(name: str, link: bool, work: Path) -> None:
    model = model_from_name(name)
    for label, functions in SETS.items():
        out = work / f"{name}_{label.split()[0]}"
        generate(model, out, functions=functions, example=False)
        prefix = f"slipcas_{name}"
        objects = []
        for src in (out / f"{prefix}.c", out / f"{prefix}_casadi.c"):
            obj = src.with_suffix(".m4.o")
            subprocess.run(["arm-none-eabi-gcc", *CFLAGS, "-I", str(out), "-c", str(src), "-o", str(obj)],
                           check=True)
            objects.append(obj)
        rows = _size(objects)
        print(f"\n== {name}, {label}: {', '.join(functions)}")
        print(f"{'object':<34}{'text (B)':>12}{'data (B)':>10}{'bss (B)':>10}")
        for obj, text, data, bss in rows:
            print(f"{obj:<34}{text:>12}{data:>10}{bss:>10}")
        t, d, b = (sum(r[i] for r in rows) for i in (1, 2, 3))
        print(f"{'total (objects)':<34}{t:>12}{d:>10}{b:>10}   flash = text + data = {(t + d) / 1024:.0f} kB, "
              f"RAM = data + bss = {(d + b) / 1024:.1f} kB")
        if link:
            t, d, b = _link(out, objects, prefix, functions)
            print(f"{'linked image (--gc-sections)':<34}{t:>12}{d:>10}{b:>10}   flash = {(t + d) / 1024:.0f} kB "
                  "(newlib startup, libm and the soft double routines included)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=model_names() + ("both",), default="both")
    ap.add_argument("--link", action="store_true", help="also link each set into one image (--gc-sections)")
    args = ap.parse_args()
    if shutil.which("arm-none-eabi-gcc") is None:
        print("arm-none-eabi-gcc not found (Debian: apt-get install gcc-arm-none-eabi): no Cortex-M4 sizes")
        return 0
    names = ["slip", "tdslip"] if args.model == "both" else [args.model]
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            run_model(name, args.link, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
