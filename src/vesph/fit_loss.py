"""The loss of a fit: how far one run's spreading curve is from the measured one.

The model curve is the run's continuum width over D, the one definition of :mod:`vesph.widths`
(history.csv's ``width_continuum``: the azimuthally averaged outer extent plus dx), the same width
that the plots and :mod:`vesph.validation.drop` compare with Figueiredo et al. (2016).

The loss is the rms, over the measured points with T inside the window, of
(model - data) / sigma, the model linearly interpolated onto the data's T; sigma is the data's
uncertainty in D, or 1 without one (the loss is then in units of D).
"""

from __future__ import annotations

import math

import numpy as np

from .widths import DEFINITION, continuum_width_D

__all__ = ["MODEL_WIDTH", "LossError", "curve_loss", "model_width_D"]

MODEL_WIDTH = DEFINITION   # the definition in words, written into fit.json (vesph.widths)


class LossError(ValueError):
    """The run's curve cannot be compared (e.g. it stops before the window's end)."""


def model_width_D(hist: dict[str, np.ndarray], case) -> np.ndarray:
    """The continuum width / D of a run's history rows (:func:`vesph.widths.continuum_width_D`)."""
    return continuum_width_D(hist, case)


def window_mask(T: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (T >= window[0]) & (T <= window[1])


def curve_loss(T_model: np.ndarray, w_model: np.ndarray, T_data: np.ndarray, w_data: np.ndarray,
               sigma: np.ndarray | None, window: tuple[float, float]) -> float:
    """rms of (model - data) / sigma over the data points with T in ``window``.

    Raises LossError when the model curve does not cover the window's data points (a run that
    stopped early).
    """
    sel = window_mask(T_data, window)
    if not sel.any():
        raise LossError(f"no data point in the window T = {window[0]:g} to {window[1]:g}")
    Td = T_data[sel]
    if T_model.size < 2 or T_model[0] > Td[0] + 1e-9 or T_model[-1] < Td[-1] - 1e-9:
        end = float(T_model[-1]) if T_model.size else math.nan
        raise LossError(f"the run's curve ends at T = {end:.4g}, before the window's last data "
                        f"point at T = {Td[-1]:.4g}")
    r = np.interp(Td, T_model, w_model) - w_data[sel]
    if sigma is not None:
        r = r / sigma[sel]
    return float(np.sqrt(np.mean(r * r)))
