"""Resolve track keys given as a scalar, an array or a function f(x, y) into numbers at the
model's natural locations: rail elements, pads, or slab Gauss points.

This is the single place where spatially varying track properties enter the model.
"""

from __future__ import annotations

import numpy as np

from vtcd.errors import ParameterError
from vtcd.params import ParameterSet
from vtcd.track import elements as el
from vtcd.track.layout import TrackLayout


class FieldResolver:
    def __init__(self, params: ParameterSet, layout: TrackLayout, x_origin: float = 0.0):
        """``x_origin``: model position of the user's x = 0; functions of position are
        evaluated at x - x_origin (and arrays are not shifted)."""
        self.params = params
        self.layout = layout
        self.x_origin = float(x_origin)
        lay = layout
        self._slab_gx, self._slab_gy = self._slab_gauss_points()
        self.n_slab_el = lay.slab_mesh.n_elements

    def _slab_gauss_points(self):
        """Global (x, y) of every slab Gauss point, shape (n_slabs, n_el, 16)."""
        lay = self.layout
        gx, gy = lay.slab_mesh.gauss_points()
        x = lay.slab_x0[:, None, None] + gx[None]
        y = np.broadcast_to(gy[None] - lay.params["slab.width"] / 2, x.shape)
        return x, y

    def _check(self, key, arr):
        self.params.spec(key).check_array(arr)
        return arr

    def rail(self, key: str) -> np.ndarray:
        """Value per rail element and side, (n_rail_elements, 2)."""
        lay = self.layout
        n = lay.n_rail_elements
        xm = lay.rail_x[:-1] + lay.rail_element_length / 2
        ys = np.array([-lay.rail_y, lay.rail_y])
        return self._per_line(key, n, "rail element", xm, ys)

    def pad(self, key: str) -> np.ndarray:
        """Value per pad station and side, (n_pads, 2)."""
        lay = self.layout
        return self._per_line(key, lay.n_pads, "pad", lay.pad_x,
                              np.array([-lay.rail_y, lay.rail_y]))

    def _per_line(self, key, n, what, x, ys):
        value = self.params[key]
        if callable(value):
            X, Y = np.meshgrid(x - self.x_origin, ys, indexing="ij")
            arr = _call(key, value, X, Y)
        else:
            arr = np.asarray(value, dtype=float)
            if arr.ndim == 0:
                arr = np.full((n, 2), float(arr))
            elif arr.shape == (n,):
                arr = np.repeat(arr[:, None], 2, axis=1)
            elif arr.shape != (n, 2):
                raise ParameterError(
                    f"{key} has shape {arr.shape}; this model needs one value per {what} ({n},), "
                    f"one per {what} and rail ({n}, 2), a single number, or a function f(x, y)")
        return self._check(key, arr)

    def slab(self, key: str, per_pad_ok: bool = False) -> np.ndarray:
        """Value at every slab Gauss point, (n_slabs, n_el, 16).

        Arrays may hold one value per slab, per slab element (all slabs in order) or, for CAM
        keys, per pad station (the value of the pad whose bay contains the point).
        """
        lay = self.layout
        value = self.params[key]
        shape = self._slab_gx.shape
        if callable(value):
            return self._check(key, _call(key, value, self._slab_gx - self.x_origin,
                                          self._slab_gy))
        arr = np.asarray(value, dtype=float)
        n_s, n_e = shape[0], shape[1]
        if arr.ndim == 0:
            out = np.full(shape, float(arr))
        elif arr.shape == (n_s,):
            out = np.broadcast_to(arr[:, None, None], shape).copy()
        elif arr.shape == (n_s * n_e,):
            out = np.broadcast_to(arr.reshape(n_s, n_e)[:, :, None], shape).copy()
        elif per_pad_ok and arr.shape == (lay.n_pads,):
            out = arr[self._nearest_pad()]
        else:
            pads = f", one per pad ({lay.n_pads},)" if per_pad_ok else ""
            raise ParameterError(
                f"{key} has shape {arr.shape}; this model needs one value per slab ({n_s},), "
                f"per slab element ({n_s * n_e},){pads}, a single number, or a function f(x, y)")
        return self._check(key, out)

    def _nearest_pad(self) -> np.ndarray:
        """Index of the pad station nearest in x to every slab Gauss point."""
        pads = self.layout.pad_x
        idx = np.searchsorted(pads, self._slab_gx)
        idx = np.clip(idx, 1, len(pads) - 1)
        left = pads[idx - 1]
        right = pads[idx]
        return np.where(self._slab_gx - left < right - self._slab_gx, idx - 1, idx)

    @property
    def slab_gauss_xy(self):
        return self._slab_gx, self._slab_gy

    @property
    def gauss_weights(self) -> np.ndarray:
        return np.outer(el.GAUSS_W, el.GAUSS_W).ravel()


def _call(key, func, x, y):
    try:
        out = func(x, y)
    except ParameterError:  # already names the key and the fault
        raise
    except Exception as exc:  # a user function failing is an input error
        raise ParameterError(f"{key}: the function of position failed ({exc}); it must accept "
                             f"arrays x, y in m and return numbers in SI") from None
    return np.broadcast_to(np.asarray(out, dtype=float), np.shape(x)).copy()
