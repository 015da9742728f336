"""The compiled control step of the semi-active task, shared by every env and evaluation.

One control step of one env — write the action into the device's command, move the device
and integrate the control interval with the RK4 kernel (at every RK4 step where the device
responds in time), then the observation, the reward and the step's info values — is
:func:`step_one`. It runs on a packed per-env workspace (layout :data:`WORKSPACE`);
:func:`env_step_batch` runs N of them in parallel (the vector env) and :func:`run_held`
runs whole episodes with the settings held (passive NES: the design env, the evaluation of
passive baselines and the search). All of them therefore compute the same numbers with the
same code.

A step's ``info`` values are the blocks of :data:`INFO`: the reward terms
(:data:`~nes_env.tasks.reward.REWARD_INFO`), the device
(:data:`~nes_env.tasks.device.DEVICE_INFO`), the energy flows (:data:`ENERGY_INFO`) and the
flight (:data:`FLIGHT_INFO`). With these, the change of the mechanical energy over a step is
exactly (to integration accuracy) ``aero_work − structural_dissipation − nes_dissipation +
actuator_work``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ..compiled import kernel
from ..dynamics import energies_one, frozen, nes_power_one, with_nes_settings
from ..integrate import (
    NON_FINITE,
    OUT_OF_BOUNDS,
    bounds_tuple,
    gust_at_step,
    ledger_sum,
    pair_steps_taken,
    pair_tallies,
    rk4_advance,
    rk4_advance_pair,
    rk4_step,
    rk4_step_pair,
)
from ..layout import Field, Layout
from ..params import N_PARAMS, P
from ..threads import claim
from . import device
from .config import CONST
from .observation import observe
from .reward import REWARD_INFO, reward_terms
from .sensing import draws_used, packed_sensors, sense_row

__all__ = [
    "ENERGY_INFO",
    "FLIGHT_INFO",
    "INFO",
    "INFO_BLOCKS",
    "INVALID_ACTION",
    "STATUS",
    "WORKSPACE",
    "control_interval",
    "control_interval_pair",
    "control_step_gust",
    "env_start",
    "env_step",
    "env_step_batch",
    "env_step_sensed",
    "lagged_interval",
    "lagged_interval_pair",
    "run_held",
    "start_recorded",
    "status_code",
    "step_one",
    "step_one_pair",
    "step_recorded",
    "step_recorded_pair",
    "step_reward",
    "step_reward_pair",
    "termination_reason",
    "valid_action",
]

ENERGY_INFO = Layout("energy_info", [
    Field("energy_wing", "J/m", "E_wing at the end of the step", label="wing"),
    Field("energy_nes", "J/m", "E_nes at the end of the step", label="nes"),
    Field("power_nes", "W/m", "power from the wing into the NES at the end of the step"),
    Field("aero_work", "J/m", "work of the aerodynamic loads (gust included) in the step"),
    Field("structural_dissipation", "J/m", "∫ (C_h ḣ² + C_θ θ̇²) dt in the step"),
    Field("nes_dissipation", "J/m", "∫ C_y2 ẏ2² dt in the step (the NES damper)"),
])
FLIGHT_INFO = Layout("flight_info", [
    Field("gust_velocity", "m/s", "w_g at the end of the step"),
])
INFO, INFO_BLOCKS = Layout.concat("info", ("reward", REWARD_INFO.fields),
                                  ("device", device.DEVICE_INFO.fields),
                                  ("energy", ENERGY_INFO.fields),
                                  ("flight", FLIGHT_INFO.fields))

WORKSPACE = Layout("workspace", [
    Field("state", "m, rad, m, m/s, rad/s, m/s", "h, θ, y2 and their rates", size=6),
    Field("params", doc="System.pack vector, NES settings as they are now", size=N_PARAMS),
    Field("settings", doc="normalised NES settings now (stiffness, damping)", size=2),
    Field("command", doc="normalised commanded settings (stiffness, damping)", size=2),
    Field("store", "J/m", "energy in the device's store"),
    Field("speed_ratio", doc="U / U_f"),
    Field("info", doc="this step's INFO values", size=INFO.size),
])

# Why an episode ended (kernel status codes); INVALID_ACTION: nothing was done.
STATUS = {0: "", OUT_OF_BOUNDS: "structural_limit", NON_FINITE: "diverged"}
INVALID_ACTION = -1

_W, _C, _I = WORKSPACE.at, CONST.at, INFO.at
_SENSORS = WORKSPACE.size  # a single env's packed sensor model follows its workspace
_R0, _R1 = INFO_BLOCKS["reward"].start, INFO_BLOCKS["reward"].stop
_D0, _D1 = INFO_BLOCKS["device"].start, INFO_BLOCKS["device"].stop
_D = device.DEVICE_INFO.at  # offsets within the device block
_LEDGER0 = _I.aero_work  # aero_work, structural_dissipation, nes_dissipation: the ledger
_Y0, _P0, _S0, _M0 = _W.state, _W.params, _W.settings, _W.command
_KN2, _CY2 = P["k_n2"], P["C_y2"]
_N_INFO = INFO.size


def termination_reason(status: int) -> str:
    """'' (running), 'structural_limit' or 'diverged' (non-finite state) from a status."""
    return STATUS[int(status)]


def status_code(reason: str) -> int:
    """The status code of a termination reason (inverse of :func:`termination_reason`)."""
    return {v: k for k, v in STATUS.items()}[reason]


@kernel
def valid_action(action):
    for a in action:
        if not (math.isfinite(a) and -1.0 <= a <= 1.0):
            return False
    return True


@kernel
def energy_terms(y, p, w_gust, info):
    """Energies [J/m], power into the NES [W/m] and w_g [m/s] at the end of a step."""
    info[_I.energy_wing], info[_I.energy_nes] = energies_one(y, p)
    info[_I.power_nes] = nes_power_one(y, p, w_gust)
    info[_I.gust_velocity] = w_gust


@kernel(inline=True)
def _device_registers(p, store, dev):
    """A lagged device's state as registers: (k_n2, C_y2, the store, its net, injected and
    absorbed work)."""
    return (p[_KN2], p[_CY2], store[0], dev[_D.actuator_work],
            dev[_D.actuator_work_injected], dev[_D.actuator_work_absorbed])


@kernel(inline=True)
def _device_stored(reg, p, store, dev):
    """The registers of :func:`_device_registers` written back."""
    p[_KN2], p[_CY2], store[0] = reg[0], reg[1], reg[2]
    dev[_D.actuator_work] = reg[3]
    dev[_D.actuator_work_injected] = reg[4]
    dev[_D.actuator_work_absorbed] = reg[5]


@kernel(inline=True)
def _lagged_move(reg, k_cmd, c_cmd, y2, const):
    """One RK4 step's move of a first-order device toward (k_cmd, c_cmd), paid
    (:func:`device.paid_stiffness`) and tallied: the registers after it."""
    decay = const[_C.actuator_decay]
    k, s, work, _ = device.paid_stiffness(reg[0], reg[2], k_cmd + (reg[0] - k_cmd) * decay,
                                          y2, const)
    c = c_cmd + (reg[1] - c_cmd) * decay
    net, injected, absorbed = device.tallied(reg[3], reg[4], reg[5], work)
    return (k, c, s, net, injected, absorbed)


@kernel(inline=True)
def _lagged_steps(first, state, q, reg, total, gust, const, k_cmd, c_cmd, with_ledger):
    """RK4 steps ``first`` … n_sub − 1 of a lagged interval (:func:`lagged_interval`), in
    registers. Returns (steps taken since the interval began, status, state, device
    registers, ledger sums)."""
    dt, n_sub = const[_C.dt], int(const[_C.substeps])
    bnd = bounds_tuple(const[_C.bounds:_C.bounds + 6])
    done, status = first, 0
    for j in range(first, n_sub):
        reg = _lagged_move(reg, k_cmd, c_cmd, state[2], const)
        w0, wm, w1 = gust_at_step(gust, j)
        state, status, step_work = rk4_step(state, with_nes_settings(q, reg[0], reg[1]), dt,
                                            w0, wm, w1, bnd)
        if status != 0:
            break
        if with_ledger:
            total = ledger_sum(total, step_work)
        done += 1
    return done, status, state, reg, total


@kernel
def lagged_interval(y, p, store, dev, ledger, gust, const, k_cmd, c_cmd, with_ledger):
    """One control interval of a device with a first-order response toward (k_cmd, c_cmd):
    at every RK4 step it moves by its decay and is paid (:func:`device.paid_stiffness`),
    then the state takes the step (its work added to ``ledger`` if ``with_ledger``).
    Returns (steps taken, status). The settings, the store and the device's work are kept
    in registers over the interval and written back at its end: the same operations in the
    same order as moving ``p`` at every step, without a parameter tuple reloaded from
    memory at each RK4 step (~20 % of a lagged interval). A kernel of its own (its argument
    types are always the workspace's), so the RK4 step compiles once, not once per
    action type of :func:`step_one`."""
    state = (y[0], y[1], y[2], y[3], y[4], y[5])
    total = (ledger[0], ledger[1], ledger[2]) if with_ledger else (0.0, 0.0, 0.0)
    done, status, state, reg, total = _lagged_steps(
        0, state, frozen(p), _device_registers(p, store, dev), total, gust, const, k_cmd,
        c_cmd, with_ledger)
    for m in range(6):
        y[m] = state[m]
    if with_ledger:
        ledger[0], ledger[1], ledger[2] = total
    _device_stored(reg, p, store, dev)
    return done, status


@kernel
def lagged_interval_pair(ya, pa, sa, da, la, ga, ca, ka, cca,
                         yb, pb, sb, db, lb, gb, cb, kb, ccb, with_ledger):
    """:func:`lagged_interval` of two devices and states (store ``s``, device work ``d``,
    ledger ``l``, gust ``g``, constants ``c``, command (``k``, ``cc``) of each), their RK4
    steps side by side (:func:`~nes_env.integrate.rk4_step_pair`): the same numbers as two
    calls. Both constants must give the same dt and RK4 steps. When one stops, the other
    goes on alone. Returns (steps taken, status) of each."""
    n_sub = int(ca[_C.substeps])
    dt = ca[_C.dt]
    bnd_a = bounds_tuple(ca[_C.bounds:_C.bounds + 6])
    bnd_b = bounds_tuple(cb[_C.bounds:_C.bounds + 6])
    xa = (ya[0], ya[1], ya[2], ya[3], ya[4], ya[5])
    xb = (yb[0], yb[1], yb[2], yb[3], yb[4], yb[5])
    qa, qb = frozen(pa), frozen(pb)
    ra, rb = _device_registers(pa, sa, da), _device_registers(pb, sb, db)
    ta = (la[0], la[1], la[2]) if with_ledger else (0.0, 0.0, 0.0)
    tb = (lb[0], lb[1], lb[2]) if with_ledger else (0.0, 0.0, 0.0)
    j, st_a, st_b = 0, 0, 0
    while j < n_sub:
        ra = _lagged_move(ra, ka, cca, xa[2], ca)
        rb = _lagged_move(rb, kb, ccb, xb[2], cb)
        xa, st_a, work_a, xb, st_b, work_b = rk4_step_pair(
            xa, with_nes_settings(qa, ra[0], ra[1]), gust_at_step(ga, j), bnd_a,
            xb, with_nes_settings(qb, rb[0], rb[1]), gust_at_step(gb, j), bnd_b, dt)
        if with_ledger:
            ta, tb = pair_tallies(ta, st_a, work_a, tb, st_b, work_b)
        if st_a != 0 or st_b != 0:
            break
        j += 1
    done_a = pair_steps_taken(j, st_a, n_sub)
    done_b = pair_steps_taken(j, st_b, n_sub)
    if st_a == 0 and done_a < n_sub:  # b stopped: a goes on alone
        done_a, st_a, xa, ra, ta = _lagged_steps(done_a, xa, qa, ra, ta, ga, ca, ka, cca,
                                                 with_ledger)
    elif st_b == 0 and done_b < n_sub:
        done_b, st_b, xb, rb, tb = _lagged_steps(done_b, xb, qb, rb, tb, gb, cb, kb, ccb,
                                                 with_ledger)
    for m in range(6):
        ya[m] = xa[m]
        yb[m] = xb[m]
    if with_ledger:
        la[0], la[1], la[2] = ta
        lb[0], lb[1], lb[2] = tb
    _device_stored(ra, pa, sa, da)
    _device_stored(rb, pb, sb, db)
    return done_a, st_a, done_b, st_b


@kernel(inline=True)
def _interval_begin(ws, action, const):
    """The start of a control interval (:func:`control_interval`): the step's device work
    and ledger zeroed, the action written into the device's command. Returns (the
    command's change, the physical (k_n2, C_y2) commanded, whether the device moves during
    the interval: a first-order response not yet at its command)."""
    p, cmd = ws[_P0:_P0 + N_PARAMS], ws[_M0:_M0 + 2]
    info = ws[_W.info:_W.info + _N_INFO]
    ledger = info[_LEDGER0:_LEDGER0 + 3]
    for k in range(3):
        ledger[k] = 0.0
    info[_D0:_D1] = 0.0
    change = device.command(cmd, action, const)
    k_cmd, c_cmd = device.targets(p, cmd, const)
    lagged = const[_C.actuator_decay] != 0.0 and not (k_cmd == p[_KN2] and c_cmd == p[_CY2])
    return change, k_cmd, c_cmd, lagged


@kernel(inline=True)
def _jumped(ws, const, k_cmd, c_cmd):
    """An interval's device without a lag: at its command at once (paid for) if it has no
    response time, else already there (a passive NES, a settled device: each RK4 step's
    move would change nothing and cost nothing). Returns whether it reached the command
    exactly (:func:`~nes_env.tasks.device.settle`)."""
    if const[_C.actuator_decay] != 0.0:
        return False
    return device.move(ws[_P0:_P0 + N_PARAMS], ws[_W.store:_W.store + 1], k_cmd, c_cmd,
                       ws[_Y0 + 2], const, ws[_W.info + _D0:_W.info + _D1])


@kernel(inline=True)
def _ledger_of(ws, with_ledger):
    """The info block's energy ledger of a workspace (empty if not ``with_ledger``)."""
    ledger = ws[_W.info + _LEDGER0:_W.info + _LEDGER0 + 3]
    return ledger if with_ledger else ledger[:0]


