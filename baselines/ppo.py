"""Trained PPO policies behind the ``predict`` contract, and the one model file they come in.

A model file is one zip, written atomically by :func:`save_ppo`: SB3's own archive (so plain
``PPO.load`` reads it) plus two entries SB3 ignores, ``mca_gym.json`` (a manifest: the format, the
step count, whether observations were normalised, and the env config's sections that give the
observation and the action their meaning, ``observation``) and, for a normalised run,
``vecnormalize.pkl`` (the VecNormalize statistics). :func:`load_ppo` refuses a file whose manifest
promises statistics that are missing, and an env whose sensor or robot differs from the model's (the
same number of floats can mean other things: :func:`observation_config`). Zips without a manifest
(plain SB3 models, or ``train.ppo`` runs before the manifest) are read with a
``{stem}_vecnormalize.pkl`` beside them if there is one, else as unnormalised, with a warning. The
shipped models live in ``baselines/models/`` (each with its model card, ``ppo_flat.md`` and
``ppo_supervisor.md``).
"""

from __future__ import annotations

import dataclasses
import io
import json
import pickle
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from mca_gym.io import atomic_write_bytes

MANIFEST = "mca_gym.json"
"""Name of the manifest entry in a model zip."""
STATISTICS = "vecnormalize.pkl"
"""Name of the VecNormalize statistics entry in a model zip."""
FORMAT = 1
"""Version of the model file layout."""

MODELS = Path(__file__).parent / "models"
SHIPPED = {"ppo": MODELS / "ppo_flat.zip", "ppo-supervisor": MODELS / "ppo_supervisor.zip"}
"""Registry name -> shipped model zip."""


MIN_ROWS = 8
"""Fewest observations in one forward pass; a smaller batch is padded with copies of its last row.

On CPU, torch's float32 matrix products round differently for a batch of fewer than 4 rows (they
take another kernel); from 4 rows on, at one torch thread, each row's output is the same whatever
the batch (measured here, on an AVX2 CPU; another CPU's kernels may switch at another size).
Padding makes an episode's actions the same to the bit whether it runs alone (``gym.make``,
``--num-envs 1``, ``--episodes 1``) or among N worlds. With more torch threads the rows of
batches of up to 11 were seen to differ."""


def padded(obs: np.ndarray) -> tuple[np.ndarray, int]:
    """``obs`` (D,) or (N, D) as a batch of at least :data:`MIN_ROWS` rows, and N: its first N rows are real."""
    batch = np.atleast_2d(obs)
    n = len(batch)
    if n < MIN_ROWS:
        batch = np.concatenate([batch, np.repeat(batch[-1:], MIN_ROWS - n, axis=0)])
    return batch, n


class PPOPolicy:
    """A loaded SB3 PPO model that normalises observations as it was trained to see them.

    Batches of fewer than :data:`MIN_ROWS` observations are padded (:func:`padded`), so an
    observation's action does not depend on how many others share its call.
    """

    def __init__(self, model: Any, normalizer: Any | None) -> None:
        self.model = model
        self.normalizer = normalizer

    def scaled(self, observation) -> np.ndarray:
        """The observation as the model was trained to see it (float32, normalised if it was)."""
        obs = np.asarray(observation, dtype=np.float32)
        return obs if self.normalizer is None else self.normalizer.normalize_obs(obs).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = self.scaled(observation)
        batch, n = padded(obs)
        action, state = self.model.predict(batch, state=state, episode_start=episode_start, deterministic=deterministic)
        return (action[:n] if obs.ndim == 2 else action[0]), state


class RadiusMargin:
    """A flat policy that reads its robot as ``margin`` metres larger than the observation says.

    The observation's ``robot_radius`` entry is raised by ``margin / radius_scale`` (clipped to the
    observation space's bound of 1) before ``inner`` sees it; nothing else changes, and the env,
    its collisions and its metrics stay the real robot's. A policy trained on a range of robot
    radii keeps more clearance and judges every gap ``2 margin`` narrower, at some cost in path
    length (the flat model card gives the trade-off). ``margin = 0`` is ``inner`` itself, bit for bit.
    """

    def __init__(self, inner: Any, layout: Any, margin: float) -> None:
        if not np.isfinite(margin) or margin < 0:
            raise ValueError(f"the radius margin must be a finite number of metres >= 0, got {margin!r}")
        self.inner = inner
        self.entry = layout.slices["robot_radius"].start
        self.shift = np.float32(margin / layout.sensor.radius_scale)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.array(observation, dtype=np.float32, copy=True)
        obs[..., self.entry] = np.minimum(obs[..., self.entry] + self.shift, np.float32(1.0))
        return self.inner.predict(obs, state, episode_start, deterministic)


