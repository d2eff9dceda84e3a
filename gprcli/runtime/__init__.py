"""Where the networks run for inference: ONNX Runtime (no torch needed) or torch.

- :mod:`~gprcli.runtime.files`: where a checkpoint's ONNX files live and what their metadata says.
- :mod:`~gprcli.runtime.export`: torch -> ONNX (``python -m gprcli.runtime.export``).
- :mod:`~gprcli.runtime.onnx_network` and :mod:`~gprcli.runtime.torch_network`: the same interface on
  each: a network's ``input_size``, ``backbone_maps(image)`` per view and ``predict_from_maps(a, b)``
  per pair; a describer maps an image batch to the appearance cue's features.

``runtime="auto"`` (the default) takes ONNX Runtime where it is installed and the checkpoint has an export
of its own, else torch; ``"onnx"`` and ``"torch"`` insist. ONNX Runtime gives the same numbers within float32
rounding in a fraction of the time, and a cold start that never imports torch
(``python bench/cold.py``).
"""

from __future__ import annotations

import logging
import os

from gprcli.errors import InputError
from gprcli.runtime.files import part_paths

log = logging.getLogger(__name__)

RUNTIMES = ("auto", "onnx", "torch")


def torch_available() -> bool:
    """Whether torch can be imported (without importing it: over a second)."""
    import importlib.util

    try:
        return importlib.util.find_spec("torch") is not None
    except (ImportError, ValueError):
        return False


def _check(runtime: str) -> None:
    if runtime not in RUNTIMES:
        raise InputError(f"unknown runtime {runtime!r}; choose one of {', '.join(RUNTIMES)}")


def _no_torch(what: str) -> InputError:
    return InputError(f"{what} needs torch, which is not installed: install the CPU build "
                      "(`pip install torch==2.13.0`), then `pip install \"gprcli[torch]\"`")


def require_torch(what: str) -> None:
    """Raise :class:`InputError` saying how to install torch where it is missing and ``what`` needs it."""
    if not torch_available():
        raise _no_torch(what)


def load_network(weights: str | os.PathLike, runtime: str = "auto"):
    """The network of checkpoint ``weights`` on ``runtime`` (:class:`~gprcli.runtime.onnx_network.OnnxNetwork`
    or :class:`~gprcli.runtime.torch_network.TorchNetwork`).

    Raises:
        InputError: unknown runtime; ``"onnx"`` without ONNX Runtime or an export of these weights;
            torch needed and missing.
    """
    _check(runtime)
    from gprcli.runtime import onnx_network

    if runtime != "torch":
        if not onnx_network.available():
            if runtime == "onnx":
                raise InputError("--runtime onnx needs ONNX Runtime (`pip install onnxruntime`)")
        elif runtime == "onnx" or not torch_available() or all(p.is_file() for p in part_paths(weights).values()):
            try:
                return onnx_network.OnnxNetwork(weights)
            except InputError as err:
                if runtime == "onnx" or not torch_available():
                    raise
                # An export that is there but not this checkpoint's (stale, unreadable) is worth a word;
                # a checkpoint without one (a training run's) simply runs on torch.
                log.warning("running the network on torch: %s", err)
    if not torch_available():
        if runtime == "torch":
            raise _no_torch("--runtime torch")
        raise InputError(f"{weights}: running the network needs ONNX Runtime (`pip install onnxruntime`) or torch")
    from gprcli.runtime.torch_network import TorchNetwork

    return TorchNetwork(weights)


def load_describer(runtime: str = "auto", size: tuple[int, int] | None = None):
    """The appearance cue's network on ``runtime``, for images of ``size`` (W, H); the ONNX export serves
    only the size it was exported at, torch any size.

    Raises:
        InputError: as :func:`load_network`.
    """
    _check(runtime)
    from gprcli.runtime import onnx_network
    from gprcli.runtime.files import appearance_path

    if runtime != "torch" and onnx_network.available() and appearance_path().is_file():
        describer = onnx_network.OnnxDescriber(appearance_path())
        if size is None or describer.size == tuple(size):
            return describer
        if runtime == "onnx":
            raise InputError(f"the ONNX appearance network takes {describer.size[0]}x{describer.size[1]} "
                             f"images, not {size[0]}x{size[1]}")
    elif runtime == "onnx":
        raise InputError("--runtime onnx needs ONNX Runtime (`pip install onnxruntime`) and "
                         f"{appearance_path()}")
    if not torch_available():
        raise _no_torch("--runtime torch" if runtime == "torch" else
                        "the appearance cue here (its ONNX network is missing or takes another size)")
    from gprcli.runtime.torch_network import TorchDescriber

    return TorchDescriber()


__all__ = ["RUNTIMES", "load_describer", "load_network", "require_torch", "torch_available"]
