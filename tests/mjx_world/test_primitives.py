"""Every primitive's preconditions, effects and failure codes in both profiles, from hand-built states.

The expectations are docs/omnigibson-primitives.md's (§b): e.g. OmniGibson's GRASP auto-navigates and never
checks containers, its PLACE_* release before positioning, OPEN/TOGGLE fail while holding, PLACE_UNDER is no
primitive there; ``strict`` enforces open containers, reachability and fixedness. Also: the step function
gives the same results eagerly, under ``jit`` and under ``vmap``, and the profile table renders as Markdown.
"""
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bt_compile import status as S
from mjx_world import failures as F
from mjx_world import profiles
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.primitives import (APPROACH_M, PRIMITIVE_ID, PRIMITIVES, NoiseConfig, compile_tables, make_statics,
                                  step_with)
from mjx_world.particles import particle_tables
from mjx_world.thermal import thermal_tables
from mjx_world.state import empty_state

(FLOOR, TABLE, APPLE, FRIDGE, RADIO, CUP, KNIFE, TRAY, SPONGE, SINK, STOVE, BUCKET, DUST, WATER, STAIN, DETERGENT,
 VACUUM, TOWEL, SHAKER, SESAME, ATOMIZER, ABSENT) = range(22)
O = 24
#: the slots' synsets: the particle tables (what the sponge / vacuum can remove, what the sink produces) come from
#: bddl's ability parameters through mjx_world.particles, as for a loaded task
SYNSETS = ("floor.n.01", "table.n.02", "apple.n.01", "electric_refrigerator.n.01", "radio_receiver.n.01", "cup.n.01",
           "carving_knife.n.01", "tray.n.01", "sponge.n.01", "sink.n.01", "stove.n.01", "bucket.n.01", "dust.n.01",
           "water.n.06", "stain.n.01", "detergent.n.02", "vacuum.n.04", "dishtowel.n.01", "sesame_seed__shaker.n.01",
           "sesame_seed.n.01", "detergent__atomizer.n.01")
SUBSTANCES = (DUST, WATER, STAIN, DETERGENT, SESAME)
KEY = jax.random.PRNGKey(0)
PROFILES = ("omnigibson", "strict")


def world():
    """A kitchen: apple and tray on the table, cup inside the closed fridge, knife and sponge on the floor, a
    sink, a stove, a bucket holding detergent, and a vacuum; a dish towel, a sesame shaker and a detergent
    sprayer (an atomizer, off) on the table; the
    table is covered with dust, the tray with a stain. The agent stands 5 m away on the floor. Slot ABSENT (and
    the padding) is not present."""
    s = empty_state(O)
    present = np.zeros(O, bool)
    present[:ABSENT] = True
    b = np.zeros(s.binary.shape, bool)
    for a, rel, c in ((APPLE, "ontop", TABLE), (TRAY, "ontop", TABLE), (CUP, "inside", FRIDGE), (KNIFE, "ontop", FLOOR),
                      (TABLE, "ontop", FLOOR), (FRIDGE, "ontop", FLOOR), (RADIO, "ontop", TABLE), (SPONGE, "ontop", FLOOR),
                      (TABLE, "covered", DUST), (TRAY, "covered", STAIN), (BUCKET, "contains", DETERGENT),
                      (VACUUM, "ontop", FLOOR), (TOWEL, "ontop", TABLE), (SHAKER, "ontop", TABLE),
                      (ATOMIZER, "ontop", TABLE), (ATOMIZER, "insource", DETERGENT)):
        b[BINARY_SLOT[rel], a, c] = True
    pose = np.zeros((O, 3), np.float32)
    pose[:ABSENT, 0] = np.arange(ABSENT) * 0.5 + 5.0
    u = np.zeros(s.unary.shape, bool)
    u[UNARY_SLOT["closed"], FRIDGE] = True
    u[UNARY_SLOT["frozen"], CUP] = True          # settled: the closed fridge has frozen the cup in it
    return s.replace(present=jnp.asarray(present), binary=jnp.asarray(b), unary=jnp.asarray(u),
                     room=jnp.where(jnp.asarray(present), 0, -1).astype(jnp.int32), pose=jnp.asarray(pose),
                     agent_room=jnp.asarray(0, jnp.int32))


_SUB_MASK = np.isin(np.arange(len(SYNSETS)), SUBSTANCES)
STATICS = make_statics(O, openable=[FRIDGE], toggleable=[RADIO, SINK, VACUUM, STOVE, ATOMIZER], fixed=[FLOOR, TABLE, FRIDGE, SINK, STOVE],
                       floor=[FLOOR], slicer=[KNIFE], sliceable=[APPLE], particle_remover=[SPONGE, VACUUM],
                       particle_source=[SINK], fillable=[BUCKET, CUP, SINK], cloth=[TOWEL],
                       drapeable=[TOWEL], attachable=[CUP, TRAY],
                       particles=particle_tables(SYNSETS, _SUB_MASK, np.zeros(len(SYNSETS), bool), O),
                       thermal=thermal_tables(SYNSETS, _SUB_MASK, O))
TABLES = {p: compile_tables(p) for p in PROFILES}
NO_NOISE_P = NoiseConfig().table()
#: One compiled step for every profile and noise setting: the tables are arguments, as in the episode runner.
STEP = jax.jit(step_with)


def act(state, name, obj=-1, profile="omnigibson", noise=NO_NOISE_P):
    """Execute primitive ``name`` (or a raw int id) on ``obj``: (state, status, code) as Python values."""
    pid = PRIMITIVE_ID[name] if isinstance(name, str) else name
    s, st, code = STEP(state, jnp.asarray(pid, jnp.int32), jnp.asarray([obj, -1], jnp.int32), KEY, STATICS,
                       TABLES[profile], noise)
    return s, int(st), int(code)


def run(state, plan, profile):
    """Run (name, obj) steps; every one must succeed."""
    for name, obj in plan:
        state, st, code = act(state, name, obj, profile)
        assert (st, F.name(code)) == (S.SUCCESS, "none"), (name, obj, F.name(code))
    return state


def rel(state, pred, a, b) -> bool:
    return bool(state.binary[BINARY_SLOT[pred], a, b])


