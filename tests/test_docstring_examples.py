"""Every ``>>>`` example in the docstrings of ``fccf`` and ``musclealloc`` runs and prints what it
says (pyomeca's rule: a docstring example is a test).

One test per module that has examples; the numbers an example prints are independently known
values (a closed form, a fact of the shipped data), stated in the text around it. NumPy's print
options are fixed here so that the printed arrays do not depend on the machine or on another
test. A second test checks that the key public modules do have examples, so the first cannot
pass by finding none.
"""

import doctest
import importlib
import pkgutil

import numpy as np
import pytest

import fccf
import musclealloc

OPTIONS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _module_names() -> list[str]:
    names = []
    for pkg in (fccf, musclealloc):
        names.append(pkg.__name__)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg.__name__}.")]
    return sorted(set(names))


def _examples(modname: str) -> list[doctest.DocTest]:
    mod = importlib.import_module(modname)
    tests = doctest.DocTestFinder(exclude_empty=True).find(mod, modname)
    return [t for t in tests if t.examples]


MODULES = _module_names()
WITH_EXAMPLES = [m for m in MODULES if _examples(m)]

#: modules whose docstrings must carry examples (the key public API)
KEY_MODULES = (
    "fccf",
    "fccf.bodies.anthropometry",
    "fccf.bodies.human",
    "fccf.bodies.osim",
    "fccf.engine.model",
    "fccf.engine.kinematics",
    "fccf.engine.inverse",
    "fccf.motion.signal",
    "fccf.motion.io",
    "fccf.motion.jointcentres",
    "fccf.gait.pipeline",
    "musclealloc",
    "musclealloc.allocation",
    "musclealloc.muscles.paths",
    "musclealloc.studies.gait",
    "musclealloc.studies.mtu",
    "musclealloc.muscles.mtu",
    "musclealloc.muscles.curves",
    "musclealloc.muscles.sets",
)


@pytest.fixture
def fixed_print_options():
    """NumPy's print options of the examples, restored afterwards."""
    saved = np.get_printoptions()
    np.set_printoptions(precision=6, suppress=True, legacy=False, linewidth=75)
    yield
    np.set_printoptions(**saved)


@pytest.mark.parametrize("modname", WITH_EXAMPLES)
def test_docstring_examples(modname, fixed_print_options, tmp_path, monkeypatch):
    """Run the module's examples; fail with doctest's report of every failed example."""
    monkeypatch.chdir(tmp_path)  # an example that writes a file writes it here
    runner = doctest.DocTestRunner(optionflags=OPTIONS)
    out: list[str] = []
    for test in _examples(modname):
        test.globs = {"np": np, **test.globs}
        runner.run(test, out=out.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(out)


def test_key_modules_have_examples():
    """The key public modules have examples, so the doctest test cannot pass vacuously."""
    assert set(KEY_MODULES) <= set(MODULES), sorted(set(KEY_MODULES) - set(MODULES))
    lacking = [m for m in KEY_MODULES if m not in WITH_EXAMPLES]
    assert not lacking, f"no docstring examples in {', '.join(lacking)}"


def test_a_failing_example_fails():
    """The runner used above does report a wrong output (the test can fail)."""
    def wrong():
        """
        >>> 1 + 1
        3
        """

    runner = doctest.DocTestRunner(optionflags=OPTIONS)
    for test in doctest.DocTestFinder().find(wrong, "wrong"):
        runner.run(test, out=lambda s: None)
    assert runner.summarize(verbose=False).failed == 1
