"""The package's types, as a user's type checker sees them, and its namespace."""

import pathlib
import re
import shutil
import subprocess
import sys

import pytest

import magcal_nn as magcal

USAGE = pathlib.Path(__file__).with_name("typed_usage.py")


def test_dir_shows_the_api_only():
    public = {name for name in dir(magcal) if not name.startswith("_")}
    assert public == set(magcal.__all__) - {"__version__"}
    for internal in ("os", "threading", "numbers", "array", "c_double", "byref", "dataclass"):
        assert internal not in dir(magcal), internal


def test_mypy_strict_on_a_users_script(tmp_path):
    pytest.importorskip("mypy")
    # Outside the source tree: mypy must find the installed package (py.typed).
    script = tmp_path / "usage.py"
    shutil.copyfile(USAGE, script)
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental",
         "--cache-dir", str(tmp_path / "cache"), str(script)],
        cwd=tmp_path, capture_output=True, text=True,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    revealed = re.findall(r'Revealed type is "([^"]+)"', text)
    # mypy >= 1.16 prints builtins without their module.
    revealed = [r.replace("builtins.", "") for r in revealed]
    assert revealed == [
        "float",
        "float",
        "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
        "list[float]",
        "list[bool]",
        "bytes",
        "magcal_nn.Calibrator",
        "float",
        "str",
    ], text


def test_mypy_catches_a_wrong_use(tmp_path):
    """Not Any: assigning a float result to a str is an error."""
    pytest.importorskip("mypy")
    script = tmp_path / "wrong.py"
    script.write_text(
        "import magcal_nn\n"
        "cal = magcal_nn.Calibrator()\n"
        "heading: str = cal.correct(1.0)\n"
        "cal.add_sample('north', 1.0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental",
         "--cache-dir", str(tmp_path / "cache"), str(script)],
        cwd=tmp_path, capture_output=True, text=True,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert 'expression has type "float", variable has type "str"' in text, text
    assert 'Argument 1 to "add_sample" of "Calibrator" has incompatible type "str"' in text, text
