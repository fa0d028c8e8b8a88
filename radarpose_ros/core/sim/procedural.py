"""Procedural motion: bending, crouching, reaching down, leaning, twisting and turning, as clips. No ROS import.

The parametric body of core.sim.body stands upright; motion capture has few of
the postures a person in front of a robot takes when not walking (one held-out
clip bends to pick something up). This module makes clips of them, in the
format of core.sim.motion (18 joints, z up, the floor at z = 0, 30 frames/s),
so that ``ClipPerson`` drives a body through them like through motion capture:

- ``bend``: bending forward at the hips (40-110 deg), knees straight or a little bent,
  arms hanging or reaching for the floor in front of the feet, then upright again;
- ``crouch``: knees bent 60-120 deg with the trunk forward for balance, arms
  forward, on the knees or reaching down;
- ``turn``: standing, turning on the spot, leaning sideways, twisting the trunk, with
  arms anywhere in their ranges (core.sim.body's anatomical ranges) or hanging;
- ``mixed``: bending, crouching and turning in a random order;
- ``spin``: a dancer's turns: a plie, one leg lifted, its foot to the front of the other knee (a passe, the
  knee forward or turned out), and arms held to the sides,
  rounded in front or overhead, two thirds of a turn to three turns on the standing foot at 250-550
  deg/s on average, then landing upright or in a plie, arms anywhere; one time in four a balance in
  the passe instead (0.8-2.5 s, turning by 30 deg at most), one in four the turn on both feet (the
  held-out pirouette of
  benchmarks/bench_generalisation.py turns twice at up to 720 deg/s; no training clip turns faster
  than 290 deg/s).

Postures are keyframes of a few angles (trunk flexion, lean and twist; knee
bends; heading; each arm's abduction and flexion relative to the trunk, elbow
bend; stance width; each leg's lift) held for a while and joined by smoothstep transitions; the
joints come from forward kinematics with the ankles on the floor, so every bone
keeps its length. Upright keyframes alternate with the others, which keeps the
clip's stature estimate (``MotionClip.stature_m``) that of the body.
Use: ``radarpose simulate --motion procedural:bend`` (any KIND of PROCEDURAL_KINDS).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from radarpose_ros.core.sim.body import (
    ELBOW_BEND,
    SHOULDER_ABDUCTION,
    SHOULDER_FLEXION,
    BodyShape,
    segment_directions,
    smoothstep,
)
from radarpose_ros.core.sim.motion import CLIP_JOINTS, MotionClip

PREFIX = "procedural:"
PROCEDURAL_KINDS = ("bend", "crouch", "turn", "mixed", "spin")
FPS = 30.0
NOMINAL_STATURE_M = 1.75
# Keyframe parameters, in this order (degrees but the stance, m, and the leg lifts, 0-1: the fraction of a
# passe, below).
PARAMS = ("flex", "lean", "twist", "knee_r", "knee_l", "heading", "abd_r", "armflex_r", "elbow_r", "abd_l",
          "armflex_l", "elbow_l", "stance", "lift_r", "lift_l", "turnout")
# A lifted leg at lift 1 (a passe): its ankle this far in front of the standing leg's knee (the toe at the
# front of that knee), its knee pointing forward and out to its own side by ``turnout`` degrees (0: a
# parallel passe, knee in front; 90: fully turned out, knee to the side). Between 0 and 1 the ankle goes
# from where it stood towards there.
PASSE_FORWARD_M = 0.08
PASSE_KNEE_UP = 0.6  # the lifted knee bends towards (cos turnout, sin turnout, this): up as well as out
# Below this lift the leg blends from standing on the floor into the passe's geometry.
LIFT_BLEND = 0.3
_P = {name: k for k, name in enumerate(PARAMS)}
_J = {name: k for k, name in enumerate(CLIP_JOINTS)}


def is_procedural(name: str) -> bool:
    return str(name).startswith(PREFIX)


def _arm(rng: np.random.Generator, mode: str, flex: float) -> tuple[float, float, float]:
    """(abduction, flexion relative to the trunk, elbow bend) of one arm."""
    if mode == "hang":  # vertical whatever the trunk does: flexion relative to the trunk = the trunk's flexion
        return rng.uniform(3, 15), flex + rng.uniform(-10, 15), rng.uniform(0, 30)
    if mode == "reach":  # towards the floor in front of the feet
        return rng.uniform(3, 20), flex + rng.uniform(15, 45), rng.uniform(0, 25)
    if mode == "forward":
        return rng.uniform(0, 25), rng.uniform(60, 100), rng.uniform(0, 60)
    if mode == "second":  # held out to the side, a little below the shoulder
        return rng.uniform(65, 95), rng.uniform(-5, 25), rng.uniform(5, 35)
    if mode == "round":  # rounded in front of the chest
        return rng.uniform(15, 40), rng.uniform(55, 90), rng.uniform(40, 80)
    if mode == "overhead":
        return rng.uniform(10, 40), rng.uniform(145, 175), rng.uniform(15, 50)
    return rng.uniform(*SHOULDER_ABDUCTION), rng.uniform(*SHOULDER_FLEXION), rng.uniform(*ELBOW_BEND)


def _keyframe(rng: np.random.Generator, kind: str, heading: float) -> np.ndarray:
    """One posture of ``kind`` ('upright', 'bend', 'crouch' or 'turn')."""
    k = np.zeros(len(PARAMS))
    k[_P["stance"]] = rng.uniform(0.0, 0.12)
    k[_P["heading"]] = heading
    if kind == "bend":
        k[_P["flex"]] = rng.uniform(40, 110)
        knee = rng.uniform(0, 60)
        k[_P["lean"]] = rng.uniform(-10, 10)
        k[_P["twist"]] = rng.uniform(-20, 20)
        modes = ("reach", "reach") if rng.random() < 0.6 else (rng.choice(["hang", "reach", "random"]),) * 2
    elif kind == "crouch":
        knee = rng.uniform(60, 120)
        k[_P["flex"]] = 0.35 * knee + rng.uniform(-5, 15)
        k[_P["stance"]] = rng.uniform(0.05, 0.2)
        modes = tuple(rng.choice(["forward", "reach", "hang"], 2))
    elif kind == "turn":
        k[_P["flex"]] = rng.uniform(-5, 20)
        knee = rng.uniform(0, 15)
        k[_P["lean"]] = rng.uniform(-25, 25)
        k[_P["twist"]] = rng.uniform(-45, 45)
        k[_P["heading"]] = heading + rng.uniform(-120, 120)
        modes = tuple(rng.choice(["hang", "random", "random"], 2))
    else:  # upright
        k[_P["flex"]] = rng.uniform(-3, 5)
        knee = rng.uniform(0, 6)
        modes = tuple(rng.choice(["hang", "hang", "random", "forward"], 2))
    k[_P["knee_r"]], k[_P["knee_l"]] = np.clip(knee + rng.uniform(-8, 8, 2), 0, 130)
    for side, mode in zip("rl", modes):
        k[_P[f"abd_{side}"]], k[_P[f"armflex_{side}"]], k[_P[f"elbow_{side}"]] = _arm(rng, str(mode),
                                                                                    k[_P["flex"]])
    return k


def _keyframes(kind: str, duration_s: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(times [K], postures [K, len(PARAMS)]): holds and transitions covering ``duration_s``."""
    if kind == "spin":
        return _spin_keyframes(duration_s, rng)
    choices = ("bend", "crouch", "turn") if kind == "mixed" else (kind,)
    times, frames = [0.0], [_keyframe(rng, "upright", rng.uniform(-30, 30))]
    t, upright_next = 0.0, False
    while t < duration_s:
        heading = frames[-1][_P["heading"]]
        posture = "upright" if upright_next else str(rng.choice(choices))
        hold = rng.uniform(0.8, 2.0) if posture == "upright" else rng.uniform(0.3, 1.5)
        frames.append(frames[-1])  # hold the last posture
        t += hold
        times.append(t)
        t += rng.uniform(0.7, 1.6)  # the transition to the next
        times.append(t)
        frames.append(_keyframe(rng, posture, heading))
        upright_next = not upright_next
    return np.array(times), np.array(frames)


