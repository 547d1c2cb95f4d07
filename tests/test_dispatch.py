"""Results that must not depend on NumPy's CPU dispatch (issue 24): the ``numerics``
marker, the second pass of ``.ci/run`` under NumPy's baseline kernels, and the emulation
of other kernels (``numpy_ulp_shift`` in ``conftest.py``) the regression tests use.

NumPy picks the SIMD kernels of its transcendental ufuncs at import, by CPU: on an
AVX-512 machine ``np.arctan2`` and ``np.log`` are SVML's, whose last bit can differ from
the C library's (``math``, the compiled engines) and from the AVX2 machine's kernels. A
test asserting equal bits between such a ufunc and other code passes only where it was
written (``docs/developer.md``, "Same bits across machines").
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SIMD_TRANSCENDENTALS
from numpy.lib.introspect import opt_func_info

ROOT = Path(__file__).resolve().parents[1]

#: float64 ufuncs with SIMD kernels that are correctly rounded (IEEE operations, exact
#: functions, comparisons): any kernel gives the same bits.
EXACT = {
    "absolute", "add", "subtract", "multiply", "divide", "negative", "sqrt", "square",
    "reciprocal", "maximum", "minimum", "fmax", "fmin", "floor", "ceil", "rint", "trunc",
    "frexp", "ldexp", "equal", "not_equal", "less", "less_equal", "greater",
    "greater_equal", "isnan", "isinf", "isfinite", "signbit", "argmax", "argmin",
}


def _cpu() -> object:
    from numpy._core import _multiarray_umath as m

    return m


def _above_baseline() -> list[str]:
    """What ``.ci/run`` disables: NumPy's dispatchable features this CPU has."""
    m = _cpu()
    return [f for f in m.__cpu_dispatch__ if m.__cpu_features__.get(f)]  # type: ignore[attr-defined]


def test_simd_transcendentals_are_every_inexact_dispatched_ufunc() -> None:
    # the emulation shifts every float64 ufunc NumPy may run another kernel of and that
    # is not correctly rounded (the list follows the NumPy installed)
    dispatched = set()
    for name, loops in opt_func_info(signature="float64").items():
        for loop in loops.values():
            if any(not t.startswith("baseline") for t in loop["available"].split()):
                dispatched.add(name)
    assert {"sin", "cos", "arctan2", "exp", "log", "log1p", "power"} <= dispatched
    assert dispatched - EXACT <= set(SIMD_TRANSCENDENTALS), dispatched - EXACT
    assert all(isinstance(getattr(np, n), np.ufunc) for n in SIMD_TRANSCENDENTALS)


def test_the_shift_moves_results_one_ulp_and_is_undone(numpy_ulp_shift) -> None:
    x = np.linspace(-3.0, 3.0, 101)
    ref = np.arctan2(x, 0.5)
    with numpy_ulp_shift():
        got = np.arctan2(x, 0.5)
        out = np.empty_like(x)
        np.sin(x, out=out)
        scalar = np.log(2.0)
        zero = np.sin(0.0)
    def down(a: np.ndarray) -> np.ndarray:
        return np.where(a != 0, np.nextafter(a, 0.0), a)  # an exact zero stays

    assert (got != ref).sum() == 100 and ref[50] == 0.0
    np.testing.assert_array_equal(got, down(ref))
    assert (np.abs(got) <= np.abs(ref)).all()  # inside the function's range
    np.testing.assert_array_equal(out, down(np.sin(x)))
    assert scalar == np.nextafter(math.log(2.0), 0.0) and isinstance(scalar, np.float64)
    assert zero == 0.0
    np.testing.assert_array_equal(np.arctan2(x, 0.5), ref)  # undone
    assert isinstance(np.arctan2, np.ufunc)


def _marked() -> dict[str, int]:
    """``{test file: numerics-marked tests}``, from the sources (collecting the whole
    suite would take a minute): a decorated ``def test_``, or every test of a module
    with ``pytestmark`` naming the marker."""
    out = {}
    for p in sorted((ROOT / "tests").glob("test_*.py")):
        src = p.read_text()
        if re.search(r"^pytestmark\b.*numerics", src, re.M):
            n = len(re.findall(r"^def test_", src, re.M))
        else:
            n = len(re.findall(r"^@pytest\.mark\.numerics\n(?:@.*\n)*def test_", src, re.M))
        if n:
            out[p.name] = n
    return out


@pytest.mark.numerics
def test_the_marker_is_on_the_numerics_sensitive_tests() -> None:
    marked = _marked()
    assert sum(marked.values()) >= 30 and len(marked) >= 8, marked
    for name in ("test_fleet_schedule.py", "test_schedule.py", "test_ros_host.py",
                 "test_ros_ticks.py", "test_kernel.py", "test_dispatch.py"):
        assert name in marked, name
    conf = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'"numerics: ', conf)  # declared (--strict-markers)
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'python3 -m pip install -e ".[test]" && python3 -m pytest' in ci
    assert 'NPY_DISABLE_CPU_FEATURES="$features" python3 -m pytest -m numerics' in ci


@pytest.mark.numerics
def test_the_ci_pass_runs_numpys_baseline_kernels() -> None:
    disabled = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").split()
    m = _cpu()
    if disabled:  # this is that pass: the features are off here
        assert not any(m.__cpu_features__.get(f) for f in disabled)  # type: ignore[attr-defined]
        loops = opt_func_info(func_name="^(sin|arctan2|log)$", signature="float64")
        assert all(v["current"].startswith("baseline") for f in loops.values()
                   for v in f.values()), loops
        return
    features = _above_baseline()
    if not features:
        pytest.skip("this CPU has no NumPy SIMD feature above the baseline: the suite "
                    "runs the baseline kernels already")
    code = ("import json; from numpy._core import _multiarray_umath as m; "
            "from numpy.lib.introspect import opt_func_info as o; "
            "print(json.dumps([{f: m.__cpu_features__[f] for f in m.__cpu_dispatch__}, "
            "{k: v['dd']['current'] for k, v in o('^(sin|cos|exp|log)$', 'float64').items()}]))")
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(features)}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=60, check=False)
    assert res.returncode == 0, res.stderr
    assert "cannot disable" not in res.stderr.lower(), res.stderr
    flags, current = json.loads(res.stdout)
    assert not any(flags.values()), flags  # every dispatchable feature off
    here = {k: v["dd"]["current"] for k, v in
            opt_func_info("^(sin|cos|exp|log)$", "float64").items()}
    assert all(c.startswith("baseline") for c in current.values()), current
    if any(not c.startswith("baseline") for c in here.values()):
        assert current != here  # other kernels than this process runs