@kernel(inline=True)
def _interval_rest(ws, const, gust, with_ledger, k_cmd, c_cmd, lagged):
    """The rest of a control interval after :func:`_interval_begin`: the device moved and
    the interval integrated, the settings settled. Returns (RK4 steps taken, status)."""
    y, p = ws[_Y0:_Y0 + 6], ws[_P0:_P0 + N_PARAMS]
    store = ws[_W.store:_W.store + 1]
    dev = ws[_W.info + _D0:_W.info + _D1]
    ledger = _ledger_of(ws, with_ledger)
    if lagged:  # first-order response: the device moves, and is paid, at every RK4 step
        at_command = False
        done, status = lagged_interval(y, p, store, dev, ledger, gust, const, k_cmd, c_cmd,
                                       with_ledger)
    else:  # the interval is one kernel call (settings read back as after a lagged move)
        at_command = _jumped(ws, const, k_cmd, c_cmd)
        no_record = y[:0].reshape((0, 6))  # an empty view: no allocation every step
        done, status = rk4_advance(y, p, const[_C.dt], int(const[_C.substeps]), gust,
                                   const[_C.bounds:_C.bounds + 6], no_record, 0, ledger)
    device.settle(p, ws[_S0:_S0 + 2], ws[_M0:_M0 + 2], at_command, const)
    return done, status