def _spin_keyframes(duration_s: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(times, postures) of ``spin``: preparation, lift, turn (or balance, or a turn on both feet), landing,
    again until ``duration_s``."""
    times, frames = [0.0], [_keyframe(rng, "upright", rng.uniform(-30, 30))]

    def to(posture: np.ndarray, hold_s: float, move_s: float) -> None:
        times.extend([times[-1] + hold_s, times[-1] + hold_s + move_s])
        frames.extend([frames[-1], posture])

    while times[-1] < duration_s:
        heading = frames[-1][_P["heading"]]
        prep = _keyframe(rng, "upright", heading)  # the preparation: a plie, arms forward or to the side
        prep[_P["knee_r"]], prep[_P["knee_l"]] = rng.uniform(15, 45) + rng.uniform(-5, 5, 2)
        for side in "rl":
            mode = str(rng.choice(["forward", "second"]))
            prep[[_P[f"abd_{side}"], _P[f"armflex_{side}"], _P[f"elbow_{side}"]]] = _arm(rng, mode, 0.0)
        to(prep, rng.uniform(0.6, 1.8), rng.uniform(0.5, 1.0))
        spin = prep.copy()  # up on the standing leg, the other in a passe, the arms set for the turn
        spin[_P["flex"]], spin[_P["lean"]], spin[_P["twist"]] = rng.uniform(-3, 5), rng.uniform(-5, 5), 0.0
        lifted = str(rng.choice(["r", "l"]))
        spin[_P["knee_r"]] = spin[_P["knee_l"]] = rng.uniform(0, 8)
        spin[_P[f"lift_{lifted}"]] = rng.uniform(0.75, 1.0)
        spin[_P["turnout"]] = rng.uniform(0, 70)
        mode = str(rng.choice(["second", "round", "overhead"]))
        for side in "rl":
            spin[[_P[f"abd_{side}"], _P[f"armflex_{side}"], _P[f"elbow_{side}"]]] = _arm(rng, mode, 0.0)
        # Half of them a turn in the passe; the others a balance in it, hardly turning, or a turn on both
        # feet: a lifted foot does not always come with a fast turn, nor a fast turn with a lifted foot.
        variant = str(rng.choice(["turn", "turn", "balance", "both_feet"]))
        if variant == "both_feet":
            spin[_P[f"lift_{lifted}"]] = 0.0
        to(spin, rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.4))
        turned = spin.copy()
        if variant == "balance":
            turned[_P["heading"]] += rng.uniform(-30, 30)
            to(turned, 0.0, rng.uniform(0.8, 2.5))
        else:
            turn_deg = rng.uniform(240, 1080)
            turned[_P["heading"]] += rng.choice([-1.0, 1.0]) * turn_deg
            to(turned, 0.0, turn_deg / rng.uniform(250, 550))
        landing = _keyframe(rng, "upright", turned[_P["heading"]])  # upright or in a plie, arms anywhere
        landing[_P["knee_r"]], landing[_P["knee_l"]] = rng.uniform(0, 40) + rng.uniform(-5, 5, 2)
        to(landing, 0.0, rng.uniform(0.3, 0.8))
    return np.array(times), np.array(frames)


def _interpolate(times: np.ndarray, frames: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The postures [len(t), len(PARAMS)] at times t: smoothstep between keyframes."""
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    w = np.asarray(smoothstep((t - times[k]) / np.maximum(times[k + 1] - times[k], 1e-9)))[:, None]
    return (1 - w) * frames[k] + w * frames[k + 1]


def joints_of(postures: np.ndarray, shape: BodyShape) -> np.ndarray:
    """The 18 clip joints [T, 18, 3] (CLIP_JOINTS, floor at z = 0) of postures [T, len(PARAMS)].

    Body frame before the heading: x forward, y left, z up, the feet on the floor. Each leg stands on its
    ankle; its knee bend is split between the shin leaning forward and the thigh leaning back, and the
    legs lean back as the trunk bends forward (the hips go back for balance). The trunk is flexed
    forward about the hips, leaned sideways and twisted about its own axis; the arms' angles are those
    of core.sim.body's poses, relative to the trunk.
    """
    p = np.radians(postures)
    n = len(postures)
    out = np.zeros((n, len(CLIP_JOINTS), 3))
    stance = postures[:, _P["stance"]]
    ankle_z = shape.ankle_height
    hips = {}
    for side, sign in (("r", -1.0), ("l", 1.0)):
        knee = p[:, _P[f"knee_{side}"]]
        back = 0.12 * p[:, _P["flex"]].clip(0, None)  # the whole leg leans back as the trunk bends
        shin_tilt, thigh_tilt = 0.45 * knee - back, 0.55 * knee + back
        y = sign * (shape.hip_width / 2 + stance / 2)
        ankle = np.stack([np.zeros(n), np.full(n, y), np.full(n, ankle_z)], -1)
        knee_pos = ankle + shape.shin * np.stack([np.sin(shin_tilt), np.zeros(n), np.cos(shin_tilt)], -1)
        hip = knee_pos + shape.thigh * np.stack([-np.sin(thigh_tilt), np.zeros(n), np.cos(thigh_tilt)], -1)
        name = "right" if side == "r" else "left"
        out[:, _J[f"{name}_ankle"]] = ankle  # the knee follows from the hips below
        out[:, _J[f"{name}_toe"]] = ankle + np.array([0.075 * shape.height, 0.0, 0.02 - ankle_z])
        hips[side] = hip
    # The pelvis: between the hip joints at the lower hip's height (the legs are of equal length), the hip
    # line keeping the hip width.
    pelvis = 0.5 * (hips["r"] + hips["l"])
    pelvis[:, 2] = np.minimum(hips["r"][:, 2], hips["l"][:, 2])
    for sign in (-1.0, 1.0):  # and no higher than either leg reaches
        ankle = out[:, _J["right_ankle" if sign < 0 else "left_ankle"]]
        across = np.hypot(pelvis[:, 0] - ankle[:, 0], pelvis[:, 1] + sign * shape.hip_width / 2 - ankle[:, 1])
        reach = np.sqrt(np.clip((0.999 * (shape.thigh + shape.shin)) ** 2 - across ** 2, 0, None))
        pelvis[:, 2] = np.minimum(pelvis[:, 2], ankle[:, 2] + reach)
    out[:, _J["right_hip"]] = pelvis - [0.0, shape.hip_width / 2, 0.0]
    out[:, _J["left_hip"]] = pelvis + [0.0, shape.hip_width / 2, 0.0]
    # Legs again from the hips: the knee where thigh and shin meet between the hip and the ankle.
    for name in ("right", "left"):
        hip, ankle = out[:, _J[f"{name}_hip"]], out[:, _J[f"{name}_ankle"]]
        out[:, _J[f"{name}_knee"]] = _knee(hip, ankle, shape.thigh, shape.shin)
    out[:, _J["pelvis"]] = pelvis
    _lift_legs(out, postures, shape)
    # Columns: the trunk's forward, left and up axes (flexed about y, leaned about x, twisted about its axis).
    trunk = Rotation.from_euler("YXZ", p[:, [_P["flex"], _P["lean"], _P["twist"]]]).as_matrix()
    forward, left, up = trunk[:, :, 0], trunk[:, :, 1], trunk[:, :, 2]
    neck = pelvis + shape.torso * up
    out[:, _J["neck"]] = neck
    out[:, _J["chest"]] = pelvis + 0.7 * shape.torso * up
    head_up = (Rotation.from_euler("y", 0.3 * p[:, [_P["flex"]]]).as_matrix() @ trunk)[:, :, 2]  # bends further
    out[:, _J["head"]] = neck + shape.head_above_shoulders * head_up + 0.01 * shape.height * forward
    # The arms' directions as core.sim.body's poses give them, in the trunk's frame (segments 0-3: right
    # upper arm, forearm, left upper arm, forearm; the forearm's angles follow the elbow bend as there).
    angles = np.zeros((n, 8, 2))
    for upper_index, side in ((0, "r"), (2, "l")):
        abduction, flexion = postures[:, _P[f"abd_{side}"]], postures[:, _P[f"armflex_{side}"]]
        bend = postures[:, _P[f"elbow_{side}"]]
        angles[:, upper_index] = np.stack([abduction, flexion], -1)
        angles[:, upper_index + 1] = np.stack([abduction * (1 - bend / 180.0), flexion + bend], -1)
    arm_directions = np.einsum("tij,tkj->tki", trunk, segment_directions(angles)[:, :4])
    for name, upper_index, sign in (("right", 0, -1.0), ("left", 2, 1.0)):
        shoulder = neck + sign * shape.shoulder_width / 2 * left
        upper, fore = arm_directions[:, upper_index], arm_directions[:, upper_index + 1]
        elbow = shoulder + shape.upper_arm * upper
        wrist = elbow + shape.forearm * fore
        # A hand does not go through the floor: the arm is lifted about the shoulder until it is above it.
        low = np.minimum(elbow[:, 2], wrist[:, 2]) < 0.05
        if np.any(low):
            elbow[low], wrist[low] = _lift(shoulder[low], elbow[low], wrist[low])
        out[:, _J[f"{name}_shoulder"]], out[:, _J[f"{name}_elbow"]], out[:, _J[f"{name}_wrist"]] = \
            shoulder, elbow, wrist
    # A person turns on the foot they stand on: with one leg lifted, about that foot.
    weight = np.clip(postures[:, [_P["lift_r"], _P["lift_l"]]] / LIFT_BLEND, 0, 1)
    pivot = weight[:, :1] * out[:, _J["left_ankle"], :2] + weight[:, 1:] * out[:, _J["right_ankle"], :2]
    out[:, :, :2] -= pivot[:, None]
    heading = Rotation.from_euler("z", p[:, [_P["heading"]]]).as_matrix()
    return np.einsum("tij,tkj->tki", heading, out)


def _lift_legs(out: np.ndarray, postures: np.ndarray, shape: BodyShape) -> None:
    """Knee, ankle and toe of each lifted leg (``lift_r``, ``lift_l`` > 0), in place: towards a passe
    (PASSE_FORWARD_M, ``turnout``: the ankle at the front of the standing knee) as the lift goes to 1, from
    the standing leg below LIFT_BLEND; the bones keep their lengths."""
    for side, sign, name, other in (("r", -1.0, "right", "left"), ("l", 1.0, "left", "right")):
        lift = postures[:, _P[f"lift_{side}"]]
        up = lift > 0
        if not np.any(up):
            continue
        hip = out[up, _J[f"{name}_hip"]]
        ankle_standing = out[up, _J[f"{name}_ankle"]]
        passe = out[up, _J[f"{other}_knee"]] + np.array([PASSE_FORWARD_M, 0.0, 0.0])
        target = ankle_standing + lift[up, None] * (passe - ankle_standing)
        turnout = np.radians(postures[up, _P["turnout"]])
        # Forward and out, and up: a dancer lifts the knee as high as the foot at the other knee lets it.
        outward = np.stack([np.cos(turnout), sign * np.sin(turnout), np.full_like(turnout, PASSE_KNEE_UP)], -1)
        knee_lifted = _knee(hip, target, shape.thigh, shape.shin, outward)
        ankle_lifted = knee_lifted + shape.shin * _unit(target - knee_lifted)
        blend = np.clip(lift[up] / LIFT_BLEND, 0, 1)[:, None]
        knee = hip + shape.thigh * _unit((1 - blend) * out[up, _J[f"{name}_knee"]] + blend * knee_lifted - hip)
        ankle = knee + shape.shin * _unit((1 - blend) * ankle_standing + blend * ankle_lifted - knee)
        low = ankle[:, 2] < ankle_standing[:, 2]  # not below where it stood: the knee bends to keep it there
        if np.any(low):
            ankle[low, 2] = ankle_standing[low, 2]
            knee[low] = _knee(hip[low], ankle[low], shape.thigh, shape.shin)
        # The foot points along the shin (a dancer's pointed foot) once lifted, its toe above the floor.
        toe_standing = out[up, _J[f"{name}_toe"]] - ankle_standing
        toe = (1 - blend) * toe_standing + blend * 0.075 * shape.height * _unit(ankle - knee)
        toe[:, 2] = np.maximum(toe[:, 2], toe_standing[:, 2] + ankle_standing[:, 2] - ankle[:, 2])
        out[up, _J[f"{name}_knee"]], out[up, _J[f"{name}_ankle"]], out[up, _J[f"{name}_toe"]] = knee, ankle, ankle + toe


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-9)


