"""Model files: a TOML model equals the same model built in code; errors name the entry."""

from pathlib import Path

import numpy as np
import pytest
from mechanisms import make_double_pendulum

from fccf.engine.functions import Polynomial, Sinusoid
from fccf.engine.inverse import inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics
from fccf.engine.modelfile import load_model, model_from_dict
from fccf.exceptions import ModelFileError

DATA = Path(__file__).parent / "data" / "models"


def test_toml_model_equals_code_model():
    """Driver moments of the file model equal those of the identical model built in code."""
    file_model = load_model(DATA / "double_pendulum.toml")
    code_model = make_double_pendulum(
        m1=1.3,
        m2=0.8,
        l1=0.9,
        c1=0.4,
        c2=0.3,
        j1=0.09,
        j2=0.04,
        phi1=Sinusoid(amplitude=0.8, frequency=0.7, phase=0.1, offset=-1.0),
        phi2rel=Polynomial((0.4, 0.9, -1.2, 0.5)),
    )
    t = np.linspace(0, 1, 11)
    out = []
    for mod in (file_model, code_model):
        k = analyse_kinematics(mod, t)
        out.append(inverse_dynamics(mod, k.q, k.qd, k.qdd, t))
    for name in ("drive1", "drive2"):
        np.testing.assert_allclose(
            out[0].driver_moments[name], out[1].driver_moments[name], rtol=1e-10
        )
    assert file_model.dof == 2 and file_model.n_q == 8


def _base():
    return {
        "bodies": [{"name": "a", "mass": 1.0, "inertia": 0.1, "points": {"p": [-0.5, 0.0]}}],
        "joints": [
            {"name": "pin", "type": "revolute", "body_i": "a", "point_i": "p", "ground": [0, 0]}
        ],
    }


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda d: d["joints"][0].update(body_i="b"), r"joints\[0\] 'pin'.*unknown body 'b'"),
        (lambda d: d["bodies"][0].pop("mass"), r"bodies\[0\] 'a'.*missing key\(s\) mass"),
        (lambda d: d["joints"][0].update(point_i="q"), r"joints\[0\] 'pin'.*no point 'q'"),
        (lambda d: d["joints"][0].update(type="hinge"), r"joints\[0\] 'pin'.*type 'hinge'"),
        (
            lambda d: d["bodies"][0].update(colour="red"),
            r"bodies\[0\] 'a'.*unknown key\(s\) colour",
        ),
        (
            lambda d: d["bodies"][0].update(mass=-1.0),
            r"bodies\[0\] 'a'.*mass must be finite and >= 0",
        ),
        (
            lambda d: d.update(
                drivers=[
                    {"name": "d", "type": "absolute_angle", "body": "a", "angle": {"cosine": 1}}
                ]
            ),
            r"drivers\[0\] 'd'.*cannot read",
        ),
    ],
)
def test_model_file_errors_name_the_entry(mutate, pattern):
    """Each mistake gives one ModelFileError naming the file, the entry and the problem."""
    data = _base()
    mutate(data)
    with pytest.raises(ModelFileError, match=r"my\.toml: " + pattern):
        model_from_dict(data, source="my.toml")


def test_unreadable_and_invalid_files(tmp_path):
    """A missing file and a TOML syntax error both name the file."""
    with pytest.raises(ModelFileError, match="nope.toml: cannot read"):
        load_model(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[bodies]\nname = 'x'")
    with pytest.raises(ModelFileError, match="bad.toml: invalid TOML"):
        load_model(bad)


def _one_link(**changes: object) -> dict:
    """A one-link pendulum model file as parsed TOML, with ``changes`` (``"bodies.pose"``: the
    first body's pose, ...) applied."""
    data = {"model": {"name": "m"},
            "bodies": [{"name": "a", "mass": 1.0, "inertia": 0.1, "points": {"p": [0.0, 0.0]},
                        "pose": [0.0, 0.0, 0.0]}],
            "joints": [{"name": "j", "type": "revolute", "body_i": "a", "point_i": "p",
                        "ground": [0.0, 0.0]}],
            "drivers": [{"name": "d", "type": "absolute_angle", "body": "a", "angle": 0.1}]}
    for key, value in changes.items():
        section, _, field = key.partition(".")
        if not field:
            data[section] = value
        elif section == "model":
            data["model"][field] = value
        else:
            data[section][0][field] = value
    return data


@pytest.mark.parametrize("changes, text", [
    ({"bodies.pose": 0.5}, "bodies[0] 'a': body 'a': pose (x, y, angle) must be 3 numbers, "
                           "got 0.5"),
    ({"bodies.points": [[0, 0]]}, "bodies[0] 'a': body 'a': points must be a mapping"),
    ({"bodies.points": {"p": ["x", 0]}}, "point 'p' (xi, eta in m) must be 2 numbers"),
    ({"bodies.mass": True}, "bodies[0] 'a': body 'a': mass must be a number, got True"),
    ({"model.gravity": -9.81}, "gravity (gx, gy in m/s²) must be 2 numbers, got -9.81"),
    ({"model.gravity": [0.0, float("nan")]}, "gravity (gx, gy in m/s²) must be finite"),
    ({"joints.ground": [0.0]}, "joints[0] 'j': joint 'j': ground (x, y in m) must be 2 numbers"),
    ({"joints.point_i": [0.5]}, "joints[0] 'j': joint 'j': point (xi, eta in m) must be 2 "
                                "numbers"),
    ({"joints.body_i": ["a"]}, "joints[0] 'j': joint 'j': unknown body ['a']"),
    ({"joints.type": ["revolute"]}, "joints[0] 'j': type ['revolute'] is not one of revolute, "
                                    "point_on_line"),
    ({"drivers.angle": "45deg"}, "drivers[0] 'd': driver 'd': cannot read a function of time "
                                 "from '45deg'"),
    ({"drivers.angle": {"sine": 0.5}}, "cannot read a function of time from {'sine': 0.5}"),
    ({"drivers.angle": {"polynomial": []}}, "'polynomial' needs at least one coefficient"),
    ({"drivers.angle": [0.4, 0.5]}, "needs a function of one value (an angle, rad)"),
    ({"drivers.offset": "x"}, "drivers[0] 'd': driver 'd': offset (rad) must be a number"),
    ({"bodies": 5}, "[[bodies]] must be an array of tables ([[bodies]] entries), got int 5"),
    ({"model": 5}, "[model] must be a table (name, gravity), got 5"),
    ({"joints": {"a": 1}}, "[[joints]] must be an array of tables"),
])
def test_a_wrong_value_in_a_model_file_is_one_line_naming_the_entry(changes, text):
    """Each value of the wrong type or size (QA round 4: they had raised TypeError,
    AttributeError, IndexError from inside numpy, or been cut or broadcast silently)."""
    with pytest.raises(ModelFileError) as err:
        model_from_dict(_one_link(**changes), source="f.toml")
    msg = str(err.value)
    assert msg.startswith("f.toml: ") and text in msg and "\n" not in msg, msg