@kernel
def control_interval(ws, action, const, gust, with_ledger):
    """The action written into the device's command, the device moved and the control
    interval integrated, in place on the workspace: the dynamics of :func:`step_one`.
    The device's work entries of the info block are this step's; the energy ledger too if
    ``with_ledger``. Returns (the command's change, RK4 steps taken, status)."""
    change, k_cmd, c_cmd, lagged = _interval_begin(ws, action, const)
    done, status = _interval_rest(ws, const, gust, with_ledger, k_cmd, c_cmd, lagged)
    return change, done, status


@kernel(inline=True)
def _lagged_rest_pair(wa, ca, ga, ka, cca, wb, cb, gb, kb, ccb, with_ledger):
    """:func:`_interval_rest` of two workspaces whose devices both move during the
    interval (:func:`lagged_interval_pair`). Returns (steps taken, status) of each."""
    done_a, st_a, done_b, st_b = lagged_interval_pair(
        wa[_Y0:_Y0 + 6], wa[_P0:_P0 + N_PARAMS], wa[_W.store:_W.store + 1],
        wa[_W.info + _D0:_W.info + _D1], _ledger_of(wa, with_ledger), ga, ca, ka, cca,
        wb[_Y0:_Y0 + 6], wb[_P0:_P0 + N_PARAMS], wb[_W.store:_W.store + 1],
        wb[_W.info + _D0:_W.info + _D1], _ledger_of(wb, with_ledger), gb, cb, kb, ccb,
        with_ledger)
    device.settle(wa[_P0:_P0 + N_PARAMS], wa[_S0:_S0 + 2], wa[_M0:_M0 + 2], False, ca)
    device.settle(wb[_P0:_P0 + N_PARAMS], wb[_S0:_S0 + 2], wb[_M0:_M0 + 2], False, cb)
    return done_a, st_a, done_b, st_b


