"""Build step of the magcal-nn Python package, with setuptools-rust.

setuptools-rust runs `cargo rustc --lib --crate-type cdylib --release
--features capi` on the crate (whose default build is an rlib) and copies the library into the package as
``magcal_nn/_lib/libmagcal.so`` (a ``NoBinding`` extension: a plain C
library, loaded with ctypes by ``magcal_nn/_ffi.py``), stripped.

The crate is the repository's (``../../Cargo.toml``) when building from a
checkout, and ``rust/Cargo.toml`` when building from an sdist: ``sdist``
copies the crate's sources (Cargo.toml, Cargo.lock, cbindgen.toml,
src/, include/, the licences) into ``rust/`` of the archive, so that
``pip install magcal_nn-X.tar.gz`` builds anywhere with cargo.

The wheel is tagged ``py3-none-<platform>``: it holds no Python extension,
only a native library, so any Python 3 can load it. The package version is
the crate's, converted to PEP 440.
"""

import os
import re
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_ext import build_ext as _build_ext
from setuptools.command.sdist import sdist as _sdist
from setuptools_rust import Binding, RustExtension, Strip
from setuptools_rust import build_rust as _build_rust

try:  # setuptools >= 70.1
    from setuptools.command.bdist_wheel import bdist_wheel as _bdist_wheel
except ImportError:  # pragma: no cover - older setuptools with `wheel`
    from wheel.bdist_wheel import bdist_wheel as _bdist_wheel

HERE = Path(__file__).resolve().parent
#: The module the library becomes: magcal_nn/_lib/libmagcal.so.
LIBRARY_MODULE = "magcal_nn._lib.libmagcal"
#: What an sdist carries of the crate, relative to the crate root.
CRATE_FILES = [
    "Cargo.toml",
    "Cargo.lock",
    "cbindgen.toml",
    "README.md",
    "LICENSE-MIT",
    "LICENSE-APACHE",
    "src",
    "include",
]


def crate_dir():
    """The crate to build, relative to this directory (setuptools-rust
    wants a relative manifest path): an sdist's copy, or the checkout's."""
    for candidate in ("rust", os.path.join("..", "..")):
        if (HERE / candidate / "Cargo.toml").is_file() and (HERE / candidate / "src").is_dir():
            return candidate
    raise SystemExit(
        "magcal-nn: no Rust crate found (looked for rust/Cargo.toml and "
        "../../Cargo.toml); build from the repository (pip install "
        "./bindings/python) or from an sdist made by `python -m build --sdist`"
    )


def cargo_version(manifest):
    """version of the [package] table of a Cargo.toml."""
    text = Path(manifest).read_text(encoding="utf-8")
    try:
        import tomllib  # Python >= 3.11
    except ImportError:  # Python 3.9, 3.10: the [package] table by hand
        section = re.search(r"(?ms)^\[package\]\s*$(.*?)(?=^\[|\Z)", text)
        found = section and re.search(r'(?m)^\s*version\s*=\s*"([^"]+)"', section.group(1))
        if not found:
            raise SystemExit(f"magcal-nn: no [package] version in {manifest}")
        return found.group(1)
    return tomllib.loads(text)["package"]["version"]


def soname(version):
    """The library's SONAME, by CMakeLists.txt's rule: libmagcal.so.0.<minor>
    while the major version is 0 (every 0.x minor version may change the
    ABI), libmagcal.so.<major> from 1.0."""
    major, minor = version.split(".")[:2]
    return f"libmagcal.so.0.{minor}" if major == "0" else f"libmagcal.so.{major}"


CRATE = crate_dir()
CRATE_VERSION = cargo_version(HERE / CRATE / "Cargo.toml")
VERSION = runpy.run_path(str(HERE / "magcal_nn" / "_pep440.py"))["pep440"](CRATE_VERSION)


class build_ext(_build_ext):
    """Names the library libmagcal.so, not libmagcal.cpython-3XY-...so: it
    is no Python extension, and _ffi.py loads it by that name."""

    def get_ext_filename(self, fullname):
        if fullname.split(".")[-1] == LIBRARY_MODULE.split(".")[-1]:
            return os.path.join(*fullname.split(".")) + ".so"
        return super().get_ext_filename(fullname)


class build_rust(_build_rust):
    """setuptools-rust's build, then a complete strip: its Strip.All
    (`strip -x`) keeps the symbol table."""

    def run(self):
        super().run()
        library = Path(self.get_finalized_command("build_ext").get_ext_fullpath(LIBRARY_MODULE))
        if not (library.is_file() and sys.platform.startswith("linux")):
            return
        strip = shutil.which("strip")
        if strip is None:
            print("magcal-nn: no `strip` on PATH (binutils): the library stays unstripped",
                  file=sys.stderr)
            return
        subprocess.run([strip, "--strip-all", str(library)], check=True)


class sdist(_sdist):
    """Adds the crate's sources under rust/, and the licences."""

    def make_release_tree(self, base_dir, files):
        super().make_release_tree(base_dir, files)
        dest = Path(base_dir) / "rust"
        if dest.exists():  # an sdist of an sdist may carry it along already
            return
        for name in CRATE_FILES:
            source = HERE / CRATE / name
            if source.is_dir():
                shutil.copytree(source, dest / name,
                                ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            else:
                dest.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source, dest / name)


class bdist_wheel(_bdist_wheel):
    """Platform wheel (it holds a native library), for any Python 3."""

    def get_tag(self):
        _, _, platform = super().get_tag()
        return "py3", "none", platform


setup(
    version=VERSION,
    rust_extensions=[
        RustExtension(
            LIBRARY_MODULE,
            path=os.path.join(CRATE, "Cargo.toml"),
            binding=Binding.NoBinding,
            # The C API; setuptools-rust asks for --crate-type cdylib.
            features=["capi"],
            strip=Strip.All,
            py_limited_api=False,
            # The sdist's Cargo.lock is the one the crate was tested with.
            args=["--locked"],
            # Cargo sets no SONAME on a cdylib (rust-lang/cargo#5045); the
            # installed C library's, so that the two are one library.
            rustc_flags=(
                [f"-Clink-arg=-Wl,-soname,{soname(CRATE_VERSION)}"]
                if sys.platform.startswith("linux") else []
            ),
        )
    ],
    cmdclass={
        "build_ext": build_ext,
        "build_rust": build_rust,
        "sdist": sdist,
        "bdist_wheel": bdist_wheel,
    },
)
