"""Anthropometry: the thesis's §3.2.1 table, inertia formulas, composition, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import balance_pin as bp
from balance_pin import ParameterError, Subject
from balance_pin.body.anthropometry import (BREADTH_FRACTIONS, LENGTH_FRACTIONS, MASS_FRACTIONS,
                                       prism_inertia, rod_inertia)


def test_thesis_table_3_2_1_exact():
    """§3.2.1: 70 kg, 1.75 m → 32.34, 24.99, 5.67, 7 kg; 0.9275, 0.504, 0.225, 0.99575 m (to 1e-9)."""
    s = Subject(1.75, 70.0)
    masses = {n: s.segments[n].mass for n in ("legs", "torso", "head", "arms")}
    lengths = {n: s.segments[n].length for n in ("legs", "torso", "head", "arms")}
    assert masses == pytest.approx({"legs": 32.34, "torso": 24.99, "head": 5.67, "arms": 7.0}, abs=1e-9)
    assert lengths == pytest.approx({"legs": 0.9275, "torso": 0.504, "head": 0.225, "arms": 0.99575}, abs=1e-9)


def test_tables_carry_units_and_sources_and_masses_sum_to_one():
    for table in (MASS_FRACTIONS, LENGTH_FRACTIONS, BREADTH_FRACTIONS):
        for p in table.values():
            assert p.unit and p.source
    assert math.fsum(p.value for p in MASS_FRACTIONS.values()) == pytest.approx(1.0, abs=1e-12)


def test_inertia_formulas_closed_form():
    # slender rod about its centre m L²/12; prism m (a² + c²)/12 (Beer & Johnston)
    assert rod_inertia(12.0, 2.0) == pytest.approx(4.0, rel=1e-15)
    assert prism_inertia(12.0, 1.0, 2.0) == pytest.approx(5.0, rel=1e-15)
    # a uniform rod about its end: m L²/3 = centre + parallel axis
    assert rod_inertia(3.0, 1.5) + 3.0 * 0.75**2 == pytest.approx(3.0 * 1.5**2 / 3, rel=1e-15)


def test_case1_rod_values_first_principles():
    """Case 1 legs: J_G1 = m1 l1²/12 = 2.31839, J_01 = m1 l1²/3 = 9.27356 kg·m² (errata E1)."""
    legs = Subject(1.75, 70.0, "rods").legs
    assert legs.inertia_com == pytest.approx(32.34 * 0.9275**2 / 12, rel=1e-12)
    assert legs.inertia_joint == pytest.approx(32.34 * 0.9275**2 / 3, rel=1e-12)
    assert legs.inertia_joint == pytest.approx(9.27356, abs=5e-6)


def test_case2_legs_match_thesis_printed_value():
    """Case 2 legs prism with the hip breadth 0.191 H: J_01 = 9.574656 printed (6 digits)."""
    legs = Subject(1.75, 70.0, "prisms").legs
    assert legs.inertia_com == pytest.approx(2.6195, abs=5e-5)
    assert legs.inertia_joint == pytest.approx(9.574656, abs=5e-6)


def test_thesis_slips_are_what_errata_says():
    """The printed case-1 inertias follow m·L/12 (length unsquared) — errata E1-E3."""
    assert 32.34 * 0.9275 / 12 == pytest.approx(2.4996, abs=5e-5)          # J_G1 printed
    assert 30.66 * 0.504 / 12 == pytest.approx(1.28772, abs=5e-6)          # J_G2 printed
    assert 7 * 0.99575 == pytest.approx(6.97025, abs=5e-6)                 # J_G3 printed (m·L)
    assert 7 * 0.99575 + 7 * 0.504**2 == pytest.approx(8.748362, abs=5e-7)  # J_A3 printed
    # the case-2 torso value is a correct prism of torso+head mass, shoulder breadth wide
    assert prism_inertia(30.66, 0.259 * 1.75, 0.504) == pytest.approx(1.173899, abs=5e-7)
    # lG2 = 319/538 l2: torso+head at l2/2 and the arms at the shoulder
    assert (30.66 * 0.252 + 7 * 0.504) / 37.66 == pytest.approx(319 / 538 * 0.504, rel=1e-12)


def test_upper_body_parallel_axis_by_hand():
    s = Subject(1.75, 70.0, "rods")
    up = s.upper_body
    segs = [s.segments[n] for n in ("torso", "head", "arms")]
    # inertia about the hip A computed directly: Σ I_i + m_i (x_i² + z_i²)
    about_A = sum(g.inertia_com + g.mass * (g.com[0] ** 2 + g.com[1] ** 2) for g in segs)
    assert up.inertia_joint == pytest.approx(about_A, rel=1e-12)
    assert up.mass == pytest.approx(24.99 + 5.67 + 7.0, abs=1e-12)
    z = (24.99 * 0.252 + 5.67 * (0.504 + 0.1125) + 7.0 * (0.504 - 0.99575 / 2)) / 37.66
    assert up.com == pytest.approx(z, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(h=st.floats(1.0, 2.5), m=st.floats(20.0, 250.0), case=st.sampled_from(["rods", "prisms"]))
def test_scaling_law(h, m, case):
    """Every link inertia scales as M·H² and lengths as H (all fractions are of M and H)."""
    ref, s = Subject(1.75, 70.0, case), Subject(h, m, case)
    k = (m / 70.0) * (h / 1.75) ** 2
    for a, b in zip(ref.links, s.links):
        assert b.inertia_com == pytest.approx(k * a.inertia_com, rel=1e-12)
        assert b.com == pytest.approx(a.com * h / 1.75, rel=1e-12)
        assert b.mass == pytest.approx(a.mass * m / 70.0, rel=1e-12)


@pytest.mark.parametrize("kwargs, field, text", [
    ({"height_m": 3.2}, "height_m", "[1.0, 2.5]"),
    ({"height_m": 0.5}, "height_m", "got 0.5"),
    ({"height_m": float("nan")}, "height_m", "finite"),
    ({"height_m": float("inf")}, "height_m", "finite"),
    ({"height_m": "tall"}, "height_m", "'tall'"),
    ({"height_m": None}, "height_m", "None"),
    ({"height_m": True}, "height_m", "True"),
    ({"mass_kg": 10}, "mass_kg", "[20.0, 250.0]"),
    ({"mass_kg": 300}, "mass_kg", "got 300"),
])
def test_validation_names_field_value_range(kwargs, field, text):
    with pytest.raises(ParameterError) as e:
        Subject(**{"height_m": 1.75, "mass_kg": 70.0, **kwargs})
    assert isinstance(e.value, ValueError)
    assert field in str(e.value) and text in str(e.value)


def test_unknown_inertia_case():
    with pytest.raises(ValueError, match="'rods', 'prisms'"):
        Subject(1.75, 70.0, "spheres")


def test_stance_width_is_hip_breadth():
    assert Subject(1.80, 70.0).stance_width == pytest.approx(0.191 * 1.80, rel=1e-15)



def test_inertia_scales_as_mass_times_height_squared_at_the_range_ends():
    """Every length is a fraction of H and every mass a fraction of m, so each segment's
    inertia about its COM scales as m H²: the 2.5 m, 250 kg subject's is the 1.75 m, 70 kg
    one's times (250 / 70)(2.5 / 1.75)² (1e-12 relative), for both inertia cases."""
    factor = (250.0 / 70.0) * (2.5 / 1.75) ** 2
    for inertia in ("rods", "prisms"):
        a, b = Subject(1.75, 70.0, inertia), Subject(2.5, 250.0, inertia)
        for seg in ("legs", "upper_body"):
            assert getattr(b, seg).inertia_com == pytest.approx(factor * getattr(a, seg).inertia_com, rel=1e-12)


