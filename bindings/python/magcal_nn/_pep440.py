"""Cargo (SemVer) versions as Python (PEP 440) versions.

Used by setup.py (loaded by path, without importing the package) to turn the
version in the repository's Cargo.toml into the package metadata version,
and by the tests to check it against ``magcal.__version__``.
"""

import re

_PRE = {"alpha": "a", "a": "a", "beta": "b", "b": "b", "rc": "rc"}


def pep440(cargo_version: str) -> str:
    """``"0.1.0"`` -> ``"0.1.0"``, ``"1.2.0-rc.1"`` -> ``"1.2.0rc1"``,
    ``"1.2.0-alpha"`` -> ``"1.2.0a0"``, other pre-releases -> ``.dev0``;
    build metadata (``+...``) becomes a local version."""
    m = re.fullmatch(
        r"(\d+\.\d+\.\d+)(?:-([0-9A-Za-z.-]+))?(?:\+([0-9A-Za-z.-]+))?",
        cargo_version.strip(),
    )
    if not m:
        raise ValueError(f"not a Cargo version: {cargo_version!r}")
    release, pre, build = m.groups()
    out = release
    if pre:
        head, _, rest = pre.partition(".")
        number = rest if rest.isdigit() else "0"
        out += _PRE[head.lower()] + number if head.lower() in _PRE else ".dev0"
    if build:
        out += "+" + re.sub(r"[^0-9A-Za-z]+", ".", build).strip(".")
    return out
