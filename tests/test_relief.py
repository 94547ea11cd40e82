"""Physics at the load a gear works at (issue 29): the design load and the tip relief designed for
it, each against its rule and an independent hand-worked value; every default fault changes the
loaded geometry at the default load; the default load is the documented share of the design load."""

from __future__ import annotations

import math

import pytest

from gearnet.config import compose, simulation_settings
from gearnet.physics.contact.model import ContactModel, ContactSettings, contact_tables
from gearnet.physics.contact.relief import (
    base_pitch_deviation_m,
    design_tip_relief,
    relief_length_fraction,
    single_pair_deflection_m,
)
from gearnet.physics.contact.static import (
    SOLVER_TOLERANCE_M,
    engagement_angles_rad,
    loaded_band_m,
    static_te_change_m,
)
from gearnet.physics.dataset.generator import GeneratorConfig
from gearnet.physics.dynamics.model import GearboxModel
from gearnet.physics.mesh.faults import make_fault
from gearnet.physics.mesh.geometry import GearPair
from gearnet.physics.mesh.rating import rate_pair
from gearnet.physics.mesh.stiffness import tooth_pair_stiffness

PAIR = GearPair()


@pytest.fixture(scope="module")
def default():
    """The default dataset's settings (configs/data/simulated.yaml, configs/physics/default.yaml)."""
    return GeneratorConfig.from_config(*simulation_settings(compose([])))


def test_design_load_is_the_pairs_rating(default):
    """physics.design_load_nm is the ISO 6336 rating of the pair (tests/test_rating.py checks the
    rating itself against the closed forms and MONITORING_FACTS section 4's 139 N m)."""
    assert default.design_load_nm == pytest.approx(rate_pair(PAIR).rated_nm, abs=0.05)
    assert default.design_load_nm == pytest.approx(139.0, abs=0.5)


def test_default_load_is_half_the_design_load(default):
    assert default.load_nm == pytest.approx(0.5 * default.design_load_nm, rel=1e-9)
    rig = GeneratorConfig.from_config(*simulation_settings(compose(["data=simulated_rig_load"])))
    assert rig.load_nm == 11.0  # the paper's rig load, a named option
    paper = GeneratorConfig.from_config(*simulation_settings(compose(["data=simulated_ideal"])))
    assert paper.load_nm == 11.0  # the paper's setup keeps its load


def test_relief_length_is_the_long_relief_formula():
    """Long relief from the tip to the highest point of single contact: (eps - 1) p_b of the
    path, (eps - 1) / eps of the active profile; short relief is half of it.  eps_a by hand from
    the pair's radii: (sqrt(ra1^2 - rb1^2) + sqrt(ra2^2 - rb2^2) - a sin(alpha)) / p_b."""
    p = PAIR
    ra1, ra2 = p.tip_radius_pinion_m, p.tip_radius_gear_m
    rb1, rb2 = p.base_radius_pinion_m, p.base_radius_gear_m
    a = (p.teeth_pinion + p.teeth_gear) * p.module_m / 2
    eps = (math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - a * math.sin(p.pressure_angle_rad)) / (
        math.pi * p.module_m * math.cos(p.pressure_angle_rad))
    assert relief_length_fraction(p) == pytest.approx((eps - 1) / eps, rel=1e-9)
    assert relief_length_fraction(p, "short") == pytest.approx(0.5 * (eps - 1) / eps, rel=1e-9)
    with pytest.raises(ValueError, match="length = 'medium'"):
        relief_length_fraction(p, "medium")


def test_single_pair_deflection_is_the_load_over_the_pair_stiffness():
    """In single contact the static TE is F / k_pair with F = T / R_b1, up to the stiffness's
    slope term in the torque balance: at the middle of the single-contact zone (away from the
    extended contact of the neighbours at its ends) the model's static TE of perfect, unrelieved
    gears at 139.2 N m against T / (R_b1 k_pair) at that roll angle, k_pair from the
    potential-energy stiffness alone; and the rule's deflection is the largest over the zone, so
    at least that."""
    period = 2 * math.pi / PAIR.teeth_pinion
    middle = 0.5 * PAIR.contact_ratio * period  # the pinion angle half-way through the zone
    k = tooth_pair_stiffness("healthy", PAIR, [PAIR.roll_start_rad + middle]).k_pair[0]
    hand = 139.2 / PAIR.base_radius_pinion_m / k
    unrelieved = ContactSettings(tip_relief_kind="none")
    cm = ContactModel(GearboxModel(), contact_tables(make_fault("healthy"), PAIR, unrelieved))
    assert cm.static_deflection(middle, 139.2) == pytest.approx(hand, rel=0.01)
    assert single_pair_deflection_m(PAIR, 139.2) >= hand * 0.99


def test_base_pitch_deviation_is_the_gears_single_pitch_tolerance():
    """f_pe = f_pt cos(alpha) of the coarser member: the grade-6 gear's f_pt is 9.1 µm
    (CONTACT_FACTS section 5, ISO 1328 table), so 9.1 cos 20 deg = 8.55 µm."""
    assert base_pitch_deviation_m(PAIR, 6) * 1e6 == pytest.approx(9.1 * math.cos(math.radians(20)), abs=0.03)


