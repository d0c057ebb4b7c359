"""Plotting: gridworlds (:mod:`il_course.plotting.grid`), carts (:mod:`il_course.plotting.cart`), the
tightrope MDP (:mod:`il_course.plotting.tightrope`) and graphical models of trajectories
(:mod:`il_course.plotting.diagrams`)."""

from il_course.plotting.actions import *  # noqa: F403
from il_course.plotting.cart import *  # noqa: F403
from il_course.plotting.diagrams import *  # noqa: F403
from il_course.plotting.grid import *  # noqa: F403
from il_course.plotting.palette import *  # noqa: F403
from il_course.plotting.tightrope import *  # noqa: F403
