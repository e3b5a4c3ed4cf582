"""The suite's own rule (tests/conftest.py): a file whose every test is skipped fails the run."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run_pytest(folder: Path, **env: str) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k != "HEXPLAN_ALLOW_SKIPPED_FILES"} | env
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", str(folder)],
                          capture_output=True, text=True, cwd=folder, env=full, timeout=120)


def suite(tmp_path: Path, files: dict[str, str]) -> Path:
    shutil.copy(HERE / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    return tmp_path


def test_a_file_skipped_at_import_fails_the_run(tmp_path):
    folder = suite(tmp_path, {
        "test_ok.py": "def test_one():\n    assert 1 + 1 == 2\n",
        "test_hidden.py": "import pytest\npytest.importorskip('no_such_module_anywhere')\n\ndef test_x():\n    pass\n",
    })
    done = run_pytest(folder)
    assert done.returncode == 1, done.stdout
    assert "test_hidden.py: every test skipped" in done.stdout and "no_such_module_anywhere" in done.stdout
    assert run_pytest(folder, HEXPLAN_ALLOW_SKIPPED_FILES="1").returncode == 0


def test_a_file_whose_every_test_skips_fails_but_one_skip_among_passes_does_not(tmp_path):
    folder = suite(tmp_path, {
        "test_all_skip.py": "import pytest\npytestmark = pytest.mark.skip(reason='data absent')\n\n"
                            "def test_a():\n    pass\n\ndef test_b():\n    pass\n",
    })
    done = run_pytest(folder)
    assert done.returncode == 1 and "test_all_skip.py: every test skipped" in done.stdout and "data absent" in done.stdout
    (folder / "test_all_skip.py").unlink()
    (folder / "test_some_skip.py").write_text("import pytest\n\ndef test_a():\n    pytest.skip('not here')\n\n"
                                              "def test_b():\n    assert True\n")
    done = run_pytest(folder)
    assert done.returncode == 0, done.stdout
    assert "1 passed, 1 skipped" in done.stdout