@kernel(inline=True)
def _still_rest_pair(wa, ca, ga, ka, cca, wb, cb, gb, kb, ccb, with_ledger):
    """:func:`_interval_rest` of two workspaces whose devices do not move during the
    interval (:func:`~nes_env.integrate.rk4_advance_pair`). Returns (steps taken,
    status) of each."""
    at_a = _jumped(wa, ca, ka, cca)
    at_b = _jumped(wb, cb, kb, ccb)
    done_a, st_a, done_b, st_b = rk4_advance_pair(
        wa[_Y0:_Y0 + 6], wa[_P0:_P0 + N_PARAMS], ga, ca[_C.bounds:_C.bounds + 6],
        _ledger_of(wa, with_ledger), wb[_Y0:_Y0 + 6], wb[_P0:_P0 + N_PARAMS], gb,
        cb[_C.bounds:_C.bounds + 6], _ledger_of(wb, with_ledger), ca[_C.dt],
        int(ca[_C.substeps]))
    device.settle(wa[_P0:_P0 + N_PARAMS], wa[_S0:_S0 + 2], wa[_M0:_M0 + 2], at_a, ca)
    device.settle(wb[_P0:_P0 + N_PARAMS], wb[_S0:_S0 + 2], wb[_M0:_M0 + 2], at_b, cb)
    return done_a, st_a, done_b, st_b


