"""The course's colours (colour-blind safe) and a check of every figure a notebook draws.

Colours: matplotlib's "tab10" (its default colour cycle, ``PALETTE``), Okabe-Ito's eight (``OKABE_ITO``),
and neutral greys (black to white) for reference lines, backgrounds and text. Colour maps: the perceptually
uniform ones (viridis, cividis, magma, inferno, plasma), the one-hue sequential ones (Blues, Oranges, Greens,
Purples, Reds, Greys), the colour-blind-safe diverging ones (RdBu, PuOr, BrBG), and a listed colour map of
palette colours (categories, e.g. terrain types). Pale tints (lightness
>= 0.8: a node's fill, a shaded band behind the data) are backgrounds and pass.

:func:`figure_problems` lists what a figure lacks: an x or y label on an axes that shows data (a label of
an axes it shares that axis with, or the figure's ``supxlabel``/``supylabel``, counts; an axis without
ticks or tick labels is a picture's, not a scale, and needs none), and a line, bar,
marker or filled area in a colour outside the palette. :func:`audit_figures` checks each figure when it is
rendered (inline display or savefig) and keeps what it found in ``AUDIT``: tests/test_browser.py runs every
lecture that way (in the nbclient run it already does), so a figure the course shows must pass.
"""

from __future__ import annotations

import matplotlib.colors as mcolors

PALETTE = list(mcolors.TABLEAU_COLORS.values())  # tab10: #1f77b4 (blue), #ff7f0e (orange), ...
OKABE_ITO = ["#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7"]
COLORMAPS = {"viridis", "cividis", "magma", "inferno", "plasma", "Greys", "gray", "binary", "RdBu", "PuOr", "BrBG",
             "Blues", "Oranges", "Greens", "Purples", "Reds"}  # (one hue each: lightness carries the value)

_ALLOWED = {mcolors.to_hex(c) for c in PALETTE + OKABE_ITO}
AUDIT: list[str] = []

__all__ = ["PALETTE", "OKABE_ITO", "COLORMAPS", "in_palette", "figure_problems", "audit_figures", "AUDIT"]


def in_palette(color) -> bool:
    """True for a colour of the palette (any alpha) or a neutral grey; ``"none"`` (nothing drawn) too."""
    if isinstance(color, str) and color.lower() == "none":
        return True
    r, g, b, a = mcolors.to_rgba(color)
    if a == 0:
        return True
    if max(r, g, b) - min(r, g, b) < 0.02:  # black, greys, white
        return True
    if (max(r, g, b) + min(r, g, b)) / 2 >= 0.8:  # a pale tint: a background, not a colour to tell apart
        return True
    return mcolors.to_hex((r, g, b)) in _ALLOWED


def _colors(artist) -> list:
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if isinstance(artist, Line2D):
        out = [artist.get_color()]
        if artist.get_marker() not in (None, "None", "", " "):
            out += [artist.get_markerfacecolor(), artist.get_markeredgecolor()]
        return out
    if isinstance(artist, Patch):
        return [artist.get_facecolor()] if artist.get_fill() else [artist.get_edgecolor()]
    if isinstance(artist, Collection):
        if artist.get_array() is not None:  # coloured through a colour map: checked as one
            return []
        return list(artist.get_facecolors()) + ([] if len(artist.get_facecolors()) else list(artist.get_edgecolors()))
    return []


def _cmaps(ax) -> list[str]:
    """The names of the colour maps ``ax`` uses, but for a listed one made of palette colours (categories)."""
    maps = [im.get_cmap() for im in ax.images] + [c.get_cmap() for c in ax.collections if c.get_array() is not None]
    return [m.name.removesuffix("_r") for m in maps
            if not (isinstance(m, mcolors.ListedColormap) and all(in_palette(c) for c in m.colors))]


def _is_scale(xaxis, ax, axis: str) -> bool:
    """An axis with ticks and tick labels shown: a scale to read, which needs a label (a picture's does not)."""
    params = xaxis.get_tick_params()
    sides = ("labelbottom", "labeltop") if axis == "x" else ("labelleft", "labelright")
    labels = params.get(sides[0], True) or params.get(sides[1], False)
    return xaxis.get_visible() and len(getattr(ax, f"get_{axis}ticks")()) > 0 and labels


def _shows_data(ax) -> bool:
    return ax.axison and bool(ax.lines or ax.collections or ax.images or ax.patches)


def figure_problems(fig) -> list[str]:
    """What figure ``fig`` lacks (an empty list when it is fine); each item names the axes by its title."""
    problems = []
    title = fig._suptitle.get_text() if fig._suptitle else ""
    axes = [ax for ax in fig.axes if not hasattr(ax, "_colorbar") and ax.get_label() != "<colorbar>"]
    for i, ax in enumerate(axes):
        name = f"figure {title or '(untitled)'!r}, axes {i} {ax.get_title() or '(untitled)'!r}"
        if _shows_data(ax):
            for axis, sup, shared in (("x", fig._supxlabel, ax.get_shared_x_axes()),
                                      ("y", fig._supylabel, ax.get_shared_y_axes())):
                labelled = [a for a in shared.get_siblings(ax) if getattr(a, f"get_{axis}label")()]
                scale = _is_scale(getattr(ax, f"{axis}axis"), ax, axis)
                if scale and not labelled and not (sup and sup.get_text()):
                    problems.append(f"{name}: no {axis} label")
        off = sorted({mcolors.to_hex(c, keep_alpha=False) for artist in [*ax.lines, *ax.patches, *ax.collections]
                      for c in _colors(artist) if not in_palette(c)})
        if off:
            problems.append(f"{name}: colours outside the course palette {off}")
        cmaps = sorted(set(_cmaps(ax)) - COLORMAPS)
        if cmaps:
            problems.append(f"{name}: colour maps that are not colour-blind safe {cmaps}")
    return problems


def audit_figures() -> list[str]:
    """Check every figure when it is rendered from now on (in this process); findings go to ``AUDIT``."""
    from matplotlib.backend_bases import FigureCanvasBase

    if getattr(FigureCanvasBase.print_figure, "_il_course_audit", False):
        return AUDIT
    render = FigureCanvasBase.print_figure

    def print_figure(self, *args, **kwargs):
        try:
            for problem in figure_problems(self.figure):
                if problem not in AUDIT:
                    AUDIT.append(problem)
        except Exception as exc:  # noqa: BLE001 (a check must never break the figure it checks)
            AUDIT.append(f"the figure check failed: {exc!r}")
        return render(self, *args, **kwargs)

    print_figure._il_course_audit = True
    FigureCanvasBase.print_figure = print_figure
    return AUDIT
