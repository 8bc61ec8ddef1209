"""Where the project's files are, in a checkout and in an installed package alike."""
from __future__ import annotations

from collections import OrderedDict
from importlib import resources
from pathlib import Path


def xml_models_dir() -> Path:
    """Folder holding the MJCF models (``xml_models/`` of the checkout, or the installed copy)."""
    try:
        return Path(str(resources.files("mjdob.xml_models")))
    except ModuleNotFoundError:  # running from a checkout that was never installed
        return Path(__file__).resolve().parent.parent / "xml_models"


def model_path(*parts: str) -> Path:
    """Path of one MJCF file, e.g. ``model_path("ucat", "scene.xml")``; clear error if absent."""
    path = xml_models_dir().joinpath(*parts)
    if not path.is_file():
        raise FileNotFoundError(f"MJCF file {'/'.join(parts)!r} not found under {xml_models_dir()}")
    return path


#: compiled MjModels by key, shared read-only by every plant built with the same
#: configuration (parsing and compiling dominated building a batch of hundreds of plants);
#: least recently used first, so a sweep over more configurations than fit keeps the
#: ones it is using
_MODELS: OrderedDict = OrderedDict()
_MAX_MODELS = 256


def shared_model(key, make):
    """The MjModel that ``make()`` builds, built once per ``key`` and shared: callers must
    not change it (everything a plant sets on its model belongs in ``key``). Past
    ``_MAX_MODELS`` keys the least recently used one is dropped."""
    model = _MODELS.get(key)
    if model is None:
        model = make()
        _MODELS[key] = model
        while len(_MODELS) > _MAX_MODELS:
            _MODELS.popitem(last=False)
    else:
        _MODELS.move_to_end(key)
    return model