@kernel
def control_interval_pair(wa, ca, ga, action_a, wb, cb, gb, action_b, with_ledger):
    """:func:`control_interval` of two workspaces (constants ``ca``, ``cb``, gust samples
    ``ga``, ``gb``, actions ``action_a``, ``action_b``), integrated side by side where
    both share dt and RK4 steps and their devices either both move during the interval
    (:func:`lagged_interval_pair`) or neither does (:func:`~nes_env.integrate.
    rk4_advance_pair`, 1.1–1.4x faster); else one after the other. The same numbers as
    two calls. (The lagged pair measured 1.0–1.2x against one at a time on a quiet
    host, 0.98–1.02x on a contended one: docs/benchmarks.md.) Returns (change, steps
    taken, status) of each."""
    change_a, ka, cca, lag_a = _interval_begin(wa, action_a, ca)
    change_b, kb, ccb, lag_b = _interval_begin(wb, action_b, cb)
    if lag_a != lag_b or ca[_C.dt] != cb[_C.dt] or ca[_C.substeps] != cb[_C.substeps]:
        done_a, st_a = _interval_rest(wa, ca, ga, with_ledger, ka, cca, lag_a)
        done_b, st_b = _interval_rest(wb, cb, gb, with_ledger, kb, ccb, lag_b)
    elif lag_a:
        done_a, st_a, done_b, st_b = _lagged_rest_pair(wa, ca, ga, ka, cca, wb, cb, gb, kb,
                                                       ccb, with_ledger)
    else:
        done_a, st_a, done_b, st_b = _still_rest_pair(wa, ca, ga, ka, cca, wb, cb, gb, kb,
                                                      ccb, with_ledger)
    return change_a, done_a, st_a, change_b, done_b, st_b


@kernel
def step_one(ws, action, steps_done, const, gust, obs):
    """One control step of one env on its workspace, in place (``steps_done`` counts this
    step; ``gust``: empty or the step's 2 n_sub + 1 half-step samples of w_g), its
    observation into ``obs``. Returns (reward, status)."""
    reward, status, w_end = step_recorded(ws, action, steps_done, const, gust)
    _observed(ws, w_end, const, obs)
    return reward, status


@kernel(inline=True)
def _observed(ws, w_end, const, obs):
    """The observation of a workspace after its step (w_g = ``w_end`` where the state
    stopped) into ``obs``."""
    observe(ws[_Y0:_Y0 + 6], ws[_P0:_P0 + N_PARAMS], ws[_S0:_S0 + 2], ws[_W.store],
            ws[_W.speed_ratio], w_end, const, obs)


@kernel
def step_recorded(ws, action, steps_done, const, gust):
    """:func:`step_one` without the observation: the state, the device and every info
    value of the step, bit for bit — what a passive episode keeps (:func:`run_held`), no
    agent reading it. Returns (reward, status, w_g [m/s] where the state stopped)."""
    change, done, status = control_interval(ws, action, const, gust, True)
    reward, w_end = _recorded(ws, change, done, status, steps_done, const, gust)
    return reward, status, w_end


@kernel(inline=True)
def _recorded(ws, change, done, status, steps_done, const, gust):
    """The end of :func:`step_recorded` after its control interval: the device's report,
    the reward terms and the energy terms into the info block. Returns (reward, w_g [m/s]
    where the state stopped)."""
    y, p = ws[_Y0:_Y0 + 6], ws[_P0:_P0 + N_PARAMS]
    info = ws[_W.info:_W.info + _N_INFO]
    dev = info[_D0:_D1]
    device.report(p, ws[_W.store:_W.store + 1], dev)
    w_end = gust[2 * done] if gust.shape[0] > 0 else 0.0  # w_g where the state stopped
    reward = reward_terms(y, change, dev[_I.actuator_work_injected - _D0], status != 0,
                          steps_done, const, info[_R0:_R1])
    energy_terms(y, p, w_end, info)
    return reward, w_end