def same(a, b) -> bool:
    return all(bool(jnp.array_equal(x, y)) for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


# ------------------------------------------------------------------------------------------- naming
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name", ["NAVIGATE_TO", "GRASP", "OPEN", "TOGGLE_ON", "PLACE_ON_TOP"])
def test_unknown_and_missing_objects_fail_with_their_codes(profile, name):
    w = run(world(), [("GRASP", APPLE)], profile) if name.startswith("PLACE") else world()
    for obj, code in ((-2, "object_unknown"), (ABSENT, "object_unknown"), (O + 3, "object_unknown"),
                      (-1, "missing_argument")):
        s, st, c = act(w, name, obj, profile)
        assert (st, F.name(c)) == (S.FAILURE, code), (name, obj)
        assert same(s, w), "a naming failure changes nothing"


@pytest.mark.parametrize("profile", PROFILES)
def test_unknown_primitive_ids_and_ghost_primitives_have_their_own_codes(profile):
    w = world()
    for pid in (-1, len(PRIMITIVES), 999):
        s, st, c = act(w, pid, APPLE, profile)
        assert (st, F.name(c)) == (S.FAILURE, "unknown_primitive") and same(s, w)
    for ghost in profiles.GHOST_PRIMITIVES:
        if ghost in PRIMITIVE_ID and ghost not in profiles.IMPLEMENTED[profile]:
            s, st, c = act(w, ghost, APPLE, profile)
            assert (st, F.name(c)) == (S.FAILURE, "not_implemented") and same(s, w), ghost


# ------------------------------------------------------------------------------------------- NAVIGATE_TO
@pytest.mark.parametrize("profile", PROFILES)
def test_navigate_teleports_short_of_the_target_and_carries_the_held_object(profile):
    w = world().replace(agent_pos=jnp.asarray([0.0, 3.0, 0.0]))
    s, st, c = act(w, "NAVIGATE_TO", FRIDGE, profile)
    assert st == S.SUCCESS and int(s.agent_near) == FRIDGE
    d = np.linalg.norm(np.asarray(s.pose[FRIDGE] - s.agent_pos)[:2])
    assert d == pytest.approx(APPROACH_M, abs=1e-4)
    s = run(s, [("GRASP", APPLE), ("NAVIGATE_TO", KNIFE)], profile)
    assert int(s.held) == APPLE
    assert np.linalg.norm(np.asarray(s.pose[APPLE] - s.agent_pos)[:2]) < 1e-4, "held object follows the hand"


# ------------------------------------------------------------------------------------------- GRASP
@pytest.mark.parametrize("profile", PROFILES)
def test_grasp_takes_the_object_and_clears_its_support(profile):
    s = run(world(), [("GRASP", APPLE)], profile)
    assert int(s.held) == APPLE and not rel(s, "ontop", APPLE, TABLE)
    s2, st, c = act(s, "GRASP", APPLE, profile)                 # the held object again: no-op success
    assert (st, c) == (S.SUCCESS, F.NONE) and same(s2, s)
    s3, st, c = act(s, "GRASP", KNIFE, profile)                 # a different object: hand full
    assert (st, F.name(c)) == (S.FAILURE, "hand_full") and same(s3, s)


def test_grasp_auto_navigates_in_both_profiles():
    for profile in PROFILES:
        s = run(world().replace(agent_pos=jnp.asarray([-10.0, 0.0, 0.0])), [("GRASP", KNIFE)], profile)
        assert np.linalg.norm(np.asarray(s.pose[KNIFE] - s.agent_pos)[:2]) < 1e-4 + 1.0 + 1e-3


def test_grasp_from_a_closed_container_and_of_furniture():
    og = run(world(), [("GRASP", CUP)], "omnigibson")            # OG: no container check
    assert int(og.held) == CUP and not rel(og, "inside", CUP, FRIDGE)
    s, st, c = act(world(), "GRASP", CUP, "strict")
    assert (st, F.name(c)) == (S.FAILURE, "container_closed") and int(s.held) == -1
    og = run(world(), [("GRASP", TABLE)], "omnigibson")          # OG: no fixedness check
    assert int(og.held) == TABLE
    s, st, c = act(world(), "GRASP", TABLE, "strict")
    assert (st, F.name(c)) == (S.FAILURE, "not_graspable")


def test_contents_stay_behind_in_omnigibson_and_come_along_in_strict():
    w = world()
    w = w.replace(binary=w.binary.at[BINARY_SLOT["ontop"], APPLE, TABLE].set(False)
                  .at[BINARY_SLOT["ontop"], APPLE, TRAY].set(True))
    og = run(w, [("GRASP", TRAY), ("NAVIGATE_TO", FRIDGE), ("PLACE_ON_TOP", FRIDGE)], "omnigibson")
    assert not rel(og, "ontop", APPLE, TRAY) and rel(og, "ontop", APPLE, TABLE), "apple stays where the tray was"
    st = run(w, [("GRASP", TRAY), ("NAVIGATE_TO", FRIDGE), ("PLACE_ON_TOP", FRIDGE)], "strict")
    assert rel(st, "ontop", APPLE, TRAY) and rel(st, "ontop", TRAY, FRIDGE)
    moved = lambda s, i: np.asarray(s.pose[i] - w.pose[i])
    assert np.allclose(moved(st, APPLE), moved(st, TRAY), atol=1e-4), "contents move with the container"
    assert np.allclose(moved(og, APPLE), 0.0) and not np.allclose(moved(og, TRAY), 0.0)


# ------------------------------------------------------------------------------------------- RELEASE
def test_release():
    for profile in PROFILES:
        s = run(world(), [("GRASP", APPLE), ("RELEASE", -1)], profile)
        assert int(s.held) == -1 and rel(s, "ontop", APPLE, FLOOR)
    s, st, c = act(world(), "RELEASE", -1, "omnigibson")
    assert (st, c) == (S.SUCCESS, F.NONE), "the bridge: RELEASE with an empty hand succeeds"
    s, st, c = act(world(), "RELEASE", -1, "strict")
    assert (st, F.name(c)) == (S.FAILURE, "hand_empty")


# ------------------------------------------------------------------------------------------- PLACE_*
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name", ["PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEXT_TO"])
def test_place_needs_a_held_object(profile, name):
    w = world()
    s, st, c = act(w, name, TABLE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "hand_empty") and same(s, w)


@pytest.mark.parametrize("profile", PROFILES)
def test_place_on_top_and_next_to(profile):
    s = run(world(), [("GRASP", APPLE), ("PLACE_ON_TOP", FRIDGE)], profile)
    assert int(s.held) == -1 and rel(s, "ontop", APPLE, FRIDGE) and not rel(s, "ontop", APPLE, TABLE)
    s = run(world(), [("GRASP", APPLE), ("PLACE_NEXT_TO", FRIDGE)], profile)
    assert rel(s, "nextto", APPLE, FRIDGE) and rel(s, "nextto", FRIDGE, APPLE) and rel(s, "ontop", APPLE, FLOOR)


def test_place_inside_a_closed_container():
    og = run(world(), [("GRASP", APPLE), ("PLACE_INSIDE", FRIDGE)], "omnigibson")   # OG never checks open
    assert rel(og, "inside", APPLE, FRIDGE) and int(og.held) == -1
    held = run(world(), [("GRASP", APPLE)], "strict")
    s, st, c = act(held, "PLACE_INSIDE", FRIDGE, "strict")
    assert (st, F.name(c)) == (S.FAILURE, "container_closed") and int(s.held) == APPLE
    s = run(world(), [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE), ("GRASP", APPLE), ("PLACE_INSIDE", FRIDGE)], "strict")
    assert rel(s, "inside", APPLE, FRIDGE)


