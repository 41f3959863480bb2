"""Frames of an environment's MuJoCo plant (``render_mode="rgb_array"``), drawn by wmr.render's
film: robot, reference, trail and disturbance wrench, no HUD (its values are the trace's,
recorded a step later)."""

from __future__ import annotations

import numpy as np


class ArraysHolder:
    """The FilmedPlant's ``film``: receives the trace arrays (the trail is drawn from them)."""

    arrays = None


def filmed_plant(sc):
    """The MuJoCo plant of ``sc``, built so that frames can be drawn."""
    from wmr.render.film import _filmed_plant_class

    return _filmed_plant_class().from_scenario(sc)


class EpisodeFilm:
    """The film of one environment: rebuilt for another size or camera, and per episode (the
    scenario and plant may have changed)."""

    def __init__(self):
        self._film = None

    def start(self, plant) -> None:
        """A new episode on ``plant`` (a :func:`filmed_plant`): the film is built on the first
        frame."""
        self.close()
        plant.film = ArraysHolder()

    def frame(self, scenario, plant, step: int, width: int, height: int, camera: str):
        """The frame [height, width, 3] uint8 of ``plant``'s state at control step ``step``."""
        film = self._film
        if film is None or (film.opts.width, film.opts.height, film.opts.camera) != (
            width,
            height,
            camera,
        ):
            from wmr.render.backend import import_mujoco
            from wmr.render.film import _Film
            from wmr.render.options import RenderOptions

            self.close()
            opts = RenderOptions(width=width, height=height, camera=camera, hud=False)
            film = self._film = _Film(
                import_mujoco(), scenario, plant, opts, None, False, np.zeros(1, np.int64)
            )
        film.arrays = plant.film.arrays
        r = film.renderer
        r.update_scene(plant.data, film.camera, film.option)
        film._decorate(plant, step)
        return r.render()

    def close(self) -> None:
        if self._film is not None:
            self._film.close()
            self._film = None