@kernel
def step_recorded_pair(wa, ca, ga, action_a, steps_a, wb, cb, gb, action_b, steps_b):
    """:func:`step_recorded` of two workspaces (each with its constants, gust samples,
    action and step count), their intervals side by side (:func:`control_interval_pair`).
    Returns (reward, status, w_g where the state stopped) of each."""
    change_a, done_a, st_a, change_b, done_b, st_b = control_interval_pair(
        wa, ca, ga, action_a, wb, cb, gb, action_b, True)
    reward_a, w_a = _recorded(wa, change_a, done_a, st_a, steps_a, ca, ga)
    reward_b, w_b = _recorded(wb, change_b, done_b, st_b, steps_b, cb, gb)
    return reward_a, st_a, w_a, reward_b, st_b, w_b


@kernel
def step_one_pair(wa, ca, ga, action_a, steps_a, obs_a, wb, cb, gb, action_b, steps_b,
                  obs_b):
    """:func:`step_one` of two workspaces, their intervals side by side
    (:func:`step_recorded_pair`): the same numbers as two calls. Returns (reward, status)
    of each."""
    reward_a, st_a, w_a, reward_b, st_b, w_b = step_recorded_pair(
        wa, ca, ga, action_a, steps_a, wb, cb, gb, action_b, steps_b)
    _observed(wa, w_a, ca, obs_a)
    _observed(wb, w_b, cb, obs_b)
    return reward_a, st_a, reward_b, st_b


@kernel
def step_reward(ws, action, steps_done, const, gust):
    """:func:`step_one`'s reward and status, and its workspace's state, device and store
    after the step, bit for bit, without what a planner's prediction does not read: the
    observation, the energy terms, the ledger and the device's report (those info entries
    are left as they were): ~6 % less work a lagged step (docs/benchmarks.md)."""
    change, _, status = control_interval(ws, action, const, gust, False)
    return _reward_of(ws, change, status, steps_done, const), status


@kernel
def step_reward_pair(wa, ca, ga, action_a, steps_a, wb, cb, gb, action_b, steps_b):
    """:func:`step_reward` of two workspaces, their intervals side by side
    (:func:`control_interval_pair`): the same numbers as two calls. Returns (reward,
    status) of each."""
    change_a, _, st_a, change_b, _, st_b = control_interval_pair(
        wa, ca, ga, action_a, wb, cb, gb, action_b, False)
    return (_reward_of(wa, change_a, st_a, steps_a, ca), st_a,
            _reward_of(wb, change_b, st_b, steps_b, cb), st_b)


@kernel(inline=True)
def _reward_of(ws, change, status, steps_done, const):
    """A step's reward (its terms into the info block) after its control interval."""
    info = ws[_W.info:_W.info + _N_INFO]
    return reward_terms(ws[_Y0:_Y0 + 6], change, info[_I.actuator_work_injected],
                        status != 0, steps_done, const, info[_R0:_R1])


@kernel
def env_start(ws, w_gust, const, obs):
    """Observation and info of an episode's first state (reward terms and flows zero)."""
    start_recorded(ws, w_gust)
    observe(ws[_Y0:_Y0 + 6], ws[_P0:_P0 + N_PARAMS], ws[_S0:_S0 + 2], ws[_W.store],
            ws[_W.speed_ratio], w_gust, const, obs)


@kernel
def start_recorded(ws, w_gust):
    """:func:`env_start` without the observation: the first state's info values."""
    y, p = ws[_Y0:_Y0 + 6], ws[_P0:_P0 + N_PARAMS]
    info = ws[_W.info:_W.info + _N_INFO]
    info[:] = 0.0
    device.report(p, ws[_W.store:_W.store + 1], info[_D0:_D1])
    energy_terms(y, p, w_gust, info)


@kernel
def env_step(ws, action, steps_done, const, gust, obs):
    """:func:`step_one`; status INVALID_ACTION (nothing changed) if the action is
    non-finite or outside [-1, 1]."""
    if not valid_action(action):
        return 0.0, INVALID_ACTION
    return step_one(ws, action, steps_done, const, gust, obs)


@kernel
def env_step_sensed(ws, action, steps_done, const, gust, obs):
    """:func:`env_step` of the single env, then its sensors' noise and delay on the
    observation (:func:`~nes_env.tasks.sensing.sense_row`, row 0), one compiled call a
    step: ``ws`` is the workspace followed by the env's packed sensor model
    (``SensorModel(..., within=ws[WORKSPACE.size:])``). Returns (reward, status, noise
    draws used of the block), the caller refilling the block when it is used up."""
    reward, status = env_step(ws, action, steps_done, const, gust, obs)
    chain, rows = packed_sensors(ws[_SENSORS:])
    if status != INVALID_ACTION:
        sense_row(0, obs, chain, rows)
    return reward, status, draws_used(rows, 0)