def spaces_match(ours: Any, theirs: Any) -> bool:
    """Two gymnasium spaces of the same kind and shape (a model fits an env, or another model)."""
    return ours.shape == theirs.shape and type(ours) is type(theirs)


OBSERVATION_SECTIONS = ("sensor", "robot")
"""The ``EnvConfig`` sections an observation is computed from (what each float means and its scale;
the robot's limits also scale the action)."""


def observation_config(env: Any) -> dict[str, Any] | None:
    """The sections of ``env``'s config in :data:`OBSERVATION_SECTIONS`, as JSON gives them back.

    ``env``: an mca-gym env or vector env (wrapped or not), or an SB3 ``VecEnv`` over them; None
    for an env without an mca-gym config.
    """
    config = _config_of(env)
    return None if config is None else _sections(config)


def _sections(config: Any) -> dict[str, Any]:
    """:data:`OBSERVATION_SECTIONS` of an ``EnvConfig``, as JSON gives them back (tuples as lists)."""
    return json.loads(json.dumps({name: dataclasses.asdict(getattr(config, name)) for name in OBSERVATION_SECTIONS}))


def _config_of(env: Any) -> Any | None:
    """The ``EnvConfig`` of an env, a vector env or an SB3 ``VecEnv`` (its first sub-env's), or None."""
    from mca_gym.config import EnvConfig

    if env is None:
        return None
    config = getattr(getattr(env, "unwrapped", env), "config", None)
    if config is None and hasattr(env, "get_attr"):  # an SB3 VecEnv, or VecNormalize around one
        try:
            config = env.get_attr("config", [0])[0]
        except (AttributeError, ValueError, IndexError):
            return None
    return config if isinstance(config, EnvConfig) else None


def save_ppo(model: Any, path: str | Path, manifest: dict[str, Any] | None = None) -> Path:
    """Atomically write ``model`` (with its VecNormalize statistics, if its env has them) as one zip.

    ``manifest``: extra JSON fields stored in ``mca_gym.json`` (e.g. the env id). The observation's
    config (:func:`observation_config`) is recorded where the model's env has an mca-gym config.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    buffer = io.BytesIO()
    model.save(buffer)
    venv = model.get_env()
    statistics = pickle.dumps(venv) if isinstance(venv, VecNormalize) else None  # without its inner envs
    observation = observation_config(venv)
    info = {
        "format": FORMAT,
        "num_timesteps": int(model.num_timesteps),
        "normalized": statistics is not None,
        **({} if observation is None else {"observation": observation}),
        **(manifest or {}),
    }
    with zipfile.ZipFile(buffer, "a", compression=zipfile.ZIP_DEFLATED) as archive:
        if statistics is not None:
            archive.writestr(STATISTICS, statistics)
        archive.writestr(MANIFEST, json.dumps(info, indent=2))
    return atomic_write_bytes(path, buffer.getvalue())


def read_manifest(path: str | Path) -> tuple[dict[str, Any] | None, Any | None]:
    """(manifest or None, VecNormalize statistics or None) of a model zip, checked for completeness.

    Raises:
        FileNotFoundError: the file is missing; the message says how to train or fetch one.
        ValueError: the file is not a readable zip, its manifest is broken, or the statistics
            it promises are missing.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"PPO model {path} does not exist; train one with `python -m train.ppo --env-id ...` "
            "and pass its model.zip, or restore the shipped models in baselines/models/"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if "data" not in names:
                raise ValueError(
                    f"PPO model {path} is not a complete SB3 model zip (no 'data' entry: broken, truncated or other)"
                )
            manifest = json.loads(archive.read(MANIFEST)) if MANIFEST in names else None
            if manifest is not None and (not isinstance(manifest, dict) or "normalized" not in manifest):
                raise ValueError(f"PPO model {path} has a broken {MANIFEST}: {manifest!r}")
            if manifest is not None and manifest["normalized"] and STATISTICS not in names:
                raise ValueError(
                    f"PPO model {path} was trained on normalised observations but holds no {STATISTICS}; "
                    "the file is incomplete: use another checkpoint of the run"
                )
            statistics = archive.read(STATISTICS) if STATISTICS in names else None
    except ValueError:
        raise
    except Exception as err:  # zipfile, zlib and json raise many types on a damaged archive
        raise ValueError(f"PPO model {path} is not a readable model zip (broken or truncated): {err}") from None
    if manifest is None:
        side = path.with_name(path.stem + "_vecnormalize.pkl")
        if side.exists():
            statistics = side.read_bytes()
        else:
            warnings.warn(
                f"PPO model {path} has no mca-gym manifest and no {side.name} beside it; it is used on "
                "unnormalised observations. Re-save it with baselines.ppo.save_ppo to record that.",
                UserWarning,
                stacklevel=3,
            )
    try:
        return manifest, None if statistics is None else pickle.loads(statistics)
    except Exception as err:  # a broken pickle raises anything from EOFError to AttributeError
        raise ValueError(f"the normalisation statistics of PPO model {path} cannot be read: {err!r}") from None


