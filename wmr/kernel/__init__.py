"""The compiled per-step path: the built-in controller, the ideal plant and the recording of N
runs (N = 1 for a single run), written once in numba (docs/compiled-loop.md).

Modules, one concept each:

* :mod:`wmr.kernel.jit`: the compiler's settings (``@njit``, no fastmath, cached where a
  cache directory is writable);
* :mod:`wmr.kernel.geometry`: sinc, the angle wrap, the arc step and the pose error of eq. 32;
* :mod:`wmr.kernel.controller`: eq. 22, the four observers, the two tracking laws and the
  saturation-aware variants, per run on the rows of a parameter and a state array;
* :mod:`wmr.kernel.plant`: the disturbance's closed forms and the ideal plant's exact step;
* :mod:`wmr.kernel.metrics`: the online metrics of a run;
* :mod:`wmr.kernel.loop`: the closed loop over the steps of every run;
* :mod:`wmr.kernel.pack`: scenarios into the kernels' arrays (Python, once per batch).
"""
