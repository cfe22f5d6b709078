"""The simulated operator's hand (plugins/hg_sim/hand.py): ideal by default, compliant on request.

The operator is driven here without physics, over scripted TCP trajectories: a tool that stands
still, one that moves at constant speed, and a crude admittance (v = F / 100 N·s/m,
omega = M / 2 N·m·s/rad) that lets every shipped scenario run through its phases.
"""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hg_sim.hand import HandConfig
from hg_sim.operator import Operator, Scenario

from hgcli.api import ConfigError, exp_so3, load_config, validate

ROOT = Path(__file__).resolve().parent.parent
#: The shipped scenarios that leave the hand at its default (the ideal operator); the others
#: (a ``[hand]`` table: paper-grip-3cm) are the realistic hand by design.
SCENARIOS = sorted(
    p for p in (ROOT / "configs" / "scenarios").glob("*.toml") if "\n[hand]" not in p.read_text()
)
REFERENCE_COMMIT = "7b2b7bfa81f8e38d0b7713cf0de51b90a4df9865"
"""The last version of operator.py before the hand model: an ideal force source at the grip."""

DT = 0.001  # the control period the operator is called at [s]
SETTLE = 0.2  # [s] before the phase starts
K_ADMITTANCE = 100.0  # [N·s/m] of the scripted admittance
K_ROTATION = 2.0  # [N·m·s/rad]


def reference_operator_module() -> types.ModuleType:
    try:
        source = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{REFERENCE_COMMIT}:plugins/hg_sim/operator.py"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("the reference operator needs the git history of the checkout")
    module = types.ModuleType("reference_operator")
    sys.modules[module.__name__] = module  # pydantic resolves the annotations through it
    exec(compile(source, "reference_operator.py", "exec"), module.__dict__)
    return module


def push(hand: HandConfig | None = None, **phase: Any) -> Scenario:
    """One long push along base +y: no taper, no off-axis force, no tremor unless asked."""
    fields = dict(
        kind="push", direction=[0.0, 1.0, 0.0], magnitude=15.0, target=100.0, timeout=1e6,
        onset=0.0, approach=0.0, off_axis=0.0, tremor=0.0, tremor_moment=0.0,
    )  # fmt: skip
    fields.update(phase)
    return Scenario(
        name="push", settle=SETTLE, phases=[fields], hand=hand if hand is not None else HandConfig()
    )


def play(
    operator: Operator,
    duration: float,
    velocity: Any = lambda t: np.zeros(3),
    R_tcp: np.ndarray | None = None,
    dt: float = DT,
) -> tuple[np.ndarray, list[Any]]:
    """Call the operator every dt over a TCP that moves at velocity(t) [m/s]."""
    R = np.eye(3) if R_tcp is None else R_tcp
    p = np.array([0.5, 0.0, 0.4])
    times, out = [], []
    for k in range(round(duration / dt)):
        t = k * dt
        out.append(operator.wrench(t, p.copy(), R))
        times.append(t)
        p = p + dt * np.asarray(velocity(t))
    return np.array(times), out


def rise_time(t: np.ndarray, f: np.ndarray, final: float) -> float:
    """10 % to 90 % rise time [s] of f towards final."""
    return float(t[np.argmax(f >= 0.9 * final)] - t[np.argmax(f >= 0.1 * final)])


# -- the defaults are today's operator -----------------------------------------------------------


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_defaults_reproduce_the_ideal_operator(path: Path) -> None:
    reference = reference_operator_module()
    scenario = load_config(Scenario, path)
    assert scenario.hand == HandConfig()
    old = reference.Operator(
        reference.Scenario.model_validate(scenario.model_dump(exclude={"hand"})), 5
    )
    new = Operator(scenario, 5, grip_in_tcp=[0.0, 0.0, -0.05])
    p, R = np.array([0.5, 0.0, 0.4]), np.eye(3)
    t = 0.0
    for k in range(round(8.0 / DT)):
        t = k * DT
        a, b = new.wrench(t, p, R), old.wrench(t, p, R)
        assert np.array_equal(a.force, b.force), t
        assert np.array_equal(a.moment, b.moment), t
        assert (a.events, a.done) == (b.events, b.done), t
        # The ideal hand holds the tool at the grip point, with no moment of its own.
        np.testing.assert_array_equal(a.contact, p + R @ [0.0, 0.0, -0.05])
        np.testing.assert_array_equal(a.couple, a.moment)
        if a.done:
            break
        p = p + DT * a.force / K_ADMITTANCE
        R = exp_so3(DT * a.moment / K_ROTATION) @ R
    assert t > 1.0