def test_place_on_the_held_object_retargets_or_fails():
    # the bridge: an argument that is the held object means the last NAVIGATE_TO target
    og = run(world(), [("NAVIGATE_TO", FRIDGE), ("GRASP", APPLE), ("PLACE_INSIDE", APPLE)], "omnigibson")
    assert rel(og, "inside", APPLE, FRIDGE)
    held = run(world(), [("NAVIGATE_TO", FRIDGE), ("GRASP", APPLE)], "strict")
    s, st, c = act(held, "PLACE_ON_TOP", APPLE, "strict")
    assert (st, F.name(c)) == (S.FAILURE, "placement_failed") and int(s.held) == APPLE
    # no navigation target to fall back on: OmniGibson has already released the object when it fails
    held = run(world(), [("GRASP", APPLE)], "omnigibson")
    s, st, c = act(held, "PLACE_ON_TOP", APPLE, "omnigibson")
    assert (st, F.name(c)) == (S.FAILURE, "placement_failed") and int(s.held) == -1


def test_strict_places_inside_containers_only():
    """OmniGibson's pipeline accepts PLACE_INSIDE anywhere (its teleport fallback); strict needs an interior
    (bddl fillable, or a container in bddl's taxonomy: statics_from_task; hand-built worlds: fillable or
    openable)."""
    for p in PROFILES:
        held = run(world(), [("GRASP", APPLE), ("NAVIGATE_TO", TABLE)], p)
        s, st, c = act(held, "PLACE_INSIDE", TABLE, p)
        if p == "omnigibson":
            assert st == S.SUCCESS and rel(s, "inside", APPLE, TABLE)
        else:
            assert (st, F.name(c)) == (S.FAILURE, "target_lacks_ability") and same(s, held)
            assert rel(run(held, [("PLACE_INSIDE", BUCKET)], p), "inside", APPLE, BUCKET)
    assert STATICS.receptacle[BUCKET] and STATICS.receptacle[FRIDGE] and not STATICS.receptacle[TABLE]
    from mjx_world.primitives import statics_from_task
    from mjx_world.task import load_task
    t = load_task("loading_the_car")                 # a bare container.n.01 is one; a door is not
    st = statics_from_task(t)
    names = {t.synsets[i] for i in np.flatnonzero(st.receptacle)}
    assert {"container.n.01", "car.n.01"} <= names and "door.n.01" not in names


def test_place_under_is_no_primitive_in_omnigibson():
    held = run(world(), [("GRASP", APPLE)], "omnigibson")
    s, st, c = act(held, "PLACE_UNDER", TABLE, "omnigibson")
    assert (st, F.name(c)) == (S.FAILURE, "unknown_primitive") and same(s, held)
    s = run(world(), [("GRASP", APPLE), ("PLACE_UNDER", TABLE)], "strict")
    assert rel(s, "under", APPLE, TABLE) and int(s.held) == -1


def test_noise_fails_a_place_after_the_release_in_omnigibson():
    noise = NoiseConfig(per_primitive=(("PLACE_ON_TOP", 1.0),)).table()
    for p, released in (("omnigibson", True), ("strict", False)):
        held = run(world(), [("GRASP", APPLE)], p)
        s, st, c = act(held, "PLACE_ON_TOP", FRIDGE, p, noise)
        assert (st, F.name(c)) == (S.FAILURE, "noise") and not rel(s, "ontop", APPLE, FRIDGE)
        assert (int(s.held) == -1) == released
        s, st, c = act(held, "GRASP", APPLE, p, noise)         # other primitives keep their zero probability
        assert (st, c) == (S.SUCCESS, F.NONE)


