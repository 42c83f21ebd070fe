"""Wet modal analysis: closed forms, boundary conditions, band and force matching."""

import dataclasses

import numpy as np
import pytest

from fishsim.body import default_fish
from fishsim.hydro import FluidSpec
from fishsim.modes import (
    FrequencyOutOfBandError,
    ModalAnalysis,
    match_forces,
    plan_forces,
    tunable_band,
    wet_modes,
)


@pytest.fixture(scope="module")
def fish():
    return default_fish()


def test_one_module_closed_form():
    """N = 1, head clamped, drive held: omega = sqrt(K / I_wet) with I_wet by hand (1e-12 rel).

    I_wet about the module joint = segment 1 (I_c + m (L/2)^2), fin (thin plate I_c + m d^2),
    the segment's strip added mass m_a (L^2/12 + (L/2)^2), m_a = C_a rho pi d^2 L / 4, and the
    fin's strip added mass (on by default) m_f (c^2/12 + (L + c/2)^2), m_f = C_a rho pi s^2 c / 4.
    """
    spec = default_fish(n_modules=1, root="clamped")
    masses, inertias = spec.body_mass_properties()
    length = spec.segment_lengths[-1]
    depth = spec.body_depths[-1]
    fin = spec.fin
    i_body = inertias[-1] + masses[-1] * (length / 2) ** 2
    i_fin = fin.mass * fin.chord**2 / 12 + fin.mass * (length + fin.chord / 2) ** 2
    fluid = FluidSpec()
    m_a = fluid.added_mass_coefficient * fluid.density * np.pi * depth**2 / 4 * length
    i_added = m_a * (length**2 / 12 + (length / 2) ** 2)
    m_f = fluid.added_mass_coefficient * fluid.density * np.pi * fin.span**2 / 4 * fin.chord
    i_added += m_f * (fin.chord**2 / 12 + (length + fin.chord / 2) ** 2)
    g = spec.modules[0].geometry
    for f in (10.0, 55.0, 100.0):
        k = g.stiffness(0.0, f).total
        expected = np.sqrt(k / (i_body + i_fin + i_added)) / (2 * np.pi)
        got = wet_modes(spec, f, head="clamped", drive="held", fluid=fluid).frequencies
        assert got.shape == (1,)
        assert got[0] == pytest.approx(expected, rel=1e-12)
        dry = wet_modes(spec, f, head="clamped", drive="held",
                        fluid=dataclasses.replace(fluid, added_mass=False)).frequencies[0]
        assert dry == pytest.approx(np.sqrt(k / (i_body + i_fin)) / (2 * np.pi), rel=1e-12)


def test_fin_added_mass_lowers_clamped_mode_by_closed_form():
    """N = 1, head clamped, drive held, FluidSpec() (fin_added_mass on by default) against
    FluidSpec(fin_added_mass=False): the fin strip adds
    m_f (c^2/12 + (L + c/2)^2) about the module joint (m_f = C_a rho pi s^2 c / 4), so the mode
    falls from sqrt(K / I_0) to sqrt(K / (I_0 + that)); the ratio of the two model frequencies
    matches the closed form to 1e-12 relative, and the drop is not small (> 5 %)."""
    spec = default_fish(n_modules=1, root="clamped")
    masses, inertias = spec.body_mass_properties()
    length, fin = spec.segment_lengths[-1], spec.fin
    strip = FluidSpec().added_mass_coefficient * FluidSpec().density * np.pi / 4
    depth = spec.body_depths[-1]
    i_0 = (inertias[-1] + masses[-1] * (length / 2) ** 2 + fin.mass * (fin.chord**2 / 12 + (length + fin.chord / 2) ** 2)
           + strip * depth**2 * length * (length**2 / 12 + (length / 2) ** 2))
    i_fin = strip * fin.span**2 * fin.chord * (fin.chord**2 / 12 + (length + fin.chord / 2) ** 2)
    expected = np.sqrt(i_0 / (i_0 + i_fin))
    for f in (10.0, 55.0):
        with_fin = wet_modes(spec, f, head="clamped", drive="held", fluid=FluidSpec()).frequencies[0]
        without = wet_modes(spec, f, head="clamped", drive="held", fluid=FluidSpec(fin_added_mass=False)).frequencies[0]
        assert with_fin / without == pytest.approx(expected, rel=1e-12)
        assert with_fin / without < 0.95


