"""Model directories of the online estimator: a JSON manifest plus one JSON file per module.

Layout::

    MODEL_DIR/
      manifest.json         format, format_version, package version, vehicle, config,
                            feature set, modules (file, learner, inputs, outputs, road),
                            road sets, training-data hash, per-feature training ranges,
                            the learned mu-confidence table, metadata
      modules/<name>.json   the module (inputs, outputs, learner name, learner.to_dict())
      residuals/<name>.json physics mode: a bounded residual (clip, domain gate, learner)
      history.json          training history per module (rule count, loss; Figs. 7-8)

The manifest of a physics-mode model also holds the sideslip observer's axle tire model
(``tire_model``). Format version 2; a version-1 directory (before the physics-first
estimator) is refused with a one-line "retrain" message.

No pickle anywhere: everything is JSON, and the learners restore through their own
``from_dict`` (:mod:`tireforce.learners`). :func:`save_model` writes a
:class:`tireforce.training.FittedModel`; :func:`load_model` validates every file and key
and returns one, or raises :class:`~tireforce.errors.ModelFileError` with a one-line
message naming the file and the key.
"""

from __future__ import annotations

import json
import math
import shutil
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numba.core.errors import NumbaError

from tireforce import __version__
from tireforce.config import EstimatorConfig
from tireforce.errors import ModelFileError, OutputExistsError, TireforceError
from tireforce.forces.modules import Module
from tireforce.friction.gate import SIGMA_EDGES
from tireforce.params import vehicle_from_mapping
from tireforce.training import FittedModel

FORMAT = "tireforce-model"
FORMAT_VERSION = 2
RETRAIN = "retrain it with `tireforce train`"


def _module_file(name: str, folder: str = "modules") -> str:
    return f"{folder}/" + name.replace("/", "__") + ".json"


def save_model(model, model_dir, *, force: bool = False) -> Path:
    """Write a fitted model to ``model_dir``.

    Parameters
    ----------
    model : FittedModel
    model_dir : path
        Created; an existing directory is an error unless ``force``.
    force : bool
        Replace an existing model directory.

    Returns
    -------
    Path
    """
    model_dir = Path(model_dir)
    if model_dir.exists():
        if not force:
            raise OutputExistsError(f"{model_dir} exists; use --force (force=True) to replace it")
        if (
            model_dir.is_dir()
            and not (model_dir / "manifest.json").exists()
            and any(model_dir.iterdir())
        ):
            raise OutputExistsError(
                f"{model_dir} is a non-empty directory without a tireforce manifest; "
                "refusing to replace it"
            )
        if model_dir.is_dir():
            shutil.rmtree(model_dir)
        else:
            model_dir.unlink()
    tmp = model_dir.with_name(model_dir.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "modules").mkdir(parents=True)
    modules = {}
    for name, mod in model.modules.items():
        rel = _module_file(name)
        (tmp / rel).write_text(json.dumps(mod.to_dict()))
        modules[name] = {
            "file": rel,
            "learner": mod.learner_name,
            "inputs": list(mod.inputs),
            "outputs": list(mod.outputs),
            "road": mod.road,
            "n_rules": mod.n_rules,
        }
    residuals = {}
    if model.residuals:
        (tmp / "residuals").mkdir()
    for name, res in model.residuals.items():
        rel = _module_file(name, "residuals")
        (tmp / rel).write_text(json.dumps(res.to_dict(), default=_default))
        residuals[name] = {"file": rel}
    cfg = model.config
    manifest: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "package_version": __version__,
        "vehicle": model.vehicle.to_dict(),
        "config": cfg.to_dict(),
        "feature_set": cfg.feature_set,
        "conditioning": cfg.conditioning,
        "has_torque": bool(model.has_torque),
        "road_types": [[n, m] for n, m in cfg.road_types],
        "sets": list(model.sets),
        "modules": modules,
        "training_data_hash": model.metadata.get("training_data_hash"),
        "training_ranges": dict(model.training_ranges),
        "mu_sigma_table": {
            "accel_g_edges": [float(x) for x in SIGMA_EDGES],
            "sigma": [float(x) for x in model.sigma_table],
        },
        "metadata": dict(model.metadata),
        "tire_model": None if model.tire_model is None else model.tire_model.to_dict(),
        "residuals": residuals,
    }
    (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2, default=_default))
    (tmp / "history.json").write_text(json.dumps(dict(model.history), default=_default))
    tmp.replace(model_dir)
    return model_dir


def _default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


# ----------------------------------------------------------------------- validation
def _bad(path, key: str, what: str) -> ModelFileError:
    return ModelFileError(f"{path}: {key}: {what}; {RETRAIN}")


def _get(d, key: str, kind, path, where: str = ""):
    """``d[key]`` checked to be of ``kind``."""
    name = f"{where}{key}"
    if not isinstance(d, Mapping):
        return _raise(_bad(path, where.rstrip(".") or "top level", "not an object"))
    if key not in d:
        raise _bad(path, name, "missing")
    v = d[key]
    if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
        raise _bad(path, name, f"expected {_kind_name(kind)}, got {type(v).__name__}")
    return v


