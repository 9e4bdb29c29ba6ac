"""How the reference world moves objects: navigation, grasp, release and placement with their poses and
support relations. Internal to :mod:`mjx_world.reference` (a mixin of its ReferenceWorld)."""
from __future__ import annotations

import numpy as np

from mjx_world.primitives import APPROACH_M, HAND_OFFSET
from mjx_world.state import NO_OBJECT
from mjx_world.reference_tables import (_ATTACHED, _DRAPED, _INSIDE, _NEXTTO, _ONTOP, _OVERLAID, _PLACEMENT,
                                        _SUPPORT, _SYMMETRIC, _TOUCHING)


class Motion:
    """Navigation, grasping and placing over the reference world's arrays."""

    def _move(self, a: int, new_pos, carried: np.ndarray) -> None:
        """``a`` to ``new_pos``; the ``carried`` objects keep their offset to it."""
        delta = np.asarray(new_pos, np.float32) - self.pose[a]
        self.pose[carried] += delta
        self.pose[a] = new_pos

    def _hand_pos(self) -> np.ndarray:
        return self.agent_pos + HAND_OFFSET

    def _clear_support(self, a: int) -> None:
        for p in _SUPPORT:
            self.binary[p, a, :] = False
        for p in _SYMMETRIC:
            self.binary[p, :, a] = False

    def _floor_of_room(self, room: int) -> int:
        floors = self._floor & self.present
        in_room = np.flatnonzero(floors & (self.room == room))
        if in_room.size:
            return int(in_room[0])
        anywhere = np.flatnonzero(floors)
        return int(anywhere[0]) if anywhere.size else NO_OBJECT

    def _navigate(self, t: int, set_near: bool) -> None:
        """Teleport APPROACH_M short of ``t`` (in the plane); the held object and its contents follow."""
        d = (self.pose[t] - self.agent_pos) * np.array([1.0, 1.0, 0.0], np.float32)
        dist = float(np.linalg.norm(d))
        if dist > APPROACH_M:
            self.agent_pos = (self.agent_pos + d * np.float32((dist - APPROACH_M) / max(dist, 1e-6))).astype(np.float32)
        self.agent_room = int(self.room[t])
        if set_near:
            self.agent_near = t
        h = self.held
        if h >= 0:
            carried = self._contents(h)
            self._move(h, self._hand_pos(), carried)
            self.room[carried] = self.agent_room
            self.room[h] = self.agent_room

    def _drop_contents(self, t: int) -> None:
        """What is in or on ``t`` stays where ``t`` was: it takes over ``t``'s support relations."""
        for x in np.flatnonzero(self._contents(t)):
            for p in _SUPPORT:
                self.binary[p, x, :] = self.binary[p, t, :]
                self.binary[p, x, t] = False

    def _grasp(self, t: int, carry: bool) -> None:
        """``t`` into the hand; its contents come along (``carry``) or stay, taking over ``t``'s support."""
        contents = self._contents(t)
        if not carry:
            self._drop_contents(t)
        else:                                          # what comes along leaves the containers t leaves
            for x in np.flatnonzero(contents):
                self.binary[_INSIDE, x] &= ~self.binary[_INSIDE, t]
        self._clear_support(t)
        carried = contents if carry else np.zeros(self.capacity, bool)
        self._move(t, self._hand_pos(), carried)
        self.room[carried] = self.agent_room
        self.room[t] = self.agent_room
        self.held = t

    def _release(self) -> None:
        """Let go: the held object drops onto the floor of the agent's room, its contents with it."""
        h = self.held
        if h < 0:
            return
        f = self._floor_of_room(self.agent_room)
        contents = self._contents(h)
        self._clear_support(h)
        if f >= 0:
            self._rest_on(h, f)
        self._move(h, np.array([self.agent_pos[0], self.agent_pos[1], 0.0], np.float32), contents)
        self.held = NO_OBJECT

    def _rest_on(self, a: int, support: int) -> None:
        """``a`` lies on ``support``: ontop, and touching both ways."""
        self.binary[_ONTOP, a, support] = True
        self.binary[_TOUCHING, a, support] = self.binary[_TOUCHING, support, a] = True

    def _place(self, t: int, relation: str, carry: bool) -> None:
        """Release the held object ``relation`` ``t`` (its contents come along with ``carry``)."""
        h = self.held
        slot, offset, flat = _PLACEMENT[relation]
        contents = self._contents(h) if carry else np.zeros(self.capacity, bool)
        # beside: it stands where t stands, in what t is in, on (and touching) what t is on
        stands_in, stands_on = np.zeros(self.capacity, bool), np.zeros(self.capacity, bool)
        if relation == "beside":
            stands_in, stands_on = self.binary[_INSIDE, t].copy(), self.binary[_ONTOP, t].copy()
            stands_in[h] = stands_on[h] = False
            flat = not (stands_in.any() or stands_on.any())
        elif relation == "ontop_in":                   # on t, and in what t is in (strict PLACE_ON_TOP)
            stands_in = self.binary[_INSIDE, t].copy()
            stands_in[h] = False
        self._clear_support(h)
        self.binary[_INSIDE, h] |= stands_in
        for s in np.flatnonzero(stands_on):
            self._rest_on(h, int(s))
        self.binary[slot, h, t] = True
        if slot == _NEXTTO:
            self.binary[_NEXTTO, t, h] = True
        if slot == _ATTACHED:                          # hung / screwed / attached: it touches what holds it
            self.binary[_TOUCHING, h, t] = self.binary[_TOUCHING, t, h] = True
        if slot == _ONTOP:
            self._rest_on(h, t)
            self.binary[_OVERLAID, h, t] = bool(self._cloth[h])
            self.binary[_DRAPED, h, t] = bool(self._drapeable[h])
            self.binary[_ATTACHED, h, t] = bool(self._attachable[h] and self._attachable[t])
        room_t = int(self.room[t])
        if flat:
            f = self._floor_of_room(room_t)
            if f >= 0 and f != t:
                self._rest_on(h, f)
            base = self.pose[t] * np.array([1.0, 1.0, 0.0], np.float32)
        else:
            base = self.pose[t]
        self._move(h, base + np.asarray(offset, np.float32), contents)
        self.room[contents] = room_t
        self.room[h] = room_t
        self.held = NO_OBJECT
