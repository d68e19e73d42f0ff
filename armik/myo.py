"""MyoSuite's arm models from the `myo-sim` package (the optional extra `pip install "armik[myo]"`).

- "myoarm": MyoSuite's right arm (`myo_sim.load_spec("myoarm_r")`; derived from the MoBL upper-extremity
  model, Holzbaur, Murray & Delp 2005, Ann Biomed Eng 33:829): 38 joints, 63 muscles, and 11 joint
  equalities that encode the shoulder rhythm (the clavicle, scapula and humerus "phantom" joints follow
  `shoulder_elv_r`, `shoulder1_r2_r` follows `elv_angle_r`). The IK moves its 7 independent arm joints
  (`MYOARM_JOINTS`); the couplings move the 11 others (`armik.couplings`); the endpoint is the middle
  fingertip, site `MFtip_r`. The fingers and thumb are held at the model's reference posture (qpos0:
  extended, every finger joint 0 rad), so the fingertip is a fixed point of the hand.
- "myoelbow": its 2-DoF, 6-muscle arm (`myoelbow_2dof6muscles`, `myo_sim.load_spec("myoelbow_2dof")`):
  joints `r_shoulder_elev`, `r_elbow_flex`, endpoint site `wrist`.

`myo-sim` 0.2.4 requires mujoco >= 3.4, < 4: installing the extra moves MuJoCo back to the 3.x line.
Its `MjSpec.to_xml()` does not load back under MuJoCo 3.17, so armik keeps the spec and compiles it.
"""

from __future__ import annotations

import importlib.util
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import mujoco

from armik.couplings import Couplings
from armik.errors import ArmikError

INSTALL = 'pip install "armik[myo]"'
"""How to get the models (the `myo` extra: the myo-sim package)."""

MYOARM_JOINTS = ("elv_angle_r", "shoulder_elv_r", "shoulder_rot_r", "elbow_flexion_r", "pro_sup_r", "deviation_r",
                 "flexion_r")


@dataclass(frozen=True)
class MyoModel:
    """A myo-sim model as armik loads it: the registry name, the endpoint site, the IK's joints and their
    home posture (rad; the "home" keyframe armik adds, dependents set by the couplings)."""

    registry: str
    site: str
    joints: tuple[str, ...]
    home: tuple[float, ...]
    about: str


MODELS: dict[str, MyoModel] = {
    # home: plane of elevation 60°, elevation 45°, no rotation, elbow 90°, forearm and wrist neutral
    "myoarm": MyoModel("myoarm_r", "MFtip_r", MYOARM_JOINTS, (1.047, 0.785, 0.0, 1.571, 0.0, 0.0, 0.0),
                       "MyoSuite right arm (MoBL), 7 arm joints + 11 coupled shoulder joints, 63 muscles, "
                       "site MFtip_r"),
    "myoelbow": MyoModel("myoelbow_2dof", "wrist", ("r_shoulder_elev", "r_elbow_flex"), (0.5, 1.571),
                         "MyoSuite 2-DoF arm, 6 muscles (myoelbow_2dof6muscles), site wrist"),
}


def installed() -> bool:
    """Whether the myo-sim package is importable."""
    return importlib.util.find_spec("myo_sim") is not None


def missing_message(name: str) -> str:
    """The one-line error for a myo model without myo-sim."""
    return f"model {name!r} comes from MyoSuite's myo-sim package, which is not installed: {INSTALL}"


@contextmanager
def _quiet_prefix_warning() -> Iterator[None]:
    """myo-sim attaches specs with an empty prefix, and MuJoCo warns about it on every load (a warning
    about saving, which armik does not do): drop that one warning, pass the others on."""
    previous = mujoco.get_mju_user_warning()

    def warn(text: str) -> None:
        if "empty prefix" not in text:
            if previous is not None:
                previous(text)
            else:
                print(f"WARNING: {text}", flush=True)

    mujoco.set_mju_user_warning(warn)
    try:
        with warnings.catch_warnings():  # the bindings also raise it as a UserWarning on compile
            warnings.filterwarnings("ignore", message=".*empty prefix.*")
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def build(name: str) -> mujoco.MjSpec:
    """The MjSpec of a myo model with armik's "home" keyframe (the IK joints at `MyoModel.home`, the
    joints they drive set by the model's couplings, every other joint at qpos0).

    Args:
        name: a key of `MODELS`.

    Returns:
        The spec, ready to compile.

    Raises:
        ArmikError: without myo-sim (saying how to install it), or if myo-sim no longer has the model.
    """
    info = MODELS[name]
    if not installed():
        raise ArmikError(missing_message(name))
    import myo_sim

    with _quiet_prefix_warning():
        try:
            spec = myo_sim.load_spec(info.registry)
            model = spec.compile()
        except (KeyError, ValueError) as exc:
            raise ArmikError(f"myo-sim could not build {info.registry!r}: {exc}") from None
    qpos = model.qpos0.copy()
    for joint, value in zip(info.joints, info.home, strict=True):
        qpos[model.jnt_qposadr[model.joint(joint).id]] = value
    Couplings(model).apply(qpos)
    spec.add_key(name="home", qpos=qpos)
    return spec


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a myo spec (MuJoCo's empty-prefix warning dropped)."""
    with _quiet_prefix_warning():
        return spec.compile()


def _builder(name: str) -> Callable[..., Any]:
    def make() -> mujoco.MjSpec:
        return build(name)

    return make


BUILDERS: dict[str, Callable[..., mujoco.MjSpec]] = {name: _builder(name) for name in MODELS}
"""Builders by name (no options), for `armik.models.BUILDERS` and the distributed workers."""

__all__ = ["BUILDERS", "INSTALL", "MODELS", "MYOARM_JOINTS", "build", "compile_spec", "installed"]
