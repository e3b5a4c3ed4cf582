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
# plugins whose entry-point modules still import numba at load time (their owners' files): see the report
STILL_EAGER = ("tlppo", "sim-realtime")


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


@pytest.mark.parametrize("argv", [["--help"], ["plugins"], ["validate", str(ROOT / "arenas" / "cluttered.yaml")]],
                         ids=["help", "plugins", "validate"])
def test_quick_commands_load_no_numba(argv):
    numba, err = probe(*argv, disable=",".join(STILL_EAGER))
    assert not numba, err


@pytest.mark.xfail(strict=True, reason="tlppo.py imports hexplan.world.lppo and its kernels at load time, and "
                                      "transports/_clock.py imports hexplan.rules.captured: files of other owners")
def test_quick_commands_load_no_numba_with_every_plugin():
    numba, err = probe("--help")
    assert not numba, err
