"""The benchmark suites: registry, determinism, picklable recipes, folder suites."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import pytest

from rearrange import InputError, Scene, example_scene
from rearrange.experiments import suites


def test_suites_are_deterministic_and_picklable() -> None:
    a, b = suites.suite("paper", runs=3, seed=4), suites.suite("paper", runs=3, seed=4)
    assert [i.name for i in a] == [i.name for i in b]
    assert len(a) == 1 + 2 * 3 and len({i.name for i in a}) == len(a)
    restored = pickle.loads(pickle.dumps(a))
    assert [i.scene().to_dict() for i in restored] == [i.scene().to_dict() for i in b]
    assert suites.suite("paper", runs=3, seed=5)[1].scene() != a[1].scene()


def test_paper_suite_keeps_the_example_objects() -> None:
    base = example_scene()
    for inst in suites.suite("paper", runs=2, seed=0):
        sc = inst.scene()
        assert [o.shape for o in sc.objects] == [o.shape for o in base.objects]
        assert sc.workspace == base.workspace
        kind = inst.cell["kind"]
        if kind == "example":
            assert sc == base
        elif kind == "random-start":
            assert (sc.goals == base.goals).all() and not (sc.starts == base.starts).all()
        else:
            assert (sc.goals != base.goals).any() and (sc.starts != base.starts).any()


def test_unknown_suite_and_runs() -> None:
    with pytest.raises(InputError, match="trlb:PATH"):
        suites.suite("trlbx")
    with pytest.raises(InputError) as e:
        suites.suite("trlb", runs=0)
    assert e.value.field == "runs"
    with pytest.raises(InputError, match="not a folder"):
        suites.suite("dir:/no/such/folder")


def test_dir_suite(tmp_path: Path, swap_pair: Scene, cycle3: Scene) -> None:
    swap_pair.save(tmp_path / "b10.json")
    cycle3.save(tmp_path / "b2.json")
    (tmp_path / "notes.txt").write_text("not a scene")
    insts = suites.suite(f"dir:{tmp_path}")
    assert [i.name for i in insts] == ["b2", "b10"]  # digits sort as numbers
    assert insts[0].scene() == cycle3 and insts[1].cell == {"n": 2}


def test_generated_suites_grid() -> None:
    pytest.importorskip("rearrange.generate")
    trlb = suites.suite("trlb", runs=2, seed=3)
    assert len(trlb) == 4 * 5 * 2
    cells = {(i.cell["density"], i.cell["n"]) for i in trlb}
    assert cells == {(d, n) for d in (0.3, 0.4, 0.5, 0.6) for n in (7, 10, 20, 40, 100)}
    first = trlb[0].scene()
    assert first.n == 7 and first.workspace.xmax - first.workspace.xmin == 1000
    radii = {o.shape.radius for o in first.objects}  # type: ignore[union-attr]
    assert len(radii) == 1
    assert math.isclose(radii.pop(), math.sqrt(0.3 * 1000 * 1000 / (math.pi * 7)), rel_tol=1e-9)
    assert first == trlb[0].scene()  # same seed, same scene
    for name in ("rectangles", "mixed"):
        inst = suites.suite(name, runs=1)[0]
        sc = inst.scene()
        assert sc.n == inst.cell["n"] and abs(sc.density - inst.cell["density"]) < 0.01


def trlb_file(path: Path, points: list[list[float]], radius: float = 10.0) -> None:
    path.write_text(json.dumps({"Object_Radius": radius, "Object_Shape": "disc",
                                "Workspace_Width": 200, "Workspace_Height": 100,
                                "number_of_objects": len(points), "point_list": points}))


def test_trlb_folder_suite(tmp_path: Path) -> None:
    pytest.importorskip("rearrange.formats")
    trlb_file(tmp_path / "a1.json", [[20, 20], [50, 50]])
    trlb_file(tmp_path / "a2.json", [[50, 50], [20, 20]])
    trlb_file(tmp_path / "a3.json", [[150, 50], [180, 80]])
    trlb_file(tmp_path / "odd.json", [[20, 20]])  # no partner: skipped
    insts = suites.suite(f"trlb:{tmp_path}")
    assert [i.name for i in insts] == ["a1-to-a2", "a2-to-a3", "a3-to-a1"]
    assert insts[0].cell == {"density": round(2 * math.pi * 100 / 20000, 3), "n": 2}
    sc = insts[1].scene()
    assert sc.n == 2 and (sc.starts[:, :2] == [[50, 50], [20, 20]]).all()
    assert (sc.goals[:, :2] == [[150, 50], [180, 80]]).all()


def test_trlb_folder_suite_reads_subfolders(tmp_path: Path) -> None:
    # TRLB's own layout: one folder per density and object count.
    pytest.importorskip("rearrange.formats")
    for cell, pts in (("n=2", [[20, 20], [50, 50]]), ("n=3", [[20, 20], [50, 50], [80, 20]])):
        for k in range(3):
            (tmp_path / "D=0.1" / cell).mkdir(parents=True, exist_ok=True)
            trlb_file(tmp_path / "D=0.1" / cell / f"{k}_{cell[2:]}.json",
                      [[x + 5 * k, y] for x, y in pts])
    insts = suites.suite(f"trlb:{tmp_path}")
    assert [i.cell["n"] for i in insts] == [2, 2, 2, 3, 3, 3]
    assert insts[0].name == "0_2-to-1_2" and insts[2].name == "2_2-to-0_2"
    # Copies of the same arrangements are used once.
    (tmp_path / "copy").mkdir()
    for f in (tmp_path / "D=0.1" / "n=2").iterdir():
        (tmp_path / "copy" / f.name).write_bytes(f.read_bytes())
    assert [i.name for i in suites.suite(f"trlb:{tmp_path}")] == [i.name for i in insts]
    # Other arrangements under the same file names: instance names carry the folder.
    for f in (tmp_path / "copy").iterdir():
        k = int(f.name[0])
        trlb_file(f, [[120 + 5 * k, 20], [150, 60]])
    names = [i.name for i in suites.suite(f"trlb:{tmp_path}")]
    assert len(names) == len(set(names)) == 9
    assert "copy/0_2-to-copy/1_2" in names and "D=0.1/n=2/0_2-to-D=0.1/n=2/1_2" in names


def test_registry_names_and_builders() -> None:
    assert list(suites.SUITES) == ["smoke", "trlb", "rectangles", "mixed", "paper", "unlabeled",
                                   "tray"]
    assert list(suites.FOLDER_SUITES) == ["dir:PATH", "trlb:PATH"]
    for name in (*suites.SUITES, *suites.FOLDER_SUITES):
        assert name in suites.KNOWN
    smoke = suites.suite("smoke", runs=5)  # runs does not change the smoke suite
    assert [i.name for i in smoke] == [i.name for i in suites.suite("smoke", runs=1)]
    assert [i.cell["n"] for i in smoke] == [i.scene().n for i in smoke] == [2, 2, 3, 7]
    assert smoke[-1].scene().objects == example_scene().objects


def test_scenes_builds_what_suite_describes() -> None:
    pairs = suites.scenes("smoke")
    assert [n for n, _ in pairs] == [i.name for i in suites.suite("smoke")]
    assert all(isinstance(s, Scene) for _, s in pairs)
