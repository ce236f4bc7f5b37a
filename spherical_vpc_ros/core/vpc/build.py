"""Build once, outside any control step: code-generate and compile the VPC iteration.

The Gauss–Newton iteration of :mod:`.ocp` is written to C by CasADi, compiled with the
system C compiler against the DAQP library shipped inside the casadi wheel, and cached
under ``$SVPC_CACHE_DIR`` (default ``~/.cache/spherical_vpc_ros``) keyed by a hash of the
problem structure (horizon, sample time, integrator), of the sources that generate it and of
the toolchain, so a rebuild happens only when those change. Weights, bounds and model
constants are run-time parameters and never trigger one.
Without a compiler the same function runs in CasADi's virtual machine (slower, identical).

``python -m spherical_vpc_ros.core.vpc.build [settings.yaml]`` pre-builds the cache.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from spherical_vpc_ros.core.vpc.ocp import evaluation_function, gauss_newton_iteration
from spherical_vpc_ros.core.vpc.settings import VpcSettings

_LOG = logging.getLogger(__name__)
CASADI_DIR = Path(ca.__file__).resolve().parent


def cache_dir() -> Path:
    """Directory holding compiled solvers."""
    default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "spherical_vpc_ros"
    return Path(os.environ.get("SVPC_CACHE_DIR", default))


@dataclass(frozen=True)
class BuiltIteration:
    """The iteration and evaluation functions and how they were obtained."""

    iteration: ca.Function
    evaluation: ca.Function
    compiled: bool
    library: Path | None
    build_time_s: float


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def _compile(source: Path, library: Path) -> None:
    compiler = _compiler()
    if compiler is None:
        raise FileNotFoundError("no C compiler (set CC or install gcc)")
    daqp = CASADI_DIR / "libdaqpstat.a"
    command = [
        compiler,
        "-O3",
        "-fPIC",
        "-shared",
        str(source),
        f"-I{CASADI_DIR / 'include'}",
        "-o",
        str(library),
        str(daqp),
        "-lm",
    ]
    # -O3, no -march=native: the cache may outlive the CPU it was built on, so no -march=native.
    subprocess.run(command, check=True, capture_output=True, text=True)


def structure_key(settings: VpcSettings) -> str:
    """Hash of what the compiled code depends on: problem structure, sources, toolchain.

    Weights, bounds and model constants are run-time parameters and do not enter.
    """
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in ("model.py", "ocp.py", "build.py"):
        digest.update((here / name).read_bytes())
    s = settings.solver
    digest.update(f"{s.horizon}|{s.sample_time_s!r}|{s.rk4_substeps}".encode())
    digest.update(f"{ca.CasadiMeta.version()}|{sysconfig.get_platform()}|{_compiler()}".encode())
    return digest.hexdigest()[:16]


@functools.lru_cache(maxsize=8)
def _load(library: str) -> tuple[ca.Function, ca.Function]:
    return ca.external("vpc_gn_iteration", library), ca.external("vpc_evaluate", library)


def build_iteration(settings: VpcSettings, *, compile_code: bool = True) -> BuiltIteration:
    """Return the (compiled, cached) Gauss–Newton iteration for ``settings``' structure."""
    start = time.perf_counter()
    library = cache_dir() / f"vpc_functions_{structure_key(settings)}.so"
    if compile_code and library.exists():
        iteration, evaluation = _load(str(library))
        return BuiltIteration(iteration, evaluation, True, library, time.perf_counter() - start)
    iteration = gauss_newton_iteration(settings)
    evaluation = evaluation_function(settings)
    if not compile_code or _compiler() is None:
        if compile_code:
            _LOG.warning("no C compiler found: the VPC runs in CasADi's VM (slower)")
        return BuiltIteration(iteration, evaluation, False, None, time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "vpc_functions.c"
        generator = ca.CodeGenerator(source.name, {"with_header": False})
        generator.add(iteration)
        generator.add(evaluation)
        generator.generate(f"{tmp}/")
        if not library.exists():
            library.parent.mkdir(parents=True, exist_ok=True)
            partial = library.with_suffix(f".{os.getpid()}.tmp")
            try:
                _compile(source, partial)
                os.replace(partial, library)  # atomic: concurrent builders never see half a file
            except (OSError, subprocess.CalledProcessError) as error:
                detail = getattr(error, "stderr", "") or str(error)
                _LOG.warning("compiling the VPC failed (%s); using CasADi's VM", detail[-500:])
                partial.unlink(missing_ok=True)
                return BuiltIteration(
                    iteration, evaluation, False, None, time.perf_counter() - start
                )
    return BuiltIteration(
        ca.external(iteration.name(), str(library)),
        ca.external(evaluation.name(), str(library)),
        True,
        library,
        time.perf_counter() - start,
    )


def main(argv: list[str] | None = None) -> int:
    """Pre-build the solver for the default settings or for a settings YAML."""
    args = sys.argv[1:] if argv is None else argv
    settings = VpcSettings.from_yaml(args[0]) if args else VpcSettings()
    built = build_iteration(settings)
    where = built.library if built.compiled else "CasADi VM (not compiled)"
    print(f"VPC iteration ready in {built.build_time_s:.1f} s: {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