def check_observation(path: str | Path, recorded: Any, env: Any) -> None:
    """Refuse ``env`` if its observation's config is not the one recorded in model ``path``'s manifest.

    Nothing is checked where either is unknown (no record, or an env without an mca-gym config). A
    field the record lacks (saved before the field existed) counts as the field's default, the
    behaviour a new field keeps.

    Raises:
        ValueError: the record is broken, or the fields that differ, with the config that makes
            the model's env.
    """
    from mca_gym.config import EnvConfig

    ours = observation_config(env)
    if recorded is None or ours is None:
        return
    if not isinstance(recorded, dict) or not all(isinstance(recorded.get(s, {}), dict) for s in OBSERVATION_SECTIONS):
        raise ValueError(f"PPO model {path} has a broken observation record in {MANIFEST}: {recorded!r}")
    defaults = _sections(EnvConfig())
    theirs = {s: {**defaults[s], **recorded.get(s, {})} for s in OBSERVATION_SECTIONS}
    if theirs == ours:
        return
    differ = [
        f"{s}.{key} {theirs[s].get(key, 'unknown')!r} (the env: {ours[s].get(key, 'unknown')!r})"
        for s in OBSERVATION_SECTIONS
        for key in sorted(set(theirs[s]) | set(ours[s]))
        if theirs[s].get(key, "unknown") != ours[s].get(key, "unknown")
    ]
    wanted = {s: theirs[s] for s in OBSERVATION_SECTIONS if theirs[s] != ours[s]}
    raise ValueError(
        f"PPO model {path} was trained on observations with {', '.join(differ)}: the same floats would mean "
        f"other things. Make the env with config={json.dumps(wanted)} (train.evaluate: --env-kwargs "
        f"'{json.dumps({'config': wanted})}')"
    )


def load_ppo(path: str | Path, device: str = "cpu", env: Any | None = None) -> PPOPolicy:
    """Load a PPO model zip with its normalisation statistics; with ``env``, check the model fits it.

    Raises:
        FileNotFoundError: the zip is missing; the message says how to train or fetch one.
        ValueError: the file is broken or incomplete (see :func:`read_manifest`); the model's
            observation or action space is not ``env``'s (trained on another task or layout); or
            its manifest records a sensor or robot that ``env``'s config does not have. Model
            files without that record (older runs, plain SB3 zips) are checked by their spaces
            alone.
    """
    from stable_baselines3 import PPO

    path = Path(path)
    manifest, normalizer = read_manifest(path)
    check_observation(path, (manifest or {}).get("observation"), env)
    try:
        model = PPO.load(path, device=device)
    except Exception as err:  # SB3 raises AssertionError, RuntimeError, KeyError ... on a damaged archive
        raise ValueError(f"PPO model {path} cannot be loaded by stable-baselines3: {err!r}") from None
    if env is not None:
        for name in ("observation_space", "action_space"):
            ours, theirs = getattr(model, name), getattr(env, f"single_{name}", getattr(env, name))
            if not spaces_match(ours, theirs):
                raise ValueError(
                    f"PPO model {path} was trained with {name} {ours}, but the env has {theirs}; "
                    "evaluate it on the task it was trained on, or retrain it with python -m train.ppo"
                )
    return PPOPolicy(model, normalizer)