@kernel(parallel=True)
def env_step_batch(WS, actions, steps_done, const, gusts, obs, rewards, status, stepping):
    """:func:`env_step` over every row with ``stepping[i]`` in parallel, its step count
    ``steps_done[i]`` counting the step; a row not stepping gets status 0. Nothing moves
    if any of their actions is invalid (returns False)."""
    for i in range(WS.shape[0]):
        if stepping[i] and not valid_action(actions[i]):
            return False
    n = WS.shape[0]
    for m in prange((n + 1) // 2):
        i, j = 2 * m, 2 * m + 1
        if j < n and stepping[i] and stepping[j]:
            steps_done[i] += 1
            steps_done[j] += 1
            rewards[i], status[i], rewards[j], status[j] = step_one_pair(
                WS[i], const, gusts[i], actions[i], steps_done[i], obs[i],
                WS[j], const, gusts[j], actions[j], steps_done[j], obs[j])
        else:
            _batch_row(WS, actions, steps_done, const, gusts, obs, rewards, status,
                       stepping, i)
            if j < n:
                _batch_row(WS, actions, steps_done, const, gusts, obs, rewards, status,
                           stepping, j)
    return True


@kernel(inline=True)
def _batch_row(WS, actions, steps_done, const, gusts, obs, rewards, status, stepping, i):
    """Row ``i`` of :func:`env_step_batch` alone."""
    if stepping[i]:
        steps_done[i] += 1
        rewards[i], status[i] = step_one(WS[i], actions[i], steps_done[i], const, gusts[i],
                                         obs[i])
    else:
        status[i] = 0


@kernel(inline=True)
def control_step_gust(gust_row, t, const):
    """The half-step gust samples of control step ``t`` (from 1) from a row of a whole
    episode's (2 n_sub n_steps + 1, or none: none)."""
    if gust_row.shape[0] == 0:
        return gust_row[:0]
    per_step = 2 * int(const[_C.substeps])
    return gust_row[(t - 1) * per_step:t * per_step + 1]


@kernel
def _held_step(ws, const, gust_row, t, first, no_action):
    """Control step ``t`` of a held episode alone (``no_action``: an empty action):
    (reward, status). ``first != 0`` ends the episode at its first step without moving
    (the reset gust already broke it)."""
    if first != 0:
        info = ws[_W.info:_W.info + _N_INFO]
        return reward_terms(ws[_Y0:_Y0 + 6], 0.0, 0.0, True, 1, const, info[_R0:_R1]), first
    reward, status, _ = step_recorded(ws, no_action, t, const,
                                      control_step_gust(gust_row, t, const))
    return reward, status


@kernel(inline=True)
def _held_record(ws, t, states, infos):
    """The state and info values after control step ``t`` (0: the start) into a row,
    entry by entry: an array copied into a slice brings numba's shape-mismatch error path
    (its message built from strings), which an inlined caller would inline too
    (compiled.py)."""
    for j in range(6):
        states[t, j] = ws[_Y0 + j]
    for j in range(_N_INFO):
        infos[t, j] = ws[_W.info + j]


@kernel(inline=True)
def _held_after(ws, t, status, n, total, t_end, states, infos, rewards):
    """A row after its control step ``t`` of ``n`` ended with ``status``: its reward added
    to ``total`` in step order, its state and info recorded. Returns (the sum, the last
    step (``t_end`` until it ends), whether it flies on)."""
    total += rewards[t - 1]
    _held_record(ws, t, states, infos)
    if status != 0:
        t_end = t
    return total, t_end, status == 0 and t < n


@kernel(inline=True)
def _held_tail(t_end, states, infos, rewards):
    """A row's entries after its last step ``t_end``: the last state, zero info and
    reward (the state entry by entry, as in :func:`_held_record`)."""
    for r in range(t_end + 1, states.shape[0]):
        for j in range(states.shape[1]):
            states[r, j] = states[t_end, j]
        infos[r] = 0.0
    rewards[t_end:] = 0.0


@kernel
def _fly_held(ws, const, gust_row, n, first, states, infos, rewards):
    """One row of :func:`run_held`, every entry of its ``states``, ``infos`` and
    ``rewards`` rows written (after the end: the last state, zero info and reward).
    Returns (the rewards' sum in step order, the final status, the steps taken)."""
    _held_record(ws, 0, states, infos)
    t_end, st, total = n, 0, 0.0
    no_action = np.empty(0)
    for t in range(1, n + 1):
        rewards[t - 1], st = _held_step(ws, const, gust_row, t, first, no_action)
        total, t_end, on = _held_after(ws, t, st, n, total, t_end, states, infos, rewards)
        if not on:
            break
    _held_tail(t_end, states, infos, rewards)
    return total, st, t_end


@kernel
def _fly_held_pair(wa, ca, ga, na, fa, states_a, infos_a, rewards_a,
                   wb, cb, gb, nb, fb, states_b, infos_b, rewards_b):
    """Two rows of :func:`run_held` at once: each control step both still fly is
    :func:`step_recorded_pair` (their intervals side by side), the rest
    :func:`_held_step` alone. The same entries as two :func:`_fly_held`. Returns (sum,
    status, steps taken) of each."""
    _held_record(wa, 0, states_a, infos_a)
    _held_record(wb, 0, states_b, infos_b)
    end_a, st_a, total_a = na, 0, 0.0
    end_b, st_b, total_b = nb, 0, 0.0
    on_a, on_b = na > 0, nb > 0
    no_action = np.empty(0)
    t = 0
    while on_a or on_b:
        t += 1
        if on_a and on_b and fa == 0 and fb == 0:
            rewards_a[t - 1], st_a, _, rewards_b[t - 1], st_b, _ = step_recorded_pair(
                wa, ca, control_step_gust(ga, t, ca), no_action, t, wb, cb,
                control_step_gust(gb, t, cb), no_action, t)
        else:
            if on_a:
                rewards_a[t - 1], st_a = _held_step(wa, ca, ga, t, fa, no_action)
            if on_b:
                rewards_b[t - 1], st_b = _held_step(wb, cb, gb, t, fb, no_action)
        if on_a:
            total_a, end_a, on_a = _held_after(wa, t, st_a, na, total_a, end_a, states_a,
                                               infos_a, rewards_a)
        if on_b:
            total_b, end_b, on_b = _held_after(wb, t, st_b, nb, total_b, end_b, states_b,
                                               infos_b, rewards_b)
    _held_tail(end_a, states_a, infos_a, rewards_a)
    _held_tail(end_b, states_b, infos_b, rewards_b)
    return total_a, st_a, end_a, total_b, st_b, end_b


@kernel(parallel=True)
def run_held(WS, consts, gusts, n_steps, first_status, states, infos, rewards, returns,
             status, steps, order, threads, claimed):
    """Whole episodes with every setting held (no action), row by row in parallel.

    Row i runs up to ``n_steps[i]`` control steps from workspace ``WS[i]`` with constants
    ``consts[i]`` and half-step gust samples ``gusts[i]`` (2 n_sub n_steps + 1, or none);
    ``first_status[i] != 0`` ends the episode at its first step without moving (the reset
    gust already broke the wing). Records ``states[i, t]`` and ``infos[i, t]`` (t = 0: the
    start), ``rewards[i, t − 1]``, their sum in step order ``returns[i]``, the final
    ``status[i]`` and the steps taken ``steps[i]``; rows after the end repeat the last state
    (zero info and reward), so the arrays need no zeros before. No observation is made:
    the control step is :func:`step_recorded`. ``threads`` workers take the rows in the
    order ``order``, each the next two left when it is free
    (:func:`~nes_env.threads.claim` on ``claimed``, int64 (1,), zero before): episodes
    end at uneven times, so a block dealt to each thread in advance leaves one waiting for
    the other. A worker flies its two rows side by side (:func:`_fly_held_pair`: the same
    numbers as each alone, 1.1–1.4x faster on the RK4 steps). (The counter comes from the
    caller: numba takes one made here for the zeros it was made with.)
    """
    n = order.shape[0]
    for _ in prange(threads):
        while True:
            k = claim(claimed)
            if k >= n:
                break
            i = order[k]
            m = claim(claimed)
            if m >= n:
                returns[i], status[i], steps[i] = _fly_held(
                    WS[i], consts[i], gusts[i], n_steps[i], first_status[i], states[i],
                    infos[i], rewards[i])
                break
            j = order[m]
            (returns[i], status[i], steps[i], returns[j], status[j],
             steps[j]) = _fly_held_pair(
                WS[i], consts[i], gusts[i], n_steps[i], first_status[i], states[i], infos[i],
                rewards[i], WS[j], consts[j], gusts[j], n_steps[j], first_status[j],
                states[j], infos[j], rewards[j])
