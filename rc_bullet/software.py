"""The software a result was produced with: Python, the packages that shape the numbers, and
the CPU kernels they chose.

Results are bit-reproducible only within one set of these versions and one kind of CPU:
OpenBLAS (and NumPy's SIMD loops) pick their kernels at run time from the CPU's features.
On this project's machine, forcing OpenBLAS's kernels (``OPENBLAS_CORETYPE=Sandybridge``)
changes every state file of a discovered failure dataset, and two installs of the same code
and versions on different machines discovered the shelf's dataset with the same failures,
types and run count but other bytes; PPO's cluttered-shelf RC seed 0 gave 47.5 and 44.5 %
across installs. So runs, evaluations, failure datasets and nominal-prefix caches record
the versions, the CPU, NumPy's SIMD level, the BLAS kernels, torch's kernel level and the
environment variables that force any of them, and the report names runs that differ.

PPO's bits depend on torch's kernels too: on this machine a 3,000-step RC run's policy
changed with ``ATEN_CPU_CAPABILITY=default`` (torch's ATen kernels below its AVX2 level) and
with any ``MKL_CBWR`` setting (the code path of the MKL inside torch, even ``AUTO``), not with
``ATEN_CPU_CAPABILITY=avx2`` (the level it picks here). torch links MKL statically, so the
BLAS scan does not see it; the variable is what can be recorded.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path

# distributions whose versions can change a trained policy or a simulated outcome
PACKAGES = (
    "rc-bullet",
    "numpy",
    "torch",
    "stable-baselines3",
    "gymnasium",
    "pybullet",
    "pin",
    "lightgbm",
    "scipy",
)

# environment variables that force the kernels a library picks, so they change the bits
KERNEL_ENV = (
    "OPENBLAS_CORETYPE",
    "MKL_CBWR",
    "MKL_ENABLE_INSTRUCTIONS",
    "ATEN_CPU_CAPABILITY",
    "NPY_DISABLE_CPU_FEATURES",
    "NPY_ENABLE_CPU_FEATURES",
)


def versions() -> dict[str, str]:
    """``{"python": ..., package: version, "cpu": ..., "numpy-simd": ..., "blas": ...,
    "torch-cpu": ..., "kernel-env": ...}``; a package not installed reads "absent"."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    out["cpu"] = _cpu_model()
    out["numpy-simd"] = _numpy_simd()
    out["blas"] = _blas()
    out["torch-cpu"] = _torch_cpu()
    forced = [f"{k}={os.environ[k]}" for k in KERNEL_ENV if k in os.environ]
    out["kernel-env"] = " ".join(forced) or "none"
    return out


def _torch_cpu() -> str:
    """The SIMD level of torch's ATen CPU kernels, e.g. "AVX2" ("DEFAULT" when forced below
    it); "unknown" where torch is absent or does not say."""
    try:
        import torch

        return str(torch.backends.cpu.get_cpu_capability())
    except (ImportError, AttributeError):
        return "unknown"


def _cpu_model() -> str:
    """The CPU's model name (Linux: /proc/cpuinfo), else the machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _blas() -> str:
    """The BLAS libraries loaded (threadpoolctl), each with its version and the kernel
    architecture it chose for this CPU, e.g. "openblas 0.3.31 Haswell"."""
    import numpy  # noqa: F401  (loads its BLAS, so that it is found)
    from threadpoolctl import threadpool_info

    found = sorted(
        " ".join(str(x) for x in (i["internal_api"], i.get("version"), i.get("architecture")) if x)
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    )
    return "; ".join(found) or "none loaded"


def _numpy_simd() -> str:
    """The highest SIMD target NumPy dispatches to on this CPU (its build's baseline if none),
    as ``numpy.show_runtime`` lists them; "unknown" where NumPy does not say."""
    try:  # not public API: read the way numpy.show_runtime reads it
        from numpy._core._multiarray_umath import (  # type: ignore[attr-defined]
            __cpu_baseline__,
            __cpu_dispatch__,
            __cpu_features__,
        )
    except ImportError:
        return "unknown"
    found = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return (found or list(__cpu_baseline__) or ["none"])[-1]


def differences(records: list[dict[str, str] | None]) -> dict[str, list[str]]:
    """``{name: sorted distinct versions}`` over the records that disagree on ``name``; a
    record that is ``None`` (a run from before versions were recorded) reads "unrecorded"."""
    known = [r for r in records if r]
    names = sorted({k for r in known for k in r})
    out = {}
    for name in names:
        seen = {r.get(name, "unrecorded") for r in known}
        if len(known) < len(records):
            seen.add("unrecorded")
        if len(seen) > 1:
            out[name] = sorted(seen)
    return out
