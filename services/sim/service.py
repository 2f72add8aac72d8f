"""The simulator service: the world behind the `sim` backends of the lidar and motor services.

It publishes `sim/scan` (the ray-cast sweep as a `Scan`), `sim/wheel_ticks` (encoder counts),
`sim/state` (ground truth for plots and scoring), the goal in force on `goal` (unless
`publish_goal` is false: then goals come only from outside), and events ("scenario" once at
start with the scenario text, "goal" when it takes a goal from outside, "collision",
"goal_reached" once the robot is at the goal in force, "run_finished"). It executes the
`WheelCmd` set-points the motor service sends on `sim/wheel_cmd`. Its health report tells when
the wheels last stopped (`wheel_stop_ns`, wall clock, and `wheel_last_move_ns`, the last moving
set-point before it), so the time a safety stop takes can be read from the world's side.

Goals: the run's goal is the scenario's (goal_id 1), until a `Goal` with a higher goal_id arrives on
`goal` from outside (`antnav goal`, a viewer through `antnav foxglove`, any publisher): the world
then measures "reached" against that one, and the sim republishes it. With `wait_for_goal` the
run starts only once such a goal has arrived, and the scenario's goal is never used.
`reached_at` says when the run ends "reached": "entry" (default), the moment the robot's true
centre enters the goal's tolerance; "rest", once it is inside with its wheels stopped, so the
summary's `distance_to_goal_m` is where the stack left the robot (a run whose stack stops it
outside the circle then ends only by the time limit).

Clocks:
  real time  the world advances with the wall clock (times `speedup`); stamps are wall time.
  lockstep   the world advances one LiDAR period only when the wheel command answering the
             last scan has arrived (matched by its `scan_stamp`); stamps are simulation time,
             so a run is deterministic for a seed and as fast as the pipeline.

The simulated motor controller stops on silence, as firmware does: in real time, when no
`WheelCmd` arrived for `wheel_timeout_s` (0.25 s; the motor service re-sends its set-point
every 0.1 s), the wheels are set to zero and an Event "wheel_timeout" says so (the emulated
controller's auto-stop is set to the same time).

Restarts resume (`resume`, on by default): under a launcher, the world is checkpointed after
every step, and a simulator restarted in the same launcher run continues from its checkpoint
(pose, time, encoder counts, collisions, the random generator) instead of starting the scenario
again, so the odometry, which integrates the encoder counts, stays consistent with the world.
An Event "sim_resumed" marks the restart.

Emulated devices (`emulate_devices`, real time only): the process also hosts an RPLIDAR and a
ROSArduinoBridge controller on ptys under `device_dir` (`antnav.services.sim.emulators.hosted`), fed by the world,
for lidar and motor services with their serial backends. The world's scan and encoder counts then
reach the stack through the devices only, so `sim/scan` and `sim/wheel_ticks` are not published.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.messages import Event, Goal, Scan, SimState, WheelCmd, WheelTicks
from antnav.services.runtime import Service
from antnav.services.runtime.service import warming_services
from antnav.services.runtime.params import build_params, check_field_types
from antnav.services.sim.scenario import Goal as ScenarioGoal
from antnav.services.sim.scenario import Scenario, load_scenario
from antnav.services.sim.world import World

NS = 1_000_000_000


@dataclass(frozen=True)
class SimParams:
    scenario: str = "default"
    lockstep: bool = False
    seed: int = 0
    physics_dt: float = 0.01  # s, world integration step
    ticks_hz: float = 50.0  # real time: encoder publication rate
    state_hz: float = 10.0  # real time: ground-truth publication rate
    speedup: float = 1.0  # real time: simulated seconds per wall second
    lockstep_timeout_s: float = 5.0  # lockstep: wall seconds to wait for a command before stepping anyway
    wait_for: tuple = ()  # services whose liveliness the run waits for before its first scan
    start_delay_s: float = 0.5  # after they are alive, let their subscriptions settle
    time_limit_s: float = 0.0  # 0: the scenario's
    stop_on_collision: bool = True
    wait_for_goal: bool = False  # start the run when a goal arrives on `goal`, not with the scenario's
    emulate_devices: bool = False  # host the RPLIDAR and motor-controller emulators (antnav.services.sim.emulators.hosted)
    device_dir: str = ""  # folder of the emulated ports' symlinks
    publish_goal: bool = True  # publish the scenario's goal; false: the goal comes from elsewhere (`antnav goal`)
    wheel_timeout_s: float = 0.25  # real time: the controller stops the wheels after this long without a command
    resume: bool = True  # a restart in the same launcher run continues the world from its checkpoint
    # when the run ends "reached": "entry", the moment the robot's centre enters the goal's tolerance;
    # "rest", once it is inside with its wheels stopped (where the stack left it)
    reached_at: str = "entry"

    def __post_init__(self):
        check_field_types(self)
        for name in ("physics_dt", "ticks_hz", "state_hz", "speedup", "lockstep_timeout_s", "wheel_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.reached_at not in ("entry", "rest"):
            raise ValueError(f"reached_at must be 'entry' or 'rest', got {self.reached_at!r}")
        if self.emulate_devices and self.lockstep:
            raise ValueError("emulate_devices runs in real time only: the emulated devices keep wall-clock "
                             "time, so they cannot wait for the pipeline as lockstep does")
        if self.emulate_devices and (self.speedup != 1.0 or not self.device_dir):
            raise ValueError("emulate_devices needs speedup 1 (the devices run on the wall clock) and a device_dir")
        object.__setattr__(self, "wait_for", tuple(self.wait_for))


def scenario_event_data(scenario: Scenario) -> dict:
    """The scenario as text, so a recording carries its own map (for `antnav plot`)."""
    data = {"name": scenario.name}
    if scenario.source is not None and Path(scenario.source).is_file():
        data["yaml"] = Path(scenario.source).read_text(encoding="utf-8")
        data["source"] = str(scenario.source)
    if scenario.map is not None and Path(scenario.map.movingai).is_file():
        data["map_name"] = Path(scenario.map.movingai).name
        data["map_text"] = Path(scenario.map.movingai).read_text(encoding="utf-8")
    return data


class SimCore:
    """The world plus its message interface; no transport (used by the service and in process)."""

    def __init__(self, scenario: Scenario, params: SimParams):
        self.scenario, self.params = scenario, params
        self.world = World(scenario, seed=params.seed)
        self.wheels = (0.0, 0.0)
        self.seq = 0
        self.time_limit = params.time_limit_s or scenario.time_limit_s
        self.scan_period = 1.0 / scenario.lidar.rate_hz
        self.events_sent = 0
        self.goal_id = 0 if params.wait_for_goal else 1  # id of the goal in force; 0: none yet
        self.cancelled = False  # the goal in force is a cancel: no goal

    def sim_stamp(self) -> int:
        return int(round(self.world.time_s * NS))

    def advance(self, duration_s: float) -> None:
        """Step the world `duration_s` seconds at `physics_dt` with the current wheel set-points."""
        steps = max(1, int(round(duration_s / self.params.physics_dt)))
        dt = duration_s / steps
        for _ in range(steps):
            if self.finished():
                return
            self.world.step(dt, *self.wheels)

    def finished(self) -> str | None:
        w = self.world
        if w.reached_goal and (self.params.reached_at == "entry" or self.wheels == (0.0, 0.0)):
            return "reached"
        if self.params.stop_on_collision and w.collisions > 0:
            return "collision"
        if w.time_s >= self.time_limit - 1e-9:
            return "time_limit"
        return None

    def ticks_msg(self, stamp: int) -> WheelTicks:
        left, right = self.world.ticks()
        return WheelTicks(stamp=stamp, left=int(left), right=int(right))

    def scan_msg(self, stamp: int) -> Scan:
        lidar = self.scenario.lidar
        msg = Scan(stamp=stamp, seq=self.seq, angle_min=float(lidar.angle_min),
                   angle_increment=float(lidar.angle_increment), range_min=float(lidar.range_min),
                   range_max=float(lidar.range_max), ranges=self.world.scan(), scan_time=self.scan_period,
                   frame="laser")
        self.seq += 1
        return msg

    def state_msg(self, stamp: int) -> SimState:
        w = self.world
        x, y, yaw = w.pose
        movers = [m.position(w.time_s) for m in self.scenario.moving_obstacles]
        return SimState(stamp=stamp, x=x, y=y, yaw=yaw, distance_to_goal=w.distance_to_goal,
                        collisions=w.collisions, path_length=w.distance_travelled,
                        movers=np.asarray(movers, np.float32).reshape(-1, 2), step=self.seq)

    def goal_msg(self, stamp: int) -> Goal:
        g = self.world.goal
        return Goal(stamp=stamp, x=g.x, y=g.y, tolerance=g.tolerance, goal_id=self.goal_id, cancel=self.cancelled)

    def adopt_goal(self, goal: Goal) -> bool:
        """Make a newer goal (higher goal_id) the goal in force; False for one already known or
        older, or one whose tolerance the world cannot use. A newer cancel is kept in force too (the
        sim's own goal messages then say cancel), so that republishing never undoes it."""
        if goal.goal_id <= self.goal_id or not (goal.cancel or goal.tolerance > 0):
            return False
        self.goal_id, self.cancelled = goal.goal_id, goal.cancel
        if not goal.cancel:
            self.world.goal = ScenarioGoal(goal.x, goal.y, goal.tolerance)
        return True

    def new_collisions(self) -> list[dict]:
        events = self.world.events[self.events_sent:]
        self.events_sent = len(self.world.events)
        return events

    def snapshot(self) -> dict:
        g = self.world.goal
        return {"world": self.world.snapshot(), "seq": self.seq, "events_sent": self.events_sent,
                "goal": [g.x, g.y, g.tolerance], "goal_id": self.goal_id, "cancelled": self.cancelled}

    def restore(self, state: dict) -> None:
        self.world.restore(state["world"])
        self.seq = int(state["seq"])
        self.events_sent = int(state["events_sent"])
        if "goal" in state:  # the goal in force when it stopped (one from outside, or a cancel)
            self.world.goal = ScenarioGoal(*(float(v) for v in state["goal"]))
            self.goal_id, self.cancelled = int(state["goal_id"]), bool(state["cancelled"])
        self.wheels = (0.0, 0.0)  # no command survives a restart; the motor's next one drives

    def summary(self) -> dict:
        w = self.world
        return {"reason": self.finished() or "stopped", "reached": bool(w.reached_goal), "collisions": w.collisions,
                "sim_time_s": w.time_s, "path_length_m": w.distance_travelled,
                "distance_to_goal_m": w.distance_to_goal, "scans": self.seq}


class SimService(Service):
    name = "sim"
    host = "robot"
    description = "the simulated world: ray-cast LiDAR, differential-drive body, moving obstacles"

    def setup(self) -> None:
        self.params = p = build_params(SimParams, self.config.params, "sim")
        self.scenario = load_scenario(p.scenario)
        self.core = SimCore(self.scenario, p)
        self.started = False
        self.finished_reason: str | None = None
        self.awaiting_scan: int | None = None
        self.await_since = 0.0
        self.lockstep_timeouts = 0
        self.commands = 0
        self.wheels_moving = False
        self.wheel_stops = self.wheel_stop_ns = self.wheel_last_move_ns = 0
        self.wheel_timeouts = 0
        self._last_cmd_mono: float | None = None  # when the last WheelCmd arrived (monotonic s)
        self._last_cmd_stamp = 0
        self.subscribe("sim/wheel_cmd", WheelCmd, self.on_wheel_cmd, check_age=False)
        self.subscribe("goal", Goal, self.on_goal, check_age=False)
        self._t_ready = None
        self.resumed_from: float | None = None  # simulated time of the checkpoint resumed from
        self._ticks_due = False
        self._epoch_ns: int | None = None  # real time: wall clock (ns) of world time 0
        self._held_events: list[Event] = []  # goals taken before the run started, said at its start
        # The emulated devices read and drive the world from their own threads.
        self.world_lock = threading.Lock()
        self.devices = None
        if p.emulate_devices:
            from antnav.services.sim.emulators.hosted import SimDevices

            self.devices = SimDevices(self.scenario, lambda: self.core.world, self.on_device_wheels,
                                      self.world_lock, p.device_dir, auto_stop_s=p.wheel_timeout_s).start()
        state = self.load_checkpoint() if p.resume else None
        if state is not None and (state.get("scenario"), state.get("seed"), state.get("lockstep")) == (
                p.scenario, p.seed, p.lockstep):
            self._resume(state)
        self.every(0.05, self.tick_start)

    def teardown(self) -> None:
        if self.devices is not None:
            self.devices.stop()
        self.drop_checkpoint()  # a clean stop ends the run; only a crash leaves one to resume from

    # ------------------------------------------------------------------ restarts
    def _save(self) -> None:
        p = self.params
        self.checkpoint({"scenario": p.scenario, "seed": p.seed, "lockstep": p.lockstep,
                         "finished": self.finished_reason, **self.core.snapshot()})

    def _resume(self, state: dict) -> None:
        """Go on from the checkpoint of the process this one replaces (same launcher run)."""
        with self.world_lock:
            self.core.restore(state)
        self.resumed_from = self.core.world.time_s
        self.started = True
        self.finished_reason = state.get("finished")
        self.logger.warning("sim: resuming the world at %.2f s of simulated time from %s",
                            self.resumed_from, self.checkpoint_path())
        self.publish("event", Event(stamp=self.stamp(), source=self.name, kind="sim_resumed", severity="warning",
                                    text=f"simulator restarted: the world resumes at {self.resumed_from:.2f} s",
                                    data={"sim_time_s": self.resumed_from, "step": self.core.seq}))
        self.post(self._begin)  # from the loop: the world's catch-up need not hold back the liveliness token

    def _begin(self) -> None:
        """Start stepping (a fresh run at time 0, or a resumed one where its world is)."""
        if self.params.lockstep:
            self.every(0.05, self.check_lockstep_timeout)
            if self.finished_reason is None:
                self.sense()
        else:
            t = self.core.world.time_s
            self._wall0 = time.monotonic() - t / self.params.speedup
            self._epoch_ns = time.time_ns() - int(round(t / self.params.speedup * 1e9))
            self._sim_next_ticks = self._sim_next_scan = self._sim_next_state = t
            self._last_goal_wall = -1.0
            self.every(self.params.physics_dt, self.tick_realtime)
            self.tick_realtime()
        self.every(0.5, self.repeat_finish)

    # ------------------------------------------------------------------ start and finish
    def stamp(self) -> int:
        """Simulation time in lockstep; in real time, the wall clock's time of the world's present.
        After a stall of the host the world catches up in steps of up to 0.5 s: stamps that followed
        the wall clock would then give the odometry a burst of motion in a few milliseconds, which
        it refuses as implausible (and loses)."""
        if self.params.lockstep:
            return self.core.sim_stamp()
        if self._epoch_ns is None:  # before the run starts
            return time.time_ns()
        return self._epoch_ns + int(round(self.core.world.time_s / self.params.speedup * 1e9))

    def tick_start(self) -> None:
        if self.started:
            return
        if self.core.goal_id == 0:
            return  # wait_for_goal: no goal has arrived yet
        if self.params.wait_for:
            alive = {k.rsplit("/", 1)[-1] for k in self.transport.alive(f"antnav/{self.config.robot}/alive/*", 0.3)}
            if not set(self.params.wait_for) <= alive:
                return
        now = time.monotonic()
        if self._t_ready is None:
            self._t_ready = now
        if now - self._t_ready < self.params.start_delay_s:
            return
        if self.params.wait_for and warming_services(self.transport, self.config.robot) & set(self.params.wait_for):
            return  # a service alive but still preparing its kernels (the run is timed from its start)
        self.started = True
        for event in self._held_events:
            self.publish("event", event)
        self._held_events.clear()
        self.publish("event", Event(stamp=self.stamp(), source=self.name, kind="scenario", severity="info",
                                    text=f"scenario {self.scenario.name}", data=scenario_event_data(self.scenario)))
        self._begin()

    def finish(self, reason: str) -> None:
        if self.finished_reason is not None:
            return
        self.finished_reason = reason
        with self.world_lock:
            self.core.wheels = (0.0, 0.0)
        if reason == "reached":
            self.publish("event", Event(stamp=self.stamp(), source=self.name, kind="goal_reached", severity="info",
                                        text=f"the robot is at goal {self.core.goal_id}",
                                        data={"x": self.core.world.goal.x, "y": self.core.world.goal.y,
                                              "goal_id": self.core.goal_id}))
        self._save()
        self.repeat_finish()

    def repeat_finish(self) -> None:
        """Publish the run's end (again, every 0.5 s, so that a late listener still hears it)."""
        if self.finished_reason is None:
            return
        s = self.core.summary()
        self.publish("event", Event(stamp=self.stamp(), source=self.name, kind="run_finished",
                                    severity="info" if s["reached"] else "warning",
                                    text=f"run finished: {s['reason']}", data=s))

    def _publish_collisions(self) -> None:
        for ev in self.core.new_collisions():
            self.publish("event", Event(stamp=self.stamp(), source=self.name, kind="collision", severity="error",
                                        text=f"collision with {ev.get('with')}",
                                        data={k: v for k, v in ev.items() if isinstance(v, (int, float, str))}))

    # ------------------------------------------------------------------ lockstep
    def sense(self) -> None:
        """Publish what the robot senses now; in lockstep, then wait for the answering command."""
        stamp = self.stamp()
        self.publish("sim/wheel_ticks", self.core.ticks_msg(stamp))
        if self.params.publish_goal:
            self.publish("goal", self.core.goal_msg(stamp))
        self.publish("sim/state", self.core.state_msg(stamp))
        scan = self.core.scan_msg(stamp)
        self.awaiting_scan = scan.stamp
        self.await_since = time.monotonic()
        self.publish("sim/scan", scan)
        self._save()

    def lockstep_step(self) -> None:
        self.awaiting_scan = None
        self.core.advance(self.core.scan_period)
        self._publish_collisions()
        reason = self.core.finished()
        if reason is not None:
            self.publish("sim/state", self.core.state_msg(self.stamp()))
            self.finish(reason)
            return
        self.sense()

    def check_lockstep_timeout(self) -> None:
        if self.awaiting_scan is None or self.finished_reason is not None:
            return
        if time.monotonic() - self.await_since > self.params.lockstep_timeout_s:
            self.lockstep_timeouts += 1
            self.log(logging.WARNING, "lockstep", "sim: no wheel command answered the last scan; stepping stopped")
            self.core.wheels = (0.0, 0.0)
            self.lockstep_step()

    # ------------------------------------------------------------------ real time
    def tick_realtime(self) -> None:
        if self.finished_reason is not None:
            return
        with self.world_lock:
            reason = self._step_realtime()
            self._controller_timeout()
        if reason is not None:
            self.finish(reason)
        elif self._ticks_due:
            self._save()  # with every encoder sample: what the odometry saw is what a restart resumes

    def _controller_stop_time(self) -> float | None:
        """World time at which the simulated controller stops the wheels if no command comes."""
        if self.core.wheels == (0.0, 0.0) or self._last_cmd_mono is None or self.devices is not None:
            return None  # (the emulated controller has its own auto-stop, set to the same time)
        return (self._last_cmd_mono + self.params.wheel_timeout_s - self._wall0) * self.params.speedup

    def _controller_timeout(self) -> None:
        """The simulated controller's own stop: wheels to zero after wheel_timeout_s of silence."""
        if self.core.wheels == (0.0, 0.0) or self._last_cmd_mono is None or self.devices is not None:
            return  # (the emulated controller has its own auto-stop, set to the same time)
        silence = time.monotonic() - self._last_cmd_mono
        if silence <= self.params.wheel_timeout_s:
            return
        left, right = self.core.wheels
        self.core.wheels = (0.0, 0.0)
        self.wheel_timeouts += 1
        self.publish("event", Event(
            stamp=self.stamp(), source=self.name, kind="wheel_timeout", severity="warning",
            text=f"no wheel command for {silence * 1e3:.0f} ms: the controller stopped the wheels",
            data={"silence_ms": silence * 1e3, "timeout_ms": self.params.wheel_timeout_s * 1e3,
                  "last_command_stamp": self._last_cmd_stamp, "left": float(left), "right": float(right)}))

    def _step_realtime(self) -> str | None:
        """Advance the world to the wall clock and publish what falls due; the run's end reason, if any."""
        core, p = self.core, self.params
        target = (time.monotonic() - self._wall0) * p.speedup
        behind = target - core.world.time_s
        if behind > 0.5:  # the host stalled: do not try to catch up more than half a second
            behind = 0.5
        stop_at = self._controller_stop_time()
        if stop_at is not None and stop_at < core.world.time_s + behind:
            # the controller's own stop falls in this step (this process was held up): the world
            # moves with the old set-point only until then
            head = max(0.0, stop_at - core.world.time_s)
            if head >= p.physics_dt:
                core.advance(math.floor(head / p.physics_dt) * p.physics_dt)
                behind -= math.floor(head / p.physics_dt) * p.physics_dt
            self._controller_timeout()
        if behind >= p.physics_dt:
            core.advance(math.floor(behind / p.physics_dt) * p.physics_dt)
        self._publish_collisions()
        t = core.world.time_s
        stamp = self.stamp()
        sensors = self.devices is None  # else the emulated devices carry the ticks and the scans
        self._ticks_due = t >= self._sim_next_ticks
        if t >= self._sim_next_ticks:
            if sensors:
                self.publish("sim/wheel_ticks", core.ticks_msg(stamp))
            self._sim_next_ticks = t + 1.0 / p.ticks_hz
        if t >= self._sim_next_state:
            self.publish("sim/state", core.state_msg(stamp))
            self._sim_next_state = t + 1.0 / p.state_hz
        if p.publish_goal and time.monotonic() - self._last_goal_wall >= 1.0:
            self.publish("goal", core.goal_msg(stamp))
            self._last_goal_wall = time.monotonic()
        if t >= self._sim_next_scan:
            if sensors:
                self.publish("sim/scan", core.scan_msg(stamp))
            self._sim_next_scan = t + core.scan_period
        reason = core.finished()
        if reason is not None:
            self.publish("sim/state", core.state_msg(stamp))
        return reason

    # ------------------------------------------------------------------ commands
    def _track_wheels(self, left: float, right: float) -> None:
        """When the wheels last stopped, and the last moving set-point before that (wall clock, ns)."""
        now = time.time_ns()
        if left != 0.0 or right != 0.0:
            self.wheel_last_move_ns = now
            self.wheels_moving = True
        elif self.wheels_moving:
            self.wheels_moving = False
            self.wheel_stop_ns = now
            self.wheel_stops += 1

    def on_wheel_cmd(self, cmd: WheelCmd) -> None:
        self.commands += 1
        self._last_cmd_mono = time.monotonic()
        self._last_cmd_stamp = cmd.stamp
        if self.finished_reason is not None:
            return
        self._track_wheels(cmd.left, cmd.right)
        self.core.wheels = (cmd.left, cmd.right)
        # only a command that executes a cmd_vel answers a scan ("follow"): the motor's zero at
        # start, its deadline stop and its shutdown carry scan stamp 0, which is also the stamp of
        # the first scan of a lockstep run
        if (self.params.lockstep and self.awaiting_scan is not None and cmd.scan_stamp == self.awaiting_scan
                and cmd.reason == "follow"):
            self.lockstep_step()

    def on_goal(self, goal: Goal) -> None:
        """A goal from outside; the sim's own goal (the same goal_id) comes back here too and is ignored."""
        if self.finished_reason is not None:
            return
        with self.world_lock:
            adopted = self.core.adopt_goal(goal)
        if adopted:
            what = "a cancel" if goal.cancel else f"({goal.x:.2f}, {goal.y:.2f})"
            event = Event(stamp=self.stamp(), source=self.name, kind="goal", severity="info",
                          text=f"goal {goal.goal_id} from outside: {what}",
                          data={"goal_id": goal.goal_id, "x": goal.x, "y": goal.y, "tolerance": goal.tolerance})
            if not self.started:  # said when the run starts, once the recorder is sure to be there
                self._held_events.append(event)
                return
            self.publish("event", event)
            if not self.params.lockstep:
                self.publish("goal", self.core.goal_msg(self.stamp()))

    def on_device_wheels(self, left: float, right: float) -> None:
        """The emulated controller's wheel speeds (called on its thread, with `world_lock` held)."""
        self.commands += 1
        if self.finished_reason is None:
            self._track_wheels(left, right)
            self.core.wheels = (left, right)

    def health_extra(self) -> dict:
        s = self.core.summary()
        extra = {"sim_time_s": s["sim_time_s"], "collisions": s["collisions"], "started": self.started,
                 "finished": self.finished_reason or "", "lockstep_timeouts": self.lockstep_timeouts,
                 "commands": self.commands, "goal_id": self.core.goal_id, "wheels_moving": self.wheels_moving,
                 "wheel_stops": self.wheel_stops, "wheel_stop_ns": self.wheel_stop_ns,
                 "wheel_last_move_ns": self.wheel_last_move_ns, "wheel_timeouts": self.wheel_timeouts,
                 "resumed_from_s": -1.0 if self.resumed_from is None else self.resumed_from}
        if self.devices is not None:
            extra.update(self.devices.health())
        return extra


if __name__ == "__main__":
    raise SystemExit(SimService.cli())
