"""Each driver's commands are rows of its twin's table (a rename on either side fails here).

Every declared setting of the scope, invented-DAQ and multimeter drivers is read, written back with the
value read and read again, with no SCPI error queued; the generator's are in
``tests/simulators/test_twin_33522b.py``.
"""

import pytest

from instruments import Acquisition, InfiniiVisionScope, Multimeter
from simulators import open_rig

#: Settings each driver must have exercised, and its measurement cycle.
CASES = {"scope": (8 + 4 * 7, lambda inst: inst.acquire()),
         "acquisition": (3 + 6 * 2, lambda inst: inst.acquire()),
         "dmm_humidity": (3, lambda inst: (inst.configure_dc_voltage(1.0), inst.read(),
                                           inst.measure_dc_voltage()))}


@pytest.mark.parametrize(("driver", "role"), [(InfiniiVisionScope, "scope"),
                                              (Acquisition, "acquisition"),
                                              (Multimeter, "dmm_humidity")])
def test_every_setting_is_in_the_twins_table(driver, role):
    with open_rig("empty", noise=False) as rig, \
            driver(rig.resource_manager, rig.addresses[role]) as inst:
        owners = [inst, *inst._all_channels()]
        seen = 0
        for owner in owners:
            for name, setting in owner.settings().items():
                if setting.get_cmd is None or setting.set_cmd is None:
                    continue
                value = getattr(owner, name)
                setattr(owner, name, value)
                assert getattr(owner, name) == value, name
                inst.check_errors()
                seen += 1
        minimum, cycle = CASES[role]
        assert seen >= minimum
        # and the driver's whole measurement cycle speaks the table too
        cycle(inst)
        inst.check_errors()
