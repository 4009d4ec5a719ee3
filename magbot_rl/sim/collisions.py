"""Collisions on a shared floor, by kind and by the agents involved.

Reading contacts costs a number of sensors linear in the agents: one contact sensor per mover and one per MagBot
(its whole subtree) count everything they touch, and per MagBot and cube two pad sensors count its grasp. These
run inside ``mujoco.rollout`` at every 1 ms step. Only at the steps where an agent touched something other than
a cube it grips are the contacts themselves read (from the recorded state, with ``mj_fwdPosition``) and
classified by the geoms' owners; a MagBot's own movers and parts never collide with it (explicit exclude pairs
in the scene).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from magbot_rl.model.scene import (
    SceneConfig,
    grasp_sensor,
    magbot_body_names,
    magbot_contact_sensor,
    mover_contact_sensor,
    object_body,
    object_names,
)


@dataclass(frozen=True)
class Collisions:
    """Collisions seen in any physics step of the last advance, by kind, naming the agents (mover index k,
    MagBot index b) and objects (``cube0``, ``pedestal1``, ...) involved."""

    mover_mover: tuple[tuple[int, int], ...] = ()  # (k1, k2), k1 < k2
    mover_off_tiles: tuple[int, ...] = ()  # k: its footprint left the tiles
    mover_objects: tuple[tuple[int, str], ...] = ()  # (k, object)
    magbot_tiles: tuple[int, ...] = ()  # b: any part of it touched the tiles
    magbot_objects: tuple[tuple[int, str], ...] = ()  # (b, object); its pads touching a cube are a grasp, not this
    magbot_magbot: tuple[tuple[int, int], ...] = ()  # (b1, b2), b1 < b2
    magbot_movers: tuple[tuple[int, int], ...] = ()  # (b, k): a mover other than its own three

    @staticmethod
    def kinds() -> tuple[str, ...]:
        """Names of the kinds, in field order."""
        return _KINDS

    def counts(self) -> dict[str, int]:
        """Number of colliding pairs (or movers off the tiles) per kind."""
        return {kind: len(getattr(self, kind)) for kind in self.kinds()}

    def __bool__(self) -> bool:
        return self != NO_COLLISIONS

    def union(self, other: Collisions) -> Collisions:
        """Collisions seen in either advance."""
        return Collisions(
            *(tuple(sorted(set(getattr(self, kind)) | set(getattr(other, kind)))) for kind in self.kinds())
        )

    def for_magbot(self, magbot: int, movers: tuple[int, ...]) -> dict[str, int]:
        """Per kind, how many of these collisions involve MagBot ``magbot`` or one of its ``movers``."""
        mine = set(movers)
        return {
            "mover_mover": sum(1 for a, b in self.mover_mover if a in mine or b in mine),
            "mover_off_tiles": sum(1 for k in self.mover_off_tiles if k in mine),
            "mover_objects": sum(1 for k, _ in self.mover_objects if k in mine),
            "magbot_tiles": sum(1 for b in self.magbot_tiles if b == magbot),
            "magbot_objects": sum(1 for b, _ in self.magbot_objects if b == magbot),
            "magbot_magbot": sum(1 for a, b in self.magbot_magbot if magbot in (a, b)),
            "magbot_movers": sum(1 for b, k in self.magbot_movers if b == magbot or k in mine),
        }

    def for_mover(self, mover: int) -> dict[str, int]:
        """Per kind that names a mover (mover_mover, mover_off_tiles, mover_objects, magbot_movers), how many of
        these collisions involve mover ``mover`` itself."""
        return {
            "mover_mover": sum(1 for a, b in self.mover_mover if mover in (a, b)),
            "mover_off_tiles": sum(1 for k in self.mover_off_tiles if k == mover),
            "mover_objects": sum(1 for k, _ in self.mover_objects if k == mover),
            "magbot_movers": sum(1 for _, k in self.magbot_movers if k == mover),
        }


_KINDS = tuple(f.name for f in dataclasses.fields(Collisions))
NO_COLLISIONS = Collisions()

# Owner kinds of the geoms.
_OTHER, _TILE, _MOVER, _MAGBOT, _PAD, _OBJECT = range(6)


class ContactClassifier:
    """Reads a control period's contact sensors and classifies what collided."""

    def __init__(self, model: mujoco.MjModel, config: SceneConfig) -> None:
        self._model = model
        self._scratch = mujoco.MjData(model)  # scratch space only: a copy makes its own (see __getstate__)
        n_magbots, n_cubes = len(config.magbots), len(config.cubes)
        self.objects = object_names(config)

        def adr(name: str) -> int:
            return int(model.sensor_adr[model.sensor(name).id])

        self.mover_adr = np.array([adr(mover_contact_sensor(k)) for k in range(config.n_movers)], dtype=int)
        self.magbot_adr = np.array([adr(magbot_contact_sensor(b)) for b in range(n_magbots)], dtype=int)
        self.grasp_adr = np.array(
            [[[adr(grasp_sensor(b, side, c)) for side in ("left", "right")] for c in range(n_cubes)]
             for b in range(n_magbots)], dtype=int,
        ).reshape(n_magbots, n_cubes, 2)  # fmt: skip
        self._agent_adr = np.concatenate([self.mover_adr, self.magbot_adr])
        # Owner of every geom: (kind, index).
        kind, owner = np.full(model.ngeom, _OTHER), np.full(model.ngeom, -1)
        body_of = model.geom_bodyid
        for g in range(model.ngeom):
            name = model.body(body_of[g]).name
            if name.startswith("tile"):
                kind[g] = _TILE
        for k in range(config.n_movers):
            body = model.body(f"mover{k}/mover").id
            kind[body_of == body], owner[body_of == body] = _MOVER, k
        for b in range(n_magbots):
            for name in magbot_body_names():
                body = model.body(f"magbot{b}/{name}").id
                kind[body_of == body] = _PAD if name.startswith("pad") else _MAGBOT
                owner[body_of == body] = b
        for o, name in enumerate(self.objects):
            body = model.body(object_body(name)).id
            kind[body_of == body], owner[body_of == body] = _OBJECT, o
        self._kind, self._owner = kind, owner
        self._is_cube = np.array([name.startswith("cube") for name in self.objects] + [False])

    def pad_contacts(self, sensors: np.ndarray, magbot: int, cube: int) -> tuple[bool, bool]:
        """Whether a MagBot's left and right pad touched a cube in the period of ``sensors`` (steps, nsensordata)."""
        if not (0 <= cube < self.grasp_adr.shape[1]):
            raise ValueError(f"the scene has no cube {cube}; it has {self.grasp_adr.shape[1]}")
        seen = sensors[:, self.grasp_adr[magbot, cube]].max(axis=0)
        return bool(seen[0] > 0), bool(seen[1] > 0)

    def flagged_steps(self, sensors: np.ndarray) -> np.ndarray:
        """Steps ``(S,)`` at which an agent touched something other than a cube its pads grip, each the first of a
        run in which every agent's number of such contacts stays the same (a new partner shows as one more)."""
        if not sensors[:, self._agent_adr].any():  # nothing touched any agent: the common case
            return np.zeros(0, dtype=int)
        counts = sensors[:, self.mover_adr]
        if len(self.magbot_adr):
            grips = sensors[:, self.grasp_adr].reshape(len(sensors), len(self.magbot_adr), -1).sum(-1)
            counts = np.concatenate([counts, sensors[:, self.magbot_adr] - grips], axis=1)
        active = (counts > 0).any(axis=1)
        if not active.any():
            return np.zeros(0, dtype=int)
        changed = np.ones(len(sensors), dtype=bool)
        changed[1:] = (counts[1:] != counts[:-1]).any(axis=1)
        return np.flatnonzero(active & changed)

    def __getstate__(self) -> dict:
        """All but the scratch data, which a copy builds anew: pickling an MjData copies a plugin's private pointer
        (the realism mode's ``mujoco.pid``), which both copies would free."""
        state = self.__dict__.copy()
        del state["_scratch"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._scratch = mujoco.MjData(self._model)

    def classify(self, state: np.ndarray, state_spec: int) -> dict[str, set]:
        """Collisions, by kind, among the contacts of a recorded full-physics ``state``."""
        model, data = self._model, self._scratch
        mujoco.mj_setState(model, data, state, state_spec)
        mujoco.mj_fwdPosition(model, data)
        found: dict[str, set] = {kind: set() for kind in Collisions.kinds()}
        if data.ncon == 0:
            return found
        geoms = data.contact.geom[: data.ncon]
        kinds, owners = self._kind[geoms], self._owner[geoms]
        for (kind_a, kind_b), (owner_a, owner_b) in zip(kinds.tolist(), owners.tolist()):
            if kind_a > kind_b:
                kind_a, kind_b, owner_a, owner_b = kind_b, kind_a, owner_b, owner_a
            if kind_a == _MOVER and kind_b == _MOVER:
                found["mover_mover"].add((min(owner_a, owner_b), max(owner_a, owner_b)))
            elif kind_a == _MOVER and kind_b in (_MAGBOT, _PAD):
                found["magbot_movers"].add((owner_b, owner_a))
            elif kind_a == _MOVER and kind_b == _OBJECT:
                found["mover_objects"].add((owner_a, self.objects[owner_b]))
            elif kind_a == _TILE and kind_b in (_MAGBOT, _PAD):
                found["magbot_tiles"].add(owner_b)
            elif kind_a in (_MAGBOT, _PAD) and kind_b in (_MAGBOT, _PAD) and owner_a != owner_b:
                found["magbot_magbot"].add((min(owner_a, owner_b), max(owner_a, owner_b)))
            elif kind_a in (_MAGBOT, _PAD) and kind_b == _OBJECT:
                if not (kind_a == _PAD and self._is_cube[owner_b]):  # a pad on a cube is a grasp
                    found["magbot_objects"].add((owner_a, self.objects[owner_b]))
        return found
