"""The paper's genetic algorithm (section 2.4): operators, crossover, repair, the planner."""

from __future__ import annotations

import itertools
import time
from collections import Counter

import numpy as np
import pytest

from conftest import rect, scene_of
from rearrange import Scene, validate
from rearrange.api import example_scene
from rearrange.generate import generate
from rearrange.metrics import plan_metrics
from rearrange.planners import constructive, ga
from rearrange.planners.common import Move, build_plan
from rearrange.planners.ga import (
    Chromosome,
    Evaluator,
    Params,
    crossover,
    crossover_at,
    crossover_lengths,
    m1_reinsert,
    m2_swap,
    m3_invert,
    m4_for,
)
from rearrange.raster import Raster
from rearrange.result import Result, Status
from rearrange.simulate import simulate
from rearrange.stop import make_stop


def chrom(objects: tuple[int, ...]) -> Chromosome:
    """A chromosome whose step ``t`` carries the pose ``(t, t, 0)``, to see poses travel."""
    return Chromosome(objects, tuple((float(t), float(t), 0.0) for t in range(len(objects))))


def per_object_poses(ch: Chromosome) -> dict[int, list[tuple[float, float, float]]]:
    out: dict[int, list[tuple[float, float, float]]] = {}
    for k, p in zip(ch.objects, ch.places, strict=True):
        out.setdefault(k, []).append(p)
    return out


def outcomes(op: ga.Operator, ch: Chromosome, runs: int = 400) -> set[tuple[int, ...]]:
    rng = np.random.default_rng(0)
    return {op(ch, rng).objects for _ in range(runs)}


@pytest.fixture(scope="module")
def example() -> Scene:
    return example_scene()


@pytest.fixture(scope="module")
def start_moves(example: Scene) -> list[list[Move]]:
    run = constructive.construct(example, np.random.default_rng(0), constructive.Params(),
                                 lambda best: False)
    return run.moves


@pytest.fixture(scope="module")
def example_run(example: Scene) -> Result:
    return ga.plan(example, make_stop(), np.random.default_rng(0), Params())


# ---- operators (section 2.4.1) -------------------------------------------------------------
def test_paper_examples_without_repeats_are_reachable() -> None:
    p = chrom((1, 2, 3, 4, 5, 6, 7))
    # Positions 2 and 5 of the paper's text (1-based).
    assert (1, 3, 4, 5, 2, 6, 7) in outcomes(m1_reinsert, p)
    assert (1, 5, 3, 4, 2, 6, 7) in outcomes(m2_swap, p)
    assert (1, 5, 4, 3, 2, 6, 7) in outcomes(m3_invert, p)


@pytest.mark.parametrize("op", [m1_reinsert, m2_swap, m3_invert])
def test_sequence_operators_keep_steps_and_each_objects_order(op: ga.Operator) -> None:
    rng = np.random.default_rng(1)
    changed = 0
    for _ in range(300):
        objects = tuple(int(v) for v in rng.integers(0, 4, size=int(rng.integers(2, 10))))
        ch = chrom(objects)
        out = op(ch, rng)
        # Same steps (object with its pose), and every object's moves in their original order.
        assert Counter(zip(out.objects, out.places, strict=True)) == Counter(
            zip(ch.objects, ch.places, strict=True))
        assert per_object_poses(out) == per_object_poses(ch)
        changed += out != ch
    assert changed > 150


def test_restrictions_with_repeated_elements() -> None:
    p = chrom((1, 2, 3, 4, 5, 6, 7, 2))
    for out in outcomes(m2_swap, p) | outcomes(m3_invert, p) | outcomes(m1_reinsert, p):
        twos = [i for i, v in enumerate(out) if v == 2]
        assert len(twos) == 2
    # Nothing can be done with a single object moved twice.
    same = chrom((4, 4))
    rng = np.random.default_rng(0)
    for op in (m1_reinsert, m2_swap, m3_invert):
        assert op(same, rng) == same


def test_invert_never_reverses_a_repeated_object_inside_the_segment() -> None:
    p = chrom((1, 2, 5, 2, 3))
    for out in outcomes(m3_invert, p):
        assert out.count(2) == 2
        first, second = [i for i, v in enumerate(out) if v == 2]
        assert first < second
    # Reversing positions 0..4 is forbidden, so 3 never comes first.
    assert all(out[0] != 3 for out in outcomes(m3_invert, p))