# -- the compliant hand: lag and settling ------------------------------------------------------


def test_steady_push_on_moving_tool_settles_to_the_intended_force() -> None:
    tau = HandConfig().regulation_time
    onset, start_moving = 0.5, SETTLE + 0.3
    operator = Operator(push(HandConfig(model="compliant"), onset=onset))

    def velocity(t: float) -> np.ndarray:  # the tool starts moving mid-ramp, then keeps 0.1 m/s
        return np.array([0.0, 0.1 if t >= start_moving else 0.0, 0.0])

    t, out = play(operator, SETTLE + onset + 6 * tau + 0.01, velocity)
    error = np.array([np.linalg.norm(w.force - w.intended) for w in out])
    ramp_end = SETTLE + onset
    np.testing.assert_allclose(out[-1].intended, [0.0, 15.0, 0.0])
    # The hand lags the ramp (3.9 N behind at its end): the settling below is not vacuous.
    assert error[np.searchsorted(t, ramp_end)] > 2.0
    # Four regulation times after the ramp: 0.065 N.
    assert error[np.searchsorted(t, ramp_end + 4 * tau)] < 0.15
    assert error[-1] < 0.02


@pytest.mark.parametrize("tau", [0.1, 0.2])
def test_applied_force_lags_a_step_by_the_regulation_time(tau: float) -> None:
    compliant = HandConfig(model="compliant", regulation_time=tau)
    t, out = play(Operator(push(compliant)), SETTLE + 10 * tau)
    fy = np.array([w.force[1] for w in out])
    rise = rise_time(t[t >= SETTLE], fy[t >= SETTLE], 15.0)
    first_order = tau * np.log(9.0)  # 10-90 % of a first-order lag
    assert 0.35 * first_order < rise < 2.0 * first_order, rise  # 0.69x and 0.92x here
    np.testing.assert_allclose(fy[-1], 15.0, atol=1e-3)
    # Negative control: the ideal hand applies the whole step at once.
    t, out = play(Operator(push(HandConfig())), SETTLE + 0.1)
    fy = np.array([w.force[1] for w in out])
    assert fy[np.searchsorted(t, SETTLE)] == 15.0


def test_a_jerk_of_the_tool_rings_the_compliant_hand() -> None:
    """The hand's mass on the arm's spring: a sudden tool motion shakes the applied force."""
    cfg = HandConfig(model="compliant", damping_ratio=0.3)
    jerk = SETTLE + 1.5
    t, out = play(Operator(push(cfg)), jerk + 1.0, lambda t: [0.0, 0.1 if t >= jerk else 0.0, 0.0])
    fy = np.array([w.force[1] for w in out])
    after = fy[t > jerk + 0.05] - 15.0
    crossings = np.count_nonzero(np.diff(np.sign(after)) != 0)
    assert crossings >= 3  # rings at sqrt(k/m) / 2 pi = 3.6 Hz
    assert abs(fy[-1] - 15.0) < 0.05


# -- the contact point off the grip -----------------------------------------------------------


