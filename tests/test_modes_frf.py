"""The modal analysis against the simulator: the peak of a simulated frequency response.

Head clamped, a small sinusoidal torque at the (otherwise free) drive joint, full still-water
hydrodynamics, stepped-sine sweep. The response is the largest module-angle amplitude over the
last three drive periods. The sweep does not start from the modal prediction: a coarse grid
over 1.2-3.6 Hz (0.2 Hz steps) finds the peak, a fine grid (0.05 Hz) around it and a parabola
through the three highest log-amplitudes locate it. The linear first mode (head clamped, drive
free) must lie within 5 % of that peak (issue 3); measured: peak 1.5764 vs modal 1.5784 Hz at
10 N (-0.13 %), 2.3545 vs 2.3557 Hz at 100 N (-0.05 %), the fin's added mass on. The sweep is
fishsim.verify.references.frf_peak, shared with ``fishsim verify``.
"""

import pytest

from fishsim.body import default_fish
from fishsim.modes import wet_modes
from fishsim.verify.references import frf_peak

FISH = default_fish(root="clamped")


@pytest.fixture(scope="module")
def peaks() -> dict[float, float]:
    return {force: frf_peak(FISH, force)[0] for force in (10.0, 100.0)}


@pytest.mark.parametrize("force", [10.0, 100.0])
def test_first_mode_matches_simulated_resonance(peaks, force):
    modal = wet_modes(FISH, force, head="clamped", drive="free").frequencies[0]
    assert peaks[force] == pytest.approx(modal, rel=0.05)


def test_raising_force_raises_measured_resonance(peaks):
    """More internal force (stiffer modules) gives a higher simulated resonance (by > 0.5 Hz here)."""
    assert peaks[100.0] > peaks[10.0] + 0.5
