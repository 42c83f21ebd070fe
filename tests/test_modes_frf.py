"""The modal analysis against the simulator: the peak of a simulated frequency response.

Head clamped, a small sinusoidal torque at the (otherwise free) drive joint, full still-water
hydrodynamics, stepped-sine sweep. The response is the largest module-angle amplitude over the
last three drive periods. The sweep does not start from the modal prediction: a coarse grid
over 1.2-3.6 Hz (0.2 Hz steps) finds the peak, a fine grid (0.05 Hz) around it and a parabola
through the three highest log-amplitudes locate it. The linear first mode (head clamped, drive
free) must lie within 5 % of that peak (issue 3); measured: peak 1.5764 vs modal 1.5784 Hz at
10 N (-0.13 %), 2.3545 vs 2.3557 Hz at 100 N (-0.05 %), the fin's added mass on.
"""

import numpy as np
import pytest

from fishsim.body import default_fish
from fishsim.drive import TorqueDrive
from fishsim.hydro import FluidSpec
from fishsim.modes import wet_modes
from fishsim.sim import Simulator

FISH = default_fish(root="clamped")


def _amplitude(frequency: float, force: float) -> float:
    """Steady module-angle amplitude (rad) under a 0.02 N m torque drive at ``frequency`` Hz."""
    sim = Simulator(FISH, fluid=FluidSpec(), drive=TorqueDrive(0.02, frequency), forces=force, dt=4e-3)
    tr = sim.run(8.0, record_every=2)
    last = tr.t > tr.t[-1] - 3.0 / frequency
    return float(np.max(np.ptp(tr.q[last][:, -FISH.n_modules:], axis=0)) / 2)


def _response_peak(force: float) -> float:
    coarse = np.arange(1.2, 3.601, 0.2)
    best = coarse[int(np.argmax([_amplitude(f, force) for f in coarse]))]
    assert coarse[0] < best < coarse[-1], "resonance peak at the edge of the sweep"
    step = 0.05
    fine = best + step * np.arange(-4, 5)
    amp = np.array([_amplitude(f, force) for f in fine])
    k = int(np.argmax(amp))
    assert 0 < k < len(fine) - 1
    y = np.log(amp[k - 1:k + 2])
    return float(fine[k] + step * (y[0] - y[2]) / (2 * (y[0] - 2 * y[1] + y[2])))


@pytest.fixture(scope="module")
def peaks() -> dict[float, float]:
    return {force: _response_peak(force) for force in (10.0, 100.0)}


@pytest.mark.parametrize("force", [10.0, 100.0])
def test_first_mode_matches_simulated_resonance(peaks, force):
    modal = wet_modes(FISH, force, head="clamped", drive="free").frequencies[0]
    assert peaks[force] == pytest.approx(modal, rel=0.05)


def test_raising_force_raises_measured_resonance(peaks):
    """More internal force (stiffer modules) gives a higher simulated resonance (by > 0.5 Hz here)."""
    assert peaks[100.0] > peaks[10.0] + 0.5
