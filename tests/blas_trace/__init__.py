"""Count the calls a run makes into BLAS and LAPACK, wherever they come from.

numpy, scipy and numba (through ``scipy.linalg.cython_blas``) all reach OpenBLAS through the dynamic
symbols of the OpenBLAS libraries numpy and scipy ship (``numpy.libs/libscipy_openblas64_*.so``,
``scipy.libs/libscipy_openblas*.so``). ``build_tracer`` compiles a small shared library that defines
every one of those symbols that a numpy or scipy extension imports, each as a trampoline that counts
the call and jumps to the real function (resolved at its first call from the library that defines
it). Loaded with ``LD_PRELOAD``, it interposes on every BLAS/LAPACK call of the process, including
the tiny ones (a 3x3 ``@``) whose bits move with OpenBLAS's kernel choice
(``OPENBLAS_CORETYPE``), and so finds them on any x86_64 Linux machine, whatever its CPU, where a
comparison of results finds only what this CPU's kernels happen to round differently.

``calls()`` (inside the traced process) returns {symbol: count}. x86_64 Linux only (the trampolines
are x86_64 assembly); ``available()`` says whether this machine can build and load it.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

ENV_LIBRARY = "COSIM_BLAS_TRACER"
"""Set to the tracer's path in a traced process (with LD_PRELOAD), so that ``calls()`` finds it."""


def _package_folders() -> dict[str, Path]:
    """{package: its folder} of the installed numpy and scipy."""
    folders = {}
    for package in ("numpy", "scipy"):
        spec = importlib.util.find_spec(package)
        if spec is not None and spec.origin is not None:
            folders[package] = Path(spec.origin).parent
    return folders


def openblas_libraries() -> list[Path]:
    """The OpenBLAS shared libraries of the running environment's numpy and scipy (their wheels ship
    them in ``numpy.libs/``, ``scipy.libs/`` beside the package)."""
    libraries = []
    for package, folder in _package_folders().items():
        shipped = folder.parent / f"{package}.libs"
        libraries += sorted(shipped.glob("libscipy_openblas*.so*")) + sorted(shipped.glob("libopenblas*.so*"))
    return libraries


def _dynamic_symbols(path: Path, kind: str) -> set[str]:
    """The dynamic symbols of ``path``: defined ("T") or undefined ("U")."""
    flags = ["--defined-only"] if kind == "T" else ["--undefined-only"]
    text = subprocess.run(["nm", "-D", *flags, str(path)], capture_output=True, text=True, check=True).stdout
    rows = [line.split() for line in text.splitlines()]
    return {row[-1].split("@")[0] for row in rows if len(row) >= 2 and row[-2] in {"T", "t", "U", "u"}}


def imported_symbols(libraries: list[Path]) -> dict[str, Path]:
    """{symbol: library} for every symbol of ``libraries`` that an extension module of numpy or scipy
    imports: what a Python program can reach."""
    defined = {lib: _dynamic_symbols(lib, "T") for lib in libraries}
    imported: set[str] = set()
    for folder in _package_folders().values():
        for extension in folder.rglob("*.so"):
            imported |= _dynamic_symbols(extension, "U")
    symbols = {}
    for lib, names in defined.items():
        for name in sorted(names & imported):
            symbols.setdefault(name, lib)
    return symbols


