import os
import re
import sys
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def python_writes_bytecode_for_the_suite() -> bool:
    """Let the suite's Python processes keep bytecode (``__pycache__`` beside the sources,
    git-ignored) even where ``PYTHONDONTWRITEBYTECODE`` is set, as in many containers. The
    suite starts dozens of Python processes (the xdist workers, Dask schedulers and
    workers, ``python -m slipcas`` runs), and each would otherwise compile the package and
    rewrite the test modules from source again: about 40 s of CPU on 2 cores, a tenth of the
    suite. Only this process and the processes it starts are affected; returns whether the
    variable was set."""
    was_set = os.environ.pop("PYTHONDONTWRITEBYTECODE", None) is not None
    sys.dont_write_bytecode = False
    return was_set


python_writes_bytecode_for_the_suite()


#: the package's source folders (as checked out; the package is installed from them)
PACKAGE_DIRS = tuple(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), d) + os.sep
                     for d in ("slipcas", "control", "identification"))


def casadi_numpy_calls_fail_in_the_package() -> bool:
    """Make CasADi's "a numpy function was called on a casadi value" FutureWarning an
    error when the call comes from the package's own code (tests may still do it, and only
    see the warning). CasADi issues it from one constant line of its own, so the caller is
    found on the stack: the first frame outside casadi and numpy. Returns False when this
    casadi has no such warning."""
    try:
        import casadi.casadi as cc
    except ImportError:  # pragma: no cover
        return False
    original = getattr(cc, "_warn_preserve_type", None)
    if original is None or getattr(original, "_slipcas_guard", False):
        return original is not None
    skip = (os.sep + "casadi" + os.sep, os.sep + "numpy" + os.sep)

    def guarded():
        import sys

        f = sys._getframe(1)
        while f is not None and any(s in f.f_code.co_filename for s in skip):
            f = f.f_back
        where = os.path.abspath(f.f_code.co_filename) if f is not None else ""
        if where.startswith(PACKAGE_DIRS):
            raise FutureWarning(f"{where}:{f.f_lineno}: a numpy function was called on a casadi value "
                                f"in the package (CasADi issue 2959): convert with np.asarray first or "
                                f"use the casadi function")
        original()

    guarded._slipcas_guard = True
    cc._warn_preserve_type = guarded
    return True


def pytest_configure(config):
    """Compiled libraries of the test session go to a cache folder of the suite's own, not
    ``~/.cache/slipcas``: whether a test runs compiled C or the CasADi VM (``compiled="auto"``
    uses the exact predictor compiled only if it is cached) must not depend on what the user
    compiled before. The folder is ``.pytest_cache/d/slipcas-libs`` and is reused across runs
    (libraries are keyed by a hash of their Function, so a reused one is always the right
    one; rebuilding the few the suite compiles costs about 1.5 s). ``SLIPCAS_TEST_CACHE``
    names another folder; without the pytest cache (``-p no:cacheprovider``) a fresh
    temporary folder is used."""
    folder = os.environ.get("SLIPCAS_TEST_CACHE")
    if not folder:
        cache = getattr(config, "cache", None)
        if cache is not None:
            folder = str(cache.mkdir("slipcas-libs"))
        else:
            folder = tempfile.mkdtemp(prefix="slipcas-test-libs-")
    os.makedirs(folder, mode=0o700, exist_ok=True)
    os.chmod(folder, 0o700)  # the cache refuses folders others can write to
    os.environ["SLIPCAS_CACHE"] = folder
    casadi_numpy_calls_fail_in_the_package()


@pytest.fixture(scope="session")
def slip():
    import slipcas

    return slipcas.Slip()


@pytest.fixture(scope="session")
def tdslip():
    import slipcas

    return slipcas.TdSlip()


#: checks that run in the slow set (``-m slow``) to keep the default set within CI's 3 minutes
#: on 2 cores, each with what keeps covering it in the default set. ``*`` matches any text.
SLOW_CASES = {
    "tests/test_firmware.py::test_strict_arm_build[*-mps2-an500-*]":
        "the Cortex-M4F builds of the same files (the target board); the M7 board in test_systick_counts_instructions",
    "tests/test_firmware.py::test_aas_loop_on_qemu_matches_*[*-mps2-an500*]": "the Cortex-M4F runs",
    "tests/test_types.py::test_mypy_is_clean_on_the_public_modules":
        "nothing: mypy takes 10 s cold, run it with -m slow or tests/test_types.py",
    "tests/test_cluster.py::test_shipped_library_installed_on_every_worker": "every cluster study ships them",
    "tests/test_robot_constants_cli.py::test_table_with_leg_mass_reaches_the_goal_of_the_robot":
        "the codegen case with leg mass",
    "tests/test_approx_options.py::test_accuracy_command_small_run": "test_cli_matrix's accuracy cases",
    "tests/test_cache_cli_errors.py::test_viability_with_its_cache_under_a_file_blames_the_cache":
        "the other commands' cache cases",
    "tests/test_identification_fit_verdicts.py::test_input_types_give_the_same_fit": "the log-format tests",
    "tests/test_firmware.py::test_make_firmware_target": "the strict builds and QEMU runs build the same files",
    "tests/test_gallery.py::test_identify_rosbag": "tests/test_rosbag_io.py, test_rosbag_cli.py",
    "tests/test_adaptive_acceptance.py::test_headline_errors_against_scipy_plant[tdslip]": "the SLIP case",
    "tests/test_exact_map_tangent.py::test_return_map_jacobian_uses_tangents_and_equals_ad[tdslip]": "the SLIP case",
    "tests/test_exact_map_tangent.py::test_tangents_equal_ad_of_the_map_and_values_equal_the_map[looped-tdslip]":
        "the SLIP case",
    "tests/test_codegen_precision.py::test_fuzz_finite_on_every_status[slip-double-aas]": "the TD-SLIP single fuzz",
    "tests/test_codegen_precision.py::test_issue_cases_are_finite[double]": "the single case",
}
_SLOW_CASES = re.compile("|".join(re.escape(k).replace(r"\*", ".*") for k in SLOW_CASES))


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _SLOW_CASES.fullmatch(item.nodeid):
            item.add_marker(pytest.mark.slow)
