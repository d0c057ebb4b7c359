# The instructor's JupyterLab (`make lab-instructor` puts this folder on JUPYTER_CONFIG_PATH).
# A notebook source (notebooks/lectures/*.py, notebooks/solutions/*.py) opened as a notebook and saved
# is written by jupytext with the nbgrader metadata nbgrader's Create Assignment toolbar gave its cells,
# in full. This hook writes that metadata in the short form the sources keep (tools/nbsource.py,
# `compact_markers`: only the marker lines change), so that saving from JupyterLab and `make notebooks`
# give the same script. It uses the nbsource.py of the checkout being served.
import importlib.util
from pathlib import Path, PurePosixPath

_SOURCES = {("notebooks", "lectures"), ("notebooks", "solutions")}


def _nbsource(root_dir: str):
    spec = importlib.util.spec_from_file_location("nbsource", Path(root_dir) / "tools" / "nbsource.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def short_nbgrader_metadata(model, path, contents_manager, **kwargs):
    parts = PurePosixPath(path.strip("/")).parts
    if (model.get("type") != "file" or model.get("format") != "text" or len(parts) != 3
            or parts[:2] not in _SOURCES or not parts[2].endswith(".py")):
        return
    try:
        model["content"] = _nbsource(contents_manager.root_dir).compact_markers(model["content"])
    except Exception as exc:  # noqa: BLE001 (never lose a save to this hook: the script is then saved as written)
        contents_manager.log.warning("%s: nbgrader metadata kept as JupyterLab wrote it (%s)", path, exc)


c.ContentsManager.pre_save_hook = short_nbgrader_metadata  # noqa: F821 (c: the config traitlets provides)
