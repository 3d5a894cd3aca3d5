"""The single environment ``fvvha_gym/ValveLift-v3`` (and its variants and earlier versions)."""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _config, _core
from ._errors import invalid_input

#: Keys of ``info["cycle"]`` (SI units, delays in deg CA, late closing in ms
#: and deg CA; None where not measurable: a delay of a cycle whose lift never
#: crossed half the reference's maximum, a late closing of a cycle whose
#: reference did not close).
CYCLE_METRIC_NAMES: tuple[str, ...] = tuple(_core.CYCLE_METRIC_NAMES)
#: Of those, the metrics that a cycle may not have measured.
OPTIONAL_CYCLE_METRICS = ("opening_delay_deg", "closing_delay_deg", "delay_deg", "late_closing_ms", "late_closing_deg")

#: Why an episode terminated, as ``info["termination_reason"]`` gives it (a
#: ``str`` enum: its members equal their names).
TerminationReason = StrEnum("TerminationReason", {name.upper(): name for name in _core.TERMINATION_REASONS})  # type: ignore[misc]
#: The names of :class:`TerminationReason`.
TERMINATION_REASONS: tuple[str, ...] = tuple(_core.TERMINATION_REASONS)
#: The step's info values, in the core's order: the reward terms, the
#: landing cost, then the true lift and reference [m], the applied command
#: and the true spool position [valve units].
STEP_INFO_KEYS: tuple[str, ...] = tuple(_core.VALUE_ROWS[1:])


def as_actions(action: Any, num_envs: int, action_dim: int, *, batched: bool) -> np.ndarray:
    """An action (or batch of actions) -> a float64 array (num_envs, action_dim).

    Lists and float64 arrays are accepted; non-numeric and wrongly shaped
    actions raise, naming the problem (the core refuses non-finite entries).
    """
    try:
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":
            raise TypeError(f"dtype {raw.dtype}")
        array = raw.astype(np.float64)
    except (TypeError, ValueError) as error:
        raise TypeError(f"action must be numeric, got {type(action).__name__}: {error}") from None
    expected = (num_envs, action_dim) if batched else (action_dim,)
    if array.shape != expected:
        raise invalid_input(f"action has shape {array.shape}, expected {expected}", field="action", value=array.shape, allowed=f"shape {expected}")
    return array.reshape(num_envs, action_dim)


def make_spaces(batch: Any) -> tuple[spaces.Box, spaces.Box]:
    bound = float(_core.OBS_BOUND)
    observation = spaces.Box(-bound, bound, shape=(batch.obs_dim,), dtype=np.float32)
    action = spaces.Box(-1.0, 1.0, shape=(batch.action_dim,), dtype=np.float32)
    return observation, action


def check_options(options: Mapping[str, Any] | None) -> None:
    if options:
        raise invalid_input(f"reset: unknown options {sorted(options)}; this environment takes none", field="options", value=sorted(options), allowed="no options")


class ValveLiftEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    Lift tracking of the camless engine valve of the fully variable valve
    hydraulic actuator (FVVHA): oil from a proportional valve opens the valve
    against its spring, following a lift profile per engine cycle (paper
    Fig. 2). An analytic baseline controller (by default the paper's
    backstepping controller with phase-delay compensation and integral flow
    error, "BIF") runs every 20 us control tick inside the Rust core; the
    agent acts on top of it every ``decimation`` ticks, by a valve-command
    residual, by factors on the backstepping gains, or both.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``; entries outside [-1, 1] are clipped.

    | Mode | n | Entries |
    |---|---|---|
    | ``"residual"`` | 1 | valve-command residual, times ``residual_scale`` [valve units, range +-10], added to the baseline's command and clipped to the valve range |
    | ``"gains"`` | 4 | log-scaled factors ``gain_range ** a`` on k_1, k_2 (k_2s1, k_2s2), k_vs (k_vs1, k_vs2) and k_vc of the baseline's gains (``gains``: matched to the valve in ``-v1``, the paper's Tables 3 / 4 in ``-v0``); 0 = those gains |
    | ``"residual+gains"`` | 5 | the residual, then the four gain factors |

    ## Observation Space

    ``Box(-10, 10, (n,), float32)``: every entry is divided by its scale and
    clipped to +-10. Measured values are sensor readings (with the
    configured noise) at the start of the last control tick. ``n`` is 16
    with ``observation="readings"`` (``-v0`` to ``-v2``) and 25 with
    ``"extended"`` (``-v3``), 4 more in gain modes; the names are
    ``env.unwrapped.observation_names``.

    | Index | Observation | Unit / scale |
    |---|---|---|
    | 0 | lift error: measured lift - reference | mm |
    | 1 | measured lift | / 10 mm |
    | 2 | reference lift x_1d now | / 10 mm |
    | 3-5 | reference lift 0.2, 0.5 and 1 ms ahead | / 10 mm |
    | 6 | reference velocity | / 2 m/s |
    | 7-9 | measured pressures P_B, P_C, P_D | / 10 MPa |
    | 10 | measured spool position | / 10 valve units |
    | 11 | the baseline controller's own command | / 10 valve units |
    | 12-13 | crank phase in the engine cycle: sin, cos (720 deg CA = one turn) | - |
    | 14 | engine speed | / 1200 r/min |
    | 15 | target (maximum) lift of the cycle | / 10 mm |
    | 16 | ``extended`` only: ``estimated_lift``, the controller's lift estimate x1^ (the backstepping observer's) | / 10 mm |
    | 17 | ``estimated_velocity``: its velocity estimate x2^ | / 2 m/s |
    | 18-19 | ``estimated_p_b``, ``estimated_p_d``: its estimates of P_B, P_D (the ``model`` estimator's; the readings with ``"measured"``) | / 10 MPa |
    | 20 | ``reference_closed_time``: time since the cycle's reference returned to 0 (0 before it has) | / 10 ms |
    | 21-24 | ``previous_error``, ``previous_error_5deg``, ``previous_error_10deg``, ``previous_error_20deg``: the previous cycle's measured lift error at this crank angle and 5, 10, 20 deg CA ahead (its mean over each 1-deg bin; 0 in an episode's first cycle) | mm |
    | last 4 | gain modes only: the held gain actions (log factors / log gain_range) | - |

    ## Rewards

    ``reward = tracking + effort + landing + closing + failure_penalty``,
    each term in ``info``: ``tracking = -w_tracking * mean over the step's
    ticks of (lift - x_1d)^2`` in mm^2 against the *true* lift and reference;
    ``effort = -w_effort * a_residual^2``; ``landing = -w_landing * v^2`` for
    each landing on the seat at speed v [m/s]; ``closing = -w_closing *``
    the step's ms with the valve off its seat (lift above 20 um) after the
    reference returned to 0; ``failure_penalty = -w_failure_penalty`` on the
    step that ends in a numerical failure (a term that overflowed is 0
    there), else 0. Default weights 1, 0.01, 1, 0 and
    ``DEFAULT_FAILURE_PENALTY`` (1000); ``-v3`` weighs a landing
    ``LANDING_WEIGHT_V3`` (100) per (m/s)^2 and a ms off the seat after
    closing ``CLOSING_WEIGHT_V3`` (5, 1 per step): an endless hover then
    costs more than BIF's hardest landing (0.45 m/s, 20) even at a discount
    of 0.98 per step (50). Every reward and term is finite in float32. ``reward_weights``
    given to ``gymnasium.make`` replaces the id's whole table (Gymnasium
    merges arguments one level deep): to change one weight of ``-v3``, pass
    ``{**fvvha_gym.VARIANTS[env_id]["reward_weights"], "closing": 2.0}``.

    With ``tracking_normalization="cycle"`` the tracking term of a step is
    scaled by 0.1 s / (its engine cycle's period), so that every cycle
    counts alike: a cycle's terms sum to its mean squared error times the
    500 steps of a 1200 r/min cycle, at 120 r/min as at 1200 (per step, the
    default, a 120 r/min cycle weighs ten times a 1200 r/min one).

    ## Cost

    ``info["cost"]``, not part of the reward, follows the Safety-Gymnasium
    convention of a per-step constraint cost, >= 0: the sum of its parts,
    each also in ``info``. ``cost_landing``: for each landing on the seat in
    the step, the landing speed's excess over ``landing_speed_limit``
    (default 0.3 m/s, a soft landing for a valve train) in m/s, else 0.
    ``cost_late_closing``: ``late_closing_cost_weight`` (default 0;
    ``-v3``: ``LATE_CLOSING_COST_WEIGHT_V3``, 0.01) times the crank angle
    [deg CA] the valve spent off its seat in the step beyond
    ``late_closing_limit_deg`` after the reference closed, so that hovering
    above the seat to land softly costs: on ``-v3``, 10 deg CA of late
    closing cost as much as 0.1 m/s of landing excess. A constrained agent
    keeps its expected sum below a budget (BIF's own is 1.0 per cycle on
    ``ValveLiftRandomized-v3``, mostly late closing).

    ## Starting State

    Valve closed and at rest, chambers at the low pressure, controller reset.
    ``reset(seed=...)`` seeds the scenario draw, the domain randomization of
    the true plant and the sensor noise; the controller keeps the nominal
    parameters.

    ## Episode End

    Truncation after ``cycles`` engine cycles (and by the registered
    ``max_episode_steps``, which is exactly that length for the registered
    arguments: with a smaller ``decimation``, more ``cycles`` or a slower
    engine, pass ``max_episode_steps=fvvha_gym.episode_steps(**kwargs)`` to
    ``gymnasium.make`` as well). Termination when |lift - x_1d| exceeds
    ``max_lift_error_mm`` or the simulation reports a numerical failure;
    ``info["termination_reason"]`` says which (``"lift_error"`` or
    ``"numerical_failure"``, with ``info["failure"]``) and the observation
    stays finite.

    ## Info

    Every step: ``tracking``, ``effort``, ``landing``, ``closing``, ``failure_penalty`` (reward terms),
    ``cost`` and its parts ``cost_landing`` and ``cost_late_closing``, ``lift`` and ``reference`` [m], ``command``
    and the true ``spool`` position [valve units]. When an engine
    cycle completes: ``info["cycle"]`` with the plant crate's per-cycle
    metrics (``max_abs_error``, ``rms_error`` [m], ``seating_velocity``
    [m/s], ``delay_deg`` [deg CA], ``late_closing_ms``: how long the valve
    stayed off its seat, lift above 20 um, after the reference closed, ...);
    a metric the cycle could not measure is None.

    ## Arguments

    | Argument | Type | Default | Meaning |
    |---|---|---|---|
    | ``action_mode`` | str | ``"residual"`` | ``"residual"``, ``"gains"`` or ``"residual+gains"`` |
    | ``baseline`` | str | ``"bif"`` | ``"bif"``, ``"nobif"``, ``"pid"``, ``"bif+ilc"`` (BIF with iterative learning control, learning from cycle to cycle within an episode) or ``"none"`` (pure RL) |
    | ``valve`` | str | ``"default"`` | shipped valve file under the parameters: ``"default"`` (0.3 ms dead time, 200 Hz spool), ``"ideal"`` (none, 40 kHz), ``"slow"`` (0.5 ms, 150 Hz), ``"fast"`` (0.2 ms, 300 Hz) |
    | ``gains`` | str or path | ``"matched"`` | gains of the analytic controllers: ``"matched"`` (tuned for ``valve`` on ideal sensors; other parameter changes are not retuned), ``"noise-matched"`` (tuned for ``valve`` under the ``"default"`` sensors with the ``"model"`` estimator and the seat logic), ``"printed"`` (paper Tables 3-4 and PID), or a gain file (TOML, as written by the ``tune_gains`` example) |
    | ``decimation`` | int | 10 | control ticks (20 us) per agent step; the action is held |
    | ``residual_scale`` | float | 1.0 | valve units of a residual action of 1 |
    | ``gain_range`` | float | 2.0 | gain factors span [1/gain_range, gain_range] |
    | ``scenario`` | str or list | ``"steady"`` | ``"steady"``, ``"random"`` (120-1200 r/min, 5-12 mm, 220-300 deg CA per episode), ``"transient-lift"`` (paper case 3), ``"transient-speed"`` (case 4), or a list of cycles ``{"rpm", "lift_mm", "duration_deg"?, "open_angle_deg"?, "ramp_deg"?}`` |
    | ``engine_speed_rpm`` | float | 1200.0 | r/min of the steady scenario |
    | ``lift_mm`` | float | 12.0 | mm, maximum lift of the steady scenario |
    | ``cycles`` | int or None | None | engine cycles per episode (None: 2, or the whole transient/listed schedule) |
    | ``randomize`` | mapping | None | true-plant factor ranges per parameter, e.g. ``{"m": (0.8, 1.2)}``; see ``DEFAULT_RANDOMIZATION`` |
    | ``nominal_share`` | float | 0.0 | share of episodes, in [0, 1], that keep the nominal true plant (no ``randomize`` factor drawn); which ones follows from the seed |
    | ``sensor_noise`` | str, path or mapping | None | None or ``"ideal"``: ideal sensors; ``"default"``: the realistic sensors (lift 5 um, pressures 5 kPa, spool 0.01 units of noise, 16-bit quantization); a sensor file (TOML); or per channel (lift, p_b, p_c, p_d, spool) a noise std in SI units or ``{"noise_std", "quantum"}`` |
    | ``estimator`` | str or mapping | ``"measured"`` | what the analytic controllers read: ``"measured"`` (the readings), ``"lowpass"`` (a first-order filter per channel), ``"model"`` (P_B, P_D from the nominal chamber model corrected by the readings), or ``{"kind", "cutoff_hz", "pressure_correction"}`` |
    | ``seat_logic`` | bool | False | BIF's and noBIF's seat logic: after the reference closed, drain chamber C until the valve is seated (armed by a touchdown or 1 ms of creep) |
    | ``ilc_law`` | str or mapping | ``"p-type"`` | BIF+ILC's learning law (``baseline="bif+ilc"`` and ``simulate("bif+ilc")``): ``"p-type"`` (the P-type law with a lead and a Q-filter, every id's), ``"norm-optimal"`` (norm-optimal ILC on a lifted model identified on the nominal closed loop when the loop is built), or ``{"kind", "knots", "effort_weight", "learning_step", "landing_weight", "landing_lift_mm", "identification_step"}`` (docs/controllers.md) |
    | ``tracking_normalization`` | str | ``"step"`` | ``"step"`` or ``"cycle"``: the tracking term per step, or scaled so that every engine cycle counts alike |
    | ``landing_speed_limit`` | float | 0.3 | m/s, in [0, 100]: landing speed above which ``info["cost"]`` counts the excess and a cycle fails its spec |
    | ``late_closing_limit_deg`` | float | 10.0 | deg CA, in [0, 720]: late closing above which a cycle fails its spec (``info["cycle"]["spec_met"]``) and the valve's time off its seat costs |
    | ``late_closing_cost_weight`` | float | 0.0 | per deg CA, in [0, 1e6]: the weight of ``info["cost_late_closing"]`` |
    | ``observation`` | str | ``"readings"`` | ``"readings"`` (16 entries) or ``"extended"`` (25: also the controller's estimates, the time since the reference closed and the previous cycle's error) |
    | ``reward_weights`` | mapping | None | ``tracking`` [1/mm^2], ``effort``, ``landing`` [1/(m/s)^2], ``closing`` [1/ms], ``failure_penalty`` (the penalty of a numerical failure), each in [0, 1e6]; ``seating`` and ``failure`` are their old names (deprecated) |
    | ``params`` | path or mapping | None | nominal parameters over the ``valve`` file's (TOML/JSON file or name -> value), validated |
    | ``max_lift_error_mm`` | float | 10.0 | mm, termination bound |
    | ``integrator`` | str | ``"rk4"`` | ``"rk4"``, ``"etdrk4"`` (stiffer randomized plants), ``"ros2"`` (the Rosenbrock-W method: stable on the ports at any step, the seat contact located; as accurate at ``substeps=2`` as RK4 at 8, in about half the time), ``"heun"``, ``"euler"`` |
    | ``substeps`` | int | 8 | integrator substeps per control tick |
    | ``render_mode`` | str or None | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History

    * v3: the valve-event spec in the reward, the cost and the observation,
      on ``-v2``'s plant, sensors, estimator and integrator (bit for bit the
      same trajectories for the same actions). Reward: tracking counted per
      cycle (``tracking_normalization="cycle"``), landings weighted
      ``LANDING_WEIGHT_V3`` (100), the ``closing`` term weighted
      ``CLOSING_WEIGHT_V3`` (5 per ms off the seat after the reference
      closed). Cost: the late closing's excess over 10 deg CA weighted
      ``LATE_CLOSING_COST_WEIGHT_V3`` (0.01 per deg CA) beside the landing
      excess. Observation: ``"extended"`` (25 entries, 29 in gain modes).
      ``DEFAULT_ENV_ID`` is ``fvvha_gym/ValveLift-v3``; ``-v2`` and earlier
      warn as out of date.
    * All versions, fvvha-gym 0.3 (no trajectory, observation, action or
      reward changes): the reward term ``seating`` is ``landing`` (in
      ``info`` and ``reward_weights``) and the weight ``failure`` is
      ``failure_penalty``; the old weight names warn until 0.4. The options
      are read by the core, whose errors name the entry's path
      (``params.m``, ``scenario[1].lift_mm``); a value of the wrong type or
      an unknown argument raises ``InvalidTypeError`` (an
      ``InvalidInputError`` and a ``TypeError``). ``simulate`` defaults to
      the newest id's setup (``DEFAULT_ENV_ID``). The ``-v0`` and ``-v1``
      ids write out their readings and integrator (``sensor_noise=None``,
      ``estimator="measured"``, ``seat_logic=False``, ``integrator="rk4"``,
      ``substeps=8``), the values they always had. ``info["cycle"]`` judges
      the valve event: ``bounce_mm`` and ``spec_met`` (hardest landing
      within ``landing_speed_limit``, late closing within the new option
      ``late_closing_limit_deg``, no bounce). ``info["cost"]`` is the sum
      of ``info["cost_landing"]`` (the landing cost it was) and
      ``info["cost_late_closing"]``, 0 unless the new option
      ``late_closing_cost_weight`` is set. The reward has a ``closing`` term
      (``info["closing"]``), 0 unless ``reward_weights={"closing": ...}``.
    * All versions, fvvha-gym 0.2: the arguments ``lift``, ``engine_speed``
      and ``max_lift_error`` are ``lift_mm``, ``engine_speed_rpm`` and
      ``max_lift_error_mm``, and ``simulate(controller=)`` is
      ``simulate(baseline=)``; the old names still work in 0.2 with a
      ``DeprecationWarning`` and go in 0.3. A numerical failure ends its
      episode with the finite penalty ``failure_penalty`` (weight
      ``failure``, default 1000) instead of a reward of -1.8e308, which is
      -inf in float32; only such steps change. ``info`` has the
      ``failure_penalty`` term. Randomization ranges are checked at their
      corners when the environment is made. Pickling and deepcopy take a
      snapshot of the state instead of replaying the episode. ``info`` has
      the landing cost ``cost``; the options ``tracking_normalization`` and
      ``landing_speed_limit`` are new (their defaults change nothing).
    * v2: the Rosenbrock-W integrator at 2 substeps (``integrator="ros2"``,
      ``substeps=2``; set in fvvha-gym 0.2, before any ``-v2`` agent was
      trained: as accurate as RK4 x8, stable on the randomized plants' stiffest
      corners, 2.7x the vector env's steps/s; ``integrator="rk4",
      substeps=8`` gives the ``-v2`` of fvvha-gym 0.1); the realistic sensors (``sensor_noise="default"``), the ``"model"``
      estimator and the seat logic (``estimator="model"``,
      ``seat_logic=True``), gains matched under that noise
      (``gains="noise-matched"``); the residual ids use ``residual_scale`` =
      ``RESIDUAL_SCALE_V2`` (1.0); the "Randomized" ids randomize the seal
      friction up to 1.5 times (``RANDOMIZATION_V2``). ``info["cycle"]`` has
      ``late_closing_ms`` and ``late_closing_deg`` (on every version), and a
      metric a cycle could not measure is None instead of NaN.
    * v1: the default plant has a real proportional valve (0.3 ms dead time,
      200 Hz, damping 0.7 spool) and the controllers run gains matched to it
      (``valve="default"``, ``gains="matched"``); the "Randomized" ids also
      randomize the valve's dead time (+-30 %) and natural frequency
      (+-25 %); the residual ids use ``residual_scale`` = ``RESIDUAL_SCALE_V1``;
      the ``"bif+ilc"`` baseline is new.
    * v0: initial version: the ideal valve (no dead time, 40 kHz spool) with
      the paper's printed gains (``valve="ideal"``, ``gains="printed"``).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise invalid_input(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}", field="render_mode", value=render_mode, allowed="None, 'rgb_array' or 'human'")
        self.render_mode = render_mode
        self._kwargs = dict(kwargs)
        self._config = _config.build_config(**kwargs)
        self._batch = _core.TaskBatch([self._config], _core.Autoreset.Disabled, 1)
        self.observation_space, self.action_space = make_spaces(self._batch)
        self.observation_names: tuple[str, ...] = tuple(self._batch.observation_names)
        self._seeded = False
        self._history: dict[str, list[float]] = {key: [] for key in ("time", "reference", "lift", "command")}
        self._steps = 0
        self._figure: Any = None

    @property
    def control_period(self) -> float:
        """Seconds per control tick."""
        return 1.0 / self._config["params"]["sample_rate"]

    @property
    def true_params(self) -> dict[str, float]:
        """The true plant parameters of the current episode."""
        return dict(self._batch.true_params()[0])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        check_options(options)
        if seed is not None:
            seed = _config.seed(seed)
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        obs = self._batch.reset([None if seed is None else int(seed)])[0]
        self._steps = 0
        for values in self._history.values():
            values.clear()
        return obs, {}

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == self.action_space.shape:
            values = action.tolist()  # the common case; the core rejects non-finite entries by name
        else:
            values = as_actions(action, 1, self._batch.action_dim, batched=False)[0].tolist()
        obs, reward, terminated, truncated, info = self._batch.step_one(values)
        self._steps += 1
        if self.render_mode is not None:
            self._record(info)
        return obs, reward, terminated, truncated, info

    def _record(self, info: Mapping[str, Any]) -> None:
        if "cycle" in info:
            for values in self._history.values():
                values.clear()
        t = self._steps * self._config["decimation"] * self.control_period
        for key, value in (("time", t), ("reference", info["reference"]), ("lift", info["lift"]), ("command", info["command"])):
            self._history[key].append(value)
        if self.render_mode == "human":
            self.render()

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from .render import draw_cycle

        self._figure, image = draw_cycle(self._figure, self._history, human=self.render_mode == "human")
        return image if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._figure is not None:
            from .render import close_figure

            close_figure(self._figure)
            self._figure = None

    # Pickled by the batch's snapshot of the task (its complete state), so a
    # copy continues exactly where the original was, whatever the episode's
    # length, and reads no files; an open figure is not pickled.
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_figure": None}