@pytest.mark.parametrize(
    "head,drive,n_rigid", [("clamped", "held", 0), ("clamped", "free", 1), ("free", "held", 3), ("free", "free", 4)]
)
def test_boundary_conditions_rigid_modes_and_orthogonality(fish, head, drive, n_rigid):
    """Rigid-body mode counts per boundary condition; elastic shapes are M- and K-orthogonal (1e-9)."""
    a = ModalAnalysis(fish, head, drive)
    modes = a.modes(55.0)
    assert modes.n_rigid == n_rigid
    n_free = a.mass_matrix.shape[0] - (1 if drive == "held" else 0)
    assert len(modes.frequencies) == n_free - n_rigid
    assert np.all(np.diff(modes.frequencies) > 0)
    phi = modes.shapes
    np.testing.assert_allclose(phi.T @ a.mass_matrix @ phi, np.eye(phi.shape[1]), atol=1e-9)
    if drive == "held":
        assert np.all(phi[a.mass_matrix.shape[0] - 1 - fish.n_modules] == 0.0)  # drive row held


def test_free_head_modes_differ_from_clamped(fish):
    """DESIGN.md: free-head modes differ greatly from clamped ones (here > 2x)."""
    clamped = wet_modes(fish, 55.0, head="clamped").frequencies[0]
    free = wet_modes(fish, 55.0, head="free").frequencies[0]
    assert free > 2.0 * clamped


def test_added_mass_lowers_frequencies(fish):
    wet = wet_modes(fish, 55.0).frequencies
    dry = wet_modes(fish, 55.0, fluid=FluidSpec(added_mass=False)).frequencies
    assert np.all(wet < dry)


def test_default_fish_band_in_target(fish):
    """Issue 3: the default fish's tunable first wet mode lies between 0.3 and 3 Hz."""
    for head in ("clamped", "free"):
        band = tunable_band(fish, head=head, drive="held")
        assert 0.3 < band.low < band.high < 3.0
        assert band.high / band.low > 1.3  # stiffness tuning moves the mode noticeably


def test_frequency_increases_with_force(fish):
    a = ModalAnalysis(fish)
    freqs = [a.first_frequency(f) for f in np.linspace(*fish.force_range, 7)]
    assert np.all(np.diff(freqs) > 0)


@pytest.mark.parametrize("profile", ["uniform", "equal_stiffness", [1.0, 0.8, 0.6, 0.4]])
@pytest.mark.parametrize("head", ["clamped", "free"])
def test_match_forces_hits_target(fish, profile, head):
    """The matched forces give first frequency == target to 1e-9 rel, within the force range."""
    band = tunable_band(fish, head=head, profile=profile)
    target = 0.3 * band.low + 0.7 * band.high
    r = match_forces(fish, target, head=head, profile=profile)
    assert r.success
    assert r.first_frequency == pytest.approx(target, rel=1e-9)
    assert wet_modes(fish, r.forces, head=head).frequencies[0] == pytest.approx(target, rel=1e-9)
    assert np.all(r.forces >= fish.force_range[0]) and np.all(r.forces <= fish.force_range[1])
    np.testing.assert_array_equal(r.forces[:, 0], r.forces[:, 1])  # balanced at rest (eq. 15)
    if profile == "equal_stiffness":
        np.testing.assert_allclose(r.stiffness, r.stiffness[0], rtol=1e-12)
    if profile == "uniform":
        np.testing.assert_allclose(r.forces, r.forces[0, 0], rtol=0)