def _raise(exc):
    raise exc


def _kind_name(kind) -> str:
    if isinstance(kind, tuple):
        return " or ".join(k.__name__ for k in kind)
    return kind.__name__


def _number(v, path, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _bad(path, key, f"expected a finite number, got {v!r:.40}")
    return float(v)


def _names(v, path, key: str) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise _bad(path, key, "expected a list of names")
    return tuple(v)


def _read_json(path: Path, what: str):
    if not path.is_file():
        raise ModelFileError(f"{path}: {what} is missing; {RETRAIN}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path}: not valid JSON ({str(exc)[:80]}); {RETRAIN}") from None
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot be read ({exc.strerror})") from None


def read_manifest(model_dir) -> dict[str, Any]:
    """Read and check the top level of the manifest of a model directory."""
    model_dir = Path(model_dir)
    path = model_dir / "manifest.json"
    if not path.is_file():
        raise ModelFileError(f"{model_dir}: not a tireforce model directory (no manifest.json)")
    manifest = _read_json(path, "the manifest")
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a tireforce model manifest")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: format_version: {manifest.get('format_version')!r} is not supported "
            f"(this tireforce reads version {FORMAT_VERSION}); {RETRAIN}"
        )
    for key, kind in (
        ("vehicle", dict),
        ("config", dict),
        ("modules", dict),
        ("sets", list),
        ("training_ranges", dict),
        ("mu_sigma_table", dict),
    ):
        _get(manifest, key, kind, path)
    return manifest


def _load_module(model_dir: Path, name: str, info, path):
    where = f"modules.{name}."
    rel = _get(info, "file", str, path, where)
    mpath = model_dir / rel
    if not mpath.resolve().is_relative_to(model_dir.resolve()):
        raise _bad(path, where + "file", "points outside the model directory")
    data = _read_json(mpath, f"module file of {name!r}")
    for key, kind in (("name", str), ("learner", str), ("model", dict)):
        _get(data, key, kind, mpath)
    inputs = _names(_get(data, "inputs", list, mpath), mpath, "inputs")
    outputs = _names(_get(data, "outputs", list, mpath), mpath, "outputs")
    if data.get("prior") is not None and not isinstance(data["prior"], dict):
        raise _bad(mpath, "prior", "expected an object")
    try:
        mod = Module.from_dict(data)
        y = np.asarray(mod.predict_one(np.zeros(len(inputs))), float)
    except TireforceError as exc:
        raise ModelFileError(f"{mpath}: model: {str(exc)[:160]}; {RETRAIN}") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise ModelFileError(
            f"{mpath}: model: {type(exc).__name__}: {str(exc)[:120]}; {RETRAIN}"
        ) from None
    if y.shape != (len(outputs),) or not np.all(np.isfinite(y)):
        raise _bad(mpath, "model", f"gives {y.shape} outputs, the module names {len(outputs)}")
    return mod


