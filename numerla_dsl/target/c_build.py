"""Building generated C and calling it from Python (ctypes): for the differential tests, the
benchmark and anyone who wants to check the C they ship against the Python compiled function.

`build(csource, folder, cc)` writes `<prefix>.h` / `<prefix>.c` and compiles them as a shared
library with the strict flags the target promises to pass (`STRICT_FLAGS`); `CLibrary.decide_batch`
runs `<prefix>_decide_batch` on an (N, n_mode_vars) float64 array and returns the decisions as a
numpy structured array laid out like `<prefix>_decision`.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

from numerla_dsl.target.c import CSource

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


class CompilerMissing(RuntimeError):
    """No C compiler on PATH."""


def compilers() -> list[str]:
    """The C compilers on PATH among gcc and clang."""
    return [cc for cc in ("gcc", "clang") if shutil.which(cc)]


def write(csource: CSource, folder: str | Path) -> tuple[Path, Path]:
    """Write `<prefix>.h` and `<prefix>.c` into `folder` (atomically); returns their paths."""
    from numerla_dsl.atomic_write import atomic_write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    h, c = folder / f"{csource.prefix}.h", folder / f"{csource.prefix}.c"
    atomic_write_text(h, csource.header)
    atomic_write_text(c, csource.source)
    return h, c


def build(csource: CSource, folder: str | Path, cc: str = "gcc", opt: str = "-O2") -> Path:
    """Compile the generated files into `folder/lib<prefix>-<cc>.so`; CalledProcessError (with the
    compiler's messages) if they do not compile cleanly under `STRICT_FLAGS`."""
    if shutil.which(cc) is None:
        raise CompilerMissing(f"{cc} is not installed (apt-get install {cc}); it is needed to build the generated C")
    _, c = write(csource, folder)
    lib = Path(folder) / f"lib{csource.prefix}-{cc}.so"
    cmd = [cc, *STRICT_FLAGS, opt, "-shared", "-fPIC", str(c), "-o", str(lib)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, cmd, proc.stdout, proc.stderr)
    return lib


class CLibrary:
    """A built library of generated C, called through ctypes."""

    def __init__(self, path: str | Path, csource: CSource):
        self.lib = ctypes.CDLL(str(path))
        self.csource = csource
        p = csource.prefix
        size = ctypes.c_size_t.in_dll(self.lib, f"{p}_decision_size").value
        if size != csource.decision_dtype.itemsize:
            raise RuntimeError(f"{p}_decision is {size} bytes in C but {csource.decision_dtype.itemsize} in numpy")
        self._batch = getattr(self.lib, f"{p}_decide_batch")
        self._batch.restype = None
        self._batch.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]

    def decide_batch(self, modes: np.ndarray) -> np.ndarray:
        X = np.ascontiguousarray(modes, dtype=np.float64)
        out = np.zeros(X.shape[0], dtype=self.csource.decision_dtype)
        self._batch(X.ctypes.data, X.shape[0], out.ctypes.data)
        return out