# Winter (2009) Table 4.1 as printed (mass fraction, COM / length from the proximal end,
# radius of gyration about the COM / length) and Fig. 4.1 heights (fractions of H).
WINTER = {"shank": (0.0465, 0.433, 0.302), "thigh": (0.100, 0.433, 0.323), "hat": (0.678, 0.626, 0.496)}
HEIGHTS = {"ankle": 0.039, "knee": 0.285, "hip": 0.530, "shoulder": 0.818}


def _winter_com_height(H, M):
    """Whole-chain COM height above the floor and mass, from the table (feet excluded: they are the base)."""
    shank_len, thigh_len, hat_len = [(HEIGHTS[b] - HEIGHTS[a]) * H
                                     for a, b in (("ankle", "knee"), ("knee", "hip"), ("hip", "shoulder"))]
    parts = [  # (mass, COM height above the floor)
        (2 * WINTER["shank"][0] * M, HEIGHTS["knee"] * H - WINTER["shank"][1] * shank_len),
        (2 * WINTER["thigh"][0] * M, HEIGHTS["hip"] * H - WINTER["thigh"][1] * thigh_len),
        (WINTER["hat"][0] * M, HEIGHTS["hip"] * H + WINTER["hat"][1] * hat_len),  # HAT proximal = greater trochanter
    ]
    mass = sum(p[0] for p in parts)
    return sum(p[0] * p[1] for p in parts) / mass, mass


