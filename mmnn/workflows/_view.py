"""``mmnn view``: a result directory as a meshcat animation, a file or live."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..errors import ConfigurationError


def view(
    result_dir: str | Path,
    html: str | Path | None = None,
    *,
    live: bool = False,
    twin: str | Path | None = None,
    layout: str = "side",
    fps: float = 30.0,
    magnify: float | None = None,
    ready: Callable | None = None,
):
    """Show the run a result directory holds: as an HTML file, live, or both.

    Args:
        result_dir: the output directory of ``mmnn run`` (or one case of
            ``mmnn paper --timeseries``).
        html: write a self-contained animation to this file.
        live: then play it in meshcat's viewer on 127.0.0.1 until
            interrupted (KeyboardInterrupt).
        twin: another run (directory or ``.npz``) shown as the twin.
        layout: ``"side"`` (the twin beside the run) or ``"ghost"`` (over it).
        fps: frame rate [1/s].
        magnify: error magnification of the markers (default: automatic).
        ready: with ``live``, called with the
            :class:`~mmnn.visualization.meshcat_live.LiveViewer` before the
            first frame (e.g. to print its address).

    Returns:
        The :class:`~mmnn.visualization.meshcat_recorder.Recording` written,
        or None without ``html``.

    Raises:
        ConfigurationError: neither ``html`` nor ``live``.
        MmnnError: no time series in the directory, or its arm unknown.
    """
    if html is None and not live:
        raise ConfigurationError("mmnn view needs --html FILE, --live, or both")
    recording = None
    if html is not None:
        from ..visualization.meshcat_recorder import record_result_dir

        recording = record_result_dir(
            result_dir, html, twin=twin, fps=fps, magnify=magnify, twin_layout=layout
        )
    if live:
        from ..visualization.meshcat_live import play_result_dir

        play_result_dir(
            result_dir,
            twin,
            fps=fps,
            magnify=magnify,
            ready=ready,
            twin_layout=layout,
        )
    return recording
