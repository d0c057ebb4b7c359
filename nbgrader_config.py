"""nbgrader configuration of the course (instructor side). See README.md, "For instructors", and
docs/grading_security.md for how submissions are kept away from the grader and from their tests."""

from nbconvert.preprocessors import ClearMetadataPreprocessor
from nbgrader.preprocessors import (AssignLatePenalties, CheckCellMetadata, IgnorePattern, LimitOutput,
                                    SaveAutoGrades)

from il_course.sandbox import GuardedExecute, sandbox_requested

c = get_config()  # noqa: F821  (injected by nbgrader)

c.CourseDirectory.course_id = "il_course"
c.CourseDirectory.source_directory = "solutions"
c.CourseDirectory.release_directory = "exercises"
c.CourseDirectory.submitted_directory = "submitted"
c.CourseDirectory.autograded_directory = "autograded"
c.CourseDirectory.feedback_directory = "feedback"
c.CourseDirectory.db_url = "sqlite:///gradebook.db"

# A cell that runs longer than this counts as an error (0 points for its tests), not a hang.
c.ExecutePreprocessor.timeout = 120
# A student who deletes a test cell gets it back, graded.
c.OverwriteCells.add_missing_cells = True
# Student code must not be able to skip tests by clearing outputs; grading executes everything.
c.ClearSolutions.code_stub = {"python": "# YOUR CODE HERE\nraise NotImplementedError()"}

# Every submission runs in the grading kernel (its own cells in throw-away processes, the tests
# out of their reach) inside an OS sandbox; IL_COURSE_SANDBOX=off drops the OS sandbox only.
c.Autograde.autograde_preprocessors = [GuardedExecute, IgnorePattern, ClearMetadataPreprocessor, LimitOutput,
                                       SaveAutoGrades, AssignLatePenalties, CheckCellMetadata]
c.GuardedExecute.sandbox = sandbox_requested()