@pytest.mark.parametrize("profile", PROFILES)
def test_placing_on_top_makes_the_contact_relations_bddl_goals_ask_for(profile):
    """OmniGibson reports Touching for an object resting on another, Overlaid / Draped for cloth put over it,
    AttachedTo for two attachables put together; grasping it again ends them all."""
    s = run(world(), [("GRASP", TOWEL), ("NAVIGATE_TO", TABLE), ("PLACE_ON_TOP", TABLE)], profile)
    assert all(rel(s, r, TOWEL, TABLE) for r in ("ontop", "touching", "overlaid", "draped"))
    assert rel(s, "touching", TABLE, TOWEL) and not rel(s, "attached", TOWEL, TABLE)
    s = run(s, [("GRASP", TOWEL)], profile)
    assert not any(rel(s, r, TOWEL, TABLE) or rel(s, r, TABLE, TOWEL) for r in ("ontop", "touching", "overlaid", "draped"))
    s = run(s, [("RELEASE", -1)], profile)
    assert rel(s, "ontop", TOWEL, FLOOR) and rel(s, "touching", TOWEL, FLOOR) and rel(s, "touching", FLOOR, TOWEL)
    s = run(world(), [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE), ("GRASP", CUP), ("NAVIGATE_TO", TRAY),
                      ("PLACE_ON_TOP", TRAY)], profile)
    assert rel(s, "attached", CUP, TRAY) and not rel(s, "overlaid", CUP, TRAY)
    s = run(s, [("GRASP", KNIFE), ("NAVIGATE_TO", TRAY), ("PLACE_NEXT_TO", TRAY)], profile)
    # next to the tray: on the floor (omnigibson, the bridge's reading), on the table the tray is on (strict)
    stands_on = FLOOR if profile == "omnigibson" else TABLE
    assert rel(s, "ontop", KNIFE, stands_on) and rel(s, "touching", KNIFE, stands_on)
    assert rel(s, "touching", stands_on, KNIFE) and not rel(s, "touching", KNIFE, TRAY)
    assert not rel(s, "ontop", KNIFE, FLOOR if profile == "strict" else TABLE)


# ------------------------------------------------------------------------------------------- OPEN / CLOSE / TOGGLE
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name,target,slot", [("OPEN", FRIDGE, "open"), ("TOGGLE_ON", RADIO, "toggled_on")])
def test_open_and_toggle(profile, name, target, slot):
    held = run(world(), [("NAVIGATE_TO", target), ("GRASP", APPLE)], profile)
    s, st, c = act(held, name, target, profile)
    assert (st, F.name(c)) == (S.FAILURE, "holding_blocks_action") and same(s, held)
    w = world()
    s, st, c = act(w, name, APPLE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "not_openable" if name == "OPEN" else "not_toggleable")
    s, st, c = act(w, name, target, profile)                    # from 5 m away, never navigated
    if profile == "omnigibson":
        assert st == S.SUCCESS and bool(s.unary[UNARY_SLOT[slot], target]), "OG: no distance check"
    else:
        assert (st, F.name(c)) == (S.FAILURE, "not_reachable") and same(s, w)
    s = run(w, [("NAVIGATE_TO", target), (name, target), (name, target)], profile)   # already so: no-op success
    assert bool(s.unary[UNARY_SLOT[slot], target])
    if name == "OPEN":
        assert not bool(s.unary[UNARY_SLOT["closed"], target])
        s = run(s, [("CLOSE", FRIDGE)], profile)
        assert not bool(s.unary[UNARY_SLOT["open"], FRIDGE]) and bool(s.unary[UNARY_SLOT["closed"], FRIDGE])
    else:
        s = run(s, [("TOGGLE_OFF", RADIO)], profile)
        assert not bool(s.unary[UNARY_SLOT["toggled_on"], RADIO])


# ------------------------------------------------------------------------------------------- tools
@pytest.mark.parametrize("profile", PROFILES)
def test_cut_needs_a_slicer_and_a_sliceable_target(profile):
    s, st, c = act(run(world(), [("GRASP", CUP)], profile) if profile == "omnigibson" else
                   run(world(), [("GRASP", TRAY)], profile), "CUT", APPLE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_required")
    held = run(world(), [("GRASP", KNIFE), ("NAVIGATE_TO", APPLE)], profile)
    s, st, c = act(held, "CUT", TABLE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "target_lacks_ability")
    s = run(held, [("CUT", APPLE)], profile)
    assert bool(s.unary[UNARY_SLOT["sliced"], APPLE])


def test_particle_tables_come_from_bddl():
    pt = STATICS.particles
    assert pt.support[SPONGE, DUST] and pt.support[SPONGE, STAIN] and pt.support[SPONGE, WATER]
    assert not pt.needs_sat[SPONGE, DUST] and pt.needs_sat[SPONGE, STAIN] and pt.sat_with[STAIN, DETERGENT]
    assert not pt.sat_with[STAIN, WATER]                      # water alone does not lift a stain
    assert pt.support[VACUUM, DUST] and pt.needs_toggle[VACUUM, DUST] and not pt.support[VACUUM, WATER]
    assert pt.makes[SINK, WATER] and pt.makes_needs_toggle[SINK, WATER] and not pt.makes[SINK, DUST]
    assert pt.coverable[TABLE] and not pt.coverable[DUST] and not pt.support[APPLE].any()


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name,target,wrong", [("WIPE", TABLE, DUST), ("SOAK_UNDER", SINK, BUCKET),
                                               ("SOAK_INSIDE", BUCKET, TABLE)])
