"""OpenSim's gait10dof18musc from its generic model and subject01's markers, with no OpenSim
step: the model scaled to the static trial and its markers placed as OpenSim's ScaleTool does
(the shipped setup), then the shipped scenario that also poses the walk by the package's IK and
allocates the muscles (scenarios/gait10dof18musc_from_markers.toml).

Run: python examples/opensim_from_markers.py
"""

import warnings
from pathlib import Path

import musclealloc
from musclealloc.app.scenario import load_scenario
from musclealloc.scaling import ScaleWarning, read_scale_setup, scale_model

ROOT = Path(__file__).resolve().parents[1]
D = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"

scaled = scale_model(None, read_scale_setup(D / "subject01_Setup_Scale.xml"))
for line in scaled.summary():
    print(line)

with warnings.catch_warnings():
    warnings.simplefilter("ignore", ScaleWarning)
    result = musclealloc.run(load_scenario(ROOT / "scenarios" /
                                           "gait10dof18musc_from_markers.toml").spec)
print(f"{result.n_frames} frames posed by the package's IK")
for key, a in result.summary["allocations"].items():
    print(f"{key}: {a['frames_by_status']['optimal']} of {a['frames']} frames optimal, "
          f"largest F/F0 {a['max_force_over_f0']:.2f} ({a['max_force_muscle']})")
