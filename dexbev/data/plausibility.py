"""Plausibility checks: data that parses but cannot be right (a lab's driver and a config that disagree).

Each is on by default and turned off, or its tolerance changed, in the dataset config's `checks` section, which no
stage's hash reads (a check refuses data; it never changes what is written):

    checks:
      tcp_reach: true              # the FK TCP stays within the arm's reach of its base (two joints swapped?)
      tcp_below_base_m: 0.35       # ... and no lower than this below the base: under the table (null: off)
      ee_within_m: 0.05            # the dataset's EE field within this of the FK TCP (null: off)
      gripper_direction: true      # a gripper mapping on the model's own joint closes the way the model does
      fps_tolerance: 0.05          # |fps x median timestamp spacing - 1| at most this (null: off)
"""

from __future__ import annotations

import numpy as np

DEFAULTS = {
    "tcp_reach": True,
    # Between good and bad data: the suite's Lift experts reach 0.28 m below the base under camera+layout+mount
    # (sim_lift_panda_100 episode 78; the layout lowers the table by up to 10 cm), which 0.25 m rejected; a Panda
    # log with joints 2 and 4 swapped puts its TCP 0.43 m below (tests/data/test_plausibility.py).
    "tcp_below_base_m": 0.35,
    "ee_within_m": 0.05,
    "gripper_direction": True,
    "fps_tolerance": 0.05,
}
#: The reach a check allows past the model's farthest sampled TCP (sampling misses the very edge).
REACH_MARGIN = 1.05


class ImplausibleData(ValueError):
    """Data that reads but cannot be right; the message says which check, where, and the flag that turns it off."""


def check_settings(cfg) -> dict:
    """The dataset's ``checks`` over the defaults; an unknown key is an error naming it."""
    given = dict(cfg.get("checks") or {}) if cfg is not None else {}
    unknown = sorted(set(given) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"dataset '{cfg.get('name')}': checks has unknown keys {unknown} (known: {sorted(DEFAULTS)})")
    return {**DEFAULTS, **given}


def arm_reach(robot, arm: str) -> float:
    return REACH_MARGIN * robot.reach[arm]


def check_tcp(robot, T_base_tcp: np.ndarray, where: str, settings: dict) -> None:
    """(T, A, 4, 4) FK TCP poses in the base frame: within reach, and not under the table."""
    for a, arm in enumerate(robot.arms):
        p = T_base_tcp[:, a, :3, 3]
        if settings["tcp_reach"]:
            dist, reach = np.linalg.norm(p, axis=-1), arm_reach(robot, arm)
            far = np.flatnonzero(dist > reach)
            if len(far):
                f = int(far[0])
                raise ImplausibleData(
                    f"{where} frame {f}: the FK TCP of arm '{arm}' is {dist[f]:.2f} m from its base, beyond the "
                    f"'{robot.name}' model's reach ({reach:.2f} m): are two joints swapped in source.joint_map, or "
                    "joint units wrong (degrees, encoder ticks)? (checks.tcp_reach: false turns this off)"
                )
        below = settings["tcp_below_base_m"]
        if below is not None:
            low = np.flatnonzero(p[:, 2] < -float(below))
            if len(low):
                f = int(low[0])
                raise ImplausibleData(
                    f"{where} frame {f}: the FK TCP of arm '{arm}' is {-p[f, 2]:.2f} m below its base, under the "
                    f"table (checks.tcp_below_base_m = {float(below):g} m): are two joints swapped in "
                    "source.joint_map, or a joint's sign or zero offset wrong? (null turns this off)"
                )


def check_ee_near_fk(offset_m: np.ndarray, where: str, settings: dict) -> None:
    """(T,) distances between the dataset's EE field and the FK TCP of one arm."""
    limit = settings["ee_within_m"]
    if limit is None:
        return
    far = np.flatnonzero(offset_m > float(limit))
    if len(far):
        f = int(far[0])
        raise ImplausibleData(
            f"{where} frame {f}: the dataset's EE field is {offset_m[f]:.3f} m from the FK TCP, over "
            f"checks.ee_within_m = {float(limit):g} m: is it another point (the flange?), another frame (the world, "
            "not the base?), or are the joints mapped wrong? (checks.ee_within_m: null turns this off)"
        )


def check_gripper_direction(grippers, robot, joint_map: dict[str, str], where: str, settings: dict) -> None:
    """A gripper read from the model's own gripper joint must close the way the model's joint closes."""
    if not settings["gripper_direction"]:
        return
    for g in grippers:
        spec = robot.arms[g.arm].gripper
        if g.topic or g.feature or g.joint != joint_map.get(spec.joint, spec.joint):
            continue  # another signal: its direction is the config's word
        model_sign, given_sign = np.sign(spec.closed - spec.open), np.sign(g.closed - g.open)
        if model_sign != given_sign:
            raise ImplausibleData(
                f"{where}: source.gripper of arm '{g.arm}' reads the model's gripper joint '{g.joint}' with "
                f"open={g.open:g}, closed={g.closed:g}, but the '{robot.name}' model closes that joint from "
                f"{spec.open:g} to {spec.closed:g}: open and closed are swapped (checks.gripper_direction: false "
                "turns this off)"
            )


def check_fps(timestamps: np.ndarray, fps: float, where: str, settings: dict) -> None:
    """The declared frame rate against the episode's median timestamp spacing."""
    tolerance = settings["fps_tolerance"]
    if tolerance is None or fps is None or len(timestamps) < 3:
        return
    spacing = float(np.median(np.diff(np.asarray(timestamps, np.float64))))
    if spacing > 0 and abs(float(fps) * spacing - 1.0) > float(tolerance):
        raise ImplausibleData(
            f"{where}: the source declares {float(fps):g} fps, but its timestamps are {spacing:.4g} s apart "
            f"(median; {1.0 / spacing:.3g} fps): which is right? Fix the metadata (e.g. meta/info.json `fps`) or the "
            f"timestamps (checks.fps_tolerance = {float(tolerance):g}; null turns this off)"
        )
