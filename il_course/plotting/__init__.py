"""Plotting: gridworlds (:mod:`il_course.plotting.grid`) and carts (:mod:`il_course.plotting.cart`)."""