def test_equal_stiffness_differs_from_uniform_for_mixed_geometry():
    """Modules of different geometry need different forces for equal stiffness."""
    spec = default_fish(n_modules=3)
    mods = list(spec.modules)
    g = mods[1].geometry
    mods[1] = dataclasses.replace(mods[1], geometry=dataclasses.replace(g, r_b=g.r_b * 0.8))
    spec = dataclasses.replace(spec, modules=tuple(mods))
    band = tunable_band(spec, profile="equal_stiffness")
    r = match_forces(spec, 0.5 * (band.low + band.high), profile="equal_stiffness")
    assert r.success
    assert np.ptp(r.forces[:, 0]) > 1.0
    np.testing.assert_allclose(r.stiffness, r.stiffness[0], rtol=1e-12)


def test_out_of_band_error_names_band(fish):
    band = tunable_band(fish)
    with pytest.raises(FrequencyOutOfBandError, match=r"outside the tunable band \[0\.39\d*, 0\.58\d*\] Hz") as e:
        match_forces(fish, band.high * 1.2)
    assert e.value.band == band
    with pytest.raises(FrequencyOutOfBandError, match="internal force 10-100 N, head clamped"):
        match_forces(fish, band.low * 0.5)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(drive_frequency=float("nan")), "finite positive"),
        (dict(drive_frequency=-1.0), "finite positive"),
        (dict(drive_frequency="fast"), "must be a number"),
        (dict(drive_frequency=0.6, profile="wavy"), "profile must be"),
        (dict(drive_frequency=0.6, profile=[1.0, 2.0, 0.5, 0.5]), r"weights must be 4 finite numbers in \(0, 1\]"),
        (dict(drive_frequency=0.6, head="tethered"), "head must be 'clamped' or 'free'"),
        (dict(drive_frequency=0.6, drive="servo"), "drive must be 'held' or 'free'"),
    ],
)
def test_bad_input(fish, kwargs, match):
    with pytest.raises(ValueError, match=match):
        match_forces(fish, **kwargs)


def test_plan_forces_table(fish):
    band = tunable_band(fish)
    freqs = np.linspace(band.low, band.high, 5)
    table = plan_forces(fish, freqs)
    assert table.shape == (5, fish.n_modules, 2)
    np.testing.assert_allclose(table[0], fish.force_range[0], rtol=1e-9)
    np.testing.assert_allclose(table[-1], fish.force_range[1], rtol=1e-9)
    assert np.all(np.diff(table[:, 0, 0]) > 0)


def test_detuning_places_first_mode_at_drive_over_ratio(fish):
    """detuning r: first mode at f_drive / r (1e-9 rel); r < 1 means a stiffer body than the
    exact match; a target outside the band names the band and the detuning."""
    band = tunable_band(fish, head="free")
    f_drive = 0.5 * (band.low + band.high)
    exact = match_forces(fish, f_drive, head="free")
    stiffer = match_forces(fish, f_drive, head="free", detuning=0.9)
    assert stiffer.success and stiffer.drive_frequency == f_drive
    assert stiffer.target_frequency == pytest.approx(f_drive / 0.9, rel=1e-15)
    assert stiffer.first_frequency == pytest.approx(f_drive / 0.9, rel=1e-9)
    assert np.all(stiffer.forces > exact.forces)
    with pytest.raises(FrequencyOutOfBandError, match="detuning 0.5 puts the first mode at"):
        match_forces(fish, f_drive, head="free", detuning=0.5)
    for bad in (0.0, -1.0, float("inf"), True):
        with pytest.raises(ValueError, match="detuning must be a finite number > 0"):
            match_forces(fish, f_drive, head="free", detuning=bad)
    table = plan_forces(fish, [f_drive], head="free", detuning=0.9)
    np.testing.assert_allclose(table[0], stiffer.forces, rtol=1e-12)
