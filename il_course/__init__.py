"""il_course: the plumbing shared by the imitation-learning course's notebooks.

Importing the package registers the course's gymnasium environments (``il_course/CartPole-v0``,
``il_course/CartNav-v0``, ``il_course/CartNavObstacle-v0``) and binds the numpy functions that the
test-cell helpers in :mod:`il_course.checks` use, so a submission cannot fake a pass by reassigning
``np.allclose``.
"""

from il_course import checks  # noqa: F401  (binds numpy functions now, before student code runs)
from il_course.envs import register_envs

__version__ = "0.1.0"

register_envs()
