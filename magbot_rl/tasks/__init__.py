"""The tasks, one per module: each has a frozen config, its scene, episode start, goals, reward terms and success."""

from magbot_rl.tasks.base import COLLISION_KINDS, TRACKING_MARGIN_M, Task
from magbot_rl.tasks.pick_place import PickPlaceConfig, PickPlaceTask
from magbot_rl.tasks.reach import ReachConfig, ReachTask
from magbot_rl.tasks.single_track import SingleTrackConfig, SingleTrackTask
from magbot_rl.tasks.transport import TransportConfig, TransportTask

TASKS = (ReachTask, PickPlaceTask, TransportTask, SingleTrackTask)

__all__ = [
    "COLLISION_KINDS",
    "TASKS",
    "TRACKING_MARGIN_M",
    "PickPlaceConfig",
    "PickPlaceTask",
    "ReachConfig",
    "ReachTask",
    "SingleTrackConfig",
    "SingleTrackTask",
    "Task",
    "TransportConfig",
    "TransportTask",
]
