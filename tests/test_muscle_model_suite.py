"""The muscle-model suite (scenarios/muscle_model/): every scenario against its closed form.

The CSV files carry 10 significant digits (output.float_format "%.10g"), so "exact" values are
compared with rtol = 1e-9.

The suite is run once through the command line (``musclealloc run .../suite.toml``, reports off
to keep the test short) and every check below reads the output files only. The expectations are
derived here from the scenario, model and muscle-set files with plain geometry and the published
Thelen (2003) curves, independently of the package's path and MTU code.

Geometry of the forearm pendulum (scenarios/models/forearm.toml): the upper arm hangs from the
shoulder at the origin, ``u_upper = (0, −1)``, ``u_upper⊥ = (1, 0)``; the elbow is at
``E = (0, −0.30)``; the forearm's absolute angle is ``φ = θ − 90°`` with θ the elbow driver's
relative angle, ``u_f = (cos φ, sin φ)``, ``u_f⊥ = (−sin φ, cos φ)``. A path point ``(d, n)`` of
segment ``upper_arm`` is at ``(n, −d)`` (reference origin: the shoulder), one of ``forearm`` at
``E + d u_f + n u_f⊥`` (reference origin: the elbow).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
SUITE_DIR = ROOT / "scenarios" / "muscle_model"
MODELS = ROOT / "scenarios" / "models"
G = 9.81
EPS = 1e-4  # allocation.epsilon of the scenarios (N·m)

# Thelen (2003) constants
GAMMA, K_PE, EPS0, AF, FLEN = 0.45, 5.0, 0.6, 0.25, 1.4


def f_l(l: np.ndarray) -> np.ndarray:
    """Active force–length, exp(−(l̃ − 1)²/γ)."""
    return np.exp(-((np.asarray(l) - 1.0) ** 2) / GAMMA)


def f_pe(l: np.ndarray) -> np.ndarray:
    """Passive force–length, (exp(k (l̃ − 1)/ε0) − 1)/(e^k − 1) for l̃ > 1, else 0."""
    l = np.asarray(l, float)
    return np.where(l > 1.0, np.expm1(K_PE * (l - 1.0) / EPS0) / math.expm1(K_PE), 0.0)


def f_v(v: np.ndarray) -> np.ndarray:
    """Force–velocity at a = 1: Hill's hyperbola when shortening, Thelen's lengthening branch."""
    v = np.asarray(v, float)
    c = (2.0 + 2.0 / AF) / (FLEN - 1.0)
    short = (1.0 + v) / (1.0 - v / AF)
    length = (1.0 + c * FLEN * v) / (1.0 + c * v)
    return np.where(v <= -1.0, 0.0, np.where(v <= 0.0, short, length))


# --------------------------------------------------------------------------------------------
# the suite, run once
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("muscle_model")
    code = main(["run", str(SUITE_DIR / "suite.toml"), "--out", str(out), "--quiet",
                 "--set", "output.report=false"])
    assert code == 0
    return out


def read(runs: Path, scenario: str, name: str) -> pd.DataFrame:
    return pd.read_csv(runs / scenario / name)


def allocations(runs: Path, scenario: str) -> dict[str, dict[str, pd.DataFrame]]:
    out = {}
    for folder in sorted((runs / scenario / "allocation").iterdir()):
        out[folder.name] = {f: pd.read_csv(folder / f"{f}.csv")
                            for f in ("activations", "forces", "frames")}
    return out


def toml(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))


def test_every_scenario_of_the_folder_ran(runs: Path):
    names = sorted(p.stem for p in SUITE_DIR.glob("*.toml") if p.name != "suite.toml")
    assert names == sorted(p.name for p in runs.iterdir() if not p.name.startswith("."))
    for name in names:
        s = json.loads((runs / name / "summary.json").read_text())
        assert s["status"] == "complete", name


# --------------------------------------------------------------------------------------------
# MTU-only scenarios
# --------------------------------------------------------------------------------------------
def _set_params(name: str) -> dict:
    doc = toml(ROOT / "src" / "musclealloc" / "data" / "muscles" / "gait2392_ankle.toml")
    base = name.removesuffix("_r")
    (m,) = [m for m in doc["muscles"] if m["name"] == base]
    return m


def _cos_alpha(lm: np.ndarray, alpha0: float) -> np.ndarray:
    """Constant-thickness pennation: l̃ sin α = sin α_o."""
    return np.sqrt(1.0 - (math.sin(alpha0) / lm) ** 2)


def test_isometric_force_length(runs: Path):
    """F = F0 cos α (a f_L(l) + f_PE(l)) with l = l_m/l_o and cos α = √(1 − (sin α_o / l)²)
    (rigid tendon, constant fibre thickness), at a ∈ {0, 0.5, 1}. The fibres' active force
    F0 f_L peaks at l = 1 with F0 (there α = α_o); along the tendon the peak moves to l > 1, as
    cos α grows with the fibre length."""
    c = read(runs, "isometric_force_length", "curves.csv")
    p = _set_params("soleus_r")
    f0, a0 = p["max_isometric_force_N"], p["pennation_at_optimal_rad"]
    assert set(c["activation"]) == {0.0, 0.5, 1.0}
    assert set(c["muscle"]) == {"soleus_r"}
    lm, a = c["lm_norm"].to_numpy(), c["activation"].to_numpy()
    cos_a = _cos_alpha(lm, a0)
    expect = f0 * cos_a * (a * f_l(lm) + f_pe(lm))
    np.testing.assert_allclose(c["force_N"], expect, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(c["cos_alpha"], cos_a, rtol=1e-9)
    np.testing.assert_allclose(c["f_L"], f_l(lm), rtol=1e-9)
    np.testing.assert_allclose(c["vm_norm"], 0.0, atol=1e-15)
    full = c[c["activation"] == 1.0]
    fibre = full["f_active_N"] / full["cos_alpha"]  # the fibres' active force, F0 f_L
    peak = full.loc[fibre.idxmax()]
    assert peak["lm_norm"] == pytest.approx(1.0)
    assert fibre.max() == pytest.approx(f0, rel=1e-9)
    assert peak["cos_alpha"] == pytest.approx(math.cos(a0), rel=1e-9)
    zero = c[c["activation"] == 0.0]
    np.testing.assert_allclose(zero["force_N"], zero["f_passive_N"], rtol=1e-9)


def test_force_velocity(runs: Path):
    """At l̃ = 1 (α = α_o, no passive force): F = a F0 cos α_o f_V(ṽ), f_V(−1) = 0, f_V(0) = 1,
    Hill's hyperbola (1 + ṽ)/(1 − ṽ/A_f) when shortening, (1 + c F_len ṽ)/(1 + c ṽ),
    c = (2 + 2/A_f)/(F_len − 1), when lengthening."""
    c = read(runs, "force_velocity", "curves.csv")
    p = toml(SUITE_DIR / "force_velocity.toml")["muscles"]["parameters"]
    f0, a0 = p["max_isometric_force_N"], p["pennation_at_optimal_rad"]
    v, a = c["vm_norm"].to_numpy(), c["activation"].to_numpy()
    np.testing.assert_allclose(c["lm_norm"], 1.0, rtol=1e-9)
    np.testing.assert_allclose(c["force_N"], a * f0 * math.cos(a0) * f_v(v), rtol=1e-9,
                               atol=1e-9)
    full = c[c["activation"] == 1.0].set_index("vm_norm")
    assert full.loc[-1.0, "force_N"] == pytest.approx(0.0, abs=1e-9)
    assert full.loc[0.0, "force_N"] == pytest.approx(f0 * math.cos(a0), rel=1e-9)
    assert full.loc[1.0, "f_V"] == pytest.approx(36.0 / 26.0, rel=1e-9)
    # the fibre velocity is the MTU velocity projected on the fibres: v_m = v_mt cos α
    np.testing.assert_allclose(c["fiber_velocity_m_per_s"],
                               c["v_mt_m_per_s"] * c["cos_alpha"], rtol=1e-9, atol=1e-15)


def test_passive_stretch(runs: Path):
    """a = 0: F = F0 cos α f_PE(l̃), zero at l̃ = 1 and F0 cos α at 60 % strain (l̃ = 1.6)."""
    c = read(runs, "passive_stretch", "curves.csv")
    p = _set_params("tib_ant_r")
    f0, a0 = p["max_isometric_force_N"], p["pennation_at_optimal_rad"]
    lm = c["lm_norm"].to_numpy()
    cos_a = _cos_alpha(lm, a0)
    np.testing.assert_allclose(c["force_N"], f0 * cos_a * f_pe(lm), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(c["f_active_N"], 0.0, atol=0.0)
    assert c["force_N"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert c["force_N"].iloc[-1] == pytest.approx(f0 * cos_a[-1], rel=1e-9)
    assert np.all(np.diff(c["force_N"]) > 0)


# --------------------------------------------------------------------------------------------
# the forearm pendulum
# --------------------------------------------------------------------------------------------
class Arm:
    """Closed-form geometry and statics of scenarios/models/forearm.toml."""

    def __init__(self) -> None:
        model = toml(MODELS / "forearm.toml")
        bodies = {b["name"]: b for b in model["bodies"]}
        self.m_f = bodies["forearm"]["mass"]
        pts = bodies["forearm"]["points"]
        self.hand = pts["hand"][0] - pts["elbow"][0]  # 0.30 m from the elbow
        self.com = -pts["elbow"][0]  # 0.15 m
        up = bodies["upper_arm"]["points"]
        self.E = np.array([0.0, -(up["elbow"][0] - up["shoulder"][0])])
        self.muscles = {m["name"]: m for m in toml(MODELS / "elbow_muscles.toml")["muscles"]}

    def point(self, seg: str, d: float, n: float, theta: float) -> np.ndarray:
        if seg == "upper_arm":
            return np.array([n, -d])
        phi = theta - math.pi / 2
        u = np.array([math.cos(phi), math.sin(phi)])
        return self.E + d * u + n * np.array([-u[1], u[0]])

    def path(self, name: str, theta: float) -> list[np.ndarray]:
        return [self.point(p["segment"], p["d_m"], p["n_m"], theta)
                for p in self.muscles[name]["path"]]

    def length(self, name: str, theta: float) -> float:
        pts = self.path(name, theta)
        return float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)))

    def arm(self, name: str, theta: float) -> float:
        """CCW moment on the forearm per newton: (P − E) × e for the segment A → P that spans
        the elbow (A on the upper arm, P on the forearm, e = (A − P)/|A − P| the pull on P)."""
        m = self.muscles[name]
        pts = self.path(name, theta)
        k = [p["segment"] for p in m["path"]].index("forearm")
        a, p = pts[k - 1], pts[k]
        e = (a - p) / np.linalg.norm(a - p)
        r = p - self.E
        return float(r[0] * e[1] - r[1] * e[0])

    def strength(self, name: str, theta: float) -> tuple[float, float]:
        """(f_ce, f_pe) at rest (v = 0, no pennation): F0 f_L(l̃), F0 f_PE(l̃)."""
        m = self.muscles[name]
        lt = (self.length(name, theta) - m["tendon_slack_length_m"]) / m["optimal_fiber_length_m"]
        f0 = m["max_isometric_force_N"]
        return float(f0 * f_l(lt)), float(f0 * f_pe(lt))

    def moment(self, theta: float, fy: float) -> float:
        """Elbow flexion moment the muscles must supply: gravity on the forearm's centre of mass
        and a vertical hand force ``fy`` (N, + up): m g x_c − fy x_h, x = distance · cos φ."""
        c = math.cos(theta - math.pi / 2)
        return self.m_f * G * self.com * c - fy * self.hand * c


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm()


def _static(scenario: str) -> tuple[np.ndarray, np.ndarray]:
    """(θ rad, fy N) per frame of a static scenario."""
    doc = toml(SUITE_DIR / f"{scenario}.toml")
    th = np.atleast_1d(np.deg2rad(np.asarray(doc["motion"]["drivers"]["elbow"], float)))
    fy = np.array([f[1] for f in doc["loads"][0]["force_N"]], float)
    return np.broadcast_to(th, fy.shape).copy(), fy


def _check_common(frames: pd.DataFrame) -> None:
    assert set(frames["status"]) == {"optimal"}
    assert frames["eom_residual"].max() < 1e-8
    assert frames["bound_violation"].max() < 1e-7


def test_single_flexor_is_determinate(runs: Path, arm: Arm):
    """One muscle, one balanced driver: the equation of motion of the elbow fixes the force up to
    the balance tolerance, F r = M − λ* with |λ*| <= ε. Both criteria grow with F, so the optimum
    takes the smallest force: F = (M − ε)/r, and a = (F − f_pe)/f_ce."""
    th, fy = _static("single_flexor")
    res = allocations(runs, "single_flexor")
    assert set(res) == {"cubic__NATIVE", "minmax__NATIVE"}
    jm = read(runs, "single_flexor", "joint_moments.csv")
    M = np.array([arm.moment(t, f) for t, f in zip(th, fy, strict=True)])
    np.testing.assert_allclose(jm["elbow_Nm"], M, rtol=1e-9, atol=1e-12)
    r = np.array([arm.arm("flexor", t) for t in th])
    fce, fpe = np.array([arm.strength("flexor", t) for t in th]).T
    assert np.all(r > 0.02)
    for data in res.values():
        _check_common(data["frames"])
        F = data["forces"]["flexor"].to_numpy()
        np.testing.assert_allclose(F, (M - EPS) / r, rtol=1e-12)
        np.testing.assert_allclose(data["activations"]["flexor"], (F - fpe) / fce, rtol=1e-12)


def test_synergists_closed_forms(runs: Path, arm: Arm):
    """Two flexors with moment arms r_i and strengths N_i = f_ce,i (= F0_i at 90°, no passive
    force) share the moment: Σ r_i N_i a_i = M − ε (as for one muscle, the optimum uses the
    balance tolerance to its edge; write M' = M − ε).

    * min/max: min β s.t. a_i <= β: both bind at the optimum (lowering either would need the
      other above β), so a_1 = a_2 = β = M' / Σ r_i N_i, i.e. equal F/N.
    * cubic: stationarity of Σ a_i³ − μ (Σ r_i N_i a_i − M') gives 3 a_i² = μ r_i N_i, so
      a_i = c √(r_i N_i) with c = M' / Σ_j r_j N_j √(r_j N_j); hence a_1/a_2 = √(r_1N_1/(r_2N_2)).
    The scenario tightens CLARABEL's gap tolerances: Σa³ is flat at small a, and the default
    1e-8 leaves the activations ~1e-5 off.
    """
    th, fy = _static("synergists")
    names = ("flexor", "flexor2")
    r = np.array([arm.arm(n, th[0]) for n in names])
    N = np.array([arm.strength(n, th[0])[0] for n in names])
    f0 = np.array([arm.muscles[n]["max_isometric_force_N"] for n in names])
    np.testing.assert_allclose(N, f0, rtol=1e-9)  # optimal fibre length at 90°
    M = np.array([arm.moment(t, f) for t, f in zip(th, fy, strict=True)])
    res = allocations(runs, "synergists")
    mm = res["minmax__NATIVE"]["activations"][list(names)].to_numpy()
    cu = res["cubic__NATIVE"]["activations"][list(names)].to_numpy()
    Mp = M - EPS
    beta = Mp / (r @ N)
    np.testing.assert_allclose(mm, np.stack([beta, beta], axis=1), rtol=1e-8)
    w = np.sqrt(r * N)
    cubic = Mp[:, None] * w[None, :] / np.sum(r * N * w)
    np.testing.assert_allclose(cu, cubic, rtol=1e-6)
    np.testing.assert_allclose(cu[:, 0] / cu[:, 1], math.sqrt(r[0] * N[0] / (r[1] * N[1])),
                               rtol=1e-6)
    for data in res.values():
        _check_common(data["frames"])


def test_antagonists_only_the_agonist(runs: Path, arm: Arm):
    """Flexor (r_f > 0) and extensor (r_e < 0): r_f F_f + r_e F_e = M. With no passive force,
    any F_e > 0 forces F_f up by |r_e| F_e / r_f, raising both Σa³ and max F/N, so the optimum
    has the antagonist at zero and the agonist at the edge of the balance tolerance:
    F_f = max(M − ε, 0)/r_f, F_e = max(−M − ε, 0)/|r_e| (M changes sign when the hand is pushed
    up)."""
    th, fy = _static("antagonists")
    rf, re = arm.arm("flexor", th[0]), arm.arm("extensor", th[0])
    assert rf > 0 > re
    M = np.array([arm.moment(t, f) for t, f in zip(th, fy, strict=True)])
    assert M.min() < 0 < M.max()
    res = allocations(runs, "antagonists")
    for key, data in res.items():
        _check_common(data["frames"])
        F = data["forces"]
        # an interior-point solution leaves the criterion-flat inactive muscle at a ~ 1e-7
        # (cubic), and min/max's tie-break stage (an interior-point QP) at ~ 1e-8 N
        atol = 1e-3 if key.startswith("cubic") else 1e-6
        np.testing.assert_allclose(F["flexor"], np.maximum(M - EPS, 0) / rf, rtol=1e-6,
                                   atol=atol)
        np.testing.assert_allclose(F["extensor"], np.maximum(-M - EPS, 0) / -re, rtol=1e-6,
                                   atol=atol)


def test_via_point_moment_arm(runs: Path, arm: Arm):
    """The moment arm of a path with a via point is that of its segment that spans the joint,
    r = (P − E) × e, and equals −dl_mt/dθ (virtual work: dθ of the forearm shortens the path by
    r dθ). Checked against the five-point central difference of the written l_mt over the 1°
    steps h (truncation h⁴ l⁽⁵⁾/30 ~ 1e-9 m; rounding of the 10-digit l_mt ~ 1e-11/h), and against
    the closed-form geometry. The problem is determinate and the criterion grows with the force,
    so F r = M − ε (the balance |λ*| <= ε is used to its edge), M being the elbow moment of
    inverse dynamics, here m g x_c cos φ (constant angular velocity: the spline of linearly
    spaced angles has θ'' = 0)."""
    doc = toml(SUITE_DIR / "via_point.toml")
    d = doc["motion"]["drivers"]["elbow"]
    th = np.deg2rad(np.linspace(d["start"], d["stop"], d["num"]))
    geo = read(runs, "via_point", "muscle_geometry.csv")
    l, r = geo["via_flexor_lmt_m"].to_numpy(), geo["via_flexor_r_elbow_m"].to_numpy()
    assert len(l) == len(th) and len(arm.muscles["via_flexor"]["path"]) == 3
    np.testing.assert_allclose(l, [arm.length("via_flexor", t) for t in th], rtol=1e-9)
    np.testing.assert_allclose(r, [arm.arm("via_flexor", t) for t in th], rtol=1e-9, atol=1e-12)
    h = th[1] - th[0]
    dl = (-l[4:] + 8.0 * l[3:-1] - 8.0 * l[1:-3] + l[:-4]) / (12.0 * h)
    np.testing.assert_allclose(r[2:-2], -dl, rtol=0.0, atol=1e-7)
    jm = read(runs, "via_point", "joint_moments.csv")
    M = np.array([arm.moment(t, 0.0) for t in th])
    np.testing.assert_allclose(jm["elbow_Nm"], M, rtol=1e-6, atol=1e-8)
    (data,) = allocations(runs, "via_point").values()
    _check_common(data["frames"])
    F = data["forces"]["via_flexor"].to_numpy()
    np.testing.assert_allclose(F * r, jm["elbow_Nm"] - EPS, rtol=1e-7, atol=1e-9)


def test_overload_reports_reserves(runs: Path, arm: Arm, tmp_path: Path):
    """Capacity C = Σ r_i N_i (a = 1). Frames with M <= C: no reserve and the synergists'
    closed form; frames with M > C: every muscle at a = 1 and the reserve supplies the rest,
    ρ = M − C − ε (the L1 penalty w|ρ| with w = 1000 per N·m outweighs any muscle cost, and the
    balance only needs |λ* + ρ| <= ε). Without
    reserves the same frames are infeasible and the others unchanged."""
    th, fy = _static("overload")
    names = ("flexor", "flexor2")
    r = np.array([arm.arm(n, th[0]) for n in names])
    N = np.array([arm.strength(n, th[0])[0] for n in names])
    C = float(r @ N)
    M = np.array([arm.moment(t, f) for t, f in zip(th, fy, strict=True)])
    over = M > C
    assert over.any() and (~over).any()
    res = allocations(runs, "overload")
    for data in res.values():
        frames = data["frames"]
        assert set(frames["status"]) == {"optimal"}
        rho = frames["reserve_elbow_Nm"].to_numpy()
        np.testing.assert_allclose(rho[~over], 0.0, atol=1e-6)
        np.testing.assert_allclose(rho[over], M[over] - C, rtol=1e-7, atol=2 * EPS)
        act = data["activations"][list(names)].to_numpy()
        np.testing.assert_allclose(act[over], 1.0, atol=1e-7)
    beta = M[~over] / C
    mm = res["minmax__NATIVE"]["activations"][list(names)].to_numpy()[~over]
    beta = (M[~over] - EPS) / C
    np.testing.assert_allclose(mm, np.stack([beta, beta], axis=1), rtol=1e-7)
    summary = json.loads((runs / "overload" / "summary.json").read_text())
    for stats in summary["allocations"].values():
        assert stats["max_abs_reserve_Nm"] == pytest.approx(M.max() - C, abs=2 * EPS)

    # the same scenario without reserves: the overloaded frames are infeasible
    code = main(["run", str(SUITE_DIR / "overload.toml"), "--out", str(tmp_path), "--quiet",
                 "--set", "allocation.reserves=false", "--set", "output.report=false"])
    assert code == 3  # (a run with infeasible frames is flagged, not complete)
    assert json.loads((tmp_path / "overload" / "summary.json").read_text())["status"] == "flagged"
    for data in allocations(tmp_path, "overload").values():
        status = data["frames"]["status"].to_numpy()
        assert set(status[over]) == {"infeasible"}
        assert set(status[~over]) == {"optimal"}
        assert data["forces"].loc[over, list(names)].isna().all().all()
        # the infeasibility certificate: the elbow cannot be balanced in the flexion direction;
        # required M − ε (the band's near edge), the most the flexors make C = Σ r N (a = 1)
        fr = data["frames"]
        assert set(fr.loc[over, "shortfall_joint"]) == {"elbow"}
        assert len(set(fr.loc[over, "shortfall_direction"])) == 1
        np.testing.assert_allclose(np.abs(fr.loc[over, "shortfall_required_Nm"]), M[over] - EPS,
                                   rtol=1e-9)
        np.testing.assert_allclose(np.abs(fr.loc[over, "shortfall_capacity_Nm"]), C, rtol=1e-9)
        assert fr.loc[~over, "shortfall_required_Nm"].isna().all()


@pytest.mark.parametrize("scenario", ["single_flexor", "synergists", "antagonists", "via_point"])
def test_every_solver_returns_the_same_activations(scenario: str, tmp_path: Path):
    """Each allocation scenario of the suite run with every installed solver: after the exact
    polish, every solver's activations equal NATIVE's to 1e-9 on every frame (cubic: CLARABEL,
    SCS; quadratic: CLARABEL, OSQP, SCS; min/max with its tie-break: HIGHS, CLARABEL, SCS),
    and every frame is optimal."""
    solvers = {"cubic": ["NATIVE", "CLARABEL", "SCS"],
               "quadratic": ["NATIVE", "CLARABEL", "OSQP", "SCS"],
               "minmax": ["NATIVE", "HIGHS", "CLARABEL", "SCS"]}
    sets = ["--set", 'allocation.criteria=["cubic","quadratic","minmax"]',
            "--set", "output.report=false", "--set", 'output.float_format="%.17g"']
    for crit, names in solvers.items():
        sets += ["--set", f"allocation.solvers.{crit}=" + "[" + ",".join(f'"{n}"' for n in
                                                                         names) + "]"]
    assert main(["run", str(SUITE_DIR / f"{scenario}.toml"), "--out", str(tmp_path), "--quiet",
                 *sets]) == 0
    res = allocations(tmp_path, scenario)
    for crit, names in solvers.items():
        ref = res[f"{crit}__NATIVE"]["activations"].iloc[:, 2:].to_numpy()
        for name in names[1:]:
            data = res[f"{crit}__{name}"]
            assert set(data["frames"]["status"]) == {"optimal"}, (crit, name)
            np.testing.assert_allclose(data["activations"].iloc[:, 2:].to_numpy(), ref,
                                       rtol=0, atol=1e-9, err_msg=f"{crit} {name}")


def test_static_postures_far_apart_stay_on_their_branch(arm: Arm, tmp_path: Path):
    """Static postures 160° and 80° apart (elbow 10°, 170°, 90°): each frame's forearm angle is
    −90° + elbow and its moment the closed form (Arm.moment). Newton from the previous posture
    had landed on the other root of sin(θ_ij − θ) = 0, the forearm at θ + 180° (−100° for 80°,
    then 180° for 0°), with the moments of that posture, in a run called complete."""
    text = (SUITE_DIR / "single_flexor.toml").read_text()
    text = text.replace("drivers = { elbow = [60.0, 60.0, 60.0, 90.0, 90.0, 90.0, 120.0, 120.0, "
                        "120.0] }", "drivers = { elbow = [10.0, 170.0, 90.0] }")
    i = text.index("[[loads]]")
    j = text.index("[muscles]")
    text = text[:i] + text[j:]
    text = text.replace('"../models/', f'"{MODELS}/')
    scn = tmp_path / "far.toml"
    scn.write_text(text)
    assert main(["run", str(scn), "--out", str(tmp_path / "out"), "--quiet",
                 "--set", "output.report=false", "--allow-failed-checks"]) == 0
    run = tmp_path / "out" / "far"
    kin = pd.read_csv(run / "kinematics.csv")
    elbow = np.array([10.0, 170.0, 90.0])
    np.testing.assert_allclose(kin["forearm_angle_deg"], elbow - 90.0, atol=1e-9)
    jm = pd.read_csv(run / "joint_moments.csv")
    M = [arm.moment(math.radians(e), 0.0) for e in elbow]
    np.testing.assert_allclose(jm["elbow_Nm"], M, rtol=1e-9, atol=1e-12)


def test_a_muscle_slack_in_every_frame_is_said(tmp_path: Path):
    """A forearm muscle whose path (about 0.25 m) is shorter than its 0.50 m tendon slack
    length in every posture: its force is 0 (``on_slack = "zero"``, the default), which had
    passed without a word; the run's notes now say so (rigid tendon: slack when
    l_mt <= l_ts)."""
    repo = Path(__file__).resolve().parents[1]
    mset = tmp_path / "arm.toml"
    mset.write_text("""name = "arm"
[[muscles]]
name = "flexor"
max_isometric_force_N = 1000.0
optimal_fiber_length_m = 0.10
tendon_slack_length_m = 0.14
pennation_at_optimal_rad = 0.0
path = [{ segment = "upper_arm", d_m = 0.05, n_m = 0.02 },
        { segment = "forearm", d_m = 0.04, n_m = 0.01 }]
[[muscles]]
name = "slackone"
max_isometric_force_N = 1000.0
optimal_fiber_length_m = 0.10
tendon_slack_length_m = 0.50
pennation_at_optimal_rad = 0.0
path = [{ segment = "upper_arm", d_m = 0.25, n_m = 0.02 },
        { segment = "forearm", d_m = 0.20, n_m = 0.01 }]
""")
    scn = tmp_path / "slack.toml"
    scn.write_text(f"""[model]
file = "{repo / 'scenarios' / 'models' / 'forearm.toml'}"
[motion]
time_s = {{ start = 0.0, stop = 1.0, num = 5 }}
static = true
angle_unit = "deg"
drivers = {{ elbow = {{ start = 60.0, stop = 100.0, num = 5 }} }}
[muscles]
file = "{mset}"
bodies = {{ upper_arm = "upper_arm", forearm = "forearm" }}
[allocation]
criteria = ["cubic"]
balanced = ["elbow"]
""")
    assert main(["run", str(scn), "--out", str(tmp_path / "out"), "--quiet",
                 "--set", "output.report=false"]) in (0, 3)
    notes = json.loads((tmp_path / "out" / "slack" / "summary.json").read_text())["notes"]
    assert ("muscle 'slackone' is slack (its path shorter than its tendon slack length 0.5 m) "
            "in every frame: no force there") in notes
    assert not any("'flexor' is slack" in n for n in notes)


def test_a_model_in_millimetres_names_the_stretched_fibre(tmp_path: Path):
    """The forearm model written in mm (poses and points ×1000; the muscle file in m): the
    flexor spans the 300 "m" upper arm, its fibre ~3000 optimal lengths long; the run is
    flagged (every frame infeasible) and now says why: a warning naming the muscle, the
    stretch, its MTU length against l_o + l_ts, and "a model in mm?"."""
    text = (MODELS / "forearm.toml").read_text()
    text = (text.replace("pose = [0.0, -0.15,", "pose = [0.0, -150.0,")
            .replace("pose = [0.15, -0.30,", "pose = [150.0, -300.0,")
            .replace("[-0.15, 0.0]", "[-150.0, 0.0]").replace("[0.15, 0.0]", "[150.0, 0.0]"))
    (tmp_path / "forearm_mm.toml").write_text(text)
    scn = (SUITE_DIR / "single_flexor.toml").read_text()
    scn = scn.replace('"../models/forearm.toml"', '"forearm_mm.toml"').replace(
        '"../models/elbow_muscles.toml"', f'"{MODELS / "elbow_muscles.toml"}"')
    (tmp_path / "sf.toml").write_text(scn)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "sf.toml"), "--out", str(out), "--quiet"]) == 3
    s = json.loads((out / "sf" / "summary.json").read_text())
    line = next(w for w in s["warnings"] if "optimal lengths" in w)
    assert line.startswith("muscle 'flexor': fibre up to ")
    stretch = float(line.split("fibre up to ")[1].split(" ")[0])
    assert 2500 < stretch < 3500  # (~300 m against ~0.1 m: three orders of magnitude)
    assert "a model in mm?" in line