@pytest.mark.parametrize("name", ["sagittal-2link", "sagittal-3link"])
@pytest.mark.parametrize("H, M", [(1.75, 70.0), (1.8, 80.0), (1.55, 52.0)])
def test_sagittal_com_height_and_mass_from_winter_table(name, H, M):
    """Upright CoM height (m, above the floor) and total mass (kg) equal Table 4.1 / Fig. 4.1 to 1e-12."""
    m = bp.load(name, height_m=H, mass_kg=M)
    z_ref, m_ref = _winter_com_height(H, M)
    assert m.total_mass == pytest.approx(m_ref, abs=1e-12)
    assert m_ref == pytest.approx((1 - 2 * 0.0145) * M, abs=1e-12)  # everything but the two feet
    x, z = m.center_of_mass(np.zeros(m.n_joints))
    assert x == pytest.approx(0.0, abs=1e-15) and z == pytest.approx(z_ref, abs=1e-12)


def test_sagittal_3link_segment_inertias_from_radii_of_gyration():
    """Each link's inertia about its COM (URDF Iyy) is m (ρ L)², Table 4.1; the ankle sits 0.039 H up."""
    H, M = 1.8, 80.0
    m = bp.load("sagittal-3link", height_m=H, mass_kg=M)
    lengths = [(0.285 - 0.039) * H, (0.530 - 0.285) * H, (0.818 - 0.530) * H]
    for i, (seg, L) in enumerate(zip(("shank", "thigh", "hat"), lengths), start=1):
        frac, _, rho = WINTER[seg]
        mass = (1 if seg == "hat" else 2) * frac * M
        I = m.pin_model.inertias[i]
        assert I.mass == pytest.approx(mass, abs=1e-12)
        assert I.inertia[1, 1] == pytest.approx(mass * (rho * L) ** 2, rel=1e-12)
    assert m.pin_model.jointPlacements[1].translation[2] == pytest.approx(0.039 * H, abs=1e-15)
    assert m.pin_model.jointPlacements[2].translation[2] == pytest.approx(lengths[0], abs=1e-15)


def test_sagittal_parameters_carry_sources():
    from balance_pin.body.sagittal import FOOT, SAGITTAL_HEIGHTS, WINTER_SEGMENTS

    for row in WINTER_SEGMENTS.values():
        for p in (row.mass, row.com_proximal, row.gyration_com):
            assert p.unit == "-" and "Winter (2009) Table 4.1" in p.source and "Dempster" in p.source
    assert all("Fig. 4.1" in p.source for p in SAGITTAL_HEIGHTS.values())
    assert FOOT["length"].value == 0.152 and FOOT["heel"].source == "assumption"


def test_winter_rows_add_up_to_dempsters_leg_and_hat():
    """One table: foot + shank + thigh of Table 4.1 is Dempster's total leg (0.161), and the
    HAT (0.678) is head_neck + thorax + abdomen + pelvis + both arms, to 1e-12; the sagittal
    module reads the same Parameter objects (no second copy)."""
    from balance_pin.body import anthropometry as A
    from balance_pin.body import sagittal

    leg = sum(A.WINTER_SEGMENTS[s].mass.value for s in ("foot", "shank", "thigh"))
    assert leg == pytest.approx(A.DEMPSTER_MASS_FRACTIONS["total_leg"].value, abs=1e-12)
    d = A.DEMPSTER_MASS_FRACTIONS
    hat = d["head_neck"].value + d["thorax"].value + d["abdomen"].value + d["pelvis"].value + 2 * d["total_arm"].value
    assert A.WINTER_SEGMENTS["hat"].mass.value == pytest.approx(hat, abs=1e-12)
    assert sagittal.WINTER_SEGMENTS is A.WINTER_SEGMENTS and sagittal.FOOT is A.FOOT
    assert sagittal.SAGITTAL_HEIGHTS is A.JOINT_HEIGHTS
    assert A.DRILLIS_CONTINI_LENGTH_FRACTIONS["hip_height"].value == HEIGHTS["hip"]
    assert A.DRILLIS_CONTINI_LENGTH_FRACTIONS["shoulder_height"].value == HEIGHTS["shoulder"]


def test_compose_refuses_asymmetric_segments():
    from balance_pin.body.anthropometry import Link, Segment

    segs = [Segment("torso", 30.0, 0.5, (0.0, 0.25), 1.0), Segment("arm", 4.0, 0.7, (0.2, 0.1), 0.2)]
    with pytest.raises(ParameterError, match="link 'upper': segments must be laterally symmetric, "
                                             r"got a centre of mass at x = 0.0235294 m"):
        Link.compose("upper", 0.5, segs)
