"""Support for the scaling tests: every number of an ``.osim`` keyed by where it is, and
OpenSim's ScaleTool run in a process of its own.

:func:`numeric_leaves` keys each numeric leaf element by its path of tags and component names
(the names of sets and of a ``GeometryPath`` left out: OpenSim renames them when it writes a
file), so OpenSim's scaled model and the package's can be compared number by number.
"""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def numeric_leaves(text: str) -> dict[str, np.ndarray]:
    """Every element without child elements whose text is numbers, by its path (a repeated
    path gets ``#1``, ``#2``, ...)."""
    from fccf.bodies.osim import xml_safe  # (OpenSim 3's "::" tags)

    text = xml_safe(text)
    root = ET.fromstring(text.encode("utf-8") if text.lstrip().startswith("<?") else text)
    out: dict[str, np.ndarray] = {}

    def walk(el: ET.Element, path: str) -> None:
        name = el.get("name")
        named = name and el.tag not in ("Model", "GeometryPath") and not el.tag.endswith("Set")
        key = f"{path}/{el.tag}" + (f"[{name}]" if named else "")
        kids = [c for c in el if isinstance(c.tag, str)]
        if not kids:
            words = (el.text or "").split()
            try:
                vals = np.array([float(w) for w in words])
            except ValueError:
                vals = None
            if vals is not None and vals.size:
                k, i = key, 1
                while k in out:
                    k, i = f"{key}#{i}", i + 1
                out[k] = vals
        for c in kids:
            walk(c, key)

    walk(root, "")
    return out


