"""``tools/osim_readiness.py``: one line per OpenSim model saying how the package reads it (planar,
projected), its size and muscles, or what stops it. The references are the shipped models' own
contents: gait10dof18musc (planar, 8 bodies, 10 coordinates, 18 muscles by name in its
ForceSet), the trimmed gait2392 (3-D: pelvis and right leg, 12 ankle muscles; its projection
holds 7 coordinates and folds the ankle, ``tests/test_gait2392_import.py``), and a model with a
PointConstraint, refused naming it."""

from __future__ import annotations

import re
from pathlib import Path

import osim_synth as syn
from tool_scripts import load_script

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    return load_script("tools/osim_readiness.py")


def test_each_model_gets_one_line_saying_how_it_is_read(tmp_path, capsys):
    planar = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc" / "gait10dof18musc.osim"
    g2392 = (ROOT / "src" / "musclealloc" / "data" / "muscles"
             / "gait2392_right_leg_ankle_muscles.osim")
    bad = tmp_path / "constrained.osim"
    bad.write_text(syn.document([syn.body("b1")], [syn.pin("p", "ground", "b1", "q")]).replace(
        "</JointSet>", '</JointSet><ConstraintSet name="c"><objects><PointConstraint name="pc">'
        "<isEnforced>true</isEnforced></PointConstraint></objects></ConstraintSet>"))
    assert _tool().main([str(planar), str(g2392), str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == (f"planar      {planar}: read planar: 8 bodies, 10 coordinates, "
                        "18 muscles")
    assert lines[1] == (f"projected   {g2392}: read projected: 4 bodies, 6 coordinates; "
                        "held 7, folded 1, 12 muscles")
    assert re.fullmatch(rf"refused     {re.escape(str(bad))}: projected: constraint 'pc' "
                        r"\(PointConstraint\): model constraints are not supported \(but "
                        r"CoordinateCouplerConstraint\)", lines[2])
    assert lines[3] == "1 planar, 1 projected, 1 refused of 3 models"
    assert _tool().main([str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err == f"{tmp_path / 'none'}: no such file or folder\n"


def test_a_model_some_of_whose_muscles_do_not_read(capsys):
    """arm26 (planar axes): its muscles read one by one, the two over ellipsoids named, with how
    to leave them out."""
    arm = Path(__file__).parent / "data" / "opensim" / "arm26_planar.osim"
    assert _tool().main([str(arm)]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith(f"partial     {arm}: read planar: 2 bodies, 2 coordinates; 4 of 6 "
                           "muscles read, not TRIlong, BIClong (leave them out: [osim] "
                           "exclude_muscles): muscle 'TRIlong', wrap 'TRIlong-wrap-ellipsoid': "
                           "wrap object 'TRIlonghh' on 'r_humerus' is a WrapEllipsoid")
