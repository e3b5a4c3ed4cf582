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


def test_help_imports_no_numpy_and_still_lists_every_plugin_command():
    """The built-in plugins' components load on first use; their commands come from the light modules of
    group hexplan.commands (hexplan.plugins), so --help costs neither numpy nor a plugin's kernels."""
    code = ("import sys; from hexplan.cli import main; code = main(['--help']); "
            "print('MODULES', 'numpy' in sys.modules, any(m.startswith('hexplan_plugins.planners') for m in sys.modules), code)")
    env = {k: v for k, v in os.environ.items() if k not in ("HEXPLAN_LOAD_PLUGINS", "HEXPLAN_DISABLE_PLUGINS")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120, cwd=ROOT)
    assert done.stdout.strip().splitlines()[-1] == "MODULES False False 0", done.stderr
    listed = [line.split()[0] for line in done.stdout.split("Commands:")[1].splitlines() if line.startswith("  ") and line[2] != " "]
    assert {"run", "habitat", "rig", "import", "export", "fit", "bench"} <= set(listed), done.stdout
