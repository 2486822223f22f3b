"""The reversed scene (start and goal swapped): a plan of it run backwards is a plan of the scene
(used by the planner's backward walks and the tight search's tree from the goals)."""

from __future__ import annotations

from rearrange.scene import Scene


def reversed_scene(scene: Scene) -> Scene:
    """The scene with start and goal swapped (same objects, same order)."""
    data = scene.model_dump()
    for o in data["objects"]:
        o["start"], o["goal"] = o["goal"], o["start"]
    return Scene.model_validate(data)
