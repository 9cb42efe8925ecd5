"""Prior video of Franka Kitchen tasks from the scripted experts, recorded as a rosbag2.

Per episode: an ``episode`` marker with the task name, then at each control step the camera
image, its CameraInfo, the robot's ``joint_states`` and the task joints on ``object_states``.
No actions: the prior is action-free, and whether training may read ``joint_states`` is the
user's choice (the observation topic is a parameter).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from msg_adapters import (
    array_to_compressed,
    array_to_image,
    array_to_joint_state,
    camera_info_from_intrinsics,
    intrinsics_from_fovy,
)
from vgsd_ros.data.bag_writer import BagWriter
from vgsd_ros.data.camera_look import CameraLook
from vgsd_ros.data.episodes_bag import EPISODE_GAP_NS

IMAGE_TOPIC = "/camera/image_raw"


@dataclass
class KitchenPriorReport:
    """What was recorded: episodes per task and how many of them the expert solved."""

    path: Path
    episodes: dict[str, int] = field(default_factory=dict)
    successes: dict[str, int] = field(default_factory=dict)
    frames: int = 0

    def rates(self) -> dict[str, float]:
        return {t: self.successes.get(t, 0) / n for t, n in self.episodes.items()}


def write_kitchen_prior(
    tasks: Sequence[str],
    episodes: int,
    out: str | Path,
    *,
    width: int = 84,
    height: int = 84,
    compressed: str | None = None,
    storage: str = "mcap",
    seed: int = 0,
    steps: int | None = None,
    camera: str = "default",
    video_only: bool = False,
    look: CameraLook | None = None,
    view_offset: tuple[float, float] = (0.0, 0.0),
    progress: Callable[[int], None] | None = None,
) -> KitchenPriorReport:
    """``episodes`` expert episodes per task (seeds ``seed``, ``seed+1``, ...), images ``width``×``height``.

    ``compressed`` is None (sensor_msgs/Image rgb8) or ``png`` / ``jpeg`` (CompressedImage);
    ``steps`` control steps per episode, by default each task's own (``KitchenTask.episode_length``).
    ``video_only`` records what a camera alone gives: the images, their CameraInfo and the
    markers, no ``joint_states`` or ``object_states``. ``look`` records every frame as another
    camera would see it (``CameraLook``: moved pixels, colour balance, exposure), ``view_offset``
    turns the default view (azimuth, elevation, degrees): video from a camera that is not the robot's.
    """
    from vgsd_ros.data.kitchen_experts import rollout_kitchen_expert
    from vgsd_ros.envs.kitchen import Kitchen, task_by_name

    for t in tasks:
        task_by_name(t)
    if compressed not in (None, "png", "jpeg"):
        raise ValueError(f"compressed: expected png or jpeg, got {compressed!r}")
    env = Kitchen(camera=camera, view_offset=view_offset)
    look = look or CameraLook()
    k = intrinsics_from_fovy(width, height, env.camera_fovy)
    period_ns = int(round(env.control_period * 1e9))
    report = KitchenPriorReport(Path(out))
    t_ns = EPISODE_GAP_NS
    with BagWriter(out, storage) as bag:
        ts = bag.types
        for task in tasks:
            for i in range(episodes):
                r = rollout_kitchen_expert(env, task, seed + i, render=lambda e: e.render(width, height), steps=steps)
                bag.write("/episode", ts.String(data=task), t_ns)
                for frame, q, obj in zip(look(r["frames"]), r["joints"], r["objects"]):
                    t_ns += period_ns
                    if compressed:
                        img = array_to_compressed(frame, ts, fmt=compressed, stamp_ns=t_ns)
                    else:
                        img = array_to_image(frame, ts, stamp_ns=t_ns)
                    bag.write(IMAGE_TOPIC, img, t_ns)
                    bag.write(
                        "/camera/camera_info", camera_info_from_intrinsics(k, width, height, ts, stamp_ns=t_ns), t_ns
                    )
                    if not video_only:
                        bag.write("/joint_states", array_to_joint_state(env.joint_names, q, ts, stamp_ns=t_ns), t_ns)
                        bag.write(
                            "/object_states", array_to_joint_state(env.object_joint_names, obj, ts, stamp_ns=t_ns), t_ns
                        )
                    report.frames += 1
                t_ns += EPISODE_GAP_NS
                report.episodes[task] = report.episodes.get(task, 0) + 1
                report.successes[task] = report.successes.get(task, 0) + int(r["success"])
                if progress:
                    progress(1)
    env.close()
    return report