def _trampoline_source(symbols: dict[str, Path]) -> str:
    """C with one x86_64 trampoline per symbol: count the call, resolve the real function once
    (saving the argument registers), jump to it with the caller's stack untouched."""
    names = list(symbols)
    lines = [
        "#define _GNU_SOURCE",
        "#include <dlfcn.h>",
        "#include <stdio.h>",
        "#include <stdlib.h>",
        f"#define N_SYMBOLS {len(names)}",
        # hidden: the trampolines address them relative to the instruction pointer
        '#define HIDDEN __attribute__((used, visibility("hidden")))',
        "HIDDEN unsigned long blas_trace_count[N_SYMBOLS];",
        "HIDDEN void *blas_trace_real[N_SYMBOLS];",
        "static const char *blas_trace_name[N_SYMBOLS] = {" + ", ".join(f'"{n}"' for n in names) + "};",
        "static const char *library_of[N_SYMBOLS] = {" + ", ".join(f'"{symbols[n]}"' for n in names) + "};",
        "int blas_trace_symbols(void) { return N_SYMBOLS; }",
        "unsigned long *blas_trace_counts(void) { return blas_trace_count; }",
        "const char **blas_trace_names(void) { return blas_trace_name; }",
        "HIDDEN void *blas_trace_resolve(long i) {",
        "    void *handle = dlopen(library_of[i], RTLD_NOW | RTLD_NOLOAD);",
        "    if (!handle) handle = dlopen(library_of[i], RTLD_NOW);",
        "    void *real = handle ? dlsym(handle, blas_trace_name[i]) : NULL;",
        '    if (!real) { fprintf(stderr, "blas trace: cannot resolve %s\\n", blas_trace_name[i]); abort(); }',
        "    blas_trace_real[i] = real;",
        "    return real;",
        "}",
        "__asm__(",
        '    ".text\\n"',
    ]
    saved = ["rdi", "rsi", "rdx", "rcx", "r8", "r9"]
    for i, name in enumerate(names):
        body = [
            f".globl {name}",
            f".type {name},@function",
            f"{name}:",
            f"lock incq blas_trace_count+{8 * i}(%rip)",
            f"movq blas_trace_real+{8 * i}(%rip), %rax",
            "testq %rax, %rax",
            f"jz .Lresolve_{i}",
            "jmp *%rax",
            f".Lresolve_{i}:",
            *[f"pushq %{r}" for r in saved],
            "subq $136, %rsp",
            *[f"movdqu %xmm{k}, {16 * k}(%rsp)" for k in range(8)],
            f"movq ${i}, %rdi",
            "call blas_trace_resolve",
            *[f"movdqu {16 * k}(%rsp), %xmm{k}" for k in range(8)],
            "addq $136, %rsp",
            *[f"popq %{r}" for r in reversed(saved)],
            "jmp *%rax",
            f".size {name}, .-{name}",
        ]
        lines += [f'    "{instruction}\\n"' for instruction in body]
    lines.append(");")
    return "\n".join(lines) + "\n"


def available() -> str | None:
    """None when the tracer can be built here, else why not."""
    if sys.platform != "linux" or platform.machine() != "x86_64":
        return f"the BLAS tracer's trampolines are x86_64 Linux assembly; this is {sys.platform} {platform.machine()}"
    missing = [tool for tool in ("cc", "nm") if shutil.which(tool) is None]
    if missing:
        return f"the BLAS tracer needs {' and '.join(missing)} on PATH"
    if not openblas_libraries():
        return "numpy and scipy here ship no OpenBLAS library of their own (a system BLAS is not traced)"
    return None


def build_tracer(folder: Path) -> Path:
    """Compile the tracer for this environment's numpy and scipy into ``folder`` (once per set of
    libraries: the file name holds a hash of the source)."""
    source = _trampoline_source(imported_symbols(openblas_libraries()))
    digest = hashlib.sha256(source.encode()).hexdigest()[:16]
    library = Path(folder) / f"blas_tracer-{digest}.so"
    if not library.exists():
        c_file = library.with_suffix(".c")
        c_file.write_text(source)
        subprocess.run(["cc", "-shared", "-fPIC", "-O1", "-o", str(library), str(c_file), "-ldl"], check=True)
    return library


def traced_environment(library: Path) -> dict[str, str]:
    """The environment of a child process whose BLAS/LAPACK calls ``library`` counts."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = f"{library} {env['LD_PRELOAD']}" if env.get("LD_PRELOAD") else str(library)
    env[ENV_LIBRARY] = str(library)
    return env


def calls() -> dict[str, int]:
    """{symbol: calls so far} of the BLAS/LAPACK functions called in this (traced) process."""
    path = os.environ.get(ENV_LIBRARY)
    if not path:
        raise RuntimeError(f"not a traced process: {ENV_LIBRARY} is unset (see traced_environment)")
    lib = ctypes.CDLL(path)
    n = lib.blas_trace_symbols()
    lib.blas_trace_counts.restype = ctypes.POINTER(ctypes.c_ulong)
    lib.blas_trace_names.restype = ctypes.POINTER(ctypes.c_char_p)
    counts, names = lib.blas_trace_counts(), lib.blas_trace_names()
    return {names[i].decode(): counts[i] for i in range(n) if counts[i]}
