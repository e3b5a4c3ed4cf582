"""Start-up: `import hexplan`, `hexplan --help`, `plugins` and `validate` import no numba.

Numba takes one to three seconds to import; only commands that run kernels should pay for it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROBE = "import sys; from hexplan.cli import main; code = main(sys.argv[1:]); print('NUMBA', 'numba' in sys.modules, code)"


def probe(*argv: str, disable: str = "") -> tuple[bool, str]:
    env = {**os.environ, "HEXPLAN_DISABLE_PLUGINS": disable}
    env.pop("HEXPLAN_LOAD_PLUGINS", None)
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, env=env, timeout=120, cwd=ROOT)
    line = done.stdout.strip().splitlines()[-1]
    _, numba, code = line.split()
    assert code == "0", done.stderr
    return numba == "True", done.stderr


def test_import_hexplan_loads_no_numba():
    done = subprocess.run([sys.executable, "-c", "import sys, hexplan, hexplan.testing, hexplan.agent; print('numba' in sys.modules)"],
                          capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "False", done.stderr


# validate's warnings need the arena's world, whose kernels are numba's: --no-warnings is the quick check
@pytest.mark.parametrize("argv", [["--help"], ["plugins"], ["validate", "--no-warnings", str(ROOT / "arenas" / "cluttered.yaml")]],
                         ids=["help", "plugins", "validate"])
def test_quick_commands_load_no_numba(argv):
    numba, err = probe(*argv)
    assert not numba, err


def test_quick_commands_load_no_numba_with_every_plugin():
    numba, err = probe("--help")
    assert not numba, err
