"""Every scenario of ``scenarios/`` gives the same numbers as the saved golden digests.

The digests (``tests/data/golden/digests.json``, written by ``make_golden.py`` there from the
code before the library refactor of issue 14) hold, per output table, the columns, the row count
and per column the NaN count, min, max, mean and five rows at full precision, and every
number and text of ``summary.json`` but the timings and paths (``tests/golden.py``).

Tolerance: ``|new - old| <= 1e-9 max(|new|, |old|) + 1e-9 s`` (``s`` the column's largest
|value|). Two runs of the same code give byte-identical digests (every solver used is
deterministic), so any difference is a change of the numbers; 1e-9 leaves room only for the
10-significant-digit rounding of ``%.10g`` CSVs flipping on a last-bit change. Round-off
quantities (equation residuals, duality gaps, KKT errors, ~1e-15) must stay below
max(1e-8, 100 x the saved value).
"""

import json

import golden
import pytest

_DIGESTS = json.loads(golden.golden_file().read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every scenario, run once into a temporary folder."""
    return golden.run_all(tmp_path_factory.mktemp("golden"))


def test_same_scenarios(runs):
    """The scenarios of scenarios/ are those of the fixture (a new scenario needs a digest)."""
    assert sorted(runs) == sorted(_DIGESTS)


@pytest.mark.parametrize("name", sorted(_DIGESTS))
def test_same_numbers(runs, name):
    """The outputs of one scenario agree with its golden digest."""
    diffs = golden.compare(golden.digest(runs[name]), _DIGESTS[name])
    assert not diffs, f"{name}: {len(diffs)} differences:\n" + "\n".join(diffs[:30])


def test_compare_sees_a_change(runs):
    """The comparison is not vacuous: a digest with one number moved by 1e-7 differs."""
    d = golden.digest(runs["winter_gait"])
    stats = d["tables"]["joint_moments.csv"]["stats"]["ankle_Nm"]
    stats[2] *= 1 + 1e-7
    assert golden.compare(d, _DIGESTS["winter_gait"])


def test_check_values_compare_at_their_threshold_scale():
    """A check's value is compared at the scale of its threshold (a residual check: ε plus
    round-off): a last-digit round-off change passes, a change of 1e-7 of the threshold fails;
    a value with no numeric threshold beside it is compared digit for digit (RTOL)."""
    old = _DIGESTS["gait10dof18musc_walk"]
    key = next(k for k, v in old["summary"].items()
               if k.endswith(".name") and str(v).endswith(": residual"))[: -len("name")] + "value"
    assert old["summary"][key] > 1e-5  # the band edge ε = 1e-4 plus round-off
    threshold = old["summary"][key[: -len("value")] + "threshold"]

    def moved(by: float) -> dict:
        new = json.loads(json.dumps(old))
        new["summary"][key] += by
        return new

    assert not golden.compare(moved(2e-12), old)
    assert golden.compare(moved(1e-7 * threshold), old)
    assert not golden._close(1.0 + 2e-9, 1.0, "x.value", False, 0.0)  # on its own scale
    assert golden._close(1.0 + 2e-9, 1.0, "x.value", False, 10.0)  # at a threshold 10
