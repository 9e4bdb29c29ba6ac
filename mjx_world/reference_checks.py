"""The reference world's preconditions: its own reading of the checks of the primitive x profile table
(``mjx_world.profiles.CHECKS``). Internal to :mod:`mjx_world.reference` (a mixin of its ReferenceWorld)."""
from __future__ import annotations

import numpy as np
from mjx_world.reference_tables import (_CONTAINS, _COVERED, _FILLED, _INSIDE, _INSOURCE, _OPEN, _SATURATED,
                                        _TOGGLED)


class Checks:
    """Preconditions over the reference world's arrays."""

    def _closed_container_of(self, t: int) -> bool:
        if not self._valid(t):
            return False
        closed = self._openable & ~self.unary[_OPEN] & self.present
        return bool(np.any(self.binary[_INSIDE, t] & closed))

    def _particles(self, t: int, effect: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(candidates, supported, removable) systems of a particle effect at ``t`` with the held tool:
        WIPE looks at what covers ``t``, SOAK_UNDER at what the source ``t`` produces now, SOAK_INSIDE at what
        the container ``t`` contains or is filled with."""
        none = np.zeros(self.capacity, bool)
        if not self._valid(t):
            return none, none, none
        pt = self._pt
        h = self.held
        if effect == "pour":                # what the held object pours, and what of it fills a container
            if h < 0:
                return none, none, none
            b = self.binary
            fills = (b[_FILLED, h] | pt.makes[h]) & self.present
            pours = (b[_CONTAINS, h] | b[_INSOURCE, h] | pt.applies[h]) & self.present | fills
            soaks = np.zeros(self.capacity, bool)   # a remover target takes up what is poured on it (its own state)
            for s in np.flatnonzero(pours & pt.support[t]):
                soaks[s] = ((not pt.needs_toggle[t, s] or bool(self.unary[_TOGGLED, t]))
                            and (not pt.needs_sat[t, s] or bool((pt.sat_with[s] & b[_SATURATED, t]).any()))
                            and not b[_SATURATED, t, s])
            return pours, fills, soaks
        if effect == "soak_under":
            on = bool(self.unary[_TOGGLED, t])
            cand = (pt.makes[t] | self.binary[_INSOURCE, t]) & (on | ~pt.makes_needs_toggle[t])
            if pt.applier[t]:                   # a sprayer (strict): what it holds, when on if it needs to be
                cand = (pt.applies[t] | self.binary[_INSOURCE, t]) & (on | ~pt.applier_needs_toggle[t])
        elif effect == "soak_inside":
            cand = self.binary[_CONTAINS, t] | self.binary[_FILLED, t]
        else:
            cand = self.binary[_COVERED, t].copy()
        cand = cand & self.present
        if h < 0:
            return cand, none, none
        rem = np.zeros(self.capacity, bool)
        for s in np.flatnonzero(cand & pt.support[h]):   # OmniGibson's check_conditions_for_system, per system
            toggled_ok = not pt.needs_toggle[h, s] or bool(self.unary[_TOGGLED, h])
            soaked_ok = not pt.needs_sat[h, s] or bool((pt.sat_with[s] & self.binary[_SATURATED, h]).any())
            rem[s] = toggled_ok and soaked_ok and not self.binary[_SATURATED, h, s]
        return cand, cand & pt.support[h], rem

    def _check(self, check: str, t: int, arg: int, effect: str = "none") -> bool:
        """Does precondition ``check`` (profiles.CHECKS) hold for target ``t`` (raw argument ``arg``) in a row
        whose effect is ``effect``?"""
        h = self.held
        if check in ("known", "implemented"):
            return False
        if check == "has_argument":
            return arg != -1
        if check == "resolved":
            return self._valid(t)
        if check == "holding":
            return h >= 0
        if check == "hand_free_or_same":
            return h < 0 or h == t
        if check == "hand_free":
            return h < 0
        if check == "openable":
            return self._has(self._openable, t)
        if check == "toggleable":
            return self._has(self._toggleable, t)
        if check == "graspable":
            return not self._has(self._fixed, t) and not self._has(self._agent, t)
        if check == "not_in_closed":
            return not self._closed_container_of(t)
        if check == "target_open":
            return not self._has(self._openable, t) or self._has(self.unary[_OPEN], t)
        if check == "near":
            return self.agent_near == t
        if check in ("target_not_held", "tool_not_target"):
            return t != h
        if check == "tool_slicer":
            return self._has(self._slicer, h)
        if check == "tool_remover":
            return self._has(self._remover, h)
        if check == "sliceable":
            return self._has(self._sliceable, t)
        if check == "particle_source":
            return self._has(self._source, t)
        if check == "source_or_applier":
            return self._has(self._source, t) or self._has(self._pt.applier, t)
        if check == "fillable":
            return self._has(self._fillable, t)
        if check == "receptacle":
            return self._has(self._receptacle, t)
        if check == "heat_source":
            return self._has(self._th.source, t)
        if check == "heat_element":
            return not self._has(self._th.needs_inside, t)
        if check == "coverable":
            return self._has(self._pt.coverable, t)
        if check == "pour_target":
            return self._has(self._fillable, t) or self._has(self._pt.coverable, t)
        if check == "cloth":
            return self._has(self._cloth, t)
        if check == "attachable":
            return self._has(self._attachable, h) and self._has(self._attachable, t)
        if check == "hang_support":
            return self._has(self._fixed, t) or self._has(self._hook, t)
        if check == "screwable":
            return self._has(self._screwable, h)
        if check in ("has_particles", "tool_supports", "tool_ready"):
            sets = self._particles(t, effect)
            return bool(sets[("has_particles", "tool_supports", "tool_ready").index(check)].any())
        raise KeyError(f"reference world: check {check!r} of profiles.CHECKS is not implemented")
