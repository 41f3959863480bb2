"""wmr: disturbance-observer control of a differential-drive wheeled mobile robot.

The paper's ideal model and a MuJoCo contact-physics plant, driven by one closed loop::

    import wmr
    trace = wmr.run(wmr.presets.get("tuned-circle"), "mujoco")            # the paper's
    controller trace = wmr.run(scenario, "ideal", controller=MyController())        # a
    wmr.Controller result = wmr.simulate(scenario, "ideal")    # a wmr.RunResult: status, error,
    metrics, trace

The public surface is :data:`__all__`; everything is imported on first use (``import wmr`` is
light and does not import MuJoCo).
"""

import os

# Headless by default: MuJoCo (and dm_control, which probes GLFW on import) read MUJOCO_GL when
# they are first imported. A backend the user chose (osmesa, glfw, egl) is respected.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

#: Lazy attributes: name -> (module, attribute or None for the module itself).
_LAZY = {
    "run": ("wmr.loop", "run"),
    "simulate": ("wmr.trace.result", "simulate"),
    "RunResult": ("wmr.trace.result", "RunResult"),
    "Scenario": ("wmr.scenario", "Scenario"),
    "load_scenario": ("wmr.scenario", "load"),
    "Trace": ("wmr.trace", "Trace"),
    "Controller": ("wmr.api", "Controller"),
    "Measurement": ("wmr.api", "Measurement"),
    "Observer": ("wmr.api", "Observer"),
    "TrackingLaw": ("wmr.api", "TrackingLaw"),
    "channel_to_wheel": ("wmr.dynamics", "channel_to_wheel"),
    "wheel_to_channel": ("wmr.dynamics", "wheel_to_channel"),
    "PaperController": ("wmr.control.paper_controller", "PaperController"),
    "make_plant": ("wmr.plants", "make_plant"),
    "DivergedError": ("wmr.errors", "DivergedError"),
    "PluginError": ("wmr.errors", "PluginError"),
    "ConfigError": ("wmr.errors", "ConfigError"),
    "WmrError": ("wmr.errors", "WmrError"),
    "api": ("wmr.api", None),
    "presets": ("wmr.scenario.presets", None),
    "metrics": ("wmr.analysis.metrics", None),
    "envs": ("wmr.envs", None),
    "render": ("wmr.render", None),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'wmr' has no attribute {name!r}") from None
    import importlib

    mod = importlib.import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value  # once: later lookups are plain attributes
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
