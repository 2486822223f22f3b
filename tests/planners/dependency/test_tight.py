"""The tight-scene search and the infeasibility proof in the dependency planner."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from rearrange import Scene, Status, plan, validate
from rearrange.bounds.reach import certificate, check_certificate, prove_infeasible
from rearrange.formats import convert
from rearrange.generate import generate
from rearrange.planners.common import build_plan
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.tight import (
    _connect,
    _connect_rev,
    _Generator,
    _Tree,
    applicable,
    rescue,
    tight_search,
)
from rearrange.simulate import simulate


def _discs(width: float, height: float, starts: list[tuple[float, float]],
           goals: list[tuple[float, float]]) -> Scene:
    objs = [{"id": k + 1, "shape": {"type": "circle", "radius": 1.0},
             "start": {"x": s[0], "y": s[1]}, "goal": {"x": g[0], "y": g[1]}}
            for k, (s, g) in enumerate(zip(starts, goals, strict=True))]
    return Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": width, "ymax": height},
                            "objects": objs})


def test_tight_search_solves_a_box_that_needs_corners() -> None:
    # Three discs in a 4.5 x 4 box (exhaustive search on a grid needs 6 moves): two of them
    # must first be pushed into corners.
    sc = _discs(4.5, 4.0, [(1.5, 3.0), (3.0, 1.5), (1.0, 1.0)],
                [(2.5, 1.0), (1.0, 2.5), (3.0, 3.0)])
    inst = Instance(sc)
    assert applicable(inst)
    res = tight_search(inst, np.random.default_rng(0), time.perf_counter() + 60, max_nodes=400)
    assert res.moves is not None
    v = validate(build_plan(sc, res.moves, "dependency"))
    assert v.valid, v.reason


def test_a_corridor_without_room_is_proven_not_searched() -> None:
    # The third disc would have to pass the others: no placement sequence does it.
    sc = _discs(7.0, 2.0, [(1, 1), (3, 1), (5.5, 1)], [(6, 1), (1, 1), (3.5, 1)])
    assert prove_infeasible(sc) is not None
    res = tight_search(Instance(sc), np.random.default_rng(0), time.perf_counter() + 60,
                       max_nodes=200)
    assert res.moves is None


def test_tight_search_plans_generated_discs() -> None:
    for seed in (0, 3):
        sc = generate(5, 0.4, "circle", seed)
        res = tight_search(Instance(sc), np.random.default_rng(seed), time.perf_counter() + 60,
                           max_nodes=40)
        assert res.moves is not None and res.expanded <= 40
        v = validate(build_plan(sc, res.moves, "dependency"))
        assert v.valid, v.reason


def test_rescue_proves_a_jammed_swap() -> None:
    sc = _discs(4.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    out = rescue(Instance(sc), np.random.default_rng(0), time.perf_counter() + 30)
    assert not isinstance(out, list) and out is not None
    assert out.status is Status.INFEASIBLE and "reachable regions" in out.message
    proof = prove_infeasible(sc)
    assert proof is not None and check_certificate(sc, certificate(sc, proof.reach)).infeasible


def test_dependency_planner_answers_infeasible_with_the_method() -> None:
    sc = _discs(4.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    result = plan(sc, planner="dependency", seed=0, time_limit=5.0)
    assert result.status is Status.INFEASIBLE and result.plan is None
    assert result.message.startswith("proven by reachable regions")


def test_dependency_planner_still_solves_a_corridor() -> None:
    # Room to step aside: the proof must not fire, and a plan comes out.
    sc = _discs(6.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    result = plan(sc, planner="dependency", seed=0, time_limit=5.0)
    assert result.solved and result.plan is not None
    assert validate(result.plan).valid



def _grown_tree(seed: int, rounds: int) -> tuple[Scene, Instance, _Tree]:
    """A search tree on six generated discs (D 0.5), expanded ``rounds`` times."""
    sc = generate(6, 0.5, "circle", seed)
    inst = Instance(sc)
    tree = _Tree(inst, 4, float(inst.radius.min()) / 20, 0.5)
    rng = np.random.default_rng(seed)
    for _ in range(rounds):
        tree.expand(rng)
    return sc, inst, tree


def test_tree_paths_undone_return_to_the_root() -> None:
    # Every arrangement a tree reaches is reached by placements the rule allows, and undoing
    # them (what the backward tree's plans do) is allowed too and ends where the tree began.
    sc, inst, tree = _grown_tree(1, 6)
    keys = list(tree.parent)[1::7]
    assert len(keys) >= 3
    for sk in keys:
        moves = tree.path(sk) + tree.path_back(sk)
        sim = simulate(sc, build_plan(sc, moves, "dependency").actions, check_goal=False)
        assert sim.failure is None, sim.failure
        assert np.allclose(sim.layout.poses, inst.starts)


def test_connect_moves_each_disc_straight_when_the_rule_allows() -> None:
    sc, inst, tree = _grown_tree(2, 4)
    keys = list(tree.parent)
    a = tree.states[keys[3]]
    found = 0
    for kb in keys[4:]:
        b = tree.states[kb]
        link = _connect(tree.gen, a, b)
        if link is None or len(link) < 2:
            continue
        found += 1
        sim = simulate(sc, build_plan(sc, tree.path(keys[3]) + link, "dependency").actions,
                       check_goal=False)
        assert sim.failure is None, sim.failure
        assert np.allclose(sim.layout.poses, b)
        back = _connect_rev(link, a)
        sim = simulate(sc, build_plan(sc, tree.path(keys[3]) + link + back,
                                      "dependency").actions, check_goal=False)
        assert sim.failure is None, sim.failure
        assert np.allclose(sim.layout.poses, a)
        if found == 3:
            break
    assert found == 3
    # Into a disc's own start from far away: blocked discs make the straight order fail.
    jam = a.copy()
    k0, k1 = int(inst.misplaced[0]), int(inst.misplaced[1])
    jam[k0, :2] = a[k1, :2]
    assert _connect(tree.gen, a, jam) is None


#: TRLB's density-0.6 arrangements 16 and 17 of n = 7 (disk_experiments/arrangements/D=0.6):
#: a lifted disc can move at most a fraction of a radius; the best-first search before the
#: bidirectional width-based one expanded 776 arrangements in 4 s without a plan.
_TRLB_R = 165.17779672231737
_TRLB_16 = [[172.78490859121007, 744.6796701240271], [518.3318215003198, 172.78490859121007],
            [829.2150914087899, 319.0443221111255], [513.162277710572, 829.2150914087899],
            [172.78490859121007, 172.78490859121007], [829.2150914087899, 694.4898749335383],
            [414.18704634291964, 500.210348363774]]
_TRLB_17 = [[829.2150914087899, 172.78490859121007], [172.78490859121007, 394.78318877958816],
            [687.0871554517721, 829.2150914087899], [829.2150914087899, 516.4214310716484],
            [476.56065211268645, 557.7028174202414], [264.1745319337305, 829.2150914087899],
            [461.9396838318706, 172.78490859121007]]


def test_tight_search_solves_a_packed_trlb_pair(tmp_path: Path) -> None:
    files = []
    for name, pts in (("16", _TRLB_16), ("17", _TRLB_17)):
        f = tmp_path / f"{name}_7_0.6.json"
        f.write_text(json.dumps({"Object_Radius": _TRLB_R, "Object_Shape": "disc",
                                 "Workspace_Density": 0.6, "Workspace_Height": 1000,
                                 "Workspace_Width": 1000, "number_of_objects": 7,
                                 "point_list": pts}))
        files.append(str(f))
    sc = convert(files)
    res = tight_search(Instance(sc), np.random.default_rng(0), time.perf_counter() + 60,
                       max_nodes=60)
    assert res.moves is not None and res.expanded <= 60
    v = validate(build_plan(sc, res.moves, "dependency"))
    assert v.valid, v.reason
    # Same seed, same plan (the work is bounded by the node count, not the clock).
    again = tight_search(Instance(sc), np.random.default_rng(0), time.perf_counter() + 60,
                         max_nodes=60)
    assert again.moves == res.moves and again.expanded == res.expanded


def test_moves_keep_out_of_keep_out_regions() -> None:
    # A keep-out square in a free corner: buffer moves there are dropped (the rule decides
    # every non-goal move when the scene has regions), and every path of the tree is valid.
    sc = generate(6, 0.5, "circle", 1)
    d = sc.model_dump()
    d["keep_out"] = [{"shape": {"type": "rectangle", "width": 200, "height": 200},
                      "pose": {"x": 50, "y": 950, "theta": 0}}]
    kept = Scene.model_validate(d)
    inst = Instance(kept)
    free = _Tree(Instance(sc), 4, float(inst.radius.min()) / 20, 1.0)
    tree = _Tree(inst, 4, float(inst.radius.min()) / 20, 1.0)
    off = np.ones(len(inst.misplaced), dtype=bool)
    assert (len(tree.gen.children(inst.starts, off, np.random.default_rng(0)))
            < len(free.gen.children(inst.starts, off, np.random.default_rng(0))))
    rng = np.random.default_rng(0)
    for _ in range(5):
        tree.expand(rng)
    for sk in list(tree.parent)[1::5]:
        sim = simulate(kept, build_plan(kept, tree.path(sk), "dependency").actions,
                       check_goal=False)
        assert sim.failure is None, sim.failure
    res = tight_search(inst, np.random.default_rng(0), time.perf_counter() + 60, max_nodes=200)
    assert res.moves is not None
    v = validate(build_plan(kept, res.moves, "dependency"))
    assert v.valid, v.reason


def test_children_of_chosen_movers_only() -> None:
    inst = Instance(generate(8, 0.5, "circle", 1))
    gen = _Generator(inst, 4)
    off = np.ones(len(inst.misplaced), dtype=bool)
    every = gen.children(inst.starts, off, np.random.default_rng(0))
    same = gen.children(inst.starts, off, np.random.default_rng(0),
                        np.ones(len(inst.misplaced), dtype=bool))
    assert [(k, q.tolist()) for k, q in every] == [(k, q.tolist()) for k, q in same]
    movers = np.arange(len(inst.misplaced)) % 2 == 0
    some = gen.children(inst.starts, off, np.random.default_rng(0), movers)
    chosen = set(inst.misplaced[movers].tolist())
    assert some and {k for k, _ in some} <= chosen
    assert {k for k, _ in every if k in chosen} == {k for k, _ in some}
