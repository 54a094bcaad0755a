"""Small synthetic OpenSim 4 ``.osim`` documents for the tests of :mod:`fccf.bodies.osim`."""

from __future__ import annotations


def body(name: str, mass: float = 1.0, com: str = "0 0 0", izz: float = 0.1) -> str:
    return (
        f'<Body name="{name}"><mass>{mass}</mass><mass_center>{com}</mass_center>'
        f"<inertia>0.1 0.1 {izz} 0 0 0</inertia></Body>"
    )


def frame(name: str, parent: str, translation: str = "0 0 0", orientation: str = "0 0 0") -> str:
    return (
        f'<PhysicalOffsetFrame name="{name}"><socket_parent>{parent}</socket_parent>'
        f"<translation>{translation}</translation><orientation>{orientation}</orientation>"
        "</PhysicalOffsetFrame>"
    )


def coordinate(name: str, default: float = 0.0, locked: bool = False) -> str:
    return (
        f'<Coordinate name="{name}"><default_value>{default}</default_value>'
        "<range>-3 3</range><clamped>false</clamped>"
        f"<locked>{'true' if locked else 'false'}</locked></Coordinate>"
    )


def pin(name: str, parent: str, child: str, coord: str, *, p_tr: str = "0 0 0",
        c_tr: str = "0 0 0", p_ori: str = "0 0 0", c_ori: str = "0 0 0") -> str:
    parent_path = "/ground" if parent == "ground" else f"/bodyset/{parent}"
    return (
        f'<PinJoint name="{name}"><socket_parent_frame>{parent}_offset</socket_parent_frame>'
        f"<socket_child_frame>{child}_offset</socket_child_frame>"
        f"<coordinates>{coordinate(coord)}</coordinates><frames>"
        f"{frame(parent + '_offset', parent_path, p_tr, p_ori)}"
        f"{frame(child + '_offset', '/bodyset/' + child, c_tr, c_ori)}"
        "</frames></PinJoint>"
    )


def transform_axis(name: str, coords: str, axis: str, function: str) -> str:
    return (
        f'<TransformAxis name="{name}"><coordinates>{coords}</coordinates><axis>{axis}</axis>'
        f"{function}</TransformAxis>"
    )


def linear(slope: float = 1.0, intercept: float = 0.0) -> str:
    return f'<LinearFunction name="function"><coefficients>{slope} {intercept}</coefficients></LinearFunction>'  # noqa: E501


def constant(value: float = 0.0) -> str:
    return f'<Constant name="function"><value>{value}</value></Constant>'


def custom(name: str, parent: str, child: str, coords: list[str], axes: list[str], *,
           p_tr: str = "0 0 0", c_tr: str = "0 0 0") -> str:
    parent_path = "/ground" if parent == "ground" else f"/bodyset/{parent}"
    return (
        f'<CustomJoint name="{name}"><socket_parent_frame>{parent}_offset</socket_parent_frame>'
        f"<socket_child_frame>{child}_offset</socket_child_frame>"
        f"<coordinates>{''.join(coordinate(c) for c in coords)}</coordinates><frames>"
        f"{frame(parent + '_offset', parent_path, p_tr)}"
        f"{frame(child + '_offset', '/bodyset/' + child, c_tr)}"
        f"</frames><SpatialTransform>{''.join(axes)}</SpatialTransform></CustomJoint>"
    )


def document(bodies: list[str], joints: list[str], gravity: str = "0 -9.81 0") -> str:
    return (
        '<?xml version="1.0" encoding="UTF-8" ?><OpenSimDocument Version="40000">'
        f'<Model name="synth"><gravity>{gravity}</gravity>'
        f"<BodySet name=\"bodyset\"><objects>{''.join(bodies)}</objects></BodySet>"
        f"<JointSet name=\"jointset\"><objects>{''.join(joints)}</objects></JointSet>"
        "</Model></OpenSimDocument>"
    )


def planar_pendulum_axes(extra_translations: list[str] | None = None) -> list[str]:
    """SpatialTransform of a planar hinge: rotation about z by ``q``, no translation."""
    axes = [
        transform_axis("rotation1", "q", "0 0 1", linear()),
        transform_axis("rotation2", "", "1 0 0", constant()),
        transform_axis("rotation3", "", "0 1 0", constant()),
    ]
    return axes + (extra_translations or [
        transform_axis("translation1", "", "1 0 0", constant()),
        transform_axis("translation2", "", "0 1 0", constant()),
        transform_axis("translation3", "", "0 0 1", constant()),
    ])


def both_inverse_dynamics(osim, text: str, mot, tmp_path, name: str,
                          span: tuple[float, float] = (0.1, 0.9)):
    """The model ``text`` written to ``tmp_path/<name>.osim``, and its inverse dynamics of the
    coordinates ``mot`` over ``span`` by OpenSim's InverseDynamicsTool and by the package, both
    unfiltered: ``(OpenSim's, the package's)`` generalized-force tables."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import opensim_reference

    from fccf.bodies.osim import inverse_dynamics_from_ik

    model = Path(tmp_path) / f"{name}.osim"
    model.write_text(text)
    os_id, _ = opensim_reference.inverse_dynamics_tool(osim, model, mot, Path(tmp_path), name,
                                                       time_range=span)
    ours = inverse_dynamics_from_ik(model, mot, None, lowpass_hz=None,
                                    time_range=span).generalized_forces
    return os_id, ours


def opensim_numbers(code: str, cwd, count: int) -> tuple[float, ...]:
    """The last ``count`` numbers ``code`` prints, run with OpenSim in a Python process of its
    own (``o`` is the ``opensim`` module there, its log quiet): OpenSim keeps a file's
    ``<defaults>`` objects for the rest of its process, which would change later tests."""
    import subprocess
    import sys

    head = "import opensim as o; o.Logger.setLevelString('error'); o.Logger.removeFileSink(); "
    out = subprocess.run([sys.executable, "-c", head + code], capture_output=True, text=True,
                         check=True, cwd=cwd).stdout.split()[-count:]
    return tuple(float(v) for v in out)
