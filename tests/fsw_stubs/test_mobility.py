"""The mobility executive on synthetic sensors: an ideal kinematic rover (no MuJoCo)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fsw_stubs import mobility as fsw
from fsw_stubs.mobility import MobilityExecutive, Reason, SensorReadings, Status, VisualPose
from rehearsal.kinematics import mobility as kin
from rehearsal.model.frames import wrap_angle
from rehearsal.model.rover import load_rover

GEO = load_rover()


class Plant:
    """A rover that does what its wheels say: steering slews at ``steer_rate``; the body
    moves by the least-squares (forward, heading) the wheel rotations imply, scaled by
    ``1 - slip``; ``pitch_per_m`` tilts it with distance; ``blocked`` wheels do not turn;
    ``droop`` (rad/s) is a steady load on rate-servoed wheels: each turns that much slower
    than commanded (backward at a zero command), as a velocity servo under load does."""

    def __init__(self, slip=0.0, steer_rate=math.radians(30.0), pitch_per_m=0.0, blocked=False,
                 rocker=0.0, pose=(0.0, 0.0, 0.0), droop=0.0):
        self.slip, self.steer_rate, self.pitch_per_m, self.blocked = slip, steer_rate, pitch_per_m, blocked
        self.droop = droop
        self.rocker = rocker
        self.odo = fsw.OdometryEstimator(GEO)
        self.x, self.y, self.heading = pose
        self.steer, self.wheel, self.t, self.dist = np.zeros(4), np.zeros(6), 0.0, 0.0
        self.steer_log = []

    @property
    def pitch(self):
        return self.pitch_per_m * self.dist

    def readings(self, fix=None):
        return SensorReadings(self.t, self.steer.copy(), self.wheel.copy(),
                              fsw.imu_quat_from_attitude(self.heading, self.pitch, 0.0),
                              np.array([self.rocker, -self.rocker]), np.zeros(2), fix)

    def advance(self, out, dt):
        self.steer += np.clip(out.steer - self.steer, -self.steer_rate * dt, self.steer_rate * dt)
        dtheta = np.zeros(6) if self.blocked else (np.asarray(out.wheel_rates) - self.droop) * dt
        self.wheel += dtheta
        f, g = self.odo.directions(self.steer)
        (da, dpsi), *_ = np.linalg.lstsq(np.column_stack([f[:, 0], g]), GEO.wheel_radius * dtheta, rcond=None)
        da, dpsi = (1.0 - self.slip) * da, (1.0 - self.slip) * dpsi
        hm = self.heading + 0.5 * dpsi
        self.x += da * math.cos(hm) * math.cos(self.pitch)
        self.y += da * math.sin(hm) * math.cos(self.pitch)
        self.heading = float(wrap_angle(self.heading + dpsi))
        self.dist += da
        self.t += dt

    def run(self, exe, name, args, timeout=None, max_t=2000.0):
        """Closed loop at 8 Hz (pauses jump to their end); returns the last output and every one."""
        r = self.readings()
        exe.start(name, args, timeout, r)
        outs = []
        while True:
            out = exe.step(r)
            outs.append(out)
            self.steer_log.append((self.t, out.phase, self.steer.copy(), out.wheel_rates.copy()))
            if out.status is not Status.RUNNING or self.t > max_t:
                return out, outs
            dt = max(min(out.next_update, self.t + exe.params.period) - self.t, 1e-6)
            if out.hold and out.next_update > self.t + exe.params.period:
                dt = out.next_update - self.t
            self.advance(out, dt)
            fix = VisualPose(np.array([self.x, self.y, 0.0]), self.heading) if out.vo_request else None
            r = self.readings(fix)


def executive(plant, **params):
    exe = MobilityExecutive(GEO, fsw.ExecutiveParams(**params) if params else None)
    exe.initialize(plant.readings(), np.array([plant.x, plant.y, 0.0]), plant.heading)
    return exe


def test_drive_ends_on_distance_with_the_estimate():
    plant = Plant()
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": 1.0})
    assert out.status is Status.DONE and out.reason is Reason.DISTANCE_REACHED
    assert exe.estimate.position[0] == pytest.approx(1.0, abs=2e-3)
    assert plant.x == pytest.approx(1.0, abs=2e-3)
    assert plant.t == pytest.approx(1.0 / exe.params.mobility.drive_speed, abs=0.3)


def test_backward_drive():
    plant = Plant()
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": -0.5})
    assert out.reason is Reason.DISTANCE_REACHED and plant.x == pytest.approx(-0.5, abs=2e-3)


def test_arc_rates_follow_each_wheels_path_radius():
    plant = Plant()
    exe = executive(plant)
    out, outs = plant.run(exe, "ARC", {"radius": 2.0, "length": 1.0})
    assert out.reason is Reason.DISTANCE_REACHED
    assert plant.heading == pytest.approx(0.5, abs=3e-3)  # length / radius, right turn
    # in mid-drive the rates are proportional to each wheel's path radius (kinematics)
    k = kin.wheel_rates(GEO, 2.0, 1.0)
    mid = [o.wheel_rates for o in outs if o.phase == "drive"][len(outs) // 3]
    assert np.allclose(mid / np.linalg.norm(mid), k / np.linalg.norm(k), atol=2e-3)
    assert np.all(mid[:3] > mid[3:])  # left (outer) wheels faster on a right turn


def test_turn_steers_first_and_waits_for_the_steering_encoders():
    plant = Plant(steer_rate=math.radians(5.0))  # steering slower than the executive slews it
    exe = executive(plant)
    out, _ = plant.run(exe, "TURN", {"angle": math.radians(30.0)})
    assert out.reason is Reason.HEADING_REACHED
    assert plant.heading == pytest.approx(math.radians(30.0), abs=exe.params.heading_tolerance + 1e-4)
    target = kin.steering_for_turn(GEO)
    for t, phase, steer, rates in plant.steer_log:
        if np.any(np.abs(rates) > 1e-6) and phase == "turn":
            assert np.max(np.abs(steer - target)) <= exe.params.steer_tolerance + 1e-9
    steer_time = max(t for t, phase, *_ in plant.steer_log if phase == "steer")
    assert steer_time >= np.max(np.abs(target)) / math.radians(5.0) - 0.2


def test_turn_to_reaches_an_absolute_heading_the_short_way():
    plant = Plant(pose=(0.0, 0.0, math.radians(170.0)))
    exe = executive(plant)
    out, _ = plant.run(exe, "TURN_TO", {"heading": math.radians(-170.0)})
    assert out.reason is Reason.HEADING_REACHED
    assert float(wrap_angle(plant.heading - math.radians(-170.0))) == pytest.approx(0.0, abs=exe.params.heading_tolerance + 1e-4)
    assert plant.t < 15.0  # 20 deg, not 340


def test_timeout_stops_the_command_exactly_at_its_timeout():
    plant = Plant()
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": 10.0}, timeout=5.0)
    assert out.status is Status.STOPPED and out.reason is Reason.TIMEOUT
    assert plant.t == pytest.approx(5.0, abs=1e-6)
    assert np.allclose(out.wheel_rates, 0.0, atol=1e-3) and out.hold


def test_executive_limit_when_no_timeout_and_the_wheels_cannot_turn():
    plant = Plant(blocked=True)
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": 0.5})
    assert out.reason is Reason.EXECUTIVE_LIMIT
    nominal = 0.5 / exe.params.mobility.drive_speed
    assert plant.t >= exe.params.limit_factor * nominal


#: A wheel's servo droop holding the rover on 15 deg along the fall line, rad/s: the
#: 3.9 N m per wheel measured in deep-sim over the drive servo's kv of 60 N m s/rad.
LOAD = 0.065


def hold_for(plant, exe, seconds):
    """The executive holding the wheels, no command running, at 8 Hz."""
    for _ in range(int(round(seconds / exe.params.period))):
        out = exe.hold(plant.readings())
        plant.advance(out, exe.params.period)


def test_drive_ends_on_distance_under_a_steady_wheel_load():
    for distance in (1.0, -1.0):  # against the load, and with it
        plant = Plant(droop=math.copysign(LOAD, distance))
        exe = executive(plant)
        out, _ = plant.run(exe, "DRIVE", {"distance": distance})
        assert out.reason is Reason.DISTANCE_REACHED
        assert plant.t == pytest.approx(1.0 / exe.params.mobility.drive_speed, abs=0.5) and plant.dist == pytest.approx(distance, abs=2e-3)
    # a P loop alone stands LOAD / K (4 mm) off its profile: never within distance_tolerance
    plant = Plant(droop=LOAD)
    exe = executive(plant, wheel_integral_gain=0.0)
    out, _ = plant.run(exe, "DRIVE", {"distance": 1.0})
    assert out.reason is Reason.EXECUTIVE_LIMIT


@pytest.mark.parametrize("ki", [None, 0.0], ids=["PI", "P"])
def test_held_wheels_carry_the_load_when_commands_start_and_end(ki):
    plant = Plant(droop=LOAD)
    exe = executive(plant, **({} if ki is None else {"wheel_integral_gain": ki}))
    hold_for(plant, exe, 10.0)
    held = plant.dist
    plant.run(exe, "DRIVE", {"distance": 0.3})
    done = plant.dist
    hold_for(plant, exe, 10.0)
    rolled = plant.dist - done
    if ki is None:
        assert abs(held) < 1e-4 and done == pytest.approx(0.3, abs=2e-3) and abs(rolled) < 1e-4
        assert np.allclose(exe._wheel_integral, LOAD, atol=1e-3)  # the integral is the load
    else:  # the P hold stands off by the load, and rolls back by it when re-based at the stop
        assert held < -3e-3 and rolled < -3e-3


def test_wheel_integral_is_clamped_for_blocked_wheels():
    plant = Plant(blocked=True)
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": 0.5})
    assert out.reason is Reason.EXECUTIVE_LIMIT
    assert np.max(np.abs(exe._wheel_integral)) == pytest.approx(exe.params.wheel_integral_limit)
    with pytest.raises(ValueError):
        fsw.ExecutiveParams(wheel_integral_gain=-1.0)


def test_tilt_limit_stops_the_drive():
    plant = Plant(pitch_per_m=math.radians(40.0))  # 30 deg after 0.75 m
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": 2.0})
    assert out.status is Status.STOPPED and out.reason is Reason.TILT_LIMIT
    assert plant.dist == pytest.approx(0.75, abs=0.02)


def test_suspension_limit_stops_the_drive():
    plant = Plant(rocker=GEO.rocker_range[0, 1] - math.radians(0.5))
    exe = executive(plant)
    out, _ = plant.run(exe, "DRIVE", {"distance": 1.0})
    assert out.reason is Reason.SUSPENSION_LIMIT and plant.dist < 0.01


def test_wait_is_one_pause_to_its_end():
    plant = Plant()
    exe = executive(plant)
    out, outs = plant.run(exe, "WAIT", {"duration": 600.0})
    assert out.reason is Reason.DURATION_ELAPSED and plant.t == pytest.approx(600.0)
    assert len(outs) <= 3


def test_goto_waypoint_reaches_the_target():
    plant = Plant()
    exe = executive(plant)
    out, _ = plant.run(exe, "GOTO_WAYPOINT", {"x": 2.0, "y": 1.5, "tolerance": 0.05, "step": None})
    assert out.reason is Reason.WAYPOINT_REACHED
    assert math.hypot(plant.x - 2.0, plant.y - 1.5) <= 0.05 + 2e-3


def test_visual_odometry_corrects_slip_that_wheel_odometry_misses():
    target = {"x": 2.0, "y": 0.0, "tolerance": 0.05, "step": None}
    blind = Plant(slip=0.2)
    exe = executive(blind)
    out, _ = blind.run(exe, "GOTO_WAYPOINT", target)
    assert out.reason is Reason.WAYPOINT_REACHED and blind.x == pytest.approx(1.6, abs=0.03)  # believes 2.0

    seeing = Plant(slip=0.2)
    exe = executive(seeing)
    exe.visodom = True
    out, outs = seeing.run(exe, "GOTO_WAYPOINT", target)
    assert out.reason is Reason.WAYPOINT_REACHED and exe.vo_updates >= 3
    assert math.hypot(seeing.x - 2.0, seeing.y) <= 0.05 + 2e-3
    assert any(o.vo_request for o in outs)
    assert seeing.t > exe.vo_updates * exe.params.vo_update_time  # VO is slow


def test_visual_odometry_cuts_drives_into_steps():
    plant = Plant()
    exe = executive(plant)
    exe.visodom = True
    out, outs = plant.run(exe, "DRIVE", {"distance": 2.0})
    assert out.reason is Reason.DISTANCE_REACHED
    assert exe.vo_updates == math.ceil(2.0 / exe.params.vo_max_step)


def test_odometry_and_imu_conventions():
    odo = fsw.OdometryEstimator(GEO)
    for h, p, r in [(0.3, -0.2, 0.1), (-2.9, 0.4, -0.7)]:
        assert np.allclose(fsw.imu_attitude(fsw.imu_quat_from_attitude(h, p, r)), (h, p, r), atol=1e-12)
    base = SensorReadings(0.0, np.zeros(4), np.zeros(6), fsw.imu_quat_from_attitude(0.5, 0.0, 0.0), np.zeros(2),
                          np.zeros(2))
    odo.reset(base, np.zeros(3), 0.5)
    rolled = replace_wheels(base, np.full(6, 1.0 / GEO.wheel_radius), t=20.0)
    inc = odo.update(rolled)
    assert inc.forward == pytest.approx(1.0) and inc.heading == pytest.approx(0.0)
    assert np.allclose(odo.estimate.position[:2], [math.cos(0.5), math.sin(0.5)])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.6, 0.6), min_size=4, max_size=4), st.lists(st.floats(-0.6, 0.6), min_size=4, max_size=4),
       st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6), st.tuples(*[st.floats(-0.5, 0.5)] * 5),
       st.floats(-3.0, 3.0), st.floats(-1.0, 1.0))
def test_odometry_update_is_the_documented_least_squares(steer0, steer1, dtheta, attitudes, heading, offset):
    """The update (written out on Python numbers, every update of deep-sim) against the
    module docstring's equations in numpy: da and the wheels' own dpsi by least squares
    on the mean steering's directions, C moved along the mid-update x axis, the origin
    C - R c with R = frames.rotation_from_euler."""
    from rehearsal.model import frames

    p0, r0, dh, p1, r1 = attitudes
    odo = fsw.OdometryEstimator(GEO)
    first = SensorReadings(0.0, np.array(steer0), np.zeros(6), fsw.imu_quat_from_attitude(heading, p0, r0),
                           np.zeros(2), np.zeros(2))
    odo.reset(first, np.array([1.0, -2.0, 0.3]), heading + offset)
    before = odo.estimate
    h1 = heading + dh
    second = SensorReadings(0.125, np.array(steer1), np.array(dtheta), fsw.imu_quat_from_attitude(h1, p1, r1),
                            np.zeros(2), np.zeros(2))
    inc = odo.update(second)
    # the reference: numpy on the same readings; the directions from the geometry: each corner
    # wheel turned by its signed steering, g its lever about C turned by 90 deg, dotted with f
    steer = 0.5 * (np.array(steer0) + np.array(steer1))
    delta = np.zeros(6)
    delta[list(fsw._CORNER_INDEX)] = odo.steer_sign * steer
    f = np.column_stack([np.cos(delta), np.sin(delta)])
    lever = (odo.wheel_xy - odo.center) @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    g = np.sum(lever * f, axis=1)
    f_odo, g_odo = odo.directions(steer)
    assert np.allclose(f_odo, f, atol=1e-15) and np.allclose(g_odo, g, atol=1e-15)
    rolled = GEO.wheel_radius * np.array(dtheta)
    dpsi = float(wrap_angle(dh))
    da = float(f[:, 0] @ (rolled - dpsi * g) / (f[:, 0] @ f[:, 0]))
    (_, dpsi_wheels), *_ = np.linalg.lstsq(np.column_stack([f[:, 0], g]), rolled, rcond=None)
    c = odo.axle_center
    R0 = frames.rotation_from_euler(heading + offset, p0, r0)
    R1 = frames.rotation_from_euler(h1 + offset, p1, r1)
    hm, pm = heading + offset + 0.5 * dpsi, 0.5 * (p0 + p1)
    x_axis = np.array([math.cos(hm) * math.cos(pm), math.sin(hm) * math.cos(pm), -math.sin(pm)])
    origin = before.position + R0 @ c + da * x_axis - R1 @ c
    assert inc.forward == pytest.approx(da, abs=1e-12) and inc.heading == pytest.approx(dpsi, abs=1e-12)
    assert inc.wheel_heading == pytest.approx(dpsi_wheels, abs=1e-9)
    assert np.allclose(before.position, [1.0, -2.0, 0.3], atol=1e-12)
    assert np.allclose(odo.estimate.position, origin, atol=1e-12)
    assert inc.origin_forward == pytest.approx(float((origin - before.position) @ x_axis), abs=1e-12)
    assert odo.estimate.heading == pytest.approx(float(wrap_angle(h1 + offset)), abs=1e-12)


def replace_wheels(r, wheel, t):
    return SensorReadings(t, r.steer, wheel, r.imu_quat, r.rocker, r.bogie)


# --- the directed-mode waypoint logic ------------------------------------------------------

def test_waypoint_primitive_cases():
    nxt = fsw.next_waypoint_primitive
    assert nxt((0.0, 0.0, 0.0), (0.1, 0.0), 0.25) == ("done",)
    kind, angle = nxt((0.0, 0.0, 0.0), (0.0, 3.0), 0.25)
    assert kind == "turn" and angle == pytest.approx(math.pi / 2)  # east is clockwise of north
    assert nxt((0.0, 0.0, 0.0), (3.0, 0.0), 0.25) == ("drive", fsw.DEFAULT_WAYPOINT_STEP)
    assert nxt((0.0, 0.0, 0.0), (3.0, 0.0), 0.25, step=5.0) == ("drive", 3.0)
    kind, angle = nxt((0.0, 0.0, 0.0), (3.0, 0.1), 0.25, step=5.0)  # 1.9 deg off, miss 0.1 m
    assert kind == "drive"
    kind, angle = nxt((0.0, 0.0, 0.0), (3.0, 0.2), 0.25, step=5.0)  # 3.8 deg off, but misses by 0.2 > 0.125
    assert kind == "turn"
    with pytest.raises(ValueError):
        nxt((0.0, 0.0, 0.0), (3.0, 0.0), 0.0)


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-20, 20), y=st.floats(-20, 20), h=st.floats(-math.pi, math.pi),
       tol=st.floats(0.01, 1.0), step=st.one_of(st.none(), st.floats(0.1, 5.0)),
       heading_error=st.floats(-0.0017, 0.0017))
def test_waypoint_logic_converges(x, y, h, tol, step, heading_error):
    """Executed with the executive's turn accuracy (0.1 deg) on every turn, the loop arrives."""
    pose, target = np.array([0.0, 0.0, h]), (x, y)
    drives = math.ceil(math.hypot(x, y) / (step or fsw.DEFAULT_WAYPOINT_STEP))
    for _ in range(2 * drives + 10):  # a turn per drive at most, and a few to finish
        prim = fsw.next_waypoint_primitive(pose, target, tol, step=step)
        if prim[0] == "done":
            break
        if prim[0] == "turn":
            pose[2] = float(wrap_angle(pose[2] + prim[1] + heading_error))
        else:
            pose[:2] += prim[1] * np.array([math.cos(pose[2]), math.sin(pose[2])])
    else:
        pytest.fail("waypoint logic did not converge")
    assert math.hypot(pose[0] - x, pose[1] - y) <= tol


