"""One source per env keyword: EnvConfig declares each once, and every env signature,
docstring table and docs page agrees with it."""

from __future__ import annotations

import inspect
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import gymnasium as gym
import pytest

import nes_env  # noqa: F401
from nes_env.envs import DESIGN_VERSIONS, SEMI_ACTIVE_VERSIONS
from nes_env.envs.airfoil_nes import AirfoilNESEnv
from nes_env.envs.design import DESIGN_ONLY_KEYWORDS, DEVICE_KEYWORDS, AirfoilNESDesignEnv
from nes_env.envs.vector import AirfoilNESVectorEnv
from nes_env.tasks.config import GROUPS, RANGES, EnvConfig

ROOT = Path(__file__).resolve().parents[1]
CONFIG = {f.name: f.default for f in fields(EnvConfig)}


def _keywords(cls, skip=()) -> dict:
    return {n: p.default for n, p in inspect.signature(cls.__init__).parameters.items()
            if n not in ("self", "render_mode", *skip)}


def test_every_field_declares_group_doc_and_range():
    for f in fields(EnvConfig):
        assert f.metadata["group"] in GROUPS and f.metadata["doc"], f.name
        numeric = f.type in ("float", "int", "float | None", "int | None") or \
            f.name.endswith("_range")
        if numeric and f.name != "nes_location":  # the chord bounds it, per wing
            assert f.name in RANGES, f.name


def test_single_env_signature_is_the_config():
    assert _keywords(AirfoilNESEnv) == CONFIG  # names, order and defaults


def test_vector_env_signature_is_the_config():
    assert _keywords(AirfoilNESVectorEnv, ("num_envs", "max_episode_steps",
                                           "autoreset_mode")) == CONFIG


def test_design_env_signature_is_the_config_less_the_device():
    assert _keywords(AirfoilNESDesignEnv, DESIGN_ONLY_KEYWORDS) == {
        k: v for k, v in CONFIG.items() if k not in DEVICE_KEYWORDS}


@pytest.mark.parametrize("env_id", [*SEMI_ACTIVE_VERSIONS, *DESIGN_VERSIONS])
def test_each_id_builds_the_config_its_registration_says(env_id):
    env = gym.make(env_id).unwrapped
    registered = {k: v for k, v in gym.spec(env_id).kwargs.items()
                  if k not in DESIGN_ONLY_KEYWORDS}
    assert env.config == EnvConfig(**registered) or env_id in DESIGN_VERSIONS
    if env_id in SEMI_ACTIVE_VERSIONS:
        vec = gym.make_vec(env_id, num_envs=1)
        assert vec.config == env.config


def test_an_env_given_no_keyword_flies_the_config_defaults():
    assert AirfoilNESEnv().config == EnvConfig()
    assert AirfoilNESVectorEnv(num_envs=1).config == EnvConfig()


@pytest.mark.parametrize("cls", [AirfoilNESEnv, AirfoilNESDesignEnv])
def test_docstring_tables_list_every_keyword(cls):
    for name in _keywords(cls):
        assert f"| `{name}` |" in cls.__doc__, name


def test_docs_pages_are_generated_from_the_code():
    """docs/envs/*.md as scripts/gen_docs.py writes them (run it after editing a docstring
    or a keyword)."""
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "gen_docs.py"), "--check"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    page = (ROOT / "docs" / "envs" / "keywords.md").read_text()
    for name in CONFIG:
        assert f"| `{name}` |" in page, name


def test_the_horizon_is_a_task_parameter_not_read_from_a_wrapper():
    """No walk of the call stack into Gymnasium's TimeLimit: the terminal cost counts to
    horizon_steps (default: the registered limit), alike in the single env, the native
    vector env and Gymnasium's sync vector env, whatever max_episode_steps truncates at."""
    from nes_env.tasks.config import CONST, DEFAULT_HORIZON

    def horizon(env):
        return env.unwrapped._const[CONST.at.horizon_steps]

    assert gym.spec("nes_env/AirfoilNES-v1").max_episode_steps == DEFAULT_HORIZON
    assert horizon(gym.make("nes_env/AirfoilNES-v1")) == DEFAULT_HORIZON
    assert horizon(gym.make("nes_env/AirfoilNES-v1", max_episode_steps=70)) == DEFAULT_HORIZON
    assert horizon(gym.make("nes_env/AirfoilNES-v1", horizon_steps=70)) == 70
    assert AirfoilNESVectorEnv(num_envs=1, max_episode_steps=55)._const[
        CONST.at.horizon_steps] == DEFAULT_HORIZON
    assert AirfoilNESVectorEnv(num_envs=1, horizon_steps=55)._const[
        CONST.at.horizon_steps] == 55
    for module in ("airfoil_nes", "common", "vector"):
        source = (ROOT / "nes_env" / "envs" / f"{module}.py").read_text()
        assert "_getframe" not in source and "_max_episode_steps" not in source