def test_m4_moves_one_buffer_step_near_the_goal(example: Scene, start_moves) -> None:
    ch = Chromosome.from_moves(start_moves[0])
    goals = [tuple(g) for g in example.goals.tolist()]
    buffers = [t for t, (k, p) in enumerate(zip(ch.objects, ch.places, strict=True))
               if p != goals[k]]
    assert buffers
    m4 = m4_for(example)
    rng = np.random.default_rng(2)
    moved_to_goal = 0
    for _ in range(200):
        out = m4(ch, rng)
        assert out.objects == ch.objects
        diff = [t for t in range(len(ch)) if out.places[t] != ch.places[t]]
        assert len(diff) == 1 and diff[0] in buffers
        t = diff[0]
        k = ch.objects[t]
        assert out.places[t][2] == goals[k][2]
        moved_to_goal += out.places[t] == goals[k]
    assert 40 < moved_to_goal < 120  # the snap probability, 39 %
    only_goals = Chromosome((0, 1), (goals[0], goals[1]))
    assert m4(only_goals, rng) == only_goals


# ---- crossover (section 2.4.2) -------------------------------------------------------------
def test_crossover_examples_from_the_paper() -> None:
    p1 = chrom((1, 2, 3, 6, 5, 4, 2, 8))
    p2 = chrom((3, 4, 2, 5, 6, 2, 8, 4))
    assert crossover_lengths(p1, p2) == [3, 5]
    c1, c2 = crossover_at(p1, p2, 5)  # the paper's k = 4
    assert c1.objects == (1, 2, 3, 5, 6, 2, 8, 4)
    assert c2.objects == (3, 4, 2, 6, 5, 4, 2, 8)
    # Poses travel with their parent's steps.
    assert c1.places == p1.places[:3] + p2.places[3:]
    p3 = chrom((1, 2, 1, 5, 4, 3, 6, 5, 4, 8, 2))
    assert 5 in crossover_lengths(p1, p3)
    c13, c31 = crossover_at(p1, p3, 5)
    assert c13.objects == (1, 2, 3, 6, 5, 4, 8, 2)
    # The paper prints (1 2 1 5 4 3 5 6 2 8 4), which ends in p2's suffix: a misprint.
    assert c31.objects == (1, 2, 1, 5, 4, 3, 6, 5, 4, 2, 8)


def test_crossover_needs_the_same_multiset_in_another_order() -> None:
    a = chrom((1, 2, 3))
    assert crossover_lengths(a, a) == []
    assert crossover_lengths(a, chrom((1, 3, 2))) == [2]
    assert crossover_lengths(a, chrom((3, 2, 1))) == []  # 3 would only swap the parents
    rng = np.random.default_rng(0)
    b = chrom((4, 5))
    assert crossover(a, b, rng) == (a, b)


def test_crossover_keeps_plans_complete(example: Scene, start_moves) -> None:
    pop = [Chromosome.from_moves(m) for m in start_moves]
    crossed = 0
    for i, a in enumerate(pop):
        for b in pop[i + 1:]:
            for length in crossover_lengths(a, b):
                for child in crossover_at(a, b, length):
                    # Every object's last move is a goal move of one parent or the other.
                    last = {k: p for k, p in zip(child.objects, child.places, strict=True)}
                    assert set(last) == set(range(example.n))
                    assert all(last[k] == tuple(example.goals[k]) for k in last)
                    crossed += 1
    assert crossed > 20


# ---- evaluation and repair -----------------------------------------------------------------
def fenced() -> Scene:
    """Clearance and an obstacle: four squares rotating around a post."""
    objects = [rect(1, 14, 14, (25, 25), (25, 75)), rect(2, 14, 14, (25, 75), (75, 75)),
               rect(3, 14, 14, (75, 75), (75, 25)), rect(4, 14, 14, (75, 25), (25, 25))]
    post = {"shape": {"type": "circle", "radius": 12}, "pose": {"x": 50, "y": 50}}
    return scene_of(objects, clearance=3.0, obstacles=[post])


@pytest.mark.parametrize("which", ["example", "fenced"])
def test_evaluator_agrees_with_the_simulator(which: str, example: Scene, start_moves) -> None:
    scene = example if which == "example" else fenced()
    if which != "example":
        start_moves = constructive.construct(scene, np.random.default_rng(0),
                                             constructive.Params(), lambda best: False).moves
    check_against_simulator(scene, start_moves)