def Rz(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_contact_3_cm_off_the_grip_is_a_0_45_Nm_moment() -> None:
    # TCP x is base y: a contact 3 cm along TCP x is 3 cm along base y from the grip. A 15 N push
    # along base x there turns the tool about base -z: (0, 0.03, 0) x (15, 0, 0) = (0, 0, -0.45).
    grip_in_tcp = np.array([0.0, 0.0, -0.05])
    hand = HandConfig(contact_offset=[0.03, 0.0, 0.0])
    operator = Operator(push(hand, direction=[1.0, 0.0, 0.0]), grip_in_tcp=grip_in_tcp)
    p_tcp = np.array([0.5, 0.0, 0.4])
    w = operator.wrench(SETTLE + 0.1, p_tcp, Rz(90.0))
    np.testing.assert_allclose(w.force, [15.0, 0.0, 0.0])
    np.testing.assert_allclose(w.moment, [0.0, 0.0, -0.45], atol=1e-12)
    p_grip = p_tcp + Rz(90.0) @ grip_in_tcp
    np.testing.assert_allclose(w.contact, p_grip + [0.0, 0.03, 0.0], atol=1e-15)
    np.testing.assert_allclose(w.couple, 0.0)
    # The two ways to apply it are one load: about any point (here a centre of mass).
    com = np.array([0.49, 0.02, 0.33])
    np.testing.assert_allclose(
        w.moment + np.cross(p_grip - com, w.force),
        w.couple + np.cross(w.contact - com, w.force),
        atol=1e-12,
    )
    # Negative control: a contact at the grip gives no moment.
    at_grip = Operator(push(HandConfig(), direction=[1.0, 0.0, 0.0]), grip_in_tcp=grip_in_tcp)
    np.testing.assert_array_equal(at_grip.wrench(SETTLE + 0.1, p_tcp, Rz(90.0)).moment, 0.0)


def test_compliant_hand_off_the_grip_settles_to_the_same_moment() -> None:
    hand = HandConfig(model="compliant", contact_offset=[0.03, 0.0, 0.0])
    _, out = play(Operator(push(hand, direction=[1.0, 0.0, 0.0])), SETTLE + 2.0, R_tcp=Rz(90.0))
    np.testing.assert_allclose(out[-1].moment, [0.0, 0.0, -0.45], atol=1e-4)


def test_a_distance_takes_a_direction_from_the_seed() -> None:
    def offset(seed: int) -> np.ndarray:
        return Operator(push(HandConfig(contact_offset=0.015)), seed).hand.offset_in_tcp

    np.testing.assert_allclose(np.linalg.norm(offset(1)), 0.015)
    np.testing.assert_array_equal(offset(1), offset(1))
    assert not np.allclose(offset(1), offset(2))


def test_wander_moves_the_contact_slowly_within_bounds() -> None:
    amplitude, time_scale, dt = 0.005, 2.0, 0.01
    hand = HandConfig(wander=amplitude, wander_time=time_scale)
    _, out = play(Operator(push(hand)), SETTLE + 300.0, dt=dt)
    drift = np.array([w.contact for w in out]) - [0.5, 0.0, 0.4]  # the grip is at the TCP here
    size = np.linalg.norm(drift, axis=1)
    assert size.max() <= 2 * amplitude + 1e-12
    assert 0.7 * amplitude < np.sqrt(np.mean(size**2)) < 1.3 * amplitude

    # Low-passed: correlated over the time scale (exp(-1) = 0.37), forgotten after five.
    def correlation(lag: float) -> float:
        n = round(lag / dt)
        return float(np.sum(drift[:-n] * drift[n:]) / np.sum(drift * drift))

    assert 0.2 < correlation(time_scale) < 0.55
    assert abs(correlation(5 * time_scale)) < 0.15
    # Negative control: no wander, the contact stays put.
    _, out = play(Operator(push(HandConfig())), SETTLE + 1.0, dt=dt)
    assert all(np.array_equal(w.contact, [0.5, 0.0, 0.4]) for w in out)


# -- involuntary moments -----------------------------------------------------------------------


def test_involuntary_moments_have_the_configured_rms() -> None:
    amplitude = 0.2
    hand = HandConfig(involuntary_moment=amplitude, involuntary_time=0.5)
    held_push = push(hand, onset=0.5, timeout=100.0).phases[0]
    scenario = Scenario(name="hold", settle=SETTLE, phases=[held_push, {"kind": "rest"}], hand=hand)
    t, out = play(Operator(scenario), SETTLE + 102.0, dt=0.004)
    on = np.array([w.on_tool for w in out])
    m = np.array([np.linalg.norm(w.moment) for w in out])
    held = (t > SETTLE + 0.5) & on
    rms = np.sqrt(np.mean(m[held] ** 2))
    assert abs(rms - amplitude) < 0.3 * amplitude, rms
    # Zero when the hand is off the tool (the settle and the rest after the push).
    assert not on[-1] and np.all(m[~on] == 0.0)
    # Negative control: none configured, none applied.
    _, out = play(Operator(push(HandConfig())), SETTLE + 5.0, dt=0.004)
    assert all(not np.any(w.moment) for w in out)


# -- tremor --------------------------------------------------------------------------------------


def tremor_peak_hz(hand: HandConfig) -> float:
    duration = 10.0
    t, out = play(Operator(push(hand, tremor=0.5)), SETTLE + duration)
    f = np.array([w.force for w in out])[t > SETTLE + 1.0]
    f = f - f.mean(axis=0)
    window = np.hanning(len(f))[:, None]
    spectrum = np.sum(np.abs(np.fft.rfft(f * window, axis=0)) ** 2, axis=1)
    hz = np.fft.rfftfreq(len(f), DT)
    above = hz > 1.0  # the compliant hand's settling is below
    return float(hz[above][np.argmax(spectrum[above])])


@pytest.mark.parametrize("model", ["ideal", "compliant"])
def test_tremor_peak_is_inside_the_configured_band(model: str) -> None:
    low, high = 4.0, 5.0
    assert low <= tremor_peak_hz(HandConfig(model=model, tremor_band=[low, high])) <= high
    # Negative control: the default band, 8-12 Hz.
    default = tremor_peak_hz(HandConfig(model=model))
    assert 8.0 <= default <= 12.0


def test_hand_tremor_overrides_every_phase() -> None:
    def tremor_rms(hand: HandConfig) -> float:
        _, out = play(Operator(push(hand, tremor=0.5), 3), SETTLE + 5.0)
        f = np.array([w.force - w.intended for w in out])
        return float(np.sqrt(np.mean(np.sum(f**2, axis=1))))

    phase_own = tremor_rms(HandConfig())
    assert phase_own > 0.2
    np.testing.assert_allclose(tremor_rms(HandConfig(tremor=1.0)), 2.0 * phase_own, rtol=1e-9)
    assert tremor_rms(HandConfig(tremor=0.0)) == 0.0


# -- configuration -----------------------------------------------------------------------------


def scenario_data(**hand: Any) -> dict[str, Any]:
    return {"name": "s", "phases": [{"kind": "rest"}], "hand": hand}


@pytest.mark.parametrize("stiffness", [0.0, -500.0])
def test_non_positive_stiffness_is_a_one_line_error(stiffness: float) -> None:
    with pytest.raises(ConfigError) as err:
        validate(Scenario, scenario_data(model="compliant", stiffness=stiffness), "s.toml")
    assert err.value.problems == ["hand.stiffness: Input should be greater than 0"]
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("hand", "field"),
    [
        ({"stiffness": float("inf")}, "hand.stiffness"),
        ({"regulation_time": 0.0}, "hand.regulation_time"),
        ({"contact_offset": [0.0, 0.04, 0.0]}, "hand.contact_offset"),
        ({"contact_offset": -0.01}, "hand.contact_offset"),
        ({"tremor_band": [12.0, 8.0]}, "hand.tremor_band"),
        ({"model": "robotic"}, "hand.model"),
        ({"stifness": 500.0}, "hand.stifness"),
    ],
)
def test_bad_hand_fields_name_the_field(hand: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError) as err:
        validate(Scenario, scenario_data(**hand), "s.toml")
    assert all(line.startswith(field) for line in err.value.problems), err.value.problems