def load_model(model_dir):
    """Load and validate a model directory; returns a :class:`tireforce.training.FittedModel`."""
    model_dir = Path(model_dir)
    path = model_dir / "manifest.json"
    manifest = read_manifest(model_dir)
    try:
        vehicle = vehicle_from_mapping(manifest["vehicle"], source=f"{path} vehicle")
    except TireforceError as exc:
        raise ModelFileError(f"{path}: vehicle: {str(exc)[:160]}") from None
    except (ValueError, TypeError, KeyError) as exc:
        raise _bad(path, "vehicle", str(exc)[:160]) from None
    try:
        config = EstimatorConfig.from_dict(manifest["config"])
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise _bad(path, "config", str(exc)[:160]) from None
    has_torque = manifest.get("has_torque", False)
    if not isinstance(has_torque, bool):
        raise _bad(path, "has_torque", "expected true or false")
    modules = {}
    for name, info in manifest["modules"].items():
        modules[name] = _load_module(model_dir, name, info, path)
    if "mu" not in modules:
        raise _bad(path, "modules", "the model has no mu module")
    physics = config.estimator_mode == "physics"
    tire_model, residuals = _load_physics(model_dir, manifest, path, physics)
    sets = []
    for k, s in enumerate(manifest["sets"]):
        where = f"sets[{k}]."
        for key, kind in (("name", str), ("road", str), ("modules", list)):
            _get(s, key, kind, path, where)
        mr = _get(s, "mu_range", list, path, where)
        if len(mr) != 2:
            raise _bad(path, where + "mu_range", "expected [lo, hi]")
        lo, hi = (_number(x, path, where + "mu_range") for x in mr)
        if physics:  # residual names (None: the observer alone)
            mods = s["modules"]
            if len(mods) != 3 or any(
                m is not None and (not isinstance(m, str) or m not in residuals) for m in mods
            ):
                raise _bad(path, where + "modules", "must name three residuals of the model")
            sets.append({**s, "mu_range": [lo, hi]})
            continue
        mods = _names(s["modules"], path, where + "modules")
        if len(mods) != 3 or any(m not in modules for m in mods):
            raise _bad(
                path,
                where + "modules",
                f"must name three modules of the model: {s['modules']!r:.80}",
            )
        sets.append({**s, "mu_range": [lo, hi]})
    if not sets:
        raise _bad(path, "sets", "the model has no force modules")
    roads = [n for n, _ in config.road_types]
    if config.road_modules == "per-road" and any(s["road"] not in roads for s in sets):
        raise _bad(path, "sets", "a set names a road type the config does not have")
    ranges = {}
    for key, rng in manifest["training_ranges"].items():
        if not isinstance(rng, list) or len(rng) != 2:
            raise _bad(path, f"training_ranges.{key}", "expected [lo, hi]")
        ranges[key] = [_number(x, path, f"training_ranges.{key}") for x in rng]
    sig = _get(manifest["mu_sigma_table"], "sigma", list, path, "mu_sigma_table.")
    sig = np.array([_number(x, path, "mu_sigma_table.sigma") for x in sig])
    if sig.shape != (len(SIGMA_EDGES) - 1,) or np.any(sig <= 0):
        raise _bad(path, "mu_sigma_table.sigma", f"expected {len(SIGMA_EDGES) - 1} positive values")
    metadata = manifest.get("metadata", {})
    if not isinstance(metadata, dict):
        raise _bad(path, "metadata", "expected an object")
    stiff = metadata.get("front_axle_stiffness")
    if stiff is not None:
        _number(stiff, path, "metadata.front_axle_stiffness")
    history = {}
    hist = model_dir / "history.json"
    if hist.is_file():
        try:
            history = json.loads(hist.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            history = {}  # the history is documentation, not needed to estimate
    model = FittedModel(
        vehicle, config, modules, tuple(sets), ranges, sig, has_torque, metadata, history,
        tire_model, residuals,
    )  # fmt: skip
    layout = model.layout
    for name, mod in modules.items():
        direction = "mu" if name == "mu" else name.rsplit("/", 1)[-1]
        expected = layout.inputs.get(direction)
        if expected is None or tuple(mod.inputs) != tuple(expected):
            raise _bad(
                path,
                f"modules.{name}",
                f"inputs {list(mod.inputs)!r:.80} do not match the feature set {config.feature_set!r}",
            )
    _try_estimate(model, path)
    return model


def _load_physics(model_dir: Path, manifest, path, physics: bool):
    """The sideslip tire model and the residuals of a physics-mode manifest (validated)."""
    from tireforce.forces.residual import BoundedResidual
    from tireforce.observers.axle_tire import AxleTireModel

    if not physics:
        return None, {}
    tm = _get(manifest, "tire_model", dict, path)
    try:
        tire_model = AxleTireModel.from_dict(tm)
    except (TireforceError, TypeError, ValueError) as exc:
        raise _bad(path, "tire_model", str(exc).splitlines()[0][:160]) from None
    residuals = {}
    for name, info in _get(manifest, "residuals", dict, path).items():
        where = f"residuals.{name}."
        rel = _get(info, "file", str, path, where)
        rpath = model_dir / rel
        if not rpath.resolve().is_relative_to(model_dir.resolve()):
            raise _bad(path, where + "file", "points outside the model directory")
        data = _read_json(rpath, f"residual file of {name!r}")
        try:
            res = BoundedResidual.from_dict(data)
            k = res.gate_.mean_.size
            y = np.asarray(res.predict_one(res.gate_.mean_), float)
        except TireforceError as exc:
            raise ModelFileError(f"{rpath}: {str(exc).splitlines()[0][:160]}; {RETRAIN}") from None
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ModelFileError(
                f"{rpath}: {type(exc).__name__}: {str(exc)[:120]}; {RETRAIN}"
            ) from None
        if k != 18 or y.shape != (4,) or not np.all(np.isfinite(y)):
            raise _bad(rpath, "learner", f"expected 18 inputs and 4 outputs, got {k} and {y.shape}")
        residuals[name] = res
    return tire_model, residuals


def _try_estimate(model, path) -> None:
    """Build the stages and estimate one made-up sample: settings that parse but cannot
    be used (a string where a number belongs) are refused here, not mid-stream.

    The sample goes through the stages' ``run`` (a one-row recording): the batch kernels
    that ``predict`` runs next, over the same per-sample kernels as ``step``. Stepping it
    instead compiled (or loaded) every per-sample kernel at each load, which a batch
    estimate never calls; a stream compiles them at its first sample.
    """
    from tireforce.assembly import estimator_stages, run_recording
    from tireforce.sensors.guard import CHANNELS, REQUIRED

    sample = {"t": np.zeros(1), **{CHANNELS[i]: np.ones(1) for i in REQUIRED}}
    try:  # an overflow on the way (a huge number in the file) refuses the model too
        with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise"):
            warnings.simplefilter("error", RuntimeWarning)
            stages = estimator_stages(model.vehicle, model.config, model)
            run_recording(stages, sample)
    except (
        RuntimeWarning,
        TypeError,
        ValueError,
        KeyError,
        IndexError,
        AttributeError,
        ArithmeticError,
        NumbaError,
    ) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise _bad(path, "vehicle/config", f"{type(exc).__name__}: {first[:120]}") from None