def check_against_simulator(example: Scene, start_moves: list[list[Move]]) -> None:
    ev = Evaluator(example)
    rng = np.random.default_rng(4)
    ops = [m1_reinsert, m2_swap, m3_invert, m4_for(example)]
    pop = [Chromosome.from_moves(m) for m in start_moves]
    assert pop
    seen = {True: 0, False: 0}
    for _ in range(300):
        ch = pop[int(rng.integers(len(pop)))]
        for _ in range(int(rng.integers(1, 6))):
            ch = ops[int(rng.integers(len(ops)))](ch, rng)
        e = ev(ch)
        plan = build_plan(example, e.chromosome.moves(), "ga")
        sim = simulate(example, plan.actions, check_goal=False)
        assert sim.failure is None
        assert e.path == pytest.approx(plan_metrics(plan).path_length)
        assert e.complete == validate(plan).valid
        if e.complete:
            assert e.fitness == e.path
        else:
            phi = Raster(example, sim.layout.poses).phi12
            assert e.fitness == pytest.approx(e.path + phi)
        seen[e.complete] += 1
    assert seen[True] > 50


def test_repair_drops_blocked_and_idle_steps(swap_pair: Scene) -> None:
    ev = Evaluator(swap_pair)
    g = [tuple(p) for p in swap_pair.goals.tolist()]
    s = [tuple(p) for p in swap_pair.starts.tolist()]
    # a onto b's start (blocked), b back onto its start (idle): both dropped; nothing else can
    # reach its goal, so the result stops short and is penalised.
    e = ev(Chromosome((0, 1), (g[0], s[1])))
    assert e.chromosome == Chromosome((), ())
    assert not e.complete and e.fitness == pytest.approx(Raster(swap_pair).phi12)
    # A buffer move unblocks the rest: completion sends both home greedily.
    e = ev(Chromosome((0,), ((50.0, 85.0, 0.0),)))
    assert e.complete and len(e.chromosome) == 3
    assert validate(build_plan(swap_pair, e.chromosome.moves(), "ga")).valid


# ---- the planner ---------------------------------------------------------------------------
def test_example_plan_is_valid_and_improves_on_the_constructive(example_run: Result) -> None:
    r = example_run
    assert r.status is Status.FEASIBLE and validate(r.plan).valid
    assert r.cost == pytest.approx(plan_metrics(r.plan).path_length)
    assert r.cost <= r.info["constructive_best"] == min(r.info["constructive_costs"])
    assert r.iterations == 300 and len(r.stats) == 301
    best = [s["best"] for s in r.stats]
    assert best[0] == pytest.approx(r.info["constructive_best"])
    assert all(b >= c for b, c in itertools.pairwise(best))
    assert best[-1] == pytest.approx(r.cost)
    assert all(s["mean"] >= s["best"] - 1e-9 for s in r.stats)


def test_same_seed_same_plan(example: Scene, example_run: Result) -> None:
    again = ga.plan(example, make_stop(), np.random.default_rng(0), Params())
    assert again.plan.actions == example_run.plan.actions
    assert again.stats == example_run.stats


@pytest.mark.parametrize("name", ["trivial", "swap_pair", "cycle3"])
def test_fixtures(name: str, request: pytest.FixtureRequest) -> None:
    scene = request.getfixturevalue(name)
    r = ga.plan(scene, make_stop(), np.random.default_rng(1), Params(iterations=40))
    assert r.solved and validate(r.plan).valid
    assert r.cost <= r.info["constructive_best"] + 1e-9


def test_done_scene(done: Scene) -> None:
    r = ga.plan(done, make_stop(), np.random.default_rng(0), Params())
    assert r.status is Status.OPTIMAL and len(r.plan) == 0


@pytest.mark.parametrize("seed", range(3))
def test_random_scenes(seed: int) -> None:
    scene = generate(6, 0.25, shape="mixed", seed=seed)
    r = ga.plan(scene, make_stop(), np.random.default_rng(seed),
                Params(iterations=30, constructive=constructive.Params(population=10)))
    assert r.solved, r.message
    assert validate(r.plan).valid
    assert r.cost <= r.info["constructive_best"] + 1e-9


def test_stop_criterion_bounds_the_iterations(example: Scene) -> None:
    r = ga.plan(example, make_stop(iterations=7), np.random.default_rng(0), Params())
    assert r.iterations == 7 and len(r.stats) == 8 and validate(r.plan).valid


@pytest.mark.parametrize("bad", [{"h": 0.8}, {"crossover": 1.5}, {"mutation": -0.1},
                                 {"elite": 31}, {"tournament": 0}, {"iterations": -1},
                                 {"tournament": 1.5}, {"constructive": {"population": 10}}])
def test_params_check_themselves(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        Params(**bad)  # type: ignore[arg-type]


def test_time_limit_bounds_both_phases(example: Scene) -> None:
    t = time.perf_counter()
    r = ga.plan(example, make_stop(time_limit=0.005), np.random.default_rng(0), Params())
    assert time.perf_counter() - t < 1.0
    # Too short for any constructive solution to reach the goal (that takes >= 8 iterations).
    assert r.status is Status.NO_PLAN and r.plan is None