def test_realistic_hand_in_a_scenario_file(tmp_path: Path) -> None:
    import tomli_w

    realistic = HandConfig.REALISTIC
    assert HandConfig.realistic() == realistic and realistic.model == "compliant"
    paper = load_config(Scenario, ROOT / "configs" / "scenarios" / "paper.toml")
    data = paper.model_dump(exclude_none=True)
    data["hand"] = realistic.model_dump(exclude_none=True)
    path = tmp_path / "paper-realistic.toml"
    path.write_text(tomli_w.dumps(data))
    scenario = load_config(Scenario, path)
    assert scenario.hand == realistic

    def run(seed: int) -> np.ndarray:
        operator = Operator(scenario, seed, grip_in_tcp=[0.0, 0.0, -0.05])
        p, R = np.array([0.5, 0.0, 0.4]), np.eye(3)
        rows = []
        for k in range(round(6.0 / DT)):
            w = operator.wrench(k * DT, p, R)
            rows.append(np.concatenate([w.force, w.moment, w.contact]))
            p = p + DT * w.force / K_ADMITTANCE
            R = exp_so3(DT * w.moment / K_ROTATION) @ R
        return np.array(rows)

    a = run(1)
    assert np.all(np.isfinite(a))
    assert np.abs(a[:, 1]).max() > 10.0  # it pushed
    np.testing.assert_array_equal(a, run(1))  # deterministic per seed
    assert not np.array_equal(a, run(2))
