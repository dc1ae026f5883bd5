"""Build step of the magcal Python package.

`pip install ./bindings/python` builds in place (pip >= 21.3 builds local
directories in-tree), so the repository root is this file's grandparent
directory; MAGCAL_REPO_ROOT overrides it (needed when building from an
unpacked sdist elsewhere). The build runs

    $CARGO build --release --lib --manifest-path <root>/Cargo.toml

(CARGO defaults to `cargo`; CARGO_TARGET_DIR and cargo's own configuration
are respected, as cargo reads them itself), takes the path of the cdylib
from cargo's JSON messages, and copies it into the package as
magcal/_lib/libmagcal.so, where magcal/_ffi.py loads it relative to
__file__. The wheel is tagged py3-none-<platform>: it holds no Python
extension, only a native library loaded with ctypes.

The package version is the [package] version of the repository's
Cargo.toml, so it always equals magcal_version() of the library it ships.
"""

import json
import os
import re
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.dist import Distribution
from setuptools.command.build_py import build_py as _build_py

try:  # setuptools >= 70.1
    from setuptools.command.bdist_wheel import bdist_wheel as _bdist_wheel
except ImportError:  # pragma: no cover - older setuptools with `wheel`
    from wheel.bdist_wheel import bdist_wheel as _bdist_wheel

HERE = Path(__file__).resolve().parent
CRATE = "magcal"


def _library_name():
    if sys.platform == "win32":
        return "magcal.dll"
    if sys.platform == "darwin":
        return "libmagcal.dylib"
    return "libmagcal.so"


def _cargo_package(manifest):
    """The [package] table of a Cargo.toml, or None."""
    try:
        text = manifest.read_text(encoding="utf-8")
    except OSError:
        return None
    try:
        import tomllib  # Python >= 3.11

        return tomllib.loads(text).get("package")
    except ImportError:
        # A minimal reader for name and version in [package].
        section = re.search(r"(?ms)^\[package\]\s*$(.*?)(?=^\[|\Z)", text)
        if not section:
            return None
        fields = dict(re.findall(r'(?m)^\s*(name|version)\s*=\s*"([^"]*)"', section.group(1)))
        return fields or None


def repo_root():
    candidates = []
    if os.environ.get("MAGCAL_REPO_ROOT"):
        candidates.append(Path(os.environ["MAGCAL_REPO_ROOT"]).resolve())
    candidates.append(HERE.parent.parent)
    for root in candidates:
        package = _cargo_package(root / "Cargo.toml")
        if package and package.get("name") == CRATE:
            return root
    raise SystemExit(
        "magcal: cannot find the magcal Rust crate (looked for Cargo.toml in "
        + ", ".join(str(c) for c in candidates)
        + "). Build from the repository (pip install ./bindings/python) or "
        "set MAGCAL_REPO_ROOT to the repository root."
    )


ROOT = repo_root()
CARGO_VERSION = _cargo_package(ROOT / "Cargo.toml")["version"]
VERSION = runpy.run_path(str(HERE / "magcal" / "_pep440.py"))["pep440"](CARGO_VERSION)


def build_library():
    """Runs cargo and returns the path of the built cdylib."""
    cargo = os.environ.get("CARGO") or "cargo"
    cmd = [
        cargo,
        "build",
        "--release",
        "--lib",
        "--manifest-path",
        str(ROOT / "Cargo.toml"),
        "--message-format=json-render-diagnostics",
    ]
    print("magcal: running " + " ".join(cmd), file=sys.stderr, flush=True)
    try:
        proc = subprocess.run(cmd, cwd=str(ROOT), stdout=subprocess.PIPE, text=True)
    except FileNotFoundError:
        raise SystemExit(
            f"magcal: cannot run {cargo!r}: install a Rust toolchain "
            "(https://rustup.rs) or set CARGO to the cargo binary"
        ) from None
    if proc.returncode != 0:
        raise SystemExit(f"magcal: cargo build failed (exit {proc.returncode})")
    name = _library_name()
    found = None
    for line in proc.stdout.splitlines():
        try:
            msg = json.loads(line)
        except ValueError:
            continue
        if msg.get("reason") != "compiler-artifact":
            continue
        target = msg.get("target", {})
        if target.get("name") != CRATE or "cdylib" not in target.get("crate_types", []):
            continue
        for filename in msg.get("filenames", []):
            if Path(filename).name == name:
                found = Path(filename)
    if found is None or not found.is_file():
        raise SystemExit(
            f"magcal: cargo built no {name}; Cargo.toml must keep crate-type cdylib"
        )
    return found


class build_py(_build_py):
    """The usual build_py, then the Rust library into magcal/_lib/."""

    def run(self):
        if not self.editable_mode:
            # A stale tree from an earlier build would end up in the wheel.
            shutil.rmtree(Path(self.build_lib) / "magcal", ignore_errors=True)
        super().run()
        if self.dry_run:
            return
        library = build_library()
        base = HERE if self.editable_mode else Path(self.build_lib)
        dest_dir = base / "magcal" / "_lib"
        dest_dir.mkdir(parents=True, exist_ok=True)
        dest = dest_dir / _library_name()
        shutil.copyfile(library, dest)
        os.chmod(dest, 0o755)
        print(f"magcal: shipped {library} as {dest}", file=sys.stderr, flush=True)

    def get_outputs(self, include_bytecode=True):
        outputs = super().get_outputs(include_bytecode)
        if not self.editable_mode:
            outputs.append(str(Path(self.build_lib) / "magcal" / "_lib" / _library_name()))
        return outputs


class BinaryDistribution(Distribution):
    """Not pure Python: installs into platlib, gets a platform wheel."""

    def has_ext_modules(self):
        return True


class bdist_wheel(_bdist_wheel):
    """Platform wheel (it holds a native library), for any Python 3."""

    def get_tag(self):
        _, _, platform = super().get_tag()
        return "py3", "none", platform


setup(
    version=VERSION,
    distclass=BinaryDistribution,
    cmdclass={"build_py": build_py, "bdist_wheel": bdist_wheel},
)