def test_config_relief_equals_the_rule_at_the_design_load(default):
    """configs/physics/default.yaml's relief is the rule's: amount delta_1(T_design) + f_pe to
    0.01 µm, length (eps - 1) / eps to 1e-4, at the config's design load and ISO grade."""
    rule = design_tip_relief(PAIR, default.design_load_nm, default.iso_grade, "long")
    assert default.contact.tip_relief_kind == "linear"
    assert default.contact.tip_relief_um == pytest.approx(rule.amount_um, abs=0.01)
    assert default.contact.tip_relief_length == pytest.approx(rule.length_fraction, abs=1e-4)
    assert rule.amount_um == pytest.approx(rule.deflection_um + rule.base_pitch_um, rel=1e-12)
    # the code's defaults are the config's
    assert ContactSettings().tip_relief_um == default.contact.tip_relief_um
    assert ContactSettings().tip_relief_length == default.contact.tip_relief_length


def test_every_default_fault_changes_the_static_te_at_the_default_load(default, capsys):
    """Every default class changes the loaded geometry at the default load: its largest static TE
    change against the healthy gear (perfect gears, every pinion angle at which the faulty tooth
    can be in contact, 190 per revolution) is at least 10x the solver's tolerance.  The table is
    printed (`pytest -s`; `gearnet twin probe static-te` prints it with the 11 N m column)."""
    models = dict(zip(default.class_names, default.contact_models(), strict=True))
    healthy = models.pop("healthy")
    angles = engagement_angles_rad(healthy)
    assert 20 <= angles.size <= 30  # 1.65 mesh periods plus the extended contact, of 10 per period
    changes = {name: static_te_change_m(cm, healthy, default.load_nm, angles) for name, cm in models.items()}
    with capsys.disabled():
        print(f"\nstatic TE change at {default.load_nm:g} N m [µm]: "
              + ", ".join(f"{k} {v * 1e6:.3f}" for k, v in changes.items()))
    assert set(changes) == {"broken", "crack", "chipped", "pitting", "wear"}
    for name, change in changes.items():
        assert change >= 10 * SOLVER_TOLERANCE_M, f"{name}: static TE change {change:.3g} m at {default.load_nm} N m"


def test_the_former_default_break_was_invisible_at_the_rig_load():
    """The reference case issue 29 measured: at 11 N m with the former 13 µm relief over 0.39 of
    the profile, a 20 % height loss (1.44 mm off the tip) removes only flank that carries no
    load: its static TE change is 0 to the solver's tolerance.  The same break at half the design
    load and the designed relief does change it."""
    old = ContactSettings(tip_relief_um=13.0, tip_relief_length=0.39)
    brk = make_fault("broken", loss_fraction=0.2, loss_mode="height")

    def change(settings, load):
        healthy = ContactModel(GearboxModel(), contact_tables(make_fault("healthy"), PAIR, settings))
        faulty = ContactModel(GearboxModel(), contact_tables(brk, PAIR, settings))
        return static_te_change_m(faulty, healthy, load, engagement_angles_rad(healthy))

    assert change(old, 11.0) <= 10 * SOLVER_TOLERANCE_M
    assert change(ContactSettings(), 69.6) > 0.1e-6


def test_chip_and_pit_lie_in_the_loaded_band(default):
    """The default chip's lower edge (tooth height less the chip's 2.5 mm) and the default pit's
    band (centre 0.7 mm +- 1 mm) lie within the heights the healthy tooth carries load over at the
    default load."""
    healthy = default.contact_models()[default.class_names.index("healthy")]
    lo, hi = loaded_band_m(healthy, PAIR, default.load_nm, n=120)
    assert 0.0 < lo < hi < PAIR.tooth_height_m("pinion")
    faults = dict(zip(default.class_names, default.faults(), strict=True))
    chip, pit = faults["chipped"], faults["pitting"]
    assert PAIR.tooth_height_m("pinion") - chip.height_m < hi
    assert pit.height_m - pit.radius_m < hi and pit.height_m + pit.radius_m > lo


def test_the_twin_preset_relief_is_the_rule_for_its_own_pair():
    """data=spectraquest_twin (the 32/80, m 1.5 mm pair): its design load is that pair's rating and
    its relief the rule's at that load, as for the default pair (no value carried over from
    another pair or tuned to a statistic)."""
    twin = GeneratorConfig.from_config(*simulation_settings(compose(["data=spectraquest_twin"])))
    pair = twin.pair()
    assert (pair.teeth_pinion, pair.teeth_gear) == (32, 80)
    assert twin.design_load_nm == pytest.approx(rate_pair(pair).rated_nm, abs=0.05)
    rule = design_tip_relief(pair, twin.design_load_nm, twin.iso_grade)
    assert twin.contact.tip_relief_um == pytest.approx(rule.amount_um, abs=0.01)
    assert twin.contact.tip_relief_length == pytest.approx(rule.length_fraction, abs=1e-4)
