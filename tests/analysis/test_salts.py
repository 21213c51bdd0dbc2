"""Saturated-salt humidities against Greenspan's tabulated values (J. Res. NBS 81A (1977),
Table 2, %RH): the polynomials of Table 1 must reproduce them to the table's last digit."""

import pytest

from analysis.salts import DESICCANT_HUMIDITY, saturated_salt_humidity

# (salt, °C, %RH) from Greenspan's Table 2
TABLE = [
    ("LiCl", 0, 11.23), ("LiCl", 25, 11.30), ("LiCl", 50, 11.10),
    ("MgCl2", 0, 33.66), ("MgCl2", 25, 32.78), ("MgCl2", 50, 30.54),
    ("K2CO3", 0, 43.13), ("K2CO3", 20, 43.16), ("K2CO3", 25, 43.16), ("K2CO3", 30, 43.17),
    ("NaCl", 0, 75.51), ("NaCl", 20, 75.47), ("NaCl", 25, 75.29), ("NaCl", 30, 75.09),
    ("NaCl", 50, 74.43),
    ("KCl", 0, 88.61), ("KCl", 25, 84.34), ("KCl", 50, 81.20),
    ("KNO3", 25, 93.58),
    ("K2SO4", 0, 98.77), ("K2SO4", 25, 97.30), ("K2SO4", 50, 95.82),
]


@pytest.mark.parametrize(("salt", "t", "rh"), TABLE)
def test_greenspan_table(salt, t, rh):
    # the table is printed to 0.01 %RH; the fit and the table differ by rounding only
    assert saturated_salt_humidity(salt, t) * 100 == pytest.approx(rh, abs=0.015)


def test_paper_temperature_and_array():
    h = saturated_salt_humidity("K2CO3", [25.0, 26.5])
    assert h.shape == (2,) and abs(h[1] - 0.4317) < 2e-4
    assert saturated_salt_humidity("desiccant", 26.5) == DESICCANT_HUMIDITY


def test_bad_input():
    with pytest.raises(ValueError, match="`salt` must be one of"):
        saturated_salt_humidity("NaBr", 25)
    with pytest.raises(ValueError, match=r"\[0, 30\] °C for K2CO3"):
        saturated_salt_humidity("K2CO3", 40)
    with pytest.raises(ValueError, match="finite"):
        saturated_salt_humidity("NaCl", float("nan"))