def _knee(hip: np.ndarray, ankle: np.ndarray, thigh: float, shin: float,
          bend: np.ndarray | None = None) -> np.ndarray:
    """The knee [T, 3] of legs from ``hip`` to ``ankle`` with the given bone lengths, bending towards
    ``bend`` ([T, 3] or [3]; default forward, +x)."""
    leg = ankle - hip
    d = np.clip(np.linalg.norm(leg, axis=1), 1e-6, thigh + shin - 1e-9)
    axis = leg / np.linalg.norm(leg, axis=1, keepdims=True).clip(1e-6)
    along = (thigh ** 2 - shin ** 2 + d ** 2) / (2 * d)
    out_of_line = np.sqrt(np.clip(thigh ** 2 - along ** 2, 0, None))
    # Towards ``bend``, perpendicular to the leg, in the plane of the leg and ``bend``.
    bend = np.broadcast_to(np.array([1.0, 0.0, 0.0]) if bend is None else bend, leg.shape)
    perp = bend - np.sum(axis * bend, axis=1, keepdims=True) * axis
    perp /= np.linalg.norm(perp, axis=1, keepdims=True).clip(1e-6)
    return hip + along[:, None] * axis + out_of_line[:, None] * perp


def _lift(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and wrist turned about the shoulder, in the vertical plane of the arm, until both are 5 cm
    above the floor (a straightened arm reaching down touches it, it does not go in)."""
    for _ in range(30):
        low = np.minimum(elbow[:, 2], wrist[:, 2]) < 0.05
        if not np.any(low):
            break
        for points in (elbow, wrist):
            rel = points[low] - shoulder[low]
            horizontal = np.hypot(rel[:, 0], rel[:, 1]).clip(1e-9)
            angle = np.arctan2(rel[:, 2], horizontal) + np.radians(4.0)
            radius = np.linalg.norm(rel, axis=1)
            direction = rel[:, :2] / horizontal[:, None]
            points[low, :2] = shoulder[low, :2] + direction * (radius * np.cos(angle))[:, None]
            points[low, 2] = shoulder[low, 2] + radius * np.sin(angle)
    return elbow, wrist


def procedural_clip(name: str, duration_s: float = 20.0, seed: int | None = 0) -> MotionClip:
    """The clip ``procedural:KIND`` (module docstring) of ``duration_s`` seconds, the same for the same seed."""
    kind = str(name)[len(PREFIX):] if is_procedural(name) else str(name)
    if kind not in PROCEDURAL_KINDS:
        raise ValueError(f"unknown procedural motion '{name}'; one of "
                         f"{', '.join(PREFIX + k for k in PROCEDURAL_KINDS)}")
    if not (np.isfinite(duration_s) and 0 < duration_s <= 3600):
        raise ValueError(f"a procedural motion lasts 0 to 3600 s, got {duration_s}")
    rng = np.random.default_rng([0x9E0, seed or 0])
    times, frames = _keyframes(kind, duration_s, rng)
    t = np.arange(int(np.ceil(duration_s * FPS)) + 1) / FPS
    joints = joints_of(_interpolate(times, frames, t), BodyShape.average(NOMINAL_STATURE_M))
    return MotionClip(f"procedural_{kind}", joints, FPS, category=kind, subject="procedural")
