"""The figure check every lecture's figures pass (il_course.plotting.palette; tests/test_browser.py runs it on
each lecture): it finds a missing axis label and a colour outside the palette, and passes a good figure."""

from __future__ import annotations

import io

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from il_course.plotting import palette


def test_a_figure_is_checked_for_labels_and_colours_when_drawn():
    audit = palette.audit_figures()
    audit.clear()
    good, (a, b) = plt.subplots(1, 2, sharey=True)
    a.plot([0, 1], [1, 2], color=palette.PALETTE[0])
    a.fill_between([0, 1], [0, 1], [2, 3], color=palette.PALETTE[0], alpha=0.2)
    a.axhline(1, color="0.5", ls="--")
    a.set(xlabel="time step t", ylabel="return", title="good")
    b.bar([0, 1], [1, 2], color=palette.OKABE_ITO[1:3])
    b.imshow(np.eye(3), cmap="viridis")
    b.set_xlabel("demonstrations")  # its y label is a's: the axis is shared
    picture, ax = plt.subplots()
    ax.imshow(np.eye(3), cmap=ListedColormap(["#EEEEEE", palette.OKABE_ITO[1]]))  # categories
    ax.set(xticks=[], title="a map")  # a picture's axes: no scale, no label needed
    ax.tick_params(labelleft=False)
    bad, (c, d) = plt.subplots(1, 2)
    c.plot([0, 1], [1, 2], color="magenta")
    c.set_title("bad")
    d.imshow(np.eye(3), cmap="jet")
    d.imshow(np.eye(3), cmap=ListedColormap(["red", "green"]))
    d.set(xlabel="x (m)", ylabel="y (m)")
    for fig in (good, picture, bad):
        fig.savefig(io.BytesIO(), format="png")
        plt.close(fig)
    assert len(audit) == 4, audit
    assert any("'bad'" in p and "no x label" in p for p in audit) and any("no y label" in p for p in audit)
    assert any("#ff00ff" in p for p in audit) and any("['jet', 'unnamed']" in p for p in audit)
    assert palette.in_palette("tab:blue") and palette.in_palette((0.9, 0.9, 0.9)) and not palette.in_palette("red")
    assert palette.audit_figures() is audit  # installed once
    audit.clear()
