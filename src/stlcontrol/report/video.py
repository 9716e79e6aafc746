"""Where the ffmpeg of MP4 animations comes from.

matplotlib writes MP4 through an ffmpeg executable (``FFMpegWriter``). We look for one in
this order:

1. matplotlib's own setting, ``rcParams["animation.ffmpeg_path"]`` (by default ``ffmpeg``
   on the ``PATH``), when it runs: a system ffmpeg the user chose wins;
2. the static ffmpeg build of the ``imageio-ffmpeg`` package (the ``video`` extra, also in
   ``dev``), so that ``pip install 'stlcontrol[video]'`` is enough on a machine without a
   system ffmpeg.

Why imageio-ffmpeg: it is the well-kept way to get one ffmpeg binary from PyPI (wheels for
Linux, macOS and Windows, no system package manager), used by imageio and moviepy; we call
only its ``get_ffmpeg_exe()`` and hand the path to matplotlib, so the writing stays
matplotlib's.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager

from ..errors import ConfigError


def ffmpeg_executable() -> str | None:
    """The ffmpeg to write MP4 with (see the module's docstring), or None."""
    import matplotlib as mpl

    configured = shutil.which(str(mpl.rcParams["animation.ffmpeg_path"]))
    if configured is not None:
        return configured
    try:
        import imageio_ffmpeg  # type: ignore[import-untyped]
    except ImportError:
        return None
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:  # the package is installed without a binary for this platform
        return None


def mp4_available() -> bool:
    """True when an MP4 can be written (an ffmpeg was found)."""
    return ffmpeg_executable() is not None


@contextmanager
def ffmpeg_writer(fps: int) -> Iterator:
    """A matplotlib ``FFMpegWriter`` at ``fps`` that runs :func:`ffmpeg_executable`.

    Raises
    ------
    ConfigError
        When no ffmpeg is found; the message says how to get one.
    """
    import matplotlib as mpl
    from matplotlib.animation import FFMpegWriter

    exe = ffmpeg_executable()
    if exe is None:
        raise ConfigError(
            "an .mp4 needs ffmpeg, and none was found (matplotlib's animation.ffmpeg_path "
            f"{mpl.rcParams['animation.ffmpeg_path']!r} is not on the PATH and imageio-ffmpeg "
            "is not installed): pip install 'stlcontrol[video]', or write a .gif")
    # the writer reads the path when it starts ffmpeg, inside saving(): keep it set till then
    with mpl.rc_context({"animation.ffmpeg_path": exe}):
        yield FFMpegWriter(fps=fps)