# --- the VO slip check (VISODOM slip_limit=) on a slipping plant ---------------------------

def test_slip_check_stops_a_drive_past_the_limit():
    """Odometry over-reports progress by the slip; the first VO fix measures it."""
    plant = Plant(slip=0.45)
    exe = executive(plant)
    exe.set_visodom(True, 0.4)
    out, _ = plant.run(exe, "DRIVE", {"distance": 2.0})
    assert out.status is Status.STOPPED and out.reason is Reason.SLIP_LIMIT
    assert exe.vo_updates == 1 and exe.vo_slips == [pytest.approx(0.45, abs=0.01)]
    assert plant.dist == pytest.approx(2.0 / 3.0 * 0.55, abs=0.01)  # one of three VO steps, 45 % lost


def test_slip_check_below_the_limit_lets_the_drive_finish():
    plant = Plant(slip=0.2)
    exe = executive(plant)
    exe.set_visodom(True, 0.4)
    out, _ = plant.run(exe, "DRIVE", {"distance": 2.0})
    assert out.reason is Reason.DISTANCE_REACHED and len(exe.vo_slips) == 3
    assert np.allclose(exe.vo_slips, 0.2, atol=0.01)


def test_slip_check_not_armed_and_turns_measure_nothing():
    plant = Plant(slip=0.6)
    exe = executive(plant)
    exe.set_visodom(True)  # VO on, no limit: it measures, never stops
    out, _ = plant.run(exe, "DRIVE", {"distance": 1.0})
    assert out.reason is Reason.DISTANCE_REACHED and exe.vo_slips[0] == pytest.approx(0.6, abs=0.01)
    exe.set_visodom(True, 0.1)
    out, _ = plant.run(exe, "TURN", {"angle": math.radians(30.0)})
    assert out.reason is Reason.HEADING_REACHED and exe.vo_slips == []  # no travel to measure
    with pytest.raises(ValueError):
        exe.set_visodom(True, 0.0)
    exe.set_visodom(False, 0.4)
    assert exe.slip_limit is None