def opensim_scale(setup: Path, cwd: Path) -> str:
    """The model OpenSim 4.6's ScaleTool writes for ``setup`` (run in ``cwd``, in a Python
    process of its own: OpenSim keeps a file's ``<defaults>`` for the rest of its process)."""
    code = ("import opensim as o; o.Logger.setLevelString('error'); o.Logger.removeFileSink(); "
            f"t = o.ScaleTool({str(setup)!r}); t.run(); p = t.getMarkerPlacer(); "
            "print(p.getOutputModelFileName() if p.getApply() else "
            "t.getModelScaler().getOutputModelFileName())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=cwd).stdout.split()[-1]
    return (Path(cwd) / out).read_text(encoding="utf-8")


ROOT = Path(__file__).resolve().parents[1]
G10 = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
DATA = ROOT / "tests" / "data" / "opensim"
#: the cases: name -> (model file, the setup's text from :func:`setup_text`)
CASES = ("gait10dof18musc", "gait2354", "arm26", "gait10dof18musc_placed", "rajagopal")


def setup_text(case: str) -> str:
    """The scale setup of a case: the shipped ``subject01_Setup_Scale.xml`` (measurements and
    manual scales, the subject's mass) on gait10dof18musc and on gait2354 (and with its marker
    placement on: ``gait10dof18musc_placed``); on arm26 (its wrap cylinders) manual non-uniform
    scales only, masses scaled by volume, no subject mass; on Rajagopal2016 (walker knees,
    coupled patellae, 40 wrap cylinders) manual scales and 80 kg."""
    if case == "rajagopal":  # (uniform where a coupler constraint needs it: the patellae)
        return """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><ScaleTool name="rajagopal_scaled"><mass>80</mass>
<GenericModelMaker><model_file>Rajagopal2016_trimmed.osim</model_file></GenericModelMaker>
<ModelScaler><apply>true</apply><scaling_order> manualScale</scaling_order>
<ScaleSet><objects>
<Scale><scales> 1.05 1.05 1.05</scales><segment>femur_r</segment><apply>true</apply></Scale>
<Scale><scales> 0.95 0.95 0.95</scales><segment>tibia_r</segment><apply>true</apply></Scale>
<Scale><scales> 1.1 1.1 1.1</scales><segment>pelvis</segment><apply>true</apply></Scale>
<Scale><scales> 1.02 0.98 1.0</scales><segment>calcn_r</segment><apply>true</apply></Scale>
</objects></ScaleSet>
<preserve_mass_distribution>true</preserve_mass_distribution>
<output_model_file>scaled.osim</output_model_file></ModelScaler>
<MarkerPlacer><apply>false</apply></MarkerPlacer></ScaleTool></OpenSimDocument>
"""
    if case == "arm26":
        return """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><ScaleTool name="arm26_scaled"><mass>-1</mass>
<GenericModelMaker><model_file>arm26_planar.osim</model_file></GenericModelMaker>
<ModelScaler><apply>true</apply><scaling_order> manualScale</scaling_order>
<ScaleSet><objects>
<Scale><scales> 1.1 0.9 1.2</scales><segment>r_humerus</segment><apply>true</apply></Scale>
<Scale><scales> 0.95 1.05 1.0</scales><segment>r_ulna_radius_hand</segment><apply>true</apply>
</Scale></objects></ScaleSet>
<preserve_mass_distribution>false</preserve_mass_distribution>
<output_model_file>scaled.osim</output_model_file></ModelScaler>
<MarkerPlacer><apply>false</apply></MarkerPlacer></ScaleTool></OpenSimDocument>
"""
    text = (G10 / "subject01_Setup_Scale.xml").read_text(encoding="utf-8")
    model = "gait2354_simbody.osim" if case == "gait2354" else "gait10dof18musc.osim"
    text = text.replace("gait10dof18musc.osim", model).replace("subject01_scaled_here.osim",
                                                                "scaled.osim")
    text = text.replace("subject01_static_pose_here.mot", "static_pose.mot")
    if case == "gait10dof18musc_placed":  # (the shipped setup places the markers: its
        return text  # subtalar and mtp tasks off, gait10dof18musc welds those joints)
    i = text.index("<MarkerPlacer")  # the scale step alone
    return text[:i] + text[i:].replace("<apply> true </apply>", "<apply> false </apply>", 1)


def case_folder(case: str, folder: Path) -> Path:
    """Copy a case's files into ``folder``; returns its setup file."""
    import shutil

    model = {"gait10dof18musc": G10 / "gait10dof18musc.osim",
             "gait10dof18musc_placed": G10 / "gait10dof18musc.osim",
             "gait2354": DATA / "gait2354_simbody.osim", "arm26": DATA / "arm26_planar.osim",
             "rajagopal": DATA / "Rajagopal2016_trimmed.osim"}[case]
    shutil.copy(model, folder / model.name)
    if case not in ("arm26", "rajagopal"):  # (the shipped setup's marker set and trial)
        for f in ("gait2354_Scale_MarkerSet.xml", "subject01_static.trc"):
            shutil.copy(G10 / f, folder / f)
    setup = folder / "setup.xml"
    setup.write_text(setup_text(case), encoding="utf-8")
    return setup


def reference_csv(case: str) -> Path:
    return DATA / f"scale_{case}_opensim.csv"


def opensims_placement(ours: Path, dst: Path) -> Path:
    """The scaled model ``ours`` (a file) with each marker where OpenSim 4.6 placed it (the
    ``gait10dof18musc_placed`` fixture), written to ``dst``: OpenSim's scaled and placed model
    in every number (the rest of the file equals OpenSim's to 8e-16: ``test_scaling.py``)."""
    import csv

    with reference_csv("gait10dof18musc_placed").open(encoding="utf-8") as fh:
        ref = {r["key"]: r["values"] for r in csv.DictReader(fh)}
    root = ET.parse(ours).getroot()
    n = 0
    for mk in root.iter("Marker"):
        key = f"/OpenSimDocument/Model/MarkerSet/objects/Marker[{mk.get('name')}]/location"
        mk.find("location").text = ref[key]
        n += 1
    assert n == 39
    ET.ElementTree(root).write(dst, encoding="unicode")
    return dst
