"""The reward of the semi-active task, in one place: every term is a field of REWARD_INFO.

A new term is one :class:`~nes_env.layout.Field` here and one line in
:func:`reward_terms` (plus its weight as an :class:`~nes_env.tasks.config.EnvConfig`
keyword); the env's ``info``, the recordings, the evaluation and the training logs pick it
up from the layout.
"""

from __future__ import annotations

from ..compiled import kernel
from ..layout import Field, Layout
from .config import CONST

__all__ = ["REWARD_INFO", "reward_terms"]

REWARD_INFO = Layout("reward_info", [
    Field("reward_pitch", doc="−pitch_weight (θ/pitch_limit)²", label="pitch"),
    Field("reward_plunge", doc="−plunge_weight (h/plunge_limit)²", label="plunge"),
    Field("reward_change", doc="−change_weight Σ (Δsetting/2)² of the command",
          label="change"),
    Field("reward_work", doc="−work_weight × the work the device injected [J/m]",
          label="work"),
    Field("reward_terminal", doc="on termination −failure_cost × (horizon − steps taken)",
          label="terminal"),
])
_R = REWARD_INFO.at
_C = CONST.at


@kernel
def reward_terms(y, change, work_injected, terminated, steps_done, const, out):
    """The reward of a control step: the sum of its terms, each written into ``out`` (the
    REWARD_INFO block), all ≤ 0.

    pitch = −w_pitch (θ/pitch_limit)², plunge = −w_plunge (h/plunge_limit)² (each at most
    w in size while the wing is within its limits), change = −w_change Σ (Δsetting/2)²,
    work = −w_work × injected actuator work [J/m], terminal = −failure_cost × (horizon −
    steps_done) on termination: the remaining steps of the horizon are charged at the
    failure cost (by default the largest motion cost w_pitch + w_plunge), so ending an
    episode early never pays.
    """
    out[_R.reward_pitch] = 0.0 - const[_C.pitch_weight] * (y[1] / const[_C.pitch_limit]) ** 2
    out[_R.reward_plunge] = 0.0 - const[_C.plunge_weight] * (y[0] / const[_C.plunge_limit]) ** 2
    out[_R.reward_change] = 0.0 - const[_C.change_weight] * change
    out[_R.reward_work] = 0.0 - const[_C.work_weight] * work_injected
    out[_R.reward_terminal] = 0.0
    if terminated:
        out[_R.reward_terminal] = 0.0 - const[_C.failure_step_cost] * max(
            0.0, const[_C.horizon_steps] - steps_done)
    return (out[_R.reward_pitch] + out[_R.reward_plunge] + out[_R.reward_change]
            + out[_R.reward_work] + out[_R.reward_terminal])
