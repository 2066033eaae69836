"""A teleoperation session assembled from files and names: what ``modelctl teleop`` runs.

:func:`build_session` reads the URDF, its ``.toml`` (limits, table, spheres, guard), its
``.teleop.toml`` (loop, smoothing, strategies) and its ``.scene.toml`` (stations), builds
each part once (model, guard with one rule per station, strategy plugin, smoothing,
master, arm, bus monitor, run log) and wires them into a :class:`TeleopLoop`. Every
problem with the input is found here, before anything moves or any file is written.

With the simulated arm and a simulated master (``sim``, ``scripted``, ``replay:FILE``) all
parts read one :class:`~modelctl.clock.SimClock`: the session runs as fast as the machine
allows (``realtime=True`` paces it) and the same seed gives the same run, cycle for cycle.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hardware.masters import open_master
from hardware.masters.servo import ServoThreadMaster
from hardware.masters.sim_omni import SimOmni
from hardware.powercube import DriverOptions, PowerCubeArm
from hardware.powercube.budget import cycle_budget
from hardware.powercube.initstring import bus_config
from hardware.powercube.settings import read_arm_settings
from hardware.powercube.sim import SimulatedArmSession, start_lockstep_arm, thesis_arm_specs
from hardware.powercube.sim.process import DEFAULT_LATENCY, ArmProcess, start_arm_process
from modelctl.clock import RealClock, SimClock
from modelctl.config import RobotConfig, config_path_for, load_config
from modelctl.errors import ConfigError
from modelctl.feedback.law import FeedbackLaw
from modelctl.feedback.settings import FeedbackSettings
from modelctl.loop.runlog import RunLog
from modelctl.loop.settings import LoopSettings
from modelctl.loop.teleop import STATUS_NAMES, LoopParts, TeleopLoop, strategy_log_fields
from modelctl.model import RobotModel
from modelctl.monitor.monitor import BusMonitor
from modelctl.monitor.process import MonitorConfig, MonitorProcess
from modelctl.operator.hand import CompliantHand
from modelctl.operator.scripted import ScriptedOperator
from modelctl.operator.skill import OperatorSkill
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.guard import SafetyGuard
from modelctl.scene.contact import ContactCheck
from modelctl.scene.rule import StationRule
from modelctl.scene.scene import Scene, scene_path_for
from modelctl.scene.task import TaskState
from modelctl.smoothing import EWMA
from modelctl.teleop_settings import TeleopSettings, load_teleop_settings
from strategies.registry import create as create_strategy

#: reply timeout of the simulated arm's wire in simulated time, s (see build_session)
SIM_REPLY_TIMEOUT = 1.0
#: masters whose time the loop may simulate
SIMULATED_MASTERS = ("sim", "scripted", "replay")
#: simulated masters that get a 1 kHz servo thread on the real clock
SERVO_MASTERS = ("sim", "scripted")
#: python-can interfaces on which a second handle sees every frame of the first (the bus
#: monitor's own handle, in its own process)
SHARED_INTERFACES = ("socketcan", "loopcan")


@dataclass(frozen=True)
class SessionOptions:
    """What ``modelctl teleop`` lets a user choose (None: the file's or the default)."""

    urdf: Path | None = None
    strategy: str = "ppc"
    master: str = "scripted"
    arm: str = "sim"
    scene: Path | None = None
    no_scene: bool = False
    qp: bool | None = None
    solver: str | None = None
    rate_hz: float | None = None
    duration: float | None = None
    seed: int = 0
    #: run on the real clock: the simulated arm and the bus monitor in their own
    #: processes, a simulated master sampled by a 1 kHz servo thread
    realtime: bool = False
    #: scheduling on the real clock: nice, fifo, normal (None: ``[loop] scheduling``)
    scheduling: str | None = None
    run_dir: Path | None = Path("runs")
    run_name: str | None = None
    skill: OperatorSkill | None = None
    strategy_params: dict[str, Any] | None = None
    smoothing_alpha: tuple[float, ...] | None = None
    monitor: bool = True
    #: simulated modules (``hardware.powercube.sim.ModuleSpec``), e.g. with faults
    sim_specs: Any = None
    #: the model ↔ module map (default: the ``[arm]`` section beside the URDF)
    joint_map: Any = None
    #: called with the simulator once it runs (tests inject faults this way; simulated
    #: time only: on the real clock the modules run in their own process)
    on_sim: Callable[[Any], None] | None = None
    #: reply latency of the simulated modules on the real clock, s
    sim_latency: float = DEFAULT_LATENCY
    #: force feedback on the master (None: ``[feedback] enabled``, off by default)
    feedback: bool | None = None
    #: the guard's velocity damper (None: ``[damper] enabled`` beside the URDF, off)
    damper: bool | None = None
    #: ``--master zenoh``: the link to listen on (``modelctl.net.link.LinkOptions``) and the
    #: network master's timeouts (``modelctl.net.settings.NetSettings``)
    listen: Any = None
    net: Any = None


@dataclass
class Session:
    """A built session: run it once (:meth:`run`), then :meth:`close` (a context manager)."""

    options: SessionOptions
    loop: TeleopLoop
    model: RobotModel
    config: RobotConfig
    teleop: TeleopSettings
    scene: Scene
    task: TaskState
    clock: Any
    operator: ScriptedOperator | None = None
    sim: SimulatedArmSession | None = None
    run_dir: Path | None = None
    #: the simulated arm's own process (a real-time session with the simulated arm)
    arm_process: ArmProcess | None = None
    _closers: list[Callable[[], None]] = field(default_factory=list)

    def run(self) -> dict[str, Any]:
        summary = self.loop.run(self.options.duration)
        # a master with its own figures (the network master) adds them and says goodbye
        finish = getattr(self.loop.p.master, "finish", None)
        if finish is not None:
            summary.update(finish(summary))
        return summary

    def close(self) -> None:
        while self._closers:
            with contextlib.suppress(Exception):
                self._closers.pop()()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_limits(model: RobotModel) -> None:
    """The driver takes its host limits from the model (one source of truth: the URDF)."""
    for name, lo, hi in zip(model.joint_names, model.lower, model.upper, strict=True):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(f"{model.urdf.path}: joint {name} has no position limits; the "
                              "PowerCube driver needs them: give it a <limit>")


def build_session(opts: SessionOptions) -> Session:
    urdf = opts.urdf or shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    config = load_config(model.urdf.path)
    teleop = load_teleop_settings(model.urdf.path)
    settings = LoopSettings.from_table(teleop.loop or None, teleop.path)
    if opts.rate_hz is not None:
        settings = dataclasses.replace(settings, rate_hz=opts.rate_hz)
    if opts.scheduling is not None:
        settings = dataclasses.replace(settings, scheduling=opts.scheduling)
    where = teleop.where

    # the scene and its stations (also obstacles of the guard)
    table = config.safety.table if config.safety is not None else None
    table_height = table.height if table is not None else 0.0
    if opts.no_scene:
        scene = Scene.empty()
    else:
        scene_file = opts.scene or scene_path_for(model.urdf.path)
        scene = (Scene.load(scene_file, table_height)
                 if opts.scene is not None or scene_file.exists() else Scene.empty())
    task = TaskState(scene)
    base_guard = SafetyGuard.from_config(model, config, qp=opts.qp, solver=opts.solver,
                                         damper=opts.damper)
    rules = []
    if scene.stations:
        if base_guard.spheres is None:
            raise ConfigError(f"{config.path}: the scene has stations but the arm has no sphere "
                              "model ([self_collision]); the guard cannot keep it clear of them")
        n_points = len(base_guard.state.table_points)
        rules = [StationRule(s, base_guard.spheres, n_points, scene.station_margin)
                 for s in scene.stations]
    guard = (SafetyGuard.from_config(model, config, qp=opts.qp, solver=opts.solver,
                                     extra_rules=rules, damper=opts.damper)
             if rules else base_guard)

    # the strategy plugin and the smoothing
    params = dict(teleop.strategy(opts.strategy))
    if opts.strategy_params:
        params.update(opts.strategy_params)
    strategy = create_strategy(opts.strategy, model, params, where)
    smoothing = dict(teleop.smoothing)
    if opts.smoothing_alpha is not None:
        smoothing["alpha"] = list(opts.smoothing_alpha)
    smoother = EWMA.from_settings(smoothing, model.nv, where)

    feedback_settings = FeedbackSettings.from_table(teleop.feedback or None, teleop.path)
    if opts.feedback is not None:
        feedback_settings = dataclasses.replace(feedback_settings, enabled=opts.feedback)
    if feedback_settings.enabled:
        try:
            feedback_settings.limits()
        except ValueError as exc:
            raise ConfigError(f"{teleop.where}: [feedback] {exc}") from None
    kind = opts.master.partition(":")[0]
    simulated = opts.arm == "sim" and kind in SIMULATED_MASTERS and not opts.realtime
    clock: Any = SimClock() if simulated else RealClock()
    arm_settings = read_arm_settings(config_path_for(model.urdf.path))
    if len(arm_settings.joint_ids) != model.nv:
        raise ConfigError(f"{arm_settings.path}: [arm] joint_ids has "
                          f"{len(arm_settings.joint_ids)} module ids but the URDF has "
                          f"{model.nv} joints; give one module id per joint")
    joint_map = opts.joint_map or arm_settings.map
    _check_limits(model)
    # in simulated time a reply that never comes costs simulated time only (the lockstep
    # wire); a real-time session keeps the real modules' timeout (DriverOptions' default)
    arm_config = arm_settings.arm_config(
        model.lower, model.upper, model.velocity_limit, rate_hz=settings.rate_hz,
        joint_map=joint_map,
        options=DriverOptions(timeout=SIM_REPLY_TIMEOUT) if simulated else DriverOptions())
    bus_init = None if opts.arm == "sim" else opts.arm
    _check_rate(settings, model.nv, opts.arm)

    run_dir = None
    if opts.run_dir is not None:
        name = opts.run_name or (time.strftime("%Y%m%d-%H%M%S")
                                 + f"-{opts.strategy}-seed{opts.seed}")
        run_dir = _fresh(opts.run_dir / name)
    closers: list[Callable[[], None]] = []
    try:
        operator = None
        force_limits = feedback_settings.limits() if feedback_settings.enabled else None
        if kind == "scripted":
            hand = SimOmni(clock)
            if force_limits is not None:       # motors, and a grasp the force displaces
                hand.enable_force(force_limits)
                hand.hold(CompliantHand.from_skill(opts.skill or OperatorSkill()))
            operator = ScriptedOperator(hand, clock, task, opts.skill, seed=opts.seed)
            master: Any = operator
        else:
            extra = {"force": force_limits} if force_limits is not None and kind == "omni" \
                else {}
            master = open_master(opts.master, clock=clock,
                                 extra_kinds={"zenoh": _zenoh_kind(opts)}, **extra)
            closers.append(master.close)
            if force_limits is not None and isinstance(master, SimOmni):
                master.enable_force(force_limits)
        feedback_note = _feedback_note(feedback_settings, master, opts.master)
        callback_priority = getattr(master, "callback_priority", None)
        if not simulated and callback_priority is not None:
            callback_priority.policy = settings.scheduling
        if not simulated and kind in SERVO_MASTERS:
            # on the real clock a simulated device is sampled as OpenHaptics samples the
            # Omni: by a 1 kHz servo thread beside the loop
            master = ServoThreadMaster(master, scheduling=settings.scheduling)
            closers.append(master.close)
        sim = None
        arm_process = None
        monitor = None
        monitor_bus: dict[str, Any] | None = None
        if opts.arm == "sim":
            specs = opts.sim_specs or thesis_arm_specs(tuple(arm_config.joint_ids),
                                                       arm_config.gripper_id)
            if simulated:
                sim = start_lockstep_arm(clock, config=arm_config, specs=specs)
                closers.append(sim.close)
                arm: Any = sim.arm
                if opts.on_sim is not None:
                    opts.on_sim(sim.sim)
                if opts.monitor:
                    monitor = BusMonitor(sim.open_bus(), model, joint_ids=arm_config.joint_ids,
                                         table_height=table_height if table is not None
                                         else None, obstacles=scene.obstacles,
                                         joint_map=None if joint_map.is_identity
                                         else joint_map, clock=clock.now)
            else:
                arm_process = start_arm_process(specs, latency=opts.sim_latency,
                                                scheduling=settings.scheduling)
                closers.append(arm_process.close)
                monitor_bus = arm_process.bus_config()
                arm = PowerCubeArm(dataclasses.replace(arm_config, init=monitor_bus))
        else:
            arm = PowerCubeArm(dataclasses.replace(arm_config, init=bus_init))
            monitor_bus = _second_handle(bus_init)
        if not simulated and opts.monitor and monitor_bus is not None:
            monitor = MonitorProcess(MonitorConfig(
                urdf=str(model.urdf.path), bus=monitor_bus,
                joint_ids=tuple(arm_config.joint_ids),
                table_height=table_height if table is not None else None,
                obstacles=tuple((b.name, b.pose.tolist(), b.size.tolist())
                                for b in scene.obstacles),
                signs=tuple(joint_map.signs), offsets=tuple(joint_map.offsets),
                report_file=str(run_dir / "monitor.json") if run_dir is not None else None,
                scheduling=settings.scheduling))
            closers.append(monitor.close)
        if not simulated:
            arm.start()
            closers.append(arm.close)
        log = None
        if run_dir is not None:
            columns = TeleopLoop.log_columns(model, master.n_joints, guard.verdict.rule_names,
                                             strategy_log_fields(strategy))
            log = RunLog(run_dir, columns, STATUS_NAMES)
        tip = (config.model.cutter_frame or config.model.tool_frame)
        contact = ContactCheck(model, scene.stations) if scene.stations else None
        observers = ([master.observe] if isinstance(master, ServoThreadMaster) else
                     [operator.observe]) if operator is not None else []
        limits = config.safety.limits if config.safety is not None else None
        scale = limits.velocity_scale if limits is not None else 1.0
        margin = limits.margin if limits is not None else 0.0
        parts = LoopParts(model=model, guard=guard, strategy=strategy, smoother=smoother,
                          master=master, arm=arm, clock=clock, settings=settings, task=task,
                          contact=contact, monitor=monitor, tip_frame=tip, log=log,
                          observers=observers,
                          watchers=tuple(getattr(master, "watchers", tuple)()),
                          rate_limit=np.asarray(model.velocity_limit) * scale * 0.98,
                          lower=np.asarray(model.lower) + margin * 1.01,
                          upper=np.asarray(model.upper) - margin * 1.01,
                          setup={"urdf": str(model.urdf.path),
                                 "config": str(config.path) if config.path else None,
                                 "scene": str(scene.path) if scene.path else None,
                                 "strategy": opts.strategy, "master": opts.master,
                                 "arm": opts.arm, "seed": opts.seed,
                                 "qp": guard.projection is not None,
                                 "damper": guard.damper is not None})
        if feedback_note == "on":
            parts.feedback = FeedbackLaw(
                model, guard.rules, guard.spheres, _table_frames(model, config), strategy,
                feedback_settings, master.n_joints)
        parts.setup["feedback"] = feedback_note
        loop = TeleopLoop(parts)
    except BaseException:
        for c in reversed(closers):
            with contextlib.suppress(Exception):
                c()
        raise
    session = Session(opts, loop, model, config, teleop, scene, task, clock, operator, sim,
                      run_dir, arm_process=arm_process)
    session._closers = closers
    return session


def _feedback_note(settings: FeedbackSettings, master: Any, spec: str) -> str:
    """``on``, ``off``, or why the force is not rendered (a master without force output is
    used as an input only)."""
    if not settings.enabled:
        return "off"
    if not callable(getattr(master, "render_force", None)):
        return f"not rendered: the master {spec!r} has no force output"
    return "on"


def _table_frames(model: RobotModel, config: RobotConfig) -> tuple[int, ...]:
    """The frames the table rule keeps above the table (as the guard has them)."""
    table = config.safety.table if config.safety is not None else None
    return tuple(model.frame_id(n) for n in table.points) if table is not None else ()


def _second_handle(init: Any) -> dict[str, Any] | None:
    """The python-can configuration of a second, independent handle on the real arm's bus
    (the bus monitor's), or None where the interface cannot share its bus across
    processes."""
    try:
        cfg = bus_config(init)
    except Exception:
        return None
    if cfg.interface not in SHARED_INTERFACES:
        return None
    return cfg.kwargs()


def _zenoh_kind(opts: SessionOptions) -> Any:
    """The ``zenoh`` master kind (the network, ``modelctl.net``; imported when asked for)."""

    def make(arg: str | None, *, clock: Any, **options: Any) -> Any:
        from modelctl.net.master import master_kind

        return master_kind(opts.listen, opts.net)(arg, clock=clock, **options)

    return make


def _fresh(path: Path) -> Path:
    """``path``, or ``path-2``, ``path-3`` … if it exists."""
    candidate, k = path, 2
    while candidate.exists():
        candidate = path.with_name(f"{path.name}-{k}")
        k += 1
    return candidate


def _check_rate(settings: LoopSettings, n_joints: int, arm: str) -> None:
    """The loop rate against the bus budget (worst case, 1 Mbit/s unless the init string
    says otherwise); above the bus's capacity is an error, not a warning."""
    bitrate = 1_000_000
    if arm != "sim" and "," in arm:
        with contextlib.suppress(ValueError):
            bitrate = int(arm.rsplit(",", 1)[1]) * 1000
    b = cycle_budget(n_joints, bitrate)
    if settings.rate_hz > b.max_rate_hz:
        raise ConfigError(f"loop rate {settings.rate_hz:g} Hz is above what the "
                          f"{bitrate // 1000} kbit/s bus carries for {n_joints} joints "
                          f"({b.max_rate_hz:.0f} Hz at most, {b.recommended_rate_hz:.0f} Hz "
                          "recommended); lower --rate or [loop] rate_hz")


