"""netftapi2.xml parsing, counts per unit and unit conversion to N and N·m."""

from __future__ import annotations

import numpy as np
import pytest
from hg_netft.calibration import (
    CalibrationXmlError,
    Scale,
    UnknownUnitError,
    force_factor,
    netftapi2_xml,
    parse_netftapi2,
    torque_factor,
)
from hg_netft.source import NetFTConfig
from hypothesis import given
from hypothesis import strategies as st

from hgcli.config import validate
from hgcli.core.spatial import Wrench
from hgcli.errors import ConfigError

# A document shaped as a Net F/T serves it (more fields than the driver reads).
XML = b"""<?xml version="1.0" encoding="utf-8"?>
<netft>
<setcfgsel>0</setcfgsel>
<cfgnam>Config 1</cfgnam>
<cfgcpf>1000000</cfgcpf>
<cfgcpt>1000</cfgcpt>
<scfgfu>lbf</scfgfu>
<scfgtu>N-mm</scfgtu>
<cfgtfx>0;0;0;0;0;0</cfgtfx>
<comrdtrate>7000</comrdtrate>
</netft>
"""


def test_parse_reads_counts_and_units() -> None:
    scale = parse_netftapi2(XML, "sensor")
    assert (scale.counts_per_force, scale.counts_per_torque) == (1e6, 1e3)
    assert (scale.force_units, scale.torque_units) == ("lbf", "N-mm")
    assert scale.source == "sensor"


@pytest.mark.parametrize("unit, newtons", [
    ("N", 1.0), ("kN", 1000.0), ("mN", 1e-3), ("lbf", 4.4482216152605),
    ("klbf", 4448.2216152605), ("kgf", 9.80665), ("gf", 0.00980665), ("ozf", 0.27801385095378125),
])
def test_force_units(unit: str, newtons: float) -> None:
    assert force_factor(unit) == pytest.approx(newtons, rel=1e-12)


@pytest.mark.parametrize("unit, newton_metres", [
    ("N-m", 1.0), ("Nm", 1.0), ("N·m", 1.0), ("N m", 1.0), ("N-mm", 1e-3), ("Nmm", 1e-3),
    ("N-cm", 1e-2), ("kN-m", 1e3), ("lbf-in", 0.1129848290276167), ("in-lb", 0.1129848290276167),
    ("lbf-ft", 1.3558179483314004), ("kgf-cm", 0.0980665), ("kgf-m", 9.80665),
    ("ozf-in", 0.007061551814226), ("klbf-in", 112.9848290276167),
])
def test_torque_units(unit: str, newton_metres: float) -> None:
    assert torque_factor(unit) == pytest.approx(newton_metres, rel=1e-12)


def test_counts_become_newtons_and_newton_metres_with_the_sensor_scale() -> None:
    # 1e6 counts per lbf and 1000 counts per N·mm: a torque read as N·m would be 1000x off.
    scale = parse_netftapi2(XML)
    w = scale.to_wrench((1_000_000, -500_000, 0, 1000, 123_456, -2))
    np.testing.assert_allclose(w.force, [4.4482216152605, -2.22411080763025, 0.0], rtol=1e-12)
    np.testing.assert_allclose(w.torque, [1e-3, 0.123456, -2e-6], rtol=1e-12)


@given(st.lists(st.floats(-200, 200), min_size=6, max_size=6),
       st.sampled_from([(1e6, 1e6, "N", "N-m"), (1e3, 1e3, "kN", "N-mm"),
                        (1e6, 1e6, "lbf", "lbf-in"), (2.5e5, 4e4, "kgf", "kgf-cm")]))
def test_counts_round_trip_within_one_count(values: list[float], cfg: tuple) -> None:
    scale = Scale(*cfg)
    w = Wrench.from_array(np.array(values))
    back = scale.to_wrench(scale.to_counts(w)).as_array()
    assert np.all(np.abs(back - w.as_array()) <= 0.5 * scale.per_count() + 1e-12)


def test_unknown_unit_is_one_line_naming_it() -> None:
    with pytest.raises(UnknownUnitError) as info:
        parse_netftapi2(XML.replace(b"N-mm", b"furlong-oz"), "http://sensor/netftapi2.xml")
    msg = str(info.value)
    assert "\n" not in msg
    assert "'furlong-oz'" in msg and "torque" in msg and "N-mm" in msg
    assert msg.startswith("http://sensor/netftapi2.xml")


def test_a_force_unit_is_not_a_torque_unit() -> None:
    with pytest.raises(UnknownUnitError):
        torque_factor("N")
    with pytest.raises(UnknownUnitError):
        force_factor("N-m")


@pytest.mark.parametrize("xml, problem", [
    (b"<netft><cfgcpf>1</cfgcpf></netft>", "missing cfgcpt, scfgfu, scfgtu"),
    (b"not xml", "not valid XML"),
    (XML.replace(b"<cfgcpf>1000000", b"<cfgcpf>abc"), "cfgcpf is not a number"),
    (XML.replace(b"<cfgcpt>1000", b"<cfgcpt>0"), "counts_per_torque must be a positive number"),
])
def test_bad_documents(xml: bytes, problem: str) -> None:
    with pytest.raises(CalibrationXmlError, match=problem) as info:
        parse_netftapi2(xml)
    assert "\n" not in str(info.value)


def test_tags_are_matched_in_any_case_and_namespace() -> None:
    xml = (b'<netft xmlns="urn:x"><CFGCPF>10</CFGCPF><cfgcpt>20</cfgcpt><scfgfu>N</scfgfu>'
           b"<scfgtu>Nm</scfgtu></netft>")
    scale = parse_netftapi2(xml)
    assert (scale.counts_per_force, scale.counts_per_torque) == (10.0, 20.0)


def test_served_document_parses_back() -> None:
    scale = Scale(1234.5, 67.0, "kgf", "lbf-ft")
    back = parse_netftapi2(netftapi2_xml(scale, 1000.0))
    assert (back.counts_per_force, back.counts_per_torque, back.force_units, back.torque_units) \
        == (1234.5, 67.0, "kgf", "lbf-ft")


def test_config_override_with_an_unknown_unit_is_one_config_line() -> None:
    with pytest.raises(ConfigError) as info:
        validate(NetFTConfig, {"scale": {"counts_per_force": 1e6, "counts_per_torque": 1e6,
                                         "force_units": "N", "torque_units": "Nmx"}}, "netft.toml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("netft.toml: scale.torque_units") and "'Nmx'" in msg
