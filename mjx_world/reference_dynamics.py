"""What the reference world does by itself after every primitive (washers and dryers, heat sources and sinks,
running particle sources, transition rules): the JAX world's ``primitives._world_dynamics`` written again
in plain Python. Internal to :mod:`mjx_world.reference` (a mixin of :class:`~mjx_world.reference.ReferenceWorld`)."""
from __future__ import annotations

import math

import numpy as np

from mjx_world import ambient as AM
from mjx_world import fire as FI
from mjx_world import thermal as TH
from mjx_world import transitions as TR
from mjx_world.reference_tables import (_CONTAINS, _COOKED, _COVERED, _FILLED, _FROZEN, _FUTURE, _HOT, _INSIDE,
                                        _INSOURCE, _ON_FIRE, _ONTOP, _OPEN, _REAL, _SATURATED, _SLICED, _SUPPORT, _TOGGLED)


class Dynamics:
    """The world's own dynamics over the reference world's arrays (``self.binary``, ``self.unary``, ...)."""

    def _launder(self) -> None:
        """Running washers clean what is inside them (a system it lists, with a cleaner it needs in the
        washer) and leave it wet; running dryers dry it."""
        pt = self._pt
        on = self.unary[_TOGGLED] & self.present
        water = pt.water & self.present
        for w in np.flatnonzero(pt.washer & on):
            hold = self.binary[_CONTAINS, w] | self.binary[_FILLED, w]
            for x in np.flatnonzero(self.binary[_INSIDE, :, w] & self.present):
                for sys in np.flatnonzero(pt.wash_removes):
                    if not pt.wash_needs[sys].any() or (pt.wash_needs[sys] & hold).any():
                        self.binary[_COVERED, x, sys] = False
                self.binary[_SATURATED if self._remover[x] else _COVERED, x, water] = True
                self.unary[_REAL, water], self.unary[_FUTURE, water] = True, False
        for d in np.flatnonzero(pt.dryer & on):
            for x in np.flatnonzero(self.binary[_INSIDE, :, d] & self.present):
                self.binary[_SATURATED, x, water] = self.binary[_COVERED, x, water] = False

    def _exposed_to(self, h: int) -> np.ndarray:
        """bool[O]: what the heat source / sink ``h`` acts on if active (in it, or on it unless it heats only
        its inside; directly or through one holder)."""
        th = self._th
        inside, ontop = self.binary[_INSIDE], self.binary[_ONTOP]
        holder = inside | ontop
        in_h = inside[:, h] | holder[:, inside[:, h]].any(axis=1)      # in it, or in / on something in it
        on_h = ontop[:, h] | holder[:, ontop[:, h]].any(axis=1)        # on it, or in / on a pan on it
        return (in_h if th.needs_inside[h] else (in_h | on_h)) & self.present

    def _active_source(self, h: int) -> bool:
        th = self._th
        return not ((th.needs_toggle[h] and not self.unary[_TOGGLED, h]) or (th.needs_closed[h] and self.unary[_OPEN, h]))

    def _fire_rules(self) -> None:
        """The task's transition rules (mjx_world.transitions), in order, each at most once at its first
        eligible vessel (or cut object)."""
        tr, th = self._tr, self._th
        if not (tr.kind != TR.KIND_NONE).any():
            return
        hot = np.zeros((TR.MAX_RULES, self.capacity), bool)           # vessels each rule's sources heat
        for h in np.flatnonzero(th.source & self.present):
            if self._active_source(h):
                for r in range(TR.MAX_RULES):
                    if tr.source[r, h] or (tr.any_source[r] and th.source_c[h] > TH.ROOM_C):
                        hot[r] |= self._exposed_to(h)
        for r in range(TR.MAX_RULES):
            if tr.kind[r] != TR.KIND_NONE:
                self._fire_rule(r, hot[r])

    def _fire_rule(self, r: int, hot: np.ndarray) -> None:
        tr = self._tr
        kind = tr.kind[r]
        exists = self.present & ~self.unary[_FUTURE]
        groups = [g for g in range(TR.MAX_INPUTS) if tr.inp_used[r, g]]

        start = self._unary_start
        existed = self.present & ~start[_FUTURE]

        def members(g):
            # an input's states hold now, or held when the primitive ended, before heat sources acted: a rule
            # fires at the first moment its conditions hold, so an apple that the stove cooks during the
            # step was still uncooked when the saucepan's recipe fired (OmniGibson checks rules every step)
            now, then = tr.inp[r, g] & exists, tr.inp[r, g] & exists & existed
            for p in np.flatnonzero(tr.inp_req[r, g]):
                now &= self.unary[p] == tr.inp_val[r, g, p]
                then &= start[p] == tr.inp_val[r, g, p]
            return now | then

        made = []
        for h in range(TR.MAX_OUTPUTS):
            made += list(np.flatnonzero(tr.out_obj[r, h] & self.unary[_FUTURE] & self.present))[: tr.out_count[r, h]]
        out_sys = np.flatnonzero(tr.out_sys[r] & self.present)
        hold = self.binary[_CONTAINS] | self.binary[_FILLED]
        for v in range(self.capacity):
            if kind == TR.KIND_CUT:
                if not (exists[v] and self.unary[_SLICED, v] and tr.inp[r, 0, v]):
                    continue
            else:
                if not (tr.vessel[r, v] and exists[v]):
                    continue
                if kind == TR.KIND_MACHINE and not self.unary[_TOGGLED, v]:
                    continue
                if kind == TR.KIND_HEAT and not hot[v]:
                    continue
                if kind == TR.KIND_MIX and not (tr.mixing_tool & exists & self.binary[_INSIDE, :, v]).any():
                    continue
                have = all((hold[v] & tr.inp[r, g]).any() if tr.inp_sys[r, g]
                           else (members(g) & self.binary[_INSIDE, :, v]).sum() >= tr.count[r, g] for g in groups)
                if not have:
                    continue
            if not made and all(hold[v, s] for s in out_sys):
                continue                                              # nothing new to make here
            self._transform(r, v, kind == TR.KIND_CUT, made, out_sys, members, groups)
            return

    def _transform(self, r, v, is_cut, made, out_sys, members, groups) -> None:
        tr = self._tr
        support = [(p, self.binary[p, v].copy()) for p in _SUPPORT]    # where the cut object was
        inside_of, ontop_of = self.binary[_INSIDE, v].copy(), self.binary[_ONTOP, v].copy()
        filled = False
        if is_cut:
            consumed = [v]
        else:
            consumed = [x for g in groups if not tr.inp_sys[r, g]
                        for x in np.flatnonzero(members(g) & self.binary[_INSIDE, :, v])]
            filled = any(self.binary[_FILLED, v, s] for g in groups if tr.inp_sys[r, g]
                         for s in np.flatnonzero(tr.inp[r, g]))
            for g in groups:
                if tr.inp_sys[r, g]:
                    for s in np.flatnonzero(tr.inp[r, g]):
                        self.binary[_CONTAINS, v, s] = self.binary[_FILLED, v, s] = False
        start = self._unary_start
        for x in set(consumed):
            self.binary[:, x, :] = False
            self.binary[:, :, x] = False
            if not start[_FUTURE, x]:
                self.unary[:, x] = start[:, x]      # used up as it was when the rule fired (before heat)
            self.unary[_FUTURE, x], self.unary[_REAL, x] = True, False
        for x in made:
            self.unary[_FUTURE, x], self.unary[_REAL, x] = False, True
            if is_cut:
                for p, row in support:
                    self.binary[p, x] |= row
            else:
                self.binary[_INSIDE, x, v] = True
            for p in np.flatnonzero(tr.out_req[r]):
                self.unary[p, x] = tr.out_val[r, p]
            self.pose[x] = self.pose[v]
        for s in out_sys:
            self.unary[_FUTURE, s], self.unary[_REAL, s] = False, True
            if is_cut:
                self.binary[_CONTAINS, inside_of, s] = True
                self.binary[_COVERED, ontop_of, s] = True
            else:
                self.binary[_CONTAINS, v, s] = True
                self.binary[_FILLED, v, s] |= filled          # what filled the vessel became the output

    def _run_sources(self) -> None:
        """Every particle source producing a system now fills the fillable objects directly inside it."""
        pt = self._pt
        for src in np.flatnonzero(pt.makes.any(axis=1) & self.present):
            on = bool(self.unary[_TOGGLED, src])
            for sys in np.flatnonzero(self.present):
                if not (pt.makes[src, sys] or self.binary[_INSOURCE, src, sys]):
                    continue
                if pt.makes_needs_toggle[src, sys] and not on:
                    continue
                for x in np.flatnonzero(self.binary[_INSIDE, :, src] & self.present & self._fillable):
                    if x != src:
                        self.binary[_FILLED, x, sys] = self.binary[_CONTAINS, x, sys] = True

    def _heat_and_cool(self) -> None:
        """Every active heat source / sink brings what it affects to its temperature: hot / frozen follow it,
        cooked is set once reached (the source farthest from room temperature wins; unexposed objects keep
        their states)."""
        th = self._th
        best = np.full(self.capacity, -1)
        for h in np.flatnonzero(th.source & self.present):
            if not self._active_source(h):
                continue
            for o in np.flatnonzero(self._exposed_to(h)):
                if best[o] < 0 or abs(th.source_c[h] - TH.ROOM_C) > abs(th.source_c[best[o]] - TH.ROOM_C):
                    best[o] = h
        for o in np.flatnonzero(best >= 0):
            c = th.source_c[best[o]]
            self.unary[_HOT, o] = bool(th.heatable[o] and c >= th.heat_c[o])
            self.unary[_FROZEN, o] = bool(th.freezable[o] and c <= th.freeze_c[o])
            if th.cookable[o] and c >= th.cook_c[o]:
                self.unary[_COOKED, o] = True
        if th.ambient:          # hook (cover): cooling and thawing at room temperature (mjx_world.ambient)
            self._relax(best)

    def _relax(self, best: np.ndarray) -> None:
        """An object a source acts on (``best[o]`` its source) counts the primitives its source's temperature
        lasts at room temperature; every other one counts down, and is no longer hot nor frozen at the last."""
        th = self._th
        for o in range(self.capacity):
            if best[o] >= 0:
                c = float(th.source_c[best[o]])
                if th.heatable[o] and c >= th.heat_c[o]:
                    self.clock[o] = primitives_until(c, float(th.heat_c[o]))
                elif th.freezable[o] and c <= th.freeze_c[o]:
                    self.clock[o] = primitives_until(c, float(th.freeze_c[o]))
                else:
                    self.clock[o] = 0
            elif self.clock[o] > 0:
                self.clock[o] -= 1
                if self.clock[o] == 0:
                    self.unary[_HOT, o] = self.unary[_FROZEN, o] = False

    def _ignite(self) -> None:
        """Fire (:mod:`mjx_world.fire`, only for a task whose goal names ``on_fire``): a flammable object an
        active source hotter than its ignition temperature acts on catches fire; so does one in or on a burning
        object (directly or through one holder) whose fire is hotter than that, along up to ``MAX_CHAIN``
        objects; nothing puts a fire out."""
        fs, th = self._fire, self._th
        if not fs.active:
            return
        for h in np.flatnonzero(th.source & self.present):
            if self._active_source(h):
                for x in np.flatnonzero(self._exposed_to(h)):
                    if fs.flammable[x] and th.source_c[h] > fs.ignition_c[x]:
                        self.unary[_ON_FIRE, x] = True
        rests = self.binary[_INSIDE] | self.binary[_ONTOP]            # x in / on y
        # x can catch from f: x rests in / on f, or on something that rests in / on f; and f's fire is hot enough
        near = rests | (rests.astype(np.int32) @ rests.astype(np.int32) > 0)
        can = near & (np.asarray(fs.fire_c)[None, :] > np.asarray(fs.ignition_c)[:, None])
        for _ in range(FI.MAX_CHAIN):              # each round from the fires of the one before
            burning = self.unary[_ON_FIRE] & self.present
            catch = fs.flammable & self.present & ~self.unary[_ON_FIRE] & (can & burning[None, :]).any(axis=1)
            if not catch.any():
                break                              # nothing changed: the later rounds would not either
            self.unary[_ON_FIRE, catch] = True

    def _fill_by_cut(self, binary_before: np.ndarray, unary_before: np.ndarray) -> None:
        """A container an object was in when a cut rule diced it, and that contains the diced system now, is
        filled with it when the object is big enough for it (:mod:`mjx_world.quantity`)."""
        q = self._quantity
        if not q.active:
            return
        for x in np.flatnonzero(self.present & q.fills.any(axis=1)):
            if not (unary_before[_SLICED, x] and not unary_before[_FUTURE, x] and self.unary[_FUTURE, x]):
                continue
            for c in np.flatnonzero(binary_before[_INSIDE, x] & q.fills[x]):
                for sys in np.flatnonzero(q.dices_into[x]):
                    if self.binary[_CONTAINS, c, sys]:
                        self.binary[_FILLED, c, sys] = True


def primitives_until(start_c: float, threshold_c: float) -> int:
    """How many primitives at room temperature take an object from ``start_c`` across ``threshold_c``
    (OmniGibson's decay ``T(t) = 23 + (T0 - 23) exp(-0.02 t)``, :data:`mjx_world.ambient.PRIMITIVE_S` seconds a
    primitive; float32 arithmetic like the JAX world's): the least ``n`` with ``|T(n) - 23| < |threshold - 23|``,
    capped at :data:`mjx_world.ambient.CLOCK_MAX`, which is also the count where it never crosses."""
    f = np.float32
    above, limit = f(start_c) - f(AM.ROOM_C), f(threshold_c) - f(AM.ROOM_C)
    if abs(above) < abs(limit):
        return 0
    if above * limit <= 0:
        return AM.CLOCK_MAX
    t = math.log(float(abs(above)) / max(float(abs(limit)), 1e-6)) / (AM.DECAY_PER_S * AM.PRIMITIVE_S)
    return int(min(max(math.floor(t) + 1, 1), AM.CLOCK_MAX))
