"""Build FMI 2.0 FMUs (CS + ME in one file) from Modelica classes.

pipeline: frontend (pymoca flatten) -> ode (explicit ODE) -> codegen (CasADi C + tables)
-> gcc with the shared wrapper -> zip with modelDescription.xml. The FMU is written to a
temporary file and renamed into place, so a failed build never leaves a half-written FMU.

Caching: a build records the hash of its inputs (all .mo sources, the compiler's own
files, the package versions). An unchanged hash is a cache hit without parsing. When the
sources changed, the model is flattened again and the FMU is only recompiled if its
generated code (hence its GUID) changed: editing one class rebuilds only what it affects.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import casadi
import fmpy
import pymoca

from . import BUILD_DIR
from .codegen import generate_c, make_layout
from .errors import CompileError, StructuralError
from .frontend import FlatModel, _all_classes, find_sources, flatten_class, parse_sources
from .model_description import build_xml
from .ode import make_explicit
from .toolchain import allow_again, optimization, run_gcc, stop_all, sweep_stale, temporary_dir

HERE = Path(__file__).resolve().parent
C_DIR = HERE / "c"
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
REPO = HERE.parent
DEFAULT_SOURCES = [REPO / "modelica" / "COCrIP"]
DEFAULT_OUT = BUILD_DIR
DEFAULT_PACKAGES = ["COCrIP.Actuators", "COCrIP.Examples"]
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
# The most generated C a model may have (gcc -Og takes about 5 s per MB of it).
MAX_C_BYTES = 8_000_000
CFLAGS = ["-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-std=c99", "-Wall", "-Wno-unused-variable",
          "-Wno-unused-function", "-Wno-unused-but-set-variable"]


@dataclass
class BuildResult:
    class_name: str
    fmu: Path
    cached: bool
    guid: str
    n_states: int = 0


def platform_dir() -> str:
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}[platform.system()]
    return system + ("64" if platform.architecture()[0] == "64bit" else "32")


def identifier_of(class_name: str) -> str:
    return class_name.split(".")[-1]


def _compiler_fingerprint() -> str:
    h = hashlib.sha256()
    for p in sorted(list(HERE.glob("*.py")) + list(C_DIR.glob("*"))):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update(f"{casadi.__version__} {pymoca.__version__} {fmpy.__version__}".encode())
    return h.hexdigest()


def _inputs_key(files: Sequence[Path], class_name: str) -> str:
    h = hashlib.sha256(_compiler_fingerprint().encode())
    h.update(class_name.encode())
    for f in files:
        h.update(str(f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _key_file(fmu: Path) -> Path:
    return fmu.with_name(f".{fmu.stem}.buildkey")


def _read_key(fmu: Path) -> dict:
    try:
        return json.loads(_key_file(fmu).read_text())
    except (OSError, ValueError):
        return {}


def _wrapper_object(cache_dir: Path, defines: Sequence[str] = ()) -> Path:
    """The shared FMI wrapper compiled once per wrapper version and set of -D defines (it
    is the slow part of gcc)."""
    flags = [*CFLAGS, *(f"-D{d}" for d in defines)]
    h = hashlib.sha256(" ".join(flags).encode())
    for f in ("fmi2_wrapper.c", "model_interface.h"):
        h.update((C_DIR / f).read_bytes())
    obj = cache_dir / f"fmi2_wrapper-{h.hexdigest()[:16]}.o"
    if not obj.exists():
        cache_dir.mkdir(parents=True, exist_ok=True)
        part = obj.with_name(obj.name + f".{os.getpid()}.part")
        try:
            run_gcc([*flags, "-c", f"-I{C_DIR}", f"-I{FMI_HEADERS}", str(C_DIR / "fmi2_wrapper.c"), "-o", str(part)])
            os.replace(part, obj)
        finally:
            part.unlink(missing_ok=True)
    return obj


@dataclass
class _Prepared:
    """A generated model waiting for gcc and packaging."""

    result: BuildResult
    tmp: tempfile.TemporaryDirectory
    xml: bytes
    key: str | None


def _prepare(flat: FlatModel, out_fmu: Path, key: str | None) -> BuildResult | _Prepared:
    """Explicit ODE, C code and modelDescription; a BuildResult when the FMU is current."""
    model = make_explicit(flat)
    layout = make_layout(model)
    ident = identifier_of(flat.class_name)
    tmp = temporary_dir(ident)
    src = Path(tmp.name) / "sources"
    src.mkdir()
    generate_c(model, layout, GUID_PLACEHOLDER, ident, src / "model.c")
    size = (src / "model.c").stat().st_size
    if size > MAX_C_BYTES:
        tmp.cleanup()
        raise StructuralError(f"class '{flat.class_name}': its generated C is {size / 1e6:.1f} MB, more than gcc "
                              f"builds in reasonable time ({MAX_C_BYTES / 1e6:g} MB; its expressions are too large: "
                              "a dense coupling of many states?): split the model into FMUs that a master connects")
    shutil.copy(C_DIR / "fmi2_wrapper.c", src)
    shutil.copy(C_DIR / "model_interface.h", src)
    xml0 = build_xml(model, layout, ident, GUID_PLACEHOLDER, flat.description)
    digest = hashlib.sha256((src / "model.c").read_bytes() + (src / "fmi2_wrapper.c").read_bytes() + xml0)
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    result = BuildResult(flat.class_name, out_fmu, True, guid, layout.nx)
    if out_fmu.exists() and _read_key(out_fmu).get("guid") == guid:
        tmp.cleanup()
        if key:
            _key_file(out_fmu).write_text(json.dumps({"key": key, "guid": guid}))
        return result
    (src / "model.c").write_text((src / "model.c").read_text().replace(GUID_PLACEHOLDER, guid))
    result.cached = False
    return _Prepared(result, tmp, _add_source_files(build_xml(model, layout, ident, guid, flat.description)), key)


def _finish(p: _Prepared, wrapper_obj: Path, defines: Sequence[str] = ()) -> BuildResult:
    """gcc and zip; the FMU appears atomically or not at all."""
    out_fmu = p.result.fmu
    ident = identifier_of(p.result.class_name)
    try:
        src = Path(p.tmp.name) / "sources"
        so = Path(p.tmp.name) / f"{ident}.so"
        flags = [optimization(src / "model.c") if f == "-O2" else f for f in CFLAGS]
        run_gcc([*flags, *(f"-D{d}" for d in defines), f"-I{C_DIR}", f"-I{FMI_HEADERS}", str(wrapper_obj),
                  str(src / "model.c"), "-o", str(so), "-lm"])
        out_fmu.parent.mkdir(parents=True, exist_ok=True)
        part = out_fmu.with_name(out_fmu.name + ".part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", p.xml)
            z.write(so, f"binaries/{platform_dir()}/{ident}.so")
            for f in sorted(src.iterdir()):
                z.write(f, f"sources/{f.name}")
        os.replace(part, out_fmu)
        _key_file(out_fmu).write_text(json.dumps({"key": p.key, "guid": p.result.guid}))
    finally:
        p.tmp.cleanup()
    return p.result


def compile_flat(flat: FlatModel, out_fmu: Path, key: str | None = None) -> BuildResult:
    """Explicit ODE, C code, binary and zip for one flattened class."""
    prepared = _prepare(flat, out_fmu, key)
    if isinstance(prepared, BuildResult):
        return prepared
    return _finish(prepared, _wrapper_object(out_fmu.parent / ".obj"))


def _add_source_files(xml: bytes, files: Sequence[str] = ("fmi2_wrapper.c", "model.c")) -> bytes:
    """List the shipped C sources so other tools can rebuild the binary."""
    block = "<SourceFiles>" + "".join(f'<File name="{n}"/>' for n in files) + "</SourceFiles>"
    text = xml.decode()
    for tag in ("ModelExchange", "CoSimulation"):
        start = text.find(f"<{tag} ")
        if start < 0:
            continue
        end = text.index("/>", start)
        text = text[:end] + ">" + block + f"</{tag}>" + text[end + 2:]
    return text.encode()


def build(class_names: Iterable[str], sources: Sequence[Path | str] = DEFAULT_SOURCES,
          out_dir: Path = DEFAULT_OUT, force: bool = False) -> list[BuildResult]:
    """Build each class into out_dir/<Identifier>.fmu, reusing unchanged builds."""
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise CompileError(f"output directory {out_dir} is a file, not a directory: give another -o")
    files = find_sources(sources)
    names = list(class_names)
    idents = [identifier_of(n) for n in names]
    dup = {i for i in idents if idents.count(i) > 1}
    if dup:
        clashing = sorted(n for n in names if identifier_of(n) in dup)
        raise CompileError(f"classes {clashing} would write the same FMU name")
    results: list[BuildResult] = []
    pending = []
    for name in names:
        fmu = Path(out_dir) / f"{identifier_of(name)}.fmu"
        key = _inputs_key(files, name)
        if not force and fmu.exists() and _read_key(fmu).get("key") == key:
            results.append(BuildResult(name, fmu, True, _read_key(fmu).get("guid", "")))
        else:
            pending.append((name, fmu, key))
    if pending:
        tree, srcs = parse_sources(files)
        wrapper_obj = None  # compiled on first need: a failing build writes nothing
        sweep_stale()
        # Python work (flatten, codegen) in this thread; gcc runs beside it on the other cores.
        with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
            futures = []
            try:
                for name, fmu, key in pending:
                    if force:
                        _key_file(fmu).unlink(missing_ok=True)
                    prepared = _prepare(flatten_class(tree, name, srcs), fmu, key)
                    if isinstance(prepared, BuildResult):
                        results.append(prepared)
                    else:
                        wrapper_obj = wrapper_obj or _wrapper_object(Path(out_dir) / ".obj")
                        futures.append(pool.submit(_finish, prepared, wrapper_obj))
                results.extend(f.result() for f in futures)
            except BaseException:   # an error, Ctrl-C or SIGTERM: no gcc outlives the build
                stop_all()
                for f in futures:
                    f.cancel()
                raise
            finally:
                pool.shutdown(wait=True)   # the threads clean their directories up
                allow_again()
    order = {n: i for i, n in enumerate(names)}
    return sorted(results, key=lambda r: order[r.class_name])


def discover(packages: Sequence[str] = DEFAULT_PACKAGES, sources: Sequence[Path | str] = DEFAULT_SOURCES) -> list[str]:
    """Non-partial models and blocks inside the given packages."""
    tree, _ = parse_sources(find_sources(sources))
    found = []
    for pkg in packages:
        cls = lookup_class_any(tree, pkg)
        for name, c in _all_classes(cls, pkg + "."):
            if c.type in ("model", "block") and not c.partial:
                found.append(name)
    return found


def lookup_class_any(tree, name: str):
    node = tree
    for part in name.split("."):
        if part not in node.classes:
            raise CompileError(f"package '{name}' not found in the Modelica sources")
        node = node.classes[part]
    return node


__all__ = ["build", "discover", "compile_flat", "BuildResult"]
