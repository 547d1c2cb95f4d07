"""A read-only install must import and run (issue: Numba refused ``cache=True``)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "etnav"


def _read_only_tree(root: Path) -> None:
    for p in [root, *root.rglob("*")]:
        mode = p.stat().st_mode
        p.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


@pytest.mark.skipif(os.geteuid() == 0 and shutil.which("setpriv") is None,
                    reason="root ignores read-only bits and setpriv is missing to drop root")
def test_read_only_install_imports_and_runs_without_disk_cache() -> None:
    # not pytest's tmp_path: its parents are private to root, and the copy must be
    # readable by the unprivileged user the test runs as
    tmp_path = Path(tempfile.mkdtemp(prefix="etnav-ro-"))
    tmp_path.chmod(0o755)
    site = tmp_path / "site"
    shutil.copytree(SRC, site / "etnav", ignore=shutil.ignore_patterns("__pycache__"))
    _read_only_tree(site)
    home = tmp_path / "home"
    home.mkdir()
    _read_only_tree(home)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHON"))}
    env.update(HOME=str(home), PYTHONPATH=str(site), PYTHONDONTWRITEBYTECODE="1",
               XDG_CACHE_HOME=str(home / ".cache"))
    code = (
        "import warnings, etnav, etnav.engine.jit as j\n"
        "r = etnav.simulate(etnav.initial_pose(1.0, 0.5))\n"
        "print(j.CACHE, etnav.Status(int(r.status.ravel()[0])).name, etnav.__file__)\n"
    )
    cmd = [sys.executable, "-W", "always", "-c", code]
    if os.geteuid() == 0:  # root may write anywhere: run as nobody so the bits count
        cmd = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", *cmd]
        probe = subprocess.run([*cmd[:-1], "import numba, numpy, scipy"], env=env,
                               capture_output=True, timeout=120, cwd=home)
        if probe.returncode != 0:
            shutil.rmtree(tmp_path, ignore_errors=True)
            pytest.skip("this interpreter's packages are not readable by the unprivileged "
                        "user the test needs (root ignores read-only bits); .ci/run makes "
                        "its venv readable so that CI runs this test")
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=home)
    assert out.returncode == 0, out.stderr
    cache, status, where = out.stdout.split()
    assert (cache, status) == ("False", "CONVERGED")
    assert where.startswith(str(site))  # the read-only copy, not the checkout
    assert "compiling in memory" in out.stderr
    shutil.rmtree(tmp_path, ignore_errors=True)
    # and the fallback is taken only where it is needed: a writable cache keeps caching
    assert __import__("etnav.engine.jit", fromlist=["CACHE"]).CACHE is True


def test_cache_probe_falls_back_when_numba_refuses(monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process check of the probe itself: Numba's refusal becomes one warning and False."""
    import etnav.engine.jit as jit

    def refuse(**kw: object) -> object:
        raise RuntimeError("cannot cache function '_probe': no locator available for file 'x'")

    monkeypatch.setattr(jit.nb, "njit", refuse)
    with pytest.warns(RuntimeWarning, match="compiling in memory"):
        assert jit._cache_available() is False


def test_every_import_is_declared() -> None:
    """deptry: each import of src/ and tests/ has a declared distribution, and no
    declared one is unused (a fresh venv would otherwise fail at collection)."""
    root = SRC.parents[1]
    out = subprocess.run([sys.executable, "-m", "deptry", "."], cwd=root, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
