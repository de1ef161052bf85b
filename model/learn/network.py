"""The two-branch dense network of Liu (2019), with width and depth as parameters.

Branch 1 takes the per-pixel room and sky features
``px, py, al, az, dir, dif, avg, skymap``; branch 2 takes the ``sunpatch``
luminance alone, so the network can draw sharp sun patches that the smooth
room features cannot.  The branches are concatenated and mapped to one
luminance (in the units of :class:`ndfield.model.learn.preprocess.LuminanceTransform`).

Reference architecture (``paper`` preset): branch 1 = 4 × 600 ReLU, branch 2 =
1 × 400 ReLU, head = 600 ReLU -> 1.  When the crude model says direct sun never
enters the room, the sun branch is dropped (``sun_width = 0``).

The output layer is linear (Liu used ReLU): a ReLU output has zero gradient for
every pixel it predicts at or below 0, which stalls learning of dark pixels; the
prediction is clipped to [0, 1] only when converted back to luminance.

This module holds only ``nn.Module`` code.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

__all__ = ["NetworkShape", "TwoBranchDense", "ROOM_FEATURES", "SUN_FEATURES", "WINDOW_FEATURES"]

#: Branch-1 inputs of the reference architecture, in column order.
ROOM_FEATURES: tuple[str, ...] = ("px", "py", "al", "az", "dir", "dif", "avg", "skymap")
#: With window features, ``win_sky`` and ``win_sun`` follow ``dif`` (room_inputs = 10).
WINDOW_FEATURES: tuple[str, ...] = ("win_sky", "win_sun")
#: Branch-2 inputs.
SUN_FEATURES: tuple[str, ...] = ("sunpatch",)


@dataclasses.dataclass(frozen=True)
class NetworkShape:
    """Widths and depth of :class:`TwoBranchDense`."""

    room_width: int = 600
    room_depth: int = 4
    sun_width: int = 400
    head_width: int = 600
    room_inputs: int = len(ROOM_FEATURES)

    def to_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


class TwoBranchDense(nn.Module):
    """Per-pixel regression ``L = M(features)`` with a separate sun-patch branch."""

    def __init__(self, shape: NetworkShape) -> None:
        super().__init__()
        self.shape = shape
        layers: list[nn.Module] = []
        width_in = shape.room_inputs
        for _ in range(shape.room_depth):
            layers += [nn.Linear(width_in, shape.room_width), nn.ReLU(inplace=True)]
            width_in = shape.room_width
        self.room = nn.Sequential(*layers)
        if shape.sun_width > 0:
            self.sun: nn.Module | None = nn.Sequential(
                nn.Linear(1, shape.sun_width), nn.ReLU(inplace=True)
            )
        else:
            self.sun = None
        joined = width_in + max(shape.sun_width, 0)
        self.head = nn.Sequential(
            nn.Linear(joined, shape.head_width),
            nn.ReLU(inplace=True),
            nn.Linear(shape.head_width, 1),
        )

    def forward(self, room: torch.Tensor, sun: torch.Tensor | None = None) -> torch.Tensor:
        """Predict transformed luminance.

        Parameters
        ----------
        room : Tensor, shape (N, room_inputs)
            Scaled branch-1 features.
        sun : Tensor, shape (N, 1), optional
            Scaled sun-patch luminance; ignored (may be None) without a sun branch.

        Returns
        -------
        Tensor, shape (N,)
        """
        hidden = self.room(room)
        if self.sun is not None:
            if sun is None:
                raise ValueError("this network has a sun-patch branch: pass the sunpatch feature")
            hidden = torch.cat([hidden, self.sun(sun)], dim=1)
        return self.head(hidden).squeeze(1)