def test_wipe_and_soak_need_a_particle_remover(profile, name, target, wrong):
    """OmniGibson's order: a held object, the target's ability, particles there, a remover, one it supports."""
    s, st, c = act(world(), name, target, profile)
    assert (st, F.name(c)) == (S.FAILURE, "hand_empty")
    prep = [("NAVIGATE_TO", SINK), ("TOGGLE_ON", SINK)] if name == "SOAK_UNDER" else []   # water only when on
    s, st, c = act(run(world(), prep + [("GRASP", APPLE)], profile), name, target, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_required")
    held = run(world(), [("NAVIGATE_TO", SINK), ("TOGGLE_ON", SINK), ("GRASP", SPONGE)], profile)
    s, st, c = act(run(held, [("NAVIGATE_TO", wrong)], profile), name, wrong, profile)
    assert (st, F.name(c)) == (S.FAILURE, "target_lacks_ability")
    s, st, c = act(held, name, target, profile)                 # never navigated to the target
    if profile == "strict":
        assert (st, F.name(c)) == (S.FAILURE, "not_reachable")
        held = run(held, [("NAVIGATE_TO", target)], profile)
    s = run(held, [(name, target)], profile)
    if name == "WIPE":
        assert not rel(s, "covered", TABLE, DUST) and rel(world(), "covered", TABLE, DUST)
        assert not rel(s, "saturated", SPONGE, DUST)             # OG's _wipe does not soak the tool
    elif name == "SOAK_UNDER":
        assert rel(s, "saturated", SPONGE, WATER) and not rel(s, "saturated", SPONGE, SINK)
    else:
        assert rel(s, "saturated", SPONGE, DETERGENT) and rel(s, "contains", BUCKET, DETERGENT)


def test_a_tool_cannot_work_on_itself_in_strict():
    """OmniGibson's _wipe has no such check (a dusty sponge in hand wipes itself); strict fails with
    target_in_hand, and so for SOAK_* and CUT."""
    for p in PROFILES:
        held = run(world(), [("GRASP", SPONGE)], p)
        dusty = held.replace(binary=held.binary.at[BINARY_SLOT["covered"], SPONGE, DUST].set(True))
        s, st, c = act(dusty, "WIPE", SPONGE, p)
        if p == "omnigibson":
            assert st == S.SUCCESS and not rel(s, "covered", SPONGE, DUST)
        else:
            assert (st, F.name(c)) == (S.FAILURE, "target_in_hand") and same(s, dusty)
            for name in ("SOAK_UNDER", "SOAK_INSIDE", "CUT"):
                assert F.name(act(dusty, name, SPONGE, p)[2]) == "target_in_hand", name


@pytest.mark.parametrize("profile", PROFILES)
def test_soak_under_a_running_sprayer_only_in_strict(profile):
    """OmniGibson's _soak_under takes particle sources (a sink) only; ``strict`` also soaks a tool held in front
    of a sprayer (bddl particleApplier), which sprays what it holds when toggled on."""
    assert STATICS.particles.applier[ATOMIZER] and STATICS.particles.applier_needs_toggle[ATOMIZER]
    held = run(world(), [("GRASP", SPONGE), ("NAVIGATE_TO", ATOMIZER)], profile)
    s, st, c = act(held, "SOAK_UNDER", ATOMIZER, profile)
    if profile == "omnigibson":
        assert (st, F.name(c)) == (S.FAILURE, "target_lacks_ability") and same(s, held)
        return
    assert (st, F.name(c)) == (S.FAILURE, "no_particles") and same(s, held)       # it is off
    s = run(world(), [("NAVIGATE_TO", ATOMIZER), ("TOGGLE_ON", ATOMIZER), ("GRASP", SPONGE),
                      ("NAVIGATE_TO", ATOMIZER), ("SOAK_UNDER", ATOMIZER)], profile)
    assert rel(s, "saturated", SPONGE, DETERGENT) and not rel(s, "saturated", SPONGE, WATER)
    s = run(s, [("NAVIGATE_TO", TRAY), ("WIPE", TRAY)], profile)                  # detergent lifts the stain
    assert not rel(s, "covered", TRAY, STAIN)


@pytest.mark.parametrize("profile", PROFILES)
def test_particles_need_to_be_there(profile):
    held = run(world(), [("GRASP", SPONGE), ("NAVIGATE_TO", SINK)], profile)
    for name, target in (("WIPE", APPLE), ("SOAK_UNDER", SINK)):      # apple is clean; the sink is off
        s = run(held, [("NAVIGATE_TO", target)], profile)
        s, st, c = act(s, name, target, profile)
        assert (st, F.name(c)) == (S.FAILURE, "no_particles"), name
    empty = run(world(), [("GRASP", BUCKET)], profile)                   # pour nothing: a bucket holding nothing
    s, st, c = act(empty.replace(binary=empty.binary.at[BINARY_SLOT["contains"], BUCKET, DETERGENT].set(False)),
                   "RELEASE", -1, profile)
    s = run(s, [("GRASP", SPONGE), ("NAVIGATE_TO", BUCKET)], profile)
    s, st, c = act(s, "SOAK_INSIDE", BUCKET, profile)
    assert (st, F.name(c)) == (S.FAILURE, "no_particles")


@pytest.mark.parametrize("profile", PROFILES)
def test_stain_needs_a_cleaner_and_vacuum_needs_power(profile):
    """bddl: a sponge lifts a stain only saturated with a cleaner (detergent, ...), never with water alone; a
    vacuum removes dust only when toggled on, and never water."""
    sponge = run(world(), [("NAVIGATE_TO", TRAY), ("GRASP", SPONGE), ("NAVIGATE_TO", TRAY)], profile)
    s, st, c = act(sponge, "WIPE", TRAY, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_not_ready")
    wet = run(sponge, [("NAVIGATE_TO", SINK), ("RELEASE", -1), ("TOGGLE_ON", SINK), ("GRASP", SPONGE),
                       ("NAVIGATE_TO", SINK), ("SOAK_UNDER", SINK), ("NAVIGATE_TO", TRAY)], profile)
    s, st, c = act(wet, "WIPE", TRAY, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_not_ready") and rel(wet, "saturated", SPONGE, WATER)
    soapy = run(sponge, [("NAVIGATE_TO", BUCKET), ("SOAK_INSIDE", BUCKET), ("NAVIGATE_TO", TRAY), ("WIPE", TRAY)],
                profile)
    assert not rel(soapy, "covered", TRAY, STAIN) and rel(soapy, "saturated", SPONGE, DETERGENT)
    s, st, c = act(run(soapy, [("NAVIGATE_TO", BUCKET)], profile), "SOAK_INSIDE", BUCKET, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_not_ready")          # already saturated with detergent
    vac = run(world(), [("NAVIGATE_TO", VACUUM), ("GRASP", VACUUM), ("NAVIGATE_TO", TABLE)], profile)
    s, st, c = act(vac, "WIPE", TABLE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_not_ready")          # off
    s, st, c = act(run(world(), [("GRASP", VACUUM), ("NAVIGATE_TO", TRAY)], profile), "WIPE", TRAY, profile)
    assert (st, F.name(c)) == (S.FAILURE, "tool_cannot_remove")      # a vacuum never lifts a stain
    on = vac.replace(unary=vac.unary.at[UNARY_SLOT["toggled_on"], VACUUM].set(True))
    s = run(on, [("WIPE", TABLE)], profile)
    assert not rel(s, "covered", TABLE, DUST)


@pytest.mark.parametrize("profile", PROFILES)
def test_place_near_heating_element(profile):
    held = run(world(), [("GRASP", APPLE), ("NAVIGATE_TO", STOVE)], profile)
    s, st, c = act(held, "PLACE_NEAR_HEATING_ELEMENT", FRIDGE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "target_lacks_ability")
    s = run(held, [("PLACE_NEAR_HEATING_ELEMENT", STOVE)], profile)
    assert rel(s, "ontop", APPLE, STOVE) and int(s.held) == -1       # OG: OnTop, at the heating element
    assert not un(s, "hot", APPLE) and not un(s, "cooked", APPLE)     # the stove is off
    on = run(s, [("NAVIGATE_TO", STOVE), ("TOGGLE_ON", STOVE)], profile)
    assert un(on, "hot", APPLE) and un(on, "cooked", APPLE) and not un(on, "frozen", APPLE)
    away = run(on, [("GRASP", APPLE), ("NAVIGATE_TO", TABLE), ("PLACE_ON_TOP", TABLE)], profile)
    assert un(away, "cooked", APPLE) and un(away, "hot", APPLE)       # cooked stays; no ambient cooling


def un(state, pred, a) -> bool:
    return bool(state.unary[UNARY_SLOT[pred], a])


def test_thermal_tables_come_from_bddl():
    th = STATICS.thermal
    assert th.source[STOVE] and th.needs_toggle[STOVE] and not th.needs_inside[STOVE] and th.source_c[STOVE] > 1000
    assert th.source[FRIDGE] and th.needs_inside[FRIDGE] and th.needs_closed[FRIDGE] and th.source_c[FRIDGE] < 0
    assert th.cookable[APPLE] and th.cook_c[APPLE] == 58.0 and th.freezable[APPLE] and th.heatable[APPLE]
    assert not th.source[TABLE] and not th.cookable[DUST]


def test_a_source_bddl_gives_no_parameters_takes_its_categorys():
    """bddl gives heater, blower, autoclave, refrigerator and cooling_system the heatSource / coldSource
    ability without parameters (no OmniGibson category is theirs): an object of one is built from a category,
    whose synset's parameters apply (a fridge is an electric_refrigerator.n.01: -18 °C, closed, inside; a
    radiator 91 °C, toggled on). Without a category it is no source (OmniGibson has no such object)."""
    from mjx_world import knowledge
    tax = knowledge.taxonomy()
    syns = ("refrigerator.n.01", "heater.n.01", "autoclave.n.01", "cooling_system.n.02", "blower.n.01",
            "refrigerator.n.01")
    cats = ("fridge", "radiator", "pressure_cooker", "air_conditioner", "hair_dryer", "")
    for s in syns[:5]:
        ab = tax.get_abilities(s)
        assert ab.get("heatSource", ab.get("coldSource")) == {}, s
    th = thermal_tables(syns[:3] + syns[5:], np.zeros(4, bool), 8, cats[:3] + cats[5:])   # at most 4 sources
    th2 = thermal_tables(syns[3:5], np.zeros(2, bool), 8, cats[3:5])
    assert th.source[:3].all() and not th.source[3] and th2.source[:2].all()
    assert list(th.source_c[:3]) == [-18.0, 91.0, 121.0] and list(th2.source_c[:2]) == [16.0, 45.0]
    assert th.needs_closed[0] and th.needs_inside[0] and not th.needs_toggle[0]
    assert th.needs_toggle[1] and not th.needs_inside[1] and th.needs_inside[2] and th2.needs_toggle[:2].all()
    assert not thermal_tables(syns[:4], np.zeros(4, bool), 8).source.any()


@pytest.mark.parametrize("profile", PROFILES)
def test_a_closed_fridge_freezes_and_a_pan_on_a_burner_heats_its_contents(profile):
    """Sources act after every primitive: a fridge (requires_inside, requires_closed) freezes what is inside
    it while closed; a burner heats what is on it and what is on or in that (a pan); nothing else changes."""
    s = world()
    b, u = np.array(s.binary), np.array(s.unary)
    b[BINARY_SLOT["inside"], APPLE, FRIDGE], b[BINARY_SLOT["ontop"], APPLE, TABLE] = True, False
    b[BINARY_SLOT["ontop"], TRAY, STOVE], b[BINARY_SLOT["ontop"], TRAY, TABLE] = True, False
    b[BINARY_SLOT["ontop"], RADIO, TRAY], b[BINARY_SLOT["ontop"], RADIO, TABLE] = True, False
    u[UNARY_SLOT["toggled_on"], STOVE] = True
    s = run(s.replace(binary=jnp.asarray(b), unary=jnp.asarray(u)), [("NAVIGATE_TO", TABLE)], profile)
    assert un(s, "frozen", APPLE) and not un(s, "hot", APPLE)         # the fridge is closed in world()
    assert un(s, "frozen", CUP) and not un(s, "frozen", KNIFE)        # the cup is in the fridge too
    assert un(s, "hot", TRAY) and not un(s, "hot", RADIO)             # on the burner; on the tray, not heatable
    opened = run(s, [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE)], profile)
    assert un(opened, "frozen", APPLE)                                # an open fridge stops acting; no thawing
    warm = run(opened, [("GRASP", APPLE), ("NAVIGATE_TO", STOVE), ("PLACE_NEAR_HEATING_ELEMENT", STOVE)], profile)
    assert not un(warm, "frozen", APPLE) and un(warm, "cooked", APPLE)
    s, st, c = act(world(), "PLACE_NEAR_HEATING_ELEMENT", STOVE, profile)
    assert (st, F.name(c)) == (S.FAILURE, "hand_empty")


# ------------------------------------------------------------------------------------------- POUR / FOLD / sources
def test_pour_fold_and_unfold_are_ghosts_in_omnigibson_and_implemented_in_strict():
    assert {"POUR", "FOLD", "UNFOLD"} <= profiles.IMPLEMENTED["strict"]
    assert not {"POUR", "FOLD", "UNFOLD"} & profiles.IMPLEMENTED["omnigibson"]
    held = run(world(), [("GRASP", BUCKET), ("NAVIGATE_TO", CUP)], "omnigibson")
    for name in ("POUR", "FOLD", "UNFOLD"):
        s, st, c = act(held, name, CUP if name == "POUR" else TOWEL, "omnigibson")
        assert (st, F.name(c)) == (S.FAILURE, "not_implemented") and same(s, held), name


def test_pour_checks_in_order():
    """strict POUR: a held object, not the target itself, something to pour, a target that takes it, an open
    container, and the agent at the target."""
    p = "strict"
    assert F.name(act(world(), "POUR", CUP, p)[2]) == "hand_empty"
    apple = run(world(), [("GRASP", APPLE), ("NAVIGATE_TO", TABLE)], p)
    assert F.name(act(apple, "POUR", TABLE, p)[2]) == "no_particles"          # an apple holds no system
    bucket = run(world(), [("GRASP", BUCKET)], p)
    assert F.name(act(bucket, "POUR", BUCKET, p)[2]) == "placement_failed"    # onto itself
    assert F.name(act(run(bucket, [("NAVIGATE_TO", DETERGENT)], p), "POUR", DETERGENT, p)[2]) == "target_lacks_ability"
    assert F.name(act(run(bucket, [("NAVIGATE_TO", FRIDGE)], p), "POUR", FRIDGE, p)[2]) == "container_closed"
    s, st, c = act(bucket, "POUR", TABLE, p)                                   # never went to the table
    assert (st, F.name(c)) == (S.FAILURE, "not_reachable") and same(s, bucket)


def test_pour_fills_containers_and_covers_everything_else():
    p = "strict"
    # the bucket merely *contains* detergent: the cup it is poured into contains it too, but is not filled
    s = run(world(), [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE), ("GRASP", BUCKET), ("NAVIGATE_TO", CUP), ("POUR", CUP)], p)
    assert rel(s, "contains", CUP, DETERGENT) and not rel(s, "filled", CUP, DETERGENT)
    assert rel(s, "covered", CUP, DETERGENT), "liquid in a cup touches it: OmniGibson's Covered holds too"
    # it held under 20 % of its volume: all of it is poured out (mjx_world.quantity)
    assert not rel(s, "contains", BUCKET, DETERGENT) and not rel(s, "filled", BUCKET, DETERGENT)
    assert F.name(act(run(s, [("NAVIGATE_TO", TABLE)], p), "POUR", TABLE, p)[2]) == "no_particles"   # empty now
    s = run(world(), [("GRASP", BUCKET), ("NAVIGATE_TO", TABLE), ("POUR", TABLE)], p)   # a table is not fillable
    assert rel(s, "covered", TABLE, DETERGENT) and not rel(s, "contains", TABLE, DETERGENT)
    assert not rel(s, "contains", BUCKET, DETERGENT)                           # spilt onto the table
    # a shaker is an applier (bddl particleApplier of sesame): operating it is part of POUR
    s = run(world(), [("GRASP", SHAKER), ("NAVIGATE_TO", APPLE), ("POUR", APPLE)], p)
    assert rel(s, "covered", APPLE, SESAME) and not rel(world(), "covered", APPLE, SESAME)


# ------------------------------------------------------------------------------------------- ATTACH / HANG / SCREW / PUSH / FLIP
#: the cup is a screw-on part, the radio a hook (taxonomy masks of mjx_world.attach); cup, tray, apple, table
#: and radio are attachable
ATTACH_STATICS = STATICS.replace(attachable=np.isin(np.arange(O), [CUP, TRAY, APPLE, TABLE, RADIO]),
                                 screwable=np.isin(np.arange(O), [CUP]), hook=np.isin(np.arange(O), [RADIO]))


def act_with(state, name, obj, profile, st=ATTACH_STATICS):
    s, status, code = STEP(state, jnp.asarray(PRIMITIVE_ID[name], jnp.int32), jnp.asarray([obj, -1], jnp.int32),
                           KEY, st, TABLES[profile], NO_NOISE_P)
    return s, int(status), int(code)


def run_with(state, plan, profile="strict"):
    for name, obj in plan:
        state, status, code = act_with(state, name, obj, profile)
        assert (status, F.name(code)) == (S.SUCCESS, "none"), (name, obj, F.name(code))
    return state


def test_attach_hang_screw_push_flip_are_ghosts_in_omnigibson_and_implemented_in_strict():
    new = {"ATTACH", "HANG", "SCREW", "PUSH", "FLIP"}
    assert new <= profiles.IMPLEMENTED["strict"] and not new & profiles.IMPLEMENTED["omnigibson"]
    held = run_with(world(), [("GRASP", APPLE)], "omnigibson")
    for name in sorted(new):
        s, st, c = act_with(held, name, TRAY, "omnigibson")
        assert (st, F.name(c)) == (S.FAILURE, "not_implemented") and same(s, held), name


@pytest.mark.parametrize("name", ["ATTACH", "HANG", "SCREW"])
def test_attaching_needs_two_attachables_and_the_kind_of_part(name):
    """ATTACH: both bddl attachable; HANG: onto a fixture or a hook; SCREW: the held object screws on."""
    assert F.name(act_with(world(), name, TRAY, "strict")[2]) == "hand_empty"
    knife = run_with(world(), [("GRASP", KNIFE)])
    assert F.name(act_with(knife, name, TRAY, "strict")[2]) == "target_lacks_ability"       # a knife is not attachable
    apple = run_with(world(), [("GRASP", APPLE)])
    assert F.name(act_with(apple, name, APPLE, "strict")[2]) == "placement_failed"
    assert F.name(act_with(apple, name, KNIFE, "strict")[2]) == "target_lacks_ability"
    code = F.name(act_with(apple, name, TRAY, "strict")[2])          # apple onto the tray (both attachable)
    assert code == {"ATTACH": "none", "HANG": "target_lacks_ability", "SCREW": "tool_required"}[name]
    cup_in_fridge = run_with(world(), [("GRASP", APPLE), ("NAVIGATE_TO", FRIDGE)])
    assert F.name(act_with(cup_in_fridge, name, CUP, "strict")[2]) == {     # the cup is in the closed fridge
        "ATTACH": "container_closed", "HANG": "target_lacks_ability", "SCREW": "tool_required"}[name]


def test_attached_objects_hang_touch_and_come_off_when_grasped():
    for name, held, target in (("ATTACH", APPLE, TRAY), ("HANG", APPLE, TABLE), ("HANG", APPLE, RADIO),
                               ("SCREW", CUP, TRAY)):
        w = run_with(world(), [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE)]) if held == CUP else world()
        s = run_with(w, [("GRASP", held), (name, target)])
        assert int(s.held) == -1 and int(s.agent_near) == target, name    # goes there by itself, lets go
        assert rel(s, "attached", held, target) and rel(s, "touching", held, target) and rel(s, "touching", target, held)
        assert not any(rel(s, p, held, x) for p in ("ontop", "inside", "nextto") for x in range(O)), name
        np.testing.assert_allclose(np.asarray(s.pose[held]), np.asarray(s.pose[target]), atol=1e-6)
        off = run_with(s, [("GRASP", held)])
        assert not rel(off, "attached", held, target) and not rel(off, "touching", target, held)
    # a hung tray takes what lies on it along
    tray = run_with(world(), [("GRASP", APPLE), ("PLACE_ON_TOP", TRAY), ("GRASP", TRAY), ("HANG", RADIO)])
    assert rel(tray, "attached", TRAY, RADIO) and rel(tray, "ontop", APPLE, TRAY)


def test_push_shuts_an_open_door_and_needs_the_agent_there():
    p = "strict"
    assert F.name(act_with(world(), "PUSH", FRIDGE, p)[2]) == "not_reachable"
    opened = run_with(world(), [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE)])
    assert F.name(act_with(run_with(opened, [("GRASP", APPLE), ("NAVIGATE_TO", FRIDGE)]), "PUSH", FRIDGE, p)[2]) \
        == "holding_blocks_action"
    assert F.name(act_with(run_with(world(), [("NAVIGATE_TO", TABLE)]), "PUSH", TABLE, p)[2]) == "not_openable"
    shut = run_with(opened, [("PUSH", FRIDGE)])
    assert not bool(shut.unary[UNARY_SLOT["open"], FRIDGE]) and bool(shut.unary[UNARY_SLOT["closed"], FRIDGE])


def test_flip_empties_a_container_and_drops_what_lies_on_it():
    p = "strict"
    assert F.name(act_with(world(), "FLIP", BUCKET, p)[2]) == "not_reachable"
    assert F.name(act_with(run_with(world(), [("NAVIGATE_TO", TABLE)]), "FLIP", TABLE, p)[2]) == "not_graspable"
    assert F.name(act_with(run_with(world(), [("NAVIGATE_TO", CUP)]), "FLIP", CUP, p)[2]) == "container_closed"
    s = run_with(world(), [("NAVIGATE_TO", BUCKET), ("FLIP", BUCKET)])
    assert not rel(s, "contains", BUCKET, DETERGENT)
    s = run_with(world(), [("GRASP", APPLE), ("PLACE_ON_TOP", TRAY), ("NAVIGATE_TO", TRAY), ("FLIP", TRAY)])
    assert rel(s, "ontop", APPLE, TABLE) and not rel(s, "ontop", APPLE, TRAY) and rel(s, "ontop", TRAY, TABLE)


@pytest.mark.parametrize("profile", PROFILES)
def test_a_running_sink_fills_what_is_inside_it(profile):
    """OmniGibson's ParticleSource: a toggled-on sink fills the fillable objects in it (not itself)."""
    off = run(world(), [("GRASP", BUCKET), ("NAVIGATE_TO", SINK), ("PLACE_INSIDE", SINK)], profile)
    assert not rel(off, "filled", BUCKET, WATER) and not rel(off, "filled", SINK, WATER)
    on = run(off, [("TOGGLE_ON", SINK)], profile)
    assert rel(on, "filled", BUCKET, WATER) and rel(on, "contains", BUCKET, WATER)
    assert not rel(on, "filled", SINK, WATER) and not rel(on, "filled", APPLE, WATER)
    if profile == "strict":       # a filled bucket fills the cup it is poured into
        s = run(on, [("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE), ("GRASP", BUCKET), ("NAVIGATE_TO", CUP),
                     ("POUR", CUP)], profile)
        assert rel(s, "filled", CUP, WATER) and rel(s, "contains", CUP, DETERGENT)


def test_fold_and_unfold_cloth():
    p = "strict"
    s, st, c = act(run(world(), [("GRASP", TOWEL)], p), "FOLD", TOWEL, p)
    assert F.name(c) == "holding_blocks_action"
    assert F.name(act(run(world(), [("NAVIGATE_TO", APPLE)], p), "FOLD", APPLE, p)[2]) == "target_lacks_ability"
    assert F.name(act(world(), "FOLD", TOWEL, p)[2]) == "not_reachable"
    folded = run(world(), [("NAVIGATE_TO", TOWEL), ("FOLD", TOWEL)], p)
    u = lambda s, k: bool(s.unary[UNARY_SLOT[k], TOWEL])
    assert u(folded, "folded") and not u(folded, "unfolded") and rel(folded, "ontop", TOWEL, TABLE)
    flat = run(folded, [("UNFOLD", TOWEL)], p)
    assert u(flat, "unfolded") and not u(flat, "folded")


# ------------------------------------------------------------------------------------------- the table
def test_compiled_tables_follow_the_profile_table():
    for profile in PROFILES:
        tb = compile_tables(profile)
        for i, name in enumerate(PRIMITIVES):
            row = profiles.semantics(profile, name)
            got = [int(c) for c in tb.codes[i][: len(row.checks)]]
            assert got == [profiles.CHECKS[c][0] for c, _ in row.checks], (profile, name)
            assert bool(tb.retarget[i]) == row.retarget_held


def test_profile_table_markdown_is_printed_by_the_module():
    md = profiles.profile_table_markdown()
    out = subprocess.run([sys.executable, "-m", "mjx_world.profiles"], capture_output=True, text=True, check=True).stdout
    assert out == md
    rows = [l for l in md.splitlines() if l.startswith("| ") and not l.startswith("| primitive")]
    for name in PRIMITIVES:
        assert any(l.startswith(f"| {name} |") for l in rows), name
    assert "| PLACE_UNDER |" in md and "unknown_primitive" in md and "not_reachable" in md