def test_visual_odometry_on_vs_off_on_a_slipping_climb():
    """A 3 m GOTO_WAYPOINT up a climb (pitch growing with distance) with 30 % slip: the
    odometer alone stops 30 % short; VO's corrected steps arrive, with more steps,
    distance and time; the slip check at 0.4 lets it through, at 0.25 stops it."""
    target = {"x": 3.0, "y": 0.0, "tolerance": 0.05, "step": 0.6}
    blind = Plant(slip=0.3, pitch_per_m=0.05)
    exe = executive(blind)
    out, _ = blind.run(exe, "GOTO_WAYPOINT", target)
    assert out.reason is Reason.WAYPOINT_REACHED and exe.estimate.position[0] == pytest.approx(3.0, abs=0.05)
    assert 3.0 - blind.x == pytest.approx(0.3 * 3.0, abs=0.1)
    blind_wheels, blind_t = blind.dist / 0.7, blind.t

    seeing = Plant(slip=0.3, pitch_per_m=0.05)
    exe = executive(seeing)
    exe.set_visodom(True, 0.4)
    out, _ = seeing.run(exe, "GOTO_WAYPOINT", target)
    assert out.reason is Reason.WAYPOINT_REACHED and math.hypot(seeing.x - 3.0, seeing.y) <= 0.05 + 2e-3
    assert seeing.dist / 0.7 > blind_wheels + 0.7  # the wheels turned the slip's worth more
    assert exe.vo_updates >= 6 and seeing.t > blind_t + exe.vo_updates * exe.params.vo_update_time
    assert np.allclose(exe.vo_slips, 0.3, atol=0.02)

    stopped = Plant(slip=0.3, pitch_per_m=0.05)
    exe = executive(stopped)
    exe.set_visodom(True, 0.25)
    out, _ = stopped.run(exe, "GOTO_WAYPOINT", target)
    assert out.reason is Reason.SLIP_LIMIT and exe.vo_updates == 1


def test_a_failed_vo_update_leaves_the_wheel_odometry_estimate():
    plant = Plant(slip=0.3)
    exe = executive(plant)
    exe.set_visodom(True, 0.4)
    r = plant.readings()
    exe.start("DRIVE", {"distance": 0.5}, None, r)
    while True:  # every fix fails: no correction, nothing measured
        out = exe.step(r)
        if out.status is not Status.RUNNING:
            break
        dt = max(min(out.next_update, plant.t + exe.params.period) - plant.t, 1e-6)
        if out.hold and out.next_update > plant.t + exe.params.period:
            dt = out.next_update - plant.t
        plant.advance(out, dt)
        r = plant.readings(None)
    assert out.reason is Reason.DISTANCE_REACHED and exe.vo_updates == 0 and exe.vo_slips == []
    assert exe.estimate.position[0] == pytest.approx(0.5, abs=0.01)  # odometry: the commanded 0.5 m
    assert plant.x == pytest.approx(0.35, abs=0.01)
